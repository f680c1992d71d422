//! `geomimic select POSES [--criterion metric|paper] [--candidates a,b,...] [--json]`

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use geomimic::coords::System;
use geomimic::ingest::read_poses;
use geomimic::select::report::SelectionReport;
use geomimic::select::{Candidate, Criterion, SelectSettings, Selection, select};

/// Arguments of `geomimic select`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Poses as CSV or Parquet: columns x,y,z,qw,qx,qy,qz (3-D) or x,y,theta (2-D), in the
    /// object frame; other columns are ignored.
    poses: PathBuf,
    /// Criterion that decides: `metric` (angular coordinates as arc length, scale-invariant)
    /// or `paper` (eq. 11 as printed).
    #[arg(long, default_value = "metric", value_parser = super::parse_with::<Criterion>)]
    criterion: Criterion,
    /// Candidate systems, comma-separated (default: all for the poses' dimension).
    #[arg(long, value_delimiter = ',', value_parser = super::parse_with::<System>)]
    candidates: Option<Vec<System>>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// Runs `geomimic select`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let poses = read_poses(&args.poses)?;
    let settings = SelectSettings {
        criterion: args.criterion,
        candidates: args.candidates,
        ..SelectSettings::default()
    };
    let selection =
        select(&poses, &settings).with_context(|| format!("{}", args.poses.display()))?;
    let mut out = std::io::stdout().lock();
    if args.json {
        let report = SelectionReport::from(&selection);
        serde_json::to_writer_pretty(&mut out, &report)?;
        writeln!(out)?;
    } else {
        write_table(&mut out, &args.poses, &selection)?;
    }
    Ok(())
}

fn write_table(out: &mut impl Write, path: &std::path::Path, s: &Selection) -> std::io::Result<()> {
    writeln!(
        out,
        "{}: {} {}-D poses, criterion `{}`",
        path.display(),
        s.count,
        s.dimension,
        s.criterion
    )?;
    writeln!(
        out,
        "{:<15} {:>12} {:>12} {:>10} {:>5}  winner",
        "candidate", "det", "metric det", "ln det", "rank"
    )?;
    for c in &s.candidates {
        match c {
            Candidate::Fitted(f) => {
                let mut marks = Vec::new();
                if f.system == s.metric_winner {
                    marks.push("metric");
                }
                if f.system == s.paper_winner {
                    marks.push("paper");
                }
                let mut mark = if f.system == s.selected {
                    format!("<= selected ({})", marks.join(", "))
                } else if marks.is_empty() {
                    String::new()
                } else {
                    format!("({})", marks.join(", "))
                };
                if f.mean_report.status != geomimic::stats::MeanStatus::Converged {
                    mark.push_str(&format!(
                        " [unreliable: the mean did not converge in {} iterations]",
                        f.mean_report.iterations
                    ));
                }
                let ln = f
                    .paper
                    .log_determinant
                    .map_or("-inf".to_string(), |v| format!("{v:.3}"));
                writeln!(
                    out,
                    "{:<15} {:>12.4e} {:>12.4e} {:>10} {:>5}  {}",
                    f.system.name(),
                    f.paper.determinant,
                    f.metric.determinant,
                    ln,
                    f.paper.rank,
                    mark
                )?;
            }
            Candidate::Excluded(e) => {
                let shown: Vec<String> = e.rows.iter().take(10).map(|r| r.to_string()).collect();
                let more = if e.rows.len() > 10 { ", ..." } else { "" };
                writeln!(
                    out,
                    "{:<15} excluded: {} of {} poses cannot be represented (rows {}{}): {}",
                    e.system.name(),
                    e.rows.len(),
                    s.count,
                    shown.join(", "),
                    more,
                    e.reason
                )?;
            }
        }
    }
    let dim = s
        .candidates
        .iter()
        .find_map(Candidate::fit)
        .map_or(0, |f| f.paper.eigenvalues.len());
    if s.count <= dim {
        writeln!(
            out,
            "note: {} poses for a {}-dimensional covariance: every determinant is 0 (singular)",
            s.count, dim
        )?;
    }
    Ok(())
}

//! `geomimic compare BASELINE CANDIDATE [--tolerances FILE] [--json] [--align A]`: compares two
//! report bundles or two MCAP robot runs and exits like diff: 0 when every difference is within tolerance, 1 on a
//! regression, 2 on trouble (a missing or damaged bundle, bundles of different analyses).

use std::io::Write as _;
use std::path::PathBuf;

use geomimic::compare::{
    Align, Compared, Comparison, Tolerances, Verdict, compare_bundles, compare_runs,
};

/// Arguments of `geomimic compare`.
#[derive(Debug, clap::Args)]
#[command(after_help = TOLERANCES_HELP)]
pub struct Args {
    /// The baseline bundle (`reports/<name>`).
    baseline: PathBuf,
    /// The candidate bundle.
    candidate: PathBuf,
    /// Tolerances as TOML (defaults below for anything left out).
    #[arg(long)]
    tolerances: Option<PathBuf>,
    /// Print the comparison as JSON.
    #[arg(long)]
    json: bool,
    /// Write `compare.html` (self-contained) and `compare.rrd` into this folder.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite an existing `compare.html` and `compare.rrd`.
    #[arg(long)]
    force: bool,
    /// For two MCAP runs: align them by `time` from the first sample (default), by `phase`
    /// (replays) or by dynamic time warping (`dtw`) of the tool centre point's path.
    #[arg(long, default_value = "time", value_parser = super::parse_with::<Align>)]
    align: Align,
}

const TOLERANCES_HELP: &str = "Tolerances (TOML keys and defaults):
  determinant_log10 = 0.1   largest |log10(candidate/baseline)| of a determinant
  alpha = 0.05              one-sided Fisher exact test: a success drop with p < alpha regresses
  position_m = 0.01         largest tool-centre-point deviation of paired trials, m
  orientation_deg = 5.0     largest orientation deviation of paired trials, degrees

Exit status: 0 same or within tolerance, 1 regression, 2 trouble.";

/// Runs `geomimic compare`; returns the exit status (0 or 1). Errors exit with 2.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let tol = match &args.tolerances {
        Some(p) => Tolerances::from_file(p)?,
        None => Tolerances::default(),
    };
    let is_run = |p: &std::path::Path| p.is_file() && p.extension().is_some_and(|e| e == "mcap");
    let c = match (is_run(&args.baseline), is_run(&args.candidate)) {
        (true, true) => compare_runs(&args.baseline, &args.candidate, args.align, &tol)?,
        (false, false) => compare_bundles(&args.baseline, &args.candidate, &tol)?,
        _ => anyhow::bail!(
            "{} and {}: give two bundles (folders) or two MCAP runs",
            args.baseline.display(),
            args.candidate.display()
        ),
    };
    if let Some(dir) = &args.out {
        write_report(dir, &args, &c)?;
    }
    let c = c.comparison;
    let mut o = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut o, &c)?;
        writeln!(o)?;
    } else {
        o.write_all(summary(&c).as_bytes())?;
    }
    Ok(u8::from(c.verdict == Verdict::Regression))
}

/// `compare.html` and `compare.rrd` in `dir`.
fn write_report(dir: &std::path::Path, args: &Args, c: &Compared) -> anyhow::Result<()> {
    use anyhow::Context as _;
    let html = dir.join("compare.html");
    let rrd = dir.join("compare.rrd");
    if !args.force {
        for p in [&html, &rrd] {
            anyhow::ensure!(
                !p.exists(),
                "{}: already exists (use --force to overwrite)",
                p.display()
            );
        }
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let title = format!(
        "{} vs {}",
        args.baseline.display(),
        args.candidate.display()
    );
    let page = geomimic::report::compare_page::compare_html(
        &title,
        &c.comparison,
        c.success
            .as_ref()
            .map(|(b, c)| (b.as_slice(), c.as_slice())),
        &c.pairs,
    )?;
    geomimic::store::write_file_atomic(&html, page.as_bytes(), args.force)?;
    let bytes = geomimic::report::rrd::compare_recording(&rrd, &c.pairs)?;
    geomimic::store::write_file_atomic(&rrd, &bytes, args.force)?;
    Ok(())
}

/// The readable summary: the verdict and the first differing field, then every difference
/// and the worst trials.
fn summary(c: &Comparison) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = write!(o, "{}", c.verdict.name());
    if let Some(f) = &c.first_difference {
        let _ = write!(o, ": {} {} -> {}", f.field, f.baseline, f.candidate);
    }
    let _ = writeln!(o);
    for d in &c.differences {
        let _ = writeln!(
            o,
            "{} {:<36} {} -> {}  ({}{}{})",
            if d.regression { "!" } else { " " },
            d.field,
            d.baseline,
            d.candidate,
            d.test,
            d.tolerance
                .map(|t| format!(", tolerance {t}"))
                .unwrap_or_default(),
            d.p_value
                .map(|p| format!(", p = {p:.4}"))
                .unwrap_or_default()
        );
    }
    let mut worst: Vec<_> = c.trials.iter().collect();
    worst.sort_by(|a, b| b.max_m.total_cmp(&a.max_m));
    if !worst.is_empty() {
        let _ = writeln!(
            o,
            "{} trial pairs; largest deviations (strategy trial: rms m, max m, rms deg, first exceeded s):",
            c.trials.len()
        );
        for t in worst.iter().take(5) {
            let _ = writeln!(
                o,
                "  {} {}: {:.4}, {:.4}, {:.2}, {}",
                geomimic::compare::strategy_label(t.strategy),
                t.trial,
                t.rms_m,
                t.max_m,
                t.rms_deg,
                t.first_exceeded_s
                    .map_or("-".to_string(), |s| format!("{s:.2}"))
            );
            if let (Some(r), Some(m)) = (t.rms_joint_rad, t.max_joint_rad) {
                let _ = writeln!(o, "    joints: rms {r:.5} rad, max {m:.5} rad");
            }
        }
    }
    o
}

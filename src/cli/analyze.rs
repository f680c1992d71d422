//! `geomimic analyze ANALYSIS.toml... [--out DIR] [--force]` or
//! `geomimic analyze --recordings DIR... --stages K [--name N] [--staging gmm|phase]`: staging,
//! per-stage selection, references and precisions, written to `reports/<name>/analysis.json`
//! with the figures in `reports/<name>/figures/`.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use geomimic::select::Criterion;
use geomimic::skill::{AnalysisSettings, ReferenceFit, Staging, analyze};
use geomimic::store::write_file_atomic;

/// Arguments of `geomimic analyze`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Analysis files (`analyses/*.toml`), run in turn.
    analyses: Vec<PathBuf>,
    /// Recordings (files, folders or `folder/prefix*` patterns) instead of an analysis file.
    #[arg(long, conflicts_with = "analyses", num_args = 1..)]
    recordings: Vec<PathBuf>,
    /// Number of stages (with --recordings).
    #[arg(long, default_value_t = geomimic::skill::settings::DEFAULT_STAGES)]
    stages: usize,
    /// How stages are found (with --recordings): `gmm` (EM on phase and position) or `phase`
    /// (equal phase intervals).
    #[arg(long, default_value = "gmm", value_parser = super::parse_with::<Staging>)]
    staging: Staging,
    /// How each system's reference GMM is fitted (with --recordings): `phase` (the Gaussians
    /// of equal phase intervals, four per stage, without EM) or `em`.
    #[arg(long, default_value = "phase", value_parser = super::parse_with::<ReferenceFit>)]
    reference_fit: ReferenceFit,
    /// Report name (with --recordings; default: the first folder's name).
    #[arg(long)]
    name: Option<String>,
    /// Override the deciding criterion.
    #[arg(long, value_parser = super::parse_with::<Criterion>)]
    criterion: Option<Criterion>,
    /// Reports folder.
    #[arg(long, default_value = "reports")]
    out: PathBuf,
    /// Overwrite an existing report.
    #[arg(long)]
    force: bool,
    /// Also write the Rerun recording `<name>.rrd` (demonstrations, stages, references).
    #[arg(long)]
    rerun: bool,
    #[command(flatten)]
    live: super::LiveArgs,
}

/// The analyses to run: one per file, or one from `--recordings`.
fn settings(args: &Args) -> anyhow::Result<Vec<AnalysisSettings>> {
    let mut list = Vec::new();
    if args.analyses.is_empty() {
        list.push(from_recordings(args)?);
    }
    for p in &args.analyses {
        list.push(AnalysisSettings::from_file(p)?);
    }
    for s in &mut list {
        if let Some(c) = args.criterion {
            s.criterion = c;
        }
        s.validate()?;
    }
    let mut names: Vec<&str> = list.iter().map(|s| s.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        anyhow::bail!(
            "two analyses are named `{}`; their reports would collide",
            w[0]
        );
    }
    Ok(list)
}

fn from_recordings(args: &Args) -> anyhow::Result<AnalysisSettings> {
    let s = {
        {
            anyhow::ensure!(
                !args.recordings.is_empty(),
                "give an analysis file or --recordings"
            );
            // Default name: the folder given, or the folder of the first file.
            let first = &args.recordings[0];
            let folder = if first.is_dir() {
                Some(first.as_path())
            } else {
                first.parent()
            };
            let name = args.name.clone().unwrap_or_else(|| {
                folder
                    .and_then(|f| f.file_name())
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "analysis".into())
            });
            AnalysisSettings {
                stages: args.stages,
                staging: args.staging,
                reference_fit: args.reference_fit,
                ..AnalysisSettings::new(name, args.recordings.clone())
            }
        }
    };
    Ok(s)
}

/// Runs `geomimic analyze`: every analysis in turn, a progress line on a terminal.
pub fn run(args: Args) -> anyhow::Result<()> {
    let list = settings(&args)?;
    // Refuse before anything is written, not half-way through the list.
    if !args.force
        && let Some(p) = list
            .iter()
            .map(|s| args.out.join(&s.name).join("analysis.json"))
            .find(|p| p.exists())
    {
        anyhow::bail!("{}: already exists (use --force to overwrite)", p.display());
    }
    let live = args.live.viewer()?;
    use geomimic::jobs::Progress as _;
    let progress = super::progress::Progress::with_total("analyze", list.len());
    for s in &list {
        progress.step(&s.name);
        let summary = run_one(s, &args.out, args.force, args.rerun, live.as_ref())?;
        progress.clear();
        std::io::stdout().lock().write_all(summary.as_bytes())?;
    }
    progress.finish();
    Ok(())
}

/// One analysis: reads its takes, analyses them, writes the report; returns what to print.
fn run_one(
    s: &AnalysisSettings,
    out: &Path,
    force: bool,
    rerun: bool,
    live: Option<&geomimic::report::rrd::LiveViewer>,
) -> anyhow::Result<String> {
    use std::fmt::Write as _;
    let (analysis, takes) = analyze(s).with_context(|| format!("analysis `{}`", s.name))?;
    if let Some(v) = live {
        geomimic::jobs::report::stream_analysis(v, &analysis, &takes)?;
    }
    let dir = out.join(&s.name);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let out = dir.join("analysis.json");
    write_file_atomic(&out, &analysis.to_json()?, force)?;
    let figures = geomimic::jobs::report::analysis_figures(&dir, &analysis, &takes)?;
    let rrd = if rerun {
        Some(geomimic::jobs::report::write_rrd(
            &dir,
            &analysis,
            &takes,
            &[],
            force,
        )?)
    } else {
        None
    };
    let mut o = String::new();
    writeln!(
        o,
        "{}: {} takes, {} stages, criterion `{}`",
        s.name,
        takes.len(),
        analysis.stages.len(),
        analysis.criterion.name()
    )?;
    writeln!(
        o,
        "{:<6} {:>13} {:>8}  {:<15} {:<15} {:<15} unreliable (mean not converged)",
        "stage", "phase", "samples", "selected", "metric", "paper"
    )?;
    for st in &analysis.stages {
        let cells = geomimic::report::bundle::stage_cells(st);
        writeln!(
            o,
            "{:<6} {:>5.2}..{:<5.2} {:>8}  {:<15} {:<15} {:<15} {}",
            st.index,
            st.phase_range[0],
            st.phase_range[1],
            st.samples,
            st.selected.name(),
            st.metric_winner.name(),
            st.paper_winner.name(),
            cells[6]
        )?;
    }
    let unsettled: Vec<String> = analysis
        .references
        .iter()
        .filter_map(|r| {
            let em = r.em.as_ref()?;
            (em.status == geomimic::stats::EmStatus::MaxIterations)
                .then(|| format!("{} ({} iterations)", r.system.name(), em.iterations))
        })
        .collect();
    if !unsettled.is_empty() {
        writeln!(
            o,
            "references whose EM did not settle (each is regressed from its last iterate): {}",
            unsettled.join(", ")
        )?;
    }
    writeln!(o, "{}", out.display())?;
    for f in figures.iter().chain(&rrd) {
        writeln!(o, "{}", f.display())?;
    }
    Ok(o)
}

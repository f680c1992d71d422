//! `geomimic run [ANALYSIS...] [--trials N] [--seed N] [--controller C] [--record R]
//! [--out DIR] [--force] [--open]`: the main job. For each analysis (default: every
//! `analyses/*.toml`) it analyses the recordings, replays every strategy and writes the bundle
//! `reports/<name>/` (DESIGN "Report bundles"); then `reports/index.html` linking every bundle.
//!
//! A bundle is built in a hidden folder beside its final place and moved there when complete,
//! so an interrupted run leaves the previous bundle as it was.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;
use geomimic::metrics::{self, Metrics, Provenance, Timings, TrialMetrics};
use geomimic::replay::sweep::{Controller, Record, SweepPlan, strategies};
use geomimic::replay::{Placement, TrialSettings};
use geomimic::report::bundle;
use geomimic::skill::{AnalysisSettings, analyze_takes};
use geomimic::store::write_file_atomic;

/// Arguments of `geomimic run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Analysis files (default: every `analyses/*.toml`, in name order).
    analyses: Vec<PathBuf>,
    /// Trials per strategy.
    #[arg(long, default_value_t = 50)]
    trials: usize,
    /// Seed of the trials' starts.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// `impedance` or `ilqr` (see `geomimic replay`).
    #[arg(long, default_value_t = Controller::default(), value_parser = super::parse_with::<Controller>)]
    controller: Controller,
    /// Which trials are written to `runs/` (and drawn in the figures and the `.rrd`): `all`,
    /// `first:N` or `none`.
    #[arg(long, default_value_t = Record::default(), value_parser = super::parse_with::<Record>)]
    record: Record,
    /// The controllers' settings as TOML (see `geomimic replay --settings`).
    #[arg(long)]
    settings: Option<PathBuf>,
    /// Where the object stands and where the robot starts: `upright` (upright in reach, the
    /// robot at the IK solution of the drawn start; the default of the settings), `home` (the
    /// robot at home, the object at `FK(home) start^-1`) or `workspace` (the robot at home,
    /// the object upright anywhere in the workspace; the paper's real-robot protocol).
    #[arg(long, value_parser = super::parse_with::<Placement>)]
    placement: Option<Placement>,
    /// The reports folder.
    #[arg(long, default_value = "reports")]
    out: PathBuf,
    /// Replace existing bundles.
    #[arg(long)]
    force: bool,
    /// Open `reports/index.html` in the desktop's browser when done.
    #[arg(long)]
    open: bool,
    /// A lean bundle for a committed regression baseline: no figures and no `.rrd` (the
    /// pages, tables, `analysis.json`, `metrics.json` and runs that `compare` reads).
    #[arg(long)]
    lean: bool,
}

/// The analyses of `analyses/` when none is given, sorted by file name.
fn default_analyses() -> anyhow::Result<Vec<PathBuf>> {
    let dir = Path::new("analyses");
    let mut list: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| {
            format!(
                "{}: cannot list the default analyses (run from the repository, or name the \
                 analysis files)",
                dir.display()
            )
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    list.sort();
    anyhow::ensure!(!list.is_empty(), "{}: no *.toml analyses", dir.display());
    Ok(list)
}

/// The command as typed, with the program named `geomimic` (not the binary's path, which
/// differs between builds).
fn command_line() -> String {
    let mut parts = vec!["geomimic".to_string()];
    for a in std::env::args().skip(1) {
        if a.is_empty() || a.contains(|c: char| c.is_whitespace() || c == '\'' || c == '"') {
            parts.push(format!("'{}'", a.replace('\'', "'\\''")));
        } else {
            parts.push(a);
        }
    }
    parts.join(" ")
}

/// Runs `geomimic run`.
pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.trials >= 1, "--trials must be at least 1, got 0");
    let files = if args.analyses.is_empty() {
        default_analyses()?
    } else {
        args.analyses.clone()
    };
    let mut list = Vec::new();
    for f in &files {
        let s = AnalysisSettings::from_file(f)?;
        s.validate()
            .with_context(|| format!("{}: invalid analysis", f.display()))?;
        list.push((f.clone(), s));
    }
    let mut names: Vec<&str> = list.iter().map(|(_, s)| s.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        anyhow::bail!(
            "two analyses are named `{}`; their bundles would collide",
            w[0]
        );
    }
    // Refuse before anything runs.
    if !args.force
        && let Some(d) = list
            .iter()
            .map(|(_, s)| args.out.join(&s.name))
            .find(|d| d.exists())
    {
        anyhow::bail!(
            "{}: already exists (use --force to replace it)",
            d.display()
        );
    }
    let mut settings = match &args.settings {
        Some(p) => TrialSettings::from_file(p)?,
        None => TrialSettings::default(),
    };
    if let Some(p) = args.placement {
        settings.placement = p;
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    // The work: one step per analysis and one per trial of each strategy (optimal and every
    // candidate of the recordings' dimension, read from the first recording's metadata).
    let mut total = 0;
    for (_, s) in &list {
        let first = geomimic::store::expand_recordings(&s.recordings)?;
        let dimension = match first.first() {
            Some(f) => geomimic::store::read_take(f)?
                .meta
                .map_or(3, |m| m.dimension()),
            None => 3,
        };
        let systems = s.candidates.as_ref().map_or(
            geomimic::coords::System::candidates(dimension).len(),
            Vec::len,
        );
        total += 1 + (systems + 1) * args.trials;
    }
    let progress = Mutex::new(super::progress::Progress::new("run", total));
    let command = command_line();
    let mut printed = String::new();
    for (file, s) in &list {
        printed.push_str(&run_one(&Job {
            file,
            s,
            settings: &settings,
            args: &args,
            command: &command,
            progress: &progress,
        })?);
    }
    let index = super::report::write_reports_index(&args.out)?;
    if let Ok(p) = progress.into_inner() {
        p.finish();
    }
    let mut o = std::io::stdout().lock();
    o.write_all(printed.as_bytes())?;
    writeln!(o, "{}", index.display())?;
    if args.open {
        open(&index);
    }
    Ok(())
}

/// Opens a page in the desktop's browser; says so when it cannot.
fn open(page: &Path) {
    let opener = if cfg!(target_os = "macos") {
        "open"
    } else {
        "xdg-open"
    };
    if let Err(e) = std::process::Command::new(opener).arg(page).spawn() {
        eprintln!(
            "cannot open {} with {opener} ({e}); open it in a browser",
            page.display()
        );
    }
}

/// One analysis of a run and what every analysis shares.
struct Job<'a> {
    /// The analysis file.
    file: &'a Path,
    /// Its settings.
    s: &'a AnalysisSettings,
    /// The controllers' settings.
    settings: &'a TrialSettings,
    /// The command line.
    args: &'a Args,
    /// The command as typed.
    command: &'a str,
    /// The progress line over the whole run.
    progress: &'a Mutex<super::progress::Progress>,
}

/// One analysis: analyse, replay, record, write the pages; returns its summary lines.
fn run_one(job: &Job<'_>) -> anyhow::Result<String> {
    use std::fmt::Write as _;
    let (s, args) = (job.s, job.args);
    if let Ok(mut p) = job.progress.lock() {
        p.step(&s.name);
    }
    let dest = args.out.join(&s.name);
    let staging = geomimic::store::temporary(&dest);
    if staging.exists() {
        std::fs::remove_dir_all(&staging)
            .with_context(|| format!("removing {}", staging.display()))?;
    }
    std::fs::create_dir_all(&staging).with_context(|| format!("creating {}", staging.display()))?;
    let built = build(job, &staging);
    let summary = match built {
        Ok(summary) => summary,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e.context(format!("analysis `{}` ({})", s.name, job.file.display())));
        }
    };
    // Swap the finished bundle into place; the old one goes only once the new one is there.
    let old = args
        .out
        .join(format!(".{}.{}.old", s.name, std::process::id()));
    if dest.exists() {
        std::fs::rename(&dest, &old).with_context(|| format!("moving {} aside", dest.display()))?;
    }
    std::fs::rename(&staging, &dest)
        .with_context(|| format!("moving {} to {}", staging.display(), dest.display()))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).with_context(|| format!("removing {}", old.display()))?;
    }
    let mut o = String::new();
    writeln!(o, "{}: {}", s.name, summary)?;
    writeln!(o, "{}", dest.join("index.html").display())?;
    Ok(o)
}

/// Builds the bundle of one analysis in `dir`; returns the headline.
fn build(job: &Job<'_>, dir: &Path) -> anyhow::Result<String> {
    let (file, s, args, progress) = (job.file, job.s, job.args, job.progress);
    let t0 = Instant::now();
    let recordings = geomimic::store::expand_recordings(&s.recordings)?;
    let takes = recordings
        .iter()
        .map(|f| geomimic::skill::TakeData::read(f))
        .collect::<geomimic::Result<Vec<_>>>()?;
    let skill = analyze_takes(s, &takes)?;
    let hashes = metrics::recording_hashes(&recordings)?;
    write_file_atomic(&dir.join("analysis.json"), &skill.to_json()?, false)?;
    let mut files = if args.lean {
        Vec::new()
    } else {
        super::report::analysis_figures(dir, &skill, &takes)?
    };
    let tables = dir.join("tables");
    std::fs::create_dir_all(&tables).with_context(|| format!("creating {}", tables.display()))?;
    write_file_atomic(
        &tables.join("determinants.csv"),
        bundle::determinants_csv(&skill).as_bytes(),
        false,
    )?;
    let analyze_s = t0.elapsed().as_secs_f64();

    let t1 = Instant::now();
    let plan = SweepPlan {
        strategies: strategies(&skill, "all")?,
        trials: args.trials,
        seed: args.seed,
        controller: args.controller,
        perturbations: Vec::new(),
        shard: None,
        settings: job.settings.clone(),
    };
    plan.validate()?;
    let options = super::replay::Options {
        record: args.record,
        force: false,
        perturb: &[],
        figures: !args.lean,
    };
    let (summary, _, figures) =
        super::replay::run_one(&skill, &takes, file, dir, &plan, &options, progress)?;
    files.extend(figures);
    files.sort();
    files.dedup();
    if !args.lean {
        super::report::write_rrd(dir, &skill, &takes, true, false)?;
    }
    let replay_s = t1.elapsed().as_secs_f64();

    let metrics = Metrics::new(
        &skill,
        summary.success,
        TrialMetrics {
            per_strategy: args.trials,
            seed: args.seed,
            controller: args.controller.name().into(),
        },
        Timings {
            analyze: (analyze_s * 1e3).round() / 1e3,
            replay: (replay_s * 1e3).round() / 1e3,
        },
        Provenance {
            geomimic: env!("CARGO_PKG_VERSION").into(),
            command: job.command.into(),
            analysis: metrics::normalise(file)
                .to_string_lossy()
                .replace('\\', "/"),
            recordings: hashes,
        },
    );
    write_file_atomic(&dir.join("metrics.json"), &metrics.to_json()?, false)?;
    super::report::write_pages(dir, &files)?;
    let systems: Vec<&str> = metrics.stages.iter().map(|s| s.selected.as_str()).collect();
    let count = |c: Option<&geomimic::replay::sweep::SuccessCount>| {
        c.map_or("-".to_string(), |c| {
            format!("{} {}/{}", c.strategy, c.successes, c.trials)
        })
    };
    Ok(format!(
        "{}; {}, best single system {}",
        systems.join(" -> "),
        count(metrics.optimal()),
        count(metrics.best_single())
    ))
}

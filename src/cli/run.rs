//! `geomimic run [ANALYSIS...] [--trials N] [--seed N] [--controller C] [--record R]
//! [--out DIR] [--force] [--open]`: the main job. For each analysis (default: every
//! `analyses/*.toml`) it analyses the recordings, replays every strategy and writes the bundle
//! `reports/<name>/` (DESIGN "Report bundles"); then `reports/index.html` linking every bundle.
//!
//! A bundle is built in a hidden folder beside its final place and moved there when complete,
//! so an interrupted run leaves the previous bundle as it was.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use geomimic::jobs::bundle::BundleJob;
use geomimic::metrics::Metrics;
use geomimic::replay::Placement;
use geomimic::replay::sweep::{Controller, Record, SuccessCount};

/// Arguments of `geomimic run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Analysis files (default: every `analyses/*.toml`, in name order).
    analyses: Vec<PathBuf>,
    /// Trials per strategy.
    #[arg(long, default_value_t = geomimic::replay::sweep::PAPER_TRIALS)]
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
    /// Also write each recorded run as a ROS 2 bag, `ros2/<strategy>/trial-<k>.mcap` (see
    /// `geomimic export --ros2`).
    #[arg(long)]
    ros2: bool,
    #[command(flatten)]
    live: super::LiveArgs,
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
    let job = BundleJob {
        analyses: args.analyses,
        trials: args.trials,
        seed: args.seed,
        controller: args.controller,
        record: args.record,
        settings: args.settings,
        placement: args.placement,
        out: args.out,
        force: args.force,
        lean: args.lean,
        command: command_line(),
        live: args.live.viewer()?,
        ros2: args.ros2,
    };
    let progress = super::progress::Progress::new("run");
    let done =
        geomimic::jobs::bundle::run(&job, &progress).map_err(|e| super::as_flag(e, &["trials"]))?;
    progress.finish();
    let mut o = std::io::stdout().lock();
    for b in &done.bundles {
        writeln!(o, "{}: {}", b.name, headline(&b.metrics))?;
        writeln!(o, "{}", b.dir.join("index.html").display())?;
    }
    writeln!(o, "{}", done.index.display())?;
    if args.open {
        open(&done.index);
    }
    Ok(())
}

/// A bundle in one line: its stages' systems, the optimal strategy's count and the best
/// single system's.
fn headline(m: &Metrics) -> String {
    let systems: Vec<&str> = m.stages.iter().map(|s| s.selected.name()).collect();
    let count = |c: Option<&SuccessCount>| {
        c.map_or("-".to_string(), |c| {
            format!("{} {}/{}", c.strategy, c.successes, c.trials)
        })
    };
    format!(
        "{}; {}, best single system {}",
        systems.join(" -> "),
        count(m.optimal()),
        count(m.best_single())
    )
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

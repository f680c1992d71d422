//! Command-line definitions and one module per subcommand. anyhow is used only here.

mod analyze;
mod compare;
mod export;
mod generate;
mod guide;
mod ingest;
mod inspect;
mod merge;
mod plan;
mod progress;
mod reach;
mod replay;
mod report;
mod robot;
mod run;
mod select;
mod sweep;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// geomimic: learn manipulation skills that respect the task's geometry from a few
/// demonstrations.
#[derive(Debug, Parser)]
#[command(name = "geomimic", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Select the coordinate system that explains a set of poses best (paper eq. 11).
    Select(select::Args),
    /// Turn demonstrations into recordings (one MCAP file per take).
    Ingest(ingest::Args),
    /// Write the bundled synthetic datasets (seeded demonstrations following the paper).
    Generate(generate::Args),
    /// Write a recording's topic as a CSV or Parquet table.
    Export(export::Args),
    /// Describe MCAP files: channels, schemas, counts, time ranges, metadata, damage.
    Inspect(inspect::Args),
    /// Stages, per-stage coordinate systems, references and precisions of demonstrations.
    Analyze(analyze::Args),
    /// Point-mass reaching on the candidate systems' manifolds (manifold LQR, Fig. 4-5).
    Reach(reach::Args),
    /// The open-loop kinematic iLQR plan of a skill on the robot (App. A.6-A.7).
    Plan(plan::Args),
    /// Closed-loop trials of a skill's strategies on the robot, judged for success (Table 4).
    Replay(replay::Args),
    /// Shared control with adaptive virtual guides: a simulated operator drags the arm between
    /// objects (paper Sec. 5.6, Fig. 19).
    Guide(guide::Args),
    /// The main job: analyse, replay every strategy and write the report bundles.
    Run(run::Args),
    /// Rebuild a bundle's figures and pages from what is on disk.
    Report(report::Args),
    /// Compare two report bundles; exit 0 within tolerance, 1 on a regression, 2 on trouble.
    Compare(compare::Args),
    /// Every strategy and trial of a replay, once per cell of a grid of trial settings.
    Sweep(sweep::Args),
    /// Join the shards of a replay sweep (`replay --shard I/N`) into one result.
    Merge(merge::Args),
    /// Forward kinematics and description of the robot (the built-in Panda or a URDF).
    Robot(robot::Args),
}

/// Lets every numeric option of `cmd` and its subcommands take values that start with `-`.
/// clap's `allow_negative_numbers` is not enough: `-1.2,0.3` (a list) is not a number.
fn negative_values(cmd: clap::Command) -> clap::Command {
    use std::any::TypeId;
    let numeric = [
        TypeId::of::<f64>(),
        TypeId::of::<f32>(),
        TypeId::of::<i64>(),
        TypeId::of::<i32>(),
        TypeId::of::<u64>(),
        TypeId::of::<u32>(),
        TypeId::of::<usize>(),
    ];
    cmd.mut_args(|a| {
        let takes_number = !a.is_positional()
            && a.get_action().takes_values()
            && numeric.iter().any(|t| a.get_value_parser().type_id() == *t);
        if takes_number {
            a.allow_hyphen_values(true)
        } else {
            a
        }
    })
    .mut_subcommands(negative_values)
}

/// A clap value parser for the library's `FromStr` types: their error's message.
fn parse_with<T: std::str::FromStr<Err = geomimic::Error>>(s: &str) -> Result<T, String> {
    s.parse().map_err(|e: geomimic::Error| e.to_string())
}

/// A library error about one of a job's settings given as a flag, named as that flag:
/// `--trials: invalid setting `trials`: ...`.
fn as_flag(e: geomimic::Error, flags: &[&str]) -> anyhow::Error {
    match &e {
        geomimic::Error::Settings(geomimic::error::SettingsError::Invalid { field, .. })
            if flags.contains(field) =>
        {
            let flag = format!("--{field}");
            anyhow::Error::new(e).context(flag)
        }
        _ => e.into(),
    }
}

/// A skill from an analysis file (analysed first) or a stored `analysis.json`.
fn load_skill(path: &std::path::Path) -> anyhow::Result<geomimic::skill::Skill> {
    Ok(geomimic::jobs::load_skill_and_takes(path)?.0)
}

impl Cli {
    /// Parses the process's arguments (exiting with clap's message and status 2 on a usage
    /// error). Every option whose value is a number or a list of numbers also takes a value
    /// that starts with `-`, in both spellings: `--q -1.2,0.3` and `--q=-1.2,0.3`.
    pub fn parse_args() -> Self {
        let matches = negative_values(Self::command()).get_matches();
        Self::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
    }

    /// The exit status of an error of this command: 2 for `compare` (like diff), else 1.
    pub fn error_status(&self) -> u8 {
        match self.command {
            Command::Compare(_) => 2,
            _ => 1,
        }
    }
}

/// Runs the parsed command; returns its exit status (0, or 1 for a regression found by
/// `compare`).
pub fn run(cli: Cli) -> anyhow::Result<u8> {
    let done = match cli.command {
        Command::Compare(args) => return compare::run(args),
        Command::Select(args) => select::run(args),
        Command::Robot(args) => robot::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Ingest(args) => ingest::run(args),
        Command::Export(args) => export::run(args),
        Command::Generate(args) => generate::run(args),
        Command::Analyze(args) => analyze::run(args),
        Command::Reach(args) => reach::run(args),
        Command::Plan(args) => plan::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Guide(args) => guide::run(args),
        Command::Merge(args) => merge::run(args),
        Command::Run(args) => run::run(args),
        Command::Report(args) => report::run(args),
    };
    done.map(|()| 0)
}

/// `--connect [URL]` and `--spawn`: stream the recordings to a Rerun viewer while the work runs.
#[derive(Debug, clap::Args)]
pub struct LiveArgs {
    /// Stream the recordings to a running Rerun viewer or server while the work runs
    /// (without URL: rerun+http://127.0.0.1:9876/proxy, where `rerun` listens).
    #[arg(
        long,
        value_name = "URL",
        num_args = 0..=1,
        default_missing_value = geomimic::report::rrd::LiveViewer::DEFAULT_URL
    )]
    connect: Option<String>,
    /// Start the `rerun` viewer found on PATH and stream the recordings to it.
    #[arg(long, conflicts_with = "connect")]
    spawn: bool,
}

impl LiveArgs {
    /// The viewer to stream to. A malformed URL is an error, before any work; a viewer that
    /// does not listen (or cannot be started) is one warning, and the work goes on without it.
    pub fn viewer(&self) -> anyhow::Result<Option<geomimic::report::rrd::LiveViewer>> {
        use geomimic::report::rrd::LiveViewer;
        let viewer = match (&self.connect, self.spawn) {
            (Some(url), _) => LiveViewer::parse(url)?,
            (None, true) => match LiveViewer::spawn() {
                Ok(v) => v,
                Err(e) => {
                    eprintln!("warning: {e}; going on without a viewer");
                    return Ok(None);
                }
            },
            (None, false) => return Ok(None),
        };
        if viewer.listening() {
            Ok(Some(viewer))
        } else {
            eprintln!(
                "warning: no Rerun viewer listens at {}; going on without streaming",
                viewer.url()
            );
            Ok(None)
        }
    }
}

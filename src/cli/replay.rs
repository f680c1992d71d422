//! `geomimic replay ANALYSIS... [--strategies all|optimal,cartesian,...] [--trials 50]
//! [--seed N] [--controller impedance|ilqr] [--perturb SPEC]... [--record all|first:N|none]
//! [--shard I/N] [--out DIR] [--force] [--json]`: closed-loop trials of every strategy (paper
//! Table 4), judged by DESIGN's criteria, written as tables and robot runs.

use std::io::Write as _;
use std::path::PathBuf;

use geomimic::jobs::replay::{ReplayJob, SweepOutcome, replay};
use geomimic::replay::Placement;
use geomimic::replay::sweep::{Controller, Record, Shard};

/// Arguments of `geomimic replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Analysis files (`analyses/*.toml`, analysed first) or stored `analysis.json` files.
    #[arg(required = true)]
    analyses: Vec<PathBuf>,
    /// `all` (optimal and every candidate system) or a comma-separated list.
    #[arg(long, default_value = "all")]
    strategies: String,
    /// Trials per strategy.
    #[arg(long, default_value_t = geomimic::replay::sweep::PAPER_TRIALS)]
    trials: usize,
    /// Seed of the trials' starts (trial k draws from its own stream of this seed).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// `impedance` (phase-driven LQR command, Cartesian impedance, DLS) or `ilqr` (the
    /// open-loop kinematic plan).
    #[arg(long, default_value_t = Controller::default(), value_parser = super::parse_with::<Controller>)]
    controller: Controller,
    /// A push on the end effector: `t=1.2,duration=0.3,force=0,20,0[,tx,ty,tz],frame=object`
    /// (N, N m, object axes); repeatable. Each trial also runs unperturbed as its twin.
    #[arg(long, allow_hyphen_values = true)]
    perturb: Vec<String>,
    /// Which trials are written to `runs/`: `all`, `first:N` or `none`.
    #[arg(long, default_value_t = Record::default(), value_parser = super::parse_with::<Record>)]
    record: Record,
    /// Run only the trials k with k mod N = I and write a partial result for `geomimic merge`.
    #[arg(long, value_parser = super::parse_with::<Shard>)]
    shard: Option<Shard>,
    /// The controllers' settings: a TOML file with `[tracking]`, `[impedance]` and `[phase]`
    /// sections and `timeout`, `settle_linear_speed`, `settle_angular_speed` (defaults for
    /// anything left out; see `TrialSettings`).
    #[arg(long)]
    settings: Option<PathBuf>,
    /// Where the object stands and where the robot starts: `upright` (upright in reach, the
    /// robot at the IK solution of the drawn start; the default of the settings), `home` (the
    /// robot at home, the object at `FK(home) start^-1`) or `workspace` (the robot at home,
    /// the object upright anywhere in the workspace; the paper's real-robot protocol).
    #[arg(long, value_parser = super::parse_with::<Placement>)]
    placement: Option<Placement>,
    /// The bundle folder (default `reports/<name>`); with several analyses, `DIR/<name>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite existing tables and runs.
    #[arg(long)]
    force: bool,
    /// Print the results as JSON.
    #[arg(long)]
    json: bool,
    /// Also write the Rerun recording `<name>.rrd` with the recorded trials.
    #[arg(long)]
    rerun: bool,
    /// Also write each recorded run as a ROS 2 bag, `ros2/<strategy>/trial-<k>.mcap` (see
    /// `geomimic export --ros2`).
    #[arg(long)]
    ros2: bool,
    #[command(flatten)]
    live: super::LiveArgs,
}

/// Runs `geomimic replay`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let job = ReplayJob {
        analyses: args.analyses,
        strategies: args.strategies,
        trials: args.trials,
        seed: args.seed,
        controller: args.controller,
        perturb: args.perturb,
        record: args.record,
        shard: args.shard,
        settings: args.settings,
        placement: args.placement,
        out: args.out,
        force: args.force,
        rerun: args.rerun,
        live: args.live.viewer()?,
        ros2: args.ros2,
    };
    let progress = super::progress::Progress::new("replay");
    let outcomes = replay(&job, &progress)
        .map_err(|e| super::as_flag(e, &["trials", "perturb", "strategies"]))?;
    progress.finish();
    let mut o = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut o, &outcomes)?;
        writeln!(o)?;
    } else {
        for outcome in &outcomes {
            o.write_all(table(outcome).as_bytes())?;
        }
    }
    Ok(())
}

/// A sweep as printed: its settings, Table 4's row of counts and the files written.
pub(super) fn table(s: &SweepOutcome) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{}: {} trials per strategy, seed {}, controller `{}`{}{}",
        s.name,
        s.trials_per_strategy,
        s.seed,
        s.controller,
        if s.perturbed { ", perturbed" } else { "" },
        s.shard.map(|s| format!(", shard {s}")).unwrap_or_default()
    );
    let names: Vec<&str> = s.success.iter().map(|c| c.strategy.name()).collect();
    let width = names.iter().map(|n| n.len()).max().unwrap_or(7).max(7);
    let header: Vec<String> = names.iter().map(|n| format!("{n:>width$}")).collect();
    let _ = writeln!(o, "{}", header.join("  "));
    let cells: Vec<String> = s
        .success
        .iter()
        .map(|c| format!("{:>width$}", format!("{}/{}", c.successes, c.trials)))
        .collect();
    let _ = writeln!(o, "{}", cells.join("  "));
    for f in &s.files {
        let _ = writeln!(o, "{}", f.display());
    }
    o
}

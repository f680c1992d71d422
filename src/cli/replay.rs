//! `geomimic replay ANALYSIS... [--strategies all|optimal,cartesian,...] [--trials 50]
//! [--seed N] [--controller impedance|ilqr] [--perturb SPEC]... [--record all|first:N|none]
//! [--shard I/N] [--out DIR] [--force] [--json]`: closed-loop trials of every strategy (paper
//! Table 4), judged by DESIGN's criteria, written as tables and robot runs.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;
use geomimic::replay::record::{TrialInfo, write_trial_run};
use geomimic::replay::sweep::{
    Controller, Record, Shard, SuccessCount, SweepPlan, SweepTrial, parse_perturbation, run_path,
    run_sweep, strategies, success_counts, success_csv, trial_row, trials_csv,
};
use geomimic::replay::{Perturbation, Placement, TrialSettings};
use geomimic::robot::{PANDA_HOME, PLANAR_HOME, Robot};
use geomimic::skill::{Skill, TakeData};
use geomimic::store::write_file_atomic;
use serde::{Deserialize, Serialize};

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
    #[arg(long, default_value_t = 50)]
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
}

/// `shard.json`: what a shard ran, so that `geomimic merge` can check that its shards belong
/// together and are complete.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardManifest {
    /// The analysis.
    pub analysis: String,
    /// `I/N`.
    pub shard: String,
    /// The strategies in column order.
    pub strategies: Vec<String>,
    /// Trials per strategy (of the whole sweep).
    pub trials: usize,
    /// The sweep's seed.
    pub seed: u64,
    /// The controller.
    pub controller: String,
    /// The `--perturb` specifications.
    pub perturb: Vec<String>,
    /// The `--record` policy.
    pub record: String,
    /// The trial settings used, as JSON.
    pub settings: serde_json::Value,
    /// The analysis as given to `replay` (an analysis file or `analysis.json`): `merge` reads
    /// it again to draw the figures.
    pub input: PathBuf,
}

/// The file name of a shard's manifest.
pub const SHARD_MANIFEST: &str = "shard.json";

/// What `run_one` needs of the command line beyond the plan.
pub(super) struct Options<'a> {
    /// Which trials are written to `runs/`.
    pub record: Record,
    /// Overwrite existing files.
    pub force: bool,
    /// The `--perturb` specifications as given (for the shard manifest).
    pub perturb: &'a [String],
    /// Whether to draw the replay figures.
    pub figures: bool,
}

/// The summary of one analysis' sweep (`--json`).
#[derive(Serialize)]
pub(super) struct AnalysisJson {
    name: String,
    controller: &'static str,
    seed: u64,
    trials_per_strategy: usize,
    shard: Option<String>,
    out: String,
    pub success: Vec<SuccessCount>,
}

/// The robot of a skill and its home.
pub(super) fn robot_for(skill: &Skill) -> anyhow::Result<(Robot, Vec<f64>)> {
    Ok(if skill.dimension == 2 {
        (Robot::planar_arm()?, PLANAR_HOME.to_vec())
    } else {
        (Robot::panda()?, PANDA_HOME.to_vec())
    })
}

/// Runs `geomimic replay`.
pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.trials >= 1, "--trials must be at least 1, got 0");
    let perturbations: Vec<Perturbation> = args
        .perturb
        .iter()
        .map(|p| parse_perturbation(p).with_context(|| format!("--perturb {p}")))
        .collect::<anyhow::Result<_>>()?;
    let loaded: Vec<(Skill, Vec<TakeData>)> = args
        .analyses
        .iter()
        .map(|p| super::load_skill_and_takes(p).with_context(|| p.display().to_string()))
        .collect::<anyhow::Result<_>>()?;
    let skills: Vec<&Skill> = loaded.iter().map(|(s, _)| s).collect();
    let mut settings = match &args.settings {
        Some(p) => TrialSettings::from_file(p)?,
        None => TrialSettings::default(),
    };
    if let Some(p) = args.placement {
        settings.placement = p;
    }
    let several = skills.len() > 1;
    let dirs: Vec<PathBuf> = skills
        .iter()
        .map(|s| match &args.out {
            Some(d) if several => d.join(&s.name),
            Some(d) => d.clone(),
            None => Path::new("reports").join(&s.name),
        })
        .collect();
    let mut plans = Vec::new();
    for (skill, dir) in skills.iter().copied().zip(&dirs) {
        let plan = SweepPlan {
            strategies: strategies(skill, &args.strategies)
                .with_context(|| format!("--strategies for `{}`", skill.name))?,
            trials: args.trials,
            seed: args.seed,
            controller: args.controller,
            perturbations: perturbations.clone(),
            shard: args.shard,
            settings: settings.clone(),
        };
        plan.validate()?;
        // Refuse before anything runs, not after an hour of trials.
        if !args.force {
            let rrd = args.rerun.then(|| dir.join(format!("{}.rrd", skill.name)));
            for p in [
                dir.join("tables/trials.csv"),
                dir.join("runs"),
                dir.join("figures/replay.svg"),
            ]
            .into_iter()
            .chain(rrd)
            {
                anyhow::ensure!(
                    !p.exists(),
                    "{}: already exists (use --force to overwrite)",
                    p.display()
                );
            }
        }
        plans.push(plan);
    }
    // With --force the result is replaced as a whole: runs of an earlier sweep that this one
    // does not record would otherwise stay and be drawn.
    if args.force {
        for dir in &dirs {
            let runs = dir.join("runs");
            if runs.exists() {
                std::fs::remove_dir_all(&runs)
                    .with_context(|| format!("removing {}", runs.display()))?;
            }
            for f in ["replay", "perturbation"] {
                for ext in ["svg", "png"] {
                    let p = dir.join(format!("figures/{f}.{ext}"));
                    if p.exists() {
                        std::fs::remove_file(&p)
                            .with_context(|| format!("removing {}", p.display()))?;
                    }
                }
            }
        }
    }
    let total: usize = plans.iter().map(|p| p.jobs().len()).sum();
    let progress = Mutex::new(super::progress::Progress::new("replay", total));
    let mut summaries = Vec::new();
    let mut text = String::new();
    for (((skill, takes), dir), (plan, input)) in loaded
        .iter()
        .zip(&dirs)
        .zip(plans.iter().zip(&args.analyses))
    {
        let options = Options {
            record: args.record,
            force: args.force,
            perturb: &args.perturb,
            figures: true,
        };
        let (summary, mut printed, _) =
            run_one(skill, takes, input, dir, plan, &options, &progress)?;
        if args.rerun {
            let rrd = super::report::write_rrd(dir, skill, takes, true, args.force)?;
            printed.push_str(&format!("{}\n", rrd.display()));
        }
        summaries.push(summary);
        text.push_str(&printed);
    }
    if let Ok(p) = progress.into_inner() {
        p.finish();
    }
    let mut o = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut o, &summaries)?;
        writeln!(o)?;
    } else {
        o.write_all(text.as_bytes())?;
    }
    Ok(())
}

/// One analysis: its sweep, runs, tables and (for a shard) manifest; returns the summary and
/// what to print.
pub(super) fn run_one(
    skill: &Skill,
    takes: &[TakeData],
    input: &Path,
    dir: &Path,
    plan: &SweepPlan,
    args: &Options<'_>,
    progress: &Mutex<super::progress::Progress>,
) -> anyhow::Result<(AnalysisJson, String, Vec<PathBuf>)> {
    use std::fmt::Write as _;
    let (robot, home) = robot_for(skill)?;
    let chain = robot.chain(robot.default_frame())?;
    let perturbed = !plan.perturbations.is_empty();
    let rows = run_sweep(skill, &chain, &home, plan, |t: SweepTrial| {
        let mut run = String::new();
        if args.record.includes(t.trial) {
            let info = TrialInfo {
                analysis: &skill.name,
                strategy: t.strategy,
                trial: t.trial,
                seed: t.seed,
                controller: plan.controller,
                perturbed,
            };
            run = run_path(t.strategy, t.trial, false);
            let path = dir.join(&run);
            create_parent(&path)?;
            write_trial_run(&path, skill, &robot, &chain, &info, &t.run, args.force)?;
            if let Some(twin) = &t.twin {
                let path = dir.join(run_path(t.strategy, t.trial, true));
                let info = TrialInfo {
                    perturbed: false,
                    ..info
                };
                write_trial_run(&path, skill, &robot, &chain, &info, twin, args.force)?;
            }
        }
        if let Ok(mut p) = progress.lock() {
            p.step(&skill.name);
        }
        Ok((t.strategy.name(), t.verdict().success, trial_row(&t, &run)))
    })
    .with_context(|| format!("replaying `{}`", skill.name))?;
    let order: Vec<&str> = plan.strategies.iter().map(|s| s.name()).collect();
    let outcomes: Vec<(&str, bool)> = rows.iter().map(|(s, ok, _)| (*s, *ok)).collect();
    let lines: Vec<&str> = rows.iter().map(|(_, _, l)| l.as_str()).collect();
    let tables = dir.join("tables");
    std::fs::create_dir_all(&tables).with_context(|| format!("creating {}", tables.display()))?;
    let counts = success_counts(&order, &outcomes);
    let success = success_csv(&counts);
    write_file_atomic(&tables.join("success.csv"), success.as_bytes(), args.force)?;
    write_file_atomic(
        &tables.join("trials.csv"),
        trials_csv(&lines).as_bytes(),
        args.force,
    )?;
    if let Some(shard) = plan.shard {
        let manifest = ShardManifest {
            analysis: skill.name.clone(),
            shard: shard.to_string(),
            strategies: order.iter().map(|s| s.to_string()).collect(),
            trials: plan.trials,
            seed: plan.seed,
            controller: plan.controller.name().into(),
            perturb: args.perturb.to_vec(),
            record: args.record.to_string(),
            settings: serde_json::to_value(&plan.settings)?,
            input: input.to_path_buf(),
        };
        let mut json = serde_json::to_vec_pretty(&manifest)?;
        json.push(b'\n');
        write_file_atomic(&dir.join(SHARD_MANIFEST), &json, args.force)?;
    }
    let figures = if args.figures {
        write_figures(dir, skill, takes, &order, &counts)?
    } else {
        Vec::new()
    };
    if let Ok(p) = progress.lock() {
        p.clear();
    }
    let mut o = String::new();
    writeln!(
        o,
        "{}: {} trials per strategy, seed {}, controller `{}`{}{}",
        skill.name,
        plan.trials,
        plan.seed,
        plan.controller.name(),
        if perturbed { ", perturbed" } else { "" },
        plan.shard
            .map(|s| format!(", shard {s}"))
            .unwrap_or_default()
    )?;
    let width = order.iter().map(|s| s.len()).max().unwrap_or(7).max(7);
    let header: Vec<String> = order.iter().map(|s| format!("{s:>width$}")).collect();
    writeln!(o, "{}", header.join("  "))?;
    let cells: Vec<String> = counts
        .iter()
        .map(|c| format!("{:>width$}", format!("{}/{}", c.successes, c.trials)))
        .collect();
    writeln!(o, "{}", cells.join("  "))?;
    writeln!(o, "{}", tables.join("success.csv").display())?;
    writeln!(o, "{}", tables.join("trials.csv").display())?;
    for f in &figures {
        writeln!(o, "{}", f.display())?;
    }
    let summary = AnalysisJson {
        name: skill.name.clone(),
        controller: plan.controller.name(),
        seed: plan.seed,
        trials_per_strategy: plan.trials,
        shard: plan.shard.map(|s| s.to_string()),
        out: dir.display().to_string(),
        success: counts,
    };
    Ok((summary, o, figures))
}

/// The replay figures of a bundle from the runs recorded in it (also used by `merge`, so that
/// merged shards draw the same).
pub fn write_figures(
    dir: &Path,
    skill: &Skill,
    takes: &[TakeData],
    order: &[&str],
    counts: &[SuccessCount],
) -> anyhow::Result<Vec<PathBuf>> {
    let figures = dir.join("figures");
    let mut files = geomimic::report::write_success_figure(&figures, &skill.name, counts)?;
    let runs = geomimic::replay::runs::read_runs(dir)?;
    let order: Vec<String> = order.iter().map(|s| s.to_string()).collect();
    files.extend(geomimic::report::write_replay_figures(
        &figures, skill, takes, &order, &runs,
    )?);
    Ok(files)
}

fn create_parent(path: &Path) -> geomimic::Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|source| geomimic::Error::Io {
            path: parent.to_path_buf(),
            source,
        })?;
    }
    Ok(())
}

//! The replay job (`geomimic replay`): closed-loop trials of a skill's strategies (paper
//! Table 4) written into a bundle folder as tables, robot runs and figures, or for a shard of
//! the sweep as its manifest ([`super::shard`]).

use crate::error::{Error, Result, SettingsError};
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::Progress;
use super::shard::{SHARD_MANIFEST, ShardManifest};
use crate::replay::record::{TrialInfo, write_trial_run};
use crate::replay::runs::{RecordedRun, read_runs};
use crate::replay::sweep::{
    Controller, Record, Shard, SuccessCount, SweepPlan, SweepTrial, TrialRow, parse_perturbation,
    run_path, run_sweep, strategies,
};
use crate::replay::{Perturbation, Placement, TrialSettings};
use crate::report::rrd::{Live, LiveViewer};
use crate::skill::{Skill, TakeData};
use crate::store::write_file_atomic;

/// What `geomimic replay` runs: its analyses and the sweep's settings.
#[derive(Debug, Clone)]
pub struct ReplayJob {
    /// Analysis files (analysed first) or stored `analysis.json` files.
    pub analyses: Vec<PathBuf>,
    /// `all` or a comma-separated list of strategies ([`strategies`]).
    pub strategies: String,
    /// Trials per strategy.
    pub trials: usize,
    /// The sweep's seed.
    pub seed: u64,
    /// The controller.
    pub controller: Controller,
    /// The pushes, as `--perturb` specifications ([`parse_perturbation`]).
    pub perturb: Vec<String>,
    /// Which trials are written to `runs/`.
    pub record: Record,
    /// Only this part of the sweep (with a manifest for `merge`).
    pub shard: Option<Shard>,
    /// The controllers' settings file (TOML); the defaults without one.
    pub settings: Option<PathBuf>,
    /// The placement, overriding the settings'.
    pub placement: Option<Placement>,
    /// The bundle folder (default `reports/<name>`); with several analyses `DIR/<name>`.
    pub out: Option<PathBuf>,
    /// Replace an existing result as a whole.
    pub force: bool,
    /// Also write the Rerun recording `<name>.rrd`.
    pub rerun: bool,
    /// Stream each analysis' recording to this viewer while the trials run.
    pub live: Option<LiveViewer>,
    /// Also write each recorded run as a ROS 2 bag (`ros2/` beside `runs/`).
    pub ros2: bool,
}

/// What is written beside the tables of one sweep.
#[derive(Clone, Copy)]
pub struct Outputs<'a> {
    /// Which trials are written to `runs/`.
    pub record: Record,
    /// Overwrite existing files.
    pub force: bool,
    /// The `--perturb` specifications as given (for the shard manifest).
    pub perturb: &'a [String],
    /// Whether to draw the replay figures.
    pub figures: bool,
    /// A recording streamed to a viewer: each recorded trial as it is written.
    pub live: Option<&'a Live>,
    /// Also write each recorded run as a ROS 2 bag, `ros2/<strategy>/trial-<k>.mcap`.
    pub ros2: bool,
}

/// The outcome of one analysis' sweep (printed, or as JSON with `--json`).
#[derive(Debug, Clone, Serialize)]
pub struct SweepOutcome {
    /// The analysis.
    pub name: String,
    /// The controller.
    pub controller: Controller,
    /// The sweep's seed.
    pub seed: u64,
    /// Trials per strategy.
    pub trials_per_strategy: usize,
    /// The shard run, if only one.
    pub shard: Option<Shard>,
    /// The bundle folder.
    pub out: PathBuf,
    /// Successes per strategy, in column order (Table 4).
    pub success: Vec<SuccessCount>,
    /// Whether the trials were pushed.
    #[serde(skip)]
    pub perturbed: bool,
    /// The tables, figures, manifest and recording written.
    #[serde(skip)]
    pub files: Vec<PathBuf>,
    /// Where the time went.
    #[serde(skip)]
    pub timings: SweepTimings,
    /// The recorded runs as read back for the figures (`None` without figures), so that the
    /// `.rrd` does not read them again.
    #[serde(skip)]
    pub runs: Option<Vec<RecordedRun>>,
}

impl SweepOutcome {
    /// The recorded runs: those read for the figures, or read now.
    pub fn recorded_runs(&self) -> Result<std::borrow::Cow<'_, [RecordedRun]>> {
        match &self.runs {
            Some(r) => Ok(std::borrow::Cow::Borrowed(r)),
            None => Ok(std::borrow::Cow::Owned(read_runs(&self.out)?)),
        }
    }
}

/// Where a sweep's time went, seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SweepTimings {
    /// The trials (wall clock), their runs written as they finish.
    pub trials: f64,
    /// Writing the runs, summed over threads.
    pub runs_thread_s: f64,
    /// The tables (and a shard's manifest).
    pub tables: f64,
    /// The figures.
    pub figures: f64,
}

/// Runs `geomimic replay`: each analysis' sweep written into its folder. Existing results are
/// refused before any trial runs; with `force` they are replaced as a whole (the earlier
/// `runs/` and trial figures removed first).
pub fn replay(job: &ReplayJob, progress: &dyn Progress) -> Result<Vec<SweepOutcome>> {
    if job.trials == 0 {
        return Err(SettingsError::Invalid {
            field: "trials",
            reason: "must be at least 1, got 0".into(),
        }
        .into());
    }
    let perturbations: Vec<Perturbation> = job
        .perturb
        .iter()
        .map(|p| parse_perturbation(p))
        .collect::<Result<_>>()?;
    let loaded: Vec<(Skill, Vec<TakeData>)> = job
        .analyses
        .iter()
        .map(|p| super::load_skill_and_takes(p))
        .collect::<Result<_>>()?;
    let mut settings = match &job.settings {
        Some(p) => TrialSettings::from_file(p)?,
        None => TrialSettings::default(),
    };
    if let Some(p) = job.placement {
        settings.placement = p;
    }
    let several = loaded.len() > 1;
    let mut plans = Vec::new();
    for ((skill, _), input) in loaded.iter().zip(&job.analyses) {
        let dir = match &job.out {
            Some(d) if several => d.join(&skill.name),
            Some(d) => d.clone(),
            None => Path::new("reports").join(&skill.name),
        };
        let in_analysis = |source| Error::InAnalysis {
            name: skill.name.clone(),
            file: Some(input.clone()),
            source: Box::new(source),
        };
        let plan = SweepPlan {
            strategies: strategies(skill, &job.strategies).map_err(in_analysis)?,
            trials: job.trials,
            seed: job.seed,
            controller: job.controller,
            perturbations: perturbations.clone(),
            shard: job.shard,
            settings: settings.clone(),
        };
        plan.validate()?;
        let rrd = job.rerun.then(|| dir.join(format!("{}.rrd", skill.name)));
        let existing = [
            dir.join("tables/trials.csv"),
            dir.join("runs"),
            dir.join("ros2"),
            dir.join("figures/replay.svg"),
        ];
        super::refuse_existing(existing.iter().chain(&rrd).map(PathBuf::as_path), job.force)?;
        plans.push((plan, dir));
    }
    if job.force {
        for (_, dir) in &plans {
            clear_trials(dir)?;
        }
    }
    progress.begin(plans.iter().map(|(p, _)| p.jobs().len()).sum());
    let mut outcomes = Vec::new();
    for (((skill, takes), (plan, dir)), input) in loaded.iter().zip(&plans).zip(&job.analyses) {
        let live = job
            .live
            .as_ref()
            .map(|v| v.bundle(skill, takes))
            .transpose()?;
        let outputs = Outputs {
            record: job.record,
            force: job.force,
            perturb: &job.perturb,
            figures: true,
            live: live.as_ref(),
            ros2: job.ros2,
        };
        let mut outcome = sweep_into(skill, takes, input, dir, plan, &outputs, progress)?;
        if let Some(l) = live {
            l.finish_bundle(&outcome.recorded_runs()?)?;
        }
        if job.rerun {
            let rrd =
                super::report::write_rrd(dir, skill, takes, &outcome.recorded_runs()?, job.force)?;
            outcome.files.push(rrd);
        }
        outcomes.push(outcome);
    }
    Ok(outcomes)
}

/// Removes a bundle's earlier trials: its `runs/` and the trial figures drawn from them (runs
/// of an earlier sweep that this one does not record would otherwise stay and be drawn).
fn clear_trials(dir: &Path) -> Result<()> {
    super::remove(&dir.join("runs"))?;
    super::remove(&dir.join("ros2"))?;
    for f in ["replay", "perturbation"] {
        for ext in ["svg", "png"] {
            super::remove(&dir.join(format!("figures/{f}.{ext}")))?;
        }
    }
    Ok(())
}

/// Writes trial `t`'s run (and a pushed trial's unpushed twin beside it) into `dir`; returns
/// the run's path relative to `dir`.
pub(crate) fn record_trial(
    skill: &Skill,
    (robot, chain): (&crate::robot::Robot, &crate::robot::Chain),
    dir: &Path,
    plan: &SweepPlan,
    t: &SweepTrial,
    perturbed: bool,
    force: bool,
) -> Result<String> {
    let info = TrialInfo {
        analysis: &skill.name,
        strategy: t.strategy,
        trial: t.trial,
        seed: t.seed,
        controller: plan.controller,
        perturbed,
    };
    let run = run_path(t.strategy, t.trial, false);
    let path = dir.join(&run);
    if let Some(parent) = path.parent() {
        super::create_dir(parent)?;
    }
    write_trial_run(&path, skill, robot, chain, &info, &t.run, force)?;
    if let Some(twin) = &t.twin {
        let path = dir.join(run_path(t.strategy, t.trial, true));
        let info = TrialInfo {
            perturbed: false,
            ..info
        };
        write_trial_run(&path, skill, robot, chain, &info, twin, force)?;
    }
    Ok(run)
}

/// The runs of trial `t` in a bundle: the run, and a pushed trial's unpushed twin.
fn twins(t: &SweepTrial) -> &'static [bool] {
    if t.twin.is_some() {
        &[false, true]
    } else {
        &[false]
    }
}

/// Writes trial `t`'s recorded runs in `dir` as ROS 2 bags, `ros2/` in place of `runs/`.
fn write_bags(dir: &Path, t: &SweepTrial, force: bool) -> Result<()> {
    for &twin in twins(t) {
        let run = run_path(t.strategy, t.trial, twin);
        let bag = dir
            .join("ros2")
            .join(run.strip_prefix("runs/").unwrap_or(&run));
        if let Some(parent) = bag.parent() {
            super::create_dir(parent)?;
        }
        crate::store::ros2::write_ros2_bag(&dir.join(&run), &bag, force)?;
    }
    Ok(())
}

/// Streams trial `t`'s recorded run (and its unpushed twin) from `dir` to `live`, read back
/// from its file as the bundle's recording reads it.
fn stream_trial(
    live: &Live,
    skill: &Skill,
    robot: &crate::robot::Robot,
    dir: &Path,
    t: &SweepTrial,
) -> Result<()> {
    for &twin in twins(t) {
        let run = crate::replay::runs::read_run(&dir.join(run_path(t.strategy, t.trial, twin)))?;
        live.trial(skill, robot, &run)?;
    }
    Ok(())
}

/// One analysis' sweep written into `dir`: its recorded runs, `tables/success.csv` and
/// `tables/trials.csv`, for a shard its manifest (naming `input`, the analysis as given), and
/// with `outputs.figures` the replay figures.
pub fn sweep_into(
    skill: &Skill,
    takes: &[TakeData],
    input: &Path,
    dir: &Path,
    plan: &SweepPlan,
    outputs: &Outputs<'_>,
    progress: &dyn Progress,
) -> Result<SweepOutcome> {
    let (robot, home) = super::robot_for(skill)?;
    let chain = robot.chain(robot.default_frame())?;
    let perturbed = !plan.perturbations.is_empty();
    let started = std::time::Instant::now();
    let writing_ns = std::sync::atomic::AtomicU64::new(0);
    let rows: Vec<TrialRow> = run_sweep(skill, &chain, &home, plan, |t: SweepTrial| {
        let mut run = String::new();
        if outputs.record.includes(t.trial) {
            let writing = std::time::Instant::now();
            let arm = (&robot, &chain);
            run = record_trial(skill, arm, dir, plan, &t, perturbed, outputs.force)?;
            let ns = u64::try_from(writing.elapsed().as_nanos()).unwrap_or(u64::MAX);
            writing_ns.fetch_add(ns, std::sync::atomic::Ordering::Relaxed);
            if let Some(live) = outputs.live {
                stream_trial(live, skill, &robot, dir, &t)?;
            }
            if outputs.ros2 {
                write_bags(dir, &t, outputs.force)?;
            }
        }
        progress.step(&skill.name);
        Ok(TrialRow::new(&t, &run))
    })
    .map_err(|source| Error::InAnalysis {
        name: skill.name.clone(),
        file: None,
        source: Box::new(source),
    })?;
    let mut timings = SweepTimings {
        trials: started.elapsed().as_secs_f64(),
        runs_thread_s: writing_ns.into_inner() as f64 * 1e-9,
        ..SweepTimings::default()
    };
    let started = std::time::Instant::now();
    let order = plan.strategies.clone();
    let files = super::write_tables(dir, &order, &rows, outputs.force)?;
    let counts = super::counts(&order, &rows);
    let mut files = files;
    if let Some(shard) = plan.shard {
        let manifest = ShardManifest {
            analysis: skill.name.clone(),
            shard,
            strategies: order.clone(),
            trials: plan.trials,
            seed: plan.seed,
            controller: plan.controller,
            perturb: outputs.perturb.to_vec(),
            record: outputs.record,
            settings: serde_json::to_value(&plan.settings)
                .map_err(|source| Error::Json { source })?,
            input: input.to_path_buf(),
            rows,
        };
        let path = dir.join(SHARD_MANIFEST);
        write_file_atomic(&path, &manifest.to_json()?, outputs.force)?;
        files.push(path);
    }
    timings.tables = started.elapsed().as_secs_f64();
    let started = std::time::Instant::now();
    let runs = if outputs.figures {
        let runs = read_runs(dir)?;
        files.extend(super::report::replay_figures(
            dir, skill, takes, &order, &counts, &runs,
        )?);
        Some(runs)
    } else {
        None
    };
    timings.figures = started.elapsed().as_secs_f64();
    progress.clear();
    Ok(SweepOutcome {
        name: skill.name.clone(),
        controller: plan.controller,
        seed: plan.seed,
        trials_per_strategy: plan.trials,
        shard: plan.shard,
        out: dir.to_path_buf(),
        success: counts,
        perturbed,
        files,
        timings,
        runs,
    })
}

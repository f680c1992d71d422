//! The guide job (`geomimic guide`): shared control with adaptive virtual guides (paper
//! Sec. 5.6, Fig. 19). Each trial runs with the guides and without (fully compliant); the
//! bundle holds the recorded runs, the tables, the figure, `guide.json`, the Rerun recording
//! and the page.

use crate::error::{Error, Result, SettingsError};
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use rayon::prelude::*;

use super::Progress;
use crate::control::frame_pose;
use crate::coords::Pose3;
use crate::replay::place_object;
use crate::replay::sweep::{Record, trial_seed};
use crate::rng::Rng;
use crate::robot::{Chain, PANDA_HOME, Robot};
use crate::shared_control::summary::{GuideSetup, GuideSummary, ObjectSummary, TrialSummary};
use crate::shared_control::{
    GuideInfo, GuideObject, GuideRun, GuideSettings, OperatorSpec, check_placements, check_spatial,
    place_objects, plan_operator, probe_stiffness, run_guided_trial, write_guide_run,
};
use crate::skill::Skill;
use crate::store::write_file_atomic;

/// What `geomimic guide` runs.
#[derive(Debug, Clone)]
pub struct GuideJob {
    /// Two or more analysis files (analysed first) or stored `analysis.json` files of 3-D
    /// skills; one object each.
    pub analyses: Vec<PathBuf>,
    /// The objects' positions in the robot's frame, one per analysis (their orientation is the
    /// one that puts home at the skill's start); seeded placements without.
    pub placements: Option<Vec<Vector3<f64>>>,
    /// Seed of the placements and of the trials (trial k draws from its own stream).
    pub seed: u64,
    /// The simulated operator.
    pub operator: OperatorSpec,
    /// The guides' and the controllers' settings.
    pub settings: GuideSettings,
    /// Trials (each also runs without the guides).
    pub trials: usize,
    /// Which trials are written to `runs/`.
    pub record: Record,
    /// The bundle folder (default `reports/guide-<name>-<name>...`).
    pub out: Option<PathBuf>,
    /// Overwrite an existing bundle.
    pub force: bool,
    /// Stream the recording to this viewer: the objects first, each recorded trial as it ends.
    pub live: Option<crate::report::rrd::LiveViewer>,
}

/// What [`guide`] wrote.
#[derive(Debug, Clone)]
pub struct GuideOutcome {
    /// The outcome, as in `guide.json`.
    pub summary: GuideSummary,
    /// The bundle folder.
    pub dir: PathBuf,
    /// The figures written.
    pub figures: Vec<PathBuf>,
}

impl GuideOutcome {
    /// The files a reader opens first: the page, the recording and the tables.
    pub fn files(&self) -> Vec<PathBuf> {
        [
            "index.html",
            "guide.rrd",
            "tables/guide.csv",
            "tables/stiffness.csv",
        ]
        .iter()
        .map(|f| self.dir.join(f))
        .chain(self.figures.iter().cloned())
        .collect()
    }
}

/// The skills' objects with their guides, placed as `job` says.
struct Scene<'a> {
    objects: Vec<GuideObject<'a>>,
    frames: Vec<String>,
    names: Vec<String>,
    positions: Vec<[f64; 3]>,
}

/// Runs `geomimic guide`: every check (the analyses, the placements, the operator, existing
/// files without `force`) comes before any trial runs.
pub fn guide(job: &GuideJob, progress: &dyn Progress) -> Result<GuideOutcome> {
    check_job(job)?;
    let loaded: Vec<Skill> = job
        .analyses
        .iter()
        .map(|p| Ok(super::load_skill_and_takes(p)?.0))
        .collect::<Result<_>>()?;
    let skills: Vec<&Skill> = loaded.iter().collect();
    for s in &skills {
        check_spatial(s)?;
    }
    let robot = Robot::panda()?;
    let chain = robot.chain(robot.default_frame())?;
    let home = PANDA_HOME.to_vec();
    let scene = place(job, &skills, &chain, &home)?;
    let dir = job
        .out
        .clone()
        .unwrap_or_else(|| Path::new("reports").join(format!("guide-{}", scene.names.join("-"))));
    let outputs = [
        "tables/guide.csv",
        "tables/stiffness.csv",
        "runs",
        "figures/guide.svg",
        "guide.json",
        "guide.rrd",
        "index.html",
    ]
    .map(|f| dir.join(f));
    super::refuse_existing(outputs.iter().map(PathBuf::as_path), job.force)?;
    super::remove(&dir.join("runs"))?;
    let live = job
        .live
        .as_ref()
        .map(|v| v.recording("guide"))
        .transpose()?;
    if let Some(l) = &live {
        l.guide_scene(&scene.objects, &scene.frames)?;
    }
    progress.begin(job.trials);
    let streamed = live.as_ref().map(|l| (l, &robot));
    let runs = run_trials(job, &scene.objects, &chain, &home, streamed, progress)?;
    progress.clear();
    if let Some(l) = live {
        l.finish_guide(recorded_labels(job, runs.len()).iter().map(String::as_str))?;
    }
    write_runs(job, &dir, &scene, &robot, &chain, &runs)?;
    let summary = summarise(job, &scene, &runs)?;
    let tables = dir.join("tables");
    super::create_dir(&tables)?;
    write_file_atomic(
        &tables.join("guide.csv"),
        summary.trials_csv().as_bytes(),
        job.force,
    )?;
    write_file_atomic(
        &tables.join("stiffness.csv"),
        summary.stiffness_csv().as_bytes(),
        job.force,
    )?;
    let figures = crate::report::write_guide_figure(
        &dir.join("figures"),
        &scene.objects,
        &scene.frames,
        &runs,
        &summary.stiffness,
    )?;
    write_file_atomic(&dir.join("guide.json"), &summary.to_json()?, job.force)?;
    write_recording_and_page(job, &dir, &scene, &robot, &runs, &summary)?;
    Ok(GuideOutcome {
        summary,
        dir,
        figures,
    })
}

/// The checks that need no skill: the number of analyses and trials, the settings and the
/// operator.
fn check_job(job: &GuideJob) -> Result<()> {
    if job.analyses.len() < 2 {
        return Err(SettingsError::Invalid {
            field: "analyses",
            reason: format!(
                "guide needs two or more analyses (one object each), got {}",
                job.analyses.len()
            ),
        }
        .into());
    }
    if job.trials == 0 {
        return Err(SettingsError::Invalid {
            field: "trials",
            reason: "must be at least 1, got 0".into(),
        }
        .into());
    }
    job.settings.validate()?;
    job.operator.validate()
}

/// The objects placed as `job.placements` says (checked), or seeded ([`place_objects`]).
fn place<'a>(
    job: &GuideJob,
    skills: &[&'a Skill],
    chain: &Chain,
    home: &[f64],
) -> Result<Scene<'a>> {
    let home_pose = frame_pose(chain, home);
    let placed: Vec<Pose3> = match &job.placements {
        Some(positions) => {
            if positions.len() != skills.len() {
                return Err(SettingsError::Invalid {
                    field: "placements",
                    reason: format!(
                        "{} positions for {} analyses",
                        positions.len(),
                        skills.len()
                    ),
                }
                .into());
            }
            let placed: Vec<Pose3> = skills
                .iter()
                .zip(positions)
                .map(|(s, p)| Pose3 {
                    position: *p,
                    orientation: place_object(&home_pose, &s.start_pose).orientation,
                })
                .collect();
            check_placements(skills, &placed, &home_pose.position, &job.settings)?;
            placed
        }
        None => place_objects(skills, chain, home, &job.settings, &mut Rng::new(job.seed))?,
    };
    let objects: Vec<GuideObject<'a>> = skills
        .iter()
        .zip(&placed)
        .map(|(s, wo)| GuideObject::new(s, *wo, &job.settings))
        .collect::<Result<_>>()?;
    Ok(Scene {
        objects,
        frames: frames(skills),
        names: skills.iter().map(|s| s.name.clone()).collect(),
        positions: placed
            .iter()
            .map(|p| [p.position.x, p.position.y, p.position.z])
            .collect(),
    })
}

/// The objects' frame names: the skills' object names, numbered where they repeat.
fn frames(skills: &[&Skill]) -> Vec<String> {
    let names: Vec<String> = skills
        .iter()
        .map(|s| {
            if s.object.name.is_empty() {
                s.name.clone()
            } else {
                s.object.name.clone()
            }
        })
        .collect();
    names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            if names.iter().filter(|m| *m == n).count() > 1 {
                format!("{n}-{}", i + 1)
            } else {
                n.clone()
            }
        })
        .collect()
}

/// The labels of the recorded runs of `trials` trials: `guided/<k>` and `compliant/<k>` of each
/// recorded `k`, in trial order.
fn recorded_labels(job: &GuideJob, trials: usize) -> Vec<String> {
    (0..trials)
        .filter(|k| job.record.includes(*k))
        .flat_map(|k| [format!("guided/{k}"), format!("compliant/{k}")])
        .collect()
}

/// Every trial, guided and compliant, in parallel; in trial order. A recorded one is streamed
/// to `live` (with the robot) as it ends.
fn run_trials(
    job: &GuideJob,
    objects: &[GuideObject<'_>],
    chain: &Chain,
    home: &[f64],
    live: Option<(&crate::report::rrd::Live, &Robot)>,
    progress: &dyn Progress,
) -> Result<Vec<(GuideRun, GuideRun)>> {
    let start = frame_pose(chain, home).position;
    (0..job.trials)
        .into_par_iter()
        .map(|k| {
            let mut rng = Rng::new(trial_seed(job.seed, k));
            let plan = plan_operator(objects, &start, &job.operator, k, &mut rng)?;
            let run = |guides| {
                run_guided_trial(
                    objects,
                    chain,
                    home,
                    &job.settings,
                    &job.operator,
                    &plan,
                    guides,
                )
            };
            let pair = (run(true)?, run(false)?);
            if let Some((live, robot)) = live
                && job.record.includes(k)
            {
                live.guided(robot, &format!("guided/{k}"), &pair.0)?;
                live.guided(robot, &format!("compliant/{k}"), &pair.1)?;
            }
            progress.step("trials");
            Ok(pair)
        })
        .collect()
}

/// The recorded trials as robot runs, `runs/guided/trial-K.mcap` and `runs/compliant/...`.
fn write_runs(
    job: &GuideJob,
    dir: &Path,
    scene: &Scene<'_>,
    robot: &Robot,
    chain: &Chain,
    runs: &[(GuideRun, GuideRun)],
) -> Result<()> {
    for (k, (guided, free)) in runs.iter().enumerate() {
        if !job.record.includes(k) {
            continue;
        }
        for (run, sub) in [(guided, "guided"), (free, "compliant")] {
            let path = dir.join(format!("runs/{sub}/trial-{k}.mcap"));
            if let Some(parent) = path.parent() {
                super::create_dir(parent)?;
            }
            let info = GuideInfo {
                frames: &scene.frames,
                analyses: &scene.names,
                trial: k,
                seed: trial_seed(job.seed, k),
            };
            write_guide_run(&path, &scene.objects, robot, chain, &info, run, job.force)?;
        }
    }
    Ok(())
}

/// The summary: each trial, and the guides' stiffness near the end of each reference, where
/// the grasp is shaped.
fn summarise(
    job: &GuideJob,
    scene: &Scene<'_>,
    runs: &[(GuideRun, GuideRun)],
) -> Result<GuideSummary> {
    let mut stiffness = Vec::new();
    let mut pointing = Vec::new();
    for (o, f) in scene.objects.iter().zip(&scene.frames) {
        let (s, p) = probe_stiffness(o, 0.9, &job.settings)?;
        stiffness.extend(s);
        if let Some(p) = p {
            pointing.push((f.clone(), p));
        }
    }
    let per_trial = runs
        .iter()
        .enumerate()
        .map(|(k, (g, f))| TrialSummary::new(k, g, f, &scene.frames))
        .collect();
    let objects = scene
        .frames
        .iter()
        .zip(&scene.names)
        .zip(&scene.positions)
        .map(|((f, a), p)| ObjectSummary {
            frame: f.clone(),
            analysis: a.clone(),
            position: *p,
        })
        .collect();
    let setup = GuideSetup {
        objects,
        seed: job.seed,
        operator: job.operator,
        lookahead: job.settings.lookahead,
        threshold: job.settings.threshold,
    };
    Ok(GuideSummary::new(setup, stiffness, pointing, per_trial))
}

/// `guide.rrd` with the recorded trials, and `index.html`.
fn write_recording_and_page(
    job: &GuideJob,
    dir: &Path,
    scene: &Scene<'_>,
    robot: &Robot,
    runs: &[(GuideRun, GuideRun)],
    summary: &GuideSummary,
) -> Result<()> {
    let recorded: Vec<(usize, &GuideRun, &GuideRun)> = runs
        .iter()
        .enumerate()
        .filter(|(k, _)| job.record.includes(*k))
        .map(|(k, (g, f))| (k, g, f))
        .collect();
    let labels = recorded_labels(job, runs.len());
    let labelled: Vec<(String, &GuideRun)> = labels
        .into_iter()
        .zip(recorded.iter().flat_map(|&(_, g, f)| [g, f]))
        .collect();
    let rrd = dir.join("guide.rrd");
    let bytes =
        crate::report::rrd::guide_recording(&rrd, &scene.objects, &scene.frames, robot, &labelled)?;
    write_file_atomic(&rrd, &bytes, job.force)?;
    let svg_path = dir.join("figures/guide.svg");
    let svg = std::fs::read_to_string(&svg_path).map_err(|source| Error::Io {
        path: svg_path.clone(),
        source,
    })?;
    let mut files: Vec<String> = recorded
        .iter()
        .flat_map(|&(k, _, _)| {
            ["guided", "compliant"].map(|kind| format!("runs/{kind}/trial-{k}.mcap"))
        })
        .collect();
    files.extend(
        [
            "guide.rrd",
            "guide.json",
            "tables/guide.csv",
            "tables/stiffness.csv",
            "figures/guide.png",
        ]
        .map(String::from),
    );
    let page = crate::report::guide_page(
        &format!("Shared control: {}", scene.frames.join(", ")),
        &crate::report::guide_facts(summary),
        &svg,
        &[
            ("Trials", &summary.trials_csv()),
            ("Stiffness of the guides", &summary.stiffness_csv()),
        ],
        &files,
    );
    write_file_atomic(&dir.join("index.html"), page.as_bytes(), job.force)
}

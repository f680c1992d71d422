//! The reaching study (`geomimic reach`): point-mass reaching on the candidate systems'
//! manifolds from seeded starts, for one or more final weightings (paper Sec. 4.2, Fig. 4-5).

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::Serialize;

use crate::control::{ReachSettings, reach};
use crate::coords::{Dimension, Pose3, System};
use crate::error::{Error, Result, SettingsError};
use crate::report::{ReachPanel, write_reaching_figure};
use crate::rng::Rng;
use crate::skill::json::pose_seven;

/// The starts' orientations are the target's turned by a rotation of this standard deviation
/// (degrees)...
const TURN_SD_DEG: f64 = 30.0;
/// ...and at most this angle (degrees).
const TURN_MAX_DEG: f64 = 60.0;

/// What `geomimic reach` runs: every system with every weighting, from the same starts.
#[derive(Debug, Clone)]
pub struct ReachStudy {
    /// The 3-D systems to reach in.
    pub systems: Vec<System>,
    /// The pose reached for.
    pub target: Pose3,
    /// Number of starts, at least 1.
    pub starts: usize,
    /// Seed of the starts.
    pub seed: u64,
    /// Half-width of the box around the target in which the starts' positions are drawn (m).
    pub spread: f64,
    /// One reaching setting per weighting (rows of the figure).
    pub weightings: Vec<ReachSettings>,
}

impl ReachStudy {
    /// Checks the study: 3-D systems that can represent the target, at least one start and
    /// one weighting, a positive spread, valid weightings.
    pub fn validate(&self) -> Result<()> {
        let invalid = |field, reason: String| Err(SettingsError::Invalid { field, reason }.into());
        if self.systems.is_empty() {
            return invalid("system", "no system to reach in".into());
        }
        for s in &self.systems {
            if !s.applies_to(Dimension::Spatial) {
                return invalid(
                    "system",
                    format!(
                        "`{}`: reaching is for 3-D systems ({})",
                        s.name(),
                        System::candidates(Dimension::Spatial)
                            .iter()
                            .map(|c| c.name())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                );
            }
            if let Err(e) = s.encode3(&self.target) {
                return invalid("target", format!("in `{}`: {e}", s.name()));
            }
        }
        if self.starts == 0 {
            return invalid("starts", "must be at least 1".into());
        }
        crate::settings::positive("spread", self.spread)?;
        if self.weightings.is_empty() {
            return invalid("q", "no weighting".into());
        }
        self.weightings.iter().try_for_each(ReachSettings::validate)
    }

    /// Seeded starts: positions uniform in the box `target ± spread`, orientations the
    /// target's turned by a random rotation (sd 30 degrees, at most 60); redrawn where any
    /// system cannot represent them.
    pub fn draw_starts(&self) -> Vec<Pose3> {
        let mut rng = Rng::new(self.seed);
        let mut out = Vec::with_capacity(self.starts);
        while out.len() < self.starts {
            let d = Vector3::from_fn(|_, _| rng.uniform(-self.spread, self.spread));
            let turn = loop {
                let r = rng.rotation(TURN_SD_DEG.to_radians());
                if r.angle() <= TURN_MAX_DEG.to_radians() {
                    break r;
                }
            };
            let p = Pose3 {
                position: self.target.position + d,
                orientation: self.target.orientation * turn,
            };
            if self.systems.iter().all(|s| s.encode3(&p).is_ok()) {
                out.push(p);
            }
        }
        out
    }
}

/// The motions of one system under one weighting.
#[derive(Debug, Clone)]
pub struct ReachRun {
    /// The system reached in.
    pub system: System,
    /// The weighting and the time grid.
    pub settings: ReachSettings,
    /// One list of poses per start, the start first.
    pub trajectories: Vec<Vec<Pose3>>,
}

impl ReachRun {
    /// The mean over the starts of the final position error (m) and orientation error
    /// (degrees) to `target`.
    pub fn mean_final_error(&self, target: &Pose3) -> (f64, f64) {
        let n = self.trajectories.len().max(1) as f64;
        let ends = self.trajectories.iter().filter_map(|t| t.last());
        ends.fold((0.0, 0.0), |(dp, da), end| {
            (
                dp + (end.position - target.position).norm() / n,
                da + end.orientation.angle_to(&target.orientation).to_degrees() / n,
            )
        })
    }
}

/// What [`run`] computed and wrote.
#[derive(Debug, Clone)]
pub struct ReachOutcome {
    /// The pose reached for.
    pub target: Pose3,
    /// The starts, the same for every run.
    pub starts: Vec<Pose3>,
    /// Row-major: one row per weighting, one column per system.
    pub runs: Vec<ReachRun>,
    /// The figure's files, where a folder was given.
    pub figures: Vec<PathBuf>,
}

/// One run as `geomimic reach --json` prints it: poses as `x, y, z, qw, qx, qy, qz`.
#[derive(Serialize)]
struct RunJson<'a> {
    system: &'static str,
    dt: f64,
    steps: usize,
    q: &'a [f64],
    r: f64,
    target: [f64; 7],
    trajectories: Vec<Vec<[f64; 7]>>,
}

impl ReachOutcome {
    /// The runs as pretty JSON: one object for a single run, else a list in row-major order.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let runs: Vec<RunJson<'_>> = self
            .runs
            .iter()
            .map(|r| RunJson {
                system: r.system.name(),
                dt: r.settings.dt,
                steps: r.settings.steps(),
                q: &r.settings.q,
                r: r.settings.r,
                target: pose_seven(&self.target),
                trajectories: r
                    .trajectories
                    .iter()
                    .map(|t| t.iter().map(pose_seven).collect())
                    .collect(),
            })
            .collect();
        match runs.as_slice() {
            [one] => serde_json::to_vec_pretty(one),
            all => serde_json::to_vec_pretty(all),
        }
        .map_err(|source| Error::Json { source })
    }
}

/// Runs `study` and, with `figure_dir`, writes `reaching.svg` and `.png` there (refusing to
/// overwrite them without `force`, before anything runs).
pub fn run(study: &ReachStudy, figure_dir: Option<&Path>, force: bool) -> Result<ReachOutcome> {
    study.validate()?;
    if let Some(dir) = figure_dir {
        let files = [dir.join("reaching.svg"), dir.join("reaching.png")];
        super::refuse_existing(files.iter().map(PathBuf::as_path), force)?;
    }
    let starts = study.draw_starts();
    let mut runs = Vec::with_capacity(study.weightings.len() * study.systems.len());
    for settings in &study.weightings {
        for &system in &study.systems {
            let trajectories = starts
                .iter()
                .map(|x0| reach(system, x0, &study.target, settings).map(|m| m.poses))
                .collect::<Result<Vec<_>>>()?;
            runs.push(ReachRun {
                system,
                settings: settings.clone(),
                trajectories,
            });
        }
    }
    let figures = match figure_dir {
        Some(dir) => {
            let panels: Vec<ReachPanel<'_>> = runs
                .iter()
                .map(|r| ReachPanel {
                    system: r.system,
                    q: &r.settings.q,
                    trajectories: &r.trajectories,
                })
                .collect();
            write_reaching_figure(dir, &study.target, &panels, study.weightings.len())?
        }
        None => Vec::new(),
    };
    Ok(ReachOutcome {
        target: study.target,
        starts,
        runs,
        figures,
    })
}

//! Recorded trials read back from a bundle's `runs/` folder (the files [`crate::replay::record`]
//! writes): what the replay figures draw, so that a sweep, its merged shards and a rebuilt
//! report draw the same from the same files.

use crate::error::{Error, McapError, Result, SettingsError};
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::coords::{Pose3, System};
use crate::replay::record::{TOPIC_REPLAY_COMMAND, TOPIC_REPLAY_STATE, TRIAL_METADATA};
use crate::skill::Strategy;
use crate::store::schema::{TOPIC_ROBOT_EE_POSE, TOPIC_TF};
use crate::store::take::{StampedPose, Take};
use crate::store::{read_take, scan};

/// One sample of a recorded trial.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSample {
    /// Trial time, s.
    pub t: f64,
    /// Estimated phase.
    pub phase: f64,
    /// The end effector in the object frame.
    pub ee_object: Pose3,
    /// Whether a push was applied.
    pub pushed: bool,
    /// The end effector in the world (robot base) frame.
    pub ee_world: Pose3,
    /// The joint positions (the chain's order), empty when the run has no joint states.
    pub q: Vec<f64>,
    /// The commanded pose, object frame.
    pub command: Pose3,
    /// The most responsible stage.
    pub stage: usize,
    /// The coordinate system of the residual.
    pub system: System,
    /// The precision-weighted squared residual (`None` where the system cannot represent the
    /// pose).
    pub cost: Option<f64>,
    /// The applied wrench (N, N m, object axes).
    pub force: [f64; 6],
}

/// A recorded trial.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedRun {
    /// The file.
    pub path: PathBuf,
    /// Its strategy.
    pub strategy: Strategy,
    /// Its trial index.
    pub trial: usize,
    /// The trial's own seed (the sweep's seed and the index drawn together).
    pub seed: u64,
    /// Whether it was pushed (its twin is not).
    pub perturbed: bool,
    /// Whether it succeeded.
    pub success: bool,
    /// The object's pose in the world (robot base) frame.
    pub world_t_object: Pose3,
    /// Its samples.
    pub samples: Vec<RunSample>,
}

#[derive(Deserialize)]
struct State {
    phase: f64,
    stage: usize,
    system: System,
    cost: Option<f64>,
    force: [f64; 6],
}

impl RecordedRun {
    /// The trial's name as its file carries it ([`run_path`](crate::replay::sweep::run_path)):
    /// `<k>`, or `<k>-unperturbed` for the unpushed twin of a pushed trial.
    pub fn name(&self) -> String {
        self.path
            .file_stem()
            .map(|s| s.to_string_lossy())
            .and_then(|s| s.strip_prefix("trial-").map(str::to_string))
            .unwrap_or_else(|| self.trial.to_string())
    }
}

/// Reads one recorded trial.
pub fn read_run(path: &Path) -> Result<RecordedRun> {
    let take = read_take(path)?;
    if let Some(w) = take.warnings.first() {
        return Err(McapError::Damaged {
            path: path.to_path_buf(),
            message: w.clone(),
        }
        .into());
    }
    let meta = take
        .metadata
        .iter()
        .find(|(name, _)| name == TRIAL_METADATA)
        .map(|(_, m)| m)
        .ok_or_else(|| SettingsError::Invalid {
            field: "geomimic.trial",
            reason: format!("{}: no trial metadata; not a replay run", path.display()),
        })?;
    let get = |k: &'static str| {
        meta.get(k).ok_or_else(|| SettingsError::Invalid {
            field: k,
            reason: format!("{}: missing from geomimic.trial", path.display()),
        })
    };
    let trial = get("trial")?.parse().map_err(|_| SettingsError::Invalid {
        field: "trial",
        reason: format!("{}: not a whole number", path.display()),
    })?;
    let seed = get("seed")?.parse().map_err(|_| SettingsError::Invalid {
        field: "seed",
        reason: format!("{}: not a whole number", path.display()),
    })?;
    let object_t_world = object_placement(path, &take)?.inverse();
    let states = replay_states(path)?;
    let ee = pose_topic(path, &take, TOPIC_ROBOT_EE_POSE)?;
    let command = pose_topic(path, &take, TOPIC_REPLAY_COMMAND)?;
    let samples = ee
        .iter()
        .zip(states)
        .zip(command)
        .enumerate()
        .map(|(i, ((p, s), c))| RunSample {
            t: p.time as f64 * 1e-9,
            phase: s.phase,
            ee_object: object_t_world.compose(&p.pose),
            pushed: s.force.iter().any(|f| *f != 0.0),
            ee_world: p.pose,
            q: take
                .joint_states
                .get(i)
                .map(|(_, j)| j.position.clone())
                .unwrap_or_default(),
            command: c.pose,
            stage: s.stage,
            system: s.system,
            cost: s.cost,
            force: s.force,
        })
        .collect();
    Ok(RecordedRun {
        path: path.to_path_buf(),
        strategy: get("strategy")?.parse()?,
        trial,
        seed,
        perturbed: get("perturbed")? == "true",
        success: get("success")? == "true",
        world_t_object: object_t_world.inverse(),
        samples,
    })
}

/// The object's pose in the world: the first `/tf` transform, world -> object.
fn object_placement(path: &Path, take: &Take) -> Result<Pose3> {
    let tf = &take
        .transforms
        .first()
        .ok_or_else(|| McapError::NoSuchTopic {
            path: path.to_path_buf(),
            topic: TOPIC_TF.into(),
            kind: "the file's".into(),
            found: take.poses.keys().cloned().collect(),
        })?
        .1;
    let t = tf.translation;
    Ok(crate::store::take::pose_of(
        nalgebra::Vector3::new(t.x, t.y, t.z),
        &tf.rotation,
    ))
}

/// The controller's state at each period, from `/replay/state`.
fn replay_states(path: &Path) -> Result<Vec<State>> {
    let mut states = Vec::new();
    let mut n = 0;
    scan(path, |m| {
        if m.channel.topic == TOPIC_REPLAY_STATE {
            n += 1;
            let s: State =
                serde_json::from_slice(m.data).map_err(|source| McapError::AtMessage {
                    path: path.to_path_buf(),
                    topic: m.channel.topic.clone(),
                    message: n,
                    log_time: m.log_time,
                    source: Box::new(Error::Json { source }),
                })?;
            states.push(s);
        }
        Ok(())
    })?;
    Ok(states)
}

/// The poses on `topic`, which the run must have.
fn pose_topic<'a>(path: &Path, take: &'a Take, topic: &str) -> Result<&'a [StampedPose]> {
    take.poses.get(topic).map(Vec::as_slice).ok_or_else(|| {
        McapError::NoSuchTopic {
            path: path.to_path_buf(),
            topic: topic.into(),
            kind: "foxglove.PoseInFrame".into(),
            found: take.poses.keys().cloned().collect(),
        }
        .into()
    })
}

/// Every recorded trial under `bundle/runs/<strategy>/`, sorted by strategy folder name, then
/// trial, the twin before the pushed run. A missing `runs/` folder gives none.
pub fn read_runs(bundle: &Path) -> Result<Vec<RecordedRun>> {
    let runs = bundle.join("runs");
    if !runs.exists() {
        return Ok(Vec::new());
    }
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| Error::Io { path, source }
    };
    let mut files = Vec::new();
    for d in std::fs::read_dir(&runs).map_err(io(&runs))? {
        let d = d.map_err(io(&runs))?.path();
        if !d.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&d).map_err(io(&d))? {
            let f = f.map_err(io(&d))?.path();
            if f.extension().is_some_and(|e| e == "mcap") {
                files.push(f);
            }
        }
    }
    let mut out = files
        .iter()
        .map(|f| read_run(f))
        .collect::<Result<Vec<_>>>()?;
    out.sort_by(|a, b| {
        (a.strategy.name(), a.trial, a.perturbed).cmp(&(b.strategy.name(), b.trial, b.perturbed))
    });
    Ok(out)
}

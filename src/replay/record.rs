//! A trial written as an MCAP robot run (DESIGN "Trials and success"): the topics of ingested
//! runs (`/robot/joint_states`, `/robot/ee_pose` in the world frame, `/tf` world -> object),
//! `/replay/command` (object frame), `/replay/state` (phase, stage, system, cost, applied
//! force) and the metadata records `geomimic.recording` (provenance, object) and
//! `geomimic.trial`. One message per logged sample; log times are the trial's time in ns.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::coords::Pose3;
use crate::error::Result;
use crate::replay::sweep::Controller;
use crate::replay::{TrialRun, Verdict};
use crate::robot::{Chain, Robot};
use crate::skill::{Skill, Strategy};
use crate::store::schema::{JointState, TOPIC_ROBOT_EE_POSE};
use crate::store::{RecordingKind, RecordingMeta, RecordingWriter};

/// The metadata record of a trial.
pub const TRIAL_METADATA: &str = "geomimic.trial";
/// The command topic.
pub const TOPIC_REPLAY_COMMAND: &str = "/replay/command";
/// The controller state topic.
pub const TOPIC_REPLAY_STATE: &str = "/replay/state";
/// The schema name of `/replay/state`.
pub const REPLAY_STATE: &str = "geomimic.ReplayState";
/// The JSON Schema of `/replay/state`.
pub const REPLAY_STATE_SCHEMA: &str = r#"{"type":"object","title":"geomimic.ReplayState","properties":{"phase":{"type":"number","description":"estimated phase in [0, 1]"},"stage":{"type":"integer","description":"most responsible stage"},"system":{"type":"string","description":"coordinate system of the residual"},"cost":{"type":"number","description":"precision-weighted squared residual"},"force":{"type":"array","items":{"type":"number"},"description":"applied wrench, N and N m, object axes"}}}"#;

#[derive(Serialize)]
struct ReplayState<'a> {
    phase: f64,
    stage: usize,
    system: &'a str,
    /// `null` where the system cannot represent the pose.
    cost: Option<f64>,
    force: [f64; 6],
}

/// What identifies a recorded trial.
#[derive(Debug, Clone, Copy)]
pub struct TrialInfo<'a> {
    /// The analysis (skill) name.
    pub analysis: &'a str,
    /// The strategy.
    pub strategy: Strategy,
    /// The trial's index.
    pub trial: usize,
    /// Its seed.
    pub seed: u64,
    /// The controller.
    pub controller: Controller,
    /// Whether it was pushed.
    pub perturbed: bool,
}

pub(crate) fn seven(p: &Pose3) -> String {
    let q = p.orientation.quaternion();
    let v = [p.position.x, p.position.y, p.position.z, q.w, q.i, q.j, q.k];
    serde_json::to_string(&v).unwrap_or_default()
}

/// The `geomimic.trial` map.
fn trial_map(info: &TrialInfo<'_>, run: &TrialRun) -> BTreeMap<String, String> {
    let v = &run.verdict;
    let mut m = BTreeMap::new();
    m.insert("analysis".into(), info.analysis.to_string());
    m.insert("strategy".into(), info.strategy.name().to_string());
    m.insert("trial".into(), info.trial.to_string());
    m.insert("seed".into(), info.seed.to_string());
    m.insert("controller".into(), info.controller.name().to_string());
    m.insert("perturbed".into(), info.perturbed.to_string());
    m.insert("start_pose".into(), seven(&run.start.pose));
    m.insert("start_redraws".into(), run.start.redraws.to_string());
    m.insert(
        "placement_redraws".into(),
        run.placement_redraws.to_string(),
    );
    m.insert("world_T_object".into(), seven(&run.world_t_object));
    insert_verdict(&mut m, v);
    m.insert(
        "position_error_m".into(),
        v.pose.position_error_m.to_string(),
    );
    m.insert(
        "orientation_error_deg".into(),
        v.pose.orientation_error_deg.to_string(),
    );
    m
}

/// A robot run's recording at `path`, begun: its provenance `meta`, the metadata record `name`
/// with `record`, and the robot's URDF attached (replayed and guided runs alike).
pub(crate) fn open_run(
    path: &Path,
    force: bool,
    meta: &RecordingMeta,
    name: &str,
    record: &BTreeMap<String, String>,
    robot: &Robot,
) -> Result<RecordingWriter> {
    let mut w = RecordingWriter::create(path, force)?;
    w.write_meta(meta)?;
    w.write_metadata(name, record)?;
    w.attach(
        &format!("{}.urdf", robot.name),
        "application/xml",
        robot.urdf.as_bytes(),
    )?;
    Ok(w)
}

/// A verdict's entries of a trial's metadata record: `success`, `failed_criterion` (empty
/// for a success) and `reason`.
pub(crate) fn insert_verdict(m: &mut BTreeMap<String, String>, v: &Verdict) {
    m.insert("success".into(), v.success.to_string());
    m.insert(
        "failed_criterion".into(),
        v.failed_criterion
            .map(|c| c.to_string())
            .unwrap_or_default(),
    );
    m.insert("reason".into(), v.reason.clone());
}

/// Joint velocities by backward differences of the logged samples (zero at the start): `q` at
/// `t` ns after `previous`.
pub(crate) fn velocity(previous: Option<(u64, &[f64])>, t: u64, q: &[f64]) -> Vec<f64> {
    match previous {
        Some((t0, q0)) if t > t0 => {
            let dt = (t - t0) as f64 * 1e-9;
            q.iter().zip(q0).map(|(a, b)| (a - b) / dt).collect()
        }
        _ => vec![0.0; q.len()],
    }
}

/// Writes `run` to `path` (atomically; an existing file only with `force`).
pub fn write_trial_run(
    path: &Path,
    skill: &Skill,
    robot: &Robot,
    chain: &Chain,
    info: &TrialInfo<'_>,
    run: &TrialRun,
    force: bool,
) -> Result<PathBuf> {
    let mut meta = RecordingMeta::new(RecordingKind::RobotRun, "geomimic replay", "");
    meta.task = skill.task.clone();
    meta.object = skill.object.clone();
    meta.dimension = skill.dimension;
    meta.seed = Some(info.seed);
    meta.extra.insert("robot".into(), robot.name.clone());
    meta.extra.insert("frame".into(), chain.frame.clone());
    meta.extra
        .insert("analysis".into(), info.analysis.to_string());
    let mut w = open_run(
        path,
        force,
        &meta,
        TRIAL_METADATA,
        &trial_map(info, run),
        robot,
    )?;
    let names: Vec<String> = chain.joint_names().iter().map(|s| s.to_string()).collect();
    let world = robot.root.as_str();
    w.write_transform(world, "object", 0, &run.world_t_object)?;
    let mut previous: Option<(u64, &[f64])> = None;
    for s in &run.samples {
        let t = (s.t * 1e9).round() as u64;
        let js = JointState::at(t, names.clone(), s.q.clone(), velocity(previous, t, &s.q));
        w.write_joint_state(t, &js)?;
        w.write_pose(TOPIC_ROBOT_EE_POSE, world, t, &s.ee_world)?;
        w.write_pose(TOPIC_REPLAY_COMMAND, "object", t, &s.command)?;
        w.write_json_message(
            TOPIC_REPLAY_STATE,
            REPLAY_STATE,
            REPLAY_STATE_SCHEMA,
            t,
            &ReplayState {
                phase: s.phase,
                stage: skill.stage_at(s.phase),
                system: s.system.name(),
                cost: s.cost.is_finite().then_some(s.cost),
                force: s.wrench,
            },
        )?;
        previous = Some((t, &s.q));
    }
    w.finish()
}

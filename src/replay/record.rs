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
use crate::replay::TrialRun;
use crate::replay::sweep::Controller;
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

fn seven(p: &Pose3) -> String {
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
    m.insert("success".into(), v.success.to_string());
    m.insert(
        "failed_criterion".into(),
        v.failed_criterion
            .map(|c| c.to_string())
            .unwrap_or_default(),
    );
    m.insert("reason".into(), v.reason.clone());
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

/// Joint velocities by backward differences of the logged samples (zero at the start): `q` at
/// `t` ns after `previous`.
fn velocity(previous: Option<(u64, &[f64])>, t: u64, q: &[f64]) -> Vec<f64> {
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
    let mut w = RecordingWriter::create(path, force)?;
    w.write_meta(&meta)?;
    w.write_metadata(TRIAL_METADATA, &trial_map(info, run))?;
    w.attach(
        &format!("{}.urdf", robot.name),
        "application/xml",
        robot.urdf.as_bytes(),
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

/// The metadata record of a guided trial.
pub const GUIDE_METADATA: &str = "geomimic.guide";
/// The schema name of `/replay/state` in guided trials.
pub const GUIDE_STATE: &str = "geomimic.GuideState";
/// The JSON Schema of `/replay/state` in guided trials.
pub const GUIDE_STATE_SCHEMA: &str = r#"{"type":"object","title":"geomimic.GuideState","properties":{"object":{"type":["string","null"],"description":"recognised object (its frame name), null beyond the threshold"},"nearest":{"type":"string","description":"the object whose reference is nearest"},"phase":{"type":"number","description":"phase on the nearest object's reference, eq. (18) with the Cartesian distance"},"distance":{"type":"number","description":"Cartesian distance to that reference, m"},"guided":{"type":"boolean","description":"the impedance has the learned stiffness (false: damping only)"},"heading_to":{"type":"string","description":"the object the operator heads to"},"force":{"type":"array","items":{"type":"number"},"description":"the operator's force, N, world axes"},"guide_wrench":{"type":"array","items":{"type":"number"},"description":"the wrench the impedance commands, Kp e - Kv v, N and N m, world axes"}}}"#;

#[derive(Serialize)]
struct GuideState<'a> {
    object: Option<&'a str>,
    nearest: &'a str,
    phase: f64,
    distance: f64,
    guided: bool,
    heading_to: &'a str,
    force: [f64; 3],
    guide_wrench: [f64; 6],
}

/// What identifies a recorded guided trial.
#[derive(Debug, Clone, Copy)]
pub struct GuideInfo<'a> {
    /// The objects' frame names, in placement order.
    pub frames: &'a [String],
    /// The analyses (skill names), in placement order.
    pub analyses: &'a [String],
    /// The trial's index.
    pub trial: usize,
    /// The sweep's seed.
    pub seed: u64,
}

/// Writes a guided trial to `path` (atomically; an existing file only with `force`): the topics
/// of a replay run with `/tf` world -> each object, `/replay/command` in the world frame and
/// `/replay/state` a [`GUIDE_STATE`], and the metadata record [`GUIDE_METADATA`].
pub fn write_guide_run(
    path: &Path,
    objects: &[crate::replay::guide::GuideObject<'_>],
    robot: &Robot,
    chain: &Chain,
    info: &GuideInfo<'_>,
    run: &crate::replay::guide::GuideRun,
    force: bool,
) -> Result<PathBuf> {
    let last = run.plan.goals.last().map_or(0, |g| g.object);
    let mut meta = RecordingMeta::new(RecordingKind::RobotRun, "geomimic guide", "");
    meta.task = "shared-control".into();
    if let Some(o) = objects.get(last) {
        meta.object = o.skill.object.clone();
    }
    meta.dimension = 3;
    meta.seed = Some(info.seed);
    meta.extra.insert("robot".into(), robot.name.clone());
    meta.extra.insert("frame".into(), chain.frame.clone());
    meta.extra
        .insert("analyses".into(), info.analyses.join(","));
    let frame = |i: usize| info.frames.get(i).map_or("object", |s| s.as_str());
    let v = &run.verdict;
    let mut m = BTreeMap::new();
    m.insert("trial".into(), info.trial.to_string());
    m.insert("seed".into(), info.seed.to_string());
    m.insert("guided".into(), run.guided.to_string());
    m.insert(
        "goals".into(),
        run.plan
            .goals
            .iter()
            .map(|g| frame(g.object))
            .collect::<Vec<_>>()
            .join(">"),
    );
    m.insert(
        "goal_times_s".into(),
        serde_json::to_string(&run.goal_times).unwrap_or_default(),
    );
    m.insert("settled".into(), run.settled.to_string());
    m.insert("success".into(), v.success.to_string());
    m.insert(
        "failed_criterion".into(),
        v.failed_criterion
            .map(|c| c.to_string())
            .unwrap_or_default(),
    );
    m.insert("reason".into(), v.reason.clone());
    m.insert("effort_ns".into(), run.effort.to_string());
    m.insert(
        "intention_share".into(),
        run.intention_share()
            .map(|x| x.to_string())
            .unwrap_or_default(),
    );
    m.insert(
        "switch_delay_s".into(),
        run.switch_delay()
            .map(|x| x.to_string())
            .unwrap_or_default(),
    );
    for (i, o) in objects.iter().enumerate() {
        m.insert(format!("world_T_{}", frame(i)), seven(&o.world_t_object));
    }
    let mut w = RecordingWriter::create(path, force)?;
    w.write_meta(&meta)?;
    w.write_metadata(GUIDE_METADATA, &m)?;
    w.attach(
        &format!("{}.urdf", robot.name),
        "application/xml",
        robot.urdf.as_bytes(),
    )?;
    let names: Vec<String> = chain.joint_names().iter().map(|s| s.to_string()).collect();
    let world = robot.root.as_str();
    for (i, o) in objects.iter().enumerate() {
        w.write_transform(world, frame(i), 0, &o.world_t_object)?;
    }
    let mut previous: Option<(u64, &[f64])> = None;
    for s in &run.samples {
        let t = (s.t * 1e9).round() as u64;
        let js = JointState::at(t, names.clone(), s.q.clone(), velocity(previous, t, &s.q));
        w.write_joint_state(t, &js)?;
        w.write_pose(TOPIC_ROBOT_EE_POSE, world, t, &s.ee_world)?;
        w.write_pose(TOPIC_REPLAY_COMMAND, world, t, &s.command)?;
        w.write_json_message(
            TOPIC_REPLAY_STATE,
            GUIDE_STATE,
            GUIDE_STATE_SCHEMA,
            t,
            &GuideState {
                object: s.intention.object.map(frame),
                nearest: frame(s.intention.nearest),
                phase: s.intention.phase,
                distance: s.intention.distance,
                guided: s.stiffness.iter().any(|k| *k > 0.0),
                heading_to: frame(s.heading_to),
                force: s.operator_force,
                guide_wrench: s.guide_wrench,
            },
        )?;
        previous = Some((t, &s.q));
    }
    w.finish()
}

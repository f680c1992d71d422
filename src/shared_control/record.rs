//! A guided trial written as an MCAP robot run: the topics of a replay run
//! ([`crate::replay::record`]) with `/tf` world -> each object, `/replay/command` in the world
//! frame, `/replay/state` a [`GUIDE_STATE`] and the metadata record [`GUIDE_METADATA`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{GuideObject, GuideRun};
use crate::error::Result;
use crate::replay::record::{
    TOPIC_REPLAY_COMMAND, TOPIC_REPLAY_STATE, insert_verdict, open_run, seven, velocity,
};
use crate::robot::{Chain, Robot};
use crate::store::schema::{JointState, TOPIC_ROBOT_EE_POSE};
use crate::store::{RecordingKind, RecordingMeta};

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
    objects: &[GuideObject<'_>],
    robot: &Robot,
    chain: &Chain,
    info: &GuideInfo<'_>,
    run: &GuideRun,
    force: bool,
) -> Result<PathBuf> {
    let last = run.plan.goals.last().map_or(0, |g| g.object);
    let mut meta = RecordingMeta::new(RecordingKind::RobotRun, "geomimic guide", "");
    meta.task = "shared-control".into();
    if let Some(o) = objects.get(last) {
        meta.object = o.skill.object.clone();
    }
    meta.dimension = crate::coords::Dimension::Spatial;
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
    insert_verdict(&mut m, v);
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
    let mut w = open_run(path, force, &meta, GUIDE_METADATA, &m, robot)?;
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

//! A recording as a ROS 2 bag: rosbag2's MCAP storage (profile `ros2`), CDR messages of the
//! standard types with their `ros2msg` definitions ([`super::cdr`]), so that `ros2 bag play`,
//! RViz (through a bag player), Foxglove and the PyPI `rosbags` reader open it.
//!
//! From a geomimic recording (a replay run, a guided run, an ingested robot run or a
//! demonstration):
//! - each JSON `sensor_msgs/msg/JointState` topic becomes `/joint_states` (names, positions,
//!   velocities and efforts as they are);
//! - each `foxglove.PoseInFrame` topic becomes a `geometry_msgs/msg/PoseStamped` topic of the
//!   same name and frame (`/robot/ee_pose` the end effector, `/replay/command` the command);
//! - `/tf` becomes a `tf2_msgs/msg/TFMessage` topic: the recording's own transforms (world, that
//!   is the robot's root link, to `object`) and, at each joint state, every joint of the
//!   attached URDF as parent link to child link, `T = FK(parent)^-1 FK(child)`;
//! - the metadata records (provenance, the trial and its verdict) become one
//!   `std_msgs/msg/String` on `/metadata` at the first log time, a JSON object of the records
//!   by name (sorted keys), and the URDF one on `/robot_description`; the metadata records
//!   and attachments are copied as they are too.
//!
//! Every header stamp equals its message's log time. Messages are written in log-time order
//! (the recording's order where times are equal). Other topics (the controller's
//! `/replay/state`, marker tracks) are not standard messages and are counted as skipped.

use crate::error::{Error, McapError, Result};
use std::collections::BTreeMap;
use std::path::Path;

use super::cdr::{
    JOINT_STATE, POSE_STAMPED, STRING, Stamp, TF_MESSAGE, Transform, definition,
    encode_joint_state, encode_pose_stamped, encode_string, encode_tf_message,
};
use super::mcap_write::McapEncoder;
use super::scan;
use super::schema::{
    FRAME_TRANSFORM, FrameTransform, JointState, POSE_IN_FRAME, Pose, PoseInFrame, Quaternion,
    TOPIC_TF, Vector3,
};
use crate::coords::Pose3;
use crate::robot::Robot;

/// The bag's joint state topic.
pub const TOPIC_JOINT_STATES: &str = "/joint_states";
/// The bag's metadata topic (`std_msgs/msg/String`, JSON).
pub const TOPIC_METADATA: &str = "/metadata";
/// The bag's URDF topic (`std_msgs/msg/String`).
pub const TOPIC_ROBOT_DESCRIPTION: &str = "/robot_description";

/// What [`ros2_bag`] wrote.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Ros2Bag {
    /// The bag's bytes.
    pub bytes: Vec<u8>,
    /// Messages per topic, sorted by topic.
    pub messages: BTreeMap<String, usize>,
    /// Messages of the recording that have no standard type here.
    pub skipped: usize,
}

/// One message to write: its topic, type, log time and CDR bytes.
struct Out {
    topic: String,
    ty: &'static str,
    log_time: u64,
    data: Vec<u8>,
}

/// What a recording holds, read once.
#[derive(Default)]
struct Read {
    out: Vec<Out>,
    /// Joint states with their log times, for the links' transforms.
    joints: Vec<(u64, JointState)>,
    skipped: usize,
}

/// `source` at message `n` (1-based) of `topic` in `file`, logged at `t` ns.
fn at_message(file: &Path, topic: &str, n: usize, t: u64, source: Error) -> Error {
    McapError::AtMessage {
        path: file.to_path_buf(),
        topic: topic.to_string(),
        message: n,
        log_time: t,
        source: Box::new(source),
    }
    .into()
}

/// The stamp of log time `t` (ns) of message `n` on `topic` in `file`.
fn stamp(file: &Path, topic: &str, n: usize, t: u64) -> Result<Stamp> {
    Stamp::from_nanos(t).ok_or_else(|| {
        let reason = "log time past the int32 seconds of builtin_interfaces/Time".into();
        at_message(file, topic, n, t, McapError::Cdr { reason }.into())
    })
}

fn json<T: serde::de::DeserializeOwned>(
    file: &Path,
    topic: &str,
    n: usize,
    t: u64,
    data: &[u8],
) -> Result<T> {
    serde_json::from_slice(data)
        .map_err(|source| at_message(file, topic, n, t, Error::Json { source }))
}

/// The recording's messages as CDR ones (the links' transforms come later).
fn read(file: &Path) -> Result<(Read, super::Scan)> {
    let mut r = Read::default();
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let scanned = scan(file, |m| {
        let topic = m.channel.topic.as_str();
        let n = counts.entry(topic.to_string()).or_insert(0);
        *n += 1;
        let n = *n;
        let t = m.log_time;
        let schema = m.schema.map(|s| s.name.as_str()).unwrap_or("");
        if m.channel.message_encoding != "json" {
            r.skipped += 1;
            return Ok(());
        }
        let at = stamp(file, topic, n, t)?;
        match schema {
            s if s == super::schema::JOINT_STATE => {
                let js: JointState = json(file, topic, n, t, m.data)?;
                r.out.push(Out {
                    topic: TOPIC_JOINT_STATES.into(),
                    ty: JOINT_STATE,
                    log_time: t,
                    data: encode_joint_state(at, &js),
                });
                r.joints.push((t, js));
            }
            POSE_IN_FRAME => {
                let p: PoseInFrame = json(file, topic, n, t, m.data)?;
                r.out.push(Out {
                    topic: topic.into(),
                    ty: POSE_STAMPED,
                    log_time: t,
                    data: encode_pose_stamped(at, &p.frame_id, &p.pose),
                });
            }
            FRAME_TRANSFORM => {
                let f: FrameTransform = json(file, topic, n, t, m.data)?;
                let pose = Pose {
                    position: f.translation,
                    orientation: f.rotation,
                };
                let tf = Transform {
                    stamp: at,
                    parent: &f.parent_frame_id,
                    child: &f.child_frame_id,
                    pose,
                };
                r.out.push(Out {
                    topic: TOPIC_TF.into(),
                    ty: TF_MESSAGE,
                    log_time: t,
                    data: encode_tf_message(&[tf]),
                });
            }
            _ => r.skipped += 1,
        }
        Ok(())
    })?;
    let scanned = scanned.undamaged()?;
    Ok((r, scanned))
}

fn ros_pose(p: &Pose3) -> Pose {
    let q = p.orientation.quaternion();
    Pose {
        position: Vector3 {
            x: p.position.x,
            y: p.position.y,
            z: p.position.z,
        },
        orientation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// At each joint state, one `/tf` message with every joint of `robot` as parent link to child
/// link, `FK(parent)^-1 FK(child)`, the joints matched by name (a joint the state lacks at 0).
fn link_transforms(robot: &Robot, joints: &[(u64, JointState)]) -> Result<Vec<Out>> {
    let links: Vec<(&str, &str, crate::robot::Chain)> = robot
        .joints
        .iter()
        .map(|j| Ok((j.parent.as_str(), j.child.as_str(), robot.chain(&j.child)?)))
        .collect::<Result<_>>()?;
    let mut out = Vec::with_capacity(joints.len());
    for (t, js) in joints {
        let at = Stamp::from_nanos(*t).unwrap_or(Stamp { sec: 0, nanosec: 0 });
        let value = |name: &str| {
            js.name
                .iter()
                .position(|n| n == name)
                .and_then(|i| js.position.get(i).copied())
                .unwrap_or(0.0)
        };
        let mut world: BTreeMap<&str, Pose3> = BTreeMap::new();
        world.insert(robot.root.as_str(), Pose3::identity());
        for (_, child, chain) in &links {
            let q: Vec<f64> = chain.joint_names().iter().map(|n| value(n)).collect();
            let f = chain.forward_unchecked(&q, false);
            world.insert(
                child,
                Pose3 {
                    position: f.position,
                    orientation: f.orientation(),
                },
            );
        }
        let poses: Vec<Pose> = links
            .iter()
            .map(|(parent, child, _)| {
                let p = world.get(parent).copied().unwrap_or_else(Pose3::identity);
                let c = world.get(child).copied().unwrap_or_else(Pose3::identity);
                ros_pose(&p.inverse().compose(&c))
            })
            .collect();
        let tfs: Vec<Transform<'_>> = links
            .iter()
            .zip(poses)
            .map(|((parent, child, _), pose)| Transform {
                stamp: at,
                parent,
                child,
                pose,
            })
            .collect();
        out.push(Out {
            topic: TOPIC_TF.into(),
            ty: TF_MESSAGE,
            log_time: *t,
            data: encode_tf_message(&tfs),
        });
    }
    Ok(out)
}

/// The recording at `file` as a ROS 2 bag (see the module documentation). Refuses a damaged
/// recording and a message that does not decode, naming the topic and the message.
pub fn ros2_bag(file: &Path) -> Result<Ros2Bag> {
    let (mut r, scanned) = read(file)?;
    let urdf = scanned
        .attachments
        .iter()
        .find(|a| a.name.ends_with(".urdf"))
        .map(|a| {
            (
                a.name.clone(),
                String::from_utf8_lossy(&a.data).into_owned(),
            )
        });
    if let Some((name, text)) = &urdf
        && !r.joints.is_empty()
    {
        let robot = Robot::from_urdf_str(text, name)?;
        let links = link_transforms(&robot, &r.joints)?;
        r.out.extend(links);
    }
    let first = r.out.iter().map(|o| o.log_time).min().unwrap_or(0);
    let records: BTreeMap<&str, &BTreeMap<String, String>> = scanned
        .metadata
        .iter()
        .map(|(n, m)| (n.as_str(), m))
        .collect();
    let metadata = serde_json::to_string(&records).map_err(|source| Error::Json { source })?;
    r.out.push(Out {
        topic: TOPIC_METADATA.into(),
        ty: STRING,
        log_time: first,
        data: encode_string(&metadata),
    });
    if let Some((_, text)) = &urdf {
        r.out.push(Out {
            topic: TOPIC_ROBOT_DESCRIPTION.into(),
            ty: STRING,
            log_time: first,
            data: encode_string(text),
        });
    }
    // Log-time order, the recording's order among equal times.
    r.out.sort_by_key(|o| o.log_time);
    let bytes = encode(file, &r.out, &scanned)?;
    let mut messages = BTreeMap::new();
    for o in &r.out {
        *messages.entry(o.topic.clone()).or_insert(0) += 1;
    }
    Ok(Ros2Bag {
        bytes,
        messages,
        skipped: r.skipped,
    })
}

/// The QoS profile of a channel as rosbag2 records it (reliable, volatile; the URDF's topic
/// transient local, as `robot_state_publisher` offers it), in its YAML form.
fn qos(topic: &str) -> String {
    let durability = if topic == TOPIC_ROBOT_DESCRIPTION {
        1
    } else {
        2
    };
    format!(
        "- history: 3\n  depth: 0\n  reliability: 1\n  durability: {durability}\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false"
    )
}

/// The bag's bytes: header, a schema and a channel per topic, the messages, the recording's
/// metadata records and attachments.
fn encode(file: &Path, out: &[Out], scanned: &super::Scan) -> Result<Vec<u8>> {
    let io = |source| Error::Io {
        path: file.to_path_buf(),
        source,
    };
    let library = format!("geomimic {}", env!("CARGO_PKG_VERSION"));
    let mut w = McapEncoder::new(Vec::new(), "ros2", &library, 3, 1 << 20).map_err(io)?;
    let mut channels: BTreeMap<&str, u16> = BTreeMap::new();
    let mut sequence: BTreeMap<u16, u32> = BTreeMap::new();
    for o in out {
        let id = match channels.get(o.topic.as_str()) {
            Some(id) => *id,
            None => {
                let text = definition(o.ty).unwrap_or_default();
                let schema = w.add_schema(o.ty, "ros2msg", text.as_bytes());
                let meta: BTreeMap<String, String> =
                    [("offered_qos_profiles".to_string(), qos(&o.topic))].into();
                let id = w.add_channel(schema, &o.topic, "cdr", &meta);
                channels.insert(&o.topic, id);
                id
            }
        };
        let seq = sequence.entry(id).or_insert(0);
        *seq += 1;
        w.write_message(id, *seq, o.log_time, o.log_time, |buf| {
            buf.extend_from_slice(&o.data);
            Ok::<_, std::convert::Infallible>(())
        })
        .map_err(|e| match e {
            super::mcap_write::MessageError::Io(e) => io(e),
            super::mcap_write::MessageError::Encode(never) => match never {},
        })?;
    }
    for (name, m) in &scanned.metadata {
        w.write_metadata(name, m).map_err(io)?;
    }
    for a in &scanned.attachments {
        w.attach(0, 0, &a.name, &a.media_type, &a.data)
            .map_err(io)?;
    }
    w.finish().map_err(io)
}

/// Writes the recording at `file` as the ROS 2 bag `out` ([`ros2_bag`]): to a temporary file
/// renamed at the end, an existing `out` only with `force`. Checks before reading anything that
/// `out` may be written, so an unwritable target fails at once and loses nothing.
pub fn write_ros2_bag(file: &Path, out: &Path, force: bool) -> Result<Ros2Bag> {
    if out.exists() && !force {
        return Err(Error::Exists {
            path: out.to_path_buf(),
        });
    }
    check_writable(out)?;
    let bag = ros2_bag(file)?;
    super::write_file_atomic(out, &bag.bytes, true)?;
    Ok(bag)
}

/// Whether a file can be created beside `out` (in its folder, which must exist): an empty
/// temporary file is created and removed.
pub fn check_writable(out: &Path) -> Result<()> {
    let tmp = super::temporary(out);
    std::fs::File::create(&tmp)
        .and_then(|_| std::fs::remove_file(&tmp))
        .map_err(|source| Error::Io {
            path: out.to_path_buf(),
            source,
        })
}

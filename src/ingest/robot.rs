//! Robot runs: joint positions over time, from a table (`t,q1..qN`, optionally `dq1..dqN`) or
//! from a ROS 2 bag in MCAP (`sensor_msgs/msg/JointState` in CDR, as `ros2 bag record` writes
//! it), joints matched by name. The recording holds `/robot/joint_states`, their forward
//! kinematics on `/robot/ee_pose` (frame = the robot's root link) and the URDF as an attachment.

use crate::error::{Error, McapError, Result, TableError};
use std::path::{Path, PathBuf};

use crate::coords::Pose3;
use crate::ingest::demos::{order_rows, provenance, sha256_file};
use crate::ingest::export::{at_message, joint_indices, positions_at};
use crate::ingest::{Table, TableFormat};
use crate::object::ObjectSpec;
use crate::robot::{Chain, Robot};
use crate::store::cdr::decode_joint_state;
use crate::store::schema::{JOINT_STATE, JointState, TOPIC_ROBOT_EE_POSE};
use crate::store::{RecordingKind, RecordingWriter, scan};

/// Options of [`ingest_robot`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotOptions {
    /// A URDF file; the built-in Panda when `None`.
    pub urdf: Option<PathBuf>,
    /// The frame whose pose is recorded; the robot's default frame when `None`.
    pub frame: Option<String>,
    /// For bags: the JointState topic, needed only when there are several.
    pub topic: Option<String>,
    /// The task.
    pub task: String,
    /// The object, if any.
    pub object: Option<ObjectSpec>,
    /// Sort by time instead of rejecting times that go backwards (tables).
    pub sort: bool,
    /// Overwrite an existing recording.
    pub force: bool,
}

/// Joint positions (and velocities, possibly empty) over time, in the chain's joint order.
struct Samples {
    times: Vec<u64>,
    q: Vec<Vec<f64>>,
    dq: Vec<Vec<f64>>,
}

fn read_table(file: &Path, chain: &Chain, sort: bool) -> Result<Samples> {
    let n = chain.dof();
    let expected = format!(
        "expected t,q1..q{n} (optionally dq1..dq{n}) for joints {}",
        chain.joint_names().join(", ")
    );
    let numeric: Vec<String> = (1..=n)
        .flat_map(|i| [format!("q{i}"), format!("dq{i}")])
        .collect();
    let numeric: Vec<&str> = numeric.iter().map(String::as_str).collect();
    let table = Table::read_with_numbers(file, &numeric)?;
    let times = table.times(&expected)?;
    let q: Vec<Vec<f64>> = (1..=n)
        .map(|i| table.f64_column(&format!("q{i}"), &expected))
        .collect::<Result<_>>()?;
    let has_dq = (1..=n).any(|i| table.has(&format!("dq{i}")));
    let dq: Vec<Vec<f64>> = if has_dq {
        (1..=n)
            .map(|i| table.f64_column(&format!("dq{i}"), &expected))
            .collect::<Result<_>>()?
    } else {
        Vec::new()
    };
    if table.height() == 0 {
        return Err(TableError::NoRows {
            path: file.to_path_buf(),
        }
        .into());
    }
    let mut rows: Vec<usize> = (0..table.height()).collect();
    order_rows(file, &mut rows, &times, sort)?;
    let mut s = Samples {
        times: Vec::with_capacity(rows.len()),
        q: Vec::with_capacity(rows.len()),
        dq: Vec::with_capacity(rows.len()),
    };
    for r in rows {
        let qr: Vec<f64> = q.iter().map(|c| c[r]).collect();
        chain.check(&qr).map_err(|e| TableError::AtRow {
            path: file.to_path_buf(),
            row: r + 1,
            source: Box::new(e),
        })?;
        s.times.push(times[r]);
        s.q.push(qr);
        s.dq.push(dq.iter().map(|c| c[r]).collect());
    }
    Ok(s)
}

/// Reads the joint states of a bag (or any MCAP file): `topic`, or its one JointState topic.
fn read_bag(file: &Path, chain: &Chain, topic: Option<&str>) -> Result<Samples> {
    let chosen = joint_state_topic(file, topic)?;
    read_joint_states(file, chain, &chosen)
}

/// The JointState topic to read: `topic` where the file has it, else the file's only one.
/// Refuses a damaged file, a missing topic, none and several.
fn joint_state_topic(file: &Path, topic: Option<&str>) -> Result<String> {
    // First pass over the channels: which JointState topics are there?
    let probe = scan(file, |_| Ok(()))?;
    let probe = probe.undamaged()?;
    let topics: Vec<&str> = probe
        .channels
        .values()
        .filter(|c| {
            probe
                .schemas
                .get(&c.schema_id)
                .is_some_and(|s| s.name == JOINT_STATE)
        })
        .map(|c| c.topic.as_str())
        .collect();
    Ok(match (topic, topics.as_slice()) {
        (Some(t), _) if topics.contains(&t) => t.to_string(),
        (Some(t), _) => {
            let mut found: Vec<String> = topics.iter().map(|t| t.to_string()).collect();
            found.sort();
            return Err(McapError::NoSuchTopic {
                path: file.to_path_buf(),
                topic: t.to_string(),
                kind: JOINT_STATE.to_string(),
                found,
            }
            .into());
        }
        (None, [one]) => one.to_string(),
        (None, []) => {
            return Err(McapError::NoTopicOfSchema {
                path: file.to_path_buf(),
                schema: JOINT_STATE,
            }
            .into());
        }
        (None, many) => {
            let mut topics: Vec<String> = many.iter().map(|t| t.to_string()).collect();
            topics.sort();
            return Err(McapError::AmbiguousTopic {
                path: file.to_path_buf(),
                schema: JOINT_STATE,
                topics,
            }
            .into());
        }
    })
}

/// Every JointState message on `chosen`: the chain's joints matched by name, checked against
/// their limits, log times strictly increasing.
fn read_joint_states(file: &Path, chain: &Chain, chosen: &str) -> Result<Samples> {
    let names: Vec<String> = chain.joint_names().iter().map(|s| s.to_string()).collect();
    let mut s = Samples {
        times: Vec::new(),
        q: Vec::new(),
        dq: Vec::new(),
    };
    let mut index = 0usize;
    let result = scan(file, |m| {
        if m.channel.topic != chosen {
            return Ok(());
        }
        index += 1;
        let bad = |source: Error| at_message(file, chosen, index, m.log_time, source);
        let js: JointState = match m.channel.message_encoding.as_str() {
            "cdr" => decode_joint_state(m.data)
                .map_err(|reason| bad(McapError::Cdr { reason }.into()))?,
            "json" => {
                serde_json::from_slice(m.data).map_err(|source| bad(Error::Json { source }))?
            }
            other => {
                return Err(bad(McapError::UnsupportedEncoding {
                    encoding: other.to_string(),
                    expected: "cdr or json",
                }
                .into()));
            }
        };
        let at = joint_indices(file, index, &names, &js)?;
        let q = positions_at(&js, &names, &at).map_err(bad)?;
        // Velocities where the message has one per joint, matched like the positions.
        let dq: Vec<f64> = if js.velocity.len() == js.name.len() {
            at.iter().map(|&i| js.velocity[i]).collect()
        } else {
            Vec::new()
        };
        chain.check(&q).map_err(bad)?;
        if let Some(&prev) = s.times.last()
            && m.log_time <= prev
        {
            return Err(bad(McapError::LogTimeOrder { previous: prev }.into()));
        }
        s.times.push(m.log_time);
        s.q.push(q);
        s.dq.push(dq);
        Ok(())
    })?;
    result.undamaged()?;
    if s.times.is_empty() {
        return Err(TableError::NoRows {
            path: file.to_path_buf(),
        }
        .into());
    }
    Ok(s)
}

/// Ingests one robot run into `out_dir/<stem>.mcap`; returns the file written.
pub fn ingest_robot(file: &Path, out_dir: &Path, opts: &RobotOptions) -> Result<PathBuf> {
    let robot = Robot::from_urdf_or_panda(opts.urdf.as_deref())?;
    let frame = opts
        .frame
        .clone()
        .unwrap_or_else(|| robot.default_frame().to_string());
    let chain = robot.chain(&frame)?;
    let is_bag = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    let samples = if is_bag {
        read_bag(file, &chain, opts.topic.as_deref())?
    } else {
        TableFormat::from_path(file)?;
        read_table(file, &chain, opts.sort)?
    };
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    let out = out_dir.join(format!("{stem}.mcap"));
    let mut meta = provenance(
        RecordingKind::RobotRun,
        file,
        &sha256_file(file)?,
        out_dir,
        &opts.task,
    )?;
    if let Some(o) = &opts.object {
        meta.object = o.clone();
    }
    meta.extra.insert("robot".into(), robot.name.clone());
    meta.extra.insert("frame".into(), frame.clone());
    let mut w = RecordingWriter::create(&out, opts.force)?;
    w.write_meta(&meta)?;
    let urdf_name = opts
        .urdf
        .as_ref()
        .and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "panda.urdf".into());
    w.attach(&urdf_name, "application/xml", robot.urdf.as_bytes())?;
    let names: Vec<String> = chain.joint_names().iter().map(|s| s.to_string()).collect();
    for ((t, q), dq) in samples.times.iter().zip(&samples.q).zip(&samples.dq) {
        let state = chain.forward_unchecked(q, false);
        let js = JointState::at(*t, names.clone(), q.clone(), dq.clone());
        w.write_joint_state(*t, &js)?;
        let pose = Pose3 {
            position: state.position,
            orientation: state.orientation(),
        };
        w.write_pose(TOPIC_ROBOT_EE_POSE, &robot.root, *t, &pose)?;
    }
    w.finish()
}

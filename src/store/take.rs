//! The typed view of a recording: its provenance, poses, joint states, transforms and
//! attachments, decoded while streaming through the file.

use crate::error::{Error, McapError, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Quaternion as NQuaternion, UnitQuaternion, Vector3};

use super::meta::RecordingMeta;
use super::reader::{AttachmentInfo, scan};
use super::schema::*;
use super::writer::METADATA_NAME;
use crate::coords::Pose3;

/// A pose message: log time (ns), frame and pose.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedPose {
    /// Log time, ns.
    pub time: u64,
    /// Frame of reference.
    pub frame_id: String,
    /// The pose (orientation normalised).
    pub pose: Pose3,
}

/// One take, decoded.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Take {
    /// The file.
    pub path: PathBuf,
    /// Provenance, when the file has a `geomimic.recording` record.
    pub meta: Option<RecordingMeta>,
    /// `foxglove.PoseInFrame` messages per topic, in file order.
    pub poses: BTreeMap<String, Vec<StampedPose>>,
    /// Joint states (`/robot/joint_states` or any JSON JointState topic) with their log times.
    pub joint_states: Vec<(u64, JointState)>,
    /// `foxglove.FrameTransform` messages with their log times.
    pub transforms: Vec<(u64, FrameTransform)>,
    /// Attachments.
    pub attachments: Vec<AttachmentInfo>,
    /// Messages on channels this reader does not decode (other schemas or encodings).
    pub skipped: usize,
    /// Damage found (the take holds what came before it).
    pub warnings: Vec<String>,
    /// Every metadata record, `(name, map)`, in file order (`geomimic.recording` included).
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
}

impl Take {
    /// The demonstrated end-effector poses (`/demo/ee_pose`), empty if none.
    pub fn demo_poses(&self) -> &[StampedPose] {
        self.poses
            .get(TOPIC_DEMO_EE_POSE)
            .map_or(&[], |v| v.as_slice())
    }
}

pub(crate) fn pose_of(position: Vector3<f64>, q: &Quaternion) -> Pose3 {
    Pose3 {
        position,
        orientation: UnitQuaternion::from_quaternion(NQuaternion::new(q.w, q.x, q.y, q.z)),
    }
}

/// Reads one recording, streaming. Malformed JSON in a known schema is an error naming the
/// file, topic and message; damage to the file is a warning.
pub fn read_take(path: &Path) -> Result<Take> {
    let mut take = Take {
        path: path.to_path_buf(),
        ..Take::default()
    };
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let s = scan(path, |m| {
        let n = counts.entry(m.channel.topic.clone()).or_default();
        *n += 1;
        let schema = m.schema.map_or("", |s| s.name.as_str());
        if m.channel.message_encoding != "json" {
            take.skipped += 1;
            return Ok(());
        }
        let bad = |source: serde_json::Error| McapError::AtMessage {
            path: path.to_path_buf(),
            topic: m.channel.topic.clone(),
            message: *n,
            log_time: m.log_time,
            source: Box::new(Error::Json { source }),
        };
        match schema {
            POSE_IN_FRAME => {
                let p: PoseInFrame = serde_json::from_slice(m.data).map_err(bad)?;
                let v = p.pose.position;
                take.poses
                    .entry(m.channel.topic.clone())
                    .or_default()
                    .push(StampedPose {
                        time: m.log_time,
                        frame_id: p.frame_id,
                        pose: pose_of(Vector3::new(v.x, v.y, v.z), &p.pose.orientation),
                    });
            }
            JOINT_STATE => {
                let j: JointState = serde_json::from_slice(m.data).map_err(bad)?;
                take.joint_states.push((m.log_time, j));
            }
            FRAME_TRANSFORM => {
                let t: FrameTransform = serde_json::from_slice(m.data).map_err(bad)?;
                take.transforms.push((m.log_time, t));
            }
            _ => take.skipped += 1,
        }
        Ok(())
    })?;
    take.meta = s
        .metadata
        .iter()
        .find(|(name, _)| name == METADATA_NAME)
        .map(|(_, m)| RecordingMeta::from_map(m))
        .transpose()?;
    take.attachments = s.attachments;
    take.warnings = s.warnings;
    take.metadata = s.metadata;
    Ok(take)
}

/// The recordings named by `inputs`: files as given, folders expanded to their `*.mcap` files
/// (sorted by name, not recursing).
pub fn recording_files(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|source| Error::Io {
                    path: p.clone(),
                    source,
                })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|e| e == "mcap"))
                .collect();
            v.sort();
            out.extend(v);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Expands files, folders and `folder/prefix*suffix` patterns, sorted within each entry.
pub fn expand_recordings(entries: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for e in entries {
        let name = e
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if let Some((prefix, suffix)) = name.split_once('*') {
            let dir = e.parent().unwrap_or(Path::new("."));
            let mut v: Vec<PathBuf> = recording_files(&[dir.to_path_buf()])?
                .into_iter()
                .filter(|f| {
                    let n = f
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    n.starts_with(prefix)
                        && n.ends_with(suffix)
                        && n.len() >= prefix.len() + suffix.len()
                })
                .collect();
            v.sort();
            if v.is_empty() {
                return Err(McapError::NoRecordingsMatch { pattern: e.clone() }.into());
            }
            out.extend(v);
        } else {
            out.extend(recording_files(std::slice::from_ref(e))?);
        }
    }
    if out.is_empty() {
        return Err(Error::Empty { what: "recordings" });
    }
    Ok(out)
}

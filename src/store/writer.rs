//! Writing recordings: one MCAP file per take, zstd chunks (level 1, single-threaded), summary with chunk indexes and
//! statistics, JSON messages with JSON Schemas. The file is written under a temporary name
//! beside the destination and renamed by [`RecordingWriter::finish`]; dropped unfinished, the
//! temporary file is removed, so no partial recording is ever left behind.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use nalgebra::UnitQuaternion;

use super::meta::RecordingMeta;
use super::schema::*;
use crate::coords::Pose3;
use crate::error::{Error, Result};

/// Name of the metadata record that holds [`RecordingMeta`].
pub const METADATA_NAME: &str = "geomimic.recording";

/// Writes one recording.
pub struct RecordingWriter {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    tmp: PathBuf,
    dest: PathBuf,
    force: bool,
    schemas: BTreeMap<&'static str, u16>,
    /// Channel id, last log time and message count per topic.
    channels: BTreeMap<String, (u16, Option<u64>, u32)>,
    /// Reused serialisation buffer.
    buf: Vec<u8>,
}

fn mcap_error(path: &Path, e: mcap::McapError) -> Error {
    Error::Mcap {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// `(x, y, z, w)` of a unit quaternion.
fn quaternion(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

/// Appends the JSON of a `foxglove.PoseInFrame` to `buf`: the bytes serde_json writes for
/// [`PoseInFrame`] (fields in declaration order, integers by itoa, floats as the shortest text
/// that reads back to the same `f64` by zmij, non-finite floats as `null`), without going
/// through serde. Ingest writes one per pose, so this is its hot path.
pub fn pose_in_frame_json(buf: &mut Vec<u8>, time: Time, frame_id: &str, pose: &Pose3) {
    let mut int = itoa::Buffer::new();
    let mut float = zmij::Buffer::new();
    let mut number = |buf: &mut Vec<u8>, v: f64| {
        if v.is_finite() {
            buf.extend_from_slice(float.format_finite(v).as_bytes());
        } else {
            buf.extend_from_slice(b"null");
        }
    };
    buf.extend_from_slice(b"{\"timestamp\":{\"sec\":");
    buf.extend_from_slice(int.format(time.sec).as_bytes());
    buf.extend_from_slice(b",\"nsec\":");
    buf.extend_from_slice(int.format(time.nsec).as_bytes());
    buf.extend_from_slice(b"},\"frame_id\":");
    // A &str always serialises; the escaping is serde_json's own.
    let _ = serde_json::to_writer(&mut *buf, frame_id);
    let (p, q) = (&pose.position, &pose.orientation);
    let fields: [(&[u8], f64); 7] = [
        (b",\"pose\":{\"position\":{\"x\":", p.x),
        (b",\"y\":", p.y),
        (b",\"z\":", p.z),
        (b"},\"orientation\":{\"x\":", q.i),
        (b",\"y\":", q.j),
        (b",\"z\":", q.k),
        (b",\"w\":", q.w),
    ];
    for (key, v) in fields {
        buf.extend_from_slice(key);
        number(buf, v);
    }
    buf.extend_from_slice(b"}}}");
}

impl RecordingWriter {
    /// Starts a recording at `dest`. Errors if `dest` exists and `force` is not set (it is then
    /// replaced only when [`RecordingWriter::finish`] succeeds).
    pub fn create(dest: &Path, force: bool) -> Result<Self> {
        if dest.exists() && !force {
            return Err(Error::Exists {
                path: dest.to_path_buf(),
            });
        }
        let dir = dest
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "recording.mcap".into());
        let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
        let file = File::create(&tmp).map_err(|source| Error::Io {
            path: tmp.clone(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // Level 1 and one thread: fast, and the same bytes on every machine.
            .compression_level(1)
            .compression_threads(0)
            .profile("")
            .library(format!("geomimic {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(dest, e));
        let writer = match writer {
            Ok(w) => w,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(e);
            }
        };
        Ok(Self {
            writer: Some(writer),
            tmp,
            dest: dest.to_path_buf(),
            force,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            buf: Vec::with_capacity(512),
        })
    }

    fn w(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>> {
        self.writer.as_mut().ok_or_else(|| Error::Mcap {
            path: self.dest.clone(),
            message: "writer already finished".into(),
        })
    }

    /// Writes the provenance record `geomimic.recording`.
    pub fn write_meta(&mut self, meta: &RecordingMeta) -> Result<()> {
        let dest = self.dest.clone();
        let record = mcap::records::Metadata {
            name: METADATA_NAME.to_string(),
            metadata: meta.to_map(),
        };
        self.w()?
            .write_metadata(&record)
            .map_err(|e| mcap_error(&dest, e))
    }

    /// Attaches a file (for example the URDF used for forward kinematics).
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<()> {
        let dest = self.dest.clone();
        let a = mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: std::borrow::Cow::Borrowed(data),
        };
        self.w()?.attach(&a).map_err(|e| mcap_error(&dest, e))
    }

    fn channel(&mut self, topic: &str, schema: &'static str, text: &'static str) -> Result<u16> {
        if let Some((id, _, _)) = self.channels.get(topic) {
            return Ok(*id);
        }
        let dest = self.dest.clone();
        let schema_id = match self.schemas.get(schema) {
            Some(id) => *id,
            None => {
                let id = self
                    .w()?
                    .add_schema(schema, "jsonschema", text.as_bytes())
                    .map_err(|e| mcap_error(&dest, e))?;
                self.schemas.insert(schema, id);
                id
            }
        };
        let id = self
            .w()?
            .add_channel(schema_id, topic, "json", &BTreeMap::new())
            .map_err(|e| mcap_error(&dest, e))?;
        self.channels.insert(topic.to_string(), (id, None, 0));
        Ok(id)
    }

    fn write_json<T: serde::Serialize>(
        &mut self,
        topic: &str,
        schema: &'static str,
        text: &'static str,
        log_time: u64,
        message: &T,
    ) -> Result<()> {
        let dest = self.dest.clone();
        self.write_encoded(topic, schema, text, log_time, |buf| {
            serde_json::to_writer(buf, message).map_err(|e| Error::Mcap {
                path: dest,
                message: e.to_string(),
            })
        })
    }

    /// Writes one message whose bytes `encode` appends to the (cleared) buffer.
    fn write_encoded(
        &mut self,
        topic: &str,
        schema: &'static str,
        text: &'static str,
        log_time: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<()>,
    ) -> Result<()> {
        let id = self.channel(topic, schema, text)?;
        let Some(entry) = self.channels.get_mut(topic) else {
            return Err(Error::Mcap {
                path: self.dest.clone(),
                message: format!("channel `{topic}` vanished"),
            });
        };
        if let Some(prev) = entry.1
            && log_time < prev
        {
            return Err(Error::TimeNotMonotonic {
                topic: topic.to_string(),
                previous: prev,
                got: log_time,
            });
        }
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: entry.2,
            log_time,
            publish_time: log_time,
        };
        entry.1 = Some(log_time);
        entry.2 += 1;
        self.buf.clear();
        encode(&mut self.buf)?;
        let dest = &self.dest;
        let writer = self.writer.as_mut().ok_or_else(|| Error::Mcap {
            path: dest.clone(),
            message: "writer already finished".into(),
        })?;
        writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| mcap_error(dest, e))?;
        Ok(())
    }

    /// Writes a `foxglove.PoseInFrame` at `log_time` nanoseconds.
    pub fn write_pose(
        &mut self,
        topic: &str,
        frame_id: &str,
        log_time: u64,
        pose: &Pose3,
    ) -> Result<()> {
        self.write_encoded(
            topic,
            POSE_IN_FRAME,
            POSE_IN_FRAME_SCHEMA,
            log_time,
            |buf| {
                pose_in_frame_json(buf, Time::from_nanos(log_time), frame_id, pose);
                Ok(())
            },
        )
    }

    /// Writes a `foxglove.FrameTransform` (the child's pose in the parent) on `/tf`.
    pub fn write_transform(
        &mut self,
        parent: &str,
        child: &str,
        log_time: u64,
        pose: &Pose3,
    ) -> Result<()> {
        let msg = FrameTransform {
            timestamp: Time::from_nanos(log_time),
            parent_frame_id: parent.to_string(),
            child_frame_id: child.to_string(),
            translation: Vector3 {
                x: pose.position.x,
                y: pose.position.y,
                z: pose.position.z,
            },
            rotation: quaternion(&pose.orientation),
        };
        self.write_json(
            TOPIC_TF,
            FRAME_TRANSFORM,
            FRAME_TRANSFORM_SCHEMA,
            log_time,
            &msg,
        )
    }

    /// Writes a joint state on `/robot/joint_states`.
    pub fn write_joint_state(&mut self, log_time: u64, state: &JointState) -> Result<()> {
        self.write_json(
            TOPIC_JOINT_STATES,
            JOINT_STATE,
            JOINT_STATE_SCHEMA,
            log_time,
            state,
        )
    }

    /// Finishes the file (summary, indexes, statistics), flushes it to disk and renames it to
    /// its destination. Every error is returned; on error nothing is left at the destination
    /// that was not there before.
    pub fn finish(mut self) -> Result<PathBuf> {
        let dest = self.dest.clone();
        let mut writer = self.writer.take().ok_or_else(|| Error::Mcap {
            path: dest.clone(),
            message: "writer already finished".into(),
        })?;
        writer.finish().map_err(|e| mcap_error(&dest, e))?;
        let buf = writer.into_inner();
        let file = buf.into_inner().map_err(|e| Error::Io {
            path: self.tmp.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(|source| Error::Io {
            path: self.tmp.clone(),
            source,
        })?;
        drop(file);
        if dest.exists() && !self.force {
            return Err(Error::Exists { path: dest });
        }
        std::fs::rename(&self.tmp, &dest).map_err(|source| Error::Io {
            path: dest.clone(),
            source,
        })?;
        Ok(dest)
    }
}

impl Drop for RecordingWriter {
    fn drop(&mut self) {
        if self.writer.is_some() || self.tmp.exists() {
            self.writer = None;
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

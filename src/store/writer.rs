//! Writing recordings: one MCAP file per take, zstd chunks (level 1, single-threaded, 1 MiB),
//! summary with chunk indexes and statistics, JSON messages with JSON Schemas. The bytes are
//! those of `mcap::Writer` with these options; `super::mcap_write` writes them faster. The
//! file is written under a temporary name beside the destination and renamed by
//! [`RecordingWriter::finish`]; dropped unfinished, the temporary file is removed, so no partial
//! recording is ever left behind.

use crate::error::{Error, McapError, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use nalgebra::UnitQuaternion;

use super::mcap_write::{McapEncoder, MessageError};
use super::meta::RecordingMeta;
use super::schema::*;
use super::stale::temporary;
use crate::coords::Pose3;

/// Name of the metadata record that holds [`RecordingMeta`].
pub const METADATA_NAME: &str = "geomimic.recording";

/// zstd level of the chunks: fast, and the same bytes on every machine (one thread).
const ZSTD_LEVEL: i32 = 1;

/// Uncompressed bytes after which a message starts a new chunk (`mcap::Writer`'s default).
const CHUNK_SIZE: u64 = 1024 * 1024;

/// Writes one recording.
pub struct RecordingWriter {
    writer: Option<McapEncoder<BufWriter<File>>>,
    tmp: PathBuf,
    dest: PathBuf,
    force: bool,
    /// Channel id, last log time and message count per topic.
    channels: BTreeMap<String, (u16, Option<u64>, u32)>,
}

fn io_error(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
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
    buf.extend_from_slice(b"{\"timestamp\":{\"sec\":");
    buf.extend_from_slice(int.format(time.sec).as_bytes());
    buf.extend_from_slice(b",\"nsec\":");
    buf.extend_from_slice(int.format(time.nsec).as_bytes());
    buf.extend_from_slice(b"},\"frame_id\":");
    // A &str always serialises; the escaping is serde_json's own.
    let _ = serde_json::to_writer(&mut *buf, frame_id);
    let (p, q) = (&pose.position, &pose.orientation);
    // Written out field by field, so that every key is a copy of known length.
    let mut number = |buf: &mut Vec<u8>, key: &[u8], v: f64| {
        buf.extend_from_slice(key);
        if v.is_finite() {
            buf.extend_from_slice(float.format_finite(v).as_bytes());
        } else {
            buf.extend_from_slice(b"null");
        }
    };
    number(buf, b",\"pose\":{\"position\":{\"x\":", p.x);
    number(buf, b",\"y\":", p.y);
    number(buf, b",\"z\":", p.z);
    number(buf, b"},\"orientation\":{\"x\":", q.i);
    number(buf, b",\"y\":", q.j);
    number(buf, b",\"z\":", q.k);
    number(buf, b",\"w\":", q.w);
    buf.extend_from_slice(b"}}}");
}

/// Writes `bytes` to `dest` under a temporary name, flushed to disk, then renamed: a reader
/// never sees a partial file. Errors if `dest` exists and `force` is not set.
pub fn write_file_atomic(dest: &Path, bytes: &[u8], force: bool) -> Result<()> {
    if dest.exists() && !force {
        return Err(Error::Exists {
            path: dest.to_path_buf(),
        });
    }
    let tmp = temporary(dest);
    let io = |source| Error::Io {
        path: tmp.clone(),
        source,
    };
    let written = File::create(&tmp).and_then(|mut f| {
        std::io::Write::write_all(&mut f, bytes)?;
        f.sync_data()
    });
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    std::fs::rename(&tmp, dest).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        Error::Io {
            path: dest.to_path_buf(),
            source,
        }
    })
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
        let tmp = temporary(dest);
        let file = File::create(&tmp).map_err(|source| Error::Io {
            path: tmp.clone(),
            source,
        })?;
        let library = format!("geomimic {}", env!("CARGO_PKG_VERSION"));
        let writer = McapEncoder::new(BufWriter::new(file), "", &library, ZSTD_LEVEL, CHUNK_SIZE)
            .map_err(|e| io_error(&tmp, e));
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
            channels: BTreeMap::new(),
        })
    }

    fn w(&mut self) -> Result<&mut McapEncoder<BufWriter<File>>> {
        self.writer.as_mut().ok_or_else(|| {
            McapError::WriterFinished {
                path: self.dest.clone(),
            }
            .into()
        })
    }

    /// Writes the provenance record `geomimic.recording`.
    pub fn write_meta(&mut self, meta: &RecordingMeta) -> Result<()> {
        let tmp = self.tmp.clone();
        self.w()?
            .write_metadata(METADATA_NAME, &meta.to_map())
            .map_err(|e| io_error(&tmp, e))
    }

    /// Writes a metadata record `name` (for example `geomimic.trial`).
    pub fn write_metadata(&mut self, name: &str, map: &BTreeMap<String, String>) -> Result<()> {
        let tmp = self.tmp.clone();
        self.w()?
            .write_metadata(name, map)
            .map_err(|e| io_error(&tmp, e))
    }

    /// Writes one JSON message of the JSON Schema `schema_text` named `schema` on `topic`.
    pub fn write_json_message<T: serde::Serialize>(
        &mut self,
        topic: &str,
        schema: &'static str,
        schema_text: &'static str,
        log_time: u64,
        message: &T,
    ) -> Result<()> {
        self.write_json(topic, schema, schema_text, log_time, message)
    }

    /// Attaches a file (for example the URDF used for forward kinematics).
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<()> {
        let tmp = self.tmp.clone();
        self.w()?
            .attach(0, 0, name, media_type, data)
            .map_err(|e| io_error(&tmp, e))
    }

    fn channel(&mut self, topic: &str, schema: &'static str, text: &'static str) -> Result<u16> {
        if let Some((id, _, _)) = self.channels.get(topic) {
            return Ok(*id);
        }
        // A schema added again gets its first id.
        let w = self.w()?;
        let schema_id = w.add_schema(schema, "jsonschema", text.as_bytes());
        let id = w.add_channel(schema_id, topic, "json", &BTreeMap::new());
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
            serde_json::to_writer(buf, message).map_err(|source| {
                McapError::Encode {
                    path: dest,
                    topic: topic.to_string(),
                    source,
                }
                .into()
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
            // `channel` has just registered it.
            return Err(McapError::WriterFinished {
                path: self.dest.clone(),
            }
            .into());
        };
        if let Some(prev) = entry.1
            && log_time < prev
        {
            return Err(McapError::TimeNotMonotonic {
                topic: topic.to_string(),
                previous: prev,
                got: log_time,
            }
            .into());
        }
        let sequence = entry.2;
        let (dest, tmp) = (&self.dest, &self.tmp);
        let writer = self
            .writer
            .as_mut()
            .ok_or_else(|| McapError::WriterFinished { path: dest.clone() })?;
        writer
            .write_message(id, sequence, log_time, log_time, encode)
            .map_err(|e| match e {
                MessageError::Io(e) => io_error(tmp, e),
                MessageError::Encode(e) => e,
            })?;
        entry.1 = Some(log_time);
        entry.2 += 1;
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
        let writer = self
            .writer
            .take()
            .ok_or_else(|| McapError::WriterFinished { path: dest.clone() })?;
        let buf = writer.finish().map_err(|e| io_error(&self.tmp, e))?;
        let file = buf.into_inner().map_err(|e| Error::Io {
            path: self.tmp.clone(),
            source: e.into_error(),
        })?;
        file.sync_data().map_err(|source| Error::Io {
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

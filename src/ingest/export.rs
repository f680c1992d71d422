//! Recordings back out as tables: poses as `t,x,y,z,qw,qx,qy,qz`, joint states as `t` and one
//! column per joint. CSV values are written in Rust's shortest round-trip form and times as
//! exact decimal seconds, so ingest followed by export gives back the input's numbers; Parquet
//! gets `t` as Float64 seconds and the exact `t_ns` as UInt64.

use crate::error::{Error, McapError, Result, TableError};
use std::io::Write;
use std::path::Path;

use polars::prelude::*;

use crate::ingest::{TableFormat, format_seconds};
use crate::store::scan;
use crate::store::schema::{
    FRAME_TRANSFORM, FrameTransform, JOINT_STATE, JointState, POSE_IN_FRAME, PoseInFrame,
};

/// `source` at message `n` (1-based) of `topic`.
pub(crate) fn at_message(
    file: &Path,
    topic: &str,
    n: usize,
    log_time: u64,
    source: Error,
) -> Error {
    McapError::AtMessage {
        path: file.to_path_buf(),
        topic: topic.to_string(),
        message: n,
        log_time,
        source: Box::new(source),
    }
    .into()
}

fn decode<T: serde::de::DeserializeOwned>(
    file: &Path,
    topic: &str,
    n: usize,
    log_time: u64,
    data: &[u8],
) -> Result<T> {
    serde_json::from_slice(data)
        .map_err(|source| at_message(file, topic, n, log_time, Error::Json { source }))
}

/// Writes the messages of `topic` in `file` to the table `out` (CSV or Parquet by extension);
/// returns the number of rows. Existing files are kept unless `force`; the table is written to
/// a temporary file and renamed.
pub fn export(file: &Path, topic: &str, out: &Path, force: bool) -> Result<usize> {
    let format = TableFormat::from_path(out)?;
    if out.exists() && !force {
        return Err(Error::Exists {
            path: out.to_path_buf(),
        });
    }
    let table = read_topic(file, topic)?;
    let tmp = crate::store::temporary(out);
    let result = match format {
        TableFormat::Csv => write_csv(&tmp, &table),
        TableFormat::Parquet => write_parquet(&tmp, out, &table),
    };
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, out).map_err(io(out))?;
    Ok(table.times.len())
}

/// A topic's messages as a table: a value column per header entry, a row per message.
struct Exported {
    /// Column names after `t`: the joints (of the first message), or the pose's seven.
    header: Vec<String>,
    /// Log times, ns.
    times: Vec<u64>,
    rows: Vec<Vec<f64>>,
}

/// `std::io::Error` at `path` as the library's error.
fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error {
    let path = path.to_path_buf();
    move |source| Error::Io { path, source }
}

/// Reads every message of `topic` in `file` (JSON poses, transforms or joint states), refusing
/// a damaged file, a topic with no messages and other encodings or schemas.
fn read_topic(file: &Path, topic: &str) -> Result<Exported> {
    let mut header: Vec<String> = Vec::new();
    let mut times: Vec<u64> = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut schema_name = None;
    let mut n = 0usize;
    let s = scan(file, |m| {
        if m.channel.topic != topic {
            return Ok(());
        }
        n += 1;
        let name = m.schema.map(|s| s.name.as_str()).unwrap_or("");
        schema_name.get_or_insert_with(|| name.to_string());
        let at = |source: Error| at_message(file, topic, n, m.log_time, source);
        if m.channel.message_encoding != "json" {
            return Err(at(McapError::UnsupportedEncoding {
                encoding: m.channel.message_encoding.clone(),
                expected: "json (export reads geomimic's JSON topics)",
            }
            .into()));
        }
        let row = match name {
            POSE_IN_FRAME => {
                let p: PoseInFrame = decode(file, topic, n, m.log_time, m.data)?;
                let (a, b) = (p.pose.position, p.pose.orientation);
                vec![a.x, a.y, a.z, b.w, b.x, b.y, b.z]
            }
            FRAME_TRANSFORM => {
                let p: FrameTransform = decode(file, topic, n, m.log_time, m.data)?;
                let (a, b) = (p.translation, p.rotation);
                vec![a.x, a.y, a.z, b.w, b.x, b.y, b.z]
            }
            JOINT_STATE => {
                let j: JointState = decode(file, topic, n, m.log_time, m.data)?;
                if header.is_empty() {
                    header = j.name.clone();
                }
                let indices = joint_indices(file, n, &header, &j)?;
                positions_at(&j, &header, &indices).map_err(at)?
            }
            other => {
                return Err(McapError::UnsupportedSchema {
                    path: file.to_path_buf(),
                    topic: topic.to_string(),
                    schema: other.to_string(),
                    command: "export",
                }
                .into());
            }
        };
        times.push(m.log_time);
        rows.push(row);
        Ok(())
    })?;
    let s = s.undamaged()?;
    if n == 0 {
        let mut found: Vec<String> = s.channels.values().map(|c| c.topic.clone()).collect();
        found.sort();
        found.dedup();
        return Err(McapError::NoSuchTopic {
            path: file.to_path_buf(),
            topic: topic.to_string(),
            kind: "the file's".into(),
            found,
        }
        .into());
    }
    if schema_name.as_deref() != Some(JOINT_STATE) {
        header = ["x", "y", "z", "qw", "qx", "qy", "qz"]
            .map(String::from)
            .to_vec();
    }
    Ok(Exported {
        header,
        times,
        rows,
    })
}

/// Where each of `names` is in joint state `js`, message `n` of `file` (matched by name);
/// [`McapError::JointMissing`] names the first that is not there.
pub(crate) fn joint_indices(
    file: &Path,
    n: usize,
    names: &[String],
    js: &JointState,
) -> Result<Vec<usize>> {
    names
        .iter()
        .map(|name| {
            js.name.iter().position(|x| x == name).ok_or_else(|| {
                McapError::JointMissing {
                    path: file.to_path_buf(),
                    message: n,
                    joint: name.clone(),
                    present: js.name.join(", "),
                }
                .into()
            })
        })
        .collect()
}

/// The positions of `js` at `indices` (those of [`joint_indices`] for `names`);
/// [`McapError::MissingPosition`] names a joint whose position the message lacks.
pub(crate) fn positions_at(
    js: &JointState,
    names: &[String],
    indices: &[usize],
) -> Result<Vec<f64>> {
    names
        .iter()
        .zip(indices)
        .map(|(name, &i)| {
            js.position.get(i).copied().ok_or_else(|| {
                McapError::MissingPosition {
                    joint: name.clone(),
                }
                .into()
            })
        })
        .collect()
}

/// Writes `table` as CSV to `tmp`: `t` in exact decimal seconds, values in Rust's shortest
/// round-trip form; synced before it is renamed.
fn write_csv(tmp: &Path, table: &Exported) -> Result<()> {
    let f = std::fs::File::create(tmp).map_err(io(tmp))?;
    let mut w = std::io::BufWriter::new(f);
    let mut line = String::from("t");
    for h in &table.header {
        line.push(',');
        line.push_str(h);
    }
    writeln!(w, "{line}").map_err(io(tmp))?;
    for (t, row) in table.times.iter().zip(&table.rows) {
        line.clear();
        line.push_str(&format_seconds(*t));
        for v in row {
            line.push(',');
            line.push_str(&v.to_string());
        }
        writeln!(w, "{line}").map_err(io(tmp))?;
    }
    let f = w.into_inner().map_err(|e| Error::Io {
        path: tmp.to_path_buf(),
        source: e.into_error(),
    })?;
    f.sync_all().map_err(io(tmp))
}

/// Writes `table` as Parquet to `tmp` (errors name `out`): `t` as Float64 seconds, the exact
/// `t_ns` as UInt64, a Float64 column per header entry.
fn write_parquet(tmp: &Path, out: &Path, table: &Exported) -> Result<()> {
    let polars = |source| TableError::Polars {
        path: out.to_path_buf(),
        source,
    };
    let times = &table.times;
    let mut columns: Vec<Column> = vec![
        Column::new(
            "t".into(),
            times.iter().map(|t| *t as f64 / 1e9).collect::<Vec<f64>>(),
        ),
        Column::new("t_ns".into(), times.clone()),
    ];
    for (i, h) in table.header.iter().enumerate() {
        columns.push(Column::new(
            h.as_str().into(),
            table.rows.iter().map(|r| r[i]).collect::<Vec<f64>>(),
        ));
    }
    let mut df = DataFrame::new(times.len(), columns).map_err(polars)?;
    let f = std::fs::File::create(tmp).map_err(io(tmp))?;
    ParquetWriter::new(f).finish(&mut df).map_err(polars)?;
    Ok(())
}

//! Recordings back out as tables: poses as `t,x,y,z,qw,qx,qy,qz`, joint states as `t` and one
//! column per joint. CSV values are written in Rust's shortest round-trip form and times as
//! exact decimal seconds, so ingest followed by export gives back the input's numbers; Parquet
//! gets `t` as Float64 seconds and the exact `t_ns` as UInt64.

use crate::error::{Error, McapError, Result, TableError};
use std::io::Write;
use std::path::{Path, PathBuf};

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
        if m.channel.message_encoding != "json" {
            return Err(at_message(
                file,
                topic,
                n,
                m.log_time,
                McapError::UnsupportedEncoding {
                    encoding: m.channel.message_encoding.clone(),
                    expected: "json (export reads geomimic's JSON topics)",
                }
                .into(),
            ));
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
                // Matched by name, in the first message's order.
                let mut row = Vec::with_capacity(header.len());
                for h in &header {
                    let Some(i) = j.name.iter().position(|x| x == h) else {
                        return Err(McapError::JointMissing {
                            path: file.to_path_buf(),
                            message: n,
                            joint: h.clone(),
                            present: j.name.join(", "),
                        }
                        .into());
                    };
                    row.push(j.position.get(i).copied().ok_or_else(|| {
                        at_message(
                            file,
                            topic,
                            n,
                            m.log_time,
                            McapError::MissingPosition { joint: h.clone() }.into(),
                        )
                    })?);
                }
                row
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
    if let Some(w) = s.warnings.first() {
        return Err(McapError::Damaged {
            path: file.to_path_buf(),
            message: w.clone(),
        }
        .into());
    }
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
    let tmp = crate::store::temporary(out);
    let io = |path: &PathBuf| {
        let path = path.clone();
        move |source| Error::Io { path, source }
    };
    let result = match format {
        TableFormat::Csv => (|| {
            let f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
            let mut w = std::io::BufWriter::new(f);
            let mut line = String::from("t");
            for h in &header {
                line.push(',');
                line.push_str(h);
            }
            writeln!(w, "{line}").map_err(io(&tmp))?;
            for (t, row) in times.iter().zip(&rows) {
                line.clear();
                line.push_str(&format_seconds(*t));
                for v in row {
                    line.push(',');
                    line.push_str(&v.to_string());
                }
                writeln!(w, "{line}").map_err(io(&tmp))?;
            }
            let f = w.into_inner().map_err(|e| Error::Io {
                path: tmp.clone(),
                source: e.into_error(),
            })?;
            f.sync_all().map_err(io(&tmp))
        })(),
        TableFormat::Parquet => (|| {
            let mut columns: Vec<Column> = vec![
                Column::new(
                    "t".into(),
                    times.iter().map(|t| *t as f64 / 1e9).collect::<Vec<f64>>(),
                ),
                Column::new("t_ns".into(), times.clone()),
            ];
            for (i, h) in header.iter().enumerate() {
                columns.push(Column::new(
                    h.as_str().into(),
                    rows.iter().map(|r| r[i]).collect::<Vec<f64>>(),
                ));
            }
            let mut df =
                DataFrame::new(times.len(), columns).map_err(|source| TableError::Polars {
                    path: out.to_path_buf(),
                    source,
                })?;
            let f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
            ParquetWriter::new(f)
                .finish(&mut df)
                .map_err(|source| TableError::Polars {
                    path: out.to_path_buf(),
                    source,
                })?;
            Ok(())
        })(),
    };
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, out).map_err(io(&out.to_path_buf()))?;
    Ok(times.len())
}

//! Demonstrations from tables: `t,x,y,z,qw,qx,qy,qz` (seconds, metres, unit quaternion) in the
//! object frame, or in the world frame with the object's pose given; optionally several takes
//! in one file, split by a column. One recording per take.

use crate::error::{Error, Result, SettingsError, TableError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::coords::Pose3;
use crate::ingest::Table;
use crate::ingest::table::sha256_hex;
use crate::object::ObjectSpec;
use crate::store::schema::TOPIC_DEMO_EE_POSE;
use crate::store::{RecordingKind, RecordingMeta, RecordingWriter};

const EXPECTED: &str = "expected t,x,y,z,qw,qx,qy,qz";

/// Where the demonstrated poses are expressed.
#[derive(Debug, Clone, PartialEq)]
pub enum DemoFrame {
    /// Already in the object frame.
    Object,
    /// In the world frame; the object's pose in the world converts them:
    /// `p_obj = R_O^T (p - t_O)`, `q_obj = q_O^-1 q`.
    World(Pose3),
}

/// Options of [`ingest_demos`].
#[derive(Debug, Clone, PartialEq)]
pub struct DemoOptions {
    /// The task.
    pub task: String,
    /// The object.
    pub object: ObjectSpec,
    /// A column whose values split the file into takes (in order of first appearance).
    pub demo_column: Option<String>,
    /// The frame of the poses.
    pub frame: DemoFrame,
    /// The unit of the position columns.
    pub length_unit: LengthUnit,
    /// Sort each take by time instead of rejecting times that go backwards.
    pub sort: bool,
    /// Overwrite existing recordings.
    pub force: bool,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self {
            task: String::new(),
            object: ObjectSpec::default(),
            demo_column: None,
            frame: DemoFrame::Object,
            length_unit: LengthUnit::M,
            sort: false,
            force: false,
        }
    }
}

/// The unit of a table's position columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LengthUnit {
    /// Metres.
    #[default]
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
}

impl LengthUnit {
    /// Metres per unit: 1, 0.01, 0.001.
    pub fn metres(self) -> f64 {
        match self {
            Self::M => 1.0,
            Self::Cm => 0.01,
            Self::Mm => 0.001,
        }
    }
}

impl std::str::FromStr for LengthUnit {
    type Err = Error;
    fn from_str(unit: &str) -> Result<Self> {
        match unit {
            "m" => Ok(Self::M),
            "cm" => Ok(Self::Cm),
            "mm" => Ok(Self::Mm),
            _ => Err(SettingsError::Invalid {
                field: "length-unit",
                reason: format!("`{unit}` is not one of m, cm, mm"),
            }
            .into()),
        }
    }
}

/// Lower-case hex SHA-256 of a file's bytes.
pub fn sha256_file(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(sha256_hex(&bytes))
}

/// Creates `out_dir` and the provenance record of a recording made from `file`: its name, its
/// SHA-256 (`sha256`, hex) and `task`.
pub(crate) fn provenance(
    kind: RecordingKind,
    file: &Path,
    sha256: &str,
    out_dir: &Path,
    task: &str,
) -> Result<RecordingMeta> {
    std::fs::create_dir_all(out_dir).map_err(|source| Error::Io {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut meta = RecordingMeta::new(kind, &name, sha256);
    meta.task = task.to_string();
    Ok(meta)
}

fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Orders the rows of one take by time (if `sort`) and checks that times strictly increase;
/// errors name the 1-based row.
pub(crate) fn order_rows(path: &Path, rows: &mut [usize], times: &[u64], sort: bool) -> Result<()> {
    if sort {
        rows.sort_by_key(|&r| times[r]);
    }
    for w in rows.windows(2) {
        let (a, b) = (w[0], w[1]);
        if times[b] <= times[a] {
            return Err(TableError::TimeOrder {
                path: path.to_path_buf(),
                row: b + 1,
                previous: times[a],
                got: times[b],
                duplicate: times[b] == times[a],
            }
            .into());
        }
    }
    Ok(())
}

/// Ingests one table of demonstrations into `out_dir`, one recording per take; returns the
/// files written. Everything is validated before the first file is written, and no existing
/// file is overwritten without `force`.
pub fn ingest_demos(file: &Path, out_dir: &Path, opts: &DemoOptions) -> Result<Vec<PathBuf>> {
    let table = Table::read_with_numbers(file, &["x", "y", "z", "qw", "qx", "qy", "qz"])?;
    let times = table.times(EXPECTED)?;
    let poses = table.pose_columns(["x", "y", "z"], ["qw", "qx", "qy", "qz"], EXPECTED)?;
    if table.height() == 0 {
        return Err(TableError::NoRows {
            path: file.to_path_buf(),
        }
        .into());
    }
    let stem = file
        .file_stem()
        .map(|s| file_safe(&s.to_string_lossy()))
        .unwrap_or_else(|| "demo".into());
    // Takes in order of first appearance.
    let mut takes: Vec<(String, Vec<usize>)> = Vec::new();
    match &opts.demo_column {
        None => takes.push((stem.clone(), (0..table.height()).collect())),
        Some(col) => {
            let labels = table.text_column(col, &format!("{EXPECTED} and the demo column"))?;
            let mut index: BTreeMap<&str, usize> = BTreeMap::new();
            for (row, label) in labels.iter().enumerate() {
                let k = *index.entry(label.as_str()).or_insert_with(|| {
                    takes.push((format!("{stem}-{}", file_safe(label)), Vec::new()));
                    takes.len() - 1
                });
                takes[k].1.push(row);
            }
        }
    }
    for (_, rows) in takes.iter_mut() {
        order_rows(file, rows, &times, opts.sort)?;
    }
    let outputs: Vec<PathBuf> = takes
        .iter()
        .map(|(name, _)| out_dir.join(format!("{name}.mcap")))
        .collect();
    if !opts.force
        && let Some(p) = outputs.iter().find(|p| p.exists())
    {
        return Err(Error::Exists { path: p.clone() });
    }
    let mut meta = provenance(
        RecordingKind::Demonstration,
        file,
        table.sha256(),
        out_dir,
        &opts.task,
    )?;
    meta.object = opts.object.clone();
    // Write every take to its temporary file first; rename only when all succeeded.
    let mut writers = Vec::with_capacity(takes.len());
    for ((name, rows), out) in takes.iter().zip(&outputs) {
        let mut w = RecordingWriter::create(out, opts.force)?;
        let mut m = meta.clone();
        if opts.demo_column.is_some() {
            m.extra.insert("take".into(), name.clone());
        }
        w.write_meta(&m)?;
        if let DemoFrame::World(object) = &opts.frame {
            w.write_transform("world", "object", times[rows[0]], object)?;
        }
        for &r in rows {
            let mut world = poses.pose(r);
            world.position *= opts.length_unit.metres();
            let pose = match &opts.frame {
                DemoFrame::Object => world,
                DemoFrame::World(o) => Pose3 {
                    position: o.orientation.inverse() * (world.position - o.position),
                    orientation: o.orientation.inverse() * world.orientation,
                },
            };
            w.write_pose(TOPIC_DEMO_EE_POSE, "object", times[r], &pose)?;
        }
        writers.push(w);
    }
    writers.into_iter().map(RecordingWriter::finish).collect()
}

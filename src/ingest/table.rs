//! Pose tables: CSV or Parquet with columns `x,y,z,qw,qx,qy,qz` (3-D) or `x,y,theta` (2-D).
//! Other columns are ignored; quaternions are normalised.

use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion, Vector2, Vector3};
use polars::prelude::*;

use crate::coords::{Pose2, Pose3, PoseSet};
use crate::error::{Error, Result};

const COLUMNS_3D: [&str; 7] = ["x", "y", "z", "qw", "qx", "qy", "qz"];
const COLUMNS_2D: [&str; 3] = ["x", "y", "theta"];
const EXPECTED: &str = "expected x,y,z,qw,qx,qy,qz for 3-D poses or x,y,theta for 2-D poses";

/// Quaternions with a norm below this are rejected as zero.
const MIN_QUATERNION_NORM: f64 = 1e-12;

/// A table format geomimic reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableFormat {
    /// Comma-separated values with a header row.
    Csv,
    /// Apache Parquet.
    Parquet,
}

impl TableFormat {
    /// The format named by the file's extension (`.csv`, `.parquet`, `.pq`).
    pub fn from_path(path: &Path) -> Result<Self> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("csv") => Ok(Self::Csv),
            Some("parquet" | "pq") => Ok(Self::Parquet),
            _ => Err(Error::UnsupportedFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

fn table_error(path: &Path, e: PolarsError) -> Error {
    Error::Table {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Reads a whole table. CSV cells are all read as text (and parsed by [`read_column`]) so that
/// a bad cell is reported with its row and column rather than as a type-inference failure.
fn read_frame(path: &Path) -> Result<DataFrame> {
    let format = TableFormat::from_path(path)?;
    let meta = std::fs::metadata(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if meta.len() == 0 {
        return Err(Error::EmptyTable {
            path: path.to_path_buf(),
        });
    }
    let df = match format {
        TableFormat::Csv => CsvReadOptions::default()
            .with_has_header(true)
            .with_infer_schema_length(Some(0))
            .try_into_reader_with_file_path(Some(PathBuf::from(path)))
            .and_then(|r| r.finish()),
        TableFormat::Parquet => {
            let file = std::fs::File::open(path).map_err(|source| Error::Io {
                path: path.to_path_buf(),
                source,
            })?;
            ParquetReader::new(file).finish()
        }
    }
    .map_err(|e| table_error(path, e))?;
    Ok(df)
}

/// The column named `name` (surrounding white space in headers is ignored) as finite `f64`s.
fn read_column(path: &Path, df: &DataFrame, name: &str) -> Result<Vec<f64>> {
    let found: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|c| c.to_string())
        .collect();
    let Some(actual) = found.iter().find(|c| c.trim() == name) else {
        return Err(Error::MissingColumn {
            path: path.to_path_buf(),
            column: name.to_string(),
            expected: EXPECTED.to_string(),
            found,
        });
    };
    let series = df
        .column(actual)
        .map_err(|e| table_error(path, e))?
        .as_materialized_series()
        .clone();
    let bad = |row: usize, value: String, reason: &'static str| Error::BadValue {
        path: path.to_path_buf(),
        row: row + 1,
        column: name.to_string(),
        value,
        reason,
    };
    let mut out = Vec::with_capacity(series.len());
    if series.dtype() == &DataType::String {
        let ca = series.str().map_err(|e| table_error(path, e))?;
        for (row, cell) in ca.iter().enumerate() {
            let text = cell.unwrap_or("").trim();
            if text.is_empty() {
                return Err(bad(row, String::new(), "empty cell"));
            }
            let v: f64 = text
                .parse()
                .map_err(|_| bad(row, text.to_string(), "not a number"))?;
            if !v.is_finite() {
                return Err(bad(row, text.to_string(), "not finite"));
            }
            out.push(v);
        }
    } else {
        let cast = series
            .cast(&DataType::Float64)
            .map_err(|e| table_error(path, e))?;
        let ca = cast.f64().map_err(|e| table_error(path, e))?;
        for (row, cell) in ca.iter().enumerate() {
            match cell {
                None => return Err(bad(row, String::new(), "empty cell")),
                Some(v) if !v.is_finite() => return Err(bad(row, v.to_string(), "not finite")),
                Some(v) => out.push(v),
            }
        }
    }
    Ok(out)
}

/// Reads poses from a CSV or Parquet file.
///
/// The layout is chosen by the columns present: a `z` or any quaternion column means 3-D
/// (`x,y,z,qw,qx,qy,qz` all required), else `theta` means 2-D (`x,y,theta`). Every value must be
/// a finite number; quaternions are normalised and a (near-)zero one is an error. Errors name
/// the file, the 1-based data row and the column.
pub fn read_poses(path: &Path) -> Result<PoseSet> {
    let df = read_frame(path)?;
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|c| c.trim().to_string())
        .collect();
    let has = |c: &str| names.iter().any(|n| n == c);
    let spatial = has("z") || COLUMNS_3D[3..].iter().any(|c| has(c));
    let planar = !spatial && has("theta");
    let columns: &[&str] = if planar { &COLUMNS_2D } else { &COLUMNS_3D };
    let values = columns
        .iter()
        .map(|c| read_column(path, &df, c))
        .collect::<Result<Vec<_>>>()?;
    if df.height() == 0 {
        return Err(Error::EmptyTable {
            path: path.to_path_buf(),
        });
    }
    let n = df.height();
    if planar {
        let poses = (0..n)
            .map(|i| Pose2 {
                position: Vector2::new(values[0][i], values[1][i]),
                heading: values[2][i],
            })
            .collect();
        return Ok(PoseSet::Planar(poses));
    }
    let [x, y, z, qw, qx, qy, qz] = [0, 1, 2, 3, 4, 5, 6].map(|c| &values[c]);
    let mut poses = Vec::with_capacity(n);
    for i in 0..n {
        let q = Quaternion::new(qw[i], qx[i], qy[i], qz[i]);
        let norm = q.norm();
        if norm.is_nan() || norm < MIN_QUATERNION_NORM {
            return Err(Error::ZeroQuaternion {
                path: path.to_path_buf(),
                row: i + 1,
                norm,
            });
        }
        poses.push(Pose3 {
            position: Vector3::new(x[i], y[i], z[i]),
            orientation: UnitQuaternion::from_quaternion(q),
        });
    }
    Ok(PoseSet::Spatial(poses))
}

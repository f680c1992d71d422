//! Tables (CSV or Parquet, read with polars) and the pose tables of `geomimic select`:
//! columns `x,y,z,qw,qx,qy,qz` (3-D) or `x,y,theta` (2-D). Other columns are ignored;
//! quaternions are normalised.
//!
//! The file is read once: its bytes are hashed (SHA-256, for provenance) and parsed from memory.
//! Columns the caller names as numeric are parsed by polars (correctly rounded); every other
//! CSV cell is read as text and parsed here, so that times are read to the nanosecond from
//! their decimal text. When polars rejects a numeric cell, the file is parsed again as text, so
//! that the bad cell is reported with its file, 1-based data row and column.

use crate::error::{Error, Result, TableError};
use std::borrow::Cow;
use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion, Vector2, Vector3};
use polars::prelude::*;
use polars_utils::mmap::MMapSemaphore;

use crate::coords::{Pose2, Pose3, PoseSet};

const COLUMNS_3D: [&str; 7] = ["x", "y", "z", "qw", "qx", "qy", "qz"];
const COLUMNS_2D: [&str; 3] = ["x", "y", "theta"];
const EXPECTED: &str = "expected x,y,z,qw,qx,qy,qz for 3-D poses or x,y,theta for 2-D poses";

/// Quaternions with a norm below this are rejected as zero.
pub const MIN_QUATERNION_NORM: f64 = 1e-12;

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
            _ => Err(TableError::UnsupportedFormat {
                path: path.to_path_buf(),
            }
            .into()),
        }
    }
}

/// Polars reads in progress, during which a panic inside polars is not printed (it becomes
/// the error of [`guard_polars`]).
static POLARS_READS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Runs a polars read; a panic inside it (polars panics on some damaged Parquet files instead
/// of returning an error) becomes a [`PolarsError`] naming it, and is not printed.
fn guard_polars<T>(path: &Path, read: impl FnOnce() -> PolarsResult<T>) -> PolarsResult<T> {
    use std::sync::atomic::Ordering;
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let in_polars = info.location().is_some_and(|l| l.file().contains("polars"));
            if !(in_polars && POLARS_READS.load(Ordering::SeqCst) > 0) {
                previous(info);
            }
        }));
    });
    POLARS_READS.fetch_add(1, Ordering::SeqCst);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(read));
    POLARS_READS.fetch_sub(1, Ordering::SeqCst);
    r.unwrap_or_else(|p| {
        let what = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        Err(PolarsError::ComputeError(
            format!(
                "{} is damaged: the table reader stopped on it ({what})",
                path.display()
            )
            .into(),
        ))
    })
}

fn table_error(path: &Path, e: PolarsError) -> Error {
    TableError::Polars {
        path: path.to_path_buf(),
        source: e,
    }
    .into()
}

/// A table read from a file, with cell access that reports bad cells precisely.
pub struct Table {
    path: PathBuf,
    df: DataFrame,
    names: Vec<String>,
    sha256: String,
}

/// A file's bytes, memory-mapped or read.
enum FileBytes {
    Mapped(MMapSemaphore),
    Read(Vec<u8>),
}

impl AsRef<[u8]> for FileBytes {
    fn as_ref(&self) -> &[u8] {
        match self {
            Self::Mapped(m) => m.as_ref(),
            Self::Read(v) => v,
        }
    }
}

/// One cell as text or as a number, as the file stores it.
enum Cell<'a> {
    Text(&'a str),
    Number(f64),
    Missing,
}

impl Table {
    /// Reads a whole CSV or Parquet file, every CSV cell as text. An empty file is
    /// [`TableError::NoRows`].
    pub fn read(path: &Path) -> Result<Self> {
        Self::read_with_numbers(path, &[])
    }

    /// Reads a whole CSV or Parquet file; the CSV columns named in `numbers` (headers compared
    /// without surrounding white space) are parsed as `f64` by polars, the others as text. If
    /// polars cannot parse one of those cells, the file is parsed again with every cell as
    /// text, so that the column accessors can name the bad cell. An empty file is
    /// [`TableError::NoRows`].
    pub fn read_with_numbers(path: &Path, numbers: &[&str]) -> Result<Self> {
        let format = TableFormat::from_path(path)?;
        let io = |source| Error::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        if file.metadata().map_err(io)?.len() == 0 {
            return Err(TableError::NoRows {
                path: path.to_path_buf(),
            }
            .into());
        }
        // Mapped where the file system allows it (no copy), read otherwise.
        let bytes = match MMapSemaphore::new_from_file(&file) {
            Ok(map) => FileBytes::Mapped(map),
            Err(_) => {
                let mut buf = Vec::new();
                std::io::Read::read_to_end(&mut &file, &mut buf).map_err(io)?;
                FileBytes::Read(buf)
            }
        };
        let bytes = bytes.as_ref();
        let sha256 = sha256_hex(bytes);
        let df = guard_polars(path, || match format {
            TableFormat::Csv => {
                let text_read = || {
                    CsvReadOptions::default()
                        .with_has_header(true)
                        .with_infer_schema_length(Some(0))
                        .into_reader_with_file_handle(std::io::Cursor::new(bytes))
                        .finish()
                };
                // Without any quote in the file, polars' splitter need not track quoting
                // (8 % faster at 200k rows); the cells are the same.
                let quote = memchr::memchr(b'"', bytes).map(|_| b'"');
                match numeric_dtypes(bytes, numbers) {
                    Some(dtypes) => CsvReadOptions::default()
                        .with_has_header(true)
                        .with_infer_schema_length(Some(0))
                        .with_dtype_overwrite(Some(Arc::new(dtypes)))
                        .map_parse_options(|o| o.with_quote_char(quote))
                        .into_reader_with_file_handle(std::io::Cursor::new(bytes))
                        .finish()
                        .or_else(|_| text_read()),
                    None => text_read(),
                }
            }
            TableFormat::Parquet => match super::parquet_check::check(bytes) {
                Ok(()) => ParquetReader::new(std::io::Cursor::new(bytes)).finish(),
                Err(why) => Err(PolarsError::ComputeError(
                    format!("{} is damaged: {why}", path.display()).into(),
                )),
            },
        })
        .map_err(|e| match format {
            TableFormat::Csv => ragged_row(path, bytes).unwrap_or_else(|| table_error(path, e)),
            TableFormat::Parquet => table_error(path, e),
        })?;
        let names = df
            .get_column_names()
            .iter()
            .map(|c| c.to_string())
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            df,
            names,
            sha256,
        })
    }

    /// Lower-case hex SHA-256 of the file's bytes.
    pub fn sha256(&self) -> &str {
        &self.sha256
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of data rows.
    pub fn height(&self) -> usize {
        self.df.height()
    }

    /// Whether a column of this name exists (surrounding white space in headers is ignored).
    pub fn has(&self, name: &str) -> bool {
        self.names.iter().any(|c| c.trim() == name)
    }

    /// The column names, as in the file.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    fn missing(&self, name: &str, expected: &str) -> Error {
        TableError::MissingColumn {
            path: self.path.clone(),
            column: name.to_string(),
            expected: expected.to_string(),
            found: self.names.clone(),
        }
        .into()
    }

    fn series(&self, name: &str, expected: &str) -> Result<Series> {
        let Some(actual) = self.names.iter().find(|c| c.trim() == name) else {
            return Err(self.missing(name, expected));
        };
        let series = self
            .df
            .column(actual)
            .map_err(|e| table_error(&self.path, e))?
            .as_materialized_series()
            .clone();
        if series.len() != self.height() {
            return Err(self.short_column(name, series.len()));
        }
        Ok(series)
    }

    fn bad(&self, row: usize, column: &str, value: String, reason: &'static str) -> Error {
        TableError::BadValue {
            path: self.path.clone(),
            row: row + 1,
            column: column.to_string(),
            value,
            reason,
        }
        .into()
    }

    /// Calls `f(row, cell)` for every cell of a column.
    /// A column with another number of values than the table has rows (a damaged Parquet
    /// file can give one).
    fn short_column(&self, name: &str, values: usize) -> Error {
        table_error(
            &self.path,
            PolarsError::ComputeError(
                format!(
                    "column `{name}` has {values} values, the table has {} rows (damaged)",
                    self.height()
                )
                .into(),
            ),
        )
    }

    fn cells(
        &self,
        name: &str,
        expected: &str,
        mut f: impl FnMut(usize, Cell<'_>) -> Result<()>,
    ) -> Result<()> {
        let series = self.series(name, expected)?;
        if series.dtype() == &DataType::String {
            let ca = series.str().map_err(|e| table_error(&self.path, e))?;
            for (row, cell) in ca.iter().enumerate() {
                match cell.map(str::trim) {
                    None | Some("") => f(row, Cell::Missing)?,
                    Some(t) => f(row, Cell::Text(t))?,
                }
            }
        } else {
            let cast = series
                .cast(&DataType::Float64)
                .map_err(|e| table_error(&self.path, e))?;
            let ca = cast.f64().map_err(|e| table_error(&self.path, e))?;
            for (row, cell) in ca.iter().enumerate() {
                f(row, cell.map_or(Cell::Missing, Cell::Number))?;
            }
        }
        Ok(())
    }

    /// A column of finite numbers. `expected` describes the expected layout for the error of a
    /// missing column.
    pub fn f64_column(&self, name: &str, expected: &str) -> Result<Vec<f64>> {
        self.f64_values(name, expected).map(Cow::into_owned)
    }

    /// [`Table::f64_column`], borrowed from the table when polars parsed the column into one
    /// array without missing cells (small files); polars parses larger ones in pieces, which
    /// are then concatenated (one copy). Other columns are read cell by cell.
    pub fn f64_values(&self, name: &str, expected: &str) -> Result<Cow<'_, [f64]>> {
        let Some(actual) = self.names.iter().find(|c| c.trim() == name) else {
            return Err(self.missing(name, expected));
        };
        let column = self
            .df
            .column(actual)
            .map_err(|e| table_error(&self.path, e))?;
        if let Ok(ca) = column.as_materialized_series().f64()
            && ca.null_count() == 0
        {
            // Parsed by polars, no missing cells: borrowed when polars made one array,
            // concatenated when it parsed the file in several pieces.
            let values = match ca.cont_slice() {
                Ok(values) => Cow::Borrowed(values),
                Err(_) => {
                    let mut all = Vec::with_capacity(ca.len());
                    for array in ca.downcast_iter() {
                        all.extend_from_slice(array.values());
                    }
                    Cow::Owned(all)
                }
            };
            if values.len() != self.height() {
                return Err(self.short_column(name, values.len()));
            }
            // Only finiteness is left to check (a fold without early exit, which vectorises;
            // the position only when one is not).
            if !values.iter().fold(true, |all, v| all & v.is_finite())
                && let Some(row) = values.iter().position(|v| !v.is_finite())
            {
                return Err(self.bad(row, name, values[row].to_string(), "not finite"));
            }
            return Ok(values);
        }
        let mut out = Vec::with_capacity(self.height());
        self.cells(name, expected, |row, cell| {
            let v = match cell {
                Cell::Missing => return Err(self.bad(row, name, String::new(), "empty cell")),
                Cell::Text(t) => t
                    .parse::<f64>()
                    .map_err(|_| self.bad(row, name, t.to_string(), "not a number"))?,
                Cell::Number(v) => v,
            };
            if !v.is_finite() {
                return Err(self.bad(row, name, v.to_string(), "not finite"));
            }
            out.push(v);
            Ok(())
        })?;
        Ok(Cow::Owned(out))
    }

    /// A column of times in seconds, as u64 nanoseconds. Decimal text (`12.000000001`) is read
    /// exactly; other forms (`1e-3`, floating-point Parquet columns) through `f64`, splitting
    /// whole seconds from the fraction so that large times keep their nanoseconds. Negative or
    /// non-finite times are errors.
    pub fn time_column(&self, name: &str, expected: &str) -> Result<Vec<u64>> {
        let mut out = Vec::with_capacity(self.height());
        self.cells(name, expected, |row, cell| {
            let ns = match cell {
                Cell::Missing => return Err(self.bad(row, name, String::new(), "empty cell")),
                Cell::Text(t) => match decimal_nanos(t) {
                    Some(ns) => ns,
                    None => {
                        let v: f64 = t
                            .parse()
                            .map_err(|_| self.bad(row, name, t.to_string(), "not a number"))?;
                        float_nanos(v)
                            .ok_or_else(|| self.bad(row, name, t.to_string(), "not a time"))?
                    }
                },
                Cell::Number(v) => float_nanos(v)
                    .ok_or_else(|| self.bad(row, name, v.to_string(), "not a time"))?,
            };
            out.push(ns);
            Ok(())
        })?;
        Ok(out)
    }

    /// Times in nanoseconds: the exact integer column `t_ns` when the table has one (as
    /// geomimic's Parquet export writes), otherwise [`Table::time_column`] of `t`.
    pub fn times(&self, expected: &str) -> Result<Vec<u64>> {
        if !self.has("t_ns") {
            return self.time_column("t", expected);
        }
        let series = self.series("t_ns", expected)?;
        if series.dtype() == &DataType::String {
            return self
                .text_column("t_ns", expected)?
                .iter()
                .enumerate()
                .map(|(row, t)| {
                    t.parse::<u64>()
                        .map_err(|_| self.bad(row, "t_ns", t.clone(), "not a whole number of ns"))
                })
                .collect();
        }
        let cast = series
            .cast(&DataType::UInt64)
            .map_err(|e| table_error(&self.path, e))?;
        let ca = cast.u64().map_err(|e| table_error(&self.path, e))?;
        ca.iter()
            .enumerate()
            .map(|(row, v)| v.ok_or_else(|| self.bad(row, "t_ns", String::new(), "empty cell")))
            .collect()
    }

    /// A column as text (numbers formatted as they print).
    pub fn text_column(&self, name: &str, expected: &str) -> Result<Vec<String>> {
        let mut out = Vec::with_capacity(self.height());
        self.cells(name, expected, |row, cell| {
            out.push(match cell {
                Cell::Missing => return Err(self.bad(row, name, String::new(), "empty cell")),
                Cell::Text(t) => t.to_string(),
                Cell::Number(v) => v.to_string(),
            });
            Ok(())
        })?;
        Ok(out)
    }

    fn zero_quaternion(&self, row: usize, q: Quaternion<f64>) -> Error {
        TableError::ZeroQuaternion {
            path: self.path.clone(),
            row: row + 1,
            norm: q.norm(),
        }
        .into()
    }

    /// Poses from three position and four quaternion (`w, x, y, z`) columns of finite numbers
    /// (see [`Table::f64_values`]; borrowed from the table where possible, nothing per row is
    /// allocated). Quaternions are normalised, those already unit to within 4 eps kept as given;
    /// a (near-)zero one is an error naming the row.
    pub fn pose_columns(
        &self,
        position: [&str; 3],
        orientation: [&str; 4],
        expected: &str,
    ) -> Result<PoseColumns<'_>> {
        let [x, y, z] = position.map(|n| self.f64_values(n, expected));
        let [qw, qx, qy, qz] = orientation.map(|n| self.f64_values(n, expected));
        let columns = PoseColumns {
            position: [x?, y?, z?],
            orientation: [qw?, qx?, qy?, qz?],
        };
        for row in 0..self.height() {
            let q = columns.quaternion(row);
            if unit_quaternion(q).is_none() {
                return Err(self.zero_quaternion(row, q));
            }
        }
        Ok(columns)
    }

    /// Positions from three columns.
    pub fn positions(&self, names: [&str; 3], expected: &str) -> Result<Vec<Vector3<f64>>> {
        let [x, y, z] = names.map(|n| self.f64_values(n, expected));
        let (x, y, z) = (x?, y?, z?);
        Ok((0..self.height())
            .map(|i| Vector3::new(x[i], y[i], z[i]))
            .collect())
    }
}

/// `q` as a unit quaternion: kept bit for bit when it is unit to within 4 eps (so that ingest
/// then export gives back the input exactly), normalised otherwise; `None` when its norm is
/// NaN or below [`MIN_QUATERNION_NORM`].
fn unit_quaternion(q: Quaternion<f64>) -> Option<UnitQuaternion<f64>> {
    let norm = q.norm();
    if norm.is_nan() || norm < MIN_QUATERNION_NORM {
        None
    } else if (norm - 1.0).abs() <= 4.0 * f64::EPSILON {
        Some(UnitQuaternion::new_unchecked(q))
    } else {
        // Scaled by the largest component first, so that components near f64::MAX (whose
        // squares overflow) normalise instead of turning into NaN.
        let m = q.coords.amax();
        if !m.is_finite() {
            return None;
        }
        let u = q / m;
        Some(UnitQuaternion::new_unchecked(u / u.norm()))
    }
}

/// The poses of a table, column by column (from [`Table::pose_columns`]; quaternions checked).
#[derive(Debug)]
pub struct PoseColumns<'a> {
    position: [Cow<'a, [f64]>; 3],
    /// `w, x, y, z`.
    orientation: [Cow<'a, [f64]>; 4],
}

impl PoseColumns<'_> {
    fn quaternion(&self, row: usize) -> Quaternion<f64> {
        let [w, x, y, z] = &self.orientation;
        Quaternion::new(w[row], x[row], y[row], z[row])
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.position[0].len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The pose of 0-based `row`, its quaternion normalised as [`Table::pose_columns`] says.
    ///
    /// # Panics
    /// If `row` is not below [`PoseColumns::len`].
    pub fn pose(&self, row: usize) -> Pose3 {
        let [x, y, z] = &self.position;
        let q = self.quaternion(row);
        Pose3 {
            position: Vector3::new(x[row], y[row], z[row]),
            // Checked for every row when the columns were made.
            orientation: unit_quaternion(q).unwrap_or_else(UnitQuaternion::identity),
        }
    }
}

/// The 3-D poses of a plain CSV file, parsed in parallel without polars: a header, then rows
/// of exactly as many comma-separated fields, no quotes, the pose columns finite numbers that
/// Rust's `f64` parser reads whole (correctly rounded, as polars' is), unit-normable
/// quaternions. Anything else (a planar table, a bad cell, Parquet) gives `None`, and
/// [`read_poses`] reads the file with polars, whose errors name the row and column. The poses
/// are the same either way.
fn plain_csv_poses(path: &Path) -> Option<PoseSet> {
    use rayon::prelude::*;
    if TableFormat::from_path(path).ok()? != TableFormat::Csv {
        return None;
    }
    let bytes = std::fs::read(path).ok()?;
    if memchr::memchr(b'"', &bytes).is_some() {
        return None;
    }
    let text = std::str::from_utf8(&bytes).ok()?;
    let (header, body) = text.split_once('\n')?;
    let names: Vec<&str> = header
        .trim_end_matches('\r')
        .split(',')
        .map(str::trim)
        .collect();
    let index = |n: &str| {
        let mut found = names
            .iter()
            .enumerate()
            .filter(|(_, c)| **c == n)
            .map(|(i, _)| i);
        let i = found.next()?;
        found.next().is_none().then_some(i)
    };
    let cols: Vec<usize> = COLUMNS_3D.iter().map(|c| index(c)).collect::<Option<_>>()?;
    let width = names.len();
    // Rows, split at line ends into pieces for the threads.
    let body = body.strip_suffix('\n').unwrap_or(body);
    if body.is_empty() {
        return None;
    }
    let mut pieces = Vec::new();
    let mut rest = body;
    let target = (body.len() / 64).max(1 << 16);
    while rest.len() > target {
        let cut = memchr::memchr(b'\n', &rest.as_bytes()[target..]).map(|k| target + k)?;
        pieces.push(&rest[..cut]);
        rest = &rest[cut + 1..];
    }
    pieces.push(rest);
    let parsed: Vec<Vec<Pose3>> = pieces
        .par_iter()
        .map(|piece| {
            let mut out = Vec::with_capacity(piece.len() / 60);
            for line in piece.split('\n') {
                let line = line.strip_suffix('\r').unwrap_or(line);
                let mut v = [0.0f64; 7];
                let mut fields = 0;
                for (k, f) in line.split(',').enumerate() {
                    fields += 1;
                    if let Some(j) = cols.iter().position(|&c| c == k) {
                        let x: f64 = f.parse().ok()?;
                        if !x.is_finite() {
                            return None;
                        }
                        v[j] = x;
                    }
                }
                if fields != width {
                    return None;
                }
                let q = unit_quaternion(Quaternion::new(v[3], v[4], v[5], v[6]))?;
                out.push(Pose3 {
                    position: Vector3::new(v[0], v[1], v[2]),
                    orientation: q,
                });
            }
            Some(out)
        })
        .collect::<Option<_>>()?;
    Some(PoseSet::Spatial(parsed.concat()))
}

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    let digest = sha2::Sha256::digest(bytes);
    let mut hex = String::with_capacity(64);
    for b in digest.iter() {
        hex.push(char::from(HEX[usize::from(b >> 4)]));
        hex.push(char::from(HEX[usize::from(b & 15)]));
    }
    hex
}

const HEX: &[u8; 16] = b"0123456789abcdef";

/// The first data row whose field count differs from the header's, as an error; `None` when
/// every row has the header's count or the file quotes fields (commas in quotes are not
/// separators, so counting them would be wrong).
fn ragged_row(path: &Path, bytes: &[u8]) -> Option<Error> {
    if bytes.contains(&b'"') {
        return None;
    }
    let mut lines = bytes
        .split(|&b| b == b'\n')
        .map(|l| l.strip_suffix(b"\r").unwrap_or(l));
    let fields = |l: &[u8]| l.iter().filter(|&&b| b == b',').count() + 1;
    let expected = fields(lines.next()?);
    lines
        .enumerate()
        .filter(|(_, l)| !l.is_empty())
        .find(|(_, l)| fields(l) != expected)
        .map(|(i, l)| {
            TableError::RaggedRow {
                path: path.to_path_buf(),
                row: i + 1,
                fields: fields(l),
                expected,
            }
            .into()
        })
}

/// Column dtypes, by position, that make polars parse the columns named in `numbers` as `f64`
/// and the others as text; `None` when no column is numeric or the header cannot be split
/// safely (quoted names).
fn numeric_dtypes(bytes: &[u8], numbers: &[&str]) -> Option<Vec<DataType>> {
    if numbers.is_empty() {
        return None;
    }
    let end = bytes
        .iter()
        .position(|&b| b == b'\n')
        .unwrap_or(bytes.len());
    let header = std::str::from_utf8(&bytes[..end]).ok()?;
    let header = header.strip_suffix('\r').unwrap_or(header);
    if header.contains('"') {
        return None;
    }
    let dtypes: Vec<DataType> = header
        .split(',')
        .map(|name| {
            if numbers.contains(&name.trim()) {
                DataType::Float64
            } else {
                DataType::String
            }
        })
        .collect();
    dtypes.contains(&DataType::Float64).then_some(dtypes)
}

/// Exact nanoseconds of a non-negative decimal `[+]digits[.digits]` (rounded half up beyond
/// nine decimals); `None` for other forms and for times beyond `u64` nanoseconds. One pass over
/// the bytes.
fn decimal_nanos(t: &str) -> Option<u64> {
    let b = t.as_bytes();
    let b = b.strip_prefix(b"+").unwrap_or(b);
    let mut i = 0;
    let mut sec: u64 = 0;
    while let Some(d) = b.get(i).filter(|d| d.is_ascii_digit()) {
        sec = sec.checked_mul(10)?.checked_add(u64::from(d - b'0'))?;
        i += 1;
    }
    let int_digits = i;
    let (mut ns, mut frac_digits, mut round_up) = (0u64, 0u32, false);
    if b.get(i) == Some(&b'.') {
        i += 1;
        while let Some(d) = b.get(i).filter(|d| d.is_ascii_digit()) {
            match frac_digits {
                0..9 => ns = ns * 10 + u64::from(d - b'0'),
                9 => round_up = *d >= b'5',
                _ => {}
            }
            frac_digits += 1;
            i += 1;
        }
    }
    if i != b.len() || (int_digits == 0 && frac_digits == 0) {
        return None;
    }
    ns *= 10u64.pow(9 - frac_digits.min(9));
    sec.checked_mul(1_000_000_000)?
        .checked_add(ns + u64::from(round_up))
}

/// Nanoseconds of a non-negative finite time in seconds: whole seconds and the fraction are
/// converted separately.
fn float_nanos(t: f64) -> Option<u64> {
    if !(0.0..1.8e10).contains(&t) {
        return None;
    }
    let sec = t.floor();
    let ns = ((t - sec) * 1e9).round() as u64;
    Some(sec as u64 * 1_000_000_000 + ns)
}

/// Formats nanoseconds as seconds in decimal, exactly, without trailing zeros
/// (`1500000000` -> `1.5`).
pub fn format_seconds(ns: u64) -> String {
    let frac = ns % 1_000_000_000;
    if frac == 0 {
        return format!("{}", ns / 1_000_000_000);
    }
    let s = format!("{}.{:09}", ns / 1_000_000_000, frac);
    s.trim_end_matches('0').to_string()
}

/// Reads poses from a CSV or Parquet file.
///
/// The layout is chosen by the columns present: a `z` or any quaternion column means 3-D
/// (`x,y,z,qw,qx,qy,qz` all required), else `theta` means 2-D (`x,y,theta`). Every value must be
/// a finite number; quaternions are normalised and a (near-)zero one is an error. Errors name
/// the file, the 1-based data row and the column.
pub fn read_poses(path: &Path) -> Result<PoseSet> {
    if let Some(poses) = plain_csv_poses(path) {
        return Ok(poses);
    }
    let mut numeric = COLUMNS_3D.to_vec();
    numeric.push("theta");
    let table = Table::read_with_numbers(path, &numeric)?;
    let spatial = table.has("z") || COLUMNS_3D[3..].iter().any(|c| table.has(c));
    let planar = !spatial && table.has("theta");
    if planar {
        let [x, y, h] = COLUMNS_2D.map(|c| table.f64_column(c, EXPECTED));
        let (x, y, h) = (x?, y?, h?);
        if table.height() == 0 {
            return Err(TableError::NoRows {
                path: path.to_path_buf(),
            }
            .into());
        }
        let poses = (0..table.height())
            .map(|i| Pose2 {
                position: Vector2::new(x[i], y[i]),
                heading: h[i],
            })
            .collect();
        return Ok(PoseSet::Planar(poses));
    }
    let columns = table.pose_columns(["x", "y", "z"], ["qw", "qx", "qy", "qz"], EXPECTED)?;
    if columns.is_empty() {
        return Err(TableError::NoRows {
            path: path.to_path_buf(),
        }
        .into());
    }
    Ok(PoseSet::Spatial(
        (0..columns.len()).map(|i| columns.pose(i)).collect(),
    ))
}

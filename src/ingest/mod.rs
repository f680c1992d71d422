//! Getting data in: tables (CSV, Parquet) read with polars, demonstrations into recordings,
//! and recordings back out as tables.

mod demos;
mod export;
mod markers;
mod parquet_check;
mod robot;
mod synthetic;
mod table;

pub use crate::store::cdr::decode_joint_state;
pub use demos::{DemoFrame, DemoOptions, LengthUnit, ingest_demos, sha256_file};
pub use export::export;
pub use markers::{MarkerOptions, MarkerReport, ingest_markers};
pub use robot::{RobotOptions, ingest_robot};
pub use synthetic::{Dataset, Generated, generate};
pub use table::{PoseColumns, Table, TableFormat, format_seconds, read_poses, sha256_hex};

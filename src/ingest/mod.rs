//! Reading demonstrations from tables (CSV, Parquet) with polars.

mod table;

pub use table::{TableFormat, read_poses};

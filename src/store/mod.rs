//! Recordings on disk: MCAP files with JSON messages (the only module that imports mcap).
//!
//! One file per take. Topics and schemas are in [`schema`]; provenance in [`meta`]; writing in
//! [`writer`] (temporary file renamed at the end, never overwriting without `force`); streaming
//! reading that survives damage in [`reader`].

pub mod cdr;
pub mod inspect;
mod mcap_write;
pub mod meta;
pub mod reader;
pub mod ros2;
pub mod schema;
pub mod stale;
pub mod take;
pub mod writer;

pub use meta::{RecordingKind, RecordingMeta};
pub use reader::{Scan, scan, scan_bytes};
pub use stale::temporary;
pub use take::{StampedPose, Take, expand_recordings, read_take, recording_files};
pub use writer::{METADATA_NAME, RecordingWriter, write_file_atomic};

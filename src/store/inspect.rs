//! What `geomimic inspect` reports of an MCAP file: records, channels with their message counts
//! and time ranges, metadata, attachments and damage.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::scan;
use crate::error::Result;

/// A schema record of the file.
#[derive(Debug, Clone, Serialize)]
pub struct SchemaReport {
    /// The record id.
    pub id: u16,
    /// Its name.
    pub name: String,
    /// Its encoding.
    pub encoding: String,
    /// Bytes of schema data.
    pub data_len: usize,
}

/// A channel of the file, with its messages counted.
#[derive(Debug, Clone, Serialize, Default)]
pub struct ChannelReport {
    /// The record id.
    pub id: u16,
    /// The topic.
    pub topic: String,
    /// The message encoding (`json`, `cdr`).
    pub message_encoding: String,
    /// Its schema id (0: none).
    pub schema_id: u16,
    /// Its schema's name.
    pub schema_name: Option<String>,
    /// Its metadata.
    pub metadata: BTreeMap<String, String>,
    /// Messages read.
    pub message_count: u64,
    /// The first log time (ns), where it has messages.
    pub first_log_time: Option<u64>,
    /// The last log time (ns).
    pub last_log_time: Option<u64>,
}

/// An attachment of the file.
#[derive(Debug, Clone, Serialize)]
pub struct AttachmentReport {
    /// Its name.
    pub name: String,
    /// Its media type.
    pub media_type: String,
    /// Bytes of data.
    pub size: usize,
}

/// A metadata record of the file.
#[derive(Debug, Clone, Serialize)]
pub struct MetadataReport {
    /// Its name.
    pub name: String,
    /// Its key-value pairs.
    pub metadata: BTreeMap<String, String>,
}

/// The file's statistics record, as written.
#[derive(Debug, Clone, Serialize)]
pub struct StatisticsReport {
    /// Messages read.
    pub message_count: u64,
    /// Chunks counted by the writer.
    pub chunk_count: u32,
    /// The first message time (ns) written.
    pub message_start_time: u64,
    /// The last message time (ns) written.
    pub message_end_time: u64,
}

/// What `geomimic inspect` reports of one MCAP file.
#[derive(Debug, Clone, Serialize)]
pub struct FileReport {
    /// The file as given.
    pub path: String,
    /// Its size (bytes).
    pub file_size: u64,
    /// Whether the file ends with its footer and magic.
    pub complete: bool,
    /// The header's profile.
    pub profile: Option<String>,
    /// The header's writing library.
    pub library: Option<String>,
    /// Whether it has a summary section.
    pub has_summary: bool,
    /// The statistics record, where there is one.
    pub statistics: Option<StatisticsReport>,
    /// Chunks per compression (`""`: uncompressed).
    pub chunks: BTreeMap<String, usize>,
    /// Chunk index records.
    pub chunk_indexes: usize,
    /// Messages read.
    pub message_count: u64,
    /// The first and last log time over all channels (ns).
    pub time_range: Option<[u64; 2]>,
    /// Its schemas.
    pub schemas: Vec<SchemaReport>,
    /// Its channels.
    pub channels: Vec<ChannelReport>,
    /// Its metadata.
    pub metadata: Vec<MetadataReport>,
    /// Its attachments.
    pub attachments: Vec<AttachmentReport>,
    /// The damage found (empty for a sound file).
    pub warnings: Vec<String>,
}

/// Reads `path` whole: its records, channels with their message counts and time ranges, and
/// any damage (as warnings: a damaged file is reported, not refused).
pub fn inspect(path: &Path) -> Result<FileReport> {
    // Per channel id: count, first and last log time.
    let mut seen: BTreeMap<u16, (u64, u64, u64)> = BTreeMap::new();
    let s = scan(path, |m| {
        let e = seen
            .entry(m.channel.id)
            .or_insert((0, m.log_time, m.log_time));
        e.0 += 1;
        e.1 = e.1.min(m.log_time);
        e.2 = e.2.max(m.log_time);
        Ok(())
    })?;
    let channels: Vec<ChannelReport> = s
        .channels
        .values()
        .map(|c| {
            let (count, first, last) = seen.get(&c.id).copied().unwrap_or_default();
            ChannelReport {
                id: c.id,
                topic: c.topic.clone(),
                message_encoding: c.message_encoding.clone(),
                schema_id: c.schema_id,
                schema_name: s.schemas.get(&c.schema_id).map(|x| x.name.clone()),
                metadata: c.metadata.clone(),
                message_count: count,
                first_log_time: (count > 0).then_some(first),
                last_log_time: (count > 0).then_some(last),
            }
        })
        .collect();
    let message_count = seen.values().map(|v| v.0).sum();
    let time_range = seen
        .values()
        .fold(None, |acc: Option<[u64; 2]>, v| match acc {
            None => Some([v.1, v.2]),
            Some([a, b]) => Some([a.min(v.1), b.max(v.2)]),
        });
    Ok(FileReport {
        path: path.display().to_string(),
        file_size: s.file_size,
        complete: s.complete,
        profile: s.header.as_ref().map(|h| h.0.clone()),
        library: s.header.as_ref().map(|h| h.1.clone()),
        has_summary: s.has_summary,
        statistics: s.statistics.as_ref().map(|st| StatisticsReport {
            message_count: st.message_count,
            chunk_count: st.chunk_count,
            message_start_time: st.message_start_time,
            message_end_time: st.message_end_time,
        }),
        chunks: s.chunks.clone(),
        chunk_indexes: s.chunk_indexes,
        message_count,
        time_range,
        schemas: s
            .schemas
            .values()
            .map(|x| SchemaReport {
                id: x.id,
                name: x.name.clone(),
                encoding: x.encoding.clone(),
                data_len: x.data.len(),
            })
            .collect(),
        channels,
        metadata: s
            .metadata
            .iter()
            .map(|(name, m)| MetadataReport {
                name: name.clone(),
                metadata: m.clone(),
            })
            .collect(),
        attachments: s
            .attachments
            .iter()
            .map(|a| AttachmentReport {
                name: a.name.clone(),
                media_type: a.media_type.clone(),
                size: a.data.len(),
            })
            .collect(),
        warnings: s.warnings.clone(),
    })
}

//! Reading recordings, streaming record by record.
//!
//! The top-level framing of MCAP (magic, then records of `opcode: u8, length: u64 LE, body`) is
//! walked here directly, so that the byte offset of every record is known; records are parsed
//! and chunks decompressed by the `mcap` crate. Memory use is bounded by the largest record
//! (a chunk), not the file. On a damaged or truncated file everything before the damage is
//! returned, with a warning that names the offset.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use mcap::records::{Record, op};

use crate::error::{Error, Result};

/// A schema record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    /// Id.
    pub id: u16,
    /// Name (e.g. `foxglove.PoseInFrame`).
    pub name: String,
    /// Encoding (e.g. `jsonschema`, `ros2msg`).
    pub encoding: String,
    /// The schema's bytes.
    pub data: Vec<u8>,
}

/// A channel record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Message encoding (e.g. `json`, `cdr`).
    pub message_encoding: String,
    /// Schema id (0: none).
    pub schema_id: u16,
    /// Channel metadata.
    pub metadata: BTreeMap<String, String>,
}

/// An attachment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentInfo {
    /// Name.
    pub name: String,
    /// Media type.
    pub media_type: String,
    /// Contents.
    pub data: Vec<u8>,
}

/// The summary's statistics record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatisticsInfo {
    /// Messages in the file.
    pub message_count: u64,
    /// Chunks.
    pub chunk_count: u32,
    /// First message log time (ns).
    pub message_start_time: u64,
    /// Last message log time (ns).
    pub message_end_time: u64,
    /// Messages per channel id.
    pub channel_message_counts: BTreeMap<u16, u64>,
}

/// Everything but the messages of an MCAP file, gathered while streaming through it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scan {
    /// The file.
    pub path: PathBuf,
    /// Its size in bytes.
    pub file_size: u64,
    /// Header profile and library.
    pub header: Option<(String, String)>,
    /// Schemas by id.
    pub schemas: BTreeMap<u16, SchemaInfo>,
    /// Channels by id.
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// Metadata records (name, map), in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Attachments, in file order.
    pub attachments: Vec<AttachmentInfo>,
    /// The statistics record, if the file has a summary with one.
    pub statistics: Option<StatisticsInfo>,
    /// Chunks per compression (`""` for uncompressed).
    pub chunks: BTreeMap<String, usize>,
    /// Chunk index records in the summary.
    pub chunk_indexes: usize,
    /// Whether a summary section was found (a `DataEnd` followed by summary records).
    pub has_summary: bool,
    /// Whether the file ends with a footer and the closing magic.
    pub complete: bool,
    /// Damage found, each naming the byte offset.
    pub warnings: Vec<String>,
}

/// A message as streamed to the caller.
#[derive(Debug)]
pub struct RawMessage<'a> {
    /// Its channel.
    pub channel: &'a ChannelInfo,
    /// Its channel's schema, if any.
    pub schema: Option<&'a SchemaInfo>,
    /// Log time, ns.
    pub log_time: u64,
    /// Sequence number.
    pub sequence: u32,
    /// Serialised message.
    pub data: &'a [u8],
}

fn opcode_name(opcode: u8) -> &'static str {
    match opcode {
        op::HEADER => "Header",
        op::FOOTER => "Footer",
        op::SCHEMA => "Schema",
        op::CHANNEL => "Channel",
        op::MESSAGE => "Message",
        op::CHUNK => "Chunk",
        op::MESSAGE_INDEX => "MessageIndex",
        op::CHUNK_INDEX => "ChunkIndex",
        op::ATTACHMENT => "Attachment",
        op::ATTACHMENT_INDEX => "AttachmentIndex",
        op::STATISTICS => "Statistics",
        op::METADATA => "Metadata",
        op::METADATA_INDEX => "MetadataIndex",
        op::SUMMARY_OFFSET => "SummaryOffset",
        op::DATA_END => "DataEnd",
        _ => "unknown",
    }
}

/// Reads up to `buf.len()` bytes; returns how many were read (fewer only at the end).
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

impl Scan {
    fn on_record<F>(&mut self, record: Record<'_>, offset: u64, on_message: &mut F) -> Result<()>
    where
        F: FnMut(RawMessage<'_>) -> Result<()>,
    {
        match record {
            Record::Header(h) => self.header = Some((h.profile, h.library)),
            Record::Schema { header, data } => {
                self.schemas.entry(header.id).or_insert(SchemaInfo {
                    id: header.id,
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                });
            }
            Record::Channel(c) => {
                self.channels.entry(c.id).or_insert(ChannelInfo {
                    id: c.id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    schema_id: c.schema_id,
                    metadata: c.metadata,
                });
            }
            Record::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(channel) => {
                    let schema = self.schemas.get(&channel.schema_id);
                    on_message(RawMessage {
                        channel,
                        schema,
                        log_time: header.log_time,
                        sequence: header.sequence,
                        data: &data,
                    })?;
                }
                None => self.warnings.push(format!(
                    "offset {offset}: message on unknown channel {}",
                    header.channel_id
                )),
            },
            Record::Chunk { header, data } => {
                *self.chunks.entry(header.compression.clone()).or_default() += 1;
                match mcap::read::ChunkReader::new(header, &data) {
                    Ok(reader) => {
                        for inner in reader {
                            match inner {
                                Ok(r) => self.on_record(r, offset, on_message)?,
                                Err(e) => {
                                    self.warnings
                                        .push(format!("offset {offset}: damaged chunk: {e}"));
                                    break;
                                }
                            }
                        }
                    }
                    Err(e) => self
                        .warnings
                        .push(format!("offset {offset}: unreadable chunk: {e}")),
                }
            }
            Record::Attachment { header, data, .. } => self.attachments.push(AttachmentInfo {
                name: header.name,
                media_type: header.media_type,
                data: data.into_owned(),
            }),
            Record::Metadata(m) => self.metadata.push((m.name, m.metadata)),
            Record::Statistics(s) => {
                self.statistics = Some(StatisticsInfo {
                    message_count: s.message_count,
                    chunk_count: s.chunk_count,
                    message_start_time: s.message_start_time,
                    message_end_time: s.message_end_time,
                    channel_message_counts: s.channel_message_counts,
                })
            }
            Record::ChunkIndex(_) => self.chunk_indexes += 1,
            Record::DataEnd(_) => {}
            _ => {}
        }
        Ok(())
    }
}

/// Streams through an MCAP file: `on_message` sees every message in file order; the returned
/// [`Scan`] holds the rest. Errors only if the file cannot be opened or is not MCAP at all (or
/// if `on_message` errs); damage past the magic is reported in [`Scan::warnings`].
pub fn scan<F>(path: &Path, mut on_message: F) -> Result<Scan>
where
    F: FnMut(RawMessage<'_>) -> Result<()>,
{
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(io)?;
    let file_size = file.metadata().map_err(io)?.len();
    let mut r = BufReader::with_capacity(1 << 16, file);
    let mut magic = [0u8; 8];
    let n = read_full(&mut r, &mut magic).map_err(io)?;
    if n < 8 || magic != mcap::MAGIC {
        return Err(Error::NotMcap {
            path: path.to_path_buf(),
            reason: if n < 8 {
                format!("{n} bytes, shorter than the MCAP magic")
            } else {
                "does not start with the MCAP magic".into()
            },
        });
    }
    let mut s = Scan {
        path: path.to_path_buf(),
        file_size,
        ..Scan::default()
    };
    let mut offset = 8u64;
    let mut body = Vec::new();
    let mut after_data_end = false;
    loop {
        let mut head = [0u8; 9];
        let n = read_full(&mut r, &mut head).map_err(io)?;
        if n == 0 {
            s.warnings.push(format!(
                "offset {offset}: file ends without a footer (truncated; read up to here)"
            ));
            break;
        }
        if n < 9 {
            s.warnings.push(format!(
                "offset {offset}: truncated record header ({n} of 9 bytes)"
            ));
            break;
        }
        let opcode = head[0];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&head[1..]);
        let len = u64::from_le_bytes(len_bytes);
        let remaining = file_size.saturating_sub(offset + 9);
        if len > remaining {
            s.warnings.push(format!(
                "offset {offset}: {} record claims {len} bytes but only {remaining} remain \
                 (truncated or not closed; read up to here)",
                opcode_name(opcode)
            ));
            break;
        }
        let len = len as usize;
        body.resize(len, 0);
        let got = read_full(&mut r, &mut body).map_err(io)?;
        if got < len {
            s.warnings.push(format!(
                "offset {offset}: {} record truncated ({got} of {len} bytes)",
                opcode_name(opcode)
            ));
            break;
        }
        match mcap::parse_record(opcode, &body) {
            Ok(record) => {
                if opcode == op::DATA_END {
                    after_data_end = true;
                } else if after_data_end && opcode != op::FOOTER {
                    s.has_summary = true;
                }
                let is_footer = opcode == op::FOOTER;
                s.on_record(record, offset, &mut on_message)?;
                if is_footer {
                    let mut end = [0u8; 8];
                    let n = read_full(&mut r, &mut end).map_err(io)?;
                    if n == 8 && end == mcap::MAGIC {
                        s.complete = true;
                    } else {
                        s.warnings.push(format!(
                            "offset {}: missing closing magic",
                            offset + 9 + len as u64
                        ));
                    }
                    break;
                }
            }
            Err(e) => {
                s.warnings.push(format!(
                    "offset {offset}: cannot parse {} record: {e}",
                    opcode_name(opcode)
                ));
                break;
            }
        }
        offset += 9 + len as u64;
    }
    Ok(s)
}

//! Reading recordings, streaming record by record.
//!
//! The top-level framing of MCAP (magic, then records of `opcode: u8, length: u64 LE, body`) is
//! walked here directly, so that the byte offset of every record is known; records are parsed
//! here too, every length checked against the bytes that remain before anything is allocated,
//! and chunks are decompressed as a stream that stops at the size they claim. Memory use is bounded by the largest record
//! (a chunk), not the file. On a damaged or truncated file everything before the damage is
//! returned, with a warning that names the offset.

use crate::error::{Error, McapError, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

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

/// MCAP's opcodes (the specification's table).
mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// The 8 bytes an MCAP file starts and ends with.
pub const MAGIC: [u8; 8] = *b"\x89MCAP0\r\n";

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

/// A bounds-checked little-endian cursor over one record's body. Every length read from the
/// file is checked against the bytes that remain before anything is allocated for it.
struct Body<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Body<'a> {
    fn take(&mut self, n: usize, field: &str) -> std::result::Result<&'a [u8], String> {
        let left = self.data.len() - self.pos;
        if n > left {
            return Err(format!(
                "`{field}` needs {n} bytes at byte {} of the record, {left} remain",
                self.pos
            ));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, field: &str) -> std::result::Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, field)?);
        Ok(a)
    }

    fn u16(&mut self, field: &str) -> std::result::Result<u16, String> {
        self.array(field).map(u16::from_le_bytes)
    }

    fn u32(&mut self, field: &str) -> std::result::Result<u32, String> {
        self.array(field).map(u32::from_le_bytes)
    }

    fn u64(&mut self, field: &str) -> std::result::Result<u64, String> {
        self.array(field).map(u64::from_le_bytes)
    }

    /// A length read from the file, as `usize` (it is checked against the bytes left by
    /// [`Body::take`] before use).
    fn len(&mut self, wide: bool, field: &str) -> std::result::Result<usize, String> {
        let n = if wide {
            self.u64(field)?
        } else {
            u64::from(self.u32(field)?)
        };
        usize::try_from(n).map_err(|_| format!("`{field}`: length {n} does not fit in memory"))
    }

    /// `u32` length-prefixed bytes (`wide`: `u64`).
    fn bytes(&mut self, wide: bool, field: &str) -> std::result::Result<&'a [u8], String> {
        let n = self.len(wide, field)?;
        self.take(n, field)
    }

    fn string(&mut self, field: &str) -> std::result::Result<String, String> {
        let b = self.bytes(false, field)?;
        String::from_utf8(b.to_vec()).map_err(|_| format!("`{field}` is not UTF-8"))
    }

    /// A map: its length in bytes (u32), then key-value pairs read by `pair` within them.
    fn map<K: Ord, V>(
        &mut self,
        field: &str,
        mut pair: impl FnMut(&mut Body<'a>) -> std::result::Result<(K, V), String>,
    ) -> std::result::Result<BTreeMap<K, V>, String> {
        let mut inner = Body {
            data: self.bytes(false, field)?,
            pos: 0,
        };
        let mut map = BTreeMap::new();
        while inner.pos < inner.data.len() {
            let (k, v) = pair(&mut inner)?;
            if map.insert(k, v).is_some() {
                return Err(format!("`{field}` has a key twice"));
            }
        }
        Ok(map)
    }

    fn string_map(&mut self, field: &str) -> std::result::Result<BTreeMap<String, String>, String> {
        self.map(field, |b| Ok((b.string(field)?, b.string(field)?)))
    }

    fn rest(&mut self) -> &'a [u8] {
        let s = &self.data[self.pos..];
        self.pos = self.data.len();
        s
    }
}

/// The decompressed records of a chunk, at most `uncompressed_size` bytes grown as they are
/// produced (never allocated up front from the size the file claims), checked against that size
/// and, when it is not zero, the CRC-32.
fn chunk_records(
    compression: &str,
    compressed: &[u8],
    uncompressed_size: u64,
    crc: u32,
) -> std::result::Result<Vec<u8>, String> {
    let limit = uncompressed_size.saturating_add(1);
    let mut out = Vec::new();
    let read = match compression {
        "" => {
            out.extend_from_slice(compressed);
            Ok(out.len())
        }
        "zstd" => {
            // The decoder's window (its largest allocation) need not exceed what the chunk
            // claims to hold; 16 MiB is allowed whatever it claims, which covers every
            // compression level's default window.
            let log = (64 - uncompressed_size.max(1).leading_zeros()).clamp(24, 27);
            zstd::stream::read::Decoder::with_buffer(compressed)
                .and_then(|mut d| {
                    d.window_log_max(log)?;
                    d.take(limit).read_to_end(&mut out)
                })
                .map_err(|e| format!("zstd: {e}"))
        }
        "lz4" => lz4::Decoder::new(compressed)
            .and_then(|d| d.take(limit).read_to_end(&mut out))
            .map_err(|e| format!("lz4: {e}")),
        other => return Err(format!("unknown compression `{other}`")),
    };
    read?;
    if out.len() as u64 != uncompressed_size {
        return Err(format!(
            "holds {}{} bytes, its header says {uncompressed_size}",
            out.len(),
            if out.len() as u64 > uncompressed_size {
                " or more"
            } else {
                ""
            }
        ));
    }
    if crc != 0 {
        let got = crc32fast::hash(&out);
        if got != crc {
            return Err(format!(
                "CRC-32 {got:08x} of its records, its header says {crc:08x}"
            ));
        }
    }
    Ok(out)
}

/// What [`Scan::on_record`] tells the loop.
enum Flow {
    Go,
    /// Damage: stop reading here.
    Stop,
}

impl Scan {
    /// The scan of an undamaged file, or [`McapError::Damaged`] naming the file and its first
    /// damage (for readers that refuse a partial file instead of using what came before).
    pub fn undamaged(self) -> Result<Self> {
        match self.warnings.first() {
            Some(w) => Err(McapError::Damaged {
                path: self.path.clone(),
                message: w.clone(),
            }
            .into()),
            None => Ok(self),
        }
    }

    /// Parses one record and folds it in; damage is a warning naming `offset` and stops.
    fn on_record<F>(
        &mut self,
        opcode: u8,
        body: &[u8],
        offset: u64,
        in_chunk: bool,
        on_message: &mut F,
    ) -> Result<Flow>
    where
        F: FnMut(RawMessage<'_>) -> Result<()>,
    {
        let mut b = Body { data: body, pos: 0 };
        match self.fold(opcode, &mut b, offset, in_chunk, on_message) {
            Ok(flow) => Ok(flow),
            Err(Damage::Caller(e)) => Err(e),
            Err(Damage::Record(why)) => {
                self.warnings.push(format!(
                    "offset {offset}: {}{} record: {why}",
                    if in_chunk { "chunk: " } else { "" },
                    opcode_name(opcode)
                ));
                Ok(Flow::Stop)
            }
        }
    }

    /// Folds one record into the scan (a chunk's records one by one); `offset` is the record's
    /// position in the file. In a chunk only schemas, channels and messages may appear.
    fn fold<F>(
        &mut self,
        opcode: u8,
        b: &mut Body<'_>,
        offset: u64,
        in_chunk: bool,
        on_message: &mut F,
    ) -> std::result::Result<Flow, Damage>
    where
        F: FnMut(RawMessage<'_>) -> Result<()>,
    {
        if in_chunk && !matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
            return Err(Damage::Record(
                "only schemas, channels and messages belong in a chunk".into(),
            ));
        }
        match opcode {
            op::HEADER => {
                let profile = b.string("profile")?;
                let library = b.string("library")?;
                self.header = Some((profile, library));
            }
            op::SCHEMA => self.schema(b)?,
            op::CHANNEL => self.channel(b)?,
            op::MESSAGE => self.message(b, on_message)?,
            op::CHUNK => return self.chunk(b, offset, on_message),
            op::ATTACHMENT => self.attachment(b)?,
            op::METADATA => {
                let name = b.string("name")?;
                let map = b.string_map("metadata")?;
                self.metadata.push((name, map));
            }
            op::STATISTICS => self.statistics = Some(statistics(b)?),
            op::CHUNK_INDEX => self.chunk_indexes += 1,
            op::FOOTER => {
                let _summary_start = b.u64("summary_start")?;
                let _summary_offset_start = b.u64("summary_offset_start")?;
                let _summary_crc = b.u32("summary_crc")?;
            }
            // Indexes, offsets, the data end and records of later versions of the format are
            // skipped, as the specification asks of readers.
            _ => {}
        }
        Ok(Flow::Go)
    }

    /// A schema record: the first with an id is kept.
    fn schema(&mut self, b: &mut Body<'_>) -> std::result::Result<(), Damage> {
        let id = b.u16("id")?;
        let name = b.string("name")?;
        let encoding = b.string("encoding")?;
        let data = b.bytes(false, "data")?;
        self.schemas.entry(id).or_insert_with(|| SchemaInfo {
            id,
            name,
            encoding,
            data: data.to_vec(),
        });
        Ok(())
    }

    /// A channel record: the first with an id is kept.
    fn channel(&mut self, b: &mut Body<'_>) -> std::result::Result<(), Damage> {
        let id = b.u16("id")?;
        let schema_id = b.u16("schema_id")?;
        let topic = b.string("topic")?;
        let message_encoding = b.string("message_encoding")?;
        let metadata = b.string_map("metadata")?;
        self.channels.entry(id).or_insert(ChannelInfo {
            id,
            topic,
            message_encoding,
            schema_id,
            metadata,
        });
        Ok(())
    }

    /// A message record, handed to `on_message` with its channel and schema.
    fn message<F>(
        &mut self,
        b: &mut Body<'_>,
        on_message: &mut F,
    ) -> std::result::Result<(), Damage>
    where
        F: FnMut(RawMessage<'_>) -> Result<()>,
    {
        let channel_id = b.u16("channel_id")?;
        let sequence = b.u32("sequence")?;
        let log_time = b.u64("log_time")?;
        let _publish_time = b.u64("publish_time")?;
        let data = b.rest();
        let Some(channel) = self.channels.get(&channel_id) else {
            return Err(Damage::Record(format!(
                "message on channel {channel_id}, which no channel record declares"
            )));
        };
        let schema = self.schemas.get(&channel.schema_id);
        on_message(RawMessage {
            channel,
            schema,
            log_time,
            sequence,
            data,
        })
        .map_err(Damage::Caller)?;
        Ok(())
    }

    /// A chunk: its records decompressed, checked against the CRC and folded in one by one.
    fn chunk<F>(
        &mut self,
        b: &mut Body<'_>,
        offset: u64,
        on_message: &mut F,
    ) -> std::result::Result<Flow, Damage>
    where
        F: FnMut(RawMessage<'_>) -> Result<()>,
    {
        let _start = b.u64("message_start_time")?;
        let _end = b.u64("message_end_time")?;
        let uncompressed_size = b.u64("uncompressed_size")?;
        let crc = b.u32("uncompressed_crc")?;
        let compression = b.string("compression")?;
        let compressed = b.bytes(true, "records")?;
        *self.chunks.entry(compression.clone()).or_default() += 1;
        let records = chunk_records(&compression, compressed, uncompressed_size, crc)?;
        let mut pos = 0usize;
        while pos < records.len() {
            let mut head = Body {
                data: &records[pos..],
                pos: 0,
            };
            let inner_opcode = head.array::<1>("opcode")?[0];
            let len = head.len(true, "record length")?;
            let inner = head.take(len, &format!("{} record", opcode_name(inner_opcode)))?;
            pos += 9 + len;
            if let Flow::Stop = self
                .on_record(inner_opcode, inner, offset, true, on_message)
                .map_err(Damage::Caller)?
            {
                return Ok(Flow::Stop);
            }
        }
        Ok(Flow::Go)
    }

    /// An attachment record, its CRC-32 checked where it has one.
    fn attachment(&mut self, b: &mut Body<'_>) -> std::result::Result<(), Damage> {
        let _log_time = b.u64("log_time")?;
        let _create_time = b.u64("create_time")?;
        let name = b.string("name")?;
        let media_type = b.string("media_type")?;
        let data = b.bytes(true, "data")?;
        let end = b.pos;
        let crc = b.u32("crc")?;
        if crc != 0 {
            let got = crc32fast::hash(&b.data[..end]);
            if got != crc {
                return Err(Damage::Record(format!(
                    "CRC-32 {got:08x}, the record says {crc:08x}"
                )));
            }
        }
        self.attachments.push(AttachmentInfo {
            name,
            media_type,
            data: data.to_vec(),
        });
        Ok(())
    }
}

/// A statistics record.
fn statistics(b: &mut Body<'_>) -> std::result::Result<StatisticsInfo, Damage> {
    let message_count = b.u64("message_count")?;
    let _schemas = b.u16("schema_count")?;
    let _channels = b.u32("channel_count")?;
    let _attachments = b.u32("attachment_count")?;
    let _metadata = b.u32("metadata_count")?;
    let chunk_count = b.u32("chunk_count")?;
    let message_start_time = b.u64("message_start_time")?;
    let message_end_time = b.u64("message_end_time")?;
    let channel_message_counts = b.map("channel_message_counts", |m| {
        Ok((
            m.u16("channel_message_counts")?,
            m.u64("channel_message_counts")?,
        ))
    })?;
    Ok(StatisticsInfo {
        message_count,
        chunk_count,
        message_start_time,
        message_end_time,
        channel_message_counts,
    })
}

/// Why a record could not be folded in.
enum Damage {
    /// The record is damaged.
    Record(String),
    /// The caller's `on_message` failed.
    Caller(Error),
}

impl From<String> for Damage {
    fn from(s: String) -> Self {
        Self::Record(s)
    }
}

/// Streams through an MCAP file: `on_message` sees every message in file order; the returned
/// [`Scan`] holds the rest. Errors only if the file cannot be opened or is not MCAP at all (or
/// if `on_message` errs); damage past the magic is reported in [`Scan::warnings`].
pub fn scan<F>(path: &Path, on_message: F) -> Result<Scan>
where
    F: FnMut(RawMessage<'_>) -> Result<()>,
{
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(io)?;
    let file_size = file.metadata().map_err(io)?.len();
    scan_from(
        path,
        file_size,
        BufReader::with_capacity(1 << 16, file),
        on_message,
    )
}

/// [`scan`] over bytes in memory; `path` only names them in errors and warnings.
pub fn scan_bytes<F>(path: &Path, bytes: &[u8], on_message: F) -> Result<Scan>
where
    F: FnMut(RawMessage<'_>) -> Result<()>,
{
    scan_from(path, bytes.len() as u64, bytes, on_message)
}

fn scan_from<F>(path: &Path, file_size: u64, mut r: impl Read, mut on_message: F) -> Result<Scan>
where
    F: FnMut(RawMessage<'_>) -> Result<()>,
{
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut magic = [0u8; 8];
    let n = read_full(&mut r, &mut magic).map_err(io)?;
    if n < 8 || magic != MAGIC {
        return Err(McapError::NotMcap {
            path: path.to_path_buf(),
            reason: if n < 8 {
                format!("{n} bytes, shorter than the MCAP magic")
            } else {
                "does not start with the MCAP magic".into()
            },
        }
        .into());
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
        if opcode == op::DATA_END {
            after_data_end = true;
        } else if after_data_end && opcode != op::FOOTER {
            s.has_summary = true;
        }
        if let Flow::Stop = s.on_record(opcode, &body, offset, false, &mut on_message)? {
            break;
        }
        if opcode == op::FOOTER {
            let mut end = [0u8; 8];
            let n = read_full(&mut r, &mut end).map_err(io)?;
            if n == 8 && end == MAGIC {
                s.complete = true;
            } else {
                s.warnings.push(format!(
                    "offset {}: missing closing magic",
                    offset + 9 + len as u64
                ));
            }
            break;
        }
        offset += 9 + len as u64;
    }
    Ok(s)
}

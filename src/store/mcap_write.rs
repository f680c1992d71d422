//! The MCAP encoder behind [`super::RecordingWriter`]: the bytes that `mcap::Writer` writes with
//! zstd chunks, one compression thread and seeking output (its default record layout: summary
//! with repeated schemas and channels, statistics, chunk, attachment and metadata indexes,
//! summary offsets, every CRC), written without its per-field small writes.
//!
//! `mcap::Writer` passes every message to the zstd stream as seven small writes (opcode,
//! length, four header fields, payload), each one a call into libzstd and a CRC update; at 200k
//! poses that was 35 ms of a 235 ms ingest. Here a chunk's records are laid out in memory, with
//! the payload encoded in place, and the whole chunk is handed to the same zstd stream (same
//! level, same parameters, no content size) in one call when it is complete. libzstd cuts the
//! stream into the same 128 KiB blocks whichever way the input arrives, so the compressed
//! bytes are the same: a test compares whole files with `mcap::Writer`'s, byte for byte.
//!
//! Record layouts follow the MCAP specification (<https://mcap.dev/spec>): little-endian
//! integers, strings and byte arrays prefixed by their length (u32; u64 for chunk records and
//! attachment data), maps and arrays prefixed by their length in bytes.

use std::collections::BTreeMap;
use std::convert::Infallible;
use std::io::{self, Write};

use zstd::stream::raw::{CParameter, Encoder, Operation};
use zstd::zstd_safe::{InBuffer, OutBuffer};

/// The MCAP magic, at the start and the end of a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Record opcodes.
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

/// Free room in the compressed buffer below which it grows (it starts at zstd's bound for the
/// whole chunk, so this is a guard).
const OUT_RESERVE: usize = 16 * 1024;

/// Little-endian field writers on a byte buffer.
trait Put {
    fn u16(&mut self, v: u16);
    fn u32(&mut self, v: u32);
    fn u64(&mut self, v: u64);
    /// A string: u32 byte length, then UTF-8.
    fn string(&mut self, s: &str);
    /// A map of strings: u32 byte length of the entries, then key, value, ... in key order.
    fn string_map(&mut self, m: &BTreeMap<String, String>);
    /// A map of u16 to u64, the same way.
    fn int_map(&mut self, m: &BTreeMap<u16, u64>);
}

impl Put for Vec<u8> {
    fn u16(&mut self, v: u16) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.extend_from_slice(s.as_bytes());
    }
    fn string_map(&mut self, m: &BTreeMap<String, String>) {
        let len: usize = m.iter().map(|(k, v)| 8 + k.len() + v.len()).sum();
        self.u32(len as u32);
        for (k, v) in m {
            self.string(k);
            self.string(v);
        }
    }
    fn int_map(&mut self, m: &BTreeMap<u16, u64>) {
        self.u32((m.len() * 10) as u32);
        for (k, v) in m {
            self.u16(*k);
            self.u64(*v);
        }
    }
}

/// The output: counts bytes and keeps a CRC-32 of what it wrote since the last
/// [`Counted::take_crc`].
struct Counted<W> {
    inner: W,
    position: u64,
    crc: crc32fast::Hasher,
}

impl<W: Write> Counted<W> {
    fn write(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.crc.update(bytes);
        self.position += bytes.len() as u64;
        self.inner.write_all(bytes)
    }

    /// Writes a whole record: opcode, u64 length, body.
    fn record(&mut self, opcode: u8, body: &[u8]) -> io::Result<()> {
        let mut head = [0u8; 9];
        head[0] = opcode;
        head[1..].copy_from_slice(&(body.len() as u64).to_le_bytes());
        self.write(&head)?;
        self.write(body)
    }

    /// The CRC-32 of the bytes written since the last call; starts a new one.
    fn take_crc(&mut self) -> u32 {
        std::mem::take(&mut self.crc).finalize()
    }
}

/// A schema as the summary repeats it.
struct SchemaRecord {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

/// A channel as the summary repeats it.
struct ChannelRecord {
    schema_id: u16,
    topic: String,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
}

/// One chunk's entry in the summary.
struct ChunkIndex {
    message_start_time: u64,
    message_end_time: u64,
    chunk_start_offset: u64,
    chunk_length: u64,
    message_index_offsets: BTreeMap<u16, u64>,
    message_index_length: u64,
    compressed_size: u64,
    uncompressed_size: u64,
}

/// Where a metadata record is, for the summary.
struct MetadataIndex {
    offset: u64,
    length: u64,
    name: String,
}

/// Where an attachment is, for the summary.
struct AttachmentIndex {
    offset: u64,
    length: u64,
    log_time: u64,
    create_time: u64,
    data_size: u64,
    name: String,
    media_type: String,
}

/// The chunk being filled.
#[derive(Default)]
struct OpenChunk {
    /// Uncompressed records.
    records: Vec<u8>,
    /// `(log_time, offset in records)` per channel, in write order.
    indexes: BTreeMap<u16, Vec<(u64, u64)>>,
    /// Earliest and latest message log time.
    bounds: Option<(u64, u64)>,
}

/// Writes one MCAP file to `W` (see the module documentation for the layout).
pub(crate) struct McapEncoder<W: Write> {
    out: Counted<W>,
    level: i32,
    chunk_size: u64,
    schemas: BTreeMap<u16, SchemaRecord>,
    channels: BTreeMap<u16, ChannelRecord>,
    chunk: OpenChunk,
    /// Reused across chunks: the compression context and its output.
    encoder: Option<Encoder<'static>>,
    compressed: Vec<u8>,
    chunk_indexes: Vec<ChunkIndex>,
    attachments: Vec<AttachmentIndex>,
    metadata: Vec<MetadataIndex>,
    message_bounds: Option<(u64, u64)>,
    message_counts: BTreeMap<u16, u64>,
    /// Reused record body.
    scratch: Vec<u8>,
}

impl<W: Write> McapEncoder<W> {
    /// Starts a file: magic and header record. `level` is the zstd level, `chunk_size` the
    /// uncompressed size after which a message starts a new chunk.
    pub(crate) fn new(
        inner: W,
        profile: &str,
        library: &str,
        level: i32,
        chunk_size: u64,
    ) -> io::Result<Self> {
        let mut out = Counted {
            inner,
            position: 0,
            crc: crc32fast::Hasher::new(),
        };
        out.write(MAGIC)?;
        let mut body = Vec::new();
        body.string(profile);
        body.string(library);
        out.record(op::HEADER, &body)?;
        Ok(Self {
            out,
            level,
            chunk_size,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            chunk: OpenChunk::default(),
            encoder: None,
            compressed: Vec::new(),
            chunk_indexes: Vec::new(),
            attachments: Vec::new(),
            metadata: Vec::new(),
            message_bounds: None,
            message_counts: BTreeMap::new(),
            scratch: Vec::new(),
        })
    }

    /// Appends a record whose body `fill` writes in place to the open chunk (opening one if
    /// needed) and returns the record's offset in the chunk. If `fill` fails, nothing of the
    /// record stays.
    fn chunk_record<E>(
        &mut self,
        opcode: u8,
        fill: impl FnOnce(&mut Vec<u8>) -> Result<(), E>,
    ) -> Result<u64, E> {
        let r = &mut self.chunk.records;
        let start = r.len();
        r.push(opcode);
        r.u64(0);
        if let Err(e) = fill(r) {
            r.truncate(start);
            return Err(e);
        }
        let len = (r.len() - start - 9) as u64;
        r[start + 1..start + 9].copy_from_slice(&len.to_le_bytes());
        Ok(start as u64)
    }

    /// Adds a schema and returns its id (1, 2, ...); one with the same name, encoding and data
    /// as an earlier one gets that one's id. The record goes into the current chunk.
    pub(crate) fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> u16 {
        if let Some((id, _)) = self
            .schemas
            .iter()
            .find(|(_, s)| s.name == name && s.encoding == encoding && s.data == data)
        {
            return *id;
        }
        let id = self.schemas.len() as u16 + 1;
        let Ok(_) = self.chunk_record(op::SCHEMA, |b| {
            schema_body(b, id, name, encoding, data);
            Ok::<_, Infallible>(())
        });
        self.schemas.insert(
            id,
            SchemaRecord {
                name: name.into(),
                encoding: encoding.into(),
                data: data.into(),
            },
        );
        id
    }

    /// Adds a channel and returns its id (1, 2, ...; the same rule as for schemas). The record
    /// goes into the current chunk.
    pub(crate) fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> u16 {
        if let Some((id, _)) = self.channels.iter().find(|(_, c)| {
            c.schema_id == schema_id
                && c.topic == topic
                && c.message_encoding == message_encoding
                && &c.metadata == metadata
        }) {
            return *id;
        }
        let id = self.channels.len() as u16 + 1;
        let channel = ChannelRecord {
            schema_id,
            topic: topic.into(),
            message_encoding: message_encoding.into(),
            metadata: metadata.clone(),
        };
        let Ok(_) = self.chunk_record(op::CHANNEL, |b| {
            channel_body(b, id, &channel);
            Ok::<_, Infallible>(())
        });
        self.channels.insert(id, channel);
        id
    }

    /// Writes a message record whose payload `encode` appends to the chunk in place. A chunk
    /// already over the chunk size is written out first. If `encode` fails, nothing of the
    /// message stays.
    pub(crate) fn write_message<E>(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<(), E>,
    ) -> Result<(), MessageError<E>> {
        if self.chunk.records.len() as u64 > self.chunk_size {
            self.finish_chunk().map_err(MessageError::Io)?;
        }
        let start = self
            .chunk_record(op::MESSAGE, |r| {
                // The header in one copy: this runs once per message.
                let mut header = [0u8; 22];
                header[0..2].copy_from_slice(&channel_id.to_le_bytes());
                header[2..6].copy_from_slice(&sequence.to_le_bytes());
                header[6..14].copy_from_slice(&log_time.to_le_bytes());
                header[14..22].copy_from_slice(&publish_time.to_le_bytes());
                r.extend_from_slice(&header);
                encode(r)
            })
            .map_err(MessageError::Encode)?;
        let bound = |b: Option<(u64, u64)>| {
            Some(b.map_or((log_time, log_time), |(lo, hi)| {
                (lo.min(log_time), hi.max(log_time))
            }))
        };
        self.chunk.bounds = bound(self.chunk.bounds);
        self.message_bounds = bound(self.message_bounds);
        *self.message_counts.entry(channel_id).or_insert(0) += 1;
        self.chunk
            .indexes
            .entry(channel_id)
            .or_default()
            .push((log_time, start));
        Ok(())
    }

    /// Compresses the open chunk into `self.compressed` with the reused zstd stream.
    fn compress(&mut self) -> io::Result<()> {
        let encoder = match &mut self.encoder {
            Some(e) => {
                e.reinit()?;
                e
            }
            None => {
                let mut e = Encoder::with_dictionary(self.level, &[])?;
                e.set_parameter(CParameter::NbWorkers(0))?;
                self.encoder.insert(e)
            }
        };
        let out = &mut self.compressed;
        out.clear();
        out.reserve(zstd::zstd_safe::compress_bound(self.chunk.records.len()) + 1024);
        let mut input = InBuffer::around(&self.chunk.records);
        while input.pos() < self.chunk.records.len() {
            if out.capacity() - out.len() < OUT_RESERVE {
                out.reserve(2 * OUT_RESERVE);
            }
            let pos = out.len();
            let mut output = OutBuffer::around_pos(out, pos);
            encoder.run(&mut input, &mut output)?;
        }
        loop {
            if out.capacity() - out.len() < OUT_RESERVE {
                out.reserve(2 * OUT_RESERVE);
            }
            let pos = out.len();
            let mut output = OutBuffer::around_pos(out, pos);
            if encoder.finish(&mut output, false)? == 0 {
                return Ok(());
            }
        }
    }

    /// Writes the open chunk (if any) and its message indexes.
    fn finish_chunk(&mut self) -> io::Result<()> {
        // A chunk is open while it has records.
        if self.chunk.records.is_empty() {
            return Ok(());
        }
        self.compress()?;
        let chunk_start_offset = self.out.position;
        let uncompressed_size = self.chunk.records.len() as u64;
        let uncompressed_crc = crc32fast::hash(&self.chunk.records);
        let (message_start_time, message_end_time) = self.chunk.bounds.unwrap_or((0, 0));
        let compressed_size = self.compressed.len() as u64;
        let mut head = std::mem::take(&mut self.scratch);
        head.clear();
        head.u64(message_start_time);
        head.u64(message_end_time);
        head.u64(uncompressed_size);
        head.u32(uncompressed_crc);
        head.string("zstd");
        head.u64(compressed_size);
        let record_length = head.len() as u64 + compressed_size;
        let mut prefix = [0u8; 9];
        prefix[0] = op::CHUNK;
        prefix[1..].copy_from_slice(&record_length.to_le_bytes());
        self.out.write(&prefix)?;
        self.out.write(&head)?;
        self.out.write(&self.compressed)?;
        let chunk_length = self.out.position - chunk_start_offset;
        let index_start = self.out.position;
        let mut message_index_offsets = BTreeMap::new();
        for (channel, entries) in self.chunk.indexes.iter().filter(|(_, e)| !e.is_empty()) {
            message_index_offsets.insert(*channel, self.out.position);
            head.clear();
            head.u16(*channel);
            head.u32((entries.len() * 16) as u32);
            for (log_time, offset) in entries {
                head.u64(*log_time);
                head.u64(*offset);
            }
            self.out.record(op::MESSAGE_INDEX, &head)?;
        }
        self.scratch = head;
        self.chunk_indexes.push(ChunkIndex {
            message_start_time,
            message_end_time,
            chunk_start_offset,
            chunk_length,
            message_index_offsets,
            message_index_length: self.out.position - index_start,
            compressed_size,
            uncompressed_size,
        });
        self.chunk.records.clear();
        // Keep the per-channel vectors (and their capacity) for the next chunk; empty ones
        // get no message index.
        self.chunk.indexes.values_mut().for_each(Vec::clear);
        self.chunk.bounds = None;
        Ok(())
    }

    /// Writes a metadata record (after closing the open chunk).
    pub(crate) fn write_metadata(
        &mut self,
        name: &str,
        metadata: &BTreeMap<String, String>,
    ) -> io::Result<()> {
        self.finish_chunk()?;
        let offset = self.out.position;
        let mut body = Vec::new();
        body.string(name);
        body.string_map(metadata);
        self.out.record(op::METADATA, &body)?;
        self.metadata.push(MetadataIndex {
            offset,
            length: self.out.position - offset,
            name: name.into(),
        });
        Ok(())
    }

    /// Writes an attachment record (after closing the open chunk).
    pub(crate) fn attach(
        &mut self,
        log_time: u64,
        create_time: u64,
        name: &str,
        media_type: &str,
        data: &[u8],
    ) -> io::Result<()> {
        self.finish_chunk()?;
        let offset = self.out.position;
        let mut body = Vec::new();
        body.u64(log_time);
        body.u64(create_time);
        body.string(name);
        body.string(media_type);
        body.u64(data.len() as u64);
        // The record's CRC covers its fields from log_time to the end of the data.
        let mut crc = crc32fast::Hasher::new();
        crc.update(&body);
        crc.update(data);
        let length = body.len() + data.len() + 4;
        let mut prefix = [0u8; 9];
        prefix[0] = op::ATTACHMENT;
        prefix[1..].copy_from_slice(&(length as u64).to_le_bytes());
        self.out.write(&prefix)?;
        self.out.write(&body)?;
        self.out.write(data)?;
        self.out.write(&crc.finalize().to_le_bytes())?;
        self.attachments.push(AttachmentIndex {
            offset,
            length: self.out.position - offset,
            log_time,
            create_time,
            data_size: data.len() as u64,
            name: name.into(),
            media_type: media_type.into(),
        });
        Ok(())
    }

    /// Closes the open chunk, writes the data end and the summary, footer and magic, flushes,
    /// and returns the output.
    pub(crate) fn finish(mut self) -> io::Result<W> {
        self.finish_chunk()?;
        let data_crc = self.out.take_crc();
        self.out.record(op::DATA_END, &data_crc.to_le_bytes())?;
        let summary_start = self.out.position;
        self.out.take_crc();
        let mut offsets = Vec::new();
        let mut body = Vec::new();
        let (out, o, b) = (&mut self.out, &mut offsets, &mut body);
        group(out, o, b, op::SCHEMA, &self.schemas, |b, (id, s)| {
            schema_body(b, *id, &s.name, &s.encoding, &s.data)
        })?;
        group(out, o, b, op::CHANNEL, &self.channels, |b, (id, c)| {
            channel_body(b, *id, c)
        })?;
        let (message_start_time, message_end_time) = self.message_bounds.unwrap_or((0, 0));
        group(out, o, b, op::STATISTICS, [()], |b, ()| {
            b.u64(self.message_counts.values().sum());
            b.u16(self.schemas.len() as u16);
            b.u32(self.channels.len() as u32);
            b.u32(self.attachments.len() as u32);
            b.u32(self.metadata.len() as u32);
            b.u32(self.chunk_indexes.len() as u32);
            b.u64(message_start_time);
            b.u64(message_end_time);
            b.int_map(&self.message_counts);
        })?;
        group(out, o, b, op::CHUNK_INDEX, &self.chunk_indexes, |b, c| {
            b.u64(c.message_start_time);
            b.u64(c.message_end_time);
            b.u64(c.chunk_start_offset);
            b.u64(c.chunk_length);
            b.int_map(&c.message_index_offsets);
            b.u64(c.message_index_length);
            b.string("zstd");
            b.u64(c.compressed_size);
            b.u64(c.uncompressed_size);
        })?;
        group(
            out,
            o,
            b,
            op::ATTACHMENT_INDEX,
            &self.attachments,
            |b, a| {
                b.u64(a.offset);
                b.u64(a.length);
                b.u64(a.log_time);
                b.u64(a.create_time);
                b.u64(a.data_size);
                b.string(&a.name);
                b.string(&a.media_type);
            },
        )?;
        group(out, o, b, op::METADATA_INDEX, &self.metadata, |b, m| {
            b.u64(m.offset);
            b.u64(m.length);
            b.string(&m.name);
        })?;
        let summary_offset_start = self.out.position;
        for (opcode, start, length) in offsets {
            body.clear();
            body.push(opcode);
            body.u64(start);
            body.u64(length);
            self.out.record(op::SUMMARY_OFFSET, &body)?;
        }
        // The summary CRC covers the summary and the footer up to the CRC itself.
        let mut footer = [0u8; 9 + 16];
        footer[0] = op::FOOTER;
        footer[1..9].copy_from_slice(&20u64.to_le_bytes());
        footer[9..17].copy_from_slice(&summary_start.to_le_bytes());
        footer[17..25].copy_from_slice(&summary_offset_start.to_le_bytes());
        self.out.write(&footer)?;
        let summary_crc = self.out.take_crc();
        self.out.write(&summary_crc.to_le_bytes())?;
        self.out.write(MAGIC)?;
        self.out.inner.flush()?;
        Ok(self.out.inner)
    }
}

/// Writes one record per item (`fill` writes its body) and notes the group's place for the
/// summary offsets; an empty group is left out, as `mcap::Writer` leaves it out.
fn group<W: Write, T>(
    out: &mut Counted<W>,
    offsets: &mut Vec<(u8, u64, u64)>,
    body: &mut Vec<u8>,
    opcode: u8,
    items: impl IntoIterator<Item = T>,
    fill: impl Fn(&mut Vec<u8>, T),
) -> io::Result<()> {
    let start = out.position;
    for item in items {
        body.clear();
        fill(body, item);
        out.record(opcode, body)?;
    }
    if out.position > start {
        offsets.push((opcode, start, out.position - start));
    }
    Ok(())
}

/// Why [`McapEncoder::write_message`] failed.
pub(crate) enum MessageError<E> {
    /// Writing the previous chunk failed.
    Io(io::Error),
    /// The payload's encoder failed.
    Encode(E),
}

fn schema_body(body: &mut Vec<u8>, id: u16, name: &str, encoding: &str, data: &[u8]) {
    body.u16(id);
    body.string(name);
    body.string(encoding);
    body.u32(data.len() as u32);
    body.extend_from_slice(data);
}

fn channel_body(body: &mut Vec<u8>, id: u16, c: &ChannelRecord) {
    body.u16(id);
    body.u16(c.schema_id);
    body.string(&c.topic);
    body.string(&c.message_encoding);
    body.string_map(&c.metadata);
}

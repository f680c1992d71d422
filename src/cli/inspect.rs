//! `geomimic inspect FILE... [--json]`: channels, schemas, message counts, time ranges,
//! metadata, attachments, and any damage (exit status 1 when a file is damaged).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

use geomimic::store::scan;
use serde::Serialize;

/// Arguments of `geomimic inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// MCAP files.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Print JSON (an array, one object per file).
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct SchemaReport {
    id: u16,
    name: String,
    encoding: String,
    data_len: usize,
}

#[derive(Serialize, Default)]
struct ChannelReport {
    id: u16,
    topic: String,
    message_encoding: String,
    schema_id: u16,
    schema_name: Option<String>,
    metadata: BTreeMap<String, String>,
    message_count: u64,
    first_log_time: Option<u64>,
    last_log_time: Option<u64>,
}

#[derive(Serialize)]
struct AttachmentReport {
    name: String,
    media_type: String,
    size: usize,
}

#[derive(Serialize)]
struct MetadataReport {
    name: String,
    metadata: BTreeMap<String, String>,
}

#[derive(Serialize)]
struct StatisticsReport {
    message_count: u64,
    chunk_count: u32,
    message_start_time: u64,
    message_end_time: u64,
}

#[derive(Serialize)]
struct FileReport {
    path: String,
    file_size: u64,
    complete: bool,
    profile: Option<String>,
    library: Option<String>,
    has_summary: bool,
    statistics: Option<StatisticsReport>,
    chunks: BTreeMap<String, usize>,
    chunk_indexes: usize,
    message_count: u64,
    time_range: Option<[u64; 2]>,
    schemas: Vec<SchemaReport>,
    channels: Vec<ChannelReport>,
    metadata: Vec<MetadataReport>,
    attachments: Vec<AttachmentReport>,
    warnings: Vec<String>,
}

fn inspect(path: &std::path::Path) -> geomimic::Result<FileReport> {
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

fn seconds(ns: u64) -> String {
    format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// Runs `geomimic inspect`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let reports = args
        .files
        .iter()
        .map(|p| inspect(p))
        .collect::<geomimic::Result<Vec<_>>>()?;
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, &reports)?;
        writeln!(out)?;
    } else {
        for r in &reports {
            writeln!(out, "{}  ({} bytes)", r.path, r.file_size)?;
            if let (Some(p), Some(l)) = (&r.profile, &r.library) {
                writeln!(out, "  profile {p:?}, library {l:?}")?;
            }
            let chunks: Vec<String> = r
                .chunks
                .iter()
                .map(|(c, n)| format!("{n} {}", if c.is_empty() { "uncompressed" } else { c }))
                .collect();
            writeln!(
                out,
                "  {} messages, chunks: {}, summary: {}, chunk indexes: {}",
                r.message_count,
                if chunks.is_empty() {
                    "none".into()
                } else {
                    chunks.join(", ")
                },
                if r.has_summary { "yes" } else { "no" },
                r.chunk_indexes
            )?;
            if let Some([a, b]) = r.time_range {
                writeln!(out, "  time {} .. {} s", seconds(a), seconds(b))?;
            }
            for c in &r.channels {
                writeln!(
                    out,
                    "  channel {:>3} {:<28} {:>7} msgs  {} / {}",
                    c.id,
                    c.topic,
                    c.message_count,
                    c.message_encoding,
                    c.schema_name.as_deref().unwrap_or("-")
                )?;
            }
            for m in &r.metadata {
                writeln!(out, "  metadata {}", m.name)?;
                for (k, v) in &m.metadata {
                    writeln!(out, "    {k}: {v}")?;
                }
            }
            for a in &r.attachments {
                writeln!(
                    out,
                    "  attachment {} ({}, {} bytes)",
                    a.name, a.media_type, a.size
                )?;
            }
            for w in &r.warnings {
                writeln!(out, "  damaged: {w}")?;
            }
        }
    }
    let damaged: Vec<&str> = reports
        .iter()
        .filter(|r| !r.warnings.is_empty())
        .map(|r| r.path.as_str())
        .collect();
    if !damaged.is_empty() {
        anyhow::bail!("damaged: {}", damaged.join(", "));
    }
    Ok(())
}

//! `geomimic inspect FILE... [--json]`: channels, schemas, message counts, time ranges,
//! metadata, attachments, and any damage (exit status 1 when a file is damaged).

use std::io::Write;
use std::path::PathBuf;

use geomimic::store::inspect::inspect;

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

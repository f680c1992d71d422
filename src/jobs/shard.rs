//! The shards of a replay sweep (`geomimic replay --shard I/N`) and their merge
//! (`geomimic merge`): each shard writes its manifest, `shard.json`, with what it ran and its
//! trials' rows as typed data; the merge checks that the shards belong to one sweep and are
//! complete, and writes the tables and runs of the unsharded sweep, byte for byte.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::replay::sweep::{Controller, Record, Shard, TrialRow};
use crate::skill::Strategy;
use crate::store::write_file_atomic;

/// The file name of a shard's manifest.
pub const SHARD_MANIFEST: &str = "shard.json";

/// `shard.json`: what a shard ran and its trials, so that `geomimic merge` can check that its
/// shards belong together and are complete, and join them without reading their tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardManifest {
    /// The analysis.
    pub analysis: String,
    /// Which part of the sweep.
    pub shard: Shard,
    /// The strategies in column order.
    pub strategies: Vec<Strategy>,
    /// Trials per strategy (of the whole sweep).
    pub trials: usize,
    /// The sweep's seed.
    pub seed: u64,
    /// The controller.
    pub controller: Controller,
    /// The `--perturb` specifications.
    pub perturb: Vec<String>,
    /// The `--record` policy.
    pub record: Record,
    /// The trial settings used, as JSON.
    pub settings: serde_json::Value,
    /// The analysis as given to `replay` (an analysis file or `analysis.json`): `merge` reads
    /// it again to draw the figures.
    pub input: PathBuf,
    /// The shard's trials, in the order of its `tables/trials.csv`.
    pub rows: Vec<TrialRow>,
}

impl ShardManifest {
    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let mut v = serde_json::to_vec_pretty(self).map_err(|source| Error::Json { source })?;
        v.push(b'\n');
        Ok(v)
    }

    /// Reads the manifest of the shard at `dir`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(SHARD_MANIFEST);
        let bytes = std::fs::read(&path).map_err(|e| Error::NotAShard {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        serde_json::from_slice(&bytes).map_err(|e| Error::NotAShard {
            path,
            reason: format!("malformed: {e}"),
        })
    }

    /// Whether `other` is a shard of the same sweep (everything but the part and its rows
    /// agree).
    fn same_sweep(&self, other: &Self) -> bool {
        let strip = |m: &Self| Self {
            shard: Shard { index: 0, count: 1 },
            rows: Vec::new(),
            ..m.clone()
        };
        strip(self) == strip(other)
    }
}

/// What `merge` wrote.
#[derive(Debug, Clone)]
pub struct MergeOutcome {
    /// The analysis.
    pub analysis: String,
    /// The number of shards joined.
    pub shards: usize,
    /// The number of trials.
    pub trials: usize,
    /// The tables and figures written (the runs aside).
    pub files: Vec<PathBuf>,
}

/// Joins the shards at `shards` into the bundle folder `out`: the tables, the runs and the
/// replay figures of the unsharded sweep. Existing results in `out` are refused without
/// `force`, and replaced as a whole with it.
pub fn merge(shards: &[PathBuf], out: &Path, force: bool) -> Result<MergeOutcome> {
    let manifests: Vec<ShardManifest> = shards
        .iter()
        .map(|d| ShardManifest::read(d))
        .collect::<Result<_>>()?;
    let (Some(first), Some(first_dir)) = (manifests.first(), shards.first()) else {
        return Err(Error::Empty { what: "shards" });
    };
    check_one_sweep(&manifests, shards, first_dir)?;
    let rows = joined_rows(&manifests, shards)?;
    super::refuse_existing(
        [
            out.join("tables/trials.csv").as_path(),
            out.join("runs").as_path(),
            out.join("figures/replay.svg").as_path(),
        ],
        force,
    )?;
    // With --force the result is replaced as a whole (no runs of an earlier sweep stay).
    if force {
        super::remove(&out.join("runs"))?;
    }
    for dir in shards {
        copy_runs(dir, out, force)?;
    }
    let mut files = super::write_tables(out, &first.strategies, &rows, force)?;
    let counts = super::counts(&first.strategies, &rows);
    let (skill, takes) =
        super::load_skill_and_takes(&first.input).map_err(|source| Error::InAnalysis {
            name: first.analysis.clone(),
            file: Some(first.input.clone()),
            source: Box::new(source),
        })?;
    files.extend(super::report::replay_figures(
        out,
        &skill,
        &takes,
        &first.strategies,
        &counts,
        &crate::replay::runs::read_runs(out)?,
    )?);
    Ok(MergeOutcome {
        analysis: first.analysis.clone(),
        shards: shards.len(),
        trials: rows.len(),
        files,
    })
}

/// The shards are of one sweep and split it into one number of parts, each given once.
fn check_one_sweep(manifests: &[ShardManifest], shards: &[PathBuf], first: &Path) -> Result<()> {
    let Some(m0) = manifests.first() else {
        return Ok(());
    };
    let count = m0.shard.count;
    for (m, dir) in manifests.iter().zip(shards) {
        if !m.same_sweep(m0) {
            return Err(Error::ShardMismatch {
                shard: dir.clone(),
                reason: format!(
                    "a shard of another sweep than {} (analysis, strategies, trials, seed, \
                     controller, pushes or recording differ)",
                    first.display()
                ),
            });
        }
        if m.shard.count != count {
            return Err(Error::ShardMismatch {
                shard: dir.clone(),
                reason: format!(
                    "shard {} does not split the sweep into {count} parts like {}",
                    m.shard,
                    first.display()
                ),
            });
        }
    }
    for i in 0..count {
        let n = manifests.iter().filter(|m| m.shard.index == i).count();
        if n != 1 {
            return Err(Error::ShardMismatch {
                shard: first.to_path_buf(),
                reason: format!(
                    "shard {i}/{count} is given {n} times (each of 0..{count} exactly once)"
                ),
            });
        }
    }
    Ok(())
}

/// Every shard's rows, each checked against its shard, sorted by strategy (column order) and
/// trial; every strategy has each of its trials exactly once.
fn joined_rows(manifests: &[ShardManifest], shards: &[PathBuf]) -> Result<Vec<TrialRow>> {
    let mut all: Vec<(usize, TrialRow)> = Vec::new();
    for (m, dir) in manifests.iter().zip(shards) {
        for r in &m.rows {
            let column = m.strategies.iter().position(|s| *s == r.strategy);
            let Some(column) = column else {
                return Err(Error::ShardMismatch {
                    shard: dir.clone(),
                    reason: format!("a trial of strategy `{}`, not one of its own", r.strategy),
                });
            };
            if r.trial >= m.trials || !m.shard.includes(r.trial) {
                return Err(Error::ShardMismatch {
                    shard: dir.clone(),
                    reason: format!(
                        "trial {} does not belong to shard {} of {} trials",
                        r.trial, m.shard, m.trials
                    ),
                });
            }
            all.push((column, r.clone()));
        }
    }
    all.sort_by_key(|(column, r)| (*column, r.trial));
    let Some(m0) = manifests.first() else {
        return Ok(Vec::new());
    };
    if let Some(w) = all
        .windows(2)
        .find(|w| (w[0].0, w[0].1.trial) == (w[1].0, w[1].1.trial))
    {
        return Err(Error::ShardMismatch {
            shard: shards[0].clone(),
            reason: format!(
                "trial {} of `{}` appears twice",
                w[0].1.trial, w[0].1.strategy
            ),
        });
    }
    for (column, s) in m0.strategies.iter().enumerate() {
        let got = all.iter().filter(|(c, _)| *c == column).count();
        if got != m0.trials {
            return Err(Error::ShardMismatch {
                shard: shards[0].clone(),
                reason: format!(
                    "strategy `{s}`: {got} trials in the shards, {} expected",
                    m0.trials
                ),
            });
        }
    }
    Ok(all.into_iter().map(|(_, r)| r).collect())
}

/// Copies every file under `dir/runs` to the same place under `out` (not the temporary files
/// of a writer that was interrupted).
fn copy_runs(dir: &Path, out: &Path, force: bool) -> Result<()> {
    copy_tree(dir, "runs", out, force)
}

/// Copies every file under `dir/sub` to the same place under `out`, but the temporary files of
/// a writer that was interrupted.
pub(crate) fn copy_tree(dir: &Path, sub: &str, out: &Path, force: bool) -> Result<()> {
    for rel in files_under(dir, sub)? {
        let temporary = rel
            .file_name()
            .and_then(|n| crate::store::stale::temporary_pid(&n.to_string_lossy()))
            .is_some();
        if temporary {
            continue;
        }
        let dest = out.join(&rel);
        if let Some(parent) = dest.parent() {
            super::create_dir(parent)?;
        }
        let from = dir.join(&rel);
        let bytes = std::fs::read(&from).map_err(|source| Error::Io { path: from, source })?;
        write_file_atomic(&dest, &bytes, force)?;
    }
    Ok(())
}

/// Every file under `dir/sub`, relative to `dir`, sorted.
fn files_under(dir: &Path, sub: &str) -> Result<Vec<PathBuf>> {
    let runs = dir.join(sub);
    let mut out = Vec::new();
    if !runs.exists() {
        return Ok(out);
    }
    let mut stack = vec![runs];
    while let Some(d) = stack.pop() {
        let io = |source| Error::Io {
            path: d.clone(),
            source,
        };
        for e in std::fs::read_dir(&d).map_err(io)? {
            let p = e.map_err(io)?.path();
            if p.is_dir() {
                stack.push(p);
            } else if let Ok(rel) = p.strip_prefix(dir) {
                out.push(rel.to_path_buf());
            }
        }
    }
    out.sort();
    Ok(out)
}

//! `geomimic merge DIR... --out DIR [--force]`: joins the shards of a replay sweep
//! (`geomimic replay --shard I/N --out DIR_I`) into the tables and runs of the unsharded sweep,
//! byte for byte. The shards must be of one sweep (same analysis, strategies, trials, seed,
//! controller, pushes and recording) and complete (every I in 0..N once).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use geomimic::replay::sweep::{Shard, TRIALS_HEADER, success_counts, success_csv, trials_csv};
use geomimic::store::write_file_atomic;

use super::replay::{SHARD_MANIFEST, ShardManifest};

/// Arguments of `geomimic merge`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The shards' folders (each written by `geomimic replay --shard I/N`).
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// The merged bundle's folder.
    #[arg(long)]
    out: PathBuf,
    /// Overwrite existing tables and runs.
    #[arg(long)]
    force: bool,
}

struct Row {
    strategy: usize,
    trial: usize,
    success: bool,
    line: String,
}

fn manifest(dir: &Path) -> anyhow::Result<ShardManifest> {
    let path = dir.join(SHARD_MANIFEST);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: not a shard of `geomimic replay --shard`",
            path.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{}: malformed", path.display()))
}

/// The shard's rows, checked against its manifest.
fn rows(dir: &Path, m: &ShardManifest, shard: Shard) -> anyhow::Result<Vec<Row>> {
    let path = dir.join("tables/trials.csv");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    anyhow::ensure!(
        lines.next() == Some(TRIALS_HEADER),
        "{}: line 1 is not the header `{TRIALS_HEADER}`",
        path.display()
    );
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let at = || format!("{}: line {}", path.display(), i + 2);
        let cells: Vec<&str> = line.split(',').collect();
        anyhow::ensure!(
            cells.len() == TRIALS_HEADER.split(',').count(),
            "{}: expected {} fields",
            at(),
            TRIALS_HEADER.split(',').count()
        );
        let strategy = m
            .strategies
            .iter()
            .position(|s| s == cells[0])
            .with_context(|| {
                format!(
                    "{}: strategy `{}` is not in {SHARD_MANIFEST}",
                    at(),
                    cells[0]
                )
            })?;
        let trial: usize = cells[1]
            .parse()
            .with_context(|| format!("{}: trial `{}`", at(), cells[1]))?;
        anyhow::ensure!(
            trial < m.trials && shard.includes(trial),
            "{}: trial {trial} does not belong to shard {shard} of {} trials",
            at(),
            m.trials
        );
        let success: bool = cells[3]
            .parse()
            .with_context(|| format!("{}: success `{}`", at(), cells[3]))?;
        out.push(Row {
            strategy,
            trial,
            success,
            line: line.to_string(),
        });
    }
    Ok(out)
}

/// Every file under `dir/runs`, relative to `dir`, sorted.
fn run_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let runs = dir.join("runs");
    let mut out = Vec::new();
    if !runs.exists() {
        return Ok(out);
    }
    let mut stack = vec![runs];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).with_context(|| format!("reading {}", d.display()))? {
            let p = e?.path();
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

/// Runs `geomimic merge`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let manifests: Vec<ShardManifest> = args
        .shards
        .iter()
        .map(|d| manifest(d))
        .collect::<anyhow::Result<_>>()?;
    let first = &manifests[0];
    let mut seen = Vec::new();
    for (m, dir) in manifests.iter().zip(&args.shards) {
        let same = ShardManifest {
            shard: first.shard.clone(),
            ..m.clone()
        };
        anyhow::ensure!(
            &same == first,
            "{}: a shard of another sweep than {} (analysis, strategies, trials, seed, controller, pushes or recording differ)",
            dir.display(),
            args.shards[0].display()
        );
        let shard: Shard = m
            .shard
            .parse()
            .with_context(|| format!("{}: shard", dir.join(SHARD_MANIFEST).display()))?;
        seen.push(shard);
    }
    let count = seen[0].count;
    anyhow::ensure!(
        seen.iter().all(|s| s.count == count),
        "the shards do not split the sweep into one number of parts"
    );
    for i in 0..count {
        let n = seen.iter().filter(|s| s.index == i).count();
        anyhow::ensure!(
            n == 1,
            "shard {i}/{count} is given {n} times (each of 0..{count} exactly once)"
        );
    }
    let mut all = Vec::new();
    for (dir, shard) in args.shards.iter().zip(&seen) {
        all.extend(rows(dir, first, *shard)?);
    }
    all.sort_by_key(|r| (r.strategy, r.trial));
    for s in 0..first.strategies.len() {
        let got = all.iter().filter(|r| r.strategy == s).count();
        anyhow::ensure!(
            got == first.trials,
            "strategy `{}`: {got} trials in the shards, {} expected",
            first.strategies[s],
            first.trials
        );
    }
    if let Some(w) = all
        .windows(2)
        .find(|w| (w[0].strategy, w[0].trial) == (w[1].strategy, w[1].trial))
    {
        anyhow::bail!(
            "trial {} of `{}` appears twice",
            w[0].trial,
            first.strategies[w[0].strategy]
        );
    }
    let tables = args.out.join("tables");
    if !args.force {
        for p in [
            tables.join("trials.csv"),
            args.out.join("runs"),
            args.out.join("figures/replay.svg"),
        ] {
            anyhow::ensure!(
                !p.exists(),
                "{}: already exists (use --force to overwrite)",
                p.display()
            );
        }
    }
    // With --force the result is replaced as a whole (no runs of an earlier sweep stay).
    let runs = args.out.join("runs");
    if args.force && runs.exists() {
        std::fs::remove_dir_all(&runs).with_context(|| format!("removing {}", runs.display()))?;
    }
    for dir in &args.shards {
        for rel in run_files(dir)? {
            let dest = args.out.join(&rel);
            if let Some(parent) = dest.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("creating {}", parent.display()))?;
            }
            let bytes = std::fs::read(dir.join(&rel))
                .with_context(|| format!("reading {}", dir.join(&rel).display()))?;
            write_file_atomic(&dest, &bytes, args.force)?;
        }
    }
    std::fs::create_dir_all(&tables).with_context(|| format!("creating {}", tables.display()))?;
    let order: Vec<&str> = first.strategies.iter().map(String::as_str).collect();
    let outcomes: Vec<(&str, bool)> = all.iter().map(|r| (order[r.strategy], r.success)).collect();
    let lines: Vec<&str> = all.iter().map(|r| r.line.as_str()).collect();
    let counts = success_counts(&order, &outcomes);
    write_file_atomic(
        &tables.join("success.csv"),
        success_csv(&counts).as_bytes(),
        args.force,
    )?;
    write_file_atomic(
        &tables.join("trials.csv"),
        trials_csv(&lines).as_bytes(),
        args.force,
    )?;
    let (skill, takes) = super::load_skill_and_takes(&first.input)
        .with_context(|| format!("the analysis of the shards, {}", first.input.display()))?;
    let figures = super::replay::write_figures(&args.out, &skill, &takes, &order, &counts)?;
    let mut o = std::io::stdout().lock();
    writeln!(
        o,
        "{}: {count} shards, {} trials",
        first.analysis,
        all.len()
    )?;
    writeln!(o, "{}", tables.join("success.csv").display())?;
    writeln!(o, "{}", tables.join("trials.csv").display())?;
    for f in figures {
        writeln!(o, "{}", f.display())?;
    }
    Ok(())
}

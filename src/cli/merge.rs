//! `geomimic merge DIR... --out DIR [--force]`: joins the shards of a replay sweep
//! (`geomimic replay --shard I/N --out DIR_I`) into the tables and runs of the unsharded sweep,
//! byte for byte. The shards must be of one sweep (same analysis, strategies, trials, seed,
//! controller, pushes and recording) and complete (every I in 0..N once). The shards of a
//! parameter sweep (`geomimic sweep FILE --shard I/N --out DIR_I`) are joined the same way
//! into the unsharded sweep's folder.

use std::io::Write as _;
use std::path::PathBuf;

/// Arguments of `geomimic merge`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The shards' folders (each written by `geomimic replay --shard I/N` or
    /// `geomimic sweep --shard I/N`).
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// The merged bundle's folder.
    #[arg(long)]
    out: PathBuf,
    /// Overwrite existing tables and runs.
    #[arg(long)]
    force: bool,
}

/// Runs `geomimic merge`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args
        .shards
        .first()
        .is_some_and(|d| geomimic::jobs::grid::is_sweep_folder(d))
    {
        let m = geomimic::jobs::grid::merge_sweep(&args.shards, &args.out, args.force)?;
        let mut o = std::io::stdout().lock();
        writeln!(
            o,
            "{}: {} shards, {} units",
            m.out.display(),
            args.shards.len(),
            m.units_kept
        )?;
        for f in &m.files {
            writeln!(o, "{}", f.display())?;
        }
        return Ok(());
    }
    let m = geomimic::jobs::shard::merge(&args.shards, &args.out, args.force)?;
    let mut o = std::io::stdout().lock();
    writeln!(
        o,
        "{}: {} shards, {} trials",
        m.analysis, m.shards, m.trials
    )?;
    for f in &m.files {
        writeln!(o, "{}", f.display())?;
    }
    Ok(())
}

//! `geomimic export FILE --topic T --out F.csv|F.parquet [--force]`

use std::path::PathBuf;

/// Arguments of `geomimic export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A recording.
    file: PathBuf,
    /// The topic, e.g. `/demo/ee_pose` or `/robot/joint_states`.
    #[arg(long)]
    topic: String,
    /// The table to write (.csv or .parquet).
    #[arg(long)]
    out: PathBuf,
    /// Overwrite an existing table.
    #[arg(long)]
    force: bool,
}

/// Runs `geomimic export`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let n = geomimic::ingest::export(&args.file, &args.topic, &args.out, args.force)?;
    eprintln!("{}: {n} rows", args.out.display());
    Ok(())
}

//! `geomimic generate [DATASET|--all] [--seed S] --out DIR [--force]`

use std::path::PathBuf;

use geomimic::ingest::{DATASETS, generate};

/// Arguments of `geomimic generate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The dataset: planar-grasp, planar-box-opening, grasp-3d or box-opening-3d.
    dataset: Option<String>,
    /// Every dataset.
    #[arg(long, conflicts_with = "dataset")]
    all: bool,
    /// Generator seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder; each dataset goes to its own subfolder.
    #[arg(long)]
    out: PathBuf,
    /// Overwrite existing recordings.
    #[arg(long)]
    force: bool,
}

/// Runs `geomimic generate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let names: Vec<String> = match (&args.dataset, args.all) {
        (Some(d), false) => vec![d.clone()],
        (None, true) => DATASETS.iter().map(|s| s.to_string()).collect(),
        _ => anyhow::bail!("name a dataset ({}) or pass --all", DATASETS.join(", ")),
    };
    for n in names {
        let g = generate(&n, args.seed, &args.out, args.force)?;
        for f in g.files {
            println!("{}", f.display());
        }
    }
    Ok(())
}

//! `geomimic generate [DATASET|--all] [--seed S] --out DIR [--force]`

use std::path::PathBuf;

use geomimic::ingest::{Dataset, generate};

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
    let datasets: Vec<Dataset> = match (&args.dataset, args.all) {
        (Some(d), false) => vec![d.parse()?],
        (None, true) => Dataset::ALL.to_vec(),
        _ => anyhow::bail!(
            "name a dataset ({}) or pass --all",
            Dataset::ALL.map(Dataset::name).join(", ")
        ),
    };
    for d in datasets {
        let g = generate(d, args.seed, &args.out, args.force)?;
        for f in g.files {
            println!("{}", f.display());
        }
    }
    Ok(())
}

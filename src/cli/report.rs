//! `geomimic report ANALYSIS_DIR... [--rerun]`: rebuilds a bundle's figures, `index.html` and
//! `README.md` (and with `--rerun` its `.rrd`) from what is on disk, without rerunning the
//! analysis or the trials. These files are derived from the rest of the bundle, so they are
//! replaced without `--force`; nothing else is touched.

use std::io::Write as _;
use std::path::PathBuf;

/// Arguments of `geomimic report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Bundle folders (`reports/<name>`).
    #[arg(required = true)]
    bundles: Vec<PathBuf>,
    /// Also rewrite the bundle's Rerun recording `<name>.rrd`.
    #[arg(long)]
    rerun: bool,
}

/// Runs `geomimic report`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut o = std::io::stdout().lock();
    for dir in &args.bundles {
        for f in geomimic::jobs::report::rebuild(dir, args.rerun)? {
            writeln!(o, "{}", f.display())?;
        }
    }
    Ok(())
}

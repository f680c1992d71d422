//! `geomimic sweep SWEEP.toml [--out DIR] [--shard I/N] [--resume] [--force] [--json]
//! [--emit-slurm N]`: every
//! analysis, strategy and trial of a replay, once per cell of a grid of trial settings
//! (`geomimic::jobs::grid`).

use std::io::Write as _;
use std::path::PathBuf;

use geomimic::jobs::grid::{SweepJob, SweepOutcome, sweep};
use geomimic::replay::sweep::Shard;

/// Arguments of `geomimic sweep`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The sweep file (TOML): `analyses`, `strategies`, `trials`, `seed`, `controller`,
    /// optionally `settings`, and `[grid]` with dotted keys into the trial settings, each a
    /// list of values.
    file: PathBuf,
    /// The output folder. Default `reports/sweep-<file stem>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only the trials k with k mod N = I of every cell (for `geomimic merge`). Checked
    /// with the sweep file (exit 1), not as a usage error.
    #[arg(long)]
    shard: Option<String>,
    /// Go on with what an interrupted run of the same file left in the output folder.
    #[arg(long, conflicts_with = "force")]
    resume: bool,
    /// Replace an existing output folder as a whole.
    #[arg(long)]
    force: bool,
    /// Print the outcome as JSON.
    #[arg(long)]
    json: bool,
    /// Write a Slurm job-array script for N shards to standard output (`> sweep.sbatch`) and
    /// run nothing; its comments give the `sbatch` commands, the merge included.
    #[arg(long, value_name = "N", conflicts_with_all = ["shard", "resume", "force", "json"])]
    emit_slurm: Option<usize>,
    #[command(flatten)]
    live: super::LiveArgs,
}

/// Runs `geomimic sweep`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let job = SweepJob {
        file: args.file,
        out: args.out,
        shard: args.shard.as_deref().map(str::parse::<Shard>).transpose()?,
        resume: args.resume,
        force: args.force,
        live: args.live.viewer()?,
    };
    if let Some(tasks) = args.emit_slurm {
        let exe = std::env::current_exe()?;
        let cwd = std::env::current_dir()?;
        let script = geomimic::jobs::grid::slurm_script(&job, tasks, &exe, &cwd)?;
        std::io::stdout().lock().write_all(script.as_bytes())?;
        return Ok(());
    }
    let progress = super::progress::Progress::new("sweep");
    let outcome = sweep(&job, &progress)?;
    progress.finish();
    let mut o = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut o, &outcome)?;
        writeln!(o)?;
    } else {
        o.write_all(table(&outcome).as_bytes())?;
    }
    Ok(())
}

/// The outcome as printed: one line per analysis, cell and strategy, then the files.
fn table(s: &SweepOutcome) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{}: {} units run, {} kept{}",
        s.out.display(),
        s.units_run,
        s.units_kept,
        s.shard.map(|s| format!(", shard {s}")).unwrap_or_default()
    );
    for r in &s.rows {
        let cell: Vec<String> = s
            .keys
            .iter()
            .zip(&r.values)
            .map(|(k, v)| format!("{} = {v}", k.key))
            .collect();
        let _ = writeln!(
            o,
            "{} cell {} ({}) {}: {}/{} [{:.2}, {:.2}]",
            r.analysis,
            r.cell,
            cell.join(", "),
            r.strategy,
            r.successes,
            r.trials,
            r.wilson_low,
            r.wilson_high
        );
    }
    for f in &s.files {
        let _ = writeln!(o, "{}", f.display());
    }
    o
}

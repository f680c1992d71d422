//! A parameter sweep of 20,000 closed-loop trials through the library's `geomimic sweep`
//! (`jobs::grid::sweep`, as the command runs it: units written as they finish, the first trial
//! of every cell recorded, the tables, the figure and the page at the end): two 3-D analyses
//! (the chips can and the bowl, stored analyses of `reports/baselines`), the optimal and the
//! Cartesian strategy, 50 trials each, on a 10 x 10 grid of `tracking.r` and
//! `impedance.null_space_gain`. One run, measured once: it takes minutes, more than criterion's
//! ten samples can afford. Prints the trials per second and the process's peak resident memory
//! (`VmHWM` of `/proc/self/status`) before and after, so that the memory the sweep adds shows.

use std::time::Instant;

use geomimic::jobs::Quiet;
use geomimic::jobs::grid::{SweepJob, sweep};

/// The peak resident memory of this process so far, MB (`None` without `/proc`).
fn peak_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn main() {
    // `cargo bench` passes `--bench`; a filter that does not name this bench skips it.
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    if filter
        .iter()
        .any(|f| !"sweep_20000_trials".contains(f.as_str()))
    {
        return;
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().expect("tempdir");
    let analysis = |o: &str| {
        root.join(format!("reports/baselines/grasp-3d-{o}/analysis.json"))
            .display()
            .to_string()
    };
    let values = |lo: f64, hi: f64| -> String {
        (0..10)
            .map(|i| format!("{:e}", lo * (hi / lo).powf(i as f64 / 9.0)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let file = tmp.path().join("bench.toml");
    std::fs::write(
        &file,
        format!(
            "analyses = [{:?}, {:?}]\nstrategies = [\"optimal\", \"cartesian\"]\ntrials = 50\n\
             seed = 0\n[grid]\n\"tracking.r\" = [{}]\n\"impedance.null_space_gain\" = [{}]\n",
            analysis("chips_can"),
            analysis("bowl"),
            values(1e-3, 1e-1),
            values(0.25, 4.0),
        ),
    )
    .expect("sweep file");
    let trials = 2 * 2 * 50 * 100;
    let before = peak_mb();
    let job = SweepJob {
        file,
        out: Some(tmp.path().join("out")),
        shard: None,
        resume: false,
        force: false,
        live: None,
    };
    let started = Instant::now();
    let outcome = sweep(&job, &Quiet).expect("sweep");
    let seconds = started.elapsed().as_secs_f64();
    let ran: usize = outcome.rows.iter().map(|r| r.trials).sum();
    assert_eq!(ran, trials);
    let mb = |m: Option<f64>| m.map_or_else(|| "unknown".into(), |m| format!("{m:.0} MB"));
    println!(
        "sweep_20000_trials: {ran} trials in {seconds:.1} s, {:.0} trials/s on {} threads; \
         peak resident memory {} (before the sweep {})",
        ran as f64 / seconds,
        rayon::current_num_threads(),
        mb(peak_mb()),
        mb(before),
    );
}

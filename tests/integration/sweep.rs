//! `geomimic sweep` as a user runs it (issue 26): a grid's cells are `replay --settings` runs
//! trial by trial, an interrupted sweep resumes to the same bytes, and bad sweep files are
//! refused before anything runs.

use std::path::{Path, PathBuf};

use crate::common::{fails, geomimic, root, run_ok, tree};

/// The stored planar-grasp analysis (no analysis to run first).
fn planar() -> String {
    root()
        .join("reports/baselines/planar-grasp/analysis.json")
        .display()
        .to_string()
}

/// Writes `text` to `dir/name` and returns its path as a string.
fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p.display().to_string()
}

/// A sweep file over the planar grasp with `trials` trials and the grid `grid` (TOML lines).
fn sweep_file(dir: &Path, name: &str, trials: usize, grid: &str) -> String {
    write(
        dir,
        name,
        &format!(
            "analyses = [{:?}]\nstrategies = [\"optimal\", \"cartesian\"]\ntrials = {trials}\n\
             seed = 3\n[grid]\n{grid}\n",
            planar()
        ),
    )
}

#[test]
fn cells_are_replays_with_their_settings_trial_by_trial() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = sweep_file(
        tmp.path(),
        "grid.toml",
        3,
        "\"tracking.r\" = [0.001, 0.1]\n\"phase.lambda\" = [1e4, 1e8]",
    );
    let out = tmp.path().join("out");
    run_ok(&["sweep", &file, "--out", &out.display().to_string()]);
    let sweep_csv = std::fs::read_to_string(out.join("sweep.csv")).expect("sweep.csv");
    let lines: Vec<&str> = sweep_csv.lines().collect();
    assert_eq!(
        lines[0],
        "analysis,cell,tracking.r,phase.lambda,strategy,successes,trials,rate,wilson_low,\
         wilson_high,failed_1,failed_2,failed_3,failed_4"
    );
    assert_eq!(lines.len(), 1 + 4 * 2, "{sweep_csv}");
    // The cells in the file's order, the first key slowest; each a replay with a settings
    // file written by hand.
    let cells = [
        ("0.001", "1e4"),
        ("0.001", "1e8"),
        ("0.1", "1e4"),
        ("0.1", "1e8"),
    ];
    for (c, (r, lambda)) in cells.iter().enumerate() {
        let settings = write(
            tmp.path(),
            &format!("cell-{c}.toml"),
            &format!("[tracking]\nr = {r}\n[phase]\nlambda = {lambda}\n"),
        );
        let bundle = tmp.path().join(format!("replay-{c}"));
        run_ok(&[
            "replay",
            &planar(),
            "--strategies",
            "optimal,cartesian",
            "--trials",
            "3",
            "--seed",
            "3",
            "--record",
            "first:1",
            "--settings",
            &settings,
            "--out",
            &bundle.display().to_string(),
        ]);
        // The cell's folder holds the replay's trials table and runs, byte for byte.
        let cell = out.join(format!("cells/planar-grasp/cell-{c}"));
        let replayed = std::fs::read_to_string(bundle.join("tables/trials.csv")).expect("trials");
        let trials = std::fs::read_to_string(cell.join("trials.csv")).expect("cell");
        assert_eq!(trials, replayed, "cell {c}");
        let runs = |d: &Path| tree(&d.join("runs"));
        assert_eq!(runs(&cell), runs(&bundle), "cell {c}'s runs");
        // The sweep's counts are the replay's, with the cell's values in their columns.
        let success = std::fs::read_to_string(bundle.join("tables/success.csv")).expect("s");
        for (k, strategy) in ["optimal", "cartesian"].iter().enumerate() {
            let row: Vec<&str> = lines[1 + 2 * c + k].split(',').collect();
            assert_eq!(row[0..2], ["planar-grasp", &c.to_string()]);
            assert_eq!(row[2].parse::<f64>().ok(), r.parse::<f64>().ok());
            assert_eq!(row[3].parse::<f64>().ok(), lambda.parse::<f64>().ok());
            assert_eq!(row[4], *strategy);
            let wins = replayed
                .lines()
                .filter(|l| l.starts_with(&format!("{strategy},")) && l.contains(",true,"))
                .count();
            assert_eq!(row[5], wins.to_string(), "{strategy} in cell {c}");
            assert_eq!(row[6], "3");
            assert!(
                success.contains(&format!("{strategy},{wins},3")),
                "{success}"
            );
        }
        // The first trial of each strategy is recorded.
        for strategy in ["optimal", "cartesian"] {
            let run = cell.join(format!("runs/{strategy}/trial-0.mcap"));
            assert!(run.is_file(), "{}", run.display());
        }
    }
}

/// The sweep's folder as (path, bytes).
fn folder(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    tree(dir)
}

#[test]
fn a_killed_sweep_resumes_to_the_bytes_of_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = sweep_file(
        tmp.path(),
        "grid.toml",
        8,
        "\"tracking.r\" = [0.001, 0.01, 0.1]\n\"impedance.null_space_gain\" = [0.5, 2.0]",
    );
    let whole = tmp.path().join("whole");
    run_ok(&["sweep", &file, "--out", &whole.display().to_string()]);

    let cut = tmp.path().join("cut");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_geomimic"))
        .args(["sweep", &file, "--out", &cut.display().to_string()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    let first = cut.join("progress/planar-grasp/cell-0.json");
    let started = std::time::Instant::now();
    while !first.exists() && started.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().expect("kill -9");
    child.wait().expect("wait");
    assert!(first.exists(), "the first unit was written before the kill");
    assert!(!cut.join("sweep.csv").exists(), "killed before the end");

    // Without --resume the folder is refused, and left as it is.
    let before = folder(&cut);
    fails(
        &["sweep", &file, "--out", &cut.display().to_string()],
        &["cut", "already exists"],
    );
    assert_eq!(folder(&cut), before);

    let o = run_ok(&[
        "sweep",
        &file,
        "--out",
        &cut.display().to_string(),
        "--resume",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&o).expect("json");
    let kept = v["units_kept"].as_u64().expect("kept");
    let ran = v["units_run"].as_u64().expect("run");
    assert!(kept >= 1 && ran >= 1, "kept {kept}, ran {ran}");
    assert_eq!(kept + ran, 6);
    // Stale temporary files of the killed process are not part of the result.
    let visible = |d: &Path| -> Vec<(PathBuf, Vec<u8>)> {
        folder(d)
            .into_iter()
            .filter(|(p, _)| {
                !p.file_name()
                    .is_some_and(|n| n.to_string_lossy().ends_with(".tmp"))
            })
            .collect()
    };
    assert_eq!(visible(&cut), visible(&whole));

    // A resumed folder of another sweep file is refused.
    let other = sweep_file(tmp.path(), "other.toml", 2, "\"tracking.r\" = [0.5]");
    fails(
        &[
            "sweep",
            &other,
            "--out",
            &cut.display().to_string(),
            "--resume",
        ],
        &["holds the work of", "grid.toml", "sha256"],
    );
    assert_eq!(visible(&cut), visible(&whole));
}

#[test]
fn bad_sweeps_are_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("out");
    let o = out.display().to_string();
    let cases: [(&str, &[&str]); 7] = [
        (
            "\"tracking.nope\" = [1.0]",
            &[
                "tracking.nope",
                "not a trial setting",
                "`[tracking]` has no `nope`",
            ],
        ),
        ("\"nothing\" = [1.0]", &["nothing", "not a trial setting"]),
        ("\"tracking\" = [1.0]", &["`tracking` is a section"]),
        (
            "\"tracking.r\" = [\"big\"]",
            &["tracking.r", "value \"big\""],
        ),
        ("\"tracking.r\" = []", &["tracking.r", "0 cells"]),
        ("\"tracking.r\" = 0.1", &["tracking.r", "must be a list"]),
        ("\"tracking.r\" = [-1.0]", &["tracking.r", "value -1.0"]),
    ];
    for (i, (grid, needles)) in cases.iter().enumerate() {
        let file = sweep_file(tmp.path(), &format!("bad-{i}.toml"), 2, grid);
        fails(&["sweep", &file, "--out", &o], needles);
        assert!(!out.exists(), "{grid}: nothing is written");
    }
    let empty = sweep_file(tmp.path(), "empty.toml", 2, "");
    fails(&["sweep", &empty, "--out", &o], &["grid", "no keys"]);
    let missing = write(
        tmp.path(),
        "missing.toml",
        "analyses = [\"no-such.toml\"]\n[grid]\n\"tracking.r\" = [0.1]\n",
    );
    fails(
        &["sweep", &missing, "--out", &o],
        &["no-such.toml", "not found"],
    );
    let unknown = write(
        tmp.path(),
        "unknown.toml",
        &format!(
            "analyses = [{:?}]\ntrails = 3\n[grid]\n\"tracking.r\" = [0.1]\n",
            planar()
        ),
    );
    fails(
        &["sweep", &unknown, "--out", &o],
        &["unknown.toml", "trails"],
    );
    let good = sweep_file(tmp.path(), "good.toml", 2, "\"tracking.r\" = [0.1]");
    fails(
        &["sweep", &good, "--out", &o, "--shard", "2/2"],
        &["shard", "2/2"],
    );
    assert!(!out.exists());
    // An existing folder is refused without --force and replaced as a whole with it.
    std::fs::create_dir(&out).expect("mkdir");
    std::fs::write(out.join("keep.txt"), "mine").expect("write");
    fails(
        &["sweep", &good, "--out", &o],
        &["already exists", "--force"],
    );
    assert_eq!(std::fs::read(out.join("keep.txt")).expect("kept"), b"mine");
    let done = geomimic(&["sweep", &good, "--out", &o, "--force"]);
    assert!(done.status.success());
    assert!(!out.join("keep.txt").exists() && out.join("sweep.csv").is_file());
}

#[test]
fn shards_merge_to_the_bytes_of_the_unsharded_sweep() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = sweep_file(
        tmp.path(),
        "grid.toml",
        5,
        "\"tracking.r\" = [0.001, 0.1]\n\"phase.lambda\" = [1e4, 1e8]",
    );
    let whole = tmp.path().join("whole");
    run_ok(&["sweep", &file, "--out", &whole.display().to_string()]);
    let shard = |i: usize, n: usize| {
        let dir = tmp.path().join(format!("shard-{i}-of-{n}"));
        let d = dir.display().to_string();
        run_ok(&["sweep", &file, "--shard", &format!("{i}/{n}"), "--out", &d]);
        assert!(
            !dir.join("sweep.csv").exists(),
            "a shard has no table of its own"
        );
        d
    };
    let shards: Vec<String> = (0..3).map(|i| shard(i, 3)).collect();
    let merged = tmp.path().join("merged");
    let m = merged.display().to_string();
    // In any order.
    run_ok(&["merge", &shards[2], &shards[0], &shards[1], "--out", &m]);
    assert_eq!(folder(&merged), folder(&whole));

    let again = tmp.path().join("again").display().to_string();
    fails(
        &["merge", &shards[0], &shards[1], "--out", &again],
        &["shard 2/3 is missing"],
    );
    fails(
        &["merge", &shards[0], &shards[0], &shards[1], "--out", &again],
        &["given twice"],
    );
    let other_split = shard(1, 2);
    fails(
        &[
            "merge",
            &shards[0],
            &other_split,
            &shards[2],
            "--out",
            &again,
        ],
        &["split into 2 parts"],
    );
    let other_file = sweep_file(tmp.path(), "other.toml", 5, "\"tracking.r\" = [0.5]");
    let foreign = tmp.path().join("foreign").display().to_string();
    run_ok(&["sweep", &other_file, "--shard", "1/3", "--out", &foreign]);
    fails(
        &["merge", &shards[0], &foreign, &shards[2], "--out", &again],
        &["of another sweep", "other.toml"],
    );
    // An unfinished shard: a unit gone.
    let unfinished = tmp.path().join("unfinished");
    let u = unfinished.display().to_string();
    run_ok(&["sweep", &file, "--shard", "1/3", "--out", &u]);
    std::fs::remove_file(unfinished.join("progress/planar-grasp/cell-3.shard-1-of-3.json"))
        .expect("remove");
    fails(
        &["merge", &shards[0], &u, &shards[2], "--out", &again],
        &["not finished", "--resume"],
    );
    assert!(
        !Path::new(&again).exists(),
        "nothing written by a refused merge"
    );
    // An existing result is refused without --force and replaced with it.
    fails(
        &["merge", &shards[0], &shards[1], &shards[2], "--out", &m],
        &["already exists"],
    );
    run_ok(&[
        "merge", &shards[0], &shards[1], &shards[2], "--out", &m, "--force",
    ]);
    assert_eq!(folder(&merged), folder(&whole));
}

#[test]
fn emit_slurm_writes_a_job_array_of_shards_and_its_merge() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = sweep_file(tmp.path(), "grid.toml", 4, "\"tracking.r\" = [0.001, 0.1]");
    let out = tmp.path().join("res").display().to_string();
    let script = run_ok(&["sweep", &file, "--emit-slurm", "3", "--out", &out]);
    assert!(script.starts_with("#!/bin/bash\n"), "{script}");
    // Every #SBATCH line before the first command (sbatch stops reading them there).
    let first_command = script
        .lines()
        .position(|l| !l.starts_with('#') && !l.trim().is_empty())
        .expect("a command");
    let directives: Vec<&str> = script
        .lines()
        .enumerate()
        .filter(|(_, l)| l.starts_with("#SBATCH"))
        .map(|(i, l)| {
            assert!(i < first_command, "{l} after the first command");
            l
        })
        .collect();
    assert!(
        directives.contains(&"#SBATCH --array=0-2"),
        "{directives:?}"
    );
    assert!(
        script.contains(&format!("sweep {file} --shard \"$SLURM_ARRAY_TASK_ID/3\"")),
        "{script}"
    );
    assert!(script.contains(&format!(
        "--out {out}-shards/\"$SLURM_ARRAY_TASK_ID\" --resume"
    )));
    let merge = script
        .lines()
        .find(|l| l.contains("--dependency=afterok:$jid"))
        .expect("the merge job");
    for i in 0..3 {
        assert!(merge.contains(&format!("{out}-shards/{i}")), "{merge}");
    }
    assert!(merge.contains(&format!("--out {out}'")), "{merge}");
    assert!(!Path::new(&out).exists(), "nothing runs");
    fails(
        &["sweep", &file, "--emit-slurm", "0"],
        &["emit-slurm", "at least 1"],
    );
    let bad = sweep_file(tmp.path(), "bad.toml", 4, "\"tracking.nope\" = [1.0]");
    fails(&["sweep", &bad, "--emit-slurm", "3"], &["tracking.nope"]);
}

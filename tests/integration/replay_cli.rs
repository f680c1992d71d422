//! `geomimic replay` and `geomimic merge` as a user runs them: tables, recorded runs that other
//! commands read back, the same bytes again and across thread counts and shards, and one test
//! per bad input.

use geomimic::Error;
use geomimic::error::SettingsError;
use std::path::Path;

use crate::common::{fails, geomimic, root, run_ok, tree};

fn planar() -> String {
    root()
        .join("analyses/planar-grasp.toml")
        .display()
        .to_string()
}

#[test]
fn replay_writes_tables_and_runs_that_other_commands_read() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("bundle");
    let o = out.display().to_string();
    let text = run_ok(&[
        "replay",
        &planar(),
        "--trials",
        "3",
        "--strategies",
        "optimal,cartesian",
        "--record",
        "first:2",
        "--out",
        &o,
    ]);
    // The Table 4 printout: strategies as columns, successes/trials below.
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].starts_with("planar-grasp: 3 trials per strategy"),
        "{text}"
    );
    let header: Vec<&str> = lines[1].split_whitespace().collect();
    assert_eq!(header, ["optimal", "cartesian"]);
    let cells: Vec<&str> = lines[2].split_whitespace().collect();
    assert!(cells.iter().all(|c| c.ends_with("/3")), "{text}");

    let trials = std::fs::read_to_string(out.join("tables/trials.csv")).expect("trials.csv");
    let rows: Vec<Vec<&str>> = trials
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(
        trials.lines().next(),
        Some(
            "strategy,trial,seed,success,failed_criterion,position_error_m,orientation_error_deg,min_signed_distance_m,duration_s,start_redraws,placement_redraws,run"
        )
    );
    assert_eq!(rows.len(), 6);
    // Both strategies face the same three placements (same seeds).
    for k in 0..3 {
        assert_eq!(rows[k][0], "optimal");
        assert_eq!(rows[k + 3][0], "cartesian");
        assert_eq!(rows[k][1], k.to_string());
        assert_eq!(rows[k][2], rows[k + 3][2]);
    }
    // success.csv counts what trials.csv lists.
    let success = std::fs::read_to_string(out.join("tables/success.csv")).expect("success.csv");
    let mut expected = String::from("strategy,successes,trials\n");
    for s in ["optimal", "cartesian"] {
        let n = rows.iter().filter(|r| r[0] == s && r[3] == "true").count();
        expected.push_str(&format!("{s},{n},3\n"));
        // A failed trial names its criterion, a success none.
        for r in rows.iter().filter(|r| r[0] == s) {
            assert_eq!(r[3] == "true", r[4].is_empty(), "{r:?}");
        }
    }
    assert_eq!(success, expected);
    assert_eq!(
        format!(
            "{}/3",
            rows.iter()
                .filter(|r| r[0] == "optimal" && r[3] == "true")
                .count()
        ),
        cells[0]
    );

    // The first two trials of each strategy are recorded, the third is not.
    assert_eq!(rows[0][11], "runs/optimal/trial-0.mcap");
    assert_eq!(rows[2][11], "");
    assert!(!out.join("runs/optimal/trial-2.mcap").exists());
    let run = out.join(rows[1][11]);
    let take = geomimic::store::read_take(&run).expect("run");
    assert!(take.warnings.is_empty(), "{:?}", take.warnings);
    let meta = take.meta.as_ref().expect("meta");
    assert_eq!(meta.kind, geomimic::store::RecordingKind::RobotRun);
    assert_eq!(meta.dimension, geomimic::coords::Dimension::Planar);
    // /robot/ee_pose is the planar arm's FK of /robot/joint_states, sample by sample.
    let robot = geomimic::robot::Robot::planar_arm().expect("arm");
    let chain = robot.chain(robot.default_frame()).expect("chain");
    let ee = &take.poses["/robot/ee_pose"];
    assert_eq!(ee.len(), take.joint_states.len());
    assert!(ee.len() > 100);
    for ((t, js), p) in take.joint_states.iter().zip(ee) {
        assert_eq!(*t, p.time);
        let fk = geomimic::control::frame_pose(&chain, &js.position);
        assert!((fk.position - p.pose.position).norm() < 1e-9);
        assert!(fk.orientation.angle_to(&p.pose.orientation) < 1e-9);
    }
    // Logged at 100 Hz.
    assert_eq!(take.joint_states[1].0 - take.joint_states[0].0, 10_000_000);
    // The trial's metadata agrees with its row.
    let scan = geomimic::store::scan(&run, |_| Ok(())).expect("scan");
    let trial = scan
        .metadata
        .iter()
        .find(|(name, _)| name == "geomimic.trial")
        .map(|(_, m)| m.clone())
        .expect("geomimic.trial");
    assert_eq!(trial["strategy"], "optimal");
    assert_eq!(trial["trial"], "1");
    assert_eq!(trial["seed"], rows[1][2]);
    assert_eq!(trial["success"], rows[1][3]);
    assert_eq!(trial["failed_criterion"], rows[1][4]);
    assert_eq!(trial["position_error_m"], rows[1][5]);
    let placed: Vec<f64> = serde_json::from_str(&trial["world_T_object"]).expect("pose");
    assert_eq!(placed.len(), 7);
    // inspect and export read it.
    let r = run.display().to_string();
    let text = run_ok(&["inspect", &r]);
    for topic in [
        "/robot/joint_states",
        "/robot/ee_pose",
        "/tf",
        "/replay/command",
        "/replay/state",
    ] {
        assert!(text.contains(topic), "{topic}: {text}");
    }
    // The figures, drawn from the recorded runs.
    for f in ["replay", "timelines", "success"] {
        for ext in ["svg", "png"] {
            let p = out.join(format!("figures/{f}.{ext}"));
            assert!(
                std::fs::metadata(&p).is_ok_and(|m| m.len() > 1000),
                "{}",
                p.display()
            );
        }
    }
    assert!(!out.join("figures/perturbation.svg").exists());
    let csv = tmp.path().join("joints.csv");
    run_ok(&[
        "export",
        &r,
        "--topic",
        "/robot/joint_states",
        "--out",
        &csv.display().to_string(),
    ]);
    let table = std::fs::read_to_string(&csv).expect("csv");
    assert_eq!(table.lines().count(), take.joint_states.len() + 1);
}

#[test]
fn the_same_seed_gives_the_same_bytes_with_any_thread_count_and_shards_merge_to_them() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let args = |out: &Path| -> Vec<String> {
        [
            "replay",
            &planar(),
            "--trials",
            "5",
            "--seed",
            "7",
            "--record",
            "first:3",
            "--out",
            &out.display().to_string(),
        ]
        .map(String::from)
        .to_vec()
    };
    let whole = tmp.path().join("whole");
    run_ok(&args(&whole).iter().map(String::as_str).collect::<Vec<_>>());
    // One thread instead of the machine's.
    let single = tmp.path().join("single");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_geomimic"))
        .args(args(&single))
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let reference = tree(&whole);
    assert!(reference.len() > 5);
    assert_eq!(tree(&single), reference);
    // Three shards, merged.
    let mut dirs = Vec::new();
    for i in 0..3 {
        let d = tmp.path().join(format!("shard-{i}"));
        let mut a = args(&d);
        a.extend(["--shard".into(), format!("{i}/3")]);
        run_ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(d.join("shard.json").exists());
        dirs.push(d.display().to_string());
    }
    let merged = tmp.path().join("merged");
    let m = merged.display().to_string();
    let mut a = vec!["merge"];
    a.extend(dirs.iter().map(String::as_str));
    a.extend(["--out", &m]);
    run_ok(&a);
    assert_eq!(tree(&merged), reference);
    // Two of three shards are not the sweep.
    fails(
        &[
            "merge",
            &dirs[0],
            &dirs[2],
            "--out",
            &tmp.path().join("m2").display().to_string(),
        ],
        &["shard 1/3 is given 0 times"],
    );
    // Merging again over the result needs --force.
    fails(&a, &["already exists", "--force"]);
}

#[test]
fn bad_replay_input_is_refused_with_a_message() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("out").display().to_string();
    let p = planar();
    fails(
        &["replay", &p, "--strategies", "optimal,bogus", "--out", &out],
        &["bogus", "known: all, optimal, cartesian, polar"],
    );
    fails(
        &["replay", &p, "--trials", "0", "--out", &out],
        &["--trials", "must be at least 1"],
    );
    let o = geomimic(&["replay", &p, "--shard", "3/2", "--out", &out]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("0 <= I < N"));
    fails(
        &[
            "replay",
            &p,
            "--perturb",
            "t=1,duration=0.2,force=0,20",
            "--out",
            &out,
        ],
        &["--perturb", "force has 2 values"],
    );
    // A damaged analysis.json names the file and the field.
    let damaged = tmp.path().join("analysis.json");
    std::fs::write(&damaged, "{\"name\": \"x\", \"criterion\": 3}").expect("write");
    fails(
        &["replay", &damaged.display().to_string(), "--out", &out],
        &["analysis.json"],
    );
    // An existing result is not overwritten without --force, and nothing runs.
    run_ok(&[
        "replay", &p, "--trials", "1", "--record", "none", "--out", &out,
    ]);
    let before = std::fs::read(tmp.path().join("out/tables/trials.csv")).expect("trials");
    fails(
        &["replay", &p, "--trials", "2", "--out", &out],
        &["trials.csv", "already exists", "--force"],
    );
    assert_eq!(
        std::fs::read(tmp.path().join("out/tables/trials.csv")).expect("trials"),
        before
    );
    // --force replaces the result as a whole: no run of the earlier sweep stays behind.
    run_ok(&[
        "replay", &p, "--trials", "2", "--record", "first:1", "--out", &out, "--force",
    ]);
    assert!(tmp.path().join("out/runs/optimal/trial-0.mcap").exists());
    run_ok(&[
        "replay", &p, "--trials", "2", "--record", "none", "--out", &out, "--force",
    ]);
    assert!(!tmp.path().join("out/runs").exists());
    assert!(!tmp.path().join("out/figures/replay.svg").exists());
}

#[test]
fn perturbations_parse_with_negative_forces_and_torques() {
    use geomimic::replay::sweep::parse_perturbation;
    let p = parse_perturbation("t=1.2,duration=0.3,force=0,-20,0,frame=object").expect("push");
    assert_eq!((p.start, p.duration), (1.2, 0.3));
    assert_eq!(p.wrench, [0.0, -20.0, 0.0, 0.0, 0.0, 0.0]);
    let p = parse_perturbation("force=1,2,3,-0.1,0.2,-0.3,t=0,duration=1").expect("wrench");
    assert_eq!(p.wrench, [1.0, 2.0, 3.0, -0.1, 0.2, -0.3]);
    for (bad, needle) in [
        ("t=1,duration=0,force=1,0,0", "duration > 0"),
        ("t=1,duration=1,force=1,0,0,frame=world", "only `object`"),
        ("t=1,duration=1", "no force"),
        ("t=x,duration=1,force=1,0,0", "`x` of `t`"),
        ("t=1,span=1,force=1,0,0", "unknown key `span`"),
    ] {
        let e = parse_perturbation(bad).unwrap_err().to_string();
        assert!(e.contains(needle), "{bad}: {e}");
    }
}

#[test]
fn shards_records_and_controllers_parse_and_seeds_differ() {
    use geomimic::replay::sweep::{Controller, Record, Shard, trial_seed};
    let s: Shard = "2/3".parse().expect("shard");
    assert!(s.includes(5) && !s.includes(4));
    for bad in ["3/3", "0/0", "1", "a/2", "-1/2"] {
        assert!(
            matches!(
                bad.parse::<Shard>(),
                Err(Error::Settings(SettingsError::Invalid {
                    field: "shard",
                    ..
                }))
            ),
            "{bad}"
        );
    }
    assert_eq!("first:4".parse::<Record>().expect("r"), Record::First(4));
    for r in [Record::All, Record::First(4), Record::None] {
        assert_eq!(r.to_string().parse::<Record>().expect("round trip"), r);
    }
    assert!(Record::All.includes(1000) && !Record::None.includes(0));
    assert!(matches!(
        "first:x".parse::<Record>(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "record",
            ..
        }))
    ));
    assert!(matches!(
        "some".parse::<Record>(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "record",
            ..
        }))
    ));
    assert_eq!("ilqr".parse::<Controller>().expect("c"), Controller::Ilqr);
    assert!(matches!(
        "pid".parse::<Controller>(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "controller",
            ..
        }))
    ));
    // Unrelated streams for neighbouring trials and seeds.
    let seeds: std::collections::BTreeSet<u64> = (0..4)
        .flat_map(|seed| (0..50).map(move |k| trial_seed(seed, k)))
        .collect();
    assert_eq!(seeds.len(), 200);
}

/// A push is applied exactly during its interval, and each pushed trial is recorded beside its
/// unpushed twin (same seed, same start), both drawn in the perturbation figure.
#[test]
fn a_pushed_trial_is_recorded_beside_its_twin() {
    use geomimic::replay::runs::read_run;
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("push");
    run_ok(&[
        "replay",
        &planar(),
        "--trials",
        "1",
        "--strategies",
        "optimal",
        "--perturb",
        "t=0.5,duration=0.25,force=0,-15,0",
        "--out",
        &out.display().to_string(),
    ]);
    let pushed = read_run(&out.join("runs/optimal/trial-0.mcap")).expect("pushed");
    let twin = read_run(&out.join("runs/optimal/trial-0-unperturbed.mcap")).expect("twin");
    assert!(pushed.perturbed && !twin.perturbed);
    assert!(twin.samples.iter().all(|s| !s.pushed));
    // Pushed at the samples of [0.5, 0.75) s only: 25 of them at 100 Hz.
    let at: Vec<f64> = pushed
        .samples
        .iter()
        .filter(|s| s.pushed)
        .map(|s| s.t)
        .collect();
    assert_eq!(at.len(), 25, "{at:?}");
    assert!((at[0] - 0.5).abs() < 1e-9 && (at[24] - 0.74).abs() < 1e-9);
    // Same start, different paths after the push.
    assert_eq!(pushed.samples[0], twin.samples[0]);
    let k = pushed
        .samples
        .iter()
        .position(|s| s.t >= 0.8)
        .expect("after");
    let d = (pushed.samples[k].ee_object.position - twin.samples[k].ee_object.position).norm();
    assert!(d > 1e-3, "the push moved the hand {d} m");
    assert!(out.join("figures/perturbation.png").exists());
    // trials.csv lists the pushed trial.
    let trials = std::fs::read_to_string(out.join("tables/trials.csv")).expect("trials");
    assert!(
        trials
            .lines()
            .nth(1)
            .expect("row")
            .ends_with("runs/optimal/trial-0.mcap")
    );
}

/// A stored `analysis.json` replays exactly as the analysis file it came from, and `--json`
/// reports what `success.csv` holds.
#[test]
fn a_stored_analysis_replays_like_its_analysis_file() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let reports = tmp.path().join("reports");
    run_ok(&[
        "analyze",
        &planar(),
        "--out",
        &reports.display().to_string(),
    ]);
    let stored = reports
        .join("planar-grasp/analysis.json")
        .display()
        .to_string();
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    let common = ["--trials", "3", "--record", "first:1"];
    let p = planar();
    let mut args = vec!["replay", &p];
    args.extend(common);
    args.extend(["--out", a.to_str().expect("utf-8")]);
    run_ok(&args);
    let mut args = vec!["replay", &stored];
    args.extend(common);
    args.extend(["--out", b.to_str().expect("utf-8"), "--json"]);
    let json: serde_json::Value = serde_json::from_str(&run_ok(&args)).expect("json");
    for t in [
        "tables/trials.csv",
        "tables/success.csv",
        "runs/optimal/trial-0.mcap",
    ] {
        assert_eq!(
            std::fs::read(a.join(t)).expect("a"),
            std::fs::read(b.join(t)).expect("b"),
            "{t}"
        );
    }
    let success = std::fs::read_to_string(b.join("tables/success.csv")).expect("success");
    let entry = &json[0];
    assert_eq!(entry["name"], "planar-grasp");
    assert_eq!(entry["trials_per_strategy"], 3);
    let listed: Vec<String> = entry["success"]
        .as_array()
        .expect("success")
        .iter()
        .map(|s| {
            format!(
                "{},{},{}",
                s["strategy"].as_str().expect("s"),
                s["successes"],
                s["trials"]
            )
        })
        .collect();
    assert_eq!(success.lines().skip(1).collect::<Vec<_>>(), listed);
}

//! `geomimic compare` (issue 13): identical bundles are `same`; an edited trial, a success
//! drop and a changed selection are named; Fisher's p-values against exact integer sums;
//! trouble exits 2.

use std::path::Path;

use geomimic::coords::Pose3;
use geomimic::replay::record::{REPLAY_STATE, REPLAY_STATE_SCHEMA, TRIAL_METADATA};
use geomimic::store::RecordingWriter;
use nalgebra::{UnitQuaternion, Vector3};

use crate::common::{geomimic, root, run_ok};

/// A lean planar bundle (what the committed baselines are) in `out`, with `extra` options.
fn bundle_with(out: &Path, extra: &[&str]) -> std::path::PathBuf {
    let analysis = root()
        .join("analyses/planar-grasp.toml")
        .display()
        .to_string();
    let out_s = out.display().to_string();
    let mut args = vec![
        "run", &analysis, "--trials", "3", "--record", "first:2", "--seed", "3", "--lean", "--out",
        &out_s,
    ];
    args.extend_from_slice(extra);
    run_ok(&args);
    out.join("planar-grasp")
}

fn bundle(out: &Path) -> std::path::PathBuf {
    bundle_with(out, &[])
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read_dir") {
        let e = e.expect("entry");
        let t = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), t).expect("copy");
        }
    }
}

/// `geomimic compare` with its exit code, standard output and standard error.
fn compare(args: &[&str]) -> (i32, String, String) {
    let mut all = vec!["compare"];
    all.extend_from_slice(args);
    let o = geomimic(&all);
    (
        o.status.code().expect("exit code"),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn json_compare(a: &Path, b: &Path) -> (i32, serde_json::Value) {
    let (code, out, err) = compare(&[&a.display().to_string(), &b.display().to_string(), "--json"]);
    assert!(!err.contains("panicked"), "{err}");
    (code, serde_json::from_str(&out).expect("json"))
}

fn edit_json(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json");
    edit(&mut v);
    std::fs::write(path, serde_json::to_vec_pretty(&v).expect("json")).expect("write");
}

#[test]
fn identical_bundles_are_the_same() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = bundle(&tmp.path().join("a"));
    let b = tmp.path().join("b");
    copy_dir(&a, &b);
    let (code, v) = json_compare(&a, &b);
    assert_eq!(code, 0);
    assert_eq!(v["verdict"], "same");
    assert!(v["first_difference"].is_null());
    assert_eq!(v["differences"].as_array().expect("diffs").len(), 0);
    // Every recorded trial is paired (3 strategies x 2 recorded), each with zero deviation.
    let trials = v["trials"].as_array().expect("trials");
    assert_eq!(trials.len(), 6);
    for t in trials {
        assert_eq!(t["max_m"], 0.0);
        assert!(t["first_exceeded_s"].is_null());
    }
    let (code, text, _) = compare(&[&a.display().to_string(), &b.display().to_string()]);
    assert_eq!(code, 0);
    assert!(text.starts_with("same"), "{text}");
}

/// Rewrites the run at `path` with its tool centre point moved 3 cm along the world's x from
/// `t_edit` seconds on (what `read_run` reads: metadata, `/tf`, poses, command, state).
fn move_trial(path: &Path, t_edit: f64) -> f64 {
    let take = geomimic::store::read_take(path).expect("read");
    let mut states: Vec<(u64, serde_json::Value)> = Vec::new();
    geomimic::store::scan(path, |m| {
        if m.channel.topic == "/replay/state" {
            states.push((m.log_time, serde_json::from_slice(m.data).expect("json")));
        }
        Ok(())
    })
    .expect("scan");
    let out = path.with_extension("edited");
    let mut w = RecordingWriter::create(&out, true).expect("create");
    if let Some(meta) = &take.meta {
        w.write_meta(meta).expect("meta");
    }
    for (name, map) in &take.metadata {
        if name == TRIAL_METADATA {
            w.write_metadata(name, map).expect("metadata");
        }
    }
    let (t0, tf) = &take.transforms[0];
    let q = &tf.rotation;
    let pose = Pose3 {
        position: Vector3::new(tf.translation.x, tf.translation.y, tf.translation.z),
        orientation: UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
    };
    w.write_transform(&tf.parent_frame_id, &tf.child_frame_id, *t0, &pose)
        .expect("tf");
    let ee = &take.poses["/robot/ee_pose"];
    let cmd = &take.poses["/replay/command"];
    let start = ee[0].time;
    let mut period = 0.0;
    for (i, ((p, c), (ts, s))) in ee.iter().zip(cmd).zip(&states).enumerate() {
        let t = (p.time - start) as f64 * 1e-9;
        if i == 1 {
            period = t;
        }
        let mut moved = p.pose;
        if t >= t_edit {
            moved.position.x += 0.03;
        }
        w.write_pose("/robot/ee_pose", &p.frame_id, p.time, &moved)
            .expect("pose");
        w.write_pose("/replay/command", &c.frame_id, c.time, &c.pose)
            .expect("command");
        w.write_json_message("/replay/state", REPLAY_STATE, REPLAY_STATE_SCHEMA, *ts, s)
            .expect("state");
    }
    w.finish().expect("finish");
    std::fs::rename(&out, path).expect("rename");
    period
}

#[test]
fn a_trial_that_leaves_the_path_is_a_regression_named_with_its_time() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = bundle(&tmp.path().join("a"));
    let b = tmp.path().join("b");
    copy_dir(&a, &b);
    let period = move_trial(&b.join("runs/optimal/trial-1.mcap"), 1.2);
    assert!(period > 0.0 && period <= 0.011, "{period}");
    let (code, v) = json_compare(&a, &b);
    assert_eq!(code, 1, "{v}");
    assert_eq!(v["verdict"], "regression");
    assert_eq!(v["first_difference"]["field"], "trials.optimal.1");
    let t = v["trials"]
        .as_array()
        .expect("trials")
        .iter()
        .find(|t| t["strategy"] == "optimal" && t["trial"] == "1")
        .expect("the edited trial")
        .clone();
    let first = t["first_exceeded_s"].as_f64().expect("exceeded");
    assert!((first - 1.2).abs() <= period + 1e-9, "{first}");
    assert!(
        (t["max_m"].as_f64().expect("max") - 0.03).abs() < 1e-9,
        "{t}"
    );
    // Only the position moved: no orientation difference is reported for it.
    assert_eq!(t["max_deg"], 0.0, "{t}");
    let fields: Vec<&str> = v["differences"]
        .as_array()
        .expect("diffs")
        .iter()
        .filter_map(|d| d["field"].as_str())
        .collect();
    assert_eq!(fields, ["trials.optimal.1"]);
    // The others are untouched.
    for o in v["trials"].as_array().expect("trials") {
        if o != &t {
            assert_eq!(o["max_m"], 0.0, "{o}");
        }
    }
    let (code, text, _) = compare(&[&a.display().to_string(), &b.display().to_string()]);
    assert_eq!(code, 1, "{text}");
    assert!(text.starts_with("regression: trials.optimal.1"), "{text}");
}

/// `P(X <= b)` of the hypergeometric by exact integer sums (C(100, 50) < 2^128).
fn exact_fisher(a: u128, n1: u128, b: u128, n2: u128) -> f64 {
    fn choose(n: u128, k: u128) -> u128 {
        let mut c = 1u128;
        for i in 0..k {
            c = c * (n - i) / (i + 1);
        }
        c
    }
    let (k, n) = (a + b, n1 + n2);
    let lo = k.saturating_sub(n1);
    let num: u128 = (lo..=b).map(|x| choose(k, x) * choose(n - k, n2 - x)).sum();
    num as f64 / choose(n, n2) as f64
}

#[test]
fn fisher_p_values_match_exact_sums_and_decide_the_verdict() {
    for (a, b) in [(45u64, 30u64), (45, 43), (50, 49), (3, 0), (20, 25)] {
        let p = geomimic::compare::fisher_one_sided(a, 50, b, 50).expect("p");
        let want = exact_fisher(a as u128, 50, b as u128, 50);
        assert!(
            (p - want).abs() <= 1e-9 * want.max(1e-300),
            "{a} {b}: {p} vs {want}"
        );
    }
    // By hand: 45/50 against 30/50 is significant, 45/50 against 43/50 is not.
    assert!(exact_fisher(45, 50, 30, 50) < 0.05);
    assert!(exact_fisher(45, 50, 43, 50) > 0.05);

    let tmp = tempfile::tempdir().expect("tempdir");
    let a = bundle(&tmp.path().join("a"));
    let set = |dir: &Path, ok: u64| {
        edit_json(&dir.join("metrics.json"), |v| {
            v["success"][0]["successes"] = ok.into();
            v["success"][0]["trials"] = 50.into();
        })
    };
    set(&a, 45);
    let b = tmp.path().join("b");
    copy_dir(&a, &b);
    set(&b, 30);
    let (code, v) = json_compare(&a, &b);
    assert_eq!(code, 1);
    let d = &v["differences"][0];
    assert_eq!(d["field"], "success.optimal");
    assert_eq!(d["test"], "fisher_one_sided");
    assert_eq!(d["regression"], true);
    let p = d["p_value"].as_f64().expect("p");
    assert!((p - exact_fisher(45, 50, 30, 50)).abs() < 1e-12, "{p}");
    set(&b, 43);
    let (code, v) = json_compare(&a, &b);
    assert_eq!(code, 0, "{v}");
    assert_eq!(v["verdict"], "within_tolerance");
    assert_eq!(v["differences"][0]["regression"], false);
}

#[test]
fn a_changed_selection_is_named() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = bundle(&tmp.path().join("a"));
    let b = tmp.path().join("b");
    copy_dir(&a, &b);
    edit_json(&b.join("analysis.json"), |v| {
        v["stages"][1]["selected"] = "cartesian".into();
    });
    let (code, v) = json_compare(&a, &b);
    assert_eq!(code, 1);
    assert_eq!(v["first_difference"]["field"], "stages[1].selected");
    assert_eq!(v["first_difference"]["baseline"], "polar");
    assert_eq!(v["first_difference"]["candidate"], "cartesian");
}

#[test]
fn trouble_exits_2_naming_it() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = bundle(&tmp.path().join("a"));
    let missing = tmp.path().join("missing");
    let (code, _, err) = compare(&[&a.display().to_string(), &missing.display().to_string()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("missing"), "{err}");
    // A damaged metrics.json.
    let b = tmp.path().join("b");
    copy_dir(&a, &b);
    let m = b.join("metrics.json");
    let text = std::fs::read_to_string(&m).expect("read");
    std::fs::write(&m, &text[..text.len() / 3]).expect("write");
    let (code, _, err) = compare(&[&a.display().to_string(), &b.display().to_string()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("metrics.json") && err.contains("line"),
        "{err}"
    );
    // Two different analyses.
    std::fs::write(&m, &text).expect("write");
    edit_json(&m, |v| v["name"] = "another".into());
    let (code, _, err) = compare(&[&a.display().to_string(), &b.display().to_string()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("different analyses"), "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn a_changed_controller_parameter_fails_the_baseline_comparison() {
    // The CI gate: a baseline with the default controllers against the same reduced run with
    // the commanded speed capped lower.
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = bundle(&tmp.path().join("a"));
    let settings = tmp.path().join("slow.toml");
    std::fs::write(&settings, "[tracking]\nmax_linear_speed = 0.05\n").expect("write");
    let b = bundle_with(
        &tmp.path().join("b"),
        &["--settings", &settings.display().to_string()],
    );
    let (code, v) = json_compare(&a, &b);
    assert_eq!(code, 1, "{v}");
    assert_eq!(v["verdict"], "regression");
    assert!(
        v["first_difference"]["field"]
            .as_str()
            .expect("field")
            .starts_with("trials."),
        "{v}"
    );
    // The page and the recording of the comparison.
    let out = tmp.path().join("cmp");
    let (code, _, err) = compare(&[
        &a.display().to_string(),
        &b.display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(code, 1, "{err}");
    let html = std::fs::read_to_string(out.join("compare.html")).expect("page");
    assert!(html.contains("Verdict: <strong>regression</strong>"));
    assert!(
        html.contains("data-figure=\"success\"") && html.contains("data-figure=\"trajectories\"")
    );
    assert!(!html.contains("<img") && !html.contains("<script") && !html.contains("href=\"http"));
    let file = std::io::BufReader::new(std::fs::File::open(out.join("compare.rrd")).expect("rrd"));
    let mut entities = std::collections::BTreeSet::new();
    for m in rerun::external::re_log_encoding::DecoderApp::decode_lazy(file) {
        if let rerun::log::LogMsg::ArrowMsg(_, a) = m.expect("decodes") {
            let chunk = rerun::log::Chunk::from_arrow_msg(&a).expect("chunk");
            entities.insert(chunk.entity_path().to_string());
        }
    }
    for side in ["baseline", "candidate"] {
        assert!(
            entities.contains(&format!("/{side}/trials/optimal/0/tcp")),
            "{entities:?}"
        );
    }
    // An existing page is not overwritten without --force.
    let (code, _, err) = compare(&[
        &a.display().to_string(),
        &b.display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("already exists"), "{err}");
    // And the same settings again are the same.
    let c = bundle_with(
        &tmp.path().join("c"),
        &["--settings", &settings.display().to_string()],
    );
    let (code, v) = json_compare(&b, &c);
    assert_eq!((code, v["verdict"].as_str()), (0, Some("same")));
}

#[test]
fn a_real_robot_run_ingested_from_csv_compares_with_its_replay() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("replay");
    run_ok(&[
        "replay",
        &root()
            .join("analyses/grasp-3d-chips_can.toml")
            .display()
            .to_string(),
        "--trials",
        "1",
        "--strategies",
        "optimal",
        "--record",
        "all",
        "--out",
        &out.display().to_string(),
    ]);
    let replay = out.join("runs/optimal/trial-0.mcap");
    // The "robot" logged the replay's joint positions, joint 4 off by 0.01 rad from 1 s on.
    let take = geomimic::store::read_take(&replay).expect("read");
    let t0 = take.joint_states[0].0;
    let mut csv = String::from("t,q1,q2,q3,q4,q5,q6,q7\n");
    for (t, js) in &take.joint_states {
        let s = (t - t0) as f64 * 1e-9;
        let mut q = js.position.clone();
        if s >= 1.0 {
            q[3] += 0.01;
        }
        let cells: Vec<String> = q.iter().map(|v| format!("{v:?}")).collect();
        csv.push_str(&format!("{s:?},{}\n", cells.join(",")));
    }
    let table = tmp.path().join("robot.csv");
    std::fs::write(&table, csv).expect("write");
    let robot = tmp.path().join("robot");
    run_ok(&[
        "ingest",
        "robot",
        &table.display().to_string(),
        "--out",
        &robot.display().to_string(),
    ]);
    let run = crate::common::the_recording_in(&robot);
    let (code, out, err) = compare(&[
        &replay.display().to_string(),
        &run.display().to_string(),
        "--json",
    ]);
    // 0.01 rad at joint 4 moves the tool centre point by millimetres and turns it by half a
    // degree: within the default tolerances (1 cm, 5 degrees), so exit 0.
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(
        (code, v["verdict"].as_str()),
        (0, Some("within_tolerance")),
        "{err}"
    );
    let t = &v["trials"][0];
    // Aligned in time, the joints differ by exactly the 0.01 rad of joint 4 after 1 s.
    let max_q = t["max_joint_rad"].as_f64().expect("joint deviation");
    assert!((max_q - 0.01).abs() < 1e-9, "{t}");
    let n = take.joint_states.len() as f64;
    let after = take
        .joint_states
        .iter()
        .filter(|(s, _)| (s - t0) as f64 * 1e-9 >= 1.0)
        .count() as f64;
    let rms = (0.01f64 * 0.01 * after / (7.0 * n)).sqrt();
    assert!(
        (t["rms_joint_rad"].as_f64().expect("rms") - rms).abs() < 1e-9,
        "{t}"
    );
    // Never beyond the tolerance, so no first time it is exceeded.
    assert!(t["first_exceeded_s"].is_null(), "{t}");
    // Phase alignment needs the replay state, which a robot run has not.
    let (code, _, err) = compare(&[
        &replay.display().to_string(),
        &run.display().to_string(),
        "--align",
        "phase",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("/replay/state") && err.contains("--align time"),
        "{err}"
    );
}

#[test]
fn dynamic_time_warping_forgives_a_wait_that_time_alignment_does_not() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = bundle(&tmp.path().join("a"));
    let src = a.join("runs/optimal/trial-0.mcap");
    // The run's path as read (`same.mcap`), and the same path after the robot waited 0.5 s at
    // its start (50 extra samples at 100 Hz). Both are written from the poses as read, so that
    // the reader's normalisation of the quaternions, which can move their last bits, treats
    // both alike.
    let take = geomimic::store::read_take(&src).expect("read");
    let ee = &take.poses["/robot/ee_pose"];
    let write = |path: &std::path::Path, wait: u64| {
        let mut w = RecordingWriter::create(path, false).expect("create");
        for k in 0..wait {
            w.write_pose(
                "/robot/ee_pose",
                &ee[0].frame_id,
                ee[0].time + k * 10_000_000,
                &ee[0].pose,
            )
            .expect("pose");
        }
        for p in ee {
            w.write_pose(
                "/robot/ee_pose",
                &p.frame_id,
                p.time + wait * 10_000_000,
                &p.pose,
            )
            .expect("pose");
        }
        w.finish().expect("finish");
    };
    let src = tmp.path().join("same.mcap");
    write(&src, 0);
    let dst = tmp.path().join("waited.mcap");
    write(&dst, 50);
    let run = |align: &str| {
        let (code, out, err) = compare(&[
            &src.display().to_string(),
            &dst.display().to_string(),
            "--align",
            align,
            "--json",
        ]);
        assert!(!err.contains("panicked"), "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).expect("json");
        (code, v)
    };
    let (code, v) = run("time");
    assert_eq!(code, 1, "{v}");
    assert_eq!(v["first_difference"]["field"], "run.tcp");
    let (code, v) = run("dtw");
    assert_eq!(code, 0, "{v}");
    assert_eq!(v["verdict"], "same", "{v}");
    assert_eq!(v["trials"][0]["max_m"], 0.0);
}

#[test]
fn determinants_are_compared_by_their_log_ratio() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = bundle(&tmp.path().join("a"));
    let scaled = |factor: f64| {
        let b = tmp.path().join(format!("b{factor}"));
        copy_dir(&a, &b);
        edit_json(&b.join("analysis.json"), |v| {
            let d = &mut v["stages"][0]["candidates"][0]["determinant"];
            *d = (d.as_f64().expect("determinant") * factor).into();
        });
        json_compare(&a, &b)
    };
    // log10(1.1) = 0.041 is within the default 0.1; log10(2) = 0.301 is not.
    let (code, v) = scaled(1.1);
    assert_eq!(
        (code, v["verdict"].as_str()),
        (0, Some("within_tolerance")),
        "{v}"
    );
    let d = &v["differences"][0];
    assert_eq!(d["field"], "stages[0].cartesian.determinant");
    assert_eq!(d["test"], "log10_ratio");
    assert_eq!(d["regression"], false);
    let (code, v) = scaled(2.0);
    assert_eq!(code, 1, "{v}");
    assert_eq!(
        v["first_difference"]["field"],
        "stages[0].cartesian.determinant"
    );
    // A tolerance file moves the line: 0.5 lets the factor of 2 pass.
    let tol = tmp.path().join("tol.toml");
    std::fs::write(&tol, "determinant_log10 = 0.5\n").expect("write");
    let (code, _, err) = compare(&[
        &a.display().to_string(),
        &tmp.path().join("b2").display().to_string(),
        "--tolerances",
        &tol.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(&tol, "determinant_log10 = -1\n").expect("write");
    let (code, _, err) = compare(&[
        &a.display().to_string(),
        &tmp.path().join("b2").display().to_string(),
        "--tolerances",
        &tol.display().to_string(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("determinant_log10"), "{err}");
}

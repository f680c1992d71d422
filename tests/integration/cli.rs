//! `geomimic select` end to end through the binary: the bundled examples, formats, flags and
//! every kind of bad input.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{geomimic, root};

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn example(name: &str) -> String {
    root()
        .join("recordings/raw")
        .join(name)
        .display()
        .to_string()
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "failed: {}", stderr(o));
    serde_json::from_slice(&o.stdout).expect("JSON output")
}

#[test]
fn bundled_can_example_selects_cylindrical_z() {
    let o = geomimic(&["select", &example("can_side_grasps.csv"), "--json"]);
    let v = json(&o);
    assert_eq!(v["dimension"], 3);
    assert_eq!(v["count"], 40);
    assert_eq!(v["criterion"], "metric");
    assert_eq!(v["selected"], "cylindrical-z");
    assert_eq!(v["winners"]["paper"], "cylindrical-z");
    let cands = v["candidates"].as_array().expect("candidates");
    let names: Vec<&str> = cands
        .iter()
        .map(|c| c["name"].as_str().expect("name"))
        .collect();
    assert_eq!(
        names,
        [
            "cartesian",
            "cylindrical-x",
            "cylindrical-y",
            "cylindrical-z",
            "spherical"
        ]
    );
    for c in cands {
        for field in ["determinant", "metric_determinant", "log_determinant"] {
            assert!(c[field].as_f64().expect(field).is_finite(), "{field}");
        }
        let cov = c["covariance"].as_array().expect("covariance");
        assert_eq!(cov.len(), 6);
        assert!(cov.iter().all(|r| r.as_array().expect("row").len() == 6));
        // The covariance is symmetric and its determinant is the reported one (checked here
        // by an LU determinant, independent of the eigenvalues the library uses).
        let m = nalgebra::DMatrix::from_fn(6, 6, |i, j| cov[i][j].as_f64().expect("number"));
        assert!((m.clone() - m.transpose()).norm() < 1e-18);
        let det = c["determinant"].as_f64().expect("det");
        assert!((m.determinant() - det).abs() < 1e-6 * det.abs());
        assert!(c["mean"]["position"].as_array().expect("position").len() == 3);
        assert!(
            c["mean"]["orientation"]
                .as_array()
                .expect("orientation")
                .len()
                == 4
        );
        assert!(c["mean"]["factors"].is_array());
    }
    // The table names the winner.
    let o = geomimic(&["select", &example("can_side_grasps.csv")]);
    assert!(o.status.success());
    let table = stdout(&o);
    let line = table
        .lines()
        .find(|l| l.starts_with("cylindrical-z"))
        .expect("a row for cylindrical-z");
    assert!(line.contains("selected"), "{table}");
}

#[test]
fn bundled_box_example_selects_cartesian() {
    let v = json(&geomimic(&[
        "select",
        &example("box_face_grasps.csv"),
        "--json",
    ]));
    assert_eq!(v["selected"], "cartesian");
}

#[test]
fn output_is_deterministic_and_flags_apply() {
    let a = geomimic(&["select", &example("can_side_grasps.csv"), "--json"]);
    let b = geomimic(&["select", &example("can_side_grasps.csv"), "--json"]);
    assert_eq!(a.stdout, b.stdout);

    let v = json(&geomimic(&[
        "select",
        &example("can_side_grasps.csv"),
        "--json",
        "--criterion",
        "paper",
        "--candidates",
        "spherical,cartesian",
    ]));
    assert_eq!(v["criterion"], "paper");
    let names: Vec<&str> = v["candidates"]
        .as_array()
        .expect("candidates")
        .iter()
        .map(|c| c["name"].as_str().expect("name"))
        .collect();
    assert_eq!(names, ["cartesian", "spherical"]);
}

#[test]
fn parquet_gives_the_same_answer_as_csv() {
    use polars::prelude::*;
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = example("can_side_grasps.csv");
    let mut df = CsvReadOptions::default()
        .with_has_header(true)
        .try_into_reader_with_file_path(Some(csv.clone().into()))
        .expect("reader")
        .finish()
        .expect("csv");
    let pq = dir.path().join("can.parquet");
    let file = std::fs::File::create(&pq).expect("create");
    ParquetWriter::new(file)
        .finish(&mut df)
        .expect("write parquet");
    let a = geomimic(&["select", &csv, "--json"]);
    let b = geomimic(&["select", &pq.display().to_string(), "--json"]);
    assert!(b.status.success(), "{}", stderr(&b));
    assert_eq!(a.stdout, b.stdout);
}

#[test]
fn excluded_candidates_are_reported_with_their_rows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("poses.csv");
    let text = std::fs::read_to_string(example("can_side_grasps.csv")).expect("read");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    // Data row 2 on the z axis.
    lines[2] = "0,0,0.05,1,0,0,0".into();
    std::fs::write(&path, lines.join("\n")).expect("write");
    let v = json(&geomimic(&[
        "select",
        &path.display().to_string(),
        "--json",
    ]));
    let cz = &v["candidates"][3];
    assert_eq!(cz["name"], "cylindrical-z");
    assert_eq!(cz["excluded"], true);
    assert_eq!(cz["rows"], serde_json::json!([2]));
    assert!(cz["reason"].as_str().expect("reason").contains("z axis"));
    assert_ne!(v["selected"], "cylindrical-z");
}

fn bad(name: &str, contents: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join(name);
    std::fs::write(&path, contents).expect("write");
    (dir, path)
}

/// Runs `select` on `path` and checks it fails cleanly (exit 1, no panic) with a message
/// containing every one of `needles`.
fn fails_with(path: &Path, needles: &[&str]) {
    let o = geomimic(&["select", &path.display().to_string()]);
    assert_eq!(o.status.code(), Some(1), "stderr: {}", stderr(&o));
    let err = stderr(&o);
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in {err:?}");
    }
    assert!(o.stdout.is_empty(), "nothing on stdout after an error");
}

#[test]
fn missing_file() {
    fails_with(
        Path::new("/nonexistent/poses.csv"),
        &["/nonexistent/poses.csv"],
    );
}

#[test]
fn missing_column() {
    let (_d, p) = bad("p.csv", "x,y,z,qw,qx,qy\n0.1,0,0,1,0,0\n");
    fails_with(&p, &["p.csv", "missing column `qz`"]);
}

#[test]
fn text_in_a_number() {
    let (_d, p) = bad(
        "p.csv",
        "x,y,z,qw,qx,qy,qz\n0.1,0,0,1,0,0,0\n0.1,abc,0,1,0,0,0\n",
    );
    fails_with(&p, &["p.csv", "row 2", "column `y`", "not a number", "abc"]);
}

#[test]
fn nan_value() {
    let (_d, p) = bad("p.csv", "x,y,theta\n0.1,0,0\n0.2,0.1,NaN\n");
    fails_with(&p, &["row 2", "column `theta`", "not finite"]);
}

#[test]
fn empty_cell() {
    let (_d, p) = bad("p.csv", "x,y,theta\n0.1,,0\n");
    fails_with(&p, &["row 1", "column `y`", "empty"]);
}

#[test]
fn empty_files() {
    let (_d, p) = bad("p.csv", "");
    fails_with(&p, &["p.csv", "no data rows"]);
    let (_d, p) = bad("p.csv", "x,y,z,qw,qx,qy,qz\n");
    fails_with(&p, &["p.csv", "no data rows"]);
}

#[test]
fn zero_quaternion() {
    let (_d, p) = bad(
        "p.csv",
        "x,y,z,qw,qx,qy,qz\n0.1,0,0,1,0,0,0\n0.1,0.2,0,0,0,0,0\n",
    );
    fails_with(&p, &["row 2", "quaternion"]);
}

#[test]
fn unsupported_extension() {
    let (_d, p) = bad("p.txt", "x,y,theta\n0.1,0,0\n");
    fails_with(&p, &["p.txt", "unsupported format"]);
}

#[test]
fn usage_errors_exit_2() {
    let o = geomimic(&[
        "select",
        &example("can_side_grasps.csv"),
        "--candidates",
        "conical",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("conical"));
    let o = geomimic(&[
        "select",
        &example("can_side_grasps.csv"),
        "--criterion",
        "best",
    ]);
    assert_eq!(o.status.code(), Some(2));
    // A 2-D system for 3-D poses is an input error.
    let o = geomimic(&[
        "select",
        &example("can_side_grasps.csv"),
        "--candidates",
        "polar",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("polar"));
}

#[test]
fn robot_fk_prints_pose_and_jacobian() {
    // The ready pose: pinocchio's panda_hand in tests/fixtures/panda/fk_reference.json.
    let doc = crate::common::read_json(&crate::common::fixture("panda/fk_reference.json"));
    let ready = &doc["configurations"][0];
    let q: Vec<String> = ready["q"]
        .as_array()
        .expect("q")
        .iter()
        .map(|v| format!("{:.17}", v.as_f64().expect("number")))
        .collect();
    let o = geomimic(&[
        "robot",
        "fk",
        "--q",
        &q.join(","),
        "--frame",
        "panda_hand",
        "--json",
    ]);
    let v = json(&o);
    assert_eq!(v["frame"], "panda_hand");
    let expected = &ready["frames"]["panda_hand"]["position"];
    for i in 0..3 {
        let (a, b) = (
            v["position"][i].as_f64().expect("x"),
            expected[i].as_f64().expect("x"),
        );
        assert!((a - b).abs() < 1e-9);
    }
    assert_eq!(v["rotation"].as_array().expect("rotation").len(), 3);
    assert_eq!(v["orientation"].as_array().expect("orientation").len(), 4);
    let jac = v["jacobian"].as_array().expect("jacobian");
    assert_eq!(jac.len(), 6);
    assert!(jac.iter().all(|r| r.as_array().expect("row").len() == 7));

    // With the reference URDF file.
    let urdf = crate::common::fixture("panda/panda.urdf")
        .display()
        .to_string();
    let o = geomimic(&[
        "robot",
        "fk",
        "--q",
        &q.join(","),
        "--frame",
        "panda_hand",
        "--urdf",
        &urdf,
        "--json",
    ]);
    let w = json(&o);
    for i in 0..3 {
        let (a, b) = (
            v["position"][i].as_f64().expect("x"),
            w["position"][i].as_f64().expect("x"),
        );
        assert!((a - b).abs() < 1e-12);
    }
}

#[test]
fn robot_errors_name_the_joint_or_frame() {
    let o = geomimic(&["robot", "fk", "--q", "0,0,0,0,0,0,0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("panda_joint4"), "{}", stderr(&o));
    let o = geomimic(&["robot", "fk", "--q", "0,0,0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("expected 7 joint values"),
        "{}",
        stderr(&o)
    );
    let o = geomimic(&["robot", "fk", "--q", "0,0,0,-1,0,1,0", "--frame", "gripper"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("unknown frame `gripper`"));
    let o = geomimic(&["robot", "info", "--urdf", "/nonexistent.urdf"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/nonexistent.urdf"));
    let o = geomimic(&["robot", "info", "--json"]);
    let v = json(&o);
    assert_eq!(v["default_frame"], "panda_hand_tcp");
    assert_eq!(v["joints"].as_array().expect("joints").len(), 10);
}

#[test]
fn inspect_reports_channels_and_damage() {
    let bad = crate::common::fixture("mcap/malformed_chunk_not_closed.mcap");
    let o = geomimic(&["inspect", &bad.display().to_string(), "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON before the error");
    assert!(
        v[0]["warnings"][0]
            .as_str()
            .expect("warning")
            .contains("offset 39")
    );
    assert!(stderr(&o).contains("damaged"));

    let o = geomimic(&["inspect", "/nonexistent.mcap"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/nonexistent.mcap"));
    // The cause is printed once, not once per layer that carries it.
    for args in [
        &["inspect", "/nonexistent.mcap"][..],
        &["analyze", "/nonexistent.toml"][..],
    ] {
        let e = stderr(&geomimic(args));
        assert_eq!(e.matches("No such file").count(), 1, "{e}");
    }
}

/// Every list or number option takes a value starting with `-` both as `--opt -1,2` and as
/// `--opt=-1,2`, and the two spellings mean the same.
#[test]
fn negative_numbers_are_values_in_both_spellings() {
    let q = "-1.2,0.3,0,-2,0,1.6,0.8";
    let apart = geomimic(&["robot", "fk", "--q", q, "--json"]);
    let joined = geomimic(&["robot", "fk", &format!("--q={q}"), "--json"]);
    assert!(apart.status.success(), "{}", stderr(&apart));
    assert_eq!(apart.stdout, joined.stdout);
    assert_eq!(
        json(&apart)["q"][0].as_f64(),
        Some(-1.2),
        "the first joint value is read as -1.2"
    );

    // A scalar: the command's own check answers, not the argument parser.
    for spread in [vec!["--spread", "-0.1"], vec!["--spread=-0.1"]] {
        let mut args = vec!["reach", "--target", "-0.1,0.2,-0.3,1,0,0,0"];
        args.extend(spread);
        let o = geomimic(&args);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("--spread: invalid setting `spread`: must be positive, got -0.1"),
            "{}",
            stderr(&o)
        );
    }

    // A pose list of `ingest demos`.
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("two.csv");
    std::fs::write(
        &src,
        "demo,t,x,y,z,qw,qx,qy,qz\na,0,1,2,0,1,0,0,0\na,1,1,2.1,0,1,0,0,0\n",
    )
    .expect("write");
    let pose = "-0.1,2,-0.5,1,0,0,0";
    let mut outputs = Vec::new();
    for (k, spelling) in [
        vec!["--object-pose", pose],
        vec![&*format!("--object-pose={pose}")],
    ]
    .into_iter()
    .enumerate()
    {
        let out = dir.path().join(format!("rec{k}"));
        let mut args = vec![
            "ingest".to_string(),
            "demos".into(),
            src.display().to_string(),
            "--out".into(),
            out.display().to_string(),
            "--demo-column".into(),
            "demo".into(),
            "--frame".into(),
            "world".into(),
        ];
        args.extend(spelling.iter().map(|s| s.to_string()));
        let o = geomimic(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        outputs.push(std::fs::read(out.join("two-a.mcap")).expect("recording"));
    }
    assert_eq!(outputs[0], outputs[1]);
}

/// A temporary file of a killed writer is removed by the next write into its folder (and the
/// removal is reported); one of a running process stays.
#[test]
fn stale_temporary_files_are_removed_by_a_later_write() {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("two.csv");
    std::fs::write(
        &src,
        "demo,t,x,y,z,qw,qx,qy,qz\na,0,1,2,0,1,0,0,0\na,1,1,2.1,0,1,0,0,0\n",
    )
    .expect("write");
    let out = dir.path().join("rec");
    std::fs::create_dir(&out).expect("mkdir");
    // A process that cannot run: one above the kernel's largest process id, which is never
    // given out; and one that runs for the length of the test: this test's own process (the
    // command it starts has another id).
    let pid_max: u32 = std::fs::read_to_string("/proc/sys/kernel/pid_max")
        .expect("pid_max")
        .trim()
        .parse()
        .expect("a number");
    let dead = pid_max + 1;
    let alive = std::process::id();
    let stale = out.join(format!(".big.mcap.{dead}.tmp"));
    let stale_dir = out.join(format!(".bundle.{dead}.tmp"));
    let live = out.join(format!(".other.mcap.{alive}.tmp"));
    let unrelated = out.join(".notes.tmp");
    std::fs::write(&stale, b"partial").expect("write");
    std::fs::create_dir(&stale_dir).expect("mkdir");
    std::fs::write(stale_dir.join("x"), b"partial").expect("write");
    std::fs::write(&live, b"being written").expect("write");
    std::fs::write(&unrelated, b"mine").expect("write");
    let o = geomimic(&[
        "ingest",
        "demos",
        &src.display().to_string(),
        "--out",
        &out.display().to_string(),
        "--demo-column",
        "demo",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stale.exists() && !stale_dir.exists());
    assert!(live.exists() && unrelated.exists());
    let e = stderr(&o);
    for p in [&stale, &stale_dir] {
        let line = format!(
            "removed {}, left by process {dead} which no longer runs",
            p.display()
        );
        assert!(e.contains(&line), "{e}");
    }
    assert!(out.join("two-a.mcap").exists());
}

/// The plain-CSV fast path of `select` and the polars reader give the same poses: the same
/// file with CRLF line ends, an extra text column and a quoted cell (polars) selects alike.
#[test]
fn plain_and_quoted_csv_select_alike() {
    let src = crate::common::fixture("conventions/can_side_grasps.csv");
    let text = std::fs::read_to_string(&src).expect("read");
    let dir = tempfile::tempdir().expect("tempdir");
    let mut variant = String::new();
    for (k, line) in text.lines().enumerate() {
        let extra = if k == 0 {
            "note".to_string()
        } else if k == 3 {
            "\"a, b\"".into()
        } else {
            format!("n{k}")
        };
        variant.push_str(&format!("{line},{extra}\r\n"));
    }
    let other = dir.path().join("variant.csv");
    std::fs::write(&other, variant).expect("write");
    let a = geomimic(&["select", &src.display().to_string(), "--json"]);
    let b = geomimic(&["select", &other.display().to_string(), "--json"]);
    assert!(a.status.success() && b.status.success(), "{}", stderr(&b));
    assert_eq!(json(&a)["candidates"], json(&b)["candidates"]);
}

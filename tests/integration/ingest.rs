//! `geomimic ingest demos` and `geomimic export`: round trips to the nanosecond and the bit,
//! frames and units, takes split by a column, and every kind of bad input.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::geomimic;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "failed: {}", stderr(o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn p(path: &Path) -> String {
    path.display().to_string()
}

const DEMO: &str = "t,x,y,z,qw,qx,qy,qz
0,0.1,0.2,0.3,1,0,0,0
0.1,0.11,0.2,0.3,0.9238795325112867,0,0.3826834323650898,0
0.2,0.123456789012345,-0.2,1e-3,0.5,0.5,-0.5,0.5
1490149580.103843113,0.3,0.2,0.1,0,1,0,0
";

fn parse_rows(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .skip(1)
                .map(|v| v.parse().expect("number"))
                .collect()
        })
        .collect()
}

/// The demonstrated poses of `rec` exported to `out` (what `geomimic export REC --topic
/// /demo/ee_pose --out OUT` does), which must succeed.
fn export_poses(rec: &Path, out: &Path) {
    geomimic::ingest::export(rec, "/demo/ee_pose", out, false).expect("export");
}

/// A table of demonstrations ingested with the default options (object frame, metres).
fn ingest(src: &Path, out: &Path) -> geomimic::Result<Vec<PathBuf>> {
    geomimic::ingest::ingest_demos(src, out, &geomimic::ingest::DemoOptions::default())
}

/// The names of a recording's channels.
fn topics(rec: &Path) -> Vec<String> {
    let f = geomimic::store::inspect::inspect(rec).expect("inspect");
    f.channels.into_iter().map(|c| c.topic).collect()
}

fn time_texts(text: &str) -> Vec<String> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').next().expect("t").to_string())
        .collect()
}

#[test]
fn time_texts_are_read_to_the_nanosecond() {
    // Each expected value by hand: beyond nine decimals the tenth rounds half up
    // (0.0000000004 -> 0 ns, 0.0000000015 -> 2 ns, 0.0000000025 -> 3 ns); an exponent goes
    // through f64 (3e-3 -> 3 ms); a sign and a missing integer or fraction part are decimals.
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("times.csv");
    let times = [
        "0.0000000004",
        "0.0000000015",
        "0.0000000025",
        "3e-3",
        "+.5",
        "2.",
        "18446744073.709551615",
    ];
    let mut text = String::from("t,x,y,z,qw,qx,qy,qz\n");
    for t in times {
        text.push_str(&format!("{t},0,0,0,1,0,0,0\n"));
    }
    std::fs::write(&src, &text).expect("write");
    let out = dir.path().join("rec");
    assert_eq!(
        ingest(&src, &out).expect("ingest"),
        [out.join("times.mcap")]
    );
    let csv = dir.path().join("back.csv");
    export_poses(&out.join("times.mcap"), &csv);
    let back = std::fs::read_to_string(&csv).expect("read");
    assert_eq!(
        time_texts(&back),
        [
            "0",
            "0.000000002",
            "0.000000003",
            "0.003",
            "0.5",
            "2",
            "18446744073.709551615"
        ]
    );
    // One nanosecond beyond u64 and a second decimal point are errors naming the cell.
    for (bad, row) in [("18446744073.709551616", 2), ("1.2.3", 2)] {
        let text = format!("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n{bad},0,0,0,1,0,0,0\n");
        std::fs::write(&src, text).expect("write");
        let e = ingest(&src, &dir.path().join("bad")).expect_err("refused");
        assert!(
            matches!(&e, geomimic::Error::Table(geomimic::error::TableError::BadValue { row: r, column, .. }) if *r == row && column == "t"),
            "{e}"
        );
        assert!(e.to_string().contains(bad), "{e}");
    }
}

#[test]
fn ingest_then_export_gives_back_the_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("demo.csv");
    std::fs::write(&src, DEMO).expect("write");
    let out = dir.path().join("rec");
    let printed = ok(&geomimic(&[
        "ingest",
        "demos",
        &p(&src),
        "--out",
        &p(&out),
        "--task",
        "grasp",
        "--object",
        "cylinder:radius=0.0375,height=0.23",
    ]));
    let rec = out.join("demo.mcap");
    assert_eq!(printed.trim(), p(&rec));
    let csv = dir.path().join("back.csv");
    export_poses(&rec, &csv);
    let back = std::fs::read_to_string(&csv).expect("read");
    assert_eq!(back.lines().next(), Some("t,x,y,z,qw,qx,qy,qz"));
    // Times to the nanosecond (the last one needs 19 digits, beyond an f64).
    assert_eq!(
        time_texts(&back),
        ["0", "0.1", "0.2", "1490149580.103843113"]
    );
    // Values exactly (the quaternions given were already unit).
    assert_eq!(parse_rows(&back), parse_rows(DEMO));

    // Parquet keeps exact times in t_ns, and re-ingesting it gives the same recording content.
    let pq = dir.path().join("back.parquet");
    export_poses(&rec, &pq);
    let out2 = dir.path().join("rec2");
    ingest(&pq, &out2).expect("ingest");
    let csv2 = dir.path().join("back2.csv");
    export_poses(&out2.join("back.mcap"), &csv2);
    assert_eq!(std::fs::read_to_string(&csv2).expect("read"), back);

    // Provenance.
    let f = geomimic::store::inspect::inspect(&rec).expect("inspect");
    let meta = &f.metadata[0];
    assert_eq!(meta.name, "geomimic.recording");
    let meta = &meta.metadata;
    assert_eq!(meta["kind"], "demonstration");
    assert_eq!(meta["task"], "grasp");
    assert_eq!(meta["source"], "demo.csv");
    // sha256 of the source: the digest of DEMO's bytes as GNU coreutils' `sha256sum` prints it
    // (an independent implementation).
    assert_eq!(
        meta["source_sha256"],
        "14e41f4dad367e74ec98ac62a2b9b75ec864b29c4b3b38fc17497ff9073cf608"
    );
    let object: serde_json::Value = serde_json::from_str(&meta["object"]).expect("json");
    assert_eq!(object["primitive"], "cylinder");
    assert_eq!(object["dimensions"]["radius"], 0.0375);

    // Nothing is overwritten without --force.
    let o = geomimic(&["ingest", "demos", &p(&src), "--out", &p(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("already exists"));
    ok(&geomimic(&[
        "ingest",
        "demos",
        &p(&src),
        "--out",
        &p(&out),
        "--force",
    ]));
    let o = geomimic(&[
        "export",
        &p(&rec),
        "--topic",
        "/demo/ee_pose",
        "--out",
        &p(&csv),
    ]);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn source_digests_are_fips_180_sha256() {
    // The test vectors of FIPS 180-2, appendix B (one block, two blocks) and the empty message.
    use geomimic::ingest::sha256_hex;
    assert_eq!(
        sha256_hex(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
    assert_eq!(
        sha256_hex(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
    );
    assert_eq!(
        sha256_hex(b""),
        "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
    );
}

#[test]
fn takes_frames_and_units() {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("two.csv");
    // Two takes interleaved, positions in mm, in the world frame; the object sits at
    // (1, 2, 0) turned by 90 degrees about z.
    std::fs::write(
        &src,
        "demo,t,x,y,z,qw,qx,qy,qz\na,0,1100,2000,0,1,0,0,0\nb,0,1000,2100,50,1,0,0,0\na,1,1000,2200,0,1,0,0,0\n",
    )
    .expect("write");
    let out = dir.path().join("rec");
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let pose = format!("1,2,0,{s},0,0,{s}");
    let printed = ok(&geomimic(&[
        "ingest",
        "demos",
        &p(&src),
        "--out",
        &p(&out),
        "--demo-column",
        "demo",
        "--length-unit",
        "mm",
        "--frame",
        "world",
        "--object-pose",
        &pose,
    ]));
    let files: Vec<PathBuf> = printed.lines().map(PathBuf::from).collect();
    assert_eq!(files, [out.join("two-a.mcap"), out.join("two-b.mcap")]);
    let csv = dir.path().join("a.csv");
    export_poses(&files[0], &csv);
    let rows = parse_rows(&std::fs::read_to_string(&csv).expect("read"));
    assert_eq!(rows.len(), 2);
    // World (1.1, 2, 0) is 0.1 m along the object's +y... R_z(90)^T (0.1, 0, 0) = (0, -0.1, 0).
    let expected = [[0.0, -0.1, 0.0], [0.2, 0.0, 0.0]];
    for (r, e) in rows.iter().zip(expected) {
        for k in 0..3 {
            assert!((r[k] - e[k]).abs() < 1e-12, "{r:?} vs {e:?}");
        }
        // Identity in the world is R_z(-90) in the object frame.
        assert!(
            (r[3] - s).abs() < 1e-12 && (r[6] + s).abs() < 1e-12,
            "{r:?}"
        );
    }
    // The object's pose travels on /tf.
    let topics = topics(&files[0]);
    assert!(topics.iter().any(|t| t == "/tf") && topics.iter().any(|t| t == "/demo/ee_pose"));
}

fn fails(contents: &str, extra: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("bad.csv");
    std::fs::write(&src, contents).expect("write");
    let out = dir.path().join("rec");
    let mut args = vec!["ingest", "demos"];
    let (s, o) = (p(&src), p(&out));
    args.extend([s.as_str(), "--out", o.as_str()]);
    args.extend(extra);
    let r = geomimic(&args);
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    let err = stderr(&r);
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in {err:?}");
    }
    // No partial file is left behind.
    let left = std::fs::read_dir(&out).map(|d| d.count()).unwrap_or(0);
    assert_eq!(left, 0, "files left in {}", out.display());
}

#[test]
fn bad_demonstrations_are_rejected_cleanly() {
    let head = "t,x,y,z,qw,qx,qy,qz\n";
    fails(
        "t,x,y,z,qw,qx,qy\n0,0,0,0,1,0,0\n",
        &[],
        &["bad.csv", "missing column `qz`"],
    );
    fails(
        &format!("{head}0,0,0,0,1,0,0,0\n0.1,zz,0,0,1,0,0,0\n"),
        &[],
        &["row 2", "column `x`", "not a number"],
    );
    // A bad cell far from the first rows, in a column polars parses as numbers: the text
    // re-read still names it.
    let mut long = String::from(head);
    for i in 0..500 {
        long.push_str(&format!("{}.5,0.1,0.2,0.3,1,0,0,0\n", i));
    }
    long.push_str("600,0.1,0.2,0.3,1,0,0,1,5\n");
    fails(
        &long,
        &[],
        &["bad.csv", "row 501 has 9 fields, the header has 8"],
    );
    let mut long = String::from(head);
    for i in 0..500 {
        long.push_str(&format!("{}.5,0.1,0.2,0.3,1,0,0,0\n", i));
    }
    long.push_str("600,0.1,0.2,0.3,1,0,0,0.2x\n");
    fails(
        &long,
        &[],
        &["row 501", "column `qz`", "0.2x", "not a number"],
    );
    fails(
        &format!("{head}0,0,0,0,1,0,0,0\n0.1,0,0,0,1,,0,0\n"),
        &[],
        &["row 2", "column `qx`", "empty"],
    );
    fails(
        &format!("{head}0,0,0,0,1,0,0,0\n0.1,0,inf,0,1,0,0,0\n"),
        &[],
        &["row 2", "column `y`", "not finite"],
    );
    fails(
        &format!("{head}0,0,0,0,0,0,0,0\n"),
        &[],
        &["row 1", "quaternion"],
    );
    fails(
        &format!("{head}0.2,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n"),
        &[],
        &["row 2", "column `t`", "--sort"],
    );
    fails(
        &format!("{head}0.1,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n"),
        &[],
        &["row 2", "repeats"],
    );
    fails(
        &format!("{head}-1,0,0,0,1,0,0,0\n"),
        &[],
        &["row 1", "column `t`"],
    );
    fails(head, &[], &["no data rows"]);
    fails(
        &format!("{head}0,0,0,0,1,0,0,0\n"),
        &["--object", "cone"],
        &["cone"],
    );
    fails(
        &format!("{head}0,0,0,0,1,0,0,0\n"),
        &["--length-unit", "inch"],
        &["inch"],
    );
    // Cells with white space around the number are read (through the text path).
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("spaced.csv");
    std::fs::write(&src, format!("{head}0, 0.25 ,0,0, 1,0,0,0\n")).expect("write");
    ok(&geomimic(&[
        "ingest",
        "demos",
        &p(&src),
        "--out",
        &p(dir.path()),
    ]));
    let exported = dir.path().join("spaced-out.csv");
    export_poses(&dir.path().join("spaced.mcap"), &exported);
    let rows = parse_rows(&std::fs::read_to_string(&exported).expect("export"));
    assert_eq!(rows[0][0], 0.25);
    // Out of order, but sorted on request.
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("late.csv");
    std::fs::write(
        &src,
        format!("{head}0.2,0.2,0,0,1,0,0,0\n0.1,0.1,0,0,1,0,0,0\n"),
    )
    .expect("write");
    ok(&geomimic(&[
        "ingest",
        "demos",
        &p(&src),
        "--out",
        &p(dir.path()),
        "--sort",
    ]));
}

fn rows_of(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("read");
    let header = text
        .lines()
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    let rows = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    (header, rows)
}

#[test]
fn robot_run_from_a_table_records_pinocchio_poses() {
    let doc = crate::common::read_json(&crate::common::fixture("panda/fk_reference.json"));
    let configs = doc["configurations"].as_array().expect("configurations");
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("run.csv");
    let mut text = String::from("t,q1,q2,q3,q4,q5,q6,q7\n");
    for (k, c) in configs.iter().enumerate() {
        let q: Vec<String> = c["q"]
            .as_array()
            .expect("q")
            .iter()
            .map(|v| v.to_string())
            .collect();
        text.push_str(&format!("{},{}\n", k as f64 * 0.5, q.join(",")));
    }
    std::fs::write(&src, text).expect("write");
    let out = dir.path().join("rec");
    ok(&geomimic(&[
        "ingest",
        "robot",
        &p(&src),
        "--out",
        &p(&out),
        "--task",
        "replay",
    ]));
    let rec = out.join("run.mcap");
    let ee = dir.path().join("ee.csv");
    ok(&geomimic(&[
        "export",
        &p(&rec),
        "--topic",
        "/robot/ee_pose",
        "--out",
        &p(&ee),
    ]));
    let (_, rows) = rows_of(&ee);
    assert_eq!(rows.len(), configs.len());
    for (r, c) in rows.iter().zip(configs) {
        let f = &c["frames"]["panda_hand_tcp"];
        for k in 0..3 {
            assert!((r[1 + k] - f["position"][k].as_f64().expect("x")).abs() < 1e-9);
        }
        // q and -q: compare |<q, q_ref>| = 1.
        let d: f64 = (0..4)
            .map(|k| r[4 + k] * f["quaternion_wxyz"][k].as_f64().expect("q"))
            .sum();
        assert!((d.abs() - 1.0).abs() < 1e-9);
    }
    let js = dir.path().join("js.csv");
    ok(&geomimic(&[
        "export",
        &p(&rec),
        "--topic",
        "/robot/joint_states",
        "--out",
        &p(&js),
    ]));
    let (header, rows) = rows_of(&js);
    assert_eq!(header[1], "panda_joint1");
    assert_eq!(header[7], "panda_joint7");
    for (r, c) in rows.iter().zip(configs) {
        let q: Vec<f64> = c["q"]
            .as_array()
            .expect("q")
            .iter()
            .map(|v| v.as_f64().expect("q"))
            .collect();
        assert_eq!(&r[1..], &q[..]);
    }
    let f = geomimic::store::inspect::inspect(&rec).expect("inspect");
    assert_eq!(f.metadata[0].metadata["kind"], "robot_run");
    assert_eq!(f.attachments[0].name, "panda.urdf");
    assert_eq!(f.channels[1].topic, "/robot/ee_pose");

    // A joint outside its limits names the row and the joint; a missing column names it.
    std::fs::write(
        &src,
        "t,q1,q2,q3,q4,q5,q6,q7\n0,0,0,0,-1,0,1,0\n1,0,0,0,0.5,0,1,0\n",
    )
    .expect("write");
    let o = geomimic(&["ingest", "robot", &p(&src), "--out", &p(&out), "--force"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("row 2") && stderr(&o).contains("panda_joint4"),
        "{}",
        stderr(&o)
    );
    std::fs::write(&src, "t,q1,q2,q3,q4,q5,q6\n0,0,0,0,-1,0,1\n").expect("write");
    let o = geomimic(&["ingest", "robot", &p(&src), "--out", &p(&out), "--force"]);
    assert!(stderr(&o).contains("missing column `q7`"), "{}", stderr(&o));
}

/// A ROS 2 bag written by the `rosbags` Python library, an implementation independent of geomimic
/// (`tests/fixtures/ros2/`, made by the script there), copied into `dir` under its bag name.
fn ros2_bag(dir: &Path, fixture: &str) -> PathBuf {
    let bag = dir.join("bag.mcap");
    std::fs::copy(crate::common::fixture(&format!("ros2/{fixture}")), &bag).expect("copy bag");
    bag
}

#[test]
fn ros2_bags_are_matched_by_joint_name() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = ros2_bag(dir.path(), "joint_states.mcap");
    let out = dir.path().join("rec");
    ok(&geomimic(&["ingest", "robot", &p(&bag), "--out", &p(&out)]));
    let js = dir.path().join("js.csv");
    ok(&geomimic(&[
        "export",
        &p(&out.join("bag.mcap")),
        "--topic",
        "/robot/joint_states",
        "--out",
        &p(&js),
    ]));
    let (header, rows) = rows_of(&js);
    assert_eq!(header.len(), 8);
    assert_eq!(rows.len(), 10);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], 1.0 + 0.01 * k as f64);
        for i in 1..=7 {
            // The script's positions, computed the same way in Python (IEEE doubles).
            let base = match i {
                4 => -2.0,
                6 => 1.5,
                _ => -0.1 * i as f64,
            };
            assert_eq!(r[i], base + 0.001 * k as f64, "joint {i}, message {k}");
        }
    }
    // A joint missing from the messages is named.
    let dir2 = tempfile::tempdir().expect("tempdir");
    let bag = ros2_bag(dir2.path(), "joint_states_without_panda_joint3.mcap");
    let o = geomimic(&[
        "ingest",
        "robot",
        &p(&bag),
        "--out",
        &p(&dir2.path().join("rec")),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("no joint `panda_joint3`") && err.contains("message 1"),
        "{err}"
    );
    assert!(!dir2.path().join("rec/bag.mcap").exists());
}

#[test]
fn marker_tracks_give_the_hand_in_the_object_frame() {
    // Hand-computed cases. Frame 0: object marker at (0, 0, 1), unrotated; hand at (0.1, 0, 1)
    // turned 90 degrees about z: in the object frame (0.1, 0, 0), q = (cos 45, 0, 0, sin 45).
    // Frame 1: object turned 90 degrees about x (y -> z, z -> -y) at (0, 0, 1); hand at
    // (0, 0, 1.1), unrotated: R_x(90)^T (0, 0, 0.1) = (0, 0.1, 0), q = R_x(-90).
    // Frame 2: only the hand (skipped); frame 3: only the object (skipped). Marker 9 is another
    // marker, kept raw.
    let h = std::f64::consts::FRAC_PI_2;
    let text = format!(
        "t,marker_id,tx,ty,tz,rx,ry,rz
0,3,0,0,1,0,0,0
0,7,0.1,0,1,0,0,{h}
0,9,0.5,0.5,2,0,0,0
0.033,3,0,0,1,{h},0,0
0.033,7,0,0,1.1,0,0,0
0.066,7,0,0,1.1,0,0,0
0.1,3,0,0,1,0,0,0
"
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("aruco.csv");
    std::fs::write(&src, &text).expect("write");
    let out = dir.path().join("rec");
    let o = geomimic(&[
        "ingest",
        "markers",
        &p(&src),
        "--hand",
        "7",
        "--object",
        "3",
        "--out",
        &p(&out),
    ]);
    ok(&o);
    assert!(
        stderr(&o).contains(
            "2 camera frames used; skipped 1 without the hand marker, 1 without the object marker"
        ),
        "{}",
        stderr(&o)
    );
    let rec = out.join("aruco.mcap");
    let csv = dir.path().join("hand.csv");
    export_poses(&rec, &csv);
    let (_, rows) = rows_of(&csv);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let expected = [
        [0.0, 0.1, 0.0, 0.0, s, 0.0, 0.0, s],
        [0.033, 0.0, 0.1, 0.0, s, -s, 0.0, 0.0],
    ];
    assert_eq!(rows.len(), 2);
    for (r, e) in rows.iter().zip(expected) {
        for k in 0..8 {
            assert!((r[k] - e[k]).abs() < 1e-12, "{r:?} vs {e:?}");
        }
    }
    assert_eq!(
        topics(&rec),
        ["/markers/3", "/markers/7", "/markers/9", "/demo/ee_pose"]
    );
    let f = geomimic::store::inspect::inspect(&rec).expect("inspect");
    assert_eq!(f.metadata[0].metadata["kind"], "marker_track");

    // A hand offset of 5 cm along the hand marker's z.
    let o = geomimic(&[
        "ingest",
        "markers",
        &p(&src),
        "--hand",
        "7",
        "--object",
        "3",
        "--out",
        &p(&out),
        "--force",
        "--hand-offset",
        "0,0,0.05,1,0,0,0",
    ]);
    ok(&o);
    ok(&geomimic(&[
        "export",
        &p(&rec),
        "--topic",
        "/demo/ee_pose",
        "--out",
        &p(&csv),
        "--force",
    ]));
    let (_, rows) = rows_of(&csv);
    // Frame 0: the hand's z is the object's z, so z = 0.05. Frame 1: R_x(-90) takes the hand's z
    // to the object's y, so y = 0.1 + 0.05.
    assert!(
        (rows[0][3] - 0.05).abs() < 1e-12
            && (rows[1][2] - 0.15).abs() < 1e-12
            && rows[1][3].abs() < 1e-12,
        "{rows:?}"
    );
    // Unknown marker ids are named.
    let o = geomimic(&[
        "ingest",
        "markers",
        &p(&src),
        "--hand",
        "8",
        "--object",
        "3",
        "--out",
        &p(&out),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("hand marker 8 is never seen") && stderr(&o).contains("3, 7, 9"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn truncated_or_foreign_bags_are_rejected_without_output() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("rec");
    // Not MCAP at all.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"SQLite format 3\0 not a bag").expect("write");
    let o = geomimic(&["ingest", "robot", &p(&junk), "--out", &p(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("not an MCAP file"), "{}", stderr(&o));
    // A real bag cut short.
    let bag = ros2_bag(dir.path(), "joint_states.mcap");
    let bytes = std::fs::read(&bag).expect("read");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let o = geomimic(&["ingest", "robot", &p(&cut), "--out", &p(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("damaged") && stderr(&o).contains("offset"),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("cut.mcap").exists() && !out.join("junk.mcap").exists());
}

//! `geomimic ingest demos` and `geomimic export`: round trips to the nanosecond and the bit,
//! frames and units, takes split by a column, and every kind of bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_geomimic"))
        .args(args)
        .output()
        .expect("run geomimic")
}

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

fn time_texts(text: &str) -> Vec<String> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').next().expect("t").to_string())
        .collect()
}

#[test]
fn ingest_then_export_gives_back_the_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("demo.csv");
    std::fs::write(&src, DEMO).expect("write");
    let out = dir.path().join("rec");
    let printed = ok(&run(&[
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
    ok(&run(&[
        "export",
        &p(&rec),
        "--topic",
        "/demo/ee_pose",
        "--out",
        &p(&csv),
    ]));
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
    ok(&run(&[
        "export",
        &p(&rec),
        "--topic",
        "/demo/ee_pose",
        "--out",
        &p(&pq),
    ]));
    let out2 = dir.path().join("rec2");
    ok(&run(&["ingest", "demos", &p(&pq), "--out", &p(&out2)]));
    let csv2 = dir.path().join("back2.csv");
    ok(&run(&[
        "export",
        &p(&out2.join("back.mcap")),
        "--topic",
        "/demo/ee_pose",
        "--out",
        &p(&csv2),
    ]));
    assert_eq!(std::fs::read_to_string(&csv2).expect("read"), back);

    // Provenance.
    let v: serde_json::Value =
        serde_json::from_str(&ok(&run(&["inspect", &p(&rec), "--json"]))).expect("json");
    let meta = &v[0]["metadata"][0];
    assert_eq!(meta["name"], "geomimic.recording");
    assert_eq!(meta["metadata"]["kind"], "demonstration");
    assert_eq!(meta["metadata"]["task"], "grasp");
    assert_eq!(meta["metadata"]["source"], "demo.csv");
    // sha256 of the source, checked against Python's hashlib (an independent implementation).
    let sha = Command::new("python3")
        .args([
            "-c",
            "import hashlib,sys; print(hashlib.sha256(open(sys.argv[1],'rb').read()).hexdigest())",
            &p(&src),
        ])
        .output();
    if let Ok(o) = sha
        && o.status.success()
    {
        assert_eq!(
            meta["metadata"]["source_sha256"],
            String::from_utf8_lossy(&o.stdout).trim()
        );
    }
    let object: serde_json::Value =
        serde_json::from_str(meta["metadata"]["object"].as_str().expect("object")).expect("json");
    assert_eq!(object["primitive"], "cylinder");
    assert_eq!(object["dimensions"]["radius"], 0.0375);

    // Nothing is overwritten without --force.
    let o = run(&["ingest", "demos", &p(&src), "--out", &p(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("already exists"));
    ok(&run(&[
        "ingest",
        "demos",
        &p(&src),
        "--out",
        &p(&out),
        "--force",
    ]));
    let o = run(&[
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
    let printed = ok(&run(&[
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
    ok(&run(&[
        "export",
        &p(&files[0]),
        "--topic",
        "/demo/ee_pose",
        "--out",
        &p(&csv),
    ]));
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
    let v: serde_json::Value =
        serde_json::from_str(&ok(&run(&["inspect", &p(&files[0]), "--json"]))).expect("json");
    let topics: Vec<&str> = v[0]["channels"]
        .as_array()
        .expect("channels")
        .iter()
        .map(|c| c["topic"].as_str().expect("topic"))
        .collect();
    assert!(topics.contains(&"/tf") && topics.contains(&"/demo/ee_pose"));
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
    let r = run(&args);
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
    // Out of order, but sorted on request.
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("late.csv");
    std::fs::write(
        &src,
        format!("{head}0.2,0.2,0,0,1,0,0,0\n0.1,0.1,0,0,1,0,0,0\n"),
    )
    .expect("write");
    ok(&run(&[
        "ingest",
        "demos",
        &p(&src),
        "--out",
        &p(dir.path()),
        "--sort",
    ]));
}

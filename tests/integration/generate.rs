//! `geomimic generate`: deterministic, the committed recordings are up to date, and the
//! demonstrations have the geometry their READMEs promise.

use crate::common::geomimic;
use std::path::{Path, PathBuf};

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    v.sort();
    v
}

/// The poses of a recording: rows of t, x, y, z, qw, qx, qy, qz.
fn poses(rec: &Path, tmp: &Path) -> Vec<Vec<f64>> {
    let csv = tmp.join(format!(
        "{}.csv",
        rec.file_stem().expect("stem").to_string_lossy()
    ));
    let o = geomimic(&[
        "export",
        &rec.display().to_string(),
        "--topic",
        "/demo/ee_pose",
        "--out",
        &csv.display().to_string(),
        "--force",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(&csv)
        .expect("read")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect()
}

/// The gripper's approach axis (its z) of a quaternion (w, x, y, z).
fn approach(q: &[f64]) -> [f64; 3] {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    [
        2.0 * (x * z + w * y),
        2.0 * (y * z - w * x),
        1.0 - 2.0 * (x * x + y * y),
    ]
}

#[test]
fn committed_recordings_are_what_generate_writes() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("recordings");
    let dir = tempfile::tempdir().expect("tempdir");
    let o = geomimic(&[
        "generate",
        "--all",
        "--seed",
        "1",
        "--out",
        &dir.path().display().to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut n = 0;
    for d in [
        "planar-grasp",
        "planar-box-opening",
        "grasp-3d",
        "box-opening-3d",
    ] {
        let fresh = files(&dir.path().join(d));
        let committed = files(&root.join(d));
        assert_eq!(fresh.len(), committed.len(), "{d}");
        for (a, b) in fresh.iter().zip(&committed) {
            assert_eq!(a.file_name(), b.file_name());
            assert!(
                std::fs::read(a).expect("read") == std::fs::read(b).expect("read"),
                "{} differs: run `geomimic generate --all --seed 1 --out recordings --force`",
                b.display()
            );
            n += 1;
        }
    }
    assert_eq!(n, 6 + 1 + 36 + 6);
    // Another seed gives other data; existing files are kept without --force.
    let other = tempfile::tempdir().expect("tempdir");
    let o = geomimic(&[
        "generate",
        "planar-grasp",
        "--seed",
        "2",
        "--out",
        &other.path().display().to_string(),
    ]);
    assert!(o.status.success());
    let a = std::fs::read(other.path().join("planar-grasp/demo-1.mcap")).expect("read");
    assert_ne!(
        a,
        std::fs::read(root.join("planar-grasp/demo-1.mcap")).expect("read")
    );
    let o = geomimic(&[
        "generate",
        "planar-grasp",
        "--seed",
        "2",
        "--out",
        &other.path().display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let o = geomimic(&[
        "generate",
        "conical",
        "--out",
        &other.path().display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown dataset `conical`"));
}

#[test]
fn demonstrations_have_their_geometry() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("recordings");
    let tmp = tempfile::tempdir().expect("tempdir");
    for k in 1..=6 {
        // Chips can: the grasp ends on the can's side (radius 3.75 cm), pointing at the axis.
        let p = poses(
            &root.join(format!("grasp-3d/chips_can-demo-{k}.mcap")),
            tmp.path(),
        );
        let last = p.last().expect("poses");
        let r = last[1].hypot(last[2]);
        assert!((r - 0.0375).abs() < 0.005, "chips can radius {r}");
        let a = approach(&last[4..8]);
        let inward = [-last[1] / r, -last[2] / r, 0.0];
        assert!(a.iter().zip(inward).map(|(x, y)| x * y).sum::<f64>() > 0.99);
        // Baseball: on the ball (radius 3.66 cm), pointing at its centre.
        let p = poses(
            &root.join(format!("grasp-3d/baseball-demo-{k}.mcap")),
            tmp.path(),
        );
        let last = p.last().expect("poses");
        let n = (last[1] * last[1] + last[2] * last[2] + last[3] * last[3]).sqrt();
        assert!((n - 0.0366).abs() < 0.005, "baseball radius {n}");
        let a = approach(&last[4..8]);
        assert!((a[0] * last[1] + a[1] * last[2] + a[2] * last[3]) / n < -0.99);
        // Box opening: at the hinge's radius (0.15 m, from the metadata) from the hinge (the
        // x axis) while the lid turns, which is from 1.7 s (0.3 s pause, 1 s approach, 0.4 s at
        // the edge) to 3.5 s.
        let rec = root.join(format!("box-opening-3d/demo-{k}.mcap"));
        let hinge = geomimic::store::read_take(&rec)
            .expect("take")
            .meta
            .expect("meta")
            .object
            .hinge
            .expect("hinge");
        assert_eq!((hinge.axis, hinge.point), ([1.0, 0.0, 0.0], [0.0; 3]));
        assert!((hinge.radius - 0.15).abs() < 1e-12 && (hinge.opening_deg - 90.0).abs() < 1e-12);
        let p = poses(&rec, tmp.path());
        let opening: Vec<&Vec<f64>> = p.iter().filter(|r| (1.72..3.48).contains(&r[0])).collect();
        assert!(opening.len() > 80);
        for r in &opening {
            assert!(
                (r[2].hypot(r[3]) - hinge.radius).abs() < 0.006,
                "radius {}",
                r[2].hypot(r[3])
            );
        }
        let angle = |r: &Vec<f64>| r[3].atan2(-r[2]).to_degrees();
        let turned = angle(opening[opening.len() - 1]) - angle(opening[0]);
        assert!(turned > 0.9 * hinge.opening_deg, "turned {turned} degrees");
    }
    // The planar datasets lie in the plane and turn about z only.
    for rec in files(&root.join("planar-grasp"))
        .iter()
        .chain(&files(&root.join("planar-box-opening")))
    {
        for r in poses(rec, tmp.path()) {
            assert_eq!(r[3], 0.0);
            assert!(r[5].abs() < 1e-12 && r[6].abs() < 1e-12);
        }
    }
    // Provenance.
    let o = geomimic(&[
        "inspect",
        &root.join("grasp-3d/bowl-demo-1.mcap").display().to_string(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let m = &v[0]["metadata"][0]["metadata"];
    assert_eq!(m["seed"], "1");
    assert_eq!(m["dataset"], "grasp-3d");
    assert_eq!(m["kind"], "demonstration");
    assert!(m["object"].as_str().expect("object").contains("\"bowl\""));
}

/// With the trials' placement `world_T_object = FK(q_home) start^-1` at each take's own first
/// pose, the prismatic objects' grasps land in front of the Panda's home (further from its base:
/// the start lies above the grasp and the hand's x axis points down the face, as the home points
/// it away from the base), and the box's hinge lies beyond the lid's front edge, on the far side
/// of the box from the robot. The earlier data put these grasps under the shoulder and the hinge
/// under the base.
#[test]
fn the_placement_puts_grasps_in_front_of_the_robot_and_the_hinge_beyond_the_lid() {
    use geomimic::coords::Pose3;
    use geomimic::replay::place_object;
    let robot = geomimic::robot::Robot::panda().expect("panda");
    let chain = robot.chain(robot.default_frame()).expect("chain");
    let home = geomimic::control::frame_pose(&chain, &geomimic::robot::PANDA_HOME);
    let root = crate::common::root().join("recordings");
    let ends = |rec: &Path| -> (Pose3, Pose3) {
        let t = geomimic::store::read_take(rec).expect("take");
        let p = t.demo_poses();
        (p[0].pose, p[p.len() - 1].pose)
    };
    for object in ["rubiks_cube", "cracker_box", "pitcher_handle"] {
        for k in 1..=6 {
            let (first, last) = ends(&root.join(format!("grasp-3d/{object}-demo-{k}.mcap")));
            let wo = place_object(&home, &first);
            let grasp = wo.compose(&last).position;
            assert!(
                grasp.x > home.position.x + 0.03,
                "{object}-demo-{k}: grasp at x = {:.3} m, home at {:.3} m",
                grasp.x,
                home.position.x
            );
        }
    }
    for k in 1..=6 {
        let rec = root.join(format!("box-opening-3d/demo-{k}.mcap"));
        let (first, _) = ends(&rec);
        let wo = place_object(&home, &first);
        let hinge = wo.position;
        // The lid's front edge when closed: 0.15 m from the hinge towards -y (object frame).
        let edge = wo.position + wo.orientation * nalgebra::Vector3::new(0.0, -0.15, 0.0);
        assert!(
            hinge.x > edge.x + 0.1,
            "demo-{k}: hinge x {:.3} m, edge x {:.3} m",
            hinge.x,
            edge.x
        );
    }
}

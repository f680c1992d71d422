//! Shared helpers: a seeded generator, synthetic grasp sets, fixture files.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use geomimic::coords::{Pose3, PoseSet};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// The library's seeded generator (SplitMix64): test data are the same on every machine.
pub use geomimic::rng::Rng;

/// A uniformly distributed unit vector in R^n.
pub fn unit(rng: &mut Rng, n: usize) -> Vec<f64> {
    loop {
        let v: Vec<f64> = (0..n).map(|_| rng.normal(1.0)).collect();
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-3 {
            return v.iter().map(|x| x / norm).collect();
        }
    }
}

/// The gripper pointing along the object's -x (approach axis z_g = -e_x, fingers along y).
pub fn pointing_minus_x() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2)
}

/// Side grasps of a can about z: radius `radius` (sd 3% of it), any direction, a habitual height
/// `height` (sd 12% of the radius), pointing at the axis with 3 degrees of noise.
pub fn can_grasps(n: usize, radius: f64, height: f64, seed: u64) -> Vec<Pose3> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let theta = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
            let r = radius * (1.0 + 0.03 * rng.normal(1.0));
            let h = height + 0.12 * radius * rng.normal(1.0);
            let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta)
                * pointing_minus_x()
                * rng.rotation(3f64.to_radians());
            Pose3 {
                position: Vector3::new(r * theta.cos(), r * theta.sin(), h),
                orientation: q,
            }
        })
        .collect()
}

/// The rotation taking e_z to e_x, e_x to e_y and e_y to e_z (a cyclic permutation of axes).
pub fn z_to_x() -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
        nalgebra::Matrix3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0),
    ))
}

/// `poses` rotated (positions and orientations) by `r`.
pub fn rotated(poses: &[Pose3], r: &UnitQuaternion<f64>) -> Vec<Pose3> {
    poses
        .iter()
        .map(|p| Pose3 {
            position: r * p.position,
            orientation: r * p.orientation,
        })
        .collect()
}

/// Grasps on one face of a box: x = `depth` (sd 3 mm), y and z uniform over +-`half`, pointing
/// along -x with 3 degrees of noise.
pub fn box_grasps(n: usize, depth: f64, half: f64, seed: u64) -> Vec<Pose3> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| Pose3 {
            position: Vector3::new(
                depth + 0.003 * rng.normal(1.0),
                rng.uniform(-half, half),
                rng.uniform(-half, half),
            ),
            orientation: pointing_minus_x() * rng.rotation(3f64.to_radians()),
        })
        .collect()
}

/// The spherical frame at the unit vector `i`: the rotation about e_z x i by acos(e_z . i),
/// built here with nalgebra's own rotation-between (an independent construction).
pub fn transported_frame(i: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::z(), i).unwrap_or_else(UnitQuaternion::identity)
}

/// A ball grasped from all around: radius `radius` (sd 3%), directions uniform in azimuth and
/// in colatitude up to 100 degrees (the table hides the bottom), the gripper pointing at the
/// centre with its twist following the frame transported from the pole, 3 degrees of noise.
pub fn ball_grasps(n: usize, radius: f64, seed: u64) -> Vec<Pose3> {
    let mut rng = Rng::new(seed);
    // At the pole, the gripper points down (-z): a half turn about x.
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    (0..n)
        .map(|_| {
            let colat = rng.uniform(0.0, 100f64.to_radians());
            let az = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
            let i = Vector3::new(colat.sin() * az.cos(), colat.sin() * az.sin(), colat.cos());
            let r = radius * (1.0 + 0.03 * rng.normal(1.0));
            Pose3 {
                position: i * r,
                orientation: transported_frame(&i) * down * rng.rotation(3f64.to_radians()),
            }
        })
        .collect()
}

pub fn spatial(p: Vec<Pose3>) -> PoseSet {
    PoseSet::Spatial(p)
}

pub fn quat(w: f64, x: f64, y: f64, z: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

/// A test fixture, `tests/fixtures/<rel>` in the repository (each folder's README says where the
/// data come from and under which licence).
pub fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(rel)
}

/// The Skill of a bundled analysis file (`analyses/<file>`), analysed once per test run into
/// `cell` and shared.
fn analysed(
    cell: &'static std::sync::OnceLock<geomimic::skill::Skill>,
    file: &str,
) -> &'static geomimic::skill::Skill {
    cell.get_or_init(|| {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("analyses")
            .join(file);
        let settings = geomimic::skill::AnalysisSettings::from_file(&path).expect("settings");
        geomimic::skill::analyze(&settings).expect("analysis").0
    })
}

/// The bundled chips can's Skill (`analyses/grasp-3d-chips_can.toml`).
pub fn chips_can_skill() -> &'static geomimic::skill::Skill {
    static SKILL: std::sync::OnceLock<geomimic::skill::Skill> = std::sync::OnceLock::new();
    analysed(&SKILL, "grasp-3d-chips_can.toml")
}

/// The bundled baseball's Skill (`analyses/grasp-3d-baseball.toml`).
pub fn baseball_skill() -> &'static geomimic::skill::Skill {
    static SKILL: std::sync::OnceLock<geomimic::skill::Skill> = std::sync::OnceLock::new();
    analysed(&SKILL, "grasp-3d-baseball.toml")
}

/// The bundled planar grasp's Skill (`analyses/planar-grasp.toml`).
pub fn planar_grasp_skill() -> &'static geomimic::skill::Skill {
    static SKILL: std::sync::OnceLock<geomimic::skill::Skill> = std::sync::OnceLock::new();
    analysed(&SKILL, "planar-grasp.toml")
}

/// The bundled planar lid's Skill (`analyses/planar-box-opening.toml`).
pub fn planar_lid_skill() -> &'static geomimic::skill::Skill {
    static SKILL: std::sync::OnceLock<geomimic::skill::Skill> = std::sync::OnceLock::new();
    analysed(&SKILL, "planar-box-opening.toml")
}

pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("bad JSON {}: {e}", path.display()))
}

/// `|a - b| <= tol * max(1, |a|, |b|)`.
pub fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * 1f64.max(a.abs()).max(b.abs())
}

/// `|a - b| <= tol * max(|a|, |b|)`: relative, for quantities far from 1 (determinants).
pub fn rel_close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs())
}

/// The crate's folder (fixtures, analyses, recordings).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs the `geomimic` binary with `args`, waiting for its output.
pub fn geomimic<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_geomimic"))
        .args(args)
        .output()
        .expect("run geomimic")
}

/// Runs geomimic and returns its standard output; fails the test on a non-zero exit.
pub fn run_ok(args: &[&str]) -> String {
    let o = geomimic(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs geomimic, expecting exit code 1, no panic and each needle in standard error.
pub fn fails(args: &[&str], needles: &[&str]) {
    let o = geomimic(args);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
    for n in needles {
        assert!(e.contains(n), "{args:?}: `{n}` not in {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

/// Every file under `dir`, relative, with its bytes, sorted by path.
pub fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read_dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).expect("prefix").to_path_buf();
                out.push((rel, std::fs::read(&p).expect("read")));
            }
        }
    }
    out.sort();
    out
}

/// The MCAP recording a command wrote into `dir` (`ingest robot --out DIR`).
pub fn the_recording_in(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir)
        .expect("read_dir")
        .map(|e| e.expect("entry").path())
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
        .expect("a recording")
}

/// `f` run in a rayon pool of `threads` threads (the same work on different thread counts gives
/// the same result wherever geomimic says so).
pub fn in_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool")
        .install(f)
}

//! Selection against the vectorised numpy peer (`benches/peer/select_numpy.py`, what a
//! researcher would write instead), whole process against whole process: CSV in, JSON out.
//!
//! `cargo bench --bench select_peer [-- --rounds 10 --poses 100000]`
//!
//! Two sets of 100,000 poses are written to `target/select-peer/`: side grasps of a can and
//! grasps from all around a ball (the conventions' generators). Each round runs
//! `geomimic select FILE --json` and `python3 select_numpy.py FILE metric` one after the
//! other, on the same file, after one warm-up run of each; the table gives the median wall
//! times, their ratio and the largest relative difference of the ten determinants (both
//! criteria, five candidates), which must be below 1e-9. Exit code 1 if it is not, or if the
//! selections differ.
//!
//! numpy runs at full speed: `OPENBLAS_CORETYPE` and `OPENBLAS_L2_SIZE`, which some machines
//! set and which slow a current numpy's OpenBLAS, are removed from the peer's environment
//! alone, and the kernel its OpenBLAS then chooses is printed (threadpoolctl, when installed).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use geomimic::coords::Pose3;
use geomimic::rng::Rng;
use nalgebra::{UnitQuaternion, Vector3};

/// Side grasps of a can: radius 8 cm (sd 3 mm), height 5 cm (sd 1 cm), all around the axis,
/// the gripper pointing at the axis with 3 degrees of noise.
fn can(n: usize, rng: &mut Rng) -> Vec<Pose3> {
    let point = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
    (0..n)
        .map(|_| {
            let theta = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
            let r = 0.08 + rng.normal(0.003);
            let h = 0.05 + rng.normal(0.01);
            Pose3 {
                position: Vector3::new(r * theta.cos(), r * theta.sin(), h),
                orientation: UnitQuaternion::from_axis_angle(
                    &Vector3::z_axis(),
                    theta + std::f64::consts::PI,
                ) * point
                    * rng.rotation(3f64.to_radians()),
            }
        })
        .collect()
}

/// A ball grasped from all around: radius 7 cm (sd 3 %), directions uniform in azimuth and in
/// colatitude up to 100 degrees, the gripper pointing at the centre with its twist following
/// the frame transported from the pole, 3 degrees of noise.
fn ball(n: usize, rng: &mut Rng) -> Vec<Pose3> {
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    (0..n)
        .map(|_| {
            let colat = rng.uniform(0.0, 100f64.to_radians());
            let az = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
            let i = Vector3::new(colat.sin() * az.cos(), colat.sin() * az.sin(), colat.cos());
            let r = 0.07 * (1.0 + 0.03 * rng.normal(1.0));
            let frame = UnitQuaternion::rotation_between(&Vector3::z(), &i)
                .unwrap_or_else(UnitQuaternion::identity);
            Pose3 {
                position: i * r,
                orientation: frame * down * rng.rotation(3f64.to_radians()),
            }
        })
        .collect()
}

fn write_csv(path: &Path, poses: &[Pose3]) {
    use std::fmt::Write as _;
    let mut s = String::from("x,y,z,qw,qx,qy,qz\n");
    for p in poses {
        let q = p.orientation.quaternion();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            p.position.x, p.position.y, p.position.z, q.w, q.i, q.j, q.k
        );
    }
    std::fs::write(path, s).expect("write poses");
}

fn timed(cmd: &mut Command) -> (f64, Vec<u8>) {
    let start = Instant::now();
    let out = cmd.output().expect("run");
    let t = start.elapsed().as_secs_f64();
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    (t, out.stdout)
}

/// Variables that slow a current numpy's OpenBLAS where a machine sets them.
const PEER_UNSET: [&str; 2] = ["OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"];

/// numpy's version and its BLAS: library, version, the kernel chosen (threadpoolctl's
/// `architecture`) and threads.
const NUMPY_INFO: &str = "import numpy\n\
try:\n    import threadpoolctl\n    \
b = [i for i in threadpoolctl.threadpool_info() if i.get('user_api') == 'blas']\n    \
k = ', '.join(f\"{i.get('internal_api')} {i.get('version')} kernel {i.get('architecture')} \
threads {i.get('num_threads')}\" for i in b) or 'no BLAS loaded'\n\
except ImportError:\n    k = 'kernel unknown (pip install threadpoolctl)'\n\
print(f'numpy {numpy.__version__}, {k}')";

/// `python3` with [`PEER_UNSET`] removed from its environment.
fn peer_command() -> Command {
    let mut c = Command::new("python3");
    for var in PEER_UNSET {
        c.env_remove(var);
    }
    c
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `(selected, [(candidate, determinant, metric determinant)])` from either program's JSON.
fn determinants(json: &[u8], ours: bool) -> (String, Vec<(String, f64, f64)>) {
    let v: serde_json::Value = serde_json::from_slice(json).expect("json");
    let mut out = Vec::new();
    if ours {
        for c in v["candidates"].as_array().expect("candidates") {
            let f = c;
            out.push((
                c["name"].as_str().expect("name").to_string(),
                f["determinant"].as_f64().expect("det"),
                f["metric_determinant"].as_f64().expect("metric det"),
            ));
        }
    } else {
        for (name, c) in v["candidates"].as_object().expect("candidates") {
            out.push((
                name.clone(),
                c["determinant"].as_f64().expect("det"),
                c["metric_determinant"].as_f64().expect("metric det"),
            ));
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    (v["selected"].as_str().expect("selected").to_string(), out)
}

fn main() {
    let mut rounds = 10usize;
    let mut n = 100_000usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--rounds" => {
                rounds = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .expect("--rounds N")
            }
            "--poses" => n = args.next().and_then(|v| v.parse().ok()).expect("--poses N"),
            _ => {}
        }
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("target/select-peer");
    std::fs::create_dir_all(&dir).expect("folder");
    let peer = root.join("benches/peer/select_numpy.py");
    let geomimic = env!("CARGO_BIN_EXE_geomimic");
    let numpy = peer_command()
        .args(["-c", NUMPY_INFO])
        .output()
        .expect("python3");
    println!(
        "{n} poses, {rounds} rounds, {}, {} cores",
        String::from_utf8_lossy(&numpy.stdout).trim(),
        std::thread::available_parallelism().map_or(1, |c| c.get())
    );
    for var in PEER_UNSET {
        if let Ok(v) = std::env::var(var) {
            println!("{var}={v} is set here and removed for the peer");
        }
    }
    println!(
        "{:<6} {:>12} {:>12} {:>8} {:>14}  selected",
        "poses", "geomimic s", "numpy s", "ratio", "max rel diff"
    );
    let mut failed = false;
    for (name, make) in [
        ("can", can as fn(usize, &mut Rng) -> Vec<Pose3>),
        ("ball", ball),
    ] {
        let file = dir.join(format!("{name}.csv"));
        write_csv(&file, &make(n, &mut Rng::new(2026)));
        let ours = || {
            let mut c = Command::new(geomimic);
            c.arg("select").arg(&file).arg("--json");
            c
        };
        let theirs = || {
            let mut c = peer_command();
            c.arg(&peer).arg(&file).arg("metric");
            c
        };
        let (_, a) = timed(&mut ours());
        let (_, b) = timed(&mut theirs());
        let (mut ta, mut tb) = (Vec::new(), Vec::new());
        for _ in 0..rounds {
            ta.push(timed(&mut ours()).0);
            tb.push(timed(&mut theirs()).0);
        }
        let (sa, da) = determinants(&a, true);
        let (sb, db) = determinants(&b, false);
        let mut worst: f64 = 0.0;
        for (x, y) in da.iter().zip(&db) {
            assert_eq!(x.0, y.0, "candidates");
            for (p, q) in [(x.1, y.1), (x.2, y.2)] {
                worst = worst.max((p - q).abs() / p.abs().max(q.abs()));
            }
        }
        let (ma, mb) = (median(&mut ta), median(&mut tb));
        println!(
            "{name:<6} {ma:>12.3} {mb:>12.3} {:>8.1} {worst:>14.1e}  {sa} / {sb}",
            mb / ma
        );
        if worst > 1e-9 || sa != sb {
            failed = true;
        }
    }
    std::process::exit(i32::from(failed));
}

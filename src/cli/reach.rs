//! `geomimic reach --system NAME|all --target x,y,z,qw,qx,qy,qz [--starts 10] [--seed N]
//! [--duration 2] [--dt 0.01] [--q 1,1,1,1,1,1]... [--r 0.01] [--out DIR] [--json]`: point-mass
//! reaching on the candidate systems' manifolds (paper Sec. 4.2, Fig. 4-5).

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use geomimic::control::{ReachSettings, reach};
use geomimic::coords::{Pose3, System};
use geomimic::rng::Rng;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::Serialize;

/// Arguments of `geomimic reach`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A 3-D candidate system (cartesian, cylindrical-x, cylindrical-y, cylindrical-z,
    /// spherical) or `all`.
    #[arg(long, default_value = "all")]
    system: String,
    /// The target pose x,y,z,qw,qx,qy,qz (metres, unit quaternion; normalised).
    #[arg(
        long,
        required = true,
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    target: Vec<f64>,
    /// Number of random starts.
    #[arg(long, default_value_t = 10)]
    starts: usize,
    /// Seed of the starts.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Half-width of the box around the target in which starts are drawn (m); their
    /// orientations are the target's turned by up to 60 degrees (sd 30).
    #[arg(long, default_value_t = 0.3)]
    spread: f64,
    /// Duration (s).
    #[arg(long, default_value_t = ReachSettings::default().duration)]
    duration: f64,
    /// Time step (s).
    #[arg(long, default_value_t = ReachSettings::default().dt)]
    dt: f64,
    /// Diagonal of the final precision, 6 values (position coordinates of the system, then
    /// orientation). Repeat for several weightings (paper Fig. 5).
    #[arg(long, allow_hyphen_values = true)]
    q: Vec<String>,
    /// Control weight: R = r I.
    #[arg(long, default_value_t = ReachSettings::default().r)]
    r: f64,
    /// Write the figure `reaching.svg`/`.png` into this folder.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite an existing figure.
    #[arg(long)]
    force: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Report<'a> {
    system: &'static str,
    dt: f64,
    steps: usize,
    q: &'a [f64],
    r: f64,
    target: [f64; 7],
    trajectories: Vec<Vec<[f64; 7]>>,
}

fn seven(p: &Pose3) -> [f64; 7] {
    let (t, q) = (p.position, p.orientation);
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

fn parse_q(text: &str) -> anyhow::Result<Vec<f64>> {
    text.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .with_context(|| format!("--q {text}: `{v}` is not a number"))
        })
        .collect()
}

fn target_pose(v: &[f64]) -> anyhow::Result<Pose3> {
    anyhow::ensure!(
        v.len() == 7,
        "--target needs 7 values x,y,z,qw,qx,qy,qz, got {}",
        v.len()
    );
    anyhow::ensure!(
        v.iter().all(|x| x.is_finite()),
        "--target has a non-finite value"
    );
    let q = Quaternion::new(v[3], v[4], v[5], v[6]);
    anyhow::ensure!(
        q.norm() > 1e-9,
        "--target: the quaternion (qw, qx, qy, qz) is zero"
    );
    Ok(Pose3 {
        position: Vector3::new(v[0], v[1], v[2]),
        orientation: UnitQuaternion::from_quaternion(q),
    })
}

/// Seeded starts: positions uniform in the box `target +- spread`, orientations the target's
/// turned by a random rotation (sd 30 degrees, at most 60); redrawn where any system cannot
/// represent them.
fn starts(target: &Pose3, n: usize, spread: f64, seed: u64, systems: &[System]) -> Vec<Pose3> {
    let mut rng = Rng::new(seed);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let d = Vector3::from_fn(|_, _| rng.uniform(-spread, spread));
        let turn = loop {
            let r = rng.rotation(30f64.to_radians());
            if r.angle() <= 60f64.to_radians() {
                break r;
            }
        };
        let p = Pose3 {
            position: target.position + d,
            orientation: target.orientation * turn,
        };
        if systems.iter().all(|s| s.encode3(&p).is_ok()) {
            out.push(p);
        }
    }
    out
}

/// Runs `geomimic reach`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let systems: Vec<System> = if args.system == "all" {
        System::candidates(geomimic::coords::Dimension::Spatial).to_vec()
    } else {
        let s: System = args.system.parse()?;
        anyhow::ensure!(
            s.applies_to(geomimic::coords::Dimension::Spatial),
            "--system {}: reaching is for 3-D systems (cartesian, cylindrical-x, cylindrical-y, cylindrical-z, spherical)",
            args.system
        );
        vec![s]
    };
    let target = target_pose(&args.target)?;
    for s in &systems {
        s.encode3(&target)
            .with_context(|| format!("--target in `{}`", s.name()))?;
    }
    anyhow::ensure!(args.starts >= 1, "--starts must be at least 1");
    anyhow::ensure!(
        args.spread.is_finite() && args.spread > 0.0,
        "--spread must be positive, got {}",
        args.spread
    );
    let weights: Vec<Vec<f64>> = if args.q.is_empty() {
        vec![ReachSettings::default().q]
    } else {
        args.q
            .iter()
            .map(|q| parse_q(q))
            .collect::<anyhow::Result<_>>()?
    };
    let settings: Vec<ReachSettings> = weights
        .into_iter()
        .map(|q| ReachSettings {
            dt: args.dt,
            duration: args.duration,
            q,
            r: args.r,
        })
        .collect();
    for s in &settings {
        s.validate()?;
    }
    let figure = args.out.as_ref().map(|d| d.join("reaching.svg"));
    if let Some(f) = &figure {
        anyhow::ensure!(
            args.force || !(f.exists() || f.with_extension("png").exists()),
            "{}: already exists (use --force to overwrite)",
            f.display()
        );
    }
    let from = starts(&target, args.starts, args.spread, args.seed, &systems);
    // Row-major: one row per weighting, one column per system.
    let mut runs = Vec::with_capacity(settings.len() * systems.len());
    for s in &settings {
        for &system in &systems {
            let trajectories = from
                .iter()
                .map(|x0| reach(system, x0, &target, s).map(|m| m.poses))
                .collect::<geomimic::Result<Vec<_>>>()
                .with_context(|| format!("reaching in `{}`", system.name()))?;
            runs.push((system, s, trajectories));
        }
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        let reports: Vec<Report<'_>> = runs
            .iter()
            .map(|(system, s, t)| Report {
                system: system.name(),
                dt: s.dt,
                steps: s.steps(),
                q: &s.q,
                r: s.r,
                target: seven(&target),
                trajectories: t.iter().map(|p| p.iter().map(seven).collect()).collect(),
            })
            .collect();
        if reports.len() == 1 {
            serde_json::to_writer_pretty(&mut out, &reports[0])?;
        } else {
            serde_json::to_writer_pretty(&mut out, &reports)?;
        }
        writeln!(out)?;
    } else {
        writeln!(
            out,
            "{} starts, {} steps of {} s, r = {}",
            from.len(),
            settings[0].steps(),
            args.dt,
            args.r
        )?;
        writeln!(
            out,
            "{:<15} {:<28} {:>16} {:>16}",
            "system", "q", "final error (m)", "final error (deg)"
        )?;
        for (system, s, t) in &runs {
            let n = t.len() as f64;
            let (mut dp, mut da) = (0.0, 0.0);
            for traj in t {
                if let Some(end) = traj.last() {
                    dp += (end.position - target.position).norm() / n;
                    da += end.orientation.angle_to(&target.orientation).to_degrees() / n;
                }
            }
            let q: Vec<String> = s.q.iter().map(|v| v.to_string()).collect();
            writeln!(
                out,
                "{:<15} {:<28} {:>16.4} {:>16.2}",
                system.name(),
                q.join(","),
                dp,
                da
            )?;
        }
    }
    if let Some(dir) = &args.out {
        let panels: Vec<geomimic::report::ReachPanel<'_>> = runs
            .iter()
            .map(|(system, s, t)| geomimic::report::ReachPanel {
                system: *system,
                q: &s.q,
                trajectories: t,
            })
            .collect();
        let files = geomimic::report::write_reaching_figure(dir, &target, &panels, settings.len())?;
        if !args.json {
            for f in files {
                writeln!(out, "{}", f.display())?;
            }
        }
    }
    Ok(())
}

//! `geomimic reach --system NAME|all --target x,y,z,qw,qx,qy,qz [--starts 10] [--seed N]
//! [--duration 2] [--dt 0.01] [--q 1,1,1,1,1,1]... [--r 0.01] [--out DIR] [--json]`: point-mass
//! reaching on the candidate systems' manifolds (paper Sec. 4.2, Fig. 4-5).

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use geomimic::control::ReachSettings;
use geomimic::coords::{Dimension, Pose3, System};
use geomimic::jobs::reach::ReachStudy;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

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

/// Runs `geomimic reach`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let systems: Vec<System> = if args.system == "all" {
        System::candidates(Dimension::Spatial).to_vec()
    } else {
        vec![args.system.parse()?]
    };
    let weights: Vec<Vec<f64>> = if args.q.is_empty() {
        vec![ReachSettings::default().q]
    } else {
        args.q
            .iter()
            .map(|q| parse_q(q))
            .collect::<anyhow::Result<_>>()?
    };
    let study = ReachStudy {
        systems,
        target: target_pose(&args.target)?,
        starts: args.starts,
        seed: args.seed,
        spread: args.spread,
        weightings: weights
            .into_iter()
            .map(|q| ReachSettings {
                dt: args.dt,
                duration: args.duration,
                q,
                r: args.r,
            })
            .collect(),
    };
    let flags = [
        "system", "target", "starts", "spread", "q", "dt", "duration", "r",
    ];
    let outcome = geomimic::jobs::reach::run(&study, args.out.as_deref(), args.force)
        .map_err(|e| super::as_flag(e, &flags))?;
    let mut out = std::io::stdout().lock();
    if args.json {
        out.write_all(&outcome.to_json()?)?;
        writeln!(out)?;
        return Ok(());
    }
    writeln!(
        out,
        "{} starts, {} steps of {} s, r = {}",
        outcome.starts.len(),
        study.weightings[0].steps(),
        args.dt,
        args.r
    )?;
    writeln!(
        out,
        "{:<15} {:<28} {:>16} {:>16}",
        "system", "q", "final error (m)", "final error (deg)"
    )?;
    for run in &outcome.runs {
        let (dp, da) = run.mean_final_error(&outcome.target);
        let q: Vec<String> = run.settings.q.iter().map(|v| v.to_string()).collect();
        writeln!(
            out,
            "{:<15} {:<28} {:>16.4} {:>16.2}",
            run.system.name(),
            q.join(","),
            dp,
            da
        )?;
    }
    for f in &outcome.figures {
        writeln!(out, "{}", f.display())?;
    }
    Ok(())
}

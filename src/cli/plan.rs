//! `geomimic plan ANALYSIS --strategy NAME [--q0 q1,...] [--knots 100] [--r 1e-3] [--json]
//! [--out FILE] [--force]`: the open-loop kinematic iLQR plan of a skill (paper App. A.6-A.7).

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use geomimic::control::{IlqrProblem, IlqrSettings, Track, frame_pose, solve_ilqr};
use geomimic::replay::place_object;

use geomimic::skill::Strategy;
use geomimic::skill::json::pose_seven;
use geomimic::store::write_file_atomic;
use serde::Serialize;

/// Arguments of `geomimic plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// An analysis file (`analyses/*.toml`, analysed first) or a stored `analysis.json`.
    analysis: PathBuf,
    /// `optimal` or a candidate system (cartesian, cylindrical-z, ...).
    #[arg(long, default_value = "optimal")]
    strategy: String,
    /// Start configuration (default: the robot's home); the object is placed so that the
    /// start is the mean of the demonstrations' first poses.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q0: Option<Vec<f64>>,
    /// Number of knots over the mean demonstration duration.
    #[arg(long, default_value_t = 100)]
    knots: usize,
    /// Control weight per joint (R = r I).
    #[arg(long, default_value_t = 1e-3)]
    r: f64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Write the JSON plan to this file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite `--out`.
    #[arg(long)]
    force: bool,
}

#[derive(Serialize)]
struct KnotReport {
    t: f64,
    phase: f64,
    q: Vec<f64>,
    u: Vec<f64>,
    system: &'static str,
    reference_pose: [f64; 7],
    precision: Vec<Vec<f64>>,
}

#[derive(Serialize)]
struct PlanReport {
    strategy: &'static str,
    frame: String,
    dt: f64,
    #[serde(rename = "world_T_object")]
    world_t_object: [f64; 7],
    r: Vec<f64>,
    knots: Vec<KnotReport>,
    tracking_cost: f64,
    effort_cost: f64,
    barrier_cost: f64,
    cost: f64,
    history: Vec<f64>,
    iterations: usize,
    status: geomimic::control::IlqrStatus,
}

/// Runs `geomimic plan`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let strategy: Strategy = args
        .strategy
        .parse()
        .with_context(|| format!("--strategy {}", args.strategy))?;
    anyhow::ensure!(
        args.knots >= 2,
        "--knots must be at least 2, got {}",
        args.knots
    );
    anyhow::ensure!(
        args.r.is_finite() && args.r > 0.0,
        "--r must be positive, got {}",
        args.r
    );
    if let Some(out) = &args.out {
        anyhow::ensure!(
            args.force || !out.exists(),
            "{}: already exists (use --force to overwrite)",
            out.display()
        );
    }
    let skill = super::load_skill(&args.analysis)?;
    let (robot, home) = geomimic::jobs::robot_for(&skill)?;
    let frame = robot.default_frame().to_string();
    let chain = robot.chain(&frame)?;
    let q0 = args.q0.clone().unwrap_or(home);
    chain.check(&q0).context("--q0")?;
    // The object placed so that the start configuration holds the demonstrations' mean start.
    let world_t_object = place_object(&frame_pose(&chain, &q0), &skill.start_pose);
    let dt = skill.duration / (args.knots - 1) as f64;
    let phases: Vec<f64> = (0..args.knots)
        .map(|k| k as f64 / (args.knots - 1) as f64)
        .collect();
    let track = Track::from_skill_at(&skill, strategy, &phases)?;
    let problem = IlqrProblem {
        chain: &chain,
        track: &track,
        world_t_object,
        dt,
        r: vec![args.r; chain.dof()],
        q0,
    };
    let result = solve_ilqr(&problem, &IlqrSettings::default())?;
    let mut knot_reports = Vec::with_capacity(track.knots.len());
    for (k, knot) in track.knots.iter().enumerate() {
        let reference_pose = knot
            .system
            .decode_lifted(skill.dimension, knot.point.as_slice())?;
        knot_reports.push(KnotReport {
            t: k as f64 * dt,
            phase: knot.phase,
            q: result.q[k].iter().copied().collect(),
            u: result
                .u
                .get(k)
                .map_or_else(|| vec![0.0; chain.dof()], |u| u.iter().copied().collect()),
            system: knot.system.name(),
            reference_pose: pose_seven(&reference_pose),
            precision: knot
                .precision
                .row_iter()
                .map(|r| r.iter().copied().collect())
                .collect(),
        });
    }
    let report = PlanReport {
        strategy: strategy.name(),
        frame,
        dt,
        world_t_object: pose_seven(&world_t_object),
        r: problem.r.clone(),
        knots: knot_reports,
        tracking_cost: result.tracking_cost,
        effort_cost: result.effort_cost,
        barrier_cost: result.barrier_cost,
        cost: result.cost,
        history: result.history.clone(),
        iterations: result.iterations,
        status: result.status,
    };
    let json = serde_json::to_vec_pretty(&report)?;
    if let Some(out) = &args.out {
        write_file_atomic(out, &json, args.force)?;
    }
    let mut o = std::io::stdout().lock();
    if args.json {
        o.write_all(&json)?;
        writeln!(o)?;
    } else {
        let last = track.knots.len() - 1;
        let end = problem.object_pose(result.q[last].as_slice());
        let residual: Vec<String> = track
            .residual(&track.knots[last], &end)
            .map(|e| e.iter().map(|v| format!("{v:.4}")).collect())
            .unwrap_or_default();
        writeln!(
            o,
            "{}: strategy `{}`, {} knots of {:.4} s, {} iterations ({:?})",
            skill.name,
            strategy.name(),
            args.knots,
            dt,
            result.iterations,
            result.status
        )?;
        writeln!(
            o,
            "cost {:.6e} (tracking {:.6e}, effort {:.6e}, barrier {:.6e})",
            result.cost, result.tracking_cost, result.effort_cost, result.barrier_cost
        )?;
        writeln!(
            o,
            "final residual in `{}` (tangent coordinates): [{}]",
            track.knots[last].system.name(),
            residual.join(", ")
        )?;
        if let Some(out) = &args.out {
            writeln!(o, "{}", out.display())?;
        }
    }
    Ok(())
}

//! `geomimic plan ANALYSIS --strategy NAME [--q0 q1,...] [--knots 100] [--r 1e-3] [--json]
//! [--out FILE] [--force]`: the open-loop kinematic iLQR plan of a skill (paper App. A.6-A.7).

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use geomimic::jobs::plan::{PlanSettings, plan};
use geomimic::skill::Strategy;
use geomimic::store::write_file_atomic;

/// Arguments of `geomimic plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// An analysis file (`analyses/*.toml`, analysed first) or a stored `analysis.json`.
    analysis: PathBuf,
    /// `optimal` or a candidate system (cartesian, cylindrical-z, ...).
    #[arg(long, default_value_t = PlanSettings::default().strategy.name().to_string())]
    strategy: String,
    /// Start configuration (default: the robot's home); the object is placed so that the
    /// start is the mean of the demonstrations' first poses.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q0: Option<Vec<f64>>,
    /// Number of knots over the mean demonstration duration.
    #[arg(long, default_value_t = PlanSettings::default().knots)]
    knots: usize,
    /// Control weight per joint (R = r I).
    #[arg(long, default_value_t = PlanSettings::default().r)]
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

/// Runs `geomimic plan`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(out) = &args.out {
        geomimic::jobs::refuse_existing([out.as_path()], args.force)?;
    }
    let settings = PlanSettings {
        strategy: args
            .strategy
            .parse::<Strategy>()
            .with_context(|| format!("--strategy {}", args.strategy))?,
        q0: args.q0.clone(),
        knots: args.knots,
        r: args.r,
    };
    settings
        .validate()
        .map_err(|e| super::as_flag(e, &["knots", "r"]))?;
    let skill = super::load_skill(&args.analysis)?;
    let plan = plan(&skill, &settings).map_err(|e| match e {
        geomimic::Error::Robot(_) if args.q0.is_some() => anyhow::Error::new(e).context("--q0"),
        e => e.into(),
    })?;
    let json = plan.to_json()?;
    if let Some(out) = &args.out {
        write_file_atomic(out, &json, args.force)?;
    }
    let mut o = std::io::stdout().lock();
    if args.json {
        o.write_all(&json)?;
        writeln!(o)?;
        return Ok(());
    }
    let residual: Vec<String> = plan
        .final_residual
        .iter()
        .map(|v| format!("{v:.4}"))
        .collect();
    writeln!(
        o,
        "{}: strategy `{}`, {} knots of {:.4} s, {} iterations ({:?})",
        skill.name,
        plan.strategy.name(),
        plan.knots.len(),
        plan.dt,
        plan.iterations,
        plan.status
    )?;
    writeln!(
        o,
        "cost {:.6e} (tracking {:.6e}, effort {:.6e}, barrier {:.6e})",
        plan.cost, plan.tracking_cost, plan.effort_cost, plan.barrier_cost
    )?;
    writeln!(
        o,
        "final residual in `{}` (tangent coordinates): [{}]",
        plan.final_system,
        residual.join(", ")
    )?;
    if let Some(out) = &args.out {
        writeln!(o, "{}", out.display())?;
    }
    Ok(())
}

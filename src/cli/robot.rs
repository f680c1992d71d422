//! `geomimic robot fk|info`: forward kinematics and the description of a robot.

use std::io::Write;
use std::path::PathBuf;

use geomimic::jobs::robot::{describe, forward_kinematics};
use geomimic::robot::Robot;

/// Arguments of `geomimic robot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Forward kinematics and geometric Jacobian of a frame.
    Fk(FkArgs),
    /// Joints (kinds, limits) and frames of the robot.
    Info(InfoArgs),
}

#[derive(Debug, clap::Args)]
struct FkArgs {
    /// Joint values, comma-separated, in the chain's joint order (rad or m).
    #[arg(long, value_delimiter = ',', required = true)]
    q: Vec<f64>,
    /// The frame (link); default `panda_hand_tcp` where the robot has it.
    #[arg(long)]
    frame: Option<String>,
    /// A URDF file instead of the built-in Panda.
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct InfoArgs {
    /// A URDF file instead of the built-in Panda.
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Runs `geomimic robot`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match args.command {
        Command::Fk(a) => {
            let robot = Robot::from_urdf_or_panda(a.urdf.as_deref())?;
            let report = forward_kinematics(&robot, a.frame.as_deref(), &a.q)?;
            if a.json {
                serde_json::to_writer_pretty(&mut out, &report)?;
                writeln!(out)?;
            } else {
                writeln!(out, "frame        {}", report.frame)?;
                writeln!(out, "position     {:?}", report.position)?;
                writeln!(out, "orientation  {:?}  (w, x, y, z)", report.orientation)?;
                writeln!(out, "rotation")?;
                for row in report.rotation {
                    writeln!(out, "  {:>10.6} {:>10.6} {:>10.6}", row[0], row[1], row[2])?;
                }
                writeln!(out, "jacobian (linear rows first, world axes)")?;
                for row in &report.jacobian {
                    let cells: Vec<String> = row.iter().map(|v| format!("{v:>9.5}")).collect();
                    writeln!(out, "  {}", cells.join(" "))?;
                }
            }
        }
        Command::Info(a) => {
            let report = describe(&Robot::from_urdf_or_panda(a.urdf.as_deref())?);
            if a.json {
                serde_json::to_writer_pretty(&mut out, &report)?;
                writeln!(out)?;
            } else {
                writeln!(
                    out,
                    "robot `{}`, root `{}`, default frame `{}`",
                    report.name, report.root, report.default_frame
                )?;
                writeln!(
                    out,
                    "{:<24} {:<10} {:>9} {:>9} {:>9}",
                    "joint", "kind", "lower", "upper", "velocity"
                )?;
                for j in &report.joints {
                    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
                    let kind = if j.mimic {
                        "mimic".to_string()
                    } else {
                        j.kind.to_string()
                    };
                    writeln!(
                        out,
                        "{:<24} {:<10} {:>9} {:>9} {:>9.3}",
                        j.name,
                        kind,
                        f(j.lower),
                        f(j.upper),
                        j.velocity
                    )?;
                }
                writeln!(out, "frames (movable joints from the root):")?;
                for fr in &report.frames {
                    writeln!(out, "  {:<24} {}", fr.name, fr.dof)?;
                }
            }
        }
    }
    Ok(())
}

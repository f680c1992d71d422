//! `geomimic robot fk|info`: forward kinematics and the description of a robot.

use std::io::Write;
use std::path::PathBuf;

use geomimic::robot::Robot;
use serde::Serialize;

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

fn load(urdf: &Option<PathBuf>) -> geomimic::Result<Robot> {
    match urdf {
        Some(p) => Robot::from_urdf_file(p),
        None => Robot::panda(),
    }
}

#[derive(Serialize)]
struct FkReport<'a> {
    frame: &'a str,
    joints: Vec<&'a str>,
    q: &'a [f64],
    position: [f64; 3],
    orientation: [f64; 4],
    rotation: [[f64; 3]; 3],
    jacobian: Vec<Vec<f64>>,
}

#[derive(Serialize)]
struct JointReport<'a> {
    name: &'a str,
    kind: &'static str,
    parent: &'a str,
    child: &'a str,
    lower: Option<f64>,
    upper: Option<f64>,
    velocity: f64,
    mimic: bool,
}

#[derive(Serialize)]
struct FrameReport<'a> {
    name: &'a str,
    dof: usize,
}

#[derive(Serialize)]
struct InfoReport<'a> {
    name: &'a str,
    root: &'a str,
    default_frame: &'a str,
    joints: Vec<JointReport<'a>>,
    frames: Vec<FrameReport<'a>>,
}

/// Runs `geomimic robot`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match args.command {
        Command::Fk(a) => {
            let robot = load(&a.urdf)?;
            let frame = a
                .frame
                .clone()
                .unwrap_or_else(|| robot.default_frame().to_string());
            let chain = robot.chain(&frame)?;
            let state = chain.forward(&a.q, true)?;
            let o = state.orientation();
            let r = &state.rotation;
            let jac = state.jacobian.as_ref().map_or_else(Vec::new, |j| {
                (0..6).map(|i| j.row(i).iter().copied().collect()).collect()
            });
            let report = FkReport {
                frame: &frame,
                joints: chain.joint_names(),
                q: &a.q,
                position: [state.position.x, state.position.y, state.position.z],
                orientation: [o.w, o.i, o.j, o.k],
                rotation: [0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]),
                jacobian: jac,
            };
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
            let robot = load(&a.urdf)?;
            let report = InfoReport {
                name: &robot.name,
                root: &robot.root,
                default_frame: robot.default_frame(),
                joints: robot
                    .joints
                    .iter()
                    .map(|j| JointReport {
                        name: &j.name,
                        kind: j.urdf_type(),
                        parent: &j.parent,
                        child: &j.child,
                        lower: j.limits.as_ref().map(|r| r.start),
                        upper: j.limits.as_ref().map(|r| r.end),
                        velocity: j.velocity,
                        mimic: j.mimic,
                    })
                    .collect(),
                frames: robot
                    .links
                    .iter()
                    .map(|l| FrameReport {
                        name: l,
                        dof: robot.chain(l).map_or(0, |c| c.dof()),
                    })
                    .collect(),
            };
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

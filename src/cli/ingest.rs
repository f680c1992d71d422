//! `geomimic ingest demos ...`: tables of demonstrations into recordings.

use std::path::PathBuf;

use anyhow::Context;
use geomimic::coords::Pose3;
use geomimic::ingest::{
    DemoFrame, DemoOptions, LengthUnit, MarkerOptions, RobotOptions, ingest_demos, ingest_markers,
    ingest_robot,
};
use geomimic::object::ObjectSpec;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Arguments of `geomimic ingest`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Demonstrations: CSV or Parquet with columns t,x,y,z,qw,qx,qy,qz.
    Demos(DemoArgs),
    /// ArUco marker tracks: t,marker_id,tx,ty,tz,rx,ry,rz (camera frame, rvec axis-angle).
    Markers(MarkerArgs),
    /// A robot run: CSV/Parquet t,q1..qN[,dq1..dqN], or a ROS 2 bag (.mcap) of JointState.
    Robot(RobotArgs),
}

#[derive(Debug, clap::Args)]
struct MarkerArgs {
    /// The track table.
    file: PathBuf,
    /// The hand's marker id.
    #[arg(long)]
    hand: u32,
    /// The object's marker id.
    #[arg(long)]
    object: u32,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// The end effector in the hand marker's frame, x,y,z,qw,qx,qy,qz.
    #[arg(long, value_delimiter = ',')]
    hand_offset: Option<Vec<f64>>,
    /// The task.
    #[arg(long, default_value = "")]
    task: String,
    /// The object: PRIMITIVE[:NAME=VALUE,...].
    #[arg(long = "object-spec")]
    object_spec: Option<String>,
    /// Overwrite an existing recording.
    #[arg(long)]
    force: bool,
}

#[derive(Debug, clap::Args)]
struct RobotArgs {
    /// The run: a table or a ROS 2 bag in MCAP.
    file: PathBuf,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// A URDF file instead of the built-in Panda.
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// The frame recorded on /robot/ee_pose (default: the robot's default frame).
    #[arg(long)]
    frame: Option<String>,
    /// The JointState topic of a bag, when it has several.
    #[arg(long)]
    topic: Option<String>,
    /// The task.
    #[arg(long, default_value = "")]
    task: String,
    /// The object: PRIMITIVE[:NAME=VALUE,...].
    #[arg(long)]
    object: Option<String>,
    /// Sort a table by time instead of rejecting times that go backwards.
    #[arg(long)]
    sort: bool,
    /// Overwrite an existing recording.
    #[arg(long)]
    force: bool,
}

#[derive(Debug, clap::Args)]
struct DemoArgs {
    /// Tables of demonstrations.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// The task, e.g. `grasp`.
    #[arg(long, default_value = "")]
    task: String,
    /// The object: PRIMITIVE[:NAME=VALUE,...], e.g. `cylinder:radius=0.0375,height=0.23`.
    #[arg(long, default_value = "none")]
    object: String,
    /// A column whose values split each file into takes.
    #[arg(long)]
    demo_column: Option<String>,
    /// Frame of the poses: `object`, or `world` with --object-pose.
    #[arg(long, default_value = "object")]
    frame: String,
    /// The object's pose in the world, x,y,z,qw,qx,qy,qz (with --frame world).
    #[arg(long, value_delimiter = ',')]
    object_pose: Option<Vec<f64>>,
    /// Unit of the position columns: m, cm or mm.
    #[arg(long, default_value = "m")]
    length_unit: String,
    /// Sort each take by time instead of rejecting times that go backwards.
    #[arg(long)]
    sort: bool,
    /// Overwrite existing recordings.
    #[arg(long)]
    force: bool,
}

fn object_pose(v: &[f64]) -> anyhow::Result<Pose3> {
    anyhow::ensure!(
        v.len() == 7 && v.iter().all(|x| x.is_finite()),
        "a pose takes 7 finite numbers x,y,z,qw,qx,qy,qz, got {}",
        v.len()
    );
    let q = Quaternion::new(v[3], v[4], v[5], v[6]);
    anyhow::ensure!(q.norm() > 1e-12, "zero quaternion in a pose");
    Ok(Pose3 {
        position: Vector3::new(v[0], v[1], v[2]),
        orientation: UnitQuaternion::from_quaternion(q),
    })
}

/// Runs `geomimic ingest`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Demos(a) => {
            let frame = match (a.frame.as_str(), &a.object_pose) {
                ("object", None) => DemoFrame::Object,
                ("world", Some(p)) => DemoFrame::World(object_pose(p).context("--object-pose")?),
                ("world", None) => anyhow::bail!("--frame world needs --object-pose"),
                ("object", Some(_)) => anyhow::bail!("--object-pose goes with --frame world"),
                (other, _) => anyhow::bail!("--frame `{other}` is neither `object` nor `world`"),
            };
            let opts = DemoOptions {
                task: a.task.clone(),
                object: a.object.parse::<ObjectSpec>()?,
                demo_column: a.demo_column.clone(),
                frame,
                length_unit: a.length_unit.parse::<LengthUnit>()?,
                sort: a.sort,
                force: a.force,
            };
            for f in &a.files {
                let written = ingest_demos(f, &a.out, &opts)
                    .with_context(|| format!("ingesting {}", f.display()))?;
                for w in written {
                    println!("{}", w.display());
                }
            }
        }
        Command::Markers(a) => {
            let hand_offset = match &a.hand_offset {
                Some(v) => object_pose(v).context("--hand-offset")?,
                None => Pose3 {
                    position: Vector3::zeros(),
                    orientation: UnitQuaternion::identity(),
                },
            };
            let opts = MarkerOptions {
                hand: a.hand,
                object: a.object,
                hand_offset,
                task: a.task.clone(),
                object_spec: a
                    .object_spec
                    .as_deref()
                    .map(str::parse::<ObjectSpec>)
                    .transpose()?,
                force: a.force,
            };
            let r = ingest_markers(&a.file, &a.out, &opts)
                .with_context(|| format!("ingesting {}", a.file.display()))?;
            println!("{}", r.file.display());
            eprintln!(
                "{} camera frames used; skipped {} without the hand marker, {} without the object marker",
                r.frames_used, r.missing_hand, r.missing_object
            );
        }
        Command::Robot(a) => {
            let opts = RobotOptions {
                urdf: a.urdf.clone(),
                frame: a.frame.clone(),
                topic: a.topic.clone(),
                task: a.task.clone(),
                object: a
                    .object
                    .as_deref()
                    .map(str::parse::<ObjectSpec>)
                    .transpose()?,
                sort: a.sort,
                force: a.force,
            };
            let written = ingest_robot(&a.file, &a.out, &opts)
                .with_context(|| format!("ingesting {}", a.file.display()))?;
            println!("{}", written.display());
        }
    }
    Ok(())
}

//! `geomimic export FILE --topic T --out F.csv|F.parquet [--force]`, or
//! `geomimic export FILE --ros2 OUT.mcap [--force]` (the whole recording as a ROS 2 bag).

use std::path::PathBuf;

/// Arguments of `geomimic export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A recording.
    file: PathBuf,
    /// The topic, e.g. `/demo/ee_pose` or `/robot/joint_states`.
    #[arg(long, required_unless_present = "ros2", conflicts_with = "ros2")]
    topic: Option<String>,
    /// The table to write (.csv or .parquet).
    #[arg(long, required_unless_present = "ros2", conflicts_with = "ros2")]
    out: Option<PathBuf>,
    /// Write the whole recording as a ROS 2 bag (rosbag2 MCAP, CDR messages of standard
    /// types) to this file instead.
    #[arg(long, value_name = "OUT.mcap")]
    ros2: Option<PathBuf>,
    /// Overwrite an existing output.
    #[arg(long)]
    force: bool,
}

/// Runs `geomimic export`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(out) = &args.ros2 {
        let bag = geomimic::store::ros2::write_ros2_bag(&args.file, out, args.force)?;
        let total: usize = bag.messages.values().sum();
        eprintln!("{}: {total} messages", out.display());
        for (topic, n) in &bag.messages {
            eprintln!("  {topic}: {n}");
        }
        if bag.skipped > 0 {
            eprintln!(
                "  ({} messages without a standard ROS 2 type left out)",
                bag.skipped
            );
        }
        return Ok(());
    }
    let (Some(topic), Some(out)) = (&args.topic, &args.out) else {
        anyhow::bail!("--topic and --out are needed without --ros2");
    };
    let n = geomimic::ingest::export(&args.file, topic, out, args.force)?;
    eprintln!("{}: {n} rows", out.display());
    Ok(())
}

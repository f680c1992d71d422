//! `geomimic guide ANALYSIS ANALYSIS... [--placements SPEC|--seed N] [--operator SPEC]
//! [--lookahead 0.05] [--threshold 0.15] [--trials 20] [--record first:N] [--out DIR] [--force]
//! [--json]`: shared control with adaptive virtual guides (paper Sec. 5.6, Fig. 19), each trial
//! with the guides and without (fully compliant), written as robot runs, tables and a figure.

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use geomimic::jobs::guide::{GuideJob, GuideOutcome, guide};
use geomimic::replay::TrialSettings;
use geomimic::replay::sweep::Record;
use geomimic::shared_control::{GuideSettings, OperatorSpec};
use nalgebra::Vector3;

/// Arguments of `geomimic guide`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Two or more analysis files (`analyses/*.toml`, analysed first) or stored
    /// `analysis.json` files of 3-D skills; one object each.
    #[arg(required = true)]
    analyses: Vec<PathBuf>,
    /// The objects' positions in the robot's frame, `x,y,z;x,y,z;...` (m), one per analysis;
    /// their orientation is the one that puts home at the skill's start. Default: seeded.
    #[arg(long, allow_hyphen_values = true)]
    placements: Option<String>,
    /// Seed of the placements and of the trials (trial k draws from its own stream).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The simulated operator, `key=value,...` (keys: stiffness, damping, speed, heading_deg,
    /// noise, noise_time, spread_deg, switch); `default` for the defaults.
    #[arg(long, default_value = "default", allow_hyphen_values = true)]
    operator: String,
    /// The guide's gains are those this far ahead of the estimated phase.
    #[arg(long, default_value_t = GuideSettings::default().lookahead)]
    lookahead: f64,
    /// Beyond this distance (m) from every reference the arm is fully compliant.
    #[arg(long, default_value_t = GuideSettings::default().threshold)]
    threshold: f64,
    /// Trials (each also runs without the guides).
    #[arg(long, default_value_t = 20)]
    trials: usize,
    /// Which trials are written to `runs/`: `all`, `first:N` or `none`.
    #[arg(long, default_value_t = Record::default(), value_parser = super::parse_with::<Record>)]
    record: Record,
    /// The controllers' settings, as for `replay --settings`.
    #[arg(long)]
    settings: Option<PathBuf>,
    /// The bundle folder. Default `reports/guide-<name>-<name>...`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite existing tables, runs and figures.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    live: super::LiveArgs,
}

/// `x,y,z;x,y,z;...`: the objects' positions.
fn parse_placements(spec: &str) -> anyhow::Result<Vec<Vector3<f64>>> {
    spec.split(';')
        .map(str::trim)
        .enumerate()
        .map(|(i, item)| {
            let v: Vec<f64> = item
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    anyhow::anyhow!("--placements: object {}: `{item}` is not x,y,z", i + 1)
                })?;
            anyhow::ensure!(
                v.len() == 3 && v.iter().all(|x| x.is_finite()),
                "--placements: object {}: `{item}` is not three finite numbers x,y,z",
                i + 1
            );
            Ok(Vector3::new(v[0], v[1], v[2]))
        })
        .collect()
}

/// Runs `geomimic guide`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let operator: OperatorSpec = args
        .operator
        .parse()
        .with_context(|| format!("--operator {}", args.operator))?;
    let trial = match &args.settings {
        Some(p) => TrialSettings::from_file(p)?,
        None => TrialSettings::default(),
    };
    let job = GuideJob {
        analyses: args.analyses,
        placements: args
            .placements
            .as_deref()
            .map(parse_placements)
            .transpose()?,
        seed: args.seed,
        operator,
        settings: GuideSettings {
            lookahead: args.lookahead,
            threshold: args.threshold,
            trial,
            ..GuideSettings::default()
        },
        trials: args.trials,
        record: args.record,
        out: args.out,
        force: args.force,
        live: args.live.viewer()?,
    };
    let progress = super::progress::Progress::new("guide");
    let outcome = guide(&job, &progress)
        .map_err(|e| super::as_flag(e, &["trials", "placements", "lookahead", "threshold"]))?;
    progress.finish();
    let mut o = std::io::stdout().lock();
    if args.json {
        o.write_all(&outcome.summary.to_json()?)?;
    } else {
        o.write_all(text(&outcome).as_bytes())?;
    }
    Ok(())
}

/// The summary as printed, and the files to open.
fn text(outcome: &GuideOutcome) -> String {
    let s = &outcome.summary;
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "guide: {} trials, seed {}, objects {}",
        s.trials,
        s.setup.seed,
        s.setup
            .objects
            .iter()
            .map(|x| format!(
                "{} at ({:.3}, {:.3}, {:.3})",
                x.frame, x.position[0], x.position[1], x.position[2]
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        o,
        "success: guided {}/{}, compliant {}/{}; effort {:.1} N s guided, {:.1} N s compliant",
        s.guided_successes,
        s.trials,
        s.compliant_successes,
        s.trials,
        s.mean_guided_effort_ns,
        s.mean_compliant_effort_ns
    );
    if let Some(share) = s.mean_intention_share {
        let _ = writeln!(
            o,
            "intention: {:.1} % of the time after the first 20 % of each approach{}",
            100.0 * share,
            s.largest_switch_delay_s
                .map(|d| format!(", switches recognised within {d:.2} s"))
                .unwrap_or_default()
        );
    }
    for st in &s.stiffness {
        let _ = writeln!(
            o,
            "stiffness {} {}: {:.2} N/cm",
            st.object, st.direction, st.newton_per_cm
        );
    }
    for (f, p) in &s.pointing_error_deg {
        let _ = writeln!(
            o,
            "pointing {f}: {p:.1} deg off the axis after a 30 deg turn"
        );
    }
    for f in outcome.files() {
        let _ = writeln!(o, "{}", f.display());
    }
    o
}

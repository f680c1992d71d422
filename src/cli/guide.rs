//! `geomimic guide ANALYSIS ANALYSIS... [--placements SPEC|--seed N] [--operator SPEC]
//! [--lookahead 0.05] [--threshold 0.15] [--trials 20] [--record first:N] [--out DIR] [--force]
//! [--json]`: shared control with adaptive virtual guides (paper Sec. 5.6, Fig. 19), each trial
//! with the guides and without (fully compliant), written as robot runs, tables and a figure.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use geomimic::coords::Pose3;
use geomimic::replay::TrialSettings;
use geomimic::replay::guide::{
    GuideObject, GuideRun, GuideSettings, OperatorSpec, Stiffness, check_placements, place_objects,
    plan_operator, probe_stiffness, run_guided_trial,
};
use geomimic::replay::record::{GuideInfo, write_guide_run};
use geomimic::replay::sweep::{Record, trial_seed};
use geomimic::rng::Rng;
use geomimic::robot::{PANDA_HOME, Robot};
use geomimic::skill::Skill;
use geomimic::store::write_file_atomic;
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::Serialize;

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
}

/// One trial's outcome with and without the guides.
#[derive(Serialize)]
struct TrialSummary {
    trial: usize,
    goals: Vec<String>,
    guided_success: bool,
    compliant_success: bool,
    guided_effort_ns: f64,
    compliant_effort_ns: f64,
    intention_share: Option<f64>,
    switch_delay_s: Option<f64>,
    guided_reason: String,
    compliant_reason: String,
}

/// `--json`.
#[derive(Serialize)]
struct Summary {
    objects: Vec<ObjectSummary>,
    seed: u64,
    operator: OperatorSpec,
    lookahead: f64,
    threshold: f64,
    trials: usize,
    guided_successes: usize,
    compliant_successes: usize,
    mean_guided_effort_ns: f64,
    mean_compliant_effort_ns: f64,
    mean_intention_share: Option<f64>,
    largest_switch_delay_s: Option<f64>,
    stiffness: Vec<Stiffness>,
    pointing_error_deg: Vec<(String, f64)>,
    per_trial: Vec<TrialSummary>,
}

#[derive(Serialize)]
struct ObjectSummary {
    frame: String,
    analysis: String,
    position: [f64; 3],
}

/// `x,y,z;x,y,z;...`.
fn parse_placements(spec: &str, bases: &[Pose3]) -> anyhow::Result<Vec<Pose3>> {
    let items: Vec<&str> = spec.split(';').map(str::trim).collect();
    anyhow::ensure!(
        items.len() == bases.len(),
        "--placements: {} positions for {} analyses",
        items.len(),
        bases.len()
    );
    items
        .iter()
        .zip(bases)
        .enumerate()
        .map(|(i, (item, base))| {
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
            Ok(Pose3 {
                position: Vector3::new(v[0], v[1], v[2]),
                orientation: base.orientation,
            })
        })
        .collect()
}

/// The objects' frame names: the skills' object names, numbered where they repeat.
fn frames(skills: &[&Skill]) -> Vec<String> {
    let names: Vec<String> = skills
        .iter()
        .map(|s| {
            if s.object.name.is_empty() {
                s.name.clone()
            } else {
                s.object.name.clone()
            }
        })
        .collect();
    names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            if names.iter().filter(|m| *m == n).count() > 1 {
                format!("{n}-{}", i + 1)
            } else {
                n.clone()
            }
        })
        .collect()
}

/// Runs `geomimic guide`.
pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.analyses.len() >= 2,
        "guide needs two or more analyses (one object each), got {}",
        args.analyses.len()
    );
    anyhow::ensure!(args.trials >= 1, "--trials must be at least 1, got 0");
    let operator: OperatorSpec = args
        .operator
        .parse()
        .with_context(|| format!("--operator {}", args.operator))?;
    let trial = match &args.settings {
        Some(p) => TrialSettings::from_file(p)?,
        None => TrialSettings::default(),
    };
    let settings = GuideSettings {
        lookahead: args.lookahead,
        threshold: args.threshold,
        trial,
        ..GuideSettings::default()
    };
    settings.validate()?;
    let loaded: Vec<Skill> = args
        .analyses
        .iter()
        .map(|p| super::load_skill(p).with_context(|| p.display().to_string()))
        .collect::<anyhow::Result<_>>()?;
    let skills: Vec<&Skill> = loaded.iter().collect();
    if let Some(s) = skills.iter().find(|s| s.dimension != 3) {
        anyhow::bail!(
            "`{}` is planar; guided trials run on the Panda (3-D skills)",
            s.name
        );
    }
    let robot = Robot::panda()?;
    let chain = robot.chain(robot.default_frame())?;
    let home = PANDA_HOME.to_vec();
    let placed = match &args.placements {
        Some(spec) => {
            let home_pose = geomimic::control::frame_pose(&chain, &home);
            let bases: Vec<Pose3> = skills
                .iter()
                .map(|s| geomimic::replay::place_object(&home_pose, &s.start_pose))
                .collect();
            let placed = parse_placements(spec, &bases)?;
            check_placements(&skills, &placed, &home_pose.position, &settings)
                .context("--placements")?;
            placed
        }
        None => place_objects(&skills, &chain, &home, &settings, &mut Rng::new(args.seed))?,
    };
    let objects: Vec<GuideObject<'_>> = skills
        .iter()
        .zip(&placed)
        .map(|(s, wo)| GuideObject::new(s, *wo, &settings))
        .collect::<geomimic::Result<_>>()?;
    let frames = frames(&skills);
    let start = geomimic::control::frame_pose(&chain, &home).position;
    let names: Vec<String> = skills.iter().map(|s| s.name.clone()).collect();
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("reports").join(format!("guide-{}", names.join("-"))));
    let outputs = [
        dir.join("tables/guide.csv"),
        dir.join("tables/stiffness.csv"),
        dir.join("runs"),
        dir.join("figures/guide.svg"),
        dir.join("guide.json"),
        dir.join("guide.rrd"),
        dir.join("index.html"),
    ];
    if !args.force {
        for p in &outputs {
            anyhow::ensure!(
                !p.exists(),
                "{}: already exists (use --force to overwrite)",
                p.display()
            );
        }
    } else if dir.join("runs").exists() {
        std::fs::remove_dir_all(dir.join("runs"))
            .with_context(|| format!("removing {}", dir.join("runs").display()))?;
    }
    use geomimic::jobs::Progress as _;
    let progress = super::progress::Progress::with_total("guide", args.trials);
    let runs: Vec<(GuideRun, GuideRun)> = (0..args.trials)
        .into_par_iter()
        .map(|k| -> anyhow::Result<(GuideRun, GuideRun)> {
            let mut rng = Rng::new(trial_seed(args.seed, k));
            let plan = plan_operator(&objects, &start, &operator, k, &mut rng)?;
            let guided =
                run_guided_trial(&objects, &chain, &home, &settings, &operator, &plan, true)?;
            let free =
                run_guided_trial(&objects, &chain, &home, &settings, &operator, &plan, false)?;
            progress.step("trials");
            Ok((guided, free))
        })
        .collect::<anyhow::Result<_>>()?;
    progress.finish();
    // Runs.
    for (k, (guided, free)) in runs.iter().enumerate() {
        if !args.record.includes(k) {
            continue;
        }
        for (run, sub) in [(guided, "guided"), (free, "compliant")] {
            let path = dir.join(format!("runs/{sub}/trial-{k}.mcap"));
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("creating {}", parent.display()))?;
            }
            let info = GuideInfo {
                frames: &frames,
                analyses: &names,
                trial: k,
                seed: trial_seed(args.seed, k),
            };
            write_guide_run(&path, &objects, &robot, &chain, &info, run, args.force)?;
        }
    }
    // The guides' stiffness near the end of each reference, where the grasp is shaped.
    let mut stiffness = Vec::new();
    let mut pointing = Vec::new();
    for (o, f) in objects.iter().zip(&frames) {
        let (s, p) = probe_stiffness(o, 0.9, &settings)?;
        stiffness.extend(s);
        if let Some(p) = p {
            pointing.push((f.clone(), p));
        }
    }
    let per_trial: Vec<TrialSummary> = runs
        .iter()
        .enumerate()
        .map(|(k, (g, f))| TrialSummary {
            trial: k,
            goals: g
                .plan
                .goals
                .iter()
                .map(|x| frames[x.object].clone())
                .collect(),
            guided_success: g.verdict.success,
            compliant_success: f.verdict.success,
            guided_effort_ns: g.effort,
            compliant_effort_ns: f.effort,
            intention_share: g.intention_share(),
            switch_delay_s: g.switch_delay(),
            guided_reason: g.verdict.reason.clone(),
            compliant_reason: f.verdict.reason.clone(),
        })
        .collect();
    let tables = dir.join("tables");
    std::fs::create_dir_all(&tables).with_context(|| format!("creating {}", tables.display()))?;
    write_file_atomic(
        &tables.join("guide.csv"),
        guide_csv(&per_trial).as_bytes(),
        args.force,
    )?;
    write_file_atomic(
        &tables.join("stiffness.csv"),
        stiffness_csv(&stiffness, &pointing).as_bytes(),
        args.force,
    )?;
    let figures = geomimic::report::write_guide_figure(
        &dir.join("figures"),
        &objects,
        &frames,
        &runs,
        &stiffness,
    )?;
    let n = per_trial.len() as f64;
    let shares: Vec<f64> = per_trial.iter().filter_map(|t| t.intention_share).collect();
    let summary = Summary {
        objects: frames
            .iter()
            .zip(&names)
            .zip(&placed)
            .map(|((f, a), p)| ObjectSummary {
                frame: f.clone(),
                analysis: a.clone(),
                position: [p.position.x, p.position.y, p.position.z],
            })
            .collect(),
        seed: args.seed,
        operator,
        lookahead: args.lookahead,
        threshold: args.threshold,
        trials: args.trials,
        guided_successes: per_trial.iter().filter(|t| t.guided_success).count(),
        compliant_successes: per_trial.iter().filter(|t| t.compliant_success).count(),
        mean_guided_effort_ns: per_trial.iter().map(|t| t.guided_effort_ns).sum::<f64>() / n,
        mean_compliant_effort_ns: per_trial.iter().map(|t| t.compliant_effort_ns).sum::<f64>() / n,
        mean_intention_share: (!shares.is_empty())
            .then(|| shares.iter().sum::<f64>() / shares.len() as f64),
        largest_switch_delay_s: per_trial
            .iter()
            .filter_map(|t| t.switch_delay_s)
            .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.max(d)))),
        stiffness,
        pointing_error_deg: pointing,
        per_trial,
    };
    let mut json = serde_json::to_vec_pretty(&summary)?;
    json.push(b'\n');
    write_file_atomic(&dir.join("guide.json"), &json, args.force)?;
    // The Rerun recording of the recorded trials, and the page.
    let recorded: Vec<(String, &GuideRun)> = runs
        .iter()
        .enumerate()
        .filter(|(k, _)| args.record.includes(*k))
        .flat_map(|(k, (g, f))| [(format!("guided/{k}"), g), (format!("compliant/{k}"), f)])
        .collect();
    let rrd = dir.join("guide.rrd");
    let bytes = geomimic::report::rrd::guide_recording(&rrd, &objects, &frames, &robot, &recorded)?;
    write_file_atomic(&rrd, &bytes, args.force)?;
    let svg = std::fs::read_to_string(dir.join("figures/guide.svg"))
        .with_context(|| format!("reading {}", dir.join("figures/guide.svg").display()))?;
    let mut files: Vec<String> = recorded
        .iter()
        .map(|(label, _)| {
            let (kind, k) = label.split_once('/').unwrap_or((label.as_str(), ""));
            format!("runs/{kind}/trial-{k}.mcap")
        })
        .collect();
    files.extend(
        [
            "guide.rrd",
            "guide.json",
            "tables/guide.csv",
            "tables/stiffness.csv",
            "figures/guide.png",
        ]
        .map(String::from),
    );
    let page = geomimic::report::guide_page(
        &format!("Shared control: {}", frames.join(", ")),
        &facts(&summary),
        &svg,
        &[
            ("Trials", &guide_csv(&summary.per_trial)),
            (
                "Stiffness of the guides",
                &stiffness_csv(&summary.stiffness, &summary.pointing_error_deg),
            ),
        ],
        &files,
    );
    write_file_atomic(&dir.join("index.html"), page.as_bytes(), args.force)?;
    let mut o = std::io::stdout().lock();
    if args.json {
        o.write_all(&json)?;
    } else {
        o.write_all(text(&summary, &dir, &figures).as_bytes())?;
    }
    Ok(())
}

/// `tables/guide.csv`: one row per trial.
fn guide_csv(rows: &[TrialSummary]) -> String {
    use std::fmt::Write as _;
    let opt = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
    let mut s = String::from(
        "trial,goals,guided_success,compliant_success,guided_effort_ns,compliant_effort_ns,\
         intention_share,switch_delay_s,guided_reason,compliant_reason\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},\"{}\",\"{}\"",
            r.trial,
            r.goals.join(">"),
            r.guided_success,
            r.compliant_success,
            r.guided_effort_ns,
            r.compliant_effort_ns,
            opt(r.intention_share),
            opt(r.switch_delay_s),
            r.guided_reason.replace('"', "\"\""),
            r.compliant_reason.replace('"', "\"\""),
        );
    }
    s
}

/// `tables/stiffness.csv`: the guides' stiffness per direction, and the pointing error.
fn stiffness_csv(rows: &[Stiffness], pointing: &[(String, f64)]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("object,phase,direction,newton_per_cm\n");
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{}",
            r.object, r.phase, r.direction, r.newton_per_cm
        );
    }
    for (f, p) in pointing {
        let _ = writeln!(s, "{f},,pointing_error_deg_after_30deg_turn,{p}");
    }
    s
}

/// The page's summary lines.
fn facts(s: &Summary) -> Vec<(String, String)> {
    let mut f = vec![
        (
            "Objects".to_string(),
            s.objects
                .iter()
                .map(|x| {
                    format!(
                        "{} ({}) at ({:.3}, {:.3}, {:.3}) m",
                        x.frame, x.analysis, x.position[0], x.position[1], x.position[2]
                    )
                })
                .collect::<Vec<_>>()
                .join("; "),
        ),
        (
            "Trials".into(),
            format!(
                "{}, seed {}, lookahead {}, threshold {} m",
                s.trials, s.seed, s.lookahead, s.threshold
            ),
        ),
        (
            "Operator".into(),
            serde_json::to_string(&s.operator).unwrap_or_default(),
        ),
        (
            "Success".into(),
            format!(
                "with the guides {}/{}, without {}/{}",
                s.guided_successes, s.trials, s.compliant_successes, s.trials
            ),
        ),
        (
            "Operator's effort".into(),
            format!(
                "{:.1} N s with the guides, {:.1} N s without (mean integral of |f| dt)",
                s.mean_guided_effort_ns, s.mean_compliant_effort_ns
            ),
        ),
    ];
    if let Some(share) = s.mean_intention_share {
        f.push((
            "Intention".into(),
            format!(
                "the recognised object is the operator's {:.1} % of the time after the first \
                 20 % of each approach{}",
                100.0 * share,
                s.largest_switch_delay_s
                    .map(|d| format!("; switches recognised within {d:.2} s"))
                    .unwrap_or_default()
            ),
        ));
    }
    f
}

fn text(s: &Summary, dir: &Path, figures: &[PathBuf]) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "guide: {} trials, seed {}, objects {}",
        s.trials,
        s.seed,
        s.objects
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
    let _ = writeln!(o, "{}", dir.join("index.html").display());
    let _ = writeln!(o, "{}", dir.join("guide.rrd").display());
    let _ = writeln!(o, "{}", dir.join("tables/guide.csv").display());
    let _ = writeln!(o, "{}", dir.join("tables/stiffness.csv").display());
    for f in figures {
        let _ = writeln!(o, "{}", f.display());
    }
    o
}

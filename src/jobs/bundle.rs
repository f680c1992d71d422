//! The main job (`geomimic run`): for each analysis, analyse its recordings, replay every
//! strategy and write the bundle `reports/<name>/` (DESIGN "Report bundles"); then
//! `reports/index.html` over every bundle.
//!
//! A bundle is built in a hidden folder beside its final place and moved there when complete,
//! so an interrupted run leaves the previous bundle as it was.

use crate::error::{Error, Result, SettingsError};
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::Progress;
use super::replay::{Outputs, SweepOutcome, sweep_into};
use crate::coords::{Dimension, System};
use crate::metrics::{self, Metrics, Provenance, TimingParts, Timings, TrialMetrics};
use crate::replay::sweep::{Controller, Record, SweepPlan, strategies};
use crate::replay::{Placement, TrialSettings};
use crate::report::bundle as pages;
use crate::skill::{AnalysisSettings, Skill, TakeData, analyze_takes};
use crate::store::write_file_atomic;

/// What `geomimic run` runs.
#[derive(Debug, Clone)]
pub struct BundleJob {
    /// Analysis files; none means every `analyses/*.toml`, in name order.
    pub analyses: Vec<PathBuf>,
    /// Trials per strategy.
    pub trials: usize,
    /// The sweep's seed.
    pub seed: u64,
    /// The controller.
    pub controller: Controller,
    /// Which trials are written to `runs/`.
    pub record: Record,
    /// The controllers' settings file (TOML); the defaults without one.
    pub settings: Option<PathBuf>,
    /// The placement, overriding the settings'.
    pub placement: Option<Placement>,
    /// The reports folder.
    pub out: PathBuf,
    /// Replace existing bundles.
    pub force: bool,
    /// No figures and no `.rrd` (a committed regression baseline).
    pub lean: bool,
    /// The command as typed, for the provenance.
    pub command: String,
    /// Stream each bundle's recording to this viewer while its trials run.
    pub live: Option<crate::report::rrd::LiveViewer>,
    /// Also write each recorded run as a ROS 2 bag (`ros2/` beside `runs/`).
    pub ros2: bool,
}

/// One bundle written by [`run`].
#[derive(Debug, Clone)]
pub struct BundleOutcome {
    /// The analysis.
    pub name: String,
    /// The bundle's folder.
    pub dir: PathBuf,
    /// Its `metrics.json`: the stages' systems and the success counts.
    pub metrics: Metrics,
}

/// What [`run`] wrote.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The bundles, in the order of the analyses.
    pub bundles: Vec<BundleOutcome>,
    /// `reports/index.html`.
    pub index: PathBuf,
}

/// Runs `geomimic run`. Every check (the analyses, their names, existing bundles without
/// `force`) comes before anything runs.
pub fn run(job: &BundleJob, progress: &dyn Progress) -> Result<RunOutcome> {
    if job.trials == 0 {
        return Err(SettingsError::Invalid {
            field: "trials",
            reason: "must be at least 1, got 0".into(),
        }
        .into());
    }
    let files = if job.analyses.is_empty() {
        default_analyses(Path::new("analyses"))?
    } else {
        job.analyses.clone()
    };
    let mut list = Vec::new();
    for f in &files {
        let s = AnalysisSettings::from_file(f)?;
        s.validate().map_err(|source| Error::InAnalysis {
            name: s.name.clone(),
            file: Some(f.clone()),
            source: Box::new(source),
        })?;
        list.push((f.clone(), s));
    }
    let mut names: Vec<&str> = list.iter().map(|(_, s)| s.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(Error::DuplicateAnalysis {
            name: w[0].to_string(),
        });
    }
    let dests: Vec<PathBuf> = list.iter().map(|(_, s)| job.out.join(&s.name)).collect();
    super::refuse_existing(dests.iter().map(PathBuf::as_path), job.force)?;
    let mut settings = match &job.settings {
        Some(p) => TrialSettings::from_file(p)?,
        None => TrialSettings::default(),
    };
    if let Some(p) = job.placement {
        settings.placement = p;
    }
    super::create_dir(&job.out)?;
    let mut total = 0;
    for (_, s) in &list {
        total += steps(s, job.trials)?;
    }
    progress.begin(total);
    let bundles = build_all(job, &list, &settings, progress)?;
    let index = super::report::write_reports_index(&job.out)?;
    Ok(RunOutcome { bundles, index })
}

/// The analyses in `dir` (`*.toml`), sorted by file name.
fn default_analyses(dir: &Path) -> Result<Vec<PathBuf>> {
    let io = |source| Error::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut list = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io)? {
        let p = e.map_err(io)?.path();
        if p.extension().is_some_and(|e| e == "toml") {
            list.push(p);
        }
    }
    list.sort();
    if list.is_empty() {
        return Err(Error::NoAnalyses {
            dir: dir.to_path_buf(),
        });
    }
    Ok(list)
}

/// The progress steps of one analysis: one for the analysis, one per trial of each strategy
/// (optimal and every candidate of the recordings' dimension, read from the first recording's
/// metadata).
fn steps(s: &AnalysisSettings, trials: usize) -> Result<usize> {
    let recordings = crate::store::expand_recordings(&s.recordings)?;
    let dimension = match recordings.first() {
        Some(f) => crate::store::read_take(f)?
            .meta
            .map_or(Dimension::Spatial, |m| m.dimension()),
        None => Dimension::Spatial,
    };
    let systems = s
        .candidates
        .as_ref()
        .map_or(System::candidates(dimension).len(), Vec::len);
    Ok(1 + (systems + 1) * trials)
}

/// A bundle whose analysis and trials are done, in its hidden staging folder: what is left is
/// its recording, metrics and pages ([`finish`]).
struct Staged<'a> {
    file: &'a Path,
    settings: &'a AnalysisSettings,
    staging: PathBuf,
    skill: Skill,
    takes: Vec<TakeData>,
    hashes: Vec<metrics::RecordingHash>,
    sweep: SweepOutcome,
    /// The figures and tables written so far, sorted.
    files: Vec<PathBuf>,
    read_and_analyse: f64,
    analyze_s: f64,
    sweep_s: f64,
}

/// Builds the bundles of `list` in order. Each bundle's recording, metrics and pages
/// ([`finish`], single-threaded) are written on a thread of their own while the next bundle's
/// analysis and trials run, so that both cores stay busy; at most one bundle waits to be
/// finished. The first error in the order of `list` is returned, and no half-built bundle is
/// left behind.
fn build_all(
    job: &BundleJob,
    list: &[(PathBuf, AnalysisSettings)],
    settings: &TrialSettings,
    progress: &dyn Progress,
) -> Result<Vec<BundleOutcome>> {
    std::thread::scope(|scope| {
        let mut bundles = Vec::with_capacity(list.len());
        let mut pending = None;
        for (file, s) in list {
            let staged = stage(job, file, s, settings, progress);
            if let Some(finishing) = pending.take() {
                match joined(finishing) {
                    Ok(b) => bundles.push(b),
                    Err(e) => {
                        if let Ok(st) = staged {
                            // Its folder is of no use without the run.
                            let _ = std::fs::remove_dir_all(&st.staging);
                        }
                        return Err(e);
                    }
                }
            }
            let staged = staged?;
            pending = Some(scope.spawn(move || finish(job, staged)));
        }
        if let Some(finishing) = pending {
            bundles.push(joined(finishing)?);
        }
        Ok(bundles)
    })
}

/// The outcome of a finishing thread; its panic, if any, goes on in this thread.
fn joined<T>(handle: std::thread::ScopedJoinHandle<'_, T>) -> T {
    handle
        .join()
        .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
}

/// The error of building `s`'s bundle, with the analysis named; the half-built bundle at
/// `staging` is removed (it is of no use; the error is what matters).
fn failed(file: &Path, s: &AnalysisSettings, staging: &Path, source: Error) -> Error {
    let _ = std::fs::remove_dir_all(staging);
    Error::InAnalysis {
        name: s.name.clone(),
        file: Some(file.to_path_buf()),
        source: Box::new(source),
    }
}

/// The first part of one analysis' bundle, in a hidden folder beside its place: the analysis,
/// its outputs and the trials with their tables and figures.
fn stage<'a>(
    job: &BundleJob,
    file: &'a Path,
    s: &'a AnalysisSettings,
    settings: &TrialSettings,
    progress: &dyn Progress,
) -> Result<Staged<'a>> {
    progress.step(&s.name);
    let staging = crate::store::temporary(&job.out.join(&s.name));
    super::remove(&staging)?;
    super::create_dir(&staging)?;
    analyse_and_replay(job, file, s, settings, staging.clone(), progress)
        .map_err(|source| failed(file, s, &staging, source))
}

/// The last part of a bundle ([`finish_in`]), then the swap: the old bundle goes only once the
/// new one is in place.
fn finish(job: &BundleJob, staged: Staged<'_>) -> Result<BundleOutcome> {
    let (file, s, staging) = (staged.file, staged.settings, staged.staging.clone());
    let metrics = finish_in(job, staged).map_err(|source| failed(file, s, &staging, source))?;
    let dest = job.out.join(&s.name);
    let old = job
        .out
        .join(format!(".{}.{}.old", s.name, std::process::id()));
    let rename = |from: &Path, to: &Path| {
        std::fs::rename(from, to).map_err(|source| Error::Io {
            path: from.to_path_buf(),
            source,
        })
    };
    if dest.exists() {
        rename(&dest, &old)?;
    }
    rename(&staging, &dest)?;
    super::remove(&old)?;
    Ok(BundleOutcome {
        name: s.name.clone(),
        dir: dest,
        metrics,
    })
}

/// Analyses `s`'s recordings and runs its trials into `dir`: analysis, tables, sweep and
/// figures.
fn analyse_and_replay<'a>(
    job: &BundleJob,
    file: &'a Path,
    s: &'a AnalysisSettings,
    settings: &TrialSettings,
    dir: PathBuf,
    progress: &dyn Progress,
) -> Result<Staged<'a>> {
    let t0 = Instant::now();
    let recordings = crate::store::expand_recordings(&s.recordings)?;
    let takes = recordings
        .iter()
        .map(|f| TakeData::read(f))
        .collect::<Result<Vec<_>>>()?;
    let skill = analyze_takes(s, &takes)?;
    let live = job
        .live
        .as_ref()
        .map(|v| v.bundle(&skill, &takes))
        .transpose()?;
    let hashes = metrics::recording_hashes(&recordings)?;
    let read_and_analyse = t0.elapsed().as_secs_f64();
    let mut files = write_analysis(job, &dir, &skill, &takes)?;
    let analyze_s = t0.elapsed().as_secs_f64();

    let t1 = Instant::now();
    let plan = SweepPlan {
        strategies: strategies(&skill, "all")?,
        trials: job.trials,
        seed: job.seed,
        controller: job.controller,
        perturbations: Vec::new(),
        shard: None,
        settings: settings.clone(),
    };
    plan.validate()?;
    let outputs = Outputs {
        record: job.record,
        force: false,
        perturb: &[],
        figures: !job.lean,
        live: live.as_ref(),
        ros2: job.ros2,
    };
    let sweep = sweep_into(&skill, &takes, file, &dir, &plan, &outputs, progress)?;
    if let Some(l) = live {
        l.finish_bundle(&sweep.recorded_runs()?)?;
    }
    files.extend(sweep.files.iter().cloned());
    files.sort();
    files.dedup();
    Ok(Staged {
        file,
        settings: s,
        staging: dir,
        skill,
        takes,
        hashes,
        sweep,
        files,
        read_and_analyse,
        analyze_s,
        sweep_s: t1.elapsed().as_secs_f64(),
    })
}

/// Writes a staged bundle's recording (unless lean), `metrics.json` and pages into its folder;
/// returns its metrics. The replay's time is the sweep's plus the recording's.
fn finish_in(job: &BundleJob, staged: Staged<'_>) -> Result<Metrics> {
    let Staged {
        file,
        staging: dir,
        skill,
        takes,
        hashes,
        sweep,
        files,
        read_and_analyse,
        analyze_s,
        sweep_s,
        ..
    } = staged;
    let t2 = Instant::now();
    if !job.lean {
        super::report::write_rrd(&dir, &skill, &takes, &sweep.recorded_runs()?, false)?;
    }
    let rrd = t2.elapsed().as_secs_f64();
    let replay_s = sweep_s + rrd;

    let metrics = Metrics::new(
        &skill,
        sweep.success.clone(),
        TrialMetrics {
            per_strategy: job.trials,
            seed: job.seed,
            controller: job.controller,
        },
        Timings {
            analyze: (analyze_s * 1e3).round() / 1e3,
            replay: (replay_s * 1e3).round() / 1e3,
            parts: Some(
                TimingParts {
                    read_and_analyse,
                    analysis_outputs: analyze_s - read_and_analyse,
                    trials: sweep.timings.trials,
                    runs_thread_s: sweep.timings.runs_thread_s,
                    tables: sweep.timings.tables,
                    replay_figures: sweep.timings.figures,
                    rrd,
                }
                .rounded(),
            ),
        },
        Provenance {
            geomimic: env!("CARGO_PKG_VERSION").into(),
            command: job.command.clone(),
            analysis: metrics::normalise(file)
                .to_string_lossy()
                .replace('\\', "/"),
            recordings: hashes,
        },
    );
    write_file_atomic(&dir.join("metrics.json"), &metrics.to_json()?, false)?;
    super::report::write_pages(&dir, &files)?;
    Ok(metrics)
}

/// `analysis.json`, `tables/determinants.csv` and (unless lean) the analysis figures; returns
/// the figures.
fn write_analysis(
    job: &BundleJob,
    dir: &Path,
    skill: &Skill,
    takes: &[TakeData],
) -> Result<Vec<PathBuf>> {
    write_file_atomic(&dir.join("analysis.json"), &skill.to_json()?, false)?;
    let figures = if job.lean {
        Vec::new()
    } else {
        super::report::analysis_figures(dir, skill, takes)?
    };
    let tables = dir.join("tables");
    super::create_dir(&tables)?;
    write_file_atomic(
        &tables.join("determinants.csv"),
        pages::determinants_csv(skill).as_bytes(),
        false,
    )?;
    Ok(figures)
}

//! The derived files of a bundle: its figures, `index.html`, `README.md` and `.rrd`, drawn from
//! what is on disk (`geomimic report`, and the last steps of the bundle and merge jobs), and
//! `reports/index.html` over every bundle.

use crate::error::{Error, Result, SettingsError};
use std::path::{Path, PathBuf};

use crate::metrics::Metrics;
use crate::replay::runs::{RecordedRun, read_runs};
use crate::replay::sweep::SuccessCount;
use crate::report::{FigureInput, bundle};
use crate::skill::{Skill, Strategy, TakeData};
use crate::store::write_file_atomic;

/// Rebuilds the figures, the pages (and with `rerun` the `.rrd`) of the bundle at `dir` from
/// its `metrics.json`, `analysis.json`, recordings and runs; returns the files written. These
/// files are derived from the rest of the bundle, so they are replaced without `--force`.
pub fn rebuild(dir: &Path, rerun: bool) -> Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        return Err(SettingsError::Invalid {
            field: "bundle",
            reason: format!(
                "{}: not a folder (give a bundle such as reports/<name>)",
                dir.display()
            ),
        }
        .into());
    }
    let metrics_path = dir.join("metrics.json");
    let metrics = Metrics::read(&metrics_path)?;
    let skill = Skill::read(&dir.join("analysis.json"))?;
    let takes = read_takes(&metrics, &metrics_path)?;
    let mut files = analysis_figures(dir, &skill, &takes)?;
    let runs = if rerun || !metrics.success.is_empty() {
        read_runs(dir)?
    } else {
        Vec::new()
    };
    if !metrics.success.is_empty() {
        let order: Vec<Strategy> = metrics.success.iter().map(|c| c.strategy).collect();
        files.extend(replay_figures(
            dir,
            &skill,
            &takes,
            &order,
            &metrics.success,
            &runs,
        )?);
    }
    if rerun {
        files.push(write_rrd(dir, &skill, &takes, &runs, true)?);
    }
    files.extend(write_pages(dir, &files)?);
    Ok(files)
}

/// The takes of a bundle from the recordings its provenance names, each checked against the
/// hash recorded.
pub fn read_takes(metrics: &Metrics, metrics_path: &Path) -> Result<Vec<TakeData>> {
    metrics
        .provenance
        .recordings
        .iter()
        .map(|r| {
            let path = PathBuf::from(&r.file);
            let got = crate::ingest::sha256_file(&path)?;
            if got != r.sha256 {
                return Err(Error::RecordingChanged {
                    path,
                    bundle: metrics_path.to_path_buf(),
                    expected: r.sha256.clone(),
                    got,
                });
            }
            TakeData::read(&path)
        })
        .collect()
}

/// The analysis figures of a bundle (determinants, demonstrations, timelines, ellipses).
pub fn analysis_figures(dir: &Path, skill: &Skill, takes: &[TakeData]) -> Result<Vec<PathBuf>> {
    crate::report::write_figures(
        &dir.join("figures"),
        &FigureInput {
            analysis: skill,
            demos: takes,
            trial: None,
        },
    )
}

/// The replay figures of a bundle (success, replay, perturbation) from its counts and the runs
/// recorded in it, so that a sweep, its merged shards and a rebuilt report draw the same.
pub fn replay_figures(
    dir: &Path,
    skill: &Skill,
    takes: &[TakeData],
    order: &[Strategy],
    counts: &[SuccessCount],
    runs: &[RecordedRun],
) -> Result<Vec<PathBuf>> {
    let figures = dir.join("figures");
    let mut files = crate::report::write_success_figure(&figures, &skill.name, counts)?;
    files.extend(crate::report::write_replay_figures(
        &figures, skill, takes, order, runs,
    )?);
    Ok(files)
}

/// The bundle's `<name>.rrd` from its analysis, its takes and `runs` (the bundle's recorded
/// runs, [`read_runs`], or none).
pub fn write_rrd(
    dir: &Path,
    skill: &Skill,
    takes: &[TakeData],
    runs: &[RecordedRun],
    force: bool,
) -> Result<PathBuf> {
    let (robot, _) = super::robot_for(skill)?;
    let path = dir.join(format!("{}.rrd", skill.name));
    let bytes = crate::report::rrd::bundle_recording(&path, skill, takes, &robot, runs)?;
    write_file_atomic(&path, &bytes, force)?;
    Ok(path)
}

/// `index.html` and `README.md` of the bundle at `dir`; every figure among `written` must be
/// on the page.
pub fn write_pages(dir: &Path, written: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let stems: Vec<String> = written
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "svg"))
        .filter_map(|f| f.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    let required: Vec<&str> = stems.iter().map(String::as_str).collect();
    let contents = bundle::read_bundle(dir, &required)?;
    let html = dir.join("index.html");
    let readme = dir.join("README.md");
    write_file_atomic(&html, bundle::index_html(&contents).as_bytes(), true)?;
    write_file_atomic(&readme, bundle::readme_md(&contents).as_bytes(), true)?;
    Ok(vec![html, readme])
}

/// `reports/index.html` over every bundle (a folder with a `metrics.json`) in `out`, in name
/// order.
pub fn write_reports_index(out: &Path) -> Result<PathBuf> {
    let io = |source| Error::Io {
        path: out.to_path_buf(),
        source,
    };
    let mut dirs = Vec::new();
    for e in std::fs::read_dir(out).map_err(io)? {
        let p = e.map_err(io)?.path();
        // Hidden folders are bundles still being written by `geomimic run`.
        let hidden = p
            .file_name()
            .is_none_or(|n| n.to_string_lossy().starts_with('.'));
        if !hidden && p.join("metrics.json").is_file() {
            dirs.push(p);
        }
    }
    dirs.sort();
    let all = dirs
        .iter()
        .map(|d| Metrics::read(&d.join("metrics.json")))
        .collect::<Result<Vec<_>>>()?;
    let path = out.join("index.html");
    write_file_atomic(&path, bundle::reports_index_html(&all).as_bytes(), true)?;
    Ok(path)
}

/// Streams an analysis' recording without trials (the file's [`write_rrd`] of no runs) to
/// `viewer`: the object, the demonstrations, the stages and the references.
pub fn stream_analysis(
    viewer: &crate::report::rrd::LiveViewer,
    skill: &Skill,
    takes: &[TakeData],
) -> Result<()> {
    let live = viewer.recording(&skill.name)?;
    live.skill(skill, takes, false)?;
    live.finish_bundle(&[])
}

//! `geomimic report ANALYSIS_DIR... [--rerun]`: rebuilds a bundle's figures, `index.html` and
//! `README.md` (and with `--rerun` its `.rrd`) from what is on disk, without rerunning the
//! analysis or the trials. These files are derived from the rest of the bundle, so they are
//! replaced without `--force`; nothing else is touched.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use geomimic::metrics::Metrics;
use geomimic::report::bundle;
use geomimic::skill::{Skill, TakeData};
use geomimic::store::write_file_atomic;

/// Arguments of `geomimic report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Bundle folders (`reports/<name>`).
    #[arg(required = true)]
    bundles: Vec<PathBuf>,
    /// Also rewrite the bundle's Rerun recording `<name>.rrd`.
    #[arg(long)]
    rerun: bool,
}

/// Runs `geomimic report`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut o = std::io::stdout().lock();
    for dir in &args.bundles {
        anyhow::ensure!(
            dir.is_dir(),
            "{}: not a folder (give a bundle such as reports/<name>)",
            dir.display()
        );
        let metrics_path = dir.join("metrics.json");
        let metrics = Metrics::read(&metrics_path)?;
        let skill = Skill::read(&dir.join("analysis.json"))?;
        let takes = read_takes(&metrics, &metrics_path)?;
        let mut files = analysis_figures(dir, &skill, &takes)?;
        let order: Vec<&str> = metrics
            .success
            .iter()
            .map(|c| c.strategy.as_str())
            .collect();
        if !metrics.success.is_empty() {
            files.extend(super::replay::write_figures(
                dir,
                &skill,
                &takes,
                &order,
                &metrics.success,
            )?);
        }
        if args.rerun {
            files.push(write_rrd(dir, &skill, &takes, true, true)?);
        }
        files.extend(write_pages(dir, &files)?);
        for f in files {
            writeln!(o, "{}", f.display())?;
        }
    }
    Ok(())
}

/// The takes of a bundle from the recordings its provenance names, each checked against the
/// hash recorded.
pub(super) fn read_takes(metrics: &Metrics, metrics_path: &Path) -> anyhow::Result<Vec<TakeData>> {
    metrics
        .provenance
        .recordings
        .iter()
        .map(|r| {
            let path = PathBuf::from(&r.file);
            let got = geomimic::ingest::sha256_file(&path)
                .with_context(|| format!("a recording {} names", metrics_path.display()))?;
            if got != r.sha256 {
                return Err(geomimic::Error::RecordingChanged {
                    path,
                    bundle: metrics_path.to_path_buf(),
                    expected: r.sha256.clone(),
                    got,
                }
                .into());
            }
            Ok(TakeData::read(&path)?)
        })
        .collect()
}

/// The analysis figures of a bundle (determinants, demonstrations, timelines, ellipses).
pub(super) fn analysis_figures(
    dir: &Path,
    skill: &Skill,
    takes: &[TakeData],
) -> anyhow::Result<Vec<PathBuf>> {
    Ok(geomimic::report::write_figures(
        &dir.join("figures"),
        &geomimic::report::FigureInput {
            analysis: skill,
            demos: takes,
            trial: None,
        },
    )?)
}

/// The bundle's `<name>.rrd` from its analysis and its takes, with the recorded runs of the
/// bundle when `with_runs`.
pub(super) fn write_rrd(
    dir: &Path,
    skill: &Skill,
    takes: &[TakeData],
    with_runs: bool,
    force: bool,
) -> anyhow::Result<PathBuf> {
    let runs = if with_runs {
        geomimic::replay::runs::read_runs(dir)?
    } else {
        Vec::new()
    };
    let (robot, _) = super::replay::robot_for(skill)?;
    let path = dir.join(format!("{}.rrd", skill.name));
    let bytes = geomimic::report::rrd::bundle_recording(&path, skill, takes, &robot, &runs)?;
    write_file_atomic(&path, &bytes, force)?;
    Ok(path)
}

/// `index.html` and `README.md` of the bundle at `dir`; every figure among `written` must be
/// on the page.
pub(super) fn write_pages(dir: &Path, written: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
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

/// `reports/index.html` over every bundle (a folder with a `metrics.json`) in `out`.
pub(super) fn write_reports_index(out: &Path) -> anyhow::Result<PathBuf> {
    let mut all = Vec::new();
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .with_context(|| format!("reading {}", out.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        // Hidden folders are bundles still being written by `geomimic run`.
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| !n.to_string_lossy().starts_with('.'))
                && p.join("metrics.json").is_file()
        })
        .collect();
    dirs.sort();
    for d in dirs {
        all.push(Metrics::read(&d.join("metrics.json"))?);
    }
    let path = out.join("index.html");
    write_file_atomic(&path, bundle::reports_index_html(&all).as_bytes(), true)?;
    Ok(path)
}

//! The product's jobs as library calls: a replay sweep written into a bundle ([`replay`]), the
//! bundle job of `geomimic run` ([`bundle`]), the rebuild of a bundle's derived files
//! ([`report`]), and the shards of a sweep with their merge ([`shard`]). The command line parses
//! arguments, calls one of these and prints the outcome it returns.
//!
//! Jobs sit at the edge: they use every other module and none uses them.

pub mod bundle;
pub mod grid;
pub mod guide;
pub mod plan;
pub mod reach;
pub mod replay;
pub mod report;
pub mod robot;
pub mod shard;

use std::path::Path;

use crate::error::{Error, Result};
use crate::replay::sweep::{SuccessCount, TrialRow, success_counts, success_csv, trials_csv};
use crate::robot::{PANDA_HOME, PLANAR_HOME, Robot};
use crate::skill::Strategy;
use crate::skill::{AnalysisSettings, Skill, TakeData};
use crate::store::write_file_atomic;
use std::path::PathBuf;

/// What a long job reports as it goes; the command line draws it as a progress bar, a library
/// caller may ignore it ([`Quiet`]).
pub trait Progress: Sync {
    /// The work ahead is `total` steps.
    fn begin(&self, total: usize);
    /// The next step, on `item`, has begun.
    fn step(&self, item: &str);
    /// Output is about to be printed: erase what is drawn.
    fn clear(&self);
}

/// A [`Progress`] that reports nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Quiet;

impl Progress for Quiet {
    fn begin(&self, _: usize) {}
    fn step(&self, _: &str) {}
    fn clear(&self) {}
}

/// A skill and, from an analysis file (`analyses/*.toml`, analysed first), the takes it was
/// made from; from a stored `analysis.json`, the skill alone.
pub fn load_skill_and_takes(path: &Path) -> Result<(Skill, Vec<TakeData>)> {
    if path.extension().is_some_and(|e| e == "json") {
        Ok((Skill::read(path)?, Vec::new()))
    } else {
        let s = AnalysisSettings::from_file(path)?;
        crate::skill::analyze(&s).map_err(|source| Error::InAnalysis {
            name: s.name.clone(),
            file: Some(path.to_path_buf()),
            source: Box::new(source),
        })
    }
}

/// The robot a skill runs on and its home configuration: the planar 3-DoF arm for a planar
/// skill, the Panda for a spatial one.
pub fn robot_for(skill: &Skill) -> Result<(Robot, Vec<f64>)> {
    Ok(if skill.dimension.is_planar() {
        (Robot::planar_arm()?, PLANAR_HOME.to_vec())
    } else {
        (Robot::panda()?, PANDA_HOME.to_vec())
    })
}

/// `std::fs::create_dir_all`, its error naming the folder.
pub(crate) fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })
}

/// Removes a file or a folder with its contents, if it exists; the error names it.
pub(crate) fn remove(path: &Path) -> Result<()> {
    let done = if path.is_dir() {
        std::fs::remove_dir_all(path)
    } else if path.exists() {
        std::fs::remove_file(path)
    } else {
        Ok(())
    };
    done.map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Refuses, before anything runs, to overwrite any of `paths` without `force`.
pub fn refuse_existing<'a>(paths: impl IntoIterator<Item = &'a Path>, force: bool) -> Result<()> {
    if force {
        return Ok(());
    }
    match paths.into_iter().find(|p| p.exists()) {
        Some(p) => Err(Error::Exists {
            path: p.to_path_buf(),
        }),
        None => Ok(()),
    }
}

/// Each strategy's successes among `rows`, in column order.
pub(crate) fn counts(order: &[Strategy], rows: &[TrialRow]) -> Vec<SuccessCount> {
    let outcomes: Vec<(Strategy, bool)> = rows.iter().map(|r| (r.strategy, r.success)).collect();
    success_counts(order, &outcomes)
}

/// `tables/success.csv` and `tables/trials.csv` of `rows` in `dir`; returns both paths.
pub(crate) fn write_tables(
    dir: &Path,
    order: &[Strategy],
    rows: &[TrialRow],
    force: bool,
) -> Result<Vec<PathBuf>> {
    let tables = dir.join("tables");
    create_dir(&tables)?;
    let success = tables.join("success.csv");
    let trials = tables.join("trials.csv");
    write_file_atomic(
        &success,
        success_csv(&counts(order, rows)).as_bytes(),
        force,
    )?;
    write_file_atomic(&trials, trials_csv(rows).as_bytes(), force)?;
    Ok(vec![success, trials])
}

//! Parameter sweeps (`geomimic sweep SWEEP.toml`): every analysis, strategy and trial of a
//! replay, run once per cell of a grid of trial settings.
//!
//! The sweep file names the analyses (relative to the file's folder), the strategies (`"all"`
//! or a list), the trials per strategy, the seed, the controller, optionally a base settings
//! file (`settings`, as `replay --settings`; the defaults without one) and the `[grid]`: dotted
//! keys into the trial settings, each with a list of values. The cells are the Cartesian
//! product of the keys' values in the file's order, the first key varying slowest. A cell runs
//! exactly the trials `replay --settings` would run with its settings, seed for seed
//! ([`run_sweep`]).
//!
//! Layout of the output folder:
//! - `progress/sweep.json`: the sweep file and its sha256, written first; `--resume` refuses a
//!   folder of another file;
//! - `progress/<analysis>/cell-<c>.json` (`cell-<c>.shard-<I>-of-<N>.json` for a shard): one
//!   unit of work, the trials of one analysis and cell, written atomically when it is complete,
//!   so that `--resume` after an interruption redoes only the units not written;
//! - `cells/<analysis>/cell-<c>/`: each cell's `trials.csv` and `runs/<strategy>/trial-0.mcap`,
//!   the bytes `replay --settings <the cell's> --record first:1` writes into `tables/` and
//!   `runs/`;
//! - `sweep.csv` and `sweep.json`: one row per analysis, cell and strategy with the cell's
//!   values, the successes, the trials, the 95 % Wilson interval and the failed criteria counted.

use crate::error::{Error, Result, SettingsError};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::Progress;
use crate::replay::TrialSettings;
use crate::replay::sweep::{
    Controller, Shard, SweepPlan, SweepTrial, TrialRow, run_sweep, strategies, trials_csv,
};
use crate::skill::{Skill, Strategy};
use crate::stats::proportion::{Z95, wilson_interval};
use crate::store::write_file_atomic;

/// Trials per strategy and cell when the sweep file gives none.
pub const DEFAULT_TRIALS: usize = 20;

/// A sweep file as written (TOML).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Analysis files (`analyses/*.toml`, analysed first) or stored `analysis.json` files,
    /// relative to the sweep file's folder.
    pub analyses: Vec<PathBuf>,
    /// `"all"`, a comma-separated list, or a list of strategies.
    #[serde(default)]
    pub strategies: StrategyList,
    /// Trials per strategy and cell. Default [`DEFAULT_TRIALS`].
    #[serde(default = "default_trials")]
    pub trials: usize,
    /// The seed of every cell's trials (trial `k` draws from its own stream of it).
    #[serde(default)]
    pub seed: u64,
    /// The controller.
    #[serde(default)]
    pub controller: Controller,
    /// A base trial settings file (relative to the sweep file's folder); the defaults without.
    #[serde(default)]
    pub settings: Option<PathBuf>,
    /// Dotted keys into the trial settings, each with its list of values, in the file's order.
    #[serde(default)]
    pub grid: toml::Table,
}

fn default_trials() -> usize {
    DEFAULT_TRIALS
}

/// The strategies of a sweep file: a name (`"all"`, or a comma-separated list) or a list.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum StrategyList {
    /// `"all"` or `"optimal,cartesian"`.
    Named(String),
    /// `["optimal", "cartesian"]`.
    List(Vec<String>),
}

impl Default for StrategyList {
    fn default() -> Self {
        Self::Named("all".into())
    }
}

impl StrategyList {
    /// The list as [`strategies`] reads it.
    pub fn spec(&self) -> String {
        match self {
            Self::Named(s) => s.clone(),
            Self::List(v) => v.join(","),
        }
    }
}

/// One key of the grid with its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridKey {
    /// The dotted key (`tracking.r`).
    pub key: String,
    /// Its values, in the file's order.
    pub values: Vec<toml::Value>,
}

/// One cell of the grid: a value of every key, and the trial settings it makes.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Its index in the grid's order.
    pub index: usize,
    /// One value per key of the grid.
    pub values: Vec<toml::Value>,
    /// The base settings with the cell's values set.
    pub settings: TrialSettings,
}

/// A sweep file read and checked: every cell's settings are valid trial settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The file as given.
    pub file: PathBuf,
    /// Its bytes' sha256.
    pub sha256: String,
    /// What it says.
    pub spec: SweepFile,
    /// The analyses, resolved against the file's folder.
    pub analyses: Vec<PathBuf>,
    /// The grid's keys and values.
    pub keys: Vec<GridKey>,
    /// The cells, in order.
    pub cells: Vec<Cell>,
}

impl Sweep {
    /// Reads and checks the sweep file `path`: a key that is not a trial setting, a value of
    /// the wrong type or out of range, an empty list, an empty grid or a missing analysis is
    /// refused, naming the key or the file.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let toml_error = |source: toml::de::Error| {
            Error::from(SettingsError::Toml {
                path: path.to_path_buf(),
                what: "sweep file",
                source: Box::new(source),
            })
        };
        let text = String::from_utf8_lossy(&bytes);
        let spec: SweepFile = toml::from_str(&text).map_err(toml_error)?;
        let invalid = |field: &'static str, reason: String| {
            Error::from(SettingsError::Invalid { field, reason })
        };
        if spec.trials == 0 {
            return Err(invalid("trials", "must be at least 1, got 0".into()));
        }
        if spec.analyses.is_empty() {
            return Err(invalid("analyses", "the sweep names no analysis".into()));
        }
        let dir = path.parent().unwrap_or(Path::new(""));
        let analyses: Vec<PathBuf> = spec.analyses.iter().map(|a| dir.join(a)).collect();
        for a in &analyses {
            if !a.is_file() {
                return Err(Error::Io {
                    path: a.clone(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        "analysis named by the sweep file not found",
                    ),
                });
            }
        }
        let base = match &spec.settings {
            Some(s) => TrialSettings::from_file(&dir.join(s))?,
            None => TrialSettings::default(),
        };
        let base = settings_table(&base)?;
        let keys = grid_keys(path, &spec.grid, &base)?;
        let cells = grid_cells(path, &keys, &base)?;
        Ok(Self {
            file: path.to_path_buf(),
            sha256: crate::ingest::sha256_hex(&bytes),
            spec,
            analyses,
            keys,
            cells,
        })
    }
}

/// The trial settings as a TOML table (every field present).
fn settings_table(s: &TrialSettings) -> Result<toml::Table> {
    toml::Table::try_from(s).map_err(|e| {
        SettingsError::Invalid {
            field: "settings",
            reason: format!("cannot be written as TOML: {e}"),
        }
        .into()
    })
}

/// A grid error naming the sweep file and the key.
fn bad_grid(path: &Path, key: &str, reason: String) -> Error {
    Error::BadGrid {
        path: path.to_path_buf(),
        key: key.to_string(),
        reason,
    }
}

/// Sets the dotted `key` of `table` to `value`; the key must name a setting (not a section).
fn set_key(
    table: &mut toml::Table,
    key: &str,
    value: toml::Value,
) -> std::result::Result<(), String> {
    let mut parts = key.split('.').peekable();
    let mut at = table;
    let mut walked = String::new();
    while let Some(part) = parts.next() {
        let known = || {
            let mut k: Vec<&str> = at.keys().map(String::as_str).collect();
            k.sort_unstable();
            k.join(", ")
        };
        let Some(entry) = at.get(part) else {
            let place = if walked.is_empty() {
                "the trial settings".to_string()
            } else {
                format!("`[{walked}]`")
            };
            return Err(format!(
                "not a trial setting: {place} has no `{part}` (it has: {})",
                known()
            ));
        };
        if parts.peek().is_none() {
            if entry.is_table() {
                return Err(format!("`{key}` is a section; name one of its settings"));
            }
            at.insert(part.to_string(), value);
            return Ok(());
        }
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(part);
        match at.get_mut(part) {
            Some(toml::Value::Table(t)) => at = t,
            _ => return Err(format!("`{walked}` is a setting, not a section")),
        }
    }
    Err("the key is empty".into())
}

/// The trial settings of `base` with `values` set at `keys`, checked.
fn settings_with(
    base: &toml::Table,
    keys: &[GridKey],
    values: &[toml::Value],
) -> std::result::Result<TrialSettings, (usize, String)> {
    let mut table = base.clone();
    for (i, (k, v)) in keys.iter().zip(values).enumerate() {
        set_key(&mut table, &k.key, v.clone()).map_err(|e| (i, e))?;
    }
    let last = keys.len().saturating_sub(1);
    let settings: TrialSettings = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| (last, e.message().to_string()))?;
    settings.validate().map_err(|e| (last, e.to_string()))?;
    Ok(settings)
}

/// The grid's keys with their values, each value checked on the base settings alone.
fn grid_keys(path: &Path, grid: &toml::Table, base: &toml::Table) -> Result<Vec<GridKey>> {
    if grid.is_empty() {
        return Err(bad_grid(
            path,
            "grid",
            "the grid has no keys, so no cells (give `[grid]` at least one key with a list of \
             values)"
                .into(),
        ));
    }
    let mut keys = Vec::new();
    for (key, value) in grid {
        let toml::Value::Array(values) = value else {
            return Err(bad_grid(
                path,
                key,
                format!("must be a list of values, got {value}"),
            ));
        };
        if values.is_empty() {
            return Err(bad_grid(path, key, "an empty list gives 0 cells".into()));
        }
        let one = GridKey {
            key: key.clone(),
            values: values.clone(),
        };
        for v in values {
            let single = [GridKey {
                key: key.clone(),
                values: vec![v.clone()],
            }];
            settings_with(base, &single, std::slice::from_ref(v))
                .map_err(|(_, e)| bad_grid(path, key, format!("value {v}: {e}")))?;
        }
        keys.push(one);
    }
    Ok(keys)
}

/// Every cell of the grid: the Cartesian product of the keys' values, the first key slowest.
fn grid_cells(path: &Path, keys: &[GridKey], base: &toml::Table) -> Result<Vec<Cell>> {
    let total: usize = keys.iter().map(|k| k.values.len()).product();
    let mut cells = Vec::with_capacity(total);
    for index in 0..total {
        let values = cell_values(keys, index);
        let settings = settings_with(base, keys, &values).map_err(|(i, e)| {
            let cell: Vec<String> = keys
                .iter()
                .zip(&values)
                .map(|(k, v)| format!("{} = {v}", k.key))
                .collect();
            bad_grid(
                path,
                &keys[i].key,
                format!("cell {index} ({}): {e}", cell.join(", ")),
            )
        })?;
        cells.push(Cell {
            index,
            values,
            settings,
        });
    }
    Ok(cells)
}

/// What `geomimic sweep` runs.
#[derive(Debug, Clone)]
pub struct SweepJob {
    /// The sweep file.
    pub file: PathBuf,
    /// The output folder; default `reports/sweep-<file stem>`.
    pub out: Option<PathBuf>,
    /// Only this part of every cell's trials ([`Shard::includes`]).
    pub shard: Option<Shard>,
    /// Go on with the work an interrupted run of the same file left in `out`.
    pub resume: bool,
    /// Replace an existing output folder as a whole.
    pub force: bool,
    /// Stream each finished cell's success rates to this viewer.
    pub live: Option<crate::report::rrd::LiveViewer>,
}

/// One row of `sweep.csv`: an analysis, a cell and a strategy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepRow {
    /// The analysis' name.
    pub analysis: String,
    /// The cell's index.
    pub cell: usize,
    /// The cell's value of each grid key.
    pub values: Vec<toml::Value>,
    /// The strategy.
    pub strategy: Strategy,
    /// Successful trials.
    pub successes: usize,
    /// Trials.
    pub trials: usize,
    /// The 95 % Wilson interval of the success rate, low end.
    pub wilson_low: f64,
    /// Its high end.
    pub wilson_high: f64,
    /// Failed trials by their lowest failed criterion (1-4).
    pub failed: [usize; 4],
}

/// What [`sweep`] did.
#[derive(Debug, Clone, Serialize)]
pub struct SweepOutcome {
    /// The output folder.
    pub out: PathBuf,
    /// The shard run, if only one.
    pub shard: Option<Shard>,
    /// The grid's keys.
    pub keys: Vec<GridKey>,
    /// Units (analysis and cell) run now.
    pub units_run: usize,
    /// Units kept from an earlier run (`--resume`).
    pub units_kept: usize,
    /// The table (none for a shard: its rows come with `merge`).
    pub rows: Vec<SweepRow>,
    /// The files written (tables; a shard's units).
    pub files: Vec<PathBuf>,
}

/// `progress/sweep.json`, written before any trial runs: which sweep file a folder's work
/// belongs to, and everything its tables need besides the units, so that `merge` joins shards
/// without the analyses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepRecord {
    /// The sweep file (normalised).
    pub file: PathBuf,
    /// Its sha256.
    pub sha256: String,
    /// The analyses in the file's order.
    pub analyses: Vec<AnalysisRecord>,
    /// Trials per strategy and cell.
    pub trials: usize,
    /// The seed.
    pub seed: u64,
    /// The controller.
    pub controller: Controller,
    /// The grid.
    pub grid: Vec<GridKey>,
}

/// An analysis of a sweep: its file, its name and its strategies in column order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisRecord {
    /// The analysis file (normalised).
    pub file: PathBuf,
    /// The skill's name.
    pub name: String,
    /// The strategies run.
    pub strategies: Vec<Strategy>,
}

impl SweepRecord {
    /// The cells' values in order (as [`Sweep::cells`]).
    fn cells(&self) -> Vec<Vec<toml::Value>> {
        let total: usize = self.grid.iter().map(|k| k.values.len()).product();
        (0..total)
            .map(|index| cell_values(&self.grid, index))
            .collect()
    }

    /// Reads a folder's `progress/sweep.json`.
    fn read(dir: &Path) -> Result<Self> {
        let path = dir.join("progress/sweep.json");
        let bytes = std::fs::read(&path).map_err(|source| Error::Io {
            path: path.clone(),
            source,
        })?;
        serde_json::from_slice(&bytes).map_err(|source| Error::BadDocument { path, source })
    }
}

/// The values of cell `index`: the first key varies slowest.
fn cell_values(keys: &[GridKey], index: usize) -> Vec<toml::Value> {
    let mut rest = index;
    let mut values = vec![toml::Value::Boolean(false); keys.len()];
    for (i, k) in keys.iter().enumerate().rev() {
        values[i] = k.values[rest % k.values.len()].clone();
        rest /= k.values.len();
    }
    values
}

/// One unit of work: the trials of one analysis and cell (of a shard).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Unit {
    analysis: String,
    cell: usize,
    shard: Option<Shard>,
    rows: Vec<TrialRow>,
}

/// The folder of one analysis' cell: `cells/<analysis>/cell-<c>`, a replay bundle's
/// `trials.csv` and `runs/` (its first trial of each strategy).
fn cell_dir(out: &Path, analysis: &str, cell: usize) -> PathBuf {
    out.join("cells")
        .join(analysis)
        .join(format!("cell-{cell}"))
}

/// The unit file of `analysis` and `cell` in `out` (per shard).
fn unit_path(out: &Path, analysis: &str, cell: usize, shard: Option<Shard>) -> PathBuf {
    let name = match shard {
        Some(s) => format!("cell-{cell}.shard-{}-of-{}.json", s.index, s.count),
        None => format!("cell-{cell}.json"),
    };
    out.join("progress").join(analysis).join(name)
}

/// Runs `geomimic sweep`: checks the file, every analysis and the output folder before any
/// trial runs, then runs the units not already done and writes the tables.
pub fn sweep(job: &SweepJob, progress: &dyn Progress) -> Result<SweepOutcome> {
    let sweep = Sweep::read(&job.file)?;
    let (loaded, record) = load(&sweep)?;
    let out = job.out.clone().unwrap_or_else(|| default_out(&job.file));
    prepare_out(&out, &record, job)?;

    // The units of an earlier run are checked; only their places are kept.
    let mut todo = Vec::new();
    let mut kept = Vec::new();
    for (a, skill) in loaded.iter().enumerate() {
        for cell in &sweep.cells {
            let path = unit_path(&out, &skill.name, cell.index, job.shard);
            if job.resume && path.is_file() {
                read_unit(&path, &skill.name, cell.index, job.shard)?;
                kept.push(path);
            } else {
                todo.push((a, cell));
            }
        }
    }
    let order = |a: usize| &record.analyses[a].strategies;
    let per_unit = |a: usize| {
        let trials = (0..sweep.spec.trials)
            .filter(|&k| job.shard.is_none_or(|s| s.includes(k)))
            .count();
        trials * order(a).len()
    };
    let live = match &job.live {
        Some(v) => {
            let name = out
                .file_name()
                .map_or("sweep".into(), |n| n.to_string_lossy());
            let live = v.recording(&name)?;
            let names: Vec<String> = loaded.iter().map(|s| s.name.clone()).collect();
            live.sweep_layout(&names)?;
            Some(live)
        }
        None => None,
    };
    progress.begin(todo.iter().map(|&(a, _)| per_unit(a)).sum());
    let mut units = kept.clone();
    for &(a, cell) in &todo {
        let unit = run_unit(
            &loaded[a],
            order(a),
            cell,
            &sweep,
            job.shard,
            &out,
            progress,
        )?;
        write_unit(&out, &unit)?;
        if let Some(l) = &live {
            l.sweep_cell(
                &unit.analysis,
                unit.cell,
                &super::counts(order(a), &unit.rows),
            )?;
        }
        units.push(unit_path(&out, &unit.analysis, unit.cell, unit.shard));
    }
    if let Some(l) = live {
        l.finish()?;
    }
    progress.clear();
    let mut outcome = SweepOutcome {
        out: out.clone(),
        shard: job.shard,
        keys: sweep.keys.clone(),
        units_run: todo.len(),
        units_kept: kept.len(),
        rows: Vec::new(),
        files: Vec::new(),
    };
    if job.shard.is_some() {
        units.sort();
        outcome.files = units;
        return Ok(outcome);
    }
    let (rows, files) = write_tables(&out, &record)?;
    outcome.rows = rows;
    outcome.files = files;
    Ok(outcome)
}

/// The default output folder of the sweep file `file`: `reports/sweep-<file stem>`.
fn default_out(file: &Path) -> PathBuf {
    let stem = file
        .file_stem()
        .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
    Path::new("reports").join(format!("sweep-{stem}"))
}

/// The sweep's skills (analysed, or read from their `analysis.json`), checked for names that
/// collide and for strategies they have, and the sweep's record.
fn load(sweep: &Sweep) -> Result<(Vec<Skill>, SweepRecord)> {
    let loaded: Vec<Skill> = sweep
        .analyses
        .iter()
        .map(|p| super::load_skill_and_takes(p).map(|(s, _)| s))
        .collect::<Result<_>>()?;
    let mut names: Vec<&str> = loaded.iter().map(|s| s.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(Error::DuplicateAnalysis {
            name: w[0].to_string(),
        });
    }
    let plans: Vec<Vec<Strategy>> = loaded
        .iter()
        .zip(&sweep.analyses)
        .map(|(skill, file)| {
            strategies(skill, &sweep.spec.strategies.spec()).map_err(|source| Error::InAnalysis {
                name: skill.name.clone(),
                file: Some(file.clone()),
                source: Box::new(source),
            })
        })
        .collect::<Result<_>>()?;
    let record = SweepRecord {
        file: crate::metrics::normalise(&sweep.file),
        sha256: sweep.sha256.clone(),
        analyses: loaded
            .iter()
            .zip(&sweep.analyses)
            .zip(&plans)
            .map(|((skill, file), order)| AnalysisRecord {
                file: crate::metrics::normalise(file),
                name: skill.name.clone(),
                strategies: order.clone(),
            })
            .collect(),
        trials: sweep.spec.trials,
        seed: sweep.spec.seed,
        controller: sweep.spec.controller,
        grid: sweep.keys.clone(),
    };
    Ok((loaded, record))
}

/// Writes `unit` at its place in `out`.
fn write_unit(out: &Path, unit: &Unit) -> Result<()> {
    let path = unit_path(out, &unit.analysis, unit.cell, unit.shard);
    if let Some(parent) = path.parent() {
        super::create_dir(parent)?;
    }
    write_json(&path, unit)
}

/// Whether `dir` is a folder with something in it.
fn occupied(dir: &Path) -> Result<bool> {
    if !dir.is_dir() {
        return Ok(false);
    }
    let mut entries = std::fs::read_dir(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    Ok(entries.next().is_some())
}

/// Makes the output folder ready: a new one is created; an existing one is refused unless
/// `--force` (replaced as a whole) or `--resume` (kept, when it holds this file's work).
fn prepare_out(out: &Path, mark: &SweepRecord, job: &SweepJob) -> Result<()> {
    let mark_path = out.join("progress/sweep.json");
    if occupied(out)? {
        if job.resume {
            let found = SweepRecord::read(out)?;
            if found.sha256 != mark.sha256 {
                return Err(Error::OtherSweep {
                    dir: out.to_path_buf(),
                    other: found.file,
                    found: found.sha256,
                    expected: mark.sha256.clone(),
                });
            }
            return Ok(());
        }
        if !job.force {
            return Err(Error::Exists {
                path: out.to_path_buf(),
            });
        }
        super::remove(out)?;
    }
    super::create_dir(&out.join("progress"))?;
    write_json(&mark_path, mark)
}

/// `value` as pretty JSON with a final newline, written atomically (replacing).
fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|source| Error::Json { source })?;
    bytes.push(b'\n');
    write_file_atomic(path, &bytes, true)
}

/// A unit written earlier, checked to be the one expected at its place.
fn read_unit(path: &Path, analysis: &str, cell: usize, shard: Option<Shard>) -> Result<Unit> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let unit: Unit = serde_json::from_slice(&bytes).map_err(|source| Error::BadDocument {
        path: path.to_path_buf(),
        source,
    })?;
    if unit.analysis != analysis || unit.cell != cell || unit.shard != shard {
        let shard_text =
            |s: Option<Shard>| s.map_or_else(|| "the whole sweep".into(), |s| format!("shard {s}"));
        return Err(Error::BadUnit {
            path: path.to_path_buf(),
            reason: format!(
                "holds analysis `{}` cell {} of {}, expected `{analysis}` cell {cell} of {}",
                unit.analysis,
                unit.cell,
                shard_text(unit.shard),
                shard_text(shard)
            ),
        });
    }
    Ok(unit)
}

/// The trials of one analysis and cell, the first of each strategy recorded.
fn run_unit(
    skill: &Skill,
    order: &[Strategy],
    cell: &Cell,
    sweep: &Sweep,
    shard: Option<Shard>,
    out: &Path,
    progress: &dyn Progress,
) -> Result<Unit> {
    let (robot, home) = super::robot_for(skill)?;
    let chain = robot.chain(robot.default_frame())?;
    let plan = SweepPlan {
        strategies: order.to_vec(),
        trials: sweep.spec.trials,
        seed: sweep.spec.seed,
        controller: sweep.spec.controller,
        perturbations: Vec::new(),
        shard,
        settings: cell.settings.clone(),
    };
    plan.validate()?;
    let dir = cell_dir(out, &skill.name, cell.index);
    let label = format!("{} cell {}", skill.name, cell.index);
    let rows = run_sweep(skill, &chain, &home, &plan, |t: SweepTrial| {
        let mut run = String::new();
        if t.trial == 0 {
            // As `replay --record first:1` writes it; a run of a unit left unfinished is
            // written again.
            let arm = (&robot, &chain);
            run = super::replay::record_trial(skill, arm, &dir, &plan, &t, false, true)?;
        }
        progress.step(&label);
        Ok(TrialRow::new(&t, &run))
    })
    .map_err(|source| Error::InAnalysis {
        name: skill.name.clone(),
        file: None,
        source: Box::new(source),
    })?;
    Ok(Unit {
        analysis: skill.name.clone(),
        cell: cell.index,
        shard,
        rows,
    })
}

/// A grid value as a table cell: strings bare, numbers as Rust writes them.
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => format!("{f}"),
        other => other.to_string(),
    }
}

/// The rows of the sweep's table of one analysis' cell (`values`) from its trials: one per
/// strategy, in column order.
fn cell_counts(
    analysis: &AnalysisRecord,
    cell: usize,
    values: &[toml::Value],
    trials: &[TrialRow],
) -> Vec<SweepRow> {
    analysis
        .strategies
        .iter()
        .map(|&strategy| {
            let mine: Vec<&TrialRow> = trials.iter().filter(|r| r.strategy == strategy).collect();
            let successes = mine.iter().filter(|r| r.success).count();
            let mut failed = [0; 4];
            for r in &mine {
                if let Some(c) = r.failed_criterion.filter(|c| (1..=4).contains(c)) {
                    failed[usize::from(c) - 1] += 1;
                }
            }
            let (wilson_low, wilson_high) =
                wilson_interval(successes, mine.len(), Z95).unwrap_or((0.0, 1.0));
            SweepRow {
                analysis: analysis.name.clone(),
                cell,
                values: values.to_vec(),
                strategy,
                successes,
                trials: mine.len(),
                wilson_low,
                wilson_high,
                failed,
            }
        })
        .collect()
}

/// `sweep.csv`: a header of the grid's keys, then one line per row.
pub fn sweep_csv(keys: &[GridKey], rows: &[SweepRow]) -> String {
    let mut o = String::from("analysis,cell,");
    for k in keys {
        o.push_str(&k.key);
        o.push(',');
    }
    o.push_str("strategy,successes,trials,rate,wilson_low,wilson_high,failed_1,failed_2,failed_3,failed_4\n");
    for r in rows {
        let values: Vec<String> = r.values.iter().map(value_text).collect();
        let rate = if r.trials == 0 {
            0.0
        } else {
            r.successes as f64 / r.trials as f64
        };
        o.push_str(&format!(
            "{},{},{},{},{},{},{:.4},{:.4},{:.4},{},{},{},{}\n",
            r.analysis,
            r.cell,
            values.join(","),
            r.strategy.name(),
            r.successes,
            r.trials,
            rate,
            r.wilson_low,
            r.wilson_high,
            r.failed[0],
            r.failed[1],
            r.failed[2],
            r.failed[3],
        ));
    }
    o
}

/// `sweep.json`: the sweep's record and its table.
#[derive(Debug, Serialize)]
struct SweepReport<'a> {
    #[serde(flatten)]
    record: &'a SweepRecord,
    rows: &'a [SweepRow],
}

/// The trials of one analysis and cell from its shards' units, in `replay`'s order (strategy
/// by strategy, trial by trial).
fn cell_rows(units: Vec<Unit>, analysis: &AnalysisRecord) -> Vec<TrialRow> {
    let mut rows: Vec<TrialRow> = units.into_iter().flat_map(|u| u.rows).collect();
    let column = |s: Strategy| analysis.strategies.iter().position(|p| *p == s);
    rows.sort_by_key(|r| (column(r.strategy), r.trial));
    rows
}

/// Each cell's trials (`cells/<analysis>/cell-<c>/trials.csv`), `sweep.csv` and `sweep.json`
/// from the whole sweep's units in `out/progress`, read one at a time (only the counts stay in
/// memory); returns the rows and the files.
fn write_tables(out: &Path, record: &SweepRecord) -> Result<(Vec<SweepRow>, Vec<PathBuf>)> {
    let mut files = Vec::new();
    let mut rows = Vec::new();
    for analysis in &record.analyses {
        for (cell, values) in record.cells().iter().enumerate() {
            let path = unit_path(out, &analysis.name, cell, None);
            let unit = read_unit(&path, &analysis.name, cell, None)?;
            rows.extend(cell_counts(analysis, cell, values, &unit.rows));
            let dir = cell_dir(out, &analysis.name, cell);
            super::create_dir(&dir)?;
            let path = dir.join("trials.csv");
            write_file_atomic(&path, trials_csv(&unit.rows).as_bytes(), true)?;
            files.push(path);
        }
    }
    let csv = out.join("sweep.csv");
    write_file_atomic(&csv, sweep_csv(&record.grid, &rows).as_bytes(), true)?;
    let json = out.join("sweep.json");
    write_json(
        &json,
        &SweepReport {
            record,
            rows: &rows,
        },
    )?;
    files.push(csv);
    files.push(json);
    files.extend(write_figure_and_page(out, record, &rows)?);
    files.sort();
    Ok((rows, files))
}

/// `figures/sweep.{svg,png}` and `index.html`.
fn write_figure_and_page(
    out: &Path,
    record: &SweepRecord,
    rows: &[SweepRow],
) -> Result<Vec<PathBuf>> {
    use crate::report::sweep::{SweepAxis, SweepPoint, sweep_page, write_sweep_figure};
    let axes: Vec<SweepAxis> = record
        .grid
        .iter()
        .map(|k| SweepAxis {
            key: k.key.clone(),
            labels: k.values.iter().map(value_text).collect(),
            numbers: k
                .values
                .iter()
                .map(|v| match v {
                    toml::Value::Float(f) => Some(*f),
                    toml::Value::Integer(i) => Some(*i as f64),
                    _ => None,
                })
                .collect(),
        })
        .collect();
    let index_of = |key: &GridKey, v: &toml::Value| key.values.iter().position(|w| w == v);
    let points: Vec<SweepPoint> = rows
        .iter()
        .map(|r| SweepPoint {
            analysis: r.analysis.clone(),
            strategy: r.strategy,
            at: record
                .grid
                .iter()
                .zip(&r.values)
                .map(|(k, v)| index_of(k, v).unwrap_or(0))
                .collect(),
            successes: r.successes,
            trials: r.trials,
            interval: (r.wilson_low, r.wilson_high),
        })
        .collect();
    let mut files = write_sweep_figure(out, &axes, &points)?;
    let analyses: Vec<String> = record.analyses.iter().map(|a| a.name.clone()).collect();
    let grid: Vec<String> = record
        .grid
        .iter()
        .map(|k| {
            let v: Vec<String> = k.values.iter().map(value_text).collect();
            format!("{} in [{}]", k.key, v.join(", "))
        })
        .collect();
    let facts = vec![
        (
            "Sweep file".to_string(),
            format!("{} (sha256 {})", record.file.display(), record.sha256),
        ),
        ("Analyses".to_string(), analyses.join(", ")),
        (
            "Trials".to_string(),
            format!(
                "{} per strategy and cell, seed {}, controller `{}`",
                record.trials, record.seed, record.controller
            ),
        ),
        ("Grid".to_string(), grid.join("; ")),
    ];
    let mut links = vec![
        "sweep.csv".to_string(),
        "sweep.json".to_string(),
        "figures/sweep.svg".to_string(),
        "figures/sweep.png".to_string(),
    ];
    for a in &record.analyses {
        for c in 0..record.cells().len() {
            links.push(format!("cells/{}/cell-{c}/trials.csv", a.name));
        }
    }
    let csv = std::fs::read_to_string(out.join("sweep.csv")).map_err(|source| Error::Io {
        path: out.join("sweep.csv"),
        source,
    })?;
    let title = record
        .file
        .file_stem()
        .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
    let page = sweep_page(out, &title, &facts, &csv, &links)?;
    let index = out.join("index.html");
    write_file_atomic(&index, page.as_bytes(), true)?;
    files.push(index);
    Ok(files)
}

/// Joins the shard folders of one sweep (`geomimic sweep FILE --shard I/N --out DIR_I`, every
/// `I` in `0..N` once) into `out`: the same bytes the unsharded sweep writes. Refused: shards of
/// another sweep file (or of the file changed between them), a shard missing or given twice,
/// a shard not finished (a unit missing; finish it with `--resume`), and an existing `out`
/// without `force` (replaced as a whole with it).
pub fn merge_sweep(shards: &[PathBuf], out: &Path, force: bool) -> Result<SweepOutcome> {
    let records: Vec<SweepRecord> = shards
        .iter()
        .map(|d| SweepRecord::read(d))
        .collect::<Result<_>>()?;
    let Some(record) = records.first() else {
        return Err(Error::Empty { what: "shards" });
    };
    let mut given: Vec<(Shard, &PathBuf)> = Vec::new();
    for (r, dir) in records.iter().zip(shards) {
        if r != record {
            return Err(Error::ShardMismatch {
                shard: dir.clone(),
                reason: format!(
                    "of another sweep: {} (sha256 {}), the first shard's is {} (sha256 {})",
                    r.file.display(),
                    r.sha256,
                    record.file.display(),
                    record.sha256
                ),
            });
        }
        let shard = shard_of(dir, record)?;
        if let Some((_, other)) = given.iter().find(|(s, _)| *s == shard) {
            return Err(Error::ShardMismatch {
                shard: dir.clone(),
                reason: format!("shard {shard} is given twice (also {})", other.display()),
            });
        }
        if let Some((s, _)) = given.first().filter(|(s, _)| s.count != shard.count) {
            return Err(Error::ShardMismatch {
                shard: dir.clone(),
                reason: format!(
                    "shard {shard} of a split into {} parts, not {}",
                    shard.count, s.count
                ),
            });
        }
        given.push((shard, dir));
    }
    let count = given.first().map_or(0, |(s, _)| s.count);
    if let Some(missing) = (0..count).find(|i| given.iter().all(|(s, _)| s.index != *i)) {
        return Err(Error::ShardMismatch {
            shard: shards.first().cloned().unwrap_or_default(),
            reason: format!("shard {missing}/{count} is missing"),
        });
    }
    if occupied(out)? {
        if !force {
            return Err(Error::Exists {
                path: out.to_path_buf(),
            });
        }
        super::remove(out)?;
    }
    super::create_dir(&out.join("progress"))?;
    write_json(&out.join("progress/sweep.json"), record)?;
    // Each analysis' cell joined from its shards' units, one cell in memory at a time.
    let mut merged = 0;
    for analysis in &record.analyses {
        for cell in 0..record.cells().len() {
            let parts = given
                .iter()
                .map(|(shard, dir)| {
                    let path = unit_path(dir, &analysis.name, cell, Some(*shard));
                    read_unit(&path, &analysis.name, cell, Some(*shard))
                })
                .collect::<Result<Vec<_>>>()?;
            let unit = Unit {
                analysis: analysis.name.clone(),
                cell,
                shard: None,
                rows: cell_rows(parts, analysis),
            };
            write_unit(out, &unit)?;
            merged += 1;
        }
    }
    for dir in shards {
        super::shard::copy_tree(dir, "cells", out, true)?;
    }
    let (rows, files) = write_tables(out, record)?;
    Ok(SweepOutcome {
        out: out.to_path_buf(),
        shard: None,
        keys: record.grid.clone(),
        units_run: 0,
        units_kept: merged,
        rows,
        files,
    })
}

/// Whether `dir` holds a sweep's work (`progress/sweep.json`) rather than a replay shard.
pub fn is_sweep_folder(dir: &Path) -> bool {
    dir.join("progress/sweep.json").is_file()
}

/// The shard a folder ran, with its units (one per analysis and cell of `record`) checked to be
/// there and to read.
fn shard_of(dir: &Path, record: &SweepRecord) -> Result<Shard> {
    let not_shard = |reason: String| Error::ShardMismatch {
        shard: dir.to_path_buf(),
        reason,
    };
    let first = record
        .analyses
        .first()
        .ok_or(Error::Empty { what: "analyses" })?;
    let probe = dir.join("progress").join(&first.name);
    let io = |source| Error::Io {
        path: probe.clone(),
        source,
    };
    let mut shards: Vec<Shard> = Vec::new();
    for e in std::fs::read_dir(&probe).map_err(io)? {
        let name = e.map_err(io)?.file_name().to_string_lossy().into_owned();
        let parsed = name
            .strip_prefix("cell-0.shard-")
            .and_then(|r| r.strip_suffix(".json"))
            .and_then(|r| r.split_once("-of-"))
            .and_then(|(i, n)| format!("{i}/{n}").parse::<Shard>().ok());
        if let Some(s) = parsed {
            shards.push(s);
        }
    }
    shards.sort_by_key(|s| (s.count, s.index));
    let shard = match shards.as_slice() {
        [one] => *one,
        [] => return Err(not_shard(
            "not a shard of a sweep (no unit of cell 0 of a shard; was it run with --shard I/N?)"
                .into(),
        )),
        _ => {
            return Err(not_shard(format!(
                "holds the units of several shards ({})",
                shards
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    };
    for analysis in &record.analyses {
        for cell in 0..record.cells().len() {
            let path = unit_path(dir, &analysis.name, cell, Some(shard));
            if !path.is_file() {
                return Err(not_shard(format!(
                    "shard {shard} is not finished: {} is missing (finish it with `geomimic sweep --shard {shard} --resume`)",
                    path.display()
                )));
            }
            read_unit(&path, &analysis.name, cell, Some(shard))?;
        }
    }
    Ok(shard)
}

/// Quotes `s` for a POSIX shell: bare when it is made of safe characters, else in single quotes.
fn shell_quote(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c));
    if safe {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// The folder of shard `i` of the Slurm script's sweep into `out`: `<out>-shards/<i>`.
pub fn slurm_shard_dir(out: &Path, i: usize) -> PathBuf {
    let mut name = out.as_os_str().to_os_string();
    name.push("-shards");
    PathBuf::from(name).join(i.to_string())
}

/// A Slurm job-array script (`sbatch`) that runs the sweep `job.file` as `tasks` shards, one per
/// array task, each into [`slurm_shard_dir`] with `--resume` (a requeued task goes on where it
/// stopped), run by `exe` from `cwd`. Its comments give the commands that submit it and the
/// merge as a job that depends on the array; the merged folder has the bytes of the sweep run
/// from `cwd` unsharded. The sweep file is read and checked first.
pub fn slurm_script(job: &SweepJob, tasks: usize, exe: &Path, cwd: &Path) -> Result<String> {
    if tasks == 0 {
        return Err(SettingsError::Invalid {
            field: "emit-slurm",
            reason: "must be at least 1 task, got 0".into(),
        }
        .into());
    }
    let sweep = Sweep::read(&job.file)?;
    let absolute = |p: &Path| {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            cwd.join(p)
        }
    };
    let file = absolute(&job.file);
    let out = absolute(&job.out.clone().unwrap_or_else(|| default_out(&job.file)));
    let q = |p: &Path| shell_quote(&p.to_string_lossy());
    let stem = file
        .file_stem()
        .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
    let shards: Vec<String> = (0..tasks).map(|i| q(&slurm_shard_dir(&out, i))).collect();
    let merge = format!("{} merge {} --out {}", q(exe), shards.join(" "), q(&out));
    let trials = sweep.spec.trials;
    let cells = sweep.cells.len();
    let base = slurm_shard_dir(&out, 0);
    let shard_base = base.parent().unwrap_or(&out);
    Ok(format!(
        "#!/bin/bash\n\
         # geomimic sweep {file} as a Slurm job array: {tasks} shards of {cells} cells x \
         {trials} trials per strategy and analysis.\n\
         # Submit it and the merge after it:\n\
         #   jid=$(sbatch --parsable THIS_SCRIPT)\n\
         #   sbatch --dependency=afterok:$jid --job-name=geomimic-merge --wrap {merge_quoted}\n\
         #SBATCH --job-name=geomimic-sweep-{stem}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --output=geomimic-sweep-{stem}-%A_%a.log\n\
         set -euo pipefail\n\
         cd {cwd}\n\
         mkdir -p {shard_base}\n\
         exec {exe} sweep {file_q} --shard \"$SLURM_ARRAY_TASK_ID/{tasks}\" \\\n  \
         --out {shard_base}/\"$SLURM_ARRAY_TASK_ID\" --resume\n",
        file = file.display(),
        merge_quoted = shell_quote(&merge),
        last = tasks - 1,
        cwd = q(cwd),
        shard_base = q(shard_base),
        exe = q(exe),
        // As given: the script runs from `cwd`, and the file's path is part of the tables.
        file_q = q(&job.file),
    ))
}

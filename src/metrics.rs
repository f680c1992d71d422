//! A bundle's data model: `metrics.json` ([`Metrics`]) with its stages, trials, timings and
//! provenance. The bundle job writes it, `geomimic compare` reads it and the pages show it
//! ([`crate::report::bundle`]); it depends on neither.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::coords::System;
use crate::error::{Error, Result};
use crate::replay::sweep::{Controller, SuccessCount};
use crate::select::Criterion;
use crate::skill::{Skill, Strategy};

/// The bundle's `metrics.json`: the headline numbers of a bundle, for scripts and for
/// `geomimic compare`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Metrics {
    /// The analysis' name (the bundle's folder name).
    pub name: String,
    /// The deciding criterion (`metric` or `paper`).
    pub criterion: Criterion,
    /// Per stage: phase range, selected system and both criteria's winners.
    pub stages: Vec<StageMetrics>,
    /// Successful trials per strategy, in column order (Table 4).
    pub success: Vec<SuccessCount>,
    /// How the trials were run.
    pub trials: TrialMetrics,
    /// Wall-clock seconds of the analysis and of the replay (the only field that differs
    /// between two runs with the same seed).
    pub timings_s: Timings,
    /// Where the bundle came from.
    pub provenance: Provenance,
}

/// One stage of [`Metrics`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageMetrics {
    /// Stage index (phase order).
    pub index: usize,
    /// `[first, last]` phase of the stage's samples.
    pub phase_range: [f64; 2],
    /// The selected system.
    pub selected: System,
    /// The winner of each criterion.
    pub winners: Winners,
}

/// The winner of each selection criterion of a stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Winners {
    /// Smallest determinant with angles scaled by the mean radius.
    pub metric: System,
    /// Smallest determinant of eq. (11) as printed.
    pub paper: System,
}

/// How the trials of a bundle were run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialMetrics {
    /// Trials per strategy.
    pub per_strategy: usize,
    /// The sweep's seed.
    pub seed: u64,
    /// `impedance` or `ilqr`.
    pub controller: Controller,
}

/// Wall-clock seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timings {
    /// Reading the recordings and analysing them.
    pub analyze: f64,
    /// The replay sweep, its runs and figures.
    pub replay: f64,
    /// Where those went (absent in bundles written before it was measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parts: Option<TimingParts>,
}

/// The parts of a bundle's [`Timings`], wall-clock seconds unless said.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingParts {
    /// Reading the recordings and the analysis itself.
    pub read_and_analyse: f64,
    /// `analysis.json`, the determinants table and the analysis figures.
    pub analysis_outputs: f64,
    /// The trials, in parallel, with their MCAP runs written as they finish.
    pub trials: f64,
    /// Writing the MCAP runs, summed over the threads that wrote them (thread seconds, part of
    /// `trials`).
    pub runs_thread_s: f64,
    /// The success and trial tables.
    pub tables: f64,
    /// The replay figures.
    pub replay_figures: f64,
    /// The Rerun recording.
    pub rrd: f64,
}

impl TimingParts {
    /// Every part rounded to the millisecond.
    pub fn rounded(self) -> Self {
        let r = |v: f64| (v * 1e3).round() / 1e3;
        Self {
            read_and_analyse: r(self.read_and_analyse),
            analysis_outputs: r(self.analysis_outputs),
            trials: r(self.trials),
            runs_thread_s: r(self.runs_thread_s),
            tables: r(self.tables),
            replay_figures: r(self.replay_figures),
            rrd: r(self.rrd),
        }
    }
}

/// Provenance of a bundle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// geomimic's version.
    pub geomimic: String,
    /// The command that made the bundle, as typed (arguments joined by spaces).
    pub command: String,
    /// The analysis file.
    pub analysis: String,
    /// The recordings analysed, with their SHA-256.
    pub recordings: Vec<RecordingHash>,
}

/// A recording and its SHA-256.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingHash {
    /// Path as given by the analysis (lexically normalised, e.g. `recordings/x/a.mcap`).
    pub file: String,
    /// Hex SHA-256 of the file's bytes.
    pub sha256: String,
}

impl Metrics {
    /// The metrics of a bundle from its skill, its success counts and how it was made.
    pub fn new(
        skill: &Skill,
        success: Vec<SuccessCount>,
        trials: TrialMetrics,
        timings_s: Timings,
        provenance: Provenance,
    ) -> Self {
        Self {
            name: skill.name.clone(),
            criterion: skill.criterion,
            stages: skill
                .stages
                .iter()
                .map(|s| StageMetrics {
                    index: s.index,
                    phase_range: s.phase_range,
                    selected: s.selected,
                    winners: Winners {
                        metric: s.metric_winner,
                        paper: s.paper_winner,
                    },
                })
                .collect(),
            success,
            trials,
            timings_s,
            provenance,
        }
    }

    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let mut v = serde_json::to_vec_pretty(self).map_err(|source| Error::Json { source })?;
        v.push(b'\n');
        Ok(v)
    }

    /// Reads a `metrics.json`; a malformed one is an error naming the file.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_slice(&bytes).map_err(|source| Error::BadDocument {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The strongest single system: most successes among the strategies other than
    /// `optimal` (the first in column order on a tie).
    pub fn best_single(&self) -> Option<&SuccessCount> {
        self.success
            .iter()
            .filter(|c| c.strategy != Strategy::Optimal)
            .fold(None, |best: Option<&SuccessCount>, c| match best {
                Some(b) if b.successes >= c.successes => Some(b),
                _ => Some(c),
            })
    }

    /// The `optimal` strategy's count, if it ran.
    pub fn optimal(&self) -> Option<&SuccessCount> {
        self.success
            .iter()
            .find(|c| c.strategy == Strategy::Optimal)
    }
}

/// `a/./b/../c` as `a/c`, without touching the file system (a leading `..` is kept).
pub fn normalise(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out: Vec<Component<'_>> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match out.last() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                _ => out.push(c),
            },
            _ => out.push(c),
        }
    }
    out.iter().collect()
}

/// The recordings with their SHA-256, in the order given.
pub fn recording_hashes(files: &[PathBuf]) -> Result<Vec<RecordingHash>> {
    files
        .iter()
        .map(|f| {
            Ok(RecordingHash {
                file: normalise(f).to_string_lossy().replace('\\', "/"),
                sha256: crate::ingest::sha256_file(f)?,
            })
        })
        .collect()
}

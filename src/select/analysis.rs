//! The analysis pipeline (paper Sec. 4.1, 5.4, eq. 20): staging, per-stage coordinate-system
//! selection, GMR references per candidate and precision matrices.
//!
//! Steps: each take's time is normalised to a phase in [0, 1]; a staging GMM on
//! `[phase, position]` (Cartesian, time-based initialisation, Sec. 5.4) segments the samples;
//! each sample goes to its most responsible stage (or, with [`Staging::Phase`], to its slice
//! of K equal phase intervals, the staging GMM then being the slices' Gaussians: the paper's
//! manual segmentation of its simulated demonstrations, App. B.1); each stage's samples are fitted in every
//! candidate system and the configured criterion selects one (eq. 11, both criteria reported);
//! a Riemannian GMM over `[phase, point]` per candidate gives references by GMR; each stage's
//! precision is `Q_i = (Sigma_i + lambda I)^-1` of its selected system, and the precision over
//! phase is `Q(t) = sum_i h_i(t) Q_i` with `h_i(t)` the staging GMM's responsibilities of the
//! phase (the weights printed in eq. (20), `(t - mu_i)^T Sigma_i (t - mu_i)`, grow with the
//! distance to a stage, which cannot be intended). The `Q_i` of different stages live in the coordinates of their own
//! systems; the blend is eq. (20) as the paper uses it.

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, Vector2};
use serde::{Deserialize, Serialize};

use crate::coords::{Pose2, Pose3, PoseSet, System};
use crate::error::{Error, Result};
use crate::select::{Candidate, Criterion, SelectSettings, encode_poses, select};
use crate::stats::{
    EmStatus, GmmSettings, MeanSettings, fit_gmm, fit_gmm_to_labels, fit_riemannian_gmm, time_based,
};

/// How the samples are segmented into stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Staging {
    /// A GMM by EM on `[phase, position]`, time-based initialisation; each sample to its most
    /// responsible component (Sec. 5.4, the real-robot experiments). The default.
    #[default]
    Gmm,
    /// K equal phase intervals (pbdlib's time-based slices), each sample to its own; the
    /// staging GMM is the Gaussians of the slices, without EM. For demonstrations whose stages
    /// are known by construction (the paper segments its simulated ones by hand, App. B.1) and
    /// whose spatial spread would otherwise make EM cluster in space rather than in time.
    Phase,
}

/// An analysis, as `analyses/*.toml` describe it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSettings {
    /// Name; the report goes to `reports/<name>/`.
    pub name: String,
    /// Recordings: files, folders (their `*.mcap`), or `folder/prefix*suffix` patterns.
    /// Relative paths are relative to the analysis file's folder.
    pub recordings: Vec<PathBuf>,
    /// Number of stages (staging GMM components). Default 4.
    #[serde(default = "default_stages")]
    pub stages: usize,
    /// How the stages are found. Default `gmm`.
    #[serde(default)]
    pub staging: Staging,
    /// Candidate systems; default: all for the poses' dimension.
    #[serde(default)]
    pub candidates: Option<Vec<System>>,
    /// The deciding criterion. Default `metric`.
    #[serde(default)]
    pub criterion: Criterion,
    /// `lambda`, added to covariances for densities and precisions. Default 1e-6.
    #[serde(default = "default_regularization")]
    pub regularization: f64,
    /// Seed (for anything random). Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Number of phases at which references and precisions are evaluated. Default 101.
    #[serde(default = "default_points")]
    pub reference_points: usize,
}

fn default_stages() -> usize {
    4
}
fn default_regularization() -> f64 {
    1e-6
}
fn default_points() -> usize {
    101
}

impl AnalysisSettings {
    /// Reads and validates an analysis file; recording paths are resolved against its folder.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut s: Self = toml::from_str(&text).map_err(|e| Error::InvalidSetting {
            field: "analysis",
            reason: format!("{}: {e}", path.display()),
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        s.recordings = s
            .recordings
            .iter()
            .map(|r| {
                if r.is_absolute() {
                    r.clone()
                } else {
                    base.join(r)
                }
            })
            .collect();
        s.validate()?;
        Ok(s)
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let bad =
            |field: &'static str, reason: String| Err(Error::InvalidSetting { field, reason });
        if self.name.trim().is_empty() || self.name.contains(['/', '\\']) {
            return bad(
                "name",
                format!("`{}` is not a usable folder name", self.name),
            );
        }
        if self.recordings.is_empty() {
            return bad("recordings", "no recordings listed".into());
        }
        if self.stages == 0 {
            return bad("stages", "must be at least 1".into());
        }
        if !(self.regularization.is_finite() && self.regularization > 0.0) {
            return bad(
                "regularization",
                format!("must be positive, got {}", self.regularization),
            );
        }
        if self.reference_points < 2 {
            return bad("reference_points", "must be at least 2".into());
        }
        Ok(())
    }
}

/// A candidate's numbers in one stage.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageCandidate {
    /// System.
    pub name: &'static str,
    /// Excluded (cannot represent some samples).
    pub excluded: bool,
    /// `|Sigma|`.
    pub determinant: Option<f64>,
    /// `|S Sigma S|`.
    pub metric_determinant: Option<f64>,
    /// The mean point (ambient coordinates).
    pub mean: Option<Vec<f64>>,
    /// The covariance (tangent coordinates).
    pub covariance: Option<Vec<Vec<f64>>>,
}

/// One stage.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stage {
    /// 0-based index (in time order).
    pub index: usize,
    /// Smallest and largest phase of its samples.
    pub phase_range: [f64; 2],
    /// Number of samples.
    pub samples: usize,
    /// The selected system (configured criterion).
    pub selected: &'static str,
    /// Winners under both criteria.
    pub winners: Winners,
    /// Every candidate.
    pub candidates: Vec<StageCandidate>,
}

/// Winners under both criteria.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Winners {
    /// Under `metric`.
    pub metric: &'static str,
    /// Under `paper`.
    pub paper: &'static str,
}

/// Stage of every sample of a take.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Assignment {
    /// The take's file name.
    pub take: String,
    /// Stage index per `/demo/ee_pose` message, in order.
    pub stage: Vec<usize>,
}

/// The staging GMM.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StagingGmm {
    /// Weights.
    pub weights: Vec<f64>,
    /// Means `[phase, position...]`.
    pub means: Vec<Vec<f64>>,
    /// Covariances.
    pub covariances: Vec<Vec<Vec<f64>>>,
    /// Log-likelihood.
    pub log_likelihood: f64,
    /// EM iterations.
    pub iterations: usize,
    /// How EM ended.
    pub status: EmStatus,
}

/// References of one candidate over phase.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reference {
    /// Phases.
    pub phase: Vec<f64>,
    /// Mean points.
    pub mean: Vec<Vec<f64>>,
    /// Covariances (tangent coordinates at the mean).
    pub covariance: Vec<Vec<Vec<f64>>>,
}

/// Precision over phase.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Precision {
    /// Phases.
    pub phase: Vec<f64>,
    /// The system of the most responsible stage at each phase.
    pub selected: Vec<&'static str>,
    /// `Q(t)`.
    pub matrices: Vec<Vec<Vec<f64>>>,
    /// Each stage's `Q_i`.
    pub stages: Vec<Vec<Vec<f64>>>,
}

/// The result of an analysis (`analysis.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    /// Name.
    pub name: String,
    /// The deciding criterion.
    pub criterion: &'static str,
    /// 2 or 3.
    pub dimension: usize,
    /// The takes, in order.
    pub takes: Vec<String>,
    /// Stages in time order.
    pub stages: Vec<Stage>,
    /// Sample assignments.
    pub assignments: Vec<Assignment>,
    /// The staging GMM.
    pub gmm: StagingGmm,
    /// References per candidate system (BTreeMap: sorted by name).
    pub references: std::collections::BTreeMap<&'static str, Reference>,
    /// Precision over phase.
    pub precision: Precision,
}

/// One take's demonstrated poses, as the analysis needs them.
#[derive(Debug, Clone, PartialEq)]
pub struct TakeData {
    /// The take's file name.
    pub name: String,
    /// 2 for planar demonstrations, else 3.
    pub dimension: usize,
    /// `(log time ns, pose)` of every `/demo/ee_pose` message, in order.
    pub samples: Vec<(u64, Pose3)>,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

/// The phase of every sample of a take: `(t - t_0) / (t_end - t_0)`, or 0 for a single sample.
fn phases(times: &[u64]) -> Vec<f64> {
    let (a, b) = (times[0], times[times.len() - 1]);
    times
        .iter()
        .map(|t| {
            if b > a {
                (t - a) as f64 / (b - a) as f64
            } else {
                0.0
            }
        })
        .collect()
}

/// Runs an analysis on takes already read.
pub fn analyze_takes(settings: &AnalysisSettings, takes: &[TakeData]) -> Result<Analysis> {
    settings.validate()?;
    let dimension = takes.first().map_or(3, |t| t.dimension);
    if let Some(t) = takes.iter().find(|t| t.dimension != dimension) {
        return Err(Error::NoData(format!(
            "{}: {}-D among {dimension}-D takes",
            t.name, t.dimension
        )));
    }
    // Samples: phase, take index, pose.
    let mut phase = Vec::new();
    let mut owner = Vec::new();
    let mut poses3: Vec<Pose3> = Vec::new();
    let mut names = Vec::new();
    if takes.is_empty() {
        return Err(Error::NoData("no takes to analyse".into()));
    }
    for (k, t) in takes.iter().enumerate() {
        let p = &t.samples;
        if p.is_empty() {
            return Err(Error::NoData(format!(
                "{}: no /demo/ee_pose messages",
                t.name
            )));
        }
        names.push(t.name.clone());
        let times: Vec<u64> = p.iter().map(|s| s.0).collect();
        phase.extend(phases(&times));
        owner.extend(std::iter::repeat_n(k, p.len()));
        poses3.extend(p.iter().map(|s| s.1));
    }
    let n = poses3.len();
    let k = settings.stages;
    // Staging GMM on [phase, position] (Cartesian).
    let d = 1 + dimension;
    let mut data = DMatrix::zeros(n, d);
    for i in 0..n {
        data[(i, 0)] = phase[i];
        for j in 0..dimension {
            data[(i, 1 + j)] = poses3[i].position[j];
        }
    }
    let gmm_settings = GmmSettings {
        components: k,
        regularization: settings.regularization,
        seed: settings.seed,
        ..GmmSettings::default()
    };
    let (staging, stage_of) = match settings.staging {
        Staging::Gmm => {
            let staging = fit_gmm(&data, &gmm_settings)?;
            // Order stages by their time mean.
            let mut order: Vec<usize> = (0..k).collect();
            order.sort_by(|a, b| staging.gmm.means[*a][0].total_cmp(&staging.gmm.means[*b][0]));
            let mut rank = vec![0; k];
            for (i, &c) in order.iter().enumerate() {
                rank[c] = i;
            }
            let (resp, _) = staging.gmm.responsibilities(&data)?;
            let stage_of: Vec<usize> = (0..n)
                .map(|i| {
                    let best = (0..k)
                        .max_by(|a, b| resp[(i, *a)].total_cmp(&resp[(i, *b)]))
                        .unwrap_or(0);
                    rank[best]
                })
                .collect();
            // The staging GMM in stage order, so that component i is stage i.
            let mut staging = staging;
            let gmm = &staging.gmm;
            staging.gmm = crate::stats::Gmm {
                weights: order.iter().map(|&c| gmm.weights[c]).collect(),
                means: order.iter().map(|&c| gmm.means[c].clone()).collect(),
                covariances: order.iter().map(|&c| gmm.covariances[c].clone()).collect(),
            };
            (staging, stage_of)
        }
        Staging::Phase => {
            // Slices of the phase column, which spans [0, 1] exactly: stage i is [i/K, (i+1)/K).
            let labels = time_based(&data, k);
            (fit_gmm_to_labels(&data, &labels, &gmm_settings)?, labels)
        }
    };
    let to_set = |idx: &[usize]| -> PoseSet {
        if dimension == 2 {
            PoseSet::Planar(
                idx.iter()
                    .map(|&i| {
                        let p = &poses3[i];
                        let (_, _, yaw) = p.orientation.euler_angles();
                        Pose2 {
                            position: Vector2::new(p.position.x, p.position.y),
                            heading: yaw,
                        }
                    })
                    .collect(),
            )
        } else {
            PoseSet::Spatial(idx.iter().map(|&i| poses3[i]).collect())
        }
    };
    let select_settings = SelectSettings {
        criterion: settings.criterion,
        candidates: settings.candidates.clone(),
        mean: MeanSettings::default(),
    };
    let mut stages = Vec::with_capacity(k);
    let mut stage_q = Vec::with_capacity(k);
    let mut stage_system = Vec::with_capacity(k);
    for s in 0..k {
        let idx: Vec<usize> = (0..n).filter(|i| stage_of[*i] == s).collect();
        if idx.is_empty() {
            return Err(Error::NoData(format!(
                "stage {s} has no samples; use fewer stages"
            )));
        }
        let sel = select(&to_set(&idx), &select_settings)?;
        let candidates = sel
            .candidates
            .iter()
            .map(|c| match c {
                Candidate::Fitted(f) => StageCandidate {
                    name: f.system.name(),
                    excluded: false,
                    determinant: Some(f.paper.determinant),
                    metric_determinant: Some(f.metric.determinant),
                    mean: Some(f.gaussian.mean.clone()),
                    covariance: Some(rows(&f.gaussian.covariance)),
                },
                Candidate::Excluded(e) => StageCandidate {
                    name: e.system.name(),
                    excluded: true,
                    determinant: None,
                    metric_determinant: None,
                    mean: None,
                    covariance: None,
                },
            })
            .collect();
        let fit = sel
            .fit(sel.selected)
            .ok_or_else(|| Error::NoData("selected system has no fit".into()))?;
        let mut cov = fit.gaussian.covariance.clone();
        for i in 0..cov.nrows() {
            cov[(i, i)] += settings.regularization;
        }
        let q = cov
            .clone()
            .cholesky()
            .ok_or(Error::NotPositiveDefinite {
                dimension: cov.nrows(),
            })?
            .inverse();
        stage_q.push(q);
        stage_system.push(sel.selected);
        let (lo, hi) = idx
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &i| {
                (a.min(phase[i]), b.max(phase[i]))
            });
        stages.push(Stage {
            index: s,
            phase_range: [lo, hi],
            samples: idx.len(),
            selected: sel.selected.name(),
            winners: Winners {
                metric: sel.metric_winner.name(),
                paper: sel.paper_winner.name(),
            },
            candidates,
        });
    }
    // References per candidate by Riemannian GMR over phase.
    let grid: Vec<f64> = (0..settings.reference_points)
        .map(|i| i as f64 / (settings.reference_points - 1) as f64)
        .collect();
    let all: Vec<usize> = (0..n).collect();
    let everything = to_set(&all);
    let mut references = std::collections::BTreeMap::new();
    for system in select_settings.candidate_list(dimension) {
        let Ok(points) = encode_poses(system, &everything)? else {
            continue;
        };
        let manifold = system.manifold(dimension)?;
        let fit = fit_riemannian_gmm(
            &manifold,
            &phase,
            &points,
            &gmm_settings,
            &MeanSettings::default(),
        )?;
        let mut r = Reference {
            phase: grid.clone(),
            mean: Vec::with_capacity(grid.len()),
            covariance: Vec::with_capacity(grid.len()),
        };
        for &t in &grid {
            let p = fit.gmm.regress(t, &MeanSettings::default())?;
            r.mean.push(p.mean);
            r.covariance.push(rows(&p.covariance));
        }
        references.insert(system.name(), r);
    }
    // Precision over phase, blended with the staging responsibilities of the phase alone.
    let mut precision = Precision {
        phase: grid.clone(),
        selected: Vec::with_capacity(grid.len()),
        matrices: Vec::with_capacity(grid.len()),
        stages: stage_q.iter().map(rows).collect(),
    };
    for &t in &grid {
        let log_w: Vec<f64> = (0..k)
            .map(|c| {
                let m = staging.gmm.means[c][0];
                let v = staging.gmm.covariances[c][(0, 0)];
                staging.gmm.weights[c].max(f64::MIN_POSITIVE).ln()
                    - 0.5 * ((2.0 * std::f64::consts::PI * v).ln() + (t - m).powi(2) / v)
            })
            .collect();
        let mx = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = log_w.iter().map(|v| (v - mx).exp()).collect();
        let z: f64 = w.iter().sum();
        let dq = stage_q[0].nrows();
        let mut q = DMatrix::zeros(dq, dq);
        let mut best = (0, f64::NEG_INFINITY);
        for c in 0..k {
            q += &stage_q[c] * (w[c] / z);
            if w[c] > best.1 {
                best = (c, w[c]);
            }
        }
        precision.selected.push(stage_system[best.0].name());
        precision.matrices.push(rows(&q));
    }
    let assignments = takes
        .iter()
        .enumerate()
        .map(|(t, _)| Assignment {
            take: names[t].clone(),
            stage: (0..n)
                .filter(|i| owner[*i] == t)
                .map(|i| stage_of[i])
                .collect(),
        })
        .collect();
    let gmm = StagingGmm {
        weights: staging.gmm.weights.clone(),
        means: staging
            .gmm
            .means
            .iter()
            .map(|m| m.iter().copied().collect())
            .collect(),
        covariances: staging.gmm.covariances.iter().map(rows).collect(),
        log_likelihood: staging.log_likelihood,
        iterations: staging.iterations,
        status: staging.status,
    };
    Ok(Analysis {
        name: settings.name.clone(),
        criterion: settings.criterion.name(),
        dimension,
        takes: names,
        stages,
        assignments,
        gmm,
        references,
        precision,
    })
}

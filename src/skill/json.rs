//! `analysis.json`: the Skill written as JSON and read back. Matrices are rows of numbers here
//! and only here; writing what was read gives the same bytes.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::model::{
    Assignment, Precision, Reference, ReferenceEm, Skill, Stage, StageCandidate, StageFit,
    StagingGmm,
};
use crate::coords::{Dimension, Pose3, System};
use crate::error::{Error, Result};
use crate::select::Criterion;
use crate::stats::{EmStatus, Gmm, MeanStatus};

type Rows = Vec<Vec<f64>>;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CandidateJson {
    name: System,
    excluded: bool,
    determinant: Option<f64>,
    metric_determinant: Option<f64>,
    mean: Option<Vec<f64>>,
    covariance: Option<Rows>,
    precision: Option<Rows>,
    /// `converged` or `max_iterations` (a fitted candidate's Fréchet mean).
    mean_status: Option<MeanStatus>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WinnersJson {
    metric: System,
    paper: System,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StageJson {
    index: usize,
    phase_range: [f64; 2],
    samples: usize,
    selected: System,
    winners: WinnersJson,
    candidates: Vec<CandidateJson>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AssignmentJson {
    take: String,
    stage: Vec<usize>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GmmJson {
    weights: Vec<f64>,
    means: Rows,
    covariances: Vec<Rows>,
    log_likelihood: f64,
    iterations: usize,
    status: EmStatus,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReferenceJson {
    phase: Vec<f64>,
    mean: Rows,
    covariance: Vec<Rows>,
    /// Absent in files written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    em: Option<ReferenceEmJson>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReferenceEmJson {
    status: EmStatus,
    iterations: usize,
    log_likelihood: f64,
    history: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PrecisionJson {
    phase: Vec<f64>,
    responsibilities: Rows,
    selected: Vec<System>,
    matrices: Vec<Rows>,
    stages: Vec<Rows>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SkillJson {
    name: String,
    criterion: Criterion,
    dimension: Dimension,
    /// The recordings' task.
    #[serde(default)]
    task: String,
    /// The recordings' object (primitive, dimensions, hinge).
    object: crate::object::ObjectSpec,
    regularization: f64,
    /// x, y, z, qw, qx, qy, qz.
    start_pose: [f64; 7],
    /// The first poses' covariance about `start_pose` (Cartesian tangent coordinates).
    start_covariance: Rows,
    /// Each take's last pose, x, y, z, qw, qx, qy, qz.
    end_poses: Vec<[f64; 7]>,
    duration_s: f64,
    takes: Vec<String>,
    stages: Vec<StageJson>,
    assignments: Vec<AssignmentJson>,
    gmm: GmmJson,
    /// Sorted by the system's name.
    references: BTreeMap<String, ReferenceJson>,
    precision: PrecisionJson,
}

fn rows(m: &DMatrix<f64>) -> Rows {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn matrix(field: &str, r: &Rows) -> Result<DMatrix<f64>> {
    let n = r.len();
    let m = r.first().map_or(0, Vec::len);
    if let Some(bad) = r.iter().position(|row| row.len() != m) {
        return Err(malformed(
            field,
            format!("row {bad} has {} entries, row 0 has {m}", r[bad].len()),
        ));
    }
    if r.iter().flatten().any(|v| !v.is_finite()) {
        return Err(malformed(field, "a non-finite entry".into()));
    }
    Ok(DMatrix::from_fn(n, m, |i, j| r[i][j]))
}

fn vector(field: &str, v: &[f64]) -> Result<DVector<f64>> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(malformed(field, "a non-finite entry".into()));
    }
    Ok(DVector::from_column_slice(v))
}

/// `[x, y, z, qw, qx, qy, qz]`.
pub fn pose_seven(p: &Pose3) -> [f64; 7] {
    let (t, q) = (p.position, p.orientation);
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

fn seven_pose(field: &str, v: &[f64; 7]) -> Result<Pose3> {
    let q = nalgebra::Quaternion::new(v[3], v[4], v[5], v[6]);
    if v.iter().any(|x| !x.is_finite()) || q.norm() < 1e-9 {
        return Err(malformed(field, format!("not a pose: {v:?}")));
    }
    Ok(Pose3 {
        position: nalgebra::Vector3::new(v[0], v[1], v[2]),
        // Written unit, read back bit for bit (normalising again could change the last bit).
        orientation: if (q.norm() - 1.0).abs() < 1e-12 {
            nalgebra::UnitQuaternion::new_unchecked(q)
        } else {
            nalgebra::UnitQuaternion::from_quaternion(q)
        },
    })
}

fn malformed(field: &str, reason: String) -> Error {
    Error::MalformedSkill {
        path: None,
        field: field.to_string(),
        reason,
    }
}

impl Skill {
    /// `analysis.json`'s text: pretty-printed JSON.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let json = SkillJson {
            name: self.name.clone(),
            criterion: self.criterion,
            dimension: self.dimension,
            task: self.task.clone(),
            object: self.object.clone(),
            regularization: self.regularization,
            start_pose: pose_seven(&self.start_pose),
            start_covariance: rows(&self.start_covariance),
            end_poses: self.end_poses.iter().map(pose_seven).collect(),
            duration_s: self.duration,
            takes: self.takes.clone(),
            stages: self
                .stages
                .iter()
                .map(|s| StageJson {
                    index: s.index,
                    phase_range: s.phase_range,
                    samples: s.samples,
                    selected: s.selected,
                    winners: WinnersJson {
                        metric: s.metric_winner,
                        paper: s.paper_winner,
                    },
                    candidates: s
                        .candidates
                        .iter()
                        .map(|c| CandidateJson {
                            name: c.system,
                            excluded: c.fit.is_none(),
                            determinant: c.fit.as_ref().map(|f| f.determinant),
                            metric_determinant: c.fit.as_ref().map(|f| f.metric_determinant),
                            mean: c.fit.as_ref().map(|f| f.mean.iter().copied().collect()),
                            covariance: c.fit.as_ref().map(|f| rows(&f.covariance)),
                            precision: c.fit.as_ref().map(|f| rows(&f.precision)),
                            mean_status: c.fit.as_ref().map(|f| f.mean_status),
                        })
                        .collect(),
                })
                .collect(),
            assignments: self
                .assignments
                .iter()
                .map(|a| AssignmentJson {
                    take: a.take.clone(),
                    stage: a.stage.clone(),
                })
                .collect(),
            gmm: GmmJson {
                weights: self.staging.gmm.weights.clone(),
                means: self
                    .staging
                    .gmm
                    .means
                    .iter()
                    .map(|m| m.iter().copied().collect())
                    .collect(),
                covariances: self.staging.gmm.covariances.iter().map(rows).collect(),
                log_likelihood: self.staging.log_likelihood,
                iterations: self.staging.iterations,
                status: self.staging.status,
            },
            references: self
                .references
                .iter()
                .map(|r| {
                    (
                        r.system.name().to_string(),
                        ReferenceJson {
                            phase: r.phase.clone(),
                            mean: r.mean.iter().map(|m| m.iter().copied().collect()).collect(),
                            covariance: r.covariance.iter().map(rows).collect(),
                            em: r.em.as_ref().map(|e| ReferenceEmJson {
                                status: e.status,
                                iterations: e.iterations,
                                log_likelihood: e.log_likelihood,
                                history: e.history.clone(),
                            }),
                        },
                    )
                })
                .collect(),
            precision: PrecisionJson {
                phase: self.precision.phase.clone(),
                responsibilities: self.precision.responsibilities.clone(),
                selected: self.precision.selected.clone(),
                matrices: self.precision.matrices.iter().map(rows).collect(),
                stages: self.precision.stages.iter().map(rows).collect(),
            },
        };
        serde_json::to_vec_pretty(&json).map_err(|e| malformed("analysis", e.to_string()))
    }

    /// Reads a Skill from `analysis.json`'s text; `source` names it in errors.
    pub fn from_json(text: &[u8], source: &Path) -> Result<Self> {
        let j: SkillJson = serde_json::from_slice(text).map_err(|e| Error::SkillJson {
            path: source.to_path_buf(),
            source: e,
        })?;
        Self::from_parsed(j).map_err(|e| match e {
            Error::MalformedSkill {
                path: None,
                field,
                reason,
            } => Error::MalformedSkill {
                path: Some(source.to_path_buf()),
                field,
                reason,
            },
            other => other,
        })
    }

    /// The Skill of parsed `analysis.json`, checked field by field.
    fn from_parsed(j: SkillJson) -> Result<Self> {
        let stages = read_stages(j.stages)?;
        let gmm = read_gmm(&j.gmm, stages.len())?;
        let g = j.gmm;
        let references = read_references(j.references, j.dimension)?;
        let precision = read_precision(j.precision)?;
        if !(j.duration_s.is_finite() && j.duration_s > 0.0) {
            return Err(malformed(
                "duration_s",
                format!("must be positive, got {}", j.duration_s),
            ));
        }
        if j.end_poses.len() != j.takes.len() {
            return Err(malformed(
                "end_poses",
                format!(
                    "{} poses for {} takes (one per take)",
                    j.end_poses.len(),
                    j.takes.len()
                ),
            ));
        }
        let start_covariance = matrix("start_covariance", &j.start_covariance)?;
        let d = if j.dimension.is_planar() { 3 } else { 6 };
        if start_covariance.shape() != (d, d) {
            return Err(malformed(
                "start_covariance",
                format!(
                    "must be {d} x {d} for {}-D poses, got {} x {}",
                    j.dimension,
                    start_covariance.nrows(),
                    start_covariance.ncols()
                ),
            ));
        }
        Ok(Skill {
            name: j.name,
            criterion: j.criterion,
            dimension: j.dimension,
            task: j.task,
            object: j.object,
            regularization: j.regularization,
            start_pose: seven_pose("start_pose", &j.start_pose)?,
            start_covariance,
            end_poses: j
                .end_poses
                .iter()
                .enumerate()
                .map(|(i, p)| seven_pose(&format!("end_poses[{i}]"), p))
                .collect::<Result<Vec<_>>>()?,
            duration: j.duration_s,
            takes: j.takes,
            stages,
            assignments: j
                .assignments
                .into_iter()
                .map(|a| Assignment {
                    take: a.take,
                    stage: a.stage,
                })
                .collect(),
            staging: StagingGmm {
                gmm,
                log_likelihood: g.log_likelihood,
                iterations: g.iterations,
                status: g.status,
            },
            references,
            precision,
        })
    }

    /// Reads `analysis.json`.
    ///
    /// # Example
    ///
    /// The planar grasp's skill as the main job stored it: two stages, each in the system
    /// its demonstrations agree in best.
    ///
    /// ```
    /// use geomimic::coords::Dimension;
    /// use geomimic::skill::Skill;
    /// let skill = Skill::read("reports/baselines/planar-grasp/analysis.json".as_ref())?;
    /// assert_eq!((skill.name.as_str(), skill.dimension), ("planar-grasp", Dimension::Planar));
    /// for stage in &skill.stages {
    ///     println!("{:?}: {}", stage.phase_range, stage.selected);
    /// }
    /// # Ok::<(), geomimic::Error>(())
    /// ```
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&bytes, path)
    }
}

/// The stages with their candidates, checked: a fitted candidate has every part of its fit.
fn read_stages(json: Vec<StageJson>) -> Result<Vec<Stage>> {
    let mut stages = Vec::with_capacity(json.len());
    for (i, s) in json.into_iter().enumerate() {
        let mut candidates = Vec::with_capacity(s.candidates.len());
        for (k, c) in s.candidates.into_iter().enumerate() {
            let field = format!("stages[{i}].candidates[{k}]");
            let fit = match (c.excluded, c.determinant, c.metric_determinant, c.mean, c.covariance, c.precision, c.mean_status) {
                (true, ..) => None,
                (false, Some(d), Some(md), Some(mean), Some(cov), Some(q), Some(mean_status)) => Some(StageFit {
                    determinant: d,
                    metric_determinant: md,
                    mean: vector(&format!("{field}.mean"), &mean)?,
                    covariance: matrix(&format!("{field}.covariance"), &cov)?,
                    precision: matrix(&format!("{field}.precision"), &q)?,
                    mean_status,
                }),
                _ => return Err(malformed(&field, "a fitted candidate needs determinant, metric_determinant, mean, covariance, precision and mean_status".into())),
            };
            candidates.push(StageCandidate {
                system: c.name,
                fit,
            });
        }
        stages.push(Stage {
            index: s.index,
            phase_range: s.phase_range,
            samples: s.samples,
            selected: s.selected,
            metric_winner: s.winners.metric,
            paper_winner: s.winners.paper,
            candidates,
        });
    }
    Ok(stages)
}

/// The staging GMM, one component per stage.
fn read_gmm(g: &GmmJson, stages: usize) -> Result<Gmm> {
    let gmm = Gmm {
        weights: g.weights.clone(),
        means: g
            .means
            .iter()
            .enumerate()
            .map(|(i, m)| vector(&format!("gmm.means[{i}]"), m))
            .collect::<Result<_>>()?,
        covariances: g
            .covariances
            .iter()
            .enumerate()
            .map(|(i, c)| matrix(&format!("gmm.covariances[{i}]"), c))
            .collect::<Result<_>>()?,
    };
    if gmm.means.len() != stages || gmm.covariances.len() != stages || gmm.weights.len() != stages {
        return Err(malformed(
            "gmm",
            format!("{} stages but {} components", stages, gmm.means.len()),
        ));
    }
    Ok(gmm)
}

/// A reference's EM record, checked: one log-likelihood per iteration and the start, the last
/// the record's.
fn read_reference_em(name: &str, e: ReferenceEmJson) -> Result<ReferenceEm> {
    let field = format!("references.{name}.em");
    if e.history.len() != e.iterations + 1 || e.history.last() != Some(&e.log_likelihood) {
        return Err(malformed(
            &field,
            format!(
                "{} iterations need {} log-likelihoods, the last the record's, got {}",
                e.iterations,
                e.iterations + 1,
                e.history.len()
            ),
        ));
    }
    if e.history.iter().any(|v| !v.is_finite()) || !e.log_likelihood.is_finite() {
        return Err(malformed(&field, "log-likelihoods must be finite".into()));
    }
    Ok(ReferenceEm {
        status: e.status,
        iterations: e.iterations,
        log_likelihood: e.log_likelihood,
        history: e.history,
    })
}

/// Each candidate system's reference over phase, in reporting order (as the analysis made
/// them).
fn read_references(
    json: BTreeMap<String, ReferenceJson>,
    dimension: Dimension,
) -> Result<Vec<Reference>> {
    let mut references = Vec::with_capacity(json.len());
    for (name, r) in json {
        let system: System = name.parse()?;
        if r.phase.len() < 2 || r.mean.len() != r.phase.len() || r.covariance.len() != r.phase.len()
        {
            return Err(malformed(
                &format!("references.{name}"),
                "phase, mean and covariance need the same length, at least 2".into(),
            ));
        }
        references.push(Reference {
            system,
            mean: r
                .mean
                .iter()
                .enumerate()
                .map(|(i, m)| vector(&format!("references.{name}.mean[{i}]"), m))
                .collect::<Result<_>>()?,
            covariance: r
                .covariance
                .iter()
                .enumerate()
                .map(|(i, c)| matrix(&format!("references.{name}.covariance[{i}]"), c))
                .collect::<Result<_>>()?,
            em: r.em.map(|e| read_reference_em(&name, e)).transpose()?,
            phase: r.phase,
        });
    }
    // In reporting order, as the analysis made them.
    let order = System::candidates(dimension);
    references.sort_by_key(|r| {
        order
            .iter()
            .position(|s| *s == r.system)
            .unwrap_or(usize::MAX)
    });
    Ok(references)
}

/// The precision matrices over phase and per stage.
fn read_precision(p: PrecisionJson) -> Result<Precision> {
    Ok(Precision {
        matrices: p
            .matrices
            .iter()
            .enumerate()
            .map(|(i, m)| matrix(&format!("precision.matrices[{i}]"), m))
            .collect::<Result<_>>()?,
        stages: p
            .stages
            .iter()
            .enumerate()
            .map(|(i, m)| matrix(&format!("precision.stages[{i}]"), m))
            .collect::<Result<_>>()?,
        phase: p.phase,
        responsibilities: p.responsibilities,
        selected: p.selected,
    })
}

//! The analysis pipeline, step by step: samples and phases, staging, per-stage selection,
//! references, precisions.

use crate::error::{Error, McapError, Result};
use std::path::Path;

use nalgebra::DMatrix;

use super::model::{
    Assignment, Precision, Reference, ReferenceEm, Skill, Stage, StageCandidate, StageFit,
    StagingGmm, argmax, blend, responsibilities, stage_precision,
};
use super::settings::{AnalysisSettings, ReferenceFit, Staging};
use crate::coords::{Dimension, Pose2, Pose3, PoseSet, System};
use crate::manifold::{Manifold, Points};
use crate::select::{Candidate, SelectSettings, encode_poses, select};
use crate::stats::{
    Gmm, GmmFit, GmmSettings, MeanSettings, fit_gmm, fit_gmm_to_labels, fit_riemannian_gmm,
    fit_riemannian_gmm_to_labels, frechet_mean_known, phase_slices, tangent_covariance, time_based,
};
use crate::store::read_take;

/// One take's demonstrated poses, as the analysis needs them.
#[derive(Debug, Clone, PartialEq)]
pub struct TakeData {
    /// The take's file name.
    pub name: String,
    /// 2 for planar demonstrations, else 3.
    pub dimension: Dimension,
    /// The task named in its metadata (empty without metadata).
    pub task: String,
    /// The object named in its metadata (the default, no primitive, without metadata).
    pub object: crate::object::ObjectSpec,
    /// `(log time ns, pose)` of every `/demo/ee_pose` message, in order.
    pub samples: Vec<(u64, Pose3)>,
}

impl TakeData {
    /// Reads a recording's demonstrated poses; a damaged recording is an error.
    pub fn read(path: &Path) -> Result<Self> {
        let t = read_take(path)?;
        if let Some(w) = t.warnings.first() {
            return Err(McapError::Damaged {
                path: path.to_path_buf(),
                message: w.to_string(),
            }
            .into());
        }
        Ok(Self {
            name: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            dimension: t
                .meta
                .as_ref()
                .map_or(Dimension::Spatial, |m| m.dimension()),
            task: t.meta.as_ref().map(|m| m.task.clone()).unwrap_or_default(),
            object: t
                .meta
                .as_ref()
                .map(|m| m.object.clone())
                .unwrap_or_default(),
            samples: t.demo_poses().iter().map(|p| (p.time, p.pose)).collect(),
        })
    }

    /// The phase of each sample ([`phases`]).
    pub fn phases(&self) -> Vec<f64> {
        let times: Vec<u64> = self.samples.iter().map(|s| s.0).collect();
        phases(&times)
    }
}

/// The task and object that every take names: the first take's, checked against the others;
/// a task that needs a hinge (`box-opening`) must have one.
fn common_object(takes: &[TakeData]) -> Result<(String, crate::object::ObjectSpec)> {
    let Some(first) = takes.first() else {
        return Ok((String::new(), crate::object::ObjectSpec::default()));
    };
    for t in &takes[1..] {
        if t.object != first.object || t.task != first.task {
            return Err(Error::ObjectMismatch {
                take: t.name.clone(),
                first: first.name.clone(),
                got: format!("{} {}", t.task, t.object),
                expected: format!("{} {}", first.task, first.object),
            });
        }
    }
    if first.task == "box-opening" && first.object.hinge.is_none() {
        return Err(Error::MissingHinge {
            take: first.name.clone(),
        });
    }
    Ok((first.task.clone(), first.object.clone()))
}

/// The phase of every sample of a take, from its log times:
/// `s = (t - t_0) / (t_end - t_0)` in [0, 1] (0 for a take of one sample). The analysis, the
/// figures and the controllers all use this one definition; uneven sampling is respected.
pub fn phases(times: &[u64]) -> Vec<f64> {
    let (Some(&a), Some(&b)) = (times.first(), times.last()) else {
        return Vec::new();
    };
    times
        .iter()
        .map(|t| {
            if b > a {
                t.saturating_sub(a) as f64 / (b - a) as f64
            } else {
                0.0
            }
        })
        .collect()
}

/// The planar pose of a demonstrated pose ([`Pose3::to_planar`]): the analysis's projection.
pub fn planar(p: &Pose3) -> Pose2 {
    p.to_planar()
}

/// All samples of an analysis: phase, owning take, pose.
struct Samples {
    dimension: Dimension,
    phase: Vec<f64>,
    owner: Vec<usize>,
    poses: Vec<Pose3>,
    names: Vec<String>,
}

impl Samples {
    fn collect(takes: &[TakeData]) -> Result<Self> {
        let first = takes.first().ok_or(Error::NoTakes)?;
        let dimension = first.dimension;
        let mut s = Self {
            dimension,
            phase: Vec::new(),
            owner: Vec::new(),
            poses: Vec::new(),
            names: Vec::new(),
        };
        for (k, t) in takes.iter().enumerate() {
            if t.dimension != dimension {
                return Err(Error::MixedDimensions {
                    take: t.name.clone(),
                    dimension: t.dimension.get(),
                    expected: dimension.get(),
                });
            }
            if t.samples.is_empty() {
                return Err(Error::EmptyTake {
                    take: t.name.clone(),
                });
            }
            s.names.push(t.name.clone());
            s.phase.extend(t.phases());
            s.owner.extend(std::iter::repeat_n(k, t.samples.len()));
            s.poses.extend(t.samples.iter().map(|x| x.1));
        }
        Ok(s)
    }

    fn len(&self) -> usize {
        self.poses.len()
    }

    /// The poses of `idx` as the selection takes them (planar: position and heading).
    fn set(&self, idx: impl Iterator<Item = usize>) -> PoseSet {
        if self.dimension.is_planar() {
            PoseSet::Planar(idx.map(|i| planar(&self.poses[i])).collect())
        } else {
            PoseSet::Spatial(idx.map(|i| self.poses[i]).collect())
        }
    }
}

/// Step 2: the staging GMM on `[phase, position]`, its components in time order, and the stage
/// of every sample.
fn staging(settings: &AnalysisSettings, s: &Samples) -> Result<(GmmFit, Vec<usize>)> {
    let (n, k, d) = (s.len(), settings.stages, 1 + s.dimension.get());
    let data = DMatrix::from_fn(n, d, |i, j| {
        if j == 0 {
            s.phase[i]
        } else {
            s.poses[i].position[j - 1]
        }
    });
    let gmm_settings = GmmSettings {
        components: k,
        regularization: settings.regularization,
        seed: settings.seed,
        ..GmmSettings::default()
    };
    match settings.staging {
        Staging::Gmm => {
            let mut fit = fit_gmm(&data, &gmm_settings)?;
            let mut order: Vec<usize> = (0..k).collect();
            order.sort_by(|a, b| fit.gmm.means[*a][0].total_cmp(&fit.gmm.means[*b][0]));
            let mut rank = vec![0; k];
            for (i, &c) in order.iter().enumerate() {
                rank[c] = i;
            }
            let (resp, _) = fit.gmm.responsibilities(&data)?;
            let stage_of = (0..n)
                .map(|i| {
                    let row: Vec<f64> = resp.row(i).iter().copied().collect();
                    rank[argmax(&row)]
                })
                .collect();
            let gmm = &fit.gmm;
            fit.gmm = Gmm {
                weights: order.iter().map(|&c| gmm.weights[c]).collect(),
                means: order.iter().map(|&c| gmm.means[c].clone()).collect(),
                covariances: order.iter().map(|&c| gmm.covariances[c].clone()).collect(),
            };
            Ok((fit, stage_of))
        }
        Staging::Phase => {
            // Slices of the phase column, which spans [0, 1] exactly: stage i is [i/K, (i+1)/K).
            let labels = time_based(&data, k);
            Ok((fit_gmm_to_labels(&data, &labels, &gmm_settings)?, labels))
        }
    }
}

/// Step 3: every candidate's Gaussian and precision in one stage, and the selection (eq. 11).
fn stage(
    settings: &AnalysisSettings,
    select_settings: &SelectSettings,
    s: &Samples,
    index: usize,
    members: &[usize],
) -> Result<Stage> {
    if members.is_empty() {
        return Err(Error::EmptyStage { stage: index });
    }
    let sel = select(&s.set(members.iter().copied()), select_settings)?;
    let mut candidates = Vec::with_capacity(sel.candidates.len());
    for c in &sel.candidates {
        candidates.push(match c {
            Candidate::Fitted(f) => StageCandidate {
                system: f.system,
                fit: Some(StageFit {
                    determinant: f.paper.determinant,
                    metric_determinant: f.metric.determinant,
                    mean: nalgebra::DVector::from_column_slice(&f.gaussian.mean),
                    covariance: f.gaussian.covariance.clone(),
                    precision: stage_precision(
                        f.system,
                        &f.gaussian.covariance,
                        settings.regularization,
                    )?,
                    mean_status: f.mean_report.status,
                }),
            },
            Candidate::Excluded(e) => StageCandidate {
                system: e.system,
                fit: None,
            },
        });
    }
    let (lo, hi) = members
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &i| {
            (a.min(s.phase[i]), b.max(s.phase[i]))
        });
    Ok(Stage {
        index,
        phase_range: [lo, hi],
        samples: members.len(),
        selected: sel.selected,
        metric_winner: sel.metric_winner,
        paper_winner: sel.paper_winner,
        candidates,
    })
}

/// Step 4: a reference per candidate by Riemannian GMR over phase, on `grid`. The candidates'
/// fits are independent and run in parallel; the references come out in the candidates' order,
/// the same with any number of threads.
fn references(
    settings: &AnalysisSettings,
    systems: &[System],
    s: &Samples,
    grid: &[f64],
) -> Result<Vec<Reference>> {
    use rayon::prelude::*;
    let everything = s.set(0..s.len());
    let references: Vec<Option<Reference>> = systems
        .par_iter()
        .map(|&system| reference(settings, system, s, &everything, grid))
        .collect::<Result<_>>()?;
    Ok(references.into_iter().flatten().collect())
}

/// The reference of one candidate `system` (step 4), or `None` where the system cannot
/// represent every sample.
fn reference(
    settings: &AnalysisSettings,
    system: System,
    s: &Samples,
    everything: &PoseSet,
    grid: &[f64],
) -> Result<Option<Reference>> {
    let Ok(points) = encode_poses(system, everything)? else {
        return Ok(None);
    };
    let manifold = system.manifold(s.dimension)?;
    let gmm_settings = settings.reference_gmm_settings();
    let fit = match settings.reference_fit {
        ReferenceFit::Phase => fit_riemannian_gmm_to_labels(
            &manifold,
            &s.phase,
            &points,
            &phase_slices(&s.phase, gmm_settings.components),
            &gmm_settings,
            &MeanSettings::default(),
        )?,
        ReferenceFit::Em => fit_riemannian_gmm(
            &manifold,
            &s.phase,
            &points,
            &gmm_settings,
            &MeanSettings::default(),
        )?,
    };
    let mut r = Reference {
        system,
        phase: grid.to_vec(),
        mean: Vec::with_capacity(grid.len()),
        covariance: Vec::with_capacity(grid.len()),
        em: Some(ReferenceEm {
            status: fit.status,
            iterations: fit.iterations,
            log_likelihood: fit.log_likelihood,
            history: fit.history.clone(),
        }),
    };
    for &t in grid {
        let p = fit.gmm.regress(t, &MeanSettings::default())?;
        r.mean.push(nalgebra::DVector::from_vec(p.mean));
        r.covariance.push(p.covariance);
    }
    Ok(Some(r))
}

/// Step 5: the `optimal` precision on the grid: at each phase the responsibilities, the system of
/// the most responsible stage, and the blend of its precisions over the stages.
fn precision(stages: &[Stage], gmm: &Gmm, grid: &[f64]) -> Result<Precision> {
    let mut p = Precision {
        phase: grid.to_vec(),
        responsibilities: Vec::with_capacity(grid.len()),
        selected: Vec::with_capacity(grid.len()),
        matrices: Vec::with_capacity(grid.len()),
        stages: Vec::with_capacity(stages.len()),
    };
    for st in stages {
        let fit = st.fit(st.selected).ok_or_else(|| Error::MalformedSkill {
            path: None,
            field: format!("stages[{}].selected", st.index),
            reason: format!("`{}` has no fit", st.selected.name()),
        })?;
        p.stages.push(fit.precision.clone());
    }
    for &t in grid {
        let h = responsibilities(gmm, t);
        let best = argmax(&h);
        let system = stages[best].selected;
        // The most responsible stage has a fit in its own system and a weight of at least 1/K.
        let q = blend(stages, &h, system).unwrap_or_else(|| p.stages[best].clone());
        p.matrices.push(q);
        p.selected.push(system);
        p.responsibilities.push(h);
    }
    Ok(p)
}

/// The Gaussian of the takes' first poses on the Cartesian manifold (R^3 x S^3, planar
/// R^2 x S^1), the trials' start distribution: its mean is the Fréchet mean (eqs. 9-10), like
/// every Gaussian of the skill ([`frechet_mean_known`], from the extrinsic mean with the
/// quaternions aligned to the first take's hemisphere), and its covariance
/// `1/N sum_i c_i c_i^T`, `c_i = Log_mu(x_i)` in tangent coordinates at the mean.
fn start_gaussian(takes: &[TakeData], dimension: Dimension) -> Result<(Pose3, DMatrix<f64>)> {
    let system = System::Cartesian;
    let m = system.manifold(dimension)?;
    let mut points = Points::with_capacity(m.ambient_dim(), takes.len());
    for t in takes {
        if let Some(&(_, p)) = t.samples.first() {
            points.push(&if dimension.is_planar() {
                system.encode2(&planar(&p))?
            } else {
                system.encode3(&p)?
            })?;
        }
    }
    let mean = frechet_mean_known(&m, &points, None, &MeanSettings::default())?;
    let covariance = tangent_covariance(&m, &mean.mean, &points, None)?;
    let pose = system.decode_lifted(dimension, &mean.mean)?;
    Ok((pose, covariance))
}

/// Runs an analysis on takes already read: the five steps above, in order.
pub fn analyze_takes(settings: &AnalysisSettings, takes: &[TakeData]) -> Result<Skill> {
    settings.validate()?;
    let s = Samples::collect(takes)?;
    let (fit, stage_of) = staging(settings, &s)?;
    let select_settings = SelectSettings {
        criterion: settings.criterion,
        candidates: settings.candidates.clone(),
        mean: MeanSettings::default(),
    };
    let stages = (0..settings.stages)
        .map(|i| {
            let members: Vec<usize> = (0..s.len()).filter(|&j| stage_of[j] == i).collect();
            stage(settings, &select_settings, &s, i, &members)
        })
        .collect::<Result<Vec<_>>>()?;
    let grid: Vec<f64> = (0..settings.reference_points)
        .map(|i| i as f64 / (settings.reference_points - 1) as f64)
        .collect();
    let systems = select_settings.candidate_list(s.dimension);
    let references = references(settings, &systems, &s, &grid)?;
    let precision = precision(&stages, &fit.gmm, &grid)?;
    let (start, start_covariance) = start_gaussian(takes, s.dimension)?;
    let (task, object) = common_object(takes)?;
    let assignments = s
        .names
        .iter()
        .enumerate()
        .map(|(t, name)| Assignment {
            take: name.clone(),
            stage: (0..s.len())
                .filter(|&i| s.owner[i] == t)
                .map(|i| stage_of[i])
                .collect(),
        })
        .collect();
    Ok(Skill {
        name: settings.name.clone(),
        criterion: settings.criterion,
        dimension: s.dimension,
        task,
        object,
        regularization: settings.regularization,
        start_pose: start,
        start_covariance,
        end_poses: takes
            .iter()
            .filter_map(|t| t.samples.last().map(|s| s.1))
            .collect(),
        duration: takes
            .iter()
            .map(|t| {
                let (a, b) = (t.samples[0].0, t.samples[t.samples.len() - 1].0);
                (b - a) as f64 * 1e-9
            })
            .sum::<f64>()
            / takes.len() as f64,
        takes: s.names,
        stages,
        assignments,
        staging: StagingGmm {
            gmm: fit.gmm,
            log_likelihood: fit.log_likelihood,
            iterations: fit.iterations,
            status: fit.status,
        },
        references,
        precision,
    })
}

/// Reads the recordings of an analysis and runs it.
pub fn analyze(settings: &AnalysisSettings) -> Result<(Skill, Vec<TakeData>)> {
    let files = crate::store::expand_recordings(&settings.recordings)?;
    let takes = files
        .iter()
        .map(|f| TakeData::read(f))
        .collect::<Result<Vec<_>>>()?;
    Ok((analyze_takes(settings, &takes)?, takes))
}

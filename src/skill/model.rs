//! The Skill: what an analysis learnt, typed, and what a controller asks of it.

use crate::error::{Error, Result, SettingsError};
use nalgebra::{DMatrix, DVector};

use crate::coords::{Dimension, System};
use crate::manifold::Manifold;
use crate::select::Criterion;
use crate::stats::linalg::{invert_spd, regularised};
use crate::stats::{EmStatus, Gmm};

/// One candidate system's Gaussian in one stage (`None` fields: the system cannot represent
/// some of the stage's samples).
#[derive(Debug, Clone, PartialEq)]
pub struct StageCandidate {
    /// The system.
    pub system: System,
    /// Its fit, unless the system is excluded.
    pub fit: Option<StageFit>,
}

/// A stage Gaussian in one system and the precision the controllers use.
#[derive(Debug, Clone, PartialEq)]
pub struct StageFit {
    /// `|Sigma|` (eq. 11 as printed).
    pub determinant: f64,
    /// `|S Sigma S|` (angular position coordinates as arc lengths).
    pub metric_determinant: f64,
    /// The mean `mu_{n,i}` (ambient coordinates of the system's manifold).
    pub mean: DVector<f64>,
    /// `Sigma_{n,i}` (tangent coordinates at the mean, unregularised).
    pub covariance: DMatrix<f64>,
    /// `Q_{n,i}`: `(Sigma + lambda I)^-1` with the do-not-matter directions freed
    /// ([`stage_precision`]).
    pub precision: DMatrix<f64>,
    /// How the Fréchet mean's iteration ended. A mean that did not converge (orientations
    /// spread towards the cut locus have many local means) makes its determinant unreliable:
    /// see [`StageFit::reliable`].
    pub mean_status: crate::stats::MeanStatus,
}

impl StageFit {
    /// Whether the determinant can be trusted: the mean converged.
    pub fn reliable(&self) -> bool {
        self.mean_status == crate::stats::MeanStatus::Converged
    }
}

/// One stage.
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    /// 0-based index, in time order.
    pub index: usize,
    /// Smallest and largest phase of its samples.
    pub phase_range: [f64; 2],
    /// Number of samples.
    pub samples: usize,
    /// The selected system `n*_i` (under the analysis's criterion).
    pub selected: System,
    /// The winner under `metric`.
    pub metric_winner: System,
    /// The winner under `paper`.
    pub paper_winner: System,
    /// Every candidate, in reporting order.
    pub candidates: Vec<StageCandidate>,
}

impl Stage {
    /// The fit of `system` in this stage, unless it is excluded or not a candidate.
    pub fn fit(&self, system: System) -> Option<&StageFit> {
        self.candidates
            .iter()
            .find(|c| c.system == system)
            .and_then(|c| c.fit.as_ref())
    }
}

/// The stage of every sample of a take.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// The take's file name.
    pub take: String,
    /// Stage index per `/demo/ee_pose` message, in order.
    pub stage: Vec<usize>,
}

/// The staging GMM over `[phase, position]`, its components in stage order.
#[derive(Debug, Clone, PartialEq)]
pub struct StagingGmm {
    /// The mixture; component `i` is stage `i`.
    pub gmm: Gmm,
    /// Final log-likelihood.
    pub log_likelihood: f64,
    /// EM iterations.
    pub iterations: usize,
    /// How EM ended.
    pub status: EmStatus,
}

/// One candidate's GMR reference over the phase grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// The system.
    pub system: System,
    /// The grid, increasing from 0 to 1.
    pub phase: Vec<f64>,
    /// `x_{d,n}(s)` at each grid phase (ambient coordinates).
    pub mean: Vec<DVector<f64>>,
    /// The GMR covariance at each grid phase (tangent coordinates at the mean).
    pub covariance: Vec<DMatrix<f64>>,
    /// How the EM of the GMM it is regressed from ended; `None` in an `analysis.json` written
    /// before it was recorded.
    pub em: Option<ReferenceEm>,
}

/// How the EM of a reference's GMM over `[phase, pose]` ended
/// ([`crate::stats::fit_riemannian_gmm`]; the reference is regressed from its last iterate).
/// Where the stage's points spread round a circle or over several orientations the EM need not
/// settle: on the bundled chips can the cylindrical-z fit alternates between two mixtures
/// about 38 nats apart from iteration 28 to the limit of 200.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceEm {
    /// `converged` (the log-likelihood settled) or `max_iterations`.
    pub status: EmStatus,
    /// Iterations run.
    pub iterations: usize,
    /// The last iterate's log-likelihood (eq. 8's tangent-space densities).
    pub log_likelihood: f64,
    /// The log-likelihood after the start and every iteration.
    pub history: Vec<f64>,
}

/// The precision of the `optimal` strategy on the phase grid, and the stage responsibilities.
#[derive(Debug, Clone, PartialEq)]
pub struct Precision {
    /// The grid.
    pub phase: Vec<f64>,
    /// `h_i(s)` per grid phase and stage (each row sums to 1).
    pub responsibilities: Vec<Vec<f64>>,
    /// The system of the most responsible stage at each grid phase.
    pub selected: Vec<System>,
    /// `Q_{n*}(s)` at each grid phase, blended within the selected system.
    pub matrices: Vec<DMatrix<f64>>,
    /// Each stage's `Q_{n*_i, i}` in its selected system.
    pub stages: Vec<DMatrix<f64>>,
}

/// What an analysis learnt (`analysis.json`): stages with every candidate's Gaussian and
/// precision, the staging GMM, a reference per candidate, and the `optimal` precision.
#[derive(Debug, Clone, PartialEq)]
pub struct Skill {
    /// The analysis's name.
    pub name: String,
    /// The deciding criterion.
    pub criterion: Criterion,
    /// 2 (planar) or 3.
    pub dimension: Dimension,
    /// The task of the recordings (`grasp`, `box-opening`, ...), empty when they do not say.
    pub task: String,
    /// The object of the recordings (the same in every take): what trials are judged against.
    pub object: crate::object::ObjectSpec,
    /// `lambda` of `Sigma + lambda I`.
    pub regularization: f64,
    /// The mean of the takes' first poses (object frame): the arithmetic mean of the positions
    /// and the normalised mean of the quaternions, aligned to the first take's hemisphere. Trials
    /// and plans start there.
    pub start_pose: crate::coords::Pose3,
    /// The covariance of the takes' first poses about `start_pose`, in the tangent coordinates
    /// of the Cartesian manifold at it (`1/N sum_i c_i c_i^T`, `c_i = Log_start(x_i)`; 6 x 6 for
    /// 3-D poses, 3 x 3 planar), unregularised. Trials draw their starts from it.
    pub start_covariance: nalgebra::DMatrix<f64>,
    /// Each take's last pose (object frame), in take order: the demonstrated final poses a
    /// trial's final pose is judged against.
    pub end_poses: Vec<crate::coords::Pose3>,
    /// The mean duration `T` of the takes (s): phase advances by `dt / T` per step.
    pub duration: f64,
    /// The takes, in order.
    pub takes: Vec<String>,
    /// Stages in time order.
    pub stages: Vec<Stage>,
    /// Sample assignments.
    pub assignments: Vec<Assignment>,
    /// The staging GMM.
    pub staging: StagingGmm,
    /// One reference per candidate system, in reporting order.
    pub references: Vec<Reference>,
    /// The `optimal` precision on the grid.
    pub precision: Precision,
}

/// A column of Table 4: one system throughout, or the selected system of each stage. It is
/// written and read as its name (`optimal`, `cylindrical-z`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Strategy {
    /// One system `n` throughout: its reference and `Q_n(s) = sum_i h_i(s) Q_{n,i}`.
    System(System),
    /// At phase `s` the system `n*_{i(s)}` of the most responsible stage
    /// `i(s) = argmax_i h_i(s)`, with its reference and its blended `Q_{n*}(s)`.
    Optimal,
}

impl Strategy {
    /// `optimal` or the system's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::System(s) => s.name(),
            Self::Optimal => "optimal",
        }
    }
}

impl std::str::FromStr for Strategy {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        if s == "optimal" {
            Ok(Self::Optimal)
        } else {
            s.parse::<System>().map(Self::System)
        }
    }
}

impl std::fmt::Display for Strategy {
    /// [`Strategy::name`], as [`Strategy::from_str`](std::str::FromStr) reads it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

as_name!(Strategy);

/// What the controller tracks at one phase: the system, the reference point and the precision.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// The system the residual is computed in.
    pub system: System,
    /// The reference `x_d(s)` (ambient coordinates).
    pub point: DVector<f64>,
    /// The precision `Q(s)` (tangent coordinates at `point`).
    pub precision: DMatrix<f64>,
}

/// Stage variance (rad^2) above which a direction of an angular position factor is a
/// do-not-matter direction: demonstrations spread beyond about +-57 degrees.
pub const DO_NOT_MATTER_VARIANCE: f64 = 1.0;

/// The precision of a stage Gaussian in `system`:
///
/// `Q = B (B^T (Sigma + lambda I) B)^-1 B^T`,
///
/// with `B` an orthonormal basis of the tangent directions that matter. A direction does not
/// matter when it is an eigen-direction of an angular position factor's block of `Sigma` (the
/// S^1 of the cylindrical and polar systems, the S^2 of the spherical one) with a variance above
/// [`DO_NOT_MATTER_VARIANCE`] (the demonstrations go all round, e.g. a can grasped from any
/// side): it gets zero precision, and the others keep their marginal precision. Without free
/// directions `B = I` and `Q = (Sigma + lambda I)^-1`, the precision of eq. (20).
pub fn stage_precision(
    system: System,
    covariance: &DMatrix<f64>,
    lambda: f64,
) -> Result<DMatrix<f64>> {
    let d = covariance.nrows();
    let angular = system.angular_coordinates();
    // Free directions, as unit vectors of R^d.
    let mut free: Vec<DVector<f64>> = Vec::new();
    if !angular.is_empty() {
        let k = angular.len();
        let block = DMatrix::from_fn(k, k, |i, j| covariance[(angular[i], angular[j])]);
        let eig = block.symmetric_eigen();
        for (c, &value) in eig.eigenvalues.iter().enumerate() {
            if value > DO_NOT_MATTER_VARIANCE {
                let mut v = DVector::zeros(d);
                for (i, &a) in angular.iter().enumerate() {
                    v[a] = eig.eigenvectors[(i, c)];
                }
                free.push(v);
            }
        }
    }
    let regularised = regularised(covariance, lambda);
    if free.is_empty() {
        return invert_spd(&regularised);
    }
    // B: the complement of the free directions (they are orthonormal, being eigenvectors of a
    // symmetric block): the eigenvectors of I - sum v v^T with eigenvalue 1.
    let mut projector = DMatrix::identity(d, d);
    for v in &free {
        projector -= v * v.transpose();
    }
    let eig = projector.symmetric_eigen();
    let keep: Vec<usize> = (0..d).filter(|&c| eig.eigenvalues[c] > 0.5).collect();
    let b = DMatrix::from_fn(d, keep.len(), |i, j| eig.eigenvectors[(i, keep[j])]);
    let inner = invert_spd(&(b.transpose() * &regularised * &b))?;
    let q = &b * inner * b.transpose();
    Ok(symmetrised(q))
}

fn symmetrised(m: DMatrix<f64>) -> DMatrix<f64> {
    (&m + m.transpose()) * 0.5
}

impl Skill {
    /// The reference of `system`, if it is a candidate.
    pub fn reference(&self, system: System) -> Option<&Reference> {
        self.references.iter().find(|r| r.system == system)
    }

    /// The staging responsibilities of phase `s`:
    /// `h_i(s) = pi_i N(s | mu_s^i, Sigma_s^i) / sum_j pi_j N(s | mu_s^j, Sigma_s^j)`, the phase
    /// marginal of the staging GMM (the weights geomimic uses in eq. 20).
    pub fn responsibilities(&self, s: f64) -> Vec<f64> {
        responsibilities(&self.staging.gmm, s)
    }

    /// The most responsible stage at phase `s`, `i(s) = argmax_i h_i(s)` (the first on ties).
    pub fn stage_at(&self, s: f64) -> usize {
        argmax(&self.responsibilities(s))
    }

    /// The system a strategy uses at phase `s`.
    pub fn system_at(&self, strategy: Strategy, s: f64) -> System {
        match strategy {
            Strategy::System(n) => n,
            Strategy::Optimal => self.stages[self.stage_at(s)].selected,
        }
    }

    /// The reference of `system` at phase `s` (clamped to [0, 1]): grid points are joined
    /// along the geodesic, `Exp_a(tau Log_a(b))`.
    pub fn reference_point(&self, system: System, s: f64) -> Result<DVector<f64>> {
        let r = self
            .reference(system)
            .ok_or_else(|| not_a_candidate(system))?;
        let m = system.manifold(self.dimension)?;
        let s = s.clamp(0.0, 1.0);
        let last = r.phase.len() - 1;
        let j = r.phase.partition_point(|&p| p <= s).clamp(1, last);
        let (p0, p1) = (r.phase[j - 1], r.phase[j]);
        let tau = if p1 > p0 {
            ((s - p0) / (p1 - p0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (r.mean[j - 1].as_slice(), r.mean[j].as_slice());
        let v: Vec<f64> = m.log(a, b).iter().map(|x| x * tau).collect();
        Ok(DVector::from_vec(m.exp(a, &v)))
    }

    /// `Q_n(s) = sum_i h_i(s) Q_{n,i}` for one system `n`: eq. (20) with the responsibilities,
    /// every matrix in `n`'s tangent coordinates. Stages where `n` is excluded do not count (the
    /// others' weights are renormalised); an error if it is excluded everywhere.
    pub fn blended_precision(&self, system: System, s: f64) -> Result<DMatrix<f64>> {
        blend(&self.stages, &self.responsibilities(s), system)
            .ok_or_else(|| not_a_candidate(system))
    }

    /// The systems the stages select, in stage order, each once.
    pub fn selected_systems(&self) -> Vec<System> {
        let mut out: Vec<System> = Vec::new();
        for stage in &self.stages {
            if !out.contains(&stage.selected) {
                out.push(stage.selected);
            }
        }
        out
    }

    /// The `optimal` strategy's cost at phase `s` as one term per selected system `n` (the
    /// hand-over at a switch, DESIGN "Manifold LQR"): each stage's precision in its own
    /// selected system, weighted by its responsibility,
    ///
    /// `C(x, s) = sum_i h_i(s) |Log_{x_{d,n*_i}(s)}(phi_{n*_i}(x))|^2_{Q_{n*_i,i}}
    ///          = sum_n |Log_{x_{d,n}(s)}(phi_n(x))|^2_{P_n(s)}`, `P_n(s) = sum_{i: n*_i = n} h_i(s) Q_{n,i}`:
    ///
    /// eq. (20) with every precision kept in the tangent space of its own system, so that
    /// where stages of different systems overlap both pull, by responsibility, instead of one
    /// system taking over at `argmax_i h_i`. With a single selected system this is
    /// [`Skill::target`]'s `Q_{n*}(s)` (the responsibilities sum to one). A stage whose
    /// selected system has no fit (it cannot represent the stage) does not count.
    pub fn handover_terms(&self, s: f64) -> Result<Vec<Target>> {
        let h = self.responsibilities(s);
        self.selected_systems()
            .into_iter()
            .map(|system| {
                let d = system.manifold(self.dimension)?.dim();
                let mut precision = DMatrix::zeros(d, d);
                for (stage, w) in self.stages.iter().zip(&h) {
                    if stage.selected == system
                        && let Some(fit) = stage.fit(system)
                    {
                        precision += &fit.precision * *w;
                    }
                }
                Ok(Target {
                    system,
                    point: self.reference_point(system, s)?,
                    precision,
                })
            })
            .collect()
    }

    /// What a controller following `strategy` tracks at phase `s` (pbdlib's `get_Q_z`): the
    /// strategy's system at `s`, its reference point and its blended precision.
    pub fn target(&self, strategy: Strategy, s: f64) -> Result<Target> {
        let system = self.system_at(strategy, s);
        Ok(Target {
            system,
            point: self.reference_point(system, s)?,
            precision: self.blended_precision(system, s)?,
        })
    }
}

/// `sum_i h_i Q_{n,i} / sum_i h_i` over the stages where `system` has a fit; `None` where it
/// has none (or their weights sum to zero).
pub(crate) fn blend(stages: &[Stage], h: &[f64], system: System) -> Option<DMatrix<f64>> {
    let mut q: Option<DMatrix<f64>> = None;
    let mut total = 0.0;
    for (stage, w) in stages.iter().zip(h) {
        if let Some(fit) = stage.fit(system) {
            total += w;
            match &mut q {
                Some(q) => *q += &fit.precision * *w,
                None => q = Some(&fit.precision * *w),
            }
        }
    }
    q.filter(|_| total > 0.0).map(|q| q / total)
}

fn not_a_candidate(system: System) -> Error {
    SettingsError::Invalid {
        field: "strategy",
        reason: format!(
            "`{}` has no fit in this skill (not a candidate, or it cannot represent the demonstrations)",
            system.name()
        ),
    }.into()
}

/// The responsibilities of the phase marginal of a GMM over `[phase, ...]` (module
/// [`Skill::responsibilities`]).
pub(crate) fn responsibilities(gmm: &Gmm, s: f64) -> Vec<f64> {
    let log_w: Vec<f64> = (0..gmm.len())
        .map(|c| {
            let m = gmm.means[c][0];
            let v = gmm.covariances[c][(0, 0)];
            crate::stats::ln_weight(gmm.weights[c])
                - 0.5 * ((std::f64::consts::TAU * v).ln() + (s - m).powi(2) / v)
        })
        .collect();
    let lse = crate::stats::log_sum_exp(&log_w);
    log_w.iter().map(|v| (v - lse).exp()).collect()
}

pub(crate) fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, x) in v.iter().enumerate() {
        if *x > v[best] {
            best = i;
        }
    }
    best
}

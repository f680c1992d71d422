//! The serialisable form of a [`Selection`] (the JSON of `geomimic select --json`).

use serde::Serialize;

use super::{Candidate, CandidateFit, Selection};
use crate::coords::{Dimension, System};
use crate::manifold::KnownManifold;

/// A selection as written to JSON: `{"dimension", "count", "criterion", "selected",
/// "winners", "candidates": [...]}` with candidates in the order of [`System::candidates`](crate::coords::System::candidates).
#[derive(Debug, Clone, Serialize)]
pub struct SelectionReport {
    /// 2 or 3.
    pub dimension: Dimension,
    /// Number of poses.
    pub count: usize,
    /// The deciding criterion.
    pub criterion: &'static str,
    /// The winner under the deciding criterion.
    pub selected: &'static str,
    /// The winner under each criterion.
    pub winners: Winners,
    /// Every candidate.
    pub candidates: Vec<CandidateReport>,
}

/// The winner under each criterion.
#[derive(Debug, Clone, Serialize)]
pub struct Winners {
    /// Under `metric`.
    pub metric: &'static str,
    /// Under `paper`.
    pub paper: &'static str,
}

/// One candidate in the report.
#[derive(Debug, Clone, Serialize)]
pub struct CandidateReport {
    /// The system's name.
    pub name: &'static str,
    /// Whether it was excluded from the comparison.
    pub excluded: bool,
    /// Why it was excluded (for excluded candidates).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// 1-based rows it cannot represent (for excluded candidates).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rows: Option<Vec<usize>>,
    /// The fit (for compared candidates), flattened into this object.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub fit: Option<FitReport>,
}

/// A fitted candidate's numbers.
#[derive(Debug, Clone, Serialize)]
pub struct FitReport {
    /// The manifold, e.g. `R^1 x S^1 x R^1 x S^3/±1`.
    pub manifold: String,
    /// Names of the tangent coordinates, in the covariance's order.
    pub tangent_coordinates: Vec<String>,
    /// `|Sigma|` (criterion `paper`, eq. 11).
    pub determinant: f64,
    /// `|S Sigma S|` (criterion `metric`).
    pub metric_determinant: f64,
    /// `ln |Sigma|`, `null` when singular.
    pub log_determinant: Option<f64>,
    /// `ln |S Sigma S|`, `null` when singular.
    pub metric_log_determinant: Option<f64>,
    /// Numerical rank of Sigma.
    pub rank: usize,
    /// Eigenvalues of Sigma, ascending.
    pub eigenvalues: Vec<f64>,
    /// Eigenvalues of S Sigma S, ascending.
    pub metric_eigenvalues: Vec<f64>,
    /// The mean radius `r_bar` (non-Cartesian systems).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_radius: Option<f64>,
    /// Sigma, row by row.
    pub covariance: Vec<Vec<f64>>,
    /// The mean: its factors and the pose it stands for.
    pub mean: MeanReport,
    /// Fréchet-mean iterations.
    pub iterations: usize,
    /// `converged` or `max_iterations`.
    pub status: crate::stats::MeanStatus,
    /// Whether the determinants can be trusted: `false` when the mean did not converge
    /// (orientations spread towards the cut locus have many local means, and the covariance
    /// about a point that is not one of them overstates the spread).
    pub reliable: bool,
    /// Norm of the last Fréchet-mean step.
    pub final_step: f64,
}

/// A mean on a product manifold.
#[derive(Debug, Clone, Serialize)]
pub struct MeanReport {
    /// The factors in order: kind (`R`, `S`, `Q`) and value.
    pub factors: Vec<FactorReport>,
    /// The position of the mean pose (object frame).
    pub position: Vec<f64>,
    /// The orientation `(w, x, y, z)` of the mean pose (3-D).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orientation: Option<[f64; 4]>,
    /// The heading of the mean pose, radians (2-D).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heading: Option<f64>,
}

/// One factor of a point.
#[derive(Debug, Clone, Serialize)]
pub struct FactorReport {
    /// `R`, `S` or `Q`.
    pub factor: &'static str,
    /// Its ambient coordinates.
    pub value: Vec<f64>,
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

fn mean_report(system: System, dimension: Dimension, fit: &CandidateFit) -> MeanReport {
    let g = &fit.gaussian;
    let factors = match &g.manifold {
        KnownManifold::Product(p) => p
            .factors()
            .iter()
            .enumerate()
            .map(|(i, f)| FactorReport {
                factor: f.kind(),
                value: g.mean[p.ambient_range(i)].to_vec(),
            })
            .collect(),
        other => vec![FactorReport {
            factor: other.kind(),
            value: g.mean.clone(),
        }],
    };
    let (position, orientation, heading) = if dimension == Dimension::Spatial {
        match system.decode3(&g.mean) {
            Ok(p) => (
                p.position.iter().copied().collect(),
                Some([
                    p.orientation.w,
                    p.orientation.i,
                    p.orientation.j,
                    p.orientation.k,
                ]),
                None,
            ),
            Err(_) => (Vec::new(), None, None),
        }
    } else {
        match system.decode2(&g.mean) {
            Ok(p) => (p.position.iter().copied().collect(), None, Some(p.heading)),
            Err(_) => (Vec::new(), None, None),
        }
    };
    MeanReport {
        factors,
        position,
        orientation,
        heading,
    }
}

impl From<&Selection> for SelectionReport {
    fn from(s: &Selection) -> Self {
        let candidates = s
            .candidates
            .iter()
            .map(|c| match c {
                Candidate::Excluded(e) => CandidateReport {
                    name: e.system.name(),
                    excluded: true,
                    reason: Some(format!(
                        "{} of {} poses cannot be represented; first: {}",
                        e.rows.len(),
                        s.count,
                        e.reason
                    )),
                    rows: Some(e.rows.clone()),
                    fit: None,
                },
                Candidate::Fitted(f) => CandidateReport {
                    name: f.system.name(),
                    excluded: false,
                    reason: None,
                    rows: None,
                    fit: Some(FitReport {
                        manifold: f.gaussian.manifold.name(),
                        tangent_coordinates: f.system.tangent_labels(s.dimension),
                        determinant: f.paper.determinant,
                        metric_determinant: f.metric.determinant,
                        log_determinant: f.paper.log_determinant,
                        metric_log_determinant: f.metric.log_determinant,
                        rank: f.paper.rank,
                        eigenvalues: f.paper.eigenvalues.clone(),
                        metric_eigenvalues: f.metric.eigenvalues.clone(),
                        mean_radius: f.mean_radius,
                        covariance: rows(&f.gaussian.covariance),
                        mean: mean_report(f.system, s.dimension, f),
                        iterations: f.mean_report.iterations,
                        status: f.mean_report.status,
                        reliable: f.mean_report.status == crate::stats::MeanStatus::Converged,
                        final_step: f.mean_report.final_step,
                    }),
                },
            })
            .collect();
        SelectionReport {
            dimension: s.dimension,
            count: s.count,
            criterion: s.criterion.name(),
            selected: s.selected.name(),
            winners: Winners {
                metric: s.metric_winner.name(),
                paper: s.paper_winner.name(),
            },
            candidates,
        }
    }
}

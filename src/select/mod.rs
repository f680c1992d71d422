//! Winner-takes-all coordinate-system selection (paper Sec. 4.1, eq. 11).
//!
//! For every candidate system n the poses are mapped to the system's manifold
//! ([`crate::coords`]), a Riemannian Gaussian is fitted ([`crate::stats`]) and the system with
//! the smallest covariance determinant wins:
//!
//! `n* = argmin_n |Sigma_n|` (eq. 11), ties to the first candidate in the order of
//! [`System::candidates`] (cartesian, cylindrical about x, y, z, spherical; in 2-D cartesian, polar).
//!
//! Two criteria are always computed and reported:
//! - [`Criterion::Paper`]: `|Sigma_n|` in the tangent coordinates, exactly eq. (11). Angular
//!   coordinates are radians while Cartesian ones are metres, so the winner depends on the
//!   object's size.
//! - [`Criterion::Metric`] (the default): `|S Sigma_n S|` with `S` scaling each angular
//!   *position* coordinate by the mean radius `r_bar` (arc length, from
//!   `ds^2 = dr^2 + r^2 dtheta^2 + dh^2` and `ds^2 = dr^2 + r^2 dOmega^2`), i.e.
//!   `|Sigma_n| r_bar^(2k)` for k angular coordinates. Every position coordinate is then a
//!   length and the choice is invariant to scale. Orientation coordinates are not scaled.
//!
//! Determinants are compared through their logarithms, so that products of small variances do
//! not underflow; a singular covariance has determinant 0 and counts as the smallest.

pub mod report;

use crate::error::{Error, Result, SettingsError};
use std::fmt;
use std::str::FromStr;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::coords::{Dimension, PoseSet, System};
use crate::manifold::{KnownManifold, Manifold, Points};
use crate::stats::{FrechetMean, MeanSettings, RiemannianGaussian, Spectrum, spectrum};

/// Which determinant decides the selection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Criterion {
    /// Angular position coordinates scaled to arc length by the mean radius (default).
    #[default]
    Metric,
    /// The determinant of eq. (11) as the paper prints it.
    Paper,
}

impl Criterion {
    /// `metric` or `paper`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Metric => "metric",
            Self::Paper => "paper",
        }
    }
}

impl fmt::Display for Criterion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Criterion {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "metric" => Ok(Self::Metric),
            "paper" => Ok(Self::Paper),
            _ => Err(SettingsError::Invalid {
                field: "criterion",
                reason: format!("`{s}` is neither `metric` nor `paper`"),
            }
            .into()),
        }
    }
}

/// Settings of a selection.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SelectSettings {
    /// The deciding criterion. Default `metric`.
    pub criterion: Criterion,
    /// The candidates; `None` (the default) means every system for the poses' dimension. They
    /// are compared (and reported) in the order of [`System::candidates`] whatever order is given here.
    pub candidates: Option<Vec<System>>,
    /// The Fréchet-mean iteration.
    pub mean: MeanSettings,
}

impl SelectSettings {
    /// Checks the settings against poses of `dimension`.
    pub fn validate(&self, dimension: Dimension) -> Result<()> {
        self.mean.validate()?;
        if let Some(c) = &self.candidates {
            if c.is_empty() {
                return Err(SettingsError::Invalid {
                    field: "candidates",
                    reason: "the list is empty".into(),
                }
                .into());
            }
            for s in c {
                if !s.applies_to(dimension) {
                    return Err(Error::WrongDimension {
                        system: s.name(),
                        dimension: dimension.get(),
                    });
                }
            }
        }
        Ok(())
    }

    /// The candidates to compare, in the order of [`System::candidates`], without repetitions.
    pub fn candidate_list(&self, dimension: Dimension) -> Vec<System> {
        System::candidates(dimension)
            .iter()
            .copied()
            .filter(|s| self.candidates.as_ref().is_none_or(|c| c.contains(s)))
            .collect()
    }
}

/// A candidate's fitted Gaussian and its determinants.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateFit {
    /// The coordinate system.
    pub system: System,
    /// Its Gaussian (mean on the manifold, covariance in tangent coordinates).
    pub gaussian: RiemannianGaussian,
    /// The Fréchet-mean iteration's report.
    pub mean_report: FrechetMean,
    /// Mean radius `r_bar` (the mean of the radius factor) for non-Cartesian systems.
    pub mean_radius: Option<f64>,
    /// Spectrum and determinant of the covariance (criterion `paper`).
    pub paper: Spectrum,
    /// Spectrum and determinant of the metric-scaled covariance (criterion `metric`).
    pub metric: Spectrum,
}

impl CandidateFit {
    /// The spectrum a criterion compares.
    pub fn spectrum(&self, criterion: Criterion) -> &Spectrum {
        match criterion {
            Criterion::Metric => &self.metric,
            Criterion::Paper => &self.paper,
        }
    }
}

/// A candidate that cannot represent some of the poses.
#[derive(Debug, Clone, PartialEq)]
pub struct Excluded {
    /// The coordinate system.
    pub system: System,
    /// 1-based rows of the poses it cannot represent.
    pub rows: Vec<usize>,
    /// Why, for the first of them.
    pub reason: String,
}

/// One candidate's outcome.
#[derive(Debug, Clone, PartialEq)]
pub enum Candidate {
    /// Fitted and compared.
    Fitted(Box<CandidateFit>),
    /// Excluded from the comparison.
    Excluded(Excluded),
}

impl Candidate {
    /// The candidate's system.
    pub fn system(&self) -> System {
        match self {
            Self::Fitted(f) => f.system,
            Self::Excluded(e) => e.system,
        }
    }

    /// The fit, unless excluded.
    pub fn fit(&self) -> Option<&CandidateFit> {
        match self {
            Self::Fitted(f) => Some(f),
            Self::Excluded(_) => None,
        }
    }
}

/// The outcome of a selection.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// 2 or 3.
    pub dimension: Dimension,
    /// Number of poses.
    pub count: usize,
    /// The deciding criterion.
    pub criterion: Criterion,
    /// The winner under the deciding criterion.
    pub selected: System,
    /// The winner under `metric`.
    pub metric_winner: System,
    /// The winner under `paper`.
    pub paper_winner: System,
    /// Every candidate, in the order of [`System::candidates`].
    pub candidates: Vec<Candidate>,
}

impl Selection {
    /// The fit of `system`, if it was a candidate and not excluded.
    pub fn fit(&self, system: System) -> Option<&CandidateFit> {
        self.candidates
            .iter()
            .find(|c| c.system() == system)
            .and_then(Candidate::fit)
    }
}

/// Maps every pose into `system`; the rows (1-based) it cannot represent are returned with the
/// first reason.
pub fn encode_poses(
    system: System,
    poses: &PoseSet,
) -> Result<std::result::Result<Points, Excluded>> {
    let dimension = poses.dimension();
    let n = system.ambient_dim(dimension);
    let mut points = Points::with_capacity(n, poses.len());
    let mut buf = vec![0.0; n];
    let mut rows = Vec::new();
    let mut reason = None;
    for i in 0..poses.len() {
        let r = match poses {
            PoseSet::Planar(p) => system.encode2_into(&p[i], &mut buf),
            PoseSet::Spatial(p) => system.encode3_into(&p[i], &mut buf),
        };
        match r {
            Ok(()) => points.push(&buf)?,
            Err(Error::Unrepresentable { reason: why, .. }) => {
                rows.push(i + 1);
                reason.get_or_insert(why);
            }
            Err(e) => return Err(e),
        }
    }
    Ok(match reason {
        None => Ok(points),
        Some(reason) => Err(Excluded {
            system,
            rows,
            reason,
        }),
    })
}

/// Fits one candidate to points already mapped into its system.
pub fn fit_candidate(
    system: System,
    dimension: Dimension,
    points: &Points,
    settings: &MeanSettings,
) -> Result<CandidateFit> {
    let manifold: KnownManifold = system.manifold(dimension)?;
    let fit = RiemannianGaussian::fit(&manifold, points, None, settings)?;
    let angular = system.angular_coordinates();
    let mean_radius = (!matches!(system, System::Cartesian)).then(|| fit.gaussian.mean[0]);
    let metric_cov = metric_scaled(
        &fit.gaussian.covariance,
        angular,
        mean_radius.unwrap_or(1.0),
    );
    debug_assert_eq!(manifold.dim(), fit.gaussian.covariance.nrows());
    Ok(CandidateFit {
        system,
        paper: spectrum(&fit.gaussian.covariance),
        metric: spectrum(&metric_cov),
        mean_radius,
        gaussian: fit.gaussian,
        mean_report: fit.mean,
    })
}

/// `S Sigma S` with `S = diag(s)`, `s_i = r_bar` for the angular coordinates and 1 elsewhere.
pub fn metric_scaled(cov: &DMatrix<f64>, angular: &[usize], r_bar: f64) -> DMatrix<f64> {
    let scale = |i: usize| if angular.contains(&i) { r_bar } else { 1.0 };
    DMatrix::from_fn(cov.nrows(), cov.ncols(), |i, j| {
        cov[(i, j)] * scale(i) * scale(j)
    })
}

/// The index of the smallest determinant, ties to the first; singular covariances (no
/// log-determinant) count as minus infinity.
fn winner(fits: &[&CandidateFit], criterion: Criterion) -> usize {
    let key = |f: &CandidateFit| {
        f.spectrum(criterion)
            .log_determinant
            .unwrap_or(f64::NEG_INFINITY)
    };
    let mut best = 0;
    for (i, f) in fits.iter().enumerate().skip(1) {
        if key(f) < key(fits[best]) {
            best = i;
        }
    }
    best
}

/// Selects the coordinate system that explains `poses` best (eq. 11).
///
/// # Example
///
/// Forty side grasps of a can (the worked example of DESIGN, `tests/fixtures/conventions`):
/// the gripper faces the axis from every side, so cylindrical coordinates about `z` explain
/// them best, as `can_side_grasps.select-metric.json` records.
///
/// ```
/// use geomimic::coords::{Axis, System};
/// use geomimic::ingest::read_poses;
/// use geomimic::select::{SelectSettings, select};
/// let poses = read_poses("tests/fixtures/conventions/can_side_grasps.csv".as_ref())?;
/// let s = select(&poses, &SelectSettings::default())?;
/// assert_eq!((s.count, s.selected), (40, System::Cylindrical(Axis::Z)));
/// # Ok::<(), geomimic::Error>(())
/// ```
pub fn select(poses: &PoseSet, settings: &SelectSettings) -> Result<Selection> {
    let dimension = poses.dimension();
    settings.validate(dimension)?;
    if poses.is_empty() {
        return Err(Error::Empty {
            what: "poses to select a coordinate system for",
        });
    }
    // Candidates are independent: fit them in parallel, collected in the listed order, so the
    // result does not depend on the number of threads.
    use rayon::prelude::*;
    let candidates = settings
        .candidate_list(dimension)
        .into_par_iter()
        .map(|system| {
            Ok(match encode_poses(system, poses)? {
                Ok(points) => Candidate::Fitted(Box::new(fit_candidate(
                    system,
                    dimension,
                    &points,
                    &settings.mean,
                )?)),
                Err(excluded) => Candidate::Excluded(excluded),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let fits: Vec<&CandidateFit> = candidates.iter().filter_map(Candidate::fit).collect();
    if fits.is_empty() {
        let reasons = candidates
            .iter()
            .filter_map(|c| match c {
                Candidate::Excluded(e) => Some(format!("{}: {}", e.system, e.reason)),
                Candidate::Fitted(_) => None,
            })
            .collect::<Vec<_>>()
            .join("; ");
        return Err(Error::NoCandidate { reasons });
    }
    let metric_winner = fits[winner(&fits, Criterion::Metric)].system;
    let paper_winner = fits[winner(&fits, Criterion::Paper)].system;
    Ok(Selection {
        dimension,
        count: poses.len(),
        criterion: settings.criterion,
        selected: match settings.criterion {
            Criterion::Metric => metric_winner,
            Criterion::Paper => paper_winner,
        },
        metric_winner,
        paper_winner,
        candidates,
    })
}

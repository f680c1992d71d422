//! The Fréchet mean's settings, status and result (eqs. 9-10), the checks of its data and its
//! start-up, shared by the Gauss-Newton iteration ([`super::gaussian`]) and the Newton one
//! ([`super::sphere_mean`]).

use crate::error::{Error, Result, SettingsError};
use serde::{Deserialize, Serialize};

use crate::manifold::{KnownManifold, Manifold, Points};

/// Settings of the Fréchet-mean iteration (eq. 10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MeanSettings {
    /// Maximum number of Gauss-Newton steps. Default 100.
    pub max_iterations: usize,
    /// The iteration stops once the step norm `|e|` falls below this. Default 1e-12.
    pub tolerance: f64,
}

impl Default for MeanSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tolerance: 1e-12,
        }
    }
}

impl MeanSettings {
    /// Checks that the iteration count is positive and the tolerance positive and finite.
    pub fn validate(&self) -> Result<()> {
        if self.max_iterations == 0 {
            return Err(SettingsError::Invalid {
                field: "max_iterations",
                reason: "must be at least 1".into(),
            }
            .into());
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(SettingsError::Invalid {
                field: "tolerance",
                reason: format!("must be positive and finite, got {}", self.tolerance),
            }
            .into());
        }
        Ok(())
    }
}

/// How the Fréchet-mean iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeanStatus {
    /// The step norm fell below the tolerance.
    Converged,
    /// The iteration limit was reached first.
    MaxIterations,
}

/// The result of [`frechet_mean`](crate::stats::gaussian::frechet_mean): the mean, the status and the history of step norms.
#[derive(Debug, Clone, PartialEq)]
pub struct FrechetMean {
    /// The mean (ambient coordinates).
    pub mean: Vec<f64>,
    /// How the iteration ended.
    pub status: MeanStatus,
    /// Number of steps taken.
    pub iterations: usize,
    /// Norm of the last step.
    pub final_step: f64,
    /// Norm of every step, in order.
    pub history: Vec<f64>,
}

impl FrechetMean {
    /// The result of an iteration that ended with `status` after the steps of `history`.
    pub(super) fn ended(mean: Vec<f64>, status: MeanStatus, history: Vec<f64>) -> Self {
        Self {
            mean,
            status,
            iterations: history.len(),
            final_step: history.last().copied().unwrap_or(0.0),
            history,
        }
    }
}

/// Checks the points' dimension and the weights; the total weight (the count when
/// unweighted).
pub(super) fn check_data<M: Manifold>(
    m: &M,
    points: &Points,
    weights: Option<&[f64]>,
) -> Result<f64> {
    if points.ambient_dim() != m.ambient_dim() {
        return Err(Error::Length {
            what: "points",
            expected: m.ambient_dim(),
            got: points.ambient_dim(),
        });
    }
    if points.is_empty() {
        return Err(Error::Empty {
            what: "points to average",
        });
    }
    match weights {
        None => Ok(points.len() as f64),
        Some(w) => {
            if w.len() != points.len() {
                return Err(Error::Length {
                    what: "weights",
                    expected: points.len(),
                    got: w.len(),
                });
            }
            if let Some(bad) = w.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
                return Err(Error::BadWeight { value: *bad });
            }
            let total: f64 = w.iter().sum();
            if total > 0.0 {
                Ok(total)
            } else {
                Err(Error::ZeroWeights)
            }
        }
    }
}

/// The start-up of a mean on a known manifold: the settings and the data checked, the total
/// weight, and the start point, the extrinsic mean ([`Manifold::extrinsic_mean_into`]).
pub(super) fn mean_start(
    m: &KnownManifold,
    points: &Points,
    weights: Option<&[f64]>,
    settings: &MeanSettings,
) -> Result<(f64, Vec<f64>)> {
    settings.validate()?;
    let total = check_data(m, points, weights)?;
    let mut start = vec![0.0; m.ambient_dim()];
    m.extrinsic_mean_into(points.as_slice(), m.ambient_dim(), 0, weights, &mut start);
    Ok((total, start))
}

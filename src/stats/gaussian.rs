//! The Riemannian Gaussian of Sec. 3.3: Fréchet mean (eqs. 9-10), tangent covariance and the
//! log-density of eq. (8).

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use super::mean::{FrechetMean, MeanSettings, MeanStatus, check_data, mean_start};
use crate::error::{Error, Result};
use crate::manifold::{KnownManifold, Manifold, Points, weight};

/// Weighted Fréchet mean by the Gauss-Newton iteration of eq. (10):
///
/// `e = sum_n w_n Log_mu(x_n) / sum_n w_n`, `mu <- Exp_mu(e)`,
///
/// the minimiser of `sum_n w_n |Log_mu(x_n)|^2` (eq. 9). It starts at the extrinsic mean
/// ([`Manifold::extrinsic_mean_into`]) and stops when `|e| < tolerance` (status
/// [`MeanStatus::Converged`]) or after `max_iterations` steps ([`MeanStatus::MaxIterations`]).
/// `weights = None` weighs every point equally.
pub fn frechet_mean<M: Manifold>(
    m: &M,
    points: &Points,
    weights: Option<&[f64]>,
    settings: &MeanSettings,
) -> Result<FrechetMean> {
    settings.validate()?;
    let total = check_data(m, points, weights)?;
    Ok(gauss_newton(m, points, weights, total, settings))
}

/// The iteration of [`frechet_mean`] on checked data and settings, `total` the weights' sum.
fn gauss_newton<M: Manifold>(
    m: &M,
    points: &Points,
    weights: Option<&[f64]>,
    total: f64,
    settings: &MeanSettings,
) -> FrechetMean {
    let n = m.ambient_dim();
    let mut mean = vec![0.0; n];
    m.extrinsic_mean_into(points.as_slice(), n, 0, weights, &mut mean);
    let mut log = vec![0.0; n];
    let mut step = vec![0.0; n];
    let mut next = vec![0.0; n];
    let mut history = Vec::new();
    let mut status = MeanStatus::MaxIterations;
    for _ in 0..settings.max_iterations {
        step.fill(0.0);
        for (i, x) in points.iter().enumerate() {
            let w = weight(weights, i);
            if w == 0.0 {
                continue;
            }
            m.log_into(&mean, x, &mut log);
            for (s, l) in step.iter_mut().zip(&log) {
                *s += w * l;
            }
        }
        for s in step.iter_mut() {
            *s /= total;
        }
        let size = m.inner(&mean, &step, &step).sqrt();
        m.exp_into(&mean, &step, &mut next);
        std::mem::swap(&mut mean, &mut next);
        history.push(size);
        if size < settings.tolerance {
            status = MeanStatus::Converged;
            break;
        }
    }
    FrechetMean::ended(mean, status, history)
}

/// [`frechet_mean`] for the known manifolds: on S^1, S^2, S^3 and unit quaternions by
/// Newton's method with the same fixed point, stopping rule and history (see
/// [`super::sphere_mean`]), on Euclidean spaces by eq. (10) (one step). On a product `sum_n |Log_mu(x_n)|^2` separates
/// into one sum per factor (eq. 17), and the product iteration of eq. (10) moves every factor
/// exactly as that factor's own iteration would; so each factor is iterated on its own with the
/// same rule and stops when its own step is below the tolerance (a Euclidean factor after one
/// step). The reported history is the product step norm per iteration,
/// `sqrt(sum_f |e_f|^2)` (0 for factors that have stopped), and the status is `Converged` only
/// if every factor converged.
pub fn frechet_mean_known(
    m: &KnownManifold,
    points: &Points,
    weights: Option<&[f64]>,
    settings: &MeanSettings,
) -> Result<FrechetMean> {
    MeanLayout::new(m, points).mean(m, points, weights, settings)
}

/// Points laid out once for the [`frechet_mean_known`] of many weights, the same points
/// (the EM's M-steps): a product's factors split apart, each sphere factor's columns or angles
/// ([`super::sphere_mean`]). The means are those of [`frechet_mean_known`], bit for bit: the
/// same arithmetic on a copy made once instead of once per mean.
#[derive(Debug, Clone)]
pub(crate) enum MeanLayout {
    /// A product's factors: each one's points and layout.
    Product(Vec<(Points, MeanLayout)>),
    /// S^1, S^2, S^3 or unit quaternions.
    Sphere(super::sphere_mean::SphereLayout),
    /// Anything else (Euclidean factors, or points that do not fit the manifold: the mean
    /// then says what is wrong).
    Plain,
}

impl MeanLayout {
    /// The layout of `points` on `m`.
    pub(crate) fn new(m: &KnownManifold, points: &Points) -> Self {
        if points.ambient_dim() != m.ambient_dim() {
            return Self::Plain;
        }
        match m {
            KnownManifold::Product(p) => Self::Product(
                p.factors()
                    .iter()
                    .enumerate()
                    .map(|(i, f)| {
                        let r = p.ambient_range(i);
                        let mut sub = Points::with_capacity(r.len(), points.len());
                        for x in points.iter() {
                            // The width is the factor's, checked above.
                            let _ = sub.push(&x[r.clone()]);
                        }
                        let layout = Self::new(f, &sub);
                        (sub, layout)
                    })
                    .collect(),
            ),
            _ => super::sphere_mean::SphereLayout::new(m, points).map_or(Self::Plain, Self::Sphere),
        }
    }

    /// [`frechet_mean_known`] of `points` (the points this layout was made of) on `m`.
    pub(crate) fn mean(
        &self,
        m: &KnownManifold,
        points: &Points,
        weights: Option<&[f64]>,
        settings: &MeanSettings,
    ) -> Result<FrechetMean> {
        let (KnownManifold::Product(p), Self::Product(parts)) = (m, self) else {
            if let Self::Sphere(layout) = self {
                let (total, start) = mean_start(m, points, weights, settings)?;
                return Ok(layout.mean(m, weights, total, &start, settings, false));
            }
            return frechet_mean(m, points, weights, settings);
        };
        settings.validate()?;
        let total = check_data(m, points, weights)?;
        let mut mean = vec![0.0; m.ambient_dim()];
        let mut history: Vec<f64> = Vec::new();
        let mut status = MeanStatus::Converged;
        for (i, (f, (sub, layout))) in p.factors().iter().zip(parts).enumerate() {
            let fm = match (layout, f) {
                // The factor's points are the product's, so its checks and weight sum are the
                // product's: only the start is left to find (`mean_start`'s extrinsic mean).
                (Self::Sphere(sphere), _) => {
                    let mut start = vec![0.0; f.ambient_dim()];
                    f.extrinsic_mean_into(sub.as_slice(), f.ambient_dim(), 0, weights, &mut start);
                    sphere.mean(f, weights, total, &start, settings, false)
                }
                // Likewise; and with the factor's own type, so that its maps are inlined.
                (Self::Plain, KnownManifold::Euclidean(e)) => {
                    gauss_newton(e, sub, weights, total, settings)
                }
                _ => layout.mean(f, sub, weights, settings)?,
            };
            mean[p.ambient_range(i)].copy_from_slice(&fm.mean);
            if fm.status != MeanStatus::Converged {
                status = MeanStatus::MaxIterations;
            }
            if history.len() < fm.history.len() {
                history.resize(fm.history.len(), 0.0);
            }
            for (h, e) in history.iter_mut().zip(&fm.history) {
                *h = (*h * *h + e * e).sqrt();
            }
        }
        Ok(FrechetMean::ended(mean, status, history))
    }
}

/// The tangent covariance `Sigma = sum_n w_n c_n c_n^T / sum_n w_n` with
/// `c_n = Log_mu(x_n)` in tangent coordinates (Sec. 3.3; `1/N` for equal weights: the maximum
/// likelihood estimate, without regularisation).
pub fn tangent_covariance<M: Manifold>(
    m: &M,
    mean: &[f64],
    points: &Points,
    weights: Option<&[f64]>,
) -> Result<DMatrix<f64>> {
    let total = check_data(m, points, weights)?;
    let d = m.dim();
    let mut log = vec![0.0; m.ambient_dim()];
    let mut c = vec![0.0; d];
    let mut cov = DMatrix::<f64>::zeros(d, d);
    for (i, x) in points.iter().enumerate() {
        let w = weight(weights, i);
        if w == 0.0 {
            continue;
        }
        m.log_into(mean, x, &mut log);
        m.to_coords_into(mean, &log, &mut c);
        for a in 0..d {
            let wa = w * c[a];
            for b in a..d {
                cov[(a, b)] += wa * c[b];
            }
        }
    }
    for a in 0..d {
        for b in a..d {
            let v = cov[(a, b)] / total;
            cov[(a, b)] = v;
            cov[(b, a)] = v;
        }
    }
    Ok(cov)
}

/// Eigenvalues, numerical rank and determinant of a symmetric positive semi-definite matrix.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spectrum {
    /// Eigenvalues in ascending order.
    pub eigenvalues: Vec<f64>,
    /// Number of eigenvalues above `n * eps * lambda_max` (numpy's `matrix_rank` rule).
    pub rank: usize,
    /// `ln det = sum_i ln lambda_i`, or `None` when the matrix is singular (rank < n).
    pub log_determinant: Option<f64>,
    /// `det = prod_i lambda_i`; 0 when singular.
    pub determinant: f64,
}

/// The [`Spectrum`] of a symmetric matrix, by a symmetric eigendecomposition (robust where an
/// LU determinant of a nearly singular covariance can come out negative).
pub fn spectrum(matrix: &DMatrix<f64>) -> Spectrum {
    let n = matrix.nrows();
    let mut eigenvalues: Vec<f64> = if n == 0 {
        Vec::new()
    } else {
        matrix
            .clone()
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .collect()
    };
    eigenvalues.sort_by(f64::total_cmp);
    let max = eigenvalues.last().copied().unwrap_or(0.0).max(0.0);
    let threshold = n as f64 * f64::EPSILON * max;
    let rank = eigenvalues
        .iter()
        .filter(|l| **l > threshold && **l > 0.0)
        .count();
    let (log_determinant, determinant) = if rank == n {
        let ld: f64 = eigenvalues.iter().map(|l| l.ln()).sum();
        (Some(ld), eigenvalues.iter().product())
    } else {
        (None, 0.0)
    };
    Spectrum {
        eigenvalues,
        rank,
        log_determinant,
        determinant,
    }
}

/// A Gaussian on a Riemannian manifold (eq. 8): a mean on the manifold and a covariance in the
/// tangent coordinates at the mean.
#[derive(Debug, Clone, PartialEq)]
pub struct RiemannianGaussian {
    /// The manifold.
    pub manifold: KnownManifold,
    /// The mean (ambient coordinates).
    pub mean: Vec<f64>,
    /// The covariance in tangent coordinates at the mean.
    pub covariance: DMatrix<f64>,
}

/// A fitted Gaussian with the report of its mean's iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianFit {
    /// The Gaussian.
    pub gaussian: RiemannianGaussian,
    /// How the Fréchet mean was found.
    pub mean: FrechetMean,
}

impl RiemannianGaussian {
    /// Maximum-likelihood fit (Sec. 3.3): the weighted Fréchet mean and the tangent covariance
    /// at it.
    pub fn fit(
        manifold: &KnownManifold,
        points: &Points,
        weights: Option<&[f64]>,
        settings: &MeanSettings,
    ) -> Result<GaussianFit> {
        let mean = frechet_mean_known(manifold, points, weights, settings)?;
        let covariance = tangent_covariance(manifold, &mean.mean, points, weights)?;
        Ok(GaussianFit {
            gaussian: RiemannianGaussian {
                manifold: manifold.clone(),
                mean: mean.mean.clone(),
                covariance,
            },
            mean,
        })
    }

    /// Log-density of eq. (8) at the points, with covariance `Sigma + lambda I`:
    ///
    /// `ln N(x) = -(d ln(2 pi) + ln|Sigma|)/2 - Log_mu(x)^T Sigma^-1 Log_mu(x) / 2`,
    ///
    /// computed with a Cholesky factor `Sigma = L L^T`: `ln|Sigma| = 2 sum_i ln L_ii` and the
    /// quadratic form as `|L^-1 c|^2`, so nothing under- or overflows before the logarithm.
    /// Errors if `Sigma + lambda I` is not positive definite.
    pub fn log_densities(&self, points: &Points, regularization: f64) -> Result<Vec<f64>> {
        let d = self.manifold.dim();
        let (chol, log_det) = super::linalg::cholesky_log_det(&super::linalg::regularised(
            &self.covariance,
            regularization,
        ))?;
        let l = chol.l();
        let constant = -0.5 * (d as f64 * super::gmm::LN_2PI + log_det);
        let mut log = vec![0.0; self.manifold.ambient_dim()];
        let mut c = DVector::<f64>::zeros(d);
        points
            .iter()
            .map(|x| {
                if x.len() != self.manifold.ambient_dim() {
                    return Err(Error::Length {
                        what: "point",
                        expected: self.manifold.ambient_dim(),
                        got: x.len(),
                    });
                }
                self.manifold.log_into(&self.mean, x, &mut log);
                self.manifold
                    .to_coords_into(&self.mean, &log, c.as_mut_slice());
                let y = l
                    .solve_lower_triangular(&c)
                    .ok_or(Error::NotPositiveDefinite { dimension: d })?;
                Ok(constant - 0.5 * y.norm_squared())
            })
            .collect()
    }

    /// [`RiemannianGaussian::log_densities`] at one point.
    pub fn log_density(&self, x: &[f64], regularization: f64) -> Result<f64> {
        let mut p = Points::new(self.manifold.ambient_dim());
        p.push(x)?;
        Ok(self.log_densities(&p, regularization)?[0])
    }
}

//! The Fréchet mean (eq. 9) on spheres and unit quaternions by Newton's method with the exact
//! Riemannian Hessian.
//!
//! Eq. (10)'s iteration `mu <- Exp_mu(e)`, `e = sum_n w_n Log_mu(x_n) / W`, is a gradient step
//! on `F(mu) = sum_n w_n d(mu, x_n)^2 / (2W)` (`grad F = -e`). It converges linearly, slowly
//! for spread data (poses all around a ball take all 100 steps). Newton's method has the same
//! fixed points and converges quadratically: with `v_n = Log_mu(x_n)`, `theta_n = |v_n|`,
//! `u_n = v_n / theta_n` and `P = I - mu mu^T`, the Hessian of `d(mu, x_n)^2 / 2` on the round
//! sphere is
//!
//! `H_n = u_n u_n^T + theta_n cot(theta_n) (P - u_n u_n^T)`,
//!
//! so `H = (G P + M) / W` with `G = sum_n w_n theta_n cot(theta_n)` and
//! `M = sum_n w_n (1 - theta_n cot(theta_n)) u_n u_n^T`. The Newton step `delta` solves
//! `H delta = e` in the tangent space, i.e. `(H + mu mu^T) delta = e` in ambient coordinates
//! (`H` vanishes along `mu`, `e` is orthogonal to it); then `mu <- Exp_mu(delta)`. Where that
//! matrix is not positive definite (points more than pi/2 away make `theta cot theta`
//! negative) or the step is longer than pi/2, eq. (10)'s step `e` is taken instead. The
//! iteration stops by eq. (10)'s rule, `|e| < tolerance`, so the status and the history (of
//! `|e|`) mean what they mean there.
//!
//! For unit quaternions each `x_n` is first brought into mu's hemisphere (the Log of
//! [`crate::manifold::UnitQuaternions`]); locally this is S^3, so the Hessian is the same.
//!
//! The sums run over fixed chunks of points, in parallel, and are added in chunk order: the
//! result does not depend on the number of threads.

use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

use super::gaussian::{FrechetMean, MeanSettings, MeanStatus};
use crate::manifold::{KnownManifold, Manifold, Points, weight};

/// Points per chunk of the parallel sums.
const CHUNK: usize = 4096;

/// The sums of one chunk at the current mean.
#[derive(Clone, Copy)]
struct Sums<const A: usize> {
    /// `sum w Log_mu(x)`.
    e: SVector<f64, A>,
    /// `sum w theta cot theta`.
    g: f64,
    /// `sum w (1 - theta cot theta) u u^T`.
    m: SMatrix<f64, A, A>,
    /// A point antipodal to the mean was met (the Hessian is undefined there).
    antipode: bool,
}

impl<const A: usize> Sums<A> {
    fn zero() -> Self {
        Self {
            e: SVector::zeros(),
            g: 0.0,
            m: SMatrix::zeros(),
            antipode: false,
        }
    }

    fn add(mut self, o: &Self) -> Self {
        self.e += o.e;
        self.g += o.g;
        self.m += o.m;
        self.antipode |= o.antipode;
        self
    }
}

/// The sums over `data[rows]` (rows of `A` coordinates) at `mu`.
fn chunk_sums<const A: usize>(
    manifold: &KnownManifold,
    mu: &SVector<f64, A>,
    data: &[f64],
    first_row: usize,
    weights: Option<&[f64]>,
    antipodal: bool,
) -> Sums<A> {
    let mut s = Sums::zero();
    for (k, row) in data.chunks_exact(A).enumerate() {
        let w = weight(weights, first_row + k);
        if w == 0.0 {
            continue;
        }
        let mut y = SVector::<f64, A>::from_column_slice(row);
        let mut c = mu.dot(&y);
        if antipodal && c < 0.0 {
            y = -y;
            c = -c;
        }
        let v = y - mu * c;
        let sn = v.norm();
        if sn <= f64::MIN_POSITIVE {
            if c >= 0.0 {
                // At the mean: Log 0, Hessian P.
                s.g += w;
            } else {
                // The antipode: its Log as the manifold defines it; no Hessian.
                let mut log = [0.0; A];
                manifold.log_into(mu.as_slice(), row, &mut log);
                s.e += SVector::<f64, A>::from(log) * w;
                s.antipode = true;
            }
            continue;
        }
        let theta = sn.atan2(c);
        s.e += v * (w * theta / sn);
        let g = theta * c / sn;
        s.g += w * g;
        let u = v / sn;
        s.m += (u * u.transpose()) * (w * (1.0 - g));
    }
    s
}

/// The sums over all points: fixed chunks, in parallel, added in order.
fn sums<const A: usize>(
    manifold: &KnownManifold,
    mu: &SVector<f64, A>,
    points: &Points,
    weights: Option<&[f64]>,
    antipodal: bool,
) -> Sums<A> {
    let data = points.as_slice();
    let parts: Vec<Sums<A>> = if points.len() <= CHUNK {
        vec![chunk_sums(manifold, mu, data, 0, weights, antipodal)]
    } else {
        data.par_chunks(CHUNK * A)
            .enumerate()
            .map(|(k, d)| chunk_sums(manifold, mu, d, k * CHUNK, weights, antipodal))
            .collect()
    };
    parts.iter().fold(Sums::zero(), |a, p| a.add(p))
}

/// Newton's method for the weighted Fréchet mean of `points` on S^(A-1) (`antipodal`: unit
/// quaternions, q and -q one point), from `start`; `total` is the weight sum.
fn newton<const A: usize>(
    manifold: &KnownManifold,
    points: &Points,
    weights: Option<&[f64]>,
    total: f64,
    start: &[f64],
    settings: &MeanSettings,
    antipodal: bool,
) -> FrechetMean {
    let mut mu = SVector::<f64, A>::from_column_slice(start);
    let mut history = Vec::new();
    let mut status = MeanStatus::MaxIterations;
    let mut next = [0.0; A];
    for _ in 0..settings.max_iterations {
        let s = sums(manifold, &mu, points, weights, antipodal);
        let e = s.e / total;
        let size = e.norm();
        let newton_step = (!s.antipode)
            .then(|| {
                let h = (SMatrix::<f64, A, A>::identity() - mu * mu.transpose()) * (s.g / total)
                    + s.m / total
                    + mu * mu.transpose();
                h.cholesky().map(|c| c.solve(&e))
            })
            .flatten()
            .filter(|d| d.iter().all(|v| v.is_finite()) && d.norm() <= std::f64::consts::FRAC_PI_2);
        let step = newton_step.unwrap_or(e);
        manifold.exp_into(mu.as_slice(), step.as_slice(), &mut next);
        mu = SVector::from(next);
        history.push(size);
        if size < settings.tolerance {
            status = MeanStatus::Converged;
            break;
        }
    }
    FrechetMean {
        mean: mu.as_slice().to_vec(),
        status,
        iterations: history.len(),
        final_step: history.last().copied().unwrap_or(0.0),
        history,
    }
}

/// The Newton mean for S^1, S^2, S^3 and unit quaternions; `None` for other manifolds.
pub(super) fn newton_mean(
    manifold: &KnownManifold,
    points: &Points,
    weights: Option<&[f64]>,
    total: f64,
    start: &[f64],
    settings: &MeanSettings,
) -> Option<FrechetMean> {
    let a = manifold.ambient_dim();
    let antipodal = match manifold {
        KnownManifold::Quaternion(_) => true,
        KnownManifold::Sphere(_) => false,
        _ => return None,
    };
    Some(match a {
        2 => newton::<2>(manifold, points, weights, total, start, settings, antipodal),
        3 => newton::<3>(manifold, points, weights, total, start, settings, antipodal),
        4 => newton::<4>(manifold, points, weights, total, start, settings, antipodal),
        _ => return None,
    })
}

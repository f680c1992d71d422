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
//! The Hessian of the first two steps is kept for the later ones (a chord method: the same
//! fixed point; near it the Hessian hardly changes), so that a later step costs one Log per
//! point. On the circle S^1 the Newton step is eq. (10)'s, and each point's angle is found once
//! ([`circle`]). The arc tangents are [`atan2_nonnegative`], whose loop vectorises.
//!
//! The sums run over fixed chunks of points, in parallel, and are added in chunk order: the
//! result does not depend on the number of threads.

use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

use super::gaussian::{FrechetMean, MeanSettings, MeanStatus};
pub use crate::manifold::atan2_nonnegative;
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

/// The sums over `data[rows]` (rows of `A` coordinates) at `mu`, in three passes: the cosines
/// and sines of the angles to `mu`, their angles (a loop that vectorises), then the sums.
fn chunk_sums<const A: usize>(
    manifold: &KnownManifold,
    mu: &SVector<f64, A>,
    data: &[f64],
    first_row: usize,
    weights: Option<&[f64]>,
    antipodal: bool,
    hessian: bool,
) -> Sums<A> {
    let rows = data.len() / A;
    // Per point: w = y - c mu (y in mu's hemisphere for quaternions), c = mu . y, s = |w|.
    let mut tangent = vec![0.0; data.len()];
    let mut cos = vec![0.0; rows];
    let mut sin = vec![0.0; rows];
    for (k, (row, v)) in data
        .chunks_exact(A)
        .zip(tangent.chunks_exact_mut(A))
        .enumerate()
    {
        let mut c = 0.0;
        for i in 0..A {
            c += mu[i] * row[i];
        }
        // Brought into mu's hemisphere (quaternions): y = -x, c = -c.
        let flip = if antipodal && c < 0.0 { -1.0 } else { 1.0 };
        let c = c * flip;
        let mut s2 = 0.0;
        for i in 0..A {
            v[i] = flip * row[i] - c * mu[i];
            s2 += v[i] * v[i];
        }
        cos[k] = c;
        sin[k] = s2.sqrt();
    }
    // theta = atan2(s, c) and Log = (theta / s) w, in a loop without branches.
    let scale: Vec<f64> = sin
        .iter()
        .zip(&cos)
        .map(|(&s, &c)| {
            let t = atan2_nonnegative(s, c);
            if s > f64::MIN_POSITIVE { t / s } else { 0.0 }
        })
        .collect();
    let mut s = Sums::zero();
    for (k, (row, v)) in data
        .chunks_exact(A)
        .zip(tangent.chunks_exact(A))
        .enumerate()
    {
        let w = weight(weights, first_row + k);
        if w == 0.0 {
            continue;
        }
        let (c, sn) = (cos[k], sin[k]);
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
        let v = SVector::<f64, A>::from_column_slice(v);
        let f = scale[k];
        s.e += v * (w * f);
        if hessian {
            // theta cot theta = (theta / s) c; u = w / s.
            let g = f * c;
            s.g += w * g;
            let u = v / sn;
            s.m += (u * u.transpose()) * (w * (1.0 - g));
        }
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
    hessian: bool,
) -> Sums<A> {
    let data = points.as_slice();
    let parts: Vec<Sums<A>> = if points.len() <= CHUNK {
        vec![chunk_sums(
            manifold, mu, data, 0, weights, antipodal, hessian,
        )]
    } else {
        data.par_chunks(CHUNK * A)
            .enumerate()
            .map(|(k, d)| chunk_sums(manifold, mu, d, k * CHUNK, weights, antipodal, hessian))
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
    // The Hessian of the first two steps is kept for the rest (a chord method: the same fixed
    // point, and the Hessian changes little once the mean is close).
    let mut kept: Option<Option<nalgebra::Cholesky<f64, nalgebra::Const<A>>>> = None;
    for iteration in 0..settings.max_iterations {
        let fresh = iteration < 2 || kept.is_none();
        let s = sums(manifold, &mu, points, weights, antipodal, fresh);
        let e = s.e / total;
        let size = e.norm();
        if fresh {
            kept = Some(if s.antipode {
                None
            } else {
                let h = (SMatrix::<f64, A, A>::identity() - mu * mu.transpose()) * (s.g / total)
                    + s.m / total
                    + mu * mu.transpose();
                h.cholesky()
            });
        }
        let newton_step = kept
            .as_ref()
            .and_then(|c| c.as_ref())
            .filter(|_| !s.antipode)
            .map(|c| c.solve(&e))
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

/// Eq. (10) on the circle S^1, where Newton's step is eq. (10)'s (the tangent space is the
/// direction of every Log, so `H = 1`): each point's angle `phi_n = atan2(y_n, x_n)` is found
/// once, and `Log_mu(x_n) = phi_n - phi_mu` wrapped into `(-pi, pi]`, so that a step costs a
/// subtraction per point instead of an arc tangent (points all around the circle take many
/// steps). The mean is `(cos phi, sin phi)`.
fn circle(
    points: &Points,
    weights: Option<&[f64]>,
    total: f64,
    start: &[f64],
    settings: &MeanSettings,
) -> FrechetMean {
    use std::f64::consts::{PI, TAU};
    let angles: Vec<f64> = points
        .iter()
        .map(|x| crate::manifold::atan2_branchless(x[1], x[0]))
        .collect();
    let mut phi = crate::manifold::atan2_branchless(start[1], start[0]);
    let mut history = Vec::new();
    let mut status = MeanStatus::MaxIterations;
    for _ in 0..settings.max_iterations {
        // Branch-free wrapping (random angles would mispredict every other branch), four
        // running sums so that the additions pipeline.
        let part = |first: usize, a: &[f64]| {
            let mut sums = [0.0; 4];
            for (k, t) in a.iter().enumerate() {
                let d = t - phi;
                let d = d - TAU * f64::from(u8::from(d > PI)) + TAU * f64::from(u8::from(d <= -PI));
                sums[k % 4] += weight(weights, first + k) * d;
            }
            (sums[0] + sums[1]) + (sums[2] + sums[3])
        };
        let parts: Vec<f64> = angles
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(k, a)| part(k * CHUNK, a))
            .collect();
        let e = parts.iter().sum::<f64>() / total;
        phi += e;
        if phi > PI {
            phi -= TAU;
        } else if phi <= -PI {
            phi += TAU;
        }
        history.push(e.abs());
        if e.abs() < settings.tolerance {
            status = MeanStatus::Converged;
            break;
        }
    }
    FrechetMean {
        mean: vec![phi.cos(), phi.sin()],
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
        2 if !antipodal => circle(points, weights, total, start, settings),
        3 => newton::<3>(manifold, points, weights, total, start, settings, antipodal),
        4 => newton::<4>(manifold, points, weights, total, start, settings, antipodal),
        _ => return None,
    })
}

//! The Fréchet mean (eq. 9) on spheres and unit quaternions by Newton's method with the exact
//! Riemannian Hessian.
//!
//! Eq. (10)'s iteration `mu <- Exp_mu(e)`, `e = sum_n w_n Log_mu(x_n) / W`, is a gradient step
//! on `F(mu) = sum_n w_n d(mu, x_n)^2 / (2W)` (`grad F = -e`). It converges linearly, slowly
//! for spread data (poses all around a ball take all 100 steps). Newton's method has the same
//! fixed points and converges quadratically near a mean whose Hessian is positive definite,
//! that is away from the cut locus: when points lie near the antipode of the iterate
//! (orientations spread towards pi from each other), `F` has several local minima and flat
//! directions, the Hessian is indefinite, the iteration falls back to eq. (10)'s step and may
//! end with status `max_iterations` (the selection then marks the candidate unreliable). With
//! `v_n = Log_mu(x_n)`, `theta_n = |v_n|`, `u_n = v_n / theta_n` and `P = I - mu mu^T`, the
//! Hessian of `d(mu, x_n)^2 / 2` on the round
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
//! (`circle`).
//!
//! The points are stored as columns (one array per coordinate) and visited in blocks of
//! `BLOCK`: the cosines, sines and arc tangents ([`atan2_over_y_block`], one division per
//! pass) of a block are loops that vectorise, and a step without the Hessian adds
//! `w (theta / s) (y - c mu)` into `LANES` running sums without storing the tangents. The
//! loops are compiled for AVX2 too and chosen at run time (pulp); no multiply-add is fused,
//! so the instruction set does not change a bit ([`portable_mean`] is the baseline).
//!
//! The sums run over fixed chunks of points, in parallel, and are added in chunk order: the
//! result does not depend on the number of threads.

use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

use super::mean::{FrechetMean, MeanSettings, MeanStatus, mean_start};
use crate::manifold::{KnownManifold, Manifold, Points, weight};
pub use crate::manifold::{atan2_nonnegative, atan2_over_y_block};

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

/// Points per block of the inner loops: the block's cosines, sines, tangents and scales live
/// on the stack, so that an iteration allocates nothing. The sums do not depend on it (the
/// lanes take the points in the same order whatever the block), only how finely the blocks
/// without weight are skipped: 32 is 2 % faster than 128 on the EM, with the same bits.
const BLOCK: usize = 32;

/// The points' coordinates as columns (structure of arrays), so that the loops over points
/// vectorise: `cols[i][n]` is coordinate `i` of point `n`.
#[derive(Debug, Clone)]
pub(super) struct Columns<const A: usize> {
    cols: [Vec<f64>; A],
}

impl<const A: usize> Columns<A> {
    fn new(points: &Points) -> Self {
        let n = points.len();
        let mut cols: [Vec<f64>; A] = std::array::from_fn(|_| Vec::with_capacity(n));
        for row in points.as_slice().chunks_exact(A) {
            for (col, &x) in cols.iter_mut().zip(row) {
                col.push(x);
            }
        }
        Self { cols }
    }

    fn len(&self) -> usize {
        self.cols[0].len()
    }

    /// The points `first..first + len` into `x`, zero-padded to a full block.
    fn copy_block(&self, first: usize, len: usize, x: &mut [[f64; BLOCK]; A]) {
        for (xi, col) in x.iter_mut().zip(&self.cols) {
            xi[..len].copy_from_slice(&col[first..first + len]);
            xi[len..].fill(0.0);
        }
    }
}

/// The sums over the points `first_row..first_row + rows` at `mu`, block by block, each in
/// three passes: the cosines and sines of the angles to `mu` and the tangents, their angles
/// (a loop that vectorises), then the sums (in point order).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn chunk_sums<const A: usize>(
    manifold: &KnownManifold,
    mu: &SVector<f64, A>,
    columns: &Columns<A>,
    first_row: usize,
    rows: usize,
    weights: Option<&[f64]>,
    antipodal: bool,
    hessian: bool,
) -> Sums<A> {
    let mut s = Sums::zero();
    let mut cos = [0.0; BLOCK];
    let mut sin = [0.0; BLOCK];
    let mut scale = [0.0; BLOCK];
    let mut tangent = [[0.0; BLOCK]; A];
    let mut x = [[0.0; BLOCK]; A];
    let mut block = first_row;
    let last = first_row + rows;
    while block < last {
        let len = BLOCK.min(last - block);
        if without_weight(weights, block, len) {
            block += len;
            continue;
        }
        // The block's coordinates, zero-padded to a full block (padding is never summed).
        columns.copy_block(block, len, &mut x);
        // Per point: w = y - c mu (y in mu's hemisphere for quaternions), c = mu . y, s = |w|.
        for k in 0..BLOCK {
            let mut c = 0.0;
            for i in 0..A {
                c += mu[i] * x[i][k];
            }
            // Brought into mu's hemisphere (quaternions): y = -x, c = -c.
            let flip = if antipodal && c < 0.0 { -1.0 } else { 1.0 };
            let c = c * flip;
            let mut s2 = 0.0;
            for i in 0..A {
                let v = flip * x[i][k] - c * mu[i];
                tangent[i][k] = v;
                s2 += v * v;
            }
            cos[k] = c;
            sin[k] = s2.sqrt();
        }
        // theta = atan2(s, c) and Log = (theta / s) w, in a loop without branches.
        for k in 0..BLOCK {
            let (sn, c) = (sin[k], cos[k]);
            let t = atan2_nonnegative(sn, c);
            scale[k] = if sn > f64::MIN_POSITIVE { t / sn } else { 0.0 };
        }
        for k in 0..len {
            let w = weight(weights, block + k);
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
                    let row: [f64; A] = std::array::from_fn(|i| x[i][k]);
                    let mut log = [0.0; A];
                    manifold.log_into(mu.as_slice(), &row, &mut log);
                    s.e += SVector::<f64, A>::from(log) * w;
                    s.antipode = true;
                }
                continue;
            }
            let v = SVector::<f64, A>::from_fn(|i, _| tangent[i][k]);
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
        block += len;
    }
    s
}

/// Whether the points `first..first + len` all have weight 0. Such a block adds only zeros to
/// the sums (`0 f x` is a zero and `s + 0 = s`), so skipping it leaves them the same bit for
/// bit; in the EM's M-steps about half the responsibilities are exactly 0.
#[inline(always)]
fn without_weight(weights: Option<&[f64]>, first: usize, len: usize) -> bool {
    weights.is_some_and(|w| w[first..first + len].iter().all(|v| *v == 0.0))
}

/// Lanes of the running sums in [`chunk_step`] (independent additions that vectorise).
const LANES: usize = 4;

/// Eq. (10)'s `sum w Log_mu(x)` over the points `first_row..first_row + rows`, without the
/// Hessian: with `y = flip x` in mu's hemisphere, `c = mu . y`, `s = |y - c mu|` and
/// `f = atan2(s, c) / s`, the sum of `w f (y - c mu)`, block by block in passes that vectorise
/// (the tangents are recomputed, not stored), the sums in [`LANES`] lanes. `None` if a point
/// is antipodal to the mean (a sphere, not quaternions), where the Log is the manifold's
/// convention: the caller then sums with [`chunk_sums`].
#[inline(always)]
fn chunk_step<const A: usize>(
    mu: &SVector<f64, A>,
    columns: &Columns<A>,
    first_row: usize,
    rows: usize,
    weights: Option<&[f64]>,
    antipodal: bool,
) -> Option<SVector<f64, A>> {
    static ZEROS: [f64; BLOCK] = [0.0; BLOCK];
    static ONES: [f64; BLOCK] = [1.0; BLOCK];
    let mut acc = Lanes {
        x: [[0.0; LANES]; A],
    };
    let mut xbuf = [[0.0; BLOCK]; A];
    let mut wbuf = [0.0; BLOCK];
    let mut antipode = false;
    let mut block = first_row;
    let last = first_row + rows;
    while block < last {
        let len = BLOCK.min(last - block);
        let end = block + len;
        if without_weight(weights, block, len) {
            block = end;
            continue;
        }
        // A full block is read in place; the last, short one is copied and zero-padded
        // (weight 0, never summed).
        let mut x: [&[f64; BLOCK]; A] = [&ZEROS; A];
        let mut full = len == BLOCK;
        for (xi, col) in x.iter_mut().zip(&columns.cols) {
            match <&[f64; BLOCK]>::try_from(&col[block..end]) {
                Ok(v) => *xi = v,
                Err(_) => full = false,
            }
        }
        let w: Option<&[f64; BLOCK]> = match weights {
            Some(ws) => ws[block..end].try_into().ok(),
            None => Some(&ONES),
        };
        antipode |= match (full, w) {
            (true, Some(w)) => block_step(mu, x, w, antipodal, &mut acc),
            _ => {
                columns.copy_block(block, len, &mut xbuf);
                match weights {
                    Some(ws) => wbuf[..len].copy_from_slice(&ws[block..end]),
                    None => wbuf[..len].fill(1.0),
                }
                wbuf[len..].fill(0.0);
                let x: [&[f64; BLOCK]; A] = std::array::from_fn(|i| &xbuf[i]);
                block_step(mu, x, &wbuf, antipodal, &mut acc)
            }
        };
        block = end;
    }
    if antipode {
        return None;
    }
    let sum = |l: &[f64; LANES]| (l[0] + l[1]) + (l[2] + l[3]);
    Some(SVector::<f64, A>::from_fn(|i, _| sum(&acc.x[i])))
}

/// The running sum `sum w Log_mu(x)` of [`chunk_step`], in [`LANES`] lanes.
struct Lanes<const A: usize> {
    x: [[f64; LANES]; A],
}

/// One block of [`chunk_step`]: adds its points to `acc`; true if a point with weight is
/// antipodal to `mu` (spheres only).
// Index loops over fixed blocks: the shape that LLVM vectorises across points.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn block_step<const A: usize>(
    mu: &SVector<f64, A>,
    x: [&[f64; BLOCK]; A],
    w: &[f64; BLOCK],
    antipodal: bool,
    acc: &mut Lanes<A>,
) -> bool {
    let mut cos = [0.0; BLOCK];
    let mut sin = [0.0; BLOCK];
    let mut scale = [0.0; BLOCK];
    for k in 0..BLOCK {
        let mut c = 0.0;
        for i in 0..A {
            c += mu[i] * x[i][k];
        }
        // Quaternions: the sign of c is carried in cos and undone below (|c| is the cosine to
        // the point brought into mu's hemisphere, y = flip x).
        cos[k] = c;
        let flip = if antipodal && c < 0.0 { -1.0 } else { 1.0 };
        let c = c * flip;
        // s = |y - c mu| from the tangent itself: sqrt(|x|^2 - c^2) would lose the sine of
        // points near the antipode of a sphere's mean, where f = theta / s is large.
        let mut s2 = 0.0;
        for i in 0..A {
            let v = flip * x[i][k] - c * mu[i];
            s2 += v * v;
        }
        sin[k] = s2.sqrt();
    }
    let mut angle_cos = [0.0; BLOCK];
    for k in 0..BLOCK {
        angle_cos[k] = if antipodal { cos[k].abs() } else { cos[k] };
    }
    // f = theta / s; at the mean (s = 0) the term y - c mu vanishes whatever f is.
    atan2_over_y_block(&sin, &angle_cos, 1.0, &mut scale);
    // Log_mu(x) w = (w f) (flip x - |c| mu), recomputed from x: the tangents are not stored.
    let mut wf = [0.0; BLOCK];
    let mut wfc = [0.0; BLOCK];
    for k in 0..BLOCK {
        let flip = if antipodal && cos[k] < 0.0 { -1.0 } else { 1.0 };
        wf[k] = w[k] * scale[k] * flip;
        wfc[k] = w[k] * scale[k] * angle_cos[k];
    }
    // Lane l sums the points l, l + LANES, ...; the lanes are local, so that they stay in
    // registers.
    let mut sx = acc.x;
    for g in 0..BLOCK / LANES {
        for l in 0..LANES {
            let k = g * LANES + l;
            for i in 0..A {
                sx[i][l] += wf[k] * x[i][k] - wfc[k] * mu[i];
            }
        }
    }
    acc.x = sx;
    !antipodal && (0..BLOCK).any(|k| sin[k] <= f64::MIN_POSITIVE && cos[k] < 0.0 && w[k] != 0.0)
}

/// One chunk's sums, as an operation that pulp compiles once per instruction set: every
/// function it calls is inlined into it, so that the loops vectorise with that set.
struct Chunk<'a, const A: usize> {
    manifold: &'a KnownManifold,
    mu: &'a SVector<f64, A>,
    columns: &'a Columns<A>,
    first: usize,
    rows: usize,
    weights: Option<&'a [f64]>,
    antipodal: bool,
    hessian: bool,
}

impl<const A: usize> pulp::WithSimd for Chunk<'_, A> {
    type Output = Sums<A>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Sums<A> {
        if !self.hessian
            && let Some(e) = chunk_step(
                self.mu,
                self.columns,
                self.first,
                self.rows,
                self.weights,
                self.antipodal,
            )
        {
            return Sums { e, ..Sums::zero() };
        }
        chunk_sums(
            self.manifold,
            self.mu,
            self.columns,
            self.first,
            self.rows,
            self.weights,
            self.antipodal,
            self.hessian,
        )
    }
}

/// The sums over all points: fixed chunks, in parallel, added in order.
fn sums<const A: usize>(
    manifold: &KnownManifold,
    mu: &SVector<f64, A>,
    columns: &Columns<A>,
    weights: Option<&[f64]>,
    antipodal: bool,
    hessian: bool,
    portable: bool,
) -> Sums<A> {
    let n = columns.len();
    // Each chunk runs with the widest vector instructions the CPU has (pulp's runtime
    // dispatch), or with the baseline set (`portable`); the arithmetic is the same,
    // operation for operation.
    let arch = if portable {
        pulp::Arch::Scalar
    } else {
        pulp::Arch::new()
    };
    let chunk = |k: usize| {
        let first = k * CHUNK;
        arch.dispatch(Chunk {
            manifold,
            mu,
            columns,
            first,
            rows: CHUNK.min(n - first),
            weights,
            antipodal,
            hessian,
        })
    };
    let parts: Vec<Sums<A>> = if n <= CHUNK {
        vec![chunk(0)]
    } else {
        (0..n.div_ceil(CHUNK)).into_par_iter().map(chunk).collect()
    };
    parts.iter().fold(Sums::zero(), |a, p| a.add(p))
}

/// Newton's method for the weighted Fréchet mean of `points` on S^(A-1) (`antipodal`: unit
/// quaternions, q and -q one point), from `start`; `total` is the weight sum.
#[allow(clippy::too_many_arguments)]
fn newton<const A: usize>(
    manifold: &KnownManifold,
    columns: &Columns<A>,
    weights: Option<&[f64]>,
    total: f64,
    start: &[f64],
    settings: &MeanSettings,
    antipodal: bool,
    portable: bool,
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
        let s = sums(manifold, &mu, columns, weights, antipodal, fresh, portable);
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
    FrechetMean::ended(mu.as_slice().to_vec(), status, history)
}

/// Eq. (10) on the circle S^1, where Newton's step is eq. (10)'s (the tangent space is the
/// direction of every Log, so `H = 1`): each point's angle `phi_n = atan2(y_n, x_n)` is found
/// once, and `Log_mu(x_n) = phi_n - phi_mu` wrapped into `(-pi, pi]`, so that a step costs a
/// subtraction per point instead of an arc tangent (points all around the circle take many
/// steps). The mean is `(cos phi, sin phi)`.
fn circle(
    angles: &[f64],
    weights: Option<&[f64]>,
    total: f64,
    start: &[f64],
    settings: &MeanSettings,
) -> FrechetMean {
    use std::f64::consts::{PI, TAU};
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
    FrechetMean::ended(vec![phi.cos(), phi.sin()], status, history)
}

/// The Newton mean of a sphere or unit quaternions (the fit's mean there) computed with the
/// CPU's baseline instruction set only, without pulp's runtime dispatch: the reference that
/// the dispatched mean must equal bit for bit. `None` for other manifolds.
pub fn portable_mean(
    manifold: &KnownManifold,
    points: &Points,
    weights: Option<&[f64]>,
    settings: &MeanSettings,
) -> crate::Result<Option<FrechetMean>> {
    let (total, start) = mean_start(manifold, points, weights, settings)?;
    Ok(newton_mean(
        manifold, points, weights, total, &start, settings, true,
    ))
}

/// The Newton mean for S^1, S^2, S^3 and unit quaternions; `None` for other manifolds.
/// `portable`: without runtime SIMD dispatch.
pub(super) fn newton_mean(
    manifold: &KnownManifold,
    points: &Points,
    weights: Option<&[f64]>,
    total: f64,
    start: &[f64],
    settings: &MeanSettings,
    portable: bool,
) -> Option<FrechetMean> {
    let layout = SphereLayout::new(manifold, points)?;
    Some(layout.mean(manifold, weights, total, start, settings, portable))
}

/// A sphere's or unit quaternions' points laid out once for the Newton means of many weights
/// (the EM's M-steps reweigh the same points): the columns of S^2, S^3 and the quaternions,
/// the angles of S^1.
#[derive(Debug, Clone)]
pub(super) enum SphereLayout {
    /// S^1: each point's angle `atan2(y, x)`.
    Circle(Vec<f64>),
    /// S^2.
    Columns3(Columns<3>),
    /// S^3 and unit quaternions.
    Columns4(Columns<4>),
}

impl SphereLayout {
    /// The layout of `points` on `manifold`; `None` for manifolds other than S^1, S^2, S^3 and
    /// unit quaternions (or points of another width).
    pub(super) fn new(manifold: &KnownManifold, points: &Points) -> Option<Self> {
        let antipodal = match manifold {
            KnownManifold::Quaternion(_) => true,
            KnownManifold::Sphere(_) => false,
            _ => return None,
        };
        if points.ambient_dim() != manifold.ambient_dim() {
            return None;
        }
        Some(match manifold.ambient_dim() {
            2 if !antipodal => Self::Circle(
                points
                    .iter()
                    .map(|x| crate::manifold::atan2_branchless(x[1], x[0]))
                    .collect(),
            ),
            3 => Self::Columns3(Columns::new(points)),
            4 => Self::Columns4(Columns::new(points)),
            _ => return None,
        })
    }

    /// The Newton mean of the laid-out points with `weights` (sum `total`) from `start`.
    pub(super) fn mean(
        &self,
        manifold: &KnownManifold,
        weights: Option<&[f64]>,
        total: f64,
        start: &[f64],
        settings: &MeanSettings,
        portable: bool,
    ) -> FrechetMean {
        let antipodal = matches!(manifold, KnownManifold::Quaternion(_));
        match self {
            Self::Circle(angles) => circle(angles, weights, total, start, settings),
            Self::Columns3(c) => newton::<3>(
                manifold, c, weights, total, start, settings, antipodal, portable,
            ),
            Self::Columns4(c) => newton::<4>(
                manifold, c, weights, total, start, settings, antipodal, portable,
            ),
        }
    }
}

/// The instruction set pulp's runtime dispatch chooses on this CPU for the mean's chunks, as
/// pulp names it: `Scalar` (the baseline, what [`portable_mean`] uses), `V3` (x86-64-v3: AVX2
/// and FMA) or `V4` (AVX-512).
pub fn dispatched_instruction_set() -> String {
    let arch = format!("{:?}", pulp::Arch::new());
    arch.split(|c: char| !c.is_alphanumeric())
        .next()
        .unwrap_or("Scalar")
        .to_string()
}

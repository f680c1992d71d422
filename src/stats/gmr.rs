//! Gaussian mixture regression over time, in R^d and on manifolds (Calinon 2016; Zeestraten et
//! al. 2017; Calinon 2020), and the Riemannian GMM it conditions.
//!
//! Euclidean GMR: for an input `t` (the first `n_in` dimensions) and component k,
//! `h_k(t) = pi_k N(t | mu_I^k, Sigma_II^k) / sum_j pi_j N(t | mu_I^j, Sigma_II^j)` (log domain),
//! `mu_k(t) = mu_O^k + Sigma_OI^k (Sigma_II^k)^-1 (t - mu_I^k)`,
//! `Sigma_k = Sigma_OO^k - Sigma_OI^k (Sigma_II^k)^-1 Sigma_IO^k`, and the output is
//! `mu(t) = sum_k h_k mu_k(t)`, `Sigma(t) = sum_k h_k (Sigma_k + mu_k mu_k^T) - mu mu^T`.
//!
//! On a manifold M with a Euclidean time input, each component's mean is `(mu_t^k, mu_M^k)` and
//! its covariance lives in `R x T_(mu_M^k) M`. The conditional mean of a component is
//! `y_k = Exp_(mu_M^k)(Sigma_MT^k / sigma_tt^k (t - mu_t^k))`, the output mean is the
//! `h_k`-weighted Fréchet mean `m` of the `y_k`, and the output covariance is
//! `sum_k h_k (A_k Sigma_k A_k^T + d_k d_k^T)` with `A_k` the parallel transport from
//! `T_(mu_M^k)` to `T_m` in coordinates and `d_k = Log_m(y_k)`.

use crate::error::{Error, Result, SettingsError};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::manifold::{KnownManifold, Manifold, Points};
use crate::stats::gaussian::{MeanLayout, frechet_mean_known};
use crate::stats::gmm::{
    EmStatus, Gmm, GmmInit, GmmSettings, LN_2PI, check_labels, exp_or_zero, factors, ln_weight,
    log_sum_exp, one_hot, phase_slices,
};
use crate::stats::mean::MeanSettings;

/// Normalised weights from log-weights.
fn normalise(log_w: &[f64]) -> Vec<f64> {
    let lse = log_sum_exp(log_w);
    log_w.iter().map(|v| exp_or_zero(v - lse)).collect()
}

/// Euclidean GMR: the conditional mean and covariance of the last `d - n_in` dimensions given
/// the first `n_in` at each input row of `inputs` (m x n_in).
pub fn gmr(
    gmm: &Gmm,
    n_in: usize,
    inputs: &DMatrix<f64>,
) -> Result<Vec<(DVector<f64>, DMatrix<f64>)>> {
    let d = gmm.means.first().map_or(0, |m| m.len());
    if n_in == 0 || n_in >= d || inputs.ncols() != n_in {
        return Err(Error::Length {
            what: "GMR inputs",
            expected: n_in,
            got: inputs.ncols(),
        });
    }
    let n_out = d - n_in;
    // Per component: inverse of Sigma_II, its log-determinant, the regression matrix and the
    // conditional covariance.
    let mut parts = Vec::with_capacity(gmm.len());
    for (mu, cov) in gmm.means.iter().zip(&gmm.covariances) {
        let sii = cov.view((0, 0), (n_in, n_in)).into_owned();
        let soi = cov.view((n_in, 0), (n_out, n_in)).into_owned();
        let soo = cov.view((n_in, n_in), (n_out, n_out)).into_owned();
        let (chol, log_det) = super::linalg::cholesky_log_det(&sii)?;
        let inv = chol.inverse();
        let a = &soi * &inv;
        let cond = &soo - &a * soi.transpose();
        parts.push((
            mu.rows(0, n_in).into_owned(),
            mu.rows(n_in, n_out).into_owned(),
            inv,
            log_det,
            a,
            cond,
        ));
    }
    let mut out = Vec::with_capacity(inputs.nrows());
    for r in 0..inputs.nrows() {
        let x = inputs.row(r).transpose();
        let log_w: Vec<f64> = gmm
            .weights
            .iter()
            .zip(&parts)
            .map(|(w, (mi, _, inv, ld, _, _))| {
                let dx = &x - mi;
                ln_weight(*w) - 0.5 * (n_in as f64 * LN_2PI + ld + (dx.transpose() * inv * &dx)[0])
            })
            .collect();
        let h = normalise(&log_w);
        let mut mean = DVector::zeros(n_out);
        let mut second = DMatrix::zeros(n_out, n_out);
        for (hk, (mi, mo, _, _, a, cond)) in h.iter().zip(&parts) {
            let mk = mo + a * (&x - mi);
            second += (cond + &mk * mk.transpose()) * *hk;
            mean += mk * *hk;
        }
        let cov = second - &mean * mean.transpose();
        out.push((mean, (&cov + cov.transpose()) * 0.5));
    }
    Ok(out)
}

/// A Gaussian mixture on `R x M` (time and a manifold), each covariance in
/// `R x T_(mu_k) M` coordinates (time first).
#[derive(Debug, Clone, PartialEq)]
pub struct RiemannianGmm {
    /// The manifold M.
    pub manifold: KnownManifold,
    /// Mixing weights.
    pub weights: Vec<f64>,
    /// Time means.
    pub time_means: Vec<f64>,
    /// Means on M (ambient coordinates).
    pub means: Vec<Vec<f64>>,
    /// Covariances, (1 + dim M) square, time first.
    pub covariances: Vec<DMatrix<f64>>,
}

/// The result of [`fit_riemannian_gmm`].
#[derive(Debug, Clone, PartialEq)]
pub struct RiemannianGmmFit {
    /// The mixture.
    pub gmm: RiemannianGmm,
    /// Final log-likelihood (tangent-space densities, eq. 8).
    pub log_likelihood: f64,
    /// EM iterations.
    pub iterations: usize,
    /// How EM ended.
    pub status: EmStatus,
    /// Log-likelihood after the initialisation and every iteration.
    pub history: Vec<f64>,
}

/// A regression output on M: the mean point and the covariance in `T_mean M` coordinates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ManifoldPrediction {
    /// The mean (ambient coordinates).
    pub mean: Vec<f64>,
    /// Covariance in tangent coordinates at the mean.
    pub covariance: DMatrix<f64>,
}

/// The joint residuals `[t_i - mu_t; Log_mu(x_i)]` (tangent coordinates) of every sample for
/// every component: component `c`'s `n` rows of `1 + d` values from `c n (1 + d)` on. The
/// M-step's covariance and the E-step that follows it use the same means, so one Log per
/// sample and component serves both.
struct Residuals {
    width: usize,
    n: usize,
    data: Vec<f64>,
}

impl Residuals {
    /// Room for `k` components' residuals of `n` samples, `width` values each.
    fn new(width: usize, n: usize, k: usize) -> Self {
        Self {
            width,
            n,
            data: vec![0.0; k * n * width],
        }
    }
}

impl RiemannianGmm {
    /// Component `c`'s joint residuals of all samples into `out` (`n` rows of `1 + d`)
    /// ([`joint_residuals`]).
    fn component_residuals(&self, c: usize, times: &[f64], points: &Points, out: &mut [f64]) {
        joint_residuals(
            &self.manifold,
            self.time_means[c],
            &self.means[c],
            times,
            points,
            out,
        );
    }

    /// Every component's joint residuals of `(times, points)`.
    fn residuals(&self, times: &[f64], points: &Points) -> Residuals {
        let (n, k, width) = (points.len(), self.weights.len(), 1 + self.manifold.dim());
        let mut residuals = Residuals::new(width, n, k);
        for (c, block) in residuals.data.chunks_exact_mut(n * width).enumerate() {
            self.component_residuals(c, times, points, block);
        }
        residuals
    }

    /// Responsibilities (n x K) and log-likelihood of `(times, points)` with the densities of
    /// eq. (8) on `R x M`.
    pub fn responsibilities(&self, times: &[f64], points: &Points) -> Result<(DMatrix<f64>, f64)> {
        let residuals = self.residuals(times, points);
        let mut q = Vec::new();
        let mut r = DMatrix::zeros(points.len(), self.weights.len());
        let ll = self.responsibilities_into(&residuals, &mut q, &mut r)?;
        Ok((r, ll))
    }

    /// [`RiemannianGmm::responsibilities`] from the joint residuals, into `r` (n x K, every
    /// entry written), with `q` as room for the quadratic forms: the EM's iterations reuse both.
    /// Returns the log-likelihood.
    fn responsibilities_into(
        &self,
        residuals: &Residuals,
        q: &mut Vec<f64>,
        r: &mut DMatrix<f64>,
    ) -> Result<f64> {
        let k = self.weights.len();
        let (n, width) = (residuals.n, residuals.width);
        let chols = factors(&self.covariances)?;
        if chols
            .iter()
            .any(|(l, _)| (0..width).any(|j| l[(j, j)] == 0.0))
        {
            return Err(Error::NotPositiveDefinite { dimension: width });
        }
        // Per component: ln pi_c, and width ln 2 pi + ln det Sigma_c (the order of the sums as
        // written out in full below, so the values are the same to the last bit).
        let log_w: Vec<f64> = self.weights.iter().copied().map(ln_weight).collect();
        let constants: Vec<f64> = chols
            .iter()
            .map(|(_, ld)| width as f64 * LN_2PI + ld)
            .collect();
        // q[c n + i] = |L_c^-1 res_ci|^2, a block of samples at a time (every entry written).
        // The components in parallel (each one's forms are its own: the same bits on any
        // thread).
        use rayon::prelude::*;
        q.resize(k * n, 0.0);
        let arch = pulp::Arch::new();
        q.par_chunks_exact_mut(n).enumerate().for_each(|(c, out)| {
            let l = &chols[c].0;
            arch.dispatch(Quadratics {
                l: l.as_slice(),
                width,
                residuals: &residuals.data[c * n * width..(c + 1) * n * width],
                out,
            });
        });
        let mut ll = 0.0;
        let mut lj = vec![0.0; k];
        for i in 0..n {
            for c in 0..k {
                lj[c] = log_w[c] - 0.5 * (constants[c] + q[c * n + i]);
            }
            let lse = log_sum_exp(&lj);
            ll += lse;
            for c in 0..k {
                r[(i, c)] = exp_or_zero(lj[c] - lse);
            }
        }
        Ok(ll)
    }

    /// GMR at time `t` on M (see the module docs).
    pub fn regress(&self, t: f64, mean_settings: &MeanSettings) -> Result<ManifoldPrediction> {
        let m = &self.manifold;
        let d = m.dim();
        let k = self.weights.len();
        let mut log_w = Vec::with_capacity(k);
        let mut ys = Points::with_capacity(m.ambient_dim(), k);
        let mut conds = Vec::with_capacity(k);
        for c in 0..k {
            let cov = &self.covariances[c];
            let stt = cov[(0, 0)];
            let dt = t - self.time_means[c];
            log_w.push(ln_weight(self.weights[c]) - 0.5 * (LN_2PI + stt.ln() + dt * dt / stt));
            let smt = cov.view((1, 0), (d, 1)).into_owned();
            let xi = &smt * (dt / stt);
            let y = m.exp_coords(&self.means[c], xi.as_slice());
            ys.push(&y)?;
            let smm = cov.view((1, 1), (d, d)).into_owned();
            conds.push(&smm - &smt * smt.transpose() / stt);
        }
        let h = normalise(&log_w);
        let mean = frechet_mean_known(m, &ys, Some(&h), mean_settings)?.mean;
        let mut cov = DMatrix::zeros(d, d);
        for c in 0..k {
            if h[c] == 0.0 {
                continue;
            }
            // Transport of the component's tangent basis to the mean, in coordinates.
            let mut a = DMatrix::zeros(d, d);
            for j in 0..d {
                let mut e = vec![0.0; d];
                e[j] = 1.0;
                let v = m.vector_from_coords(&self.means[c], &e);
                let pv = m.transport(&self.means[c], &mean, &v);
                let col = m.to_coords(&mean, &pv);
                for i in 0..d {
                    a[(i, j)] = col[i];
                }
            }
            let dk = DVector::from_vec(m.log_coords(&mean, ys.get(c)));
            cov += (&a * &conds[c] * a.transpose() + &dk * dk.transpose()) * h[c];
        }
        Ok(ManifoldPrediction {
            mean,
            covariance: (&cov + cov.transpose()) * 0.5,
        })
    }
}

/// The joint residuals `[t_i - time_mean; Log_base(x_i)]` of all samples into `out` (`n` rows
/// of `1 + d`): the time's, then the tangent coordinates of the Logs
/// ([`KnownManifold::log_coords_rows_into`], the same bits as one `log_into` and one
/// `to_coords_into` per point).
fn joint_residuals(
    manifold: &KnownManifold,
    time_mean: f64,
    base: &[f64],
    times: &[f64],
    points: &Points,
    out: &mut [f64],
) {
    let width = 1 + manifold.dim();
    for (row, t) in out.chunks_exact_mut(width).zip(times) {
        row[0] = t - time_mean;
    }
    manifold.log_coords_rows_into(base, points, 0, points.len(), out, width, 1);
}

/// `sum_i w_i res_i res_i^T` of the rows `res_i` (`width` values each) of `block`, each entry
/// summed in sample order as `(res_a res_b) w_i` (the products and sums of the matrix
/// expression, without a matrix per sample). `res_a res_b = res_b res_a` exactly, so the
/// upper triangle is summed and mirrored.
fn weighted_scatter(block: &[f64], width: usize, w: &[f64]) -> DMatrix<f64> {
    let mut upper = vec![0.0; width * width];
    // The widths of the known systems (1 + 6 in 3-D, 1 + 3 planar) with the loops unrolled.
    match width {
        7 => scatter_fixed::<7>(block, w, &mut upper),
        4 => scatter_fixed::<4>(block, w, &mut upper),
        _ => {
            for (row, &wi) in block.chunks_exact(width).zip(w) {
                if wi == 0.0 {
                    continue;
                }
                for (b, rb) in row.iter().enumerate() {
                    let column = &mut upper[b * width..b * width + b + 1];
                    for (acc, ra) in column.iter_mut().zip(row) {
                        *acc += ra * rb * wi;
                    }
                }
            }
        }
    }
    DMatrix::from_fn(width, width, |a, b| {
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        upper[hi * width + lo]
    })
}

/// [`weighted_scatter`]'s sums for rows of `W` values (`upper[b W + a]`, `a <= b`).
fn scatter_fixed<const W: usize>(block: &[f64], w: &[f64], upper: &mut [f64]) {
    let mut acc = [[0.0f64; W]; W];
    for (row, &wi) in block.chunks_exact(W).zip(w) {
        if wi == 0.0 {
            continue;
        }
        let Ok(row) = <&[f64; W]>::try_from(row) else {
            continue;
        };
        for b in 0..W {
            for a in 0..=b {
                acc[b][a] += row[a] * row[b] * wi;
            }
        }
    }
    for (b, column) in acc.iter().enumerate() {
        upper[b * W..b * W + b + 1].copy_from_slice(&column[..=b]);
    }
}

/// Samples per block of the E-step's quadratic forms.
const QUAD_BLOCK: usize = 8;

/// The widest joint residual the blocked quadratic forms take (`1 + dim M` up to 7 for the
/// known manifolds; wider ones take the same arithmetic one sample at a time).
const QUAD_WIDTH: usize = 8;

/// The quadratic forms `q_i = |y_i|^2`, `L y_i = res_i` (forward substitution), of one
/// component's residuals (`width` values per sample), as an operation that pulp compiles once
/// per instruction set. Per sample the arithmetic is nalgebra's solve, operation for operation
/// (`y_j /= L_jj`, then `y_m -= y_j L_mj` below it; `q = ((0 + y_0^2) + y_1^2) + ...`): a block
/// of [`QUAD_BLOCK`] samples runs it in vector lanes, no multiply-add fused, so the bits do not
/// depend on the instruction set or the block.
struct Quadratics<'a> {
    /// The Cholesky factor, column-major `width x width`.
    l: &'a [f64],
    width: usize,
    residuals: &'a [f64],
    out: &'a mut [f64],
}

impl pulp::WithSimd for Quadratics<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Self {
            l,
            width,
            residuals,
            out,
        } = self;
        if width > QUAD_WIDTH {
            for (row, q) in residuals.chunks_exact(width).zip(out.iter_mut()) {
                let mut y = row.to_vec();
                for j in 0..width {
                    let coeff = y[j] / l[j * width + j];
                    y[j] = coeff;
                    for m in j + 1..width {
                        y[m] -= coeff * l[j * width + m];
                    }
                }
                *q = y.iter().fold(0.0, |acc, v| acc + v * v);
            }
            return;
        }
        let mut y = [[0.0f64; QUAD_BLOCK]; QUAD_WIDTH];
        for (rows, qs) in residuals
            .chunks(QUAD_BLOCK * width)
            .zip(out.chunks_mut(QUAD_BLOCK))
        {
            let len = qs.len();
            for (k, row) in rows.chunks_exact(width).enumerate() {
                for (j, v) in row.iter().enumerate() {
                    y[j][k] = *v;
                }
            }
            for yj in y.iter_mut().take(width) {
                yj[len..].fill(0.0);
            }
            for j in 0..width {
                let d = l[j * width + j];
                let (done, below) = y.split_at_mut(j + 1);
                let yj = &mut done[j];
                for v in yj.iter_mut() {
                    *v /= d;
                }
                for (m, ym) in below.iter_mut().take(width - j - 1).enumerate() {
                    let lmj = l[j * width + j + 1 + m];
                    for (a, b) in ym.iter_mut().zip(yj.iter()) {
                        *a -= *b * lmj;
                    }
                }
            }
            let mut acc = [0.0f64; QUAD_BLOCK];
            for yj in y.iter().take(width) {
                for (a, v) in acc.iter_mut().zip(yj) {
                    *a += v * v;
                }
            }
            qs.copy_from_slice(&acc[..len]);
        }
    }
}

/// EM for a Gaussian mixture on `R x M` (time x manifold): E-step with the tangent-space
/// densities of eq. (8), M-step with weighted arithmetic time means, weighted Fréchet means on
/// M (eq. 10) and joint covariances of `[t - mu_t, Log_mu(x)]` (+ lambda I). Initialised
/// time-based (equal slices of time; `settings.init` must be [`GmmInit::TimeBased`]).
pub fn fit_riemannian_gmm(
    manifold: &KnownManifold,
    times: &[f64],
    points: &Points,
    settings: &GmmSettings,
    mean_settings: &MeanSettings,
) -> Result<RiemannianGmmFit> {
    settings.validate()?;
    let (n, k) = (points.len(), settings.components);
    check_samples(times, points, k)?;
    if settings.init != GmmInit::TimeBased {
        return Err(SettingsError::Invalid {
            field: "init",
            reason: "the Riemannian GMM is initialised time-based".into(),
        }
        .into());
    }
    let mut r = one_hot(&phase_slices(times, k), k);
    let mut gmm: Option<RiemannianGmm> = None;
    let mut history = Vec::new();
    let mut ll = f64::NEG_INFINITY;
    let mut status = EmStatus::MaxIterations;
    let mut iterations = 0;
    let m_step = MStep::new(manifold, times, points, settings, mean_settings);
    // The iterations' buffers, allocated once: the joint residuals, the quadratic forms and
    // the next responsibilities (swapped with `r` after each E-step).
    let mut residuals = Residuals::new(1 + manifold.dim(), n, k);
    let mut q = Vec::with_capacity(k * n);
    let mut r_next = DMatrix::zeros(n, k);
    for it in 0..=settings.max_iterations {
        let next = m_step.run(&r, gmm.as_ref(), &mut residuals)?;
        let ll2 = next.responsibilities_into(&residuals, &mut q, &mut r_next)?;
        history.push(ll2);
        let converged = it > 0 && settings.settled(it, n, ll, ll2);
        std::mem::swap(&mut r, &mut r_next);
        ll = ll2;
        gmm = Some(next);
        if it > 0 {
            iterations = it;
        }
        if converged {
            status = EmStatus::Converged;
            break;
        }
    }
    let gmm = gmm.ok_or(SettingsError::Invalid {
        field: "max_iterations",
        reason: "must be at least 1".into(),
    })?;
    Ok(RiemannianGmmFit {
        gmm,
        log_likelihood: ll,
        iterations,
        status,
        history,
    })
}

/// The earliest of `times`: an empty component's time mean before it had one.
fn earliest(times: &[f64]) -> f64 {
    times.iter().copied().fold(f64::INFINITY, f64::min)
}

/// Checks that there is one time per point and at least `k` samples.
fn check_samples(times: &[f64], points: &Points, k: usize) -> Result<()> {
    let n = points.len();
    if times.len() != n {
        return Err(Error::Length {
            what: "times",
            expected: n,
            got: times.len(),
        });
    }
    if n < k {
        return Err(Error::TooFewSamples {
            samples: n,
            components: k,
        });
    }
    Ok(())
}

/// Fits one component to each label's samples on `R x M`: the M-step of
/// [`fit_riemannian_gmm`] with hard responsibilities, `pi_k = n_k / n`, the arithmetic mean
/// of the times, the Fréchet mean on M (eq. 10) and the joint covariance
/// `1/n_k sum [t - mu_t; Log_mu(x)] [t - mu_t; Log_mu(x)]^T + lambda I` of the samples labelled
/// `k`. No EM follows: the status is [`EmStatus::Labelled`], with no iterations and the
/// log-likelihood of the samples under the result (eq. 8's densities). Labels must be in
/// `0..components`, and every component needs a sample. With the labels of
/// [`crate::stats::phase_slices`] this is pbdlib's time-based GMM, without EM.
pub fn fit_riemannian_gmm_to_labels(
    manifold: &KnownManifold,
    times: &[f64],
    points: &Points,
    labels: &[usize],
    settings: &GmmSettings,
    mean_settings: &MeanSettings,
) -> Result<RiemannianGmmFit> {
    settings.validate()?;
    let (n, k) = (points.len(), settings.components);
    check_samples(times, points, k)?;
    check_labels(labels, n, k)?;
    let m_step = MStep::new(manifold, times, points, settings, mean_settings);
    let mut residuals = Residuals::new(1 + manifold.dim(), n, k);
    let gmm = m_step.run(&one_hot(labels, k), None, &mut residuals)?;
    let mut r = DMatrix::zeros(n, k);
    let ll = gmm.responsibilities_into(&residuals, &mut Vec::new(), &mut r)?;
    Ok(RiemannianGmmFit {
        gmm,
        log_likelihood: ll,
        iterations: 0,
        status: EmStatus::Labelled,
        history: vec![ll],
    })
}

/// The M-step of [`fit_riemannian_gmm`].
struct MStep<'a> {
    manifold: &'a KnownManifold,
    times: &'a [f64],
    points: &'a Points,
    /// The earliest time: an empty component's time mean before it had one.
    lo: f64,
    settings: &'a GmmSettings,
    mean_settings: &'a MeanSettings,
    /// The points laid out once for the M-steps' Fréchet means.
    layout: MeanLayout,
}

impl<'a> MStep<'a> {
    /// The M-step of `settings` for these samples (the points laid out once).
    fn new(
        manifold: &'a KnownManifold,
        times: &'a [f64],
        points: &'a Points,
        settings: &'a GmmSettings,
        mean_settings: &'a MeanSettings,
    ) -> Self {
        Self {
            manifold,
            times,
            points,
            lo: earliest(times),
            settings,
            mean_settings,
            layout: MeanLayout::new(manifold, points),
        }
    }

    /// The mixture that the responsibilities `r` (one column per component) weight: weights,
    /// time means, Fréchet means (eq. 10) and joint covariances (+ lambda I). A component
    /// without weight keeps its previous parameters (`prev`; at the start the first point and
    /// the identity) with weight 0. Every component's joint residuals at its new parameters go
    /// into `residuals` (all of it written), for the E-step that follows.
    fn run(
        &self,
        r: &DMatrix<f64>,
        prev: Option<&RiemannianGmm>,
        residuals: &mut Residuals,
    ) -> Result<RiemannianGmm> {
        use rayon::prelude::*;
        let (n, k) = (self.points.len(), r.ncols());
        let width = 1 + self.manifold.dim();
        // The components in parallel: each one's parameters and residuals depend on its own
        // column of `r` alone, so the result is the same whichever thread computes it.
        let components: Vec<Result<Component>> = residuals
            .data
            .par_chunks_mut(n * width)
            .enumerate()
            .map(|(c, block)| self.component(c, &r.as_slice()[c * n..(c + 1) * n], prev, block))
            .collect();
        let mut next = RiemannianGmm {
            manifold: self.manifold.clone(),
            weights: Vec::with_capacity(k),
            time_means: Vec::with_capacity(k),
            means: Vec::with_capacity(k),
            covariances: Vec::with_capacity(k),
        };
        // The first error in the components' order.
        for component in components {
            let c = component?;
            next.weights.push(c.weight);
            next.time_means.push(c.time_mean);
            next.means.push(c.mean);
            next.covariances.push(c.covariance);
        }
        Ok(next)
    }

    /// Component `c` weighted by `w` (column `c` of the responsibilities), its joint residuals
    /// at its new parameters into `block`.
    fn component(
        &self,
        c: usize,
        w: &[f64],
        prev: Option<&RiemannianGmm>,
        block: &mut [f64],
    ) -> Result<Component> {
        let (manifold, times, points) = (self.manifold, self.times, self.points);
        let n = points.len();
        let d = manifold.dim();
        let width = 1 + d;
        let nk: f64 = w.iter().sum();
        if nk <= f64::MIN_POSITIVE * n as f64 {
            let component = Component {
                weight: 0.0,
                time_mean: prev.map_or(self.lo, |g| g.time_means[c]),
                mean: prev.map_or_else(|| points.get(0).to_vec(), |g| g.means[c].clone()),
                covariance: prev.map_or_else(
                    || DMatrix::identity(width, width),
                    |g| g.covariances[c].clone(),
                ),
            };
            joint_residuals(
                manifold,
                component.time_mean,
                &component.mean,
                times,
                points,
                block,
            );
            return Ok(component);
        }
        let time_mean = w.iter().zip(times).map(|(a, b)| a * b).sum::<f64>() / nk;
        let mean = self
            .layout
            .mean(manifold, points, Some(w), self.mean_settings)?
            .mean;
        joint_residuals(manifold, time_mean, &mean, times, points, block);
        let mut covariance = weighted_scatter(block, width, w);
        covariance /= nk;
        super::linalg::add_to_diagonal(&mut covariance, self.settings.regularization);
        Ok(Component {
            weight: nk / n as f64,
            time_mean,
            mean,
            covariance,
        })
    }
}

/// One component of an M-step: its weight, time mean, mean on M and joint covariance.
struct Component {
    weight: f64,
    time_mean: f64,
    mean: Vec<f64>,
    covariance: DMatrix<f64>,
}

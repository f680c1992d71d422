//! Gaussian mixture models by expectation-maximisation, in the log domain (paper Sec. 5.4: the
//! staging GMM).
//!
//! E-step: `ln p_ik = ln pi_k + ln N(x_i | mu_k, Sigma_k)` with the Gaussian's log-density from a
//! Cholesky factor, responsibilities `r_ik = exp(ln p_ik - LSE_k ln p_ik)` (log-sum-exp, nothing
//! is exponentiated before normalising) and the log-likelihood `sum_i LSE_k ln p_ik`.
//! M-step: `N_k = sum_i r_ik`, `pi_k = N_k / n`, `mu_k = sum_i r_ik x_i / N_k`,
//! `Sigma_k = sum_i r_ik (x_i - mu_k)(x_i - mu_k)^T / N_k + lambda I`.
//! The iteration stops when the relative change of the log-likelihood is below the tolerance
//! or, with an average tolerance, when the average log-likelihood per sample changes by less
//! than it ([`GmmSettings::settled`]).
//! A component that loses all its samples keeps its previous mean and covariance, and its weight
//! is floored at `f64::MIN_POSITIVE` so that its logarithm stays finite.

use crate::error::{Error, Result, SettingsError};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// How the components are initialised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GmmInit {
    /// Equal slices of the first column (time), as pbdlib's `init_GMM_timeBased` (the
    /// default, for staging).
    #[default]
    TimeBased,
    /// k-means++ seeding and Lloyd iterations, with the settings' seed.
    KMeansPlusPlus,
}

/// Settings of [`fit_gmm`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GmmSettings {
    /// Number of components. Default 4 (the paper's four stages).
    pub components: usize,
    /// Maximum EM iterations. Default 200.
    pub max_iterations: usize,
    /// Stop when `|LL_t - LL_(t-1)| <= tolerance |LL_(t-1)|`. Default 1e-10.
    pub tolerance: f64,
    /// `lambda` added to every covariance's diagonal. Default 1e-8.
    pub regularization: f64,
    /// Initialisation. Default time-based.
    pub init: GmmInit,
    /// Seed for k-means++. Default 0.
    pub seed: u64,
    /// Also stop when `|LL_t - LL_(t-1)| / n <= average_tolerance` (the average log-likelihood
    /// per sample settled), after at least [`MIN_ITERATIONS_AVERAGE`] iterations: pbdlib's
    /// `EM_GMM` rule (1e-4, 5 to 100 iterations), which takes the change's sign where this
    /// takes its size. Default `None` (only the relative tolerance).
    pub average_tolerance: Option<f64>,
}

/// The iterations an EM runs before [`GmmSettings::average_tolerance`] may stop it (pbdlib's
/// `nbMinSteps`).
pub const MIN_ITERATIONS_AVERAGE: usize = 5;

impl Default for GmmSettings {
    fn default() -> Self {
        Self {
            components: 4,
            max_iterations: 200,
            tolerance: 1e-10,
            regularization: 1e-8,
            init: GmmInit::TimeBased,
            seed: 0,
            average_tolerance: None,
        }
    }
}

impl GmmSettings {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| {
            Err(SettingsError::Invalid { field, reason }.into())
        };
        if self.components == 0 {
            return bad("components", "must be at least 1".into());
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1".into());
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return bad(
                "tolerance",
                format!("must be finite and >= 0, got {}", self.tolerance),
            );
        }
        if !(self.regularization.is_finite() && self.regularization >= 0.0) {
            return bad(
                "regularization",
                format!("must be finite and >= 0, got {}", self.regularization),
            );
        }
        if let Some(t) = self.average_tolerance
            && !(t.is_finite() && t >= 0.0)
        {
            return bad(
                "average_tolerance",
                format!("must be finite and >= 0, got {t}"),
            );
        }
        Ok(())
    }

    /// Whether EM stops after `iteration` (1 for the first) took the log-likelihood of `n`
    /// samples from `previous` to `current`: `|LL_t - LL_(t-1)| <= tolerance |LL_(t-1)|`, or,
    /// with an average tolerance and from iteration [`MIN_ITERATIONS_AVERAGE`] on,
    /// `|LL_t - LL_(t-1)| / n <= average_tolerance`.
    pub fn settled(&self, iteration: usize, n: usize, previous: f64, current: f64) -> bool {
        let change = (current - previous).abs();
        change <= self.tolerance * previous.abs()
            || self.average_tolerance.is_some_and(|t| {
                iteration >= MIN_ITERATIONS_AVERAGE && change / n.max(1) as f64 <= t
            })
    }
}

/// How EM ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EmStatus {
    /// The relative change of the log-likelihood fell below the tolerance.
    Converged,
    /// The iteration limit came first.
    MaxIterations,
    /// The components were fitted to given labels ([`fit_gmm_to_labels`]); no EM was run.
    Labelled,
}

/// A Gaussian mixture.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gmm {
    /// Mixing weights (sum 1).
    pub weights: Vec<f64>,
    /// Means.
    pub means: Vec<DVector<f64>>,
    /// Covariances (regularised).
    pub covariances: Vec<DMatrix<f64>>,
}

/// The result of [`fit_gmm`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GmmFit {
    /// The mixture.
    pub gmm: Gmm,
    /// Final log-likelihood.
    pub log_likelihood: f64,
    /// EM iterations run.
    pub iterations: usize,
    /// How EM ended.
    pub status: EmStatus,
    /// Log-likelihood after the initialisation and after every iteration.
    pub history: Vec<f64>,
}

/// `ln(2 pi)`.
pub(super) const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Cholesky factor and log-determinant of each covariance.
pub(super) fn factors(covs: &[DMatrix<f64>]) -> Result<Vec<(DMatrix<f64>, f64)>> {
    covs.iter()
        .map(|c| {
            let (chol, log_det) = super::linalg::cholesky_log_det(c)?;
            Ok((chol.l(), log_det))
        })
        .collect()
}

/// `ln N(x | mu, L L^T)` given the Cholesky factor and log-determinant; `y` is room for the
/// forward substitution (`d` values).
fn log_normal(x: &[f64], mu: &DVector<f64>, l: &DMatrix<f64>, log_det: f64, y: &mut [f64]) -> f64 {
    let d = mu.len();
    // Forward substitution of L y = x - mu.
    let mut quad = 0.0;
    for i in 0..d {
        let mut s = x[i] - mu[i];
        for j in 0..i {
            s -= l[(i, j)] * y[j];
        }
        y[i] = s / l[(i, i)];
        quad += y[i] * y[i];
    }
    -0.5 * (d as f64 * LN_2PI + log_det + quad)
}

/// `ln sum_k exp(a_k)`, stable.
/// `ln sum_i exp(a_i)`, computed as `m + ln sum_i exp(a_i - m)` with `m = max_i a_i` so that
/// it neither overflows nor underflows; `m` itself when that is not finite (all `-inf`).
pub fn log_sum_exp(a: &[f64]) -> f64 {
    let m = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + a.iter().map(|v| exp_or_zero(v - m)).sum::<f64>().ln()
}

/// `ln pi` of a mixing weight, a component without weight at `ln` of the smallest positive
/// normal (about -708) rather than `-inf`, so that its densities stay finite.
#[inline]
pub fn ln_weight(w: f64) -> f64 {
    w.max(f64::MIN_POSITIVE).ln()
}

/// `exp(x)`, with the libm call skipped where its result is 0: below `ln(2^-1075) = -745.13...`
/// every exponential rounds to `+0` (half the smallest subnormal), so the value is the same bit
/// for bit. In the E-steps about half the responsibilities are such zeros.
#[inline]
pub fn exp_or_zero(x: f64) -> f64 {
    /// Below this every `exp` is `+0` (a margin under `ln(2^-1075)`).
    const UNDERFLOW: f64 = -746.0;
    if x < UNDERFLOW { 0.0 } else { x.exp() }
}

impl Gmm {
    /// Number of components.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }

    /// `ln pi_k + ln N(x_i | mu_k, Sigma_k)` for every row i and component k (n x K).
    pub fn log_joint(&self, data: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        let f = factors(&self.covariances)?;
        let n = data.nrows();
        let mut out = DMatrix::zeros(n, self.len());
        let mut row = vec![0.0; data.ncols()];
        let mut y = vec![0.0; data.ncols()];
        let log_w: Vec<f64> = self.weights.iter().copied().map(ln_weight).collect();
        for i in 0..n {
            for (j, r) in row.iter_mut().enumerate() {
                *r = data[(i, j)];
            }
            for k in 0..self.len() {
                out[(i, k)] = log_w[k] + log_normal(&row, &self.means[k], &f[k].0, f[k].1, &mut y);
            }
        }
        Ok(out)
    }

    /// Responsibilities `r_ik` (rows sum to 1) and the log-likelihood.
    pub fn responsibilities(&self, data: &DMatrix<f64>) -> Result<(DMatrix<f64>, f64)> {
        let mut lj = self.log_joint(data)?;
        let mut ll = 0.0;
        let mut buf = vec![0.0; self.len()];
        for i in 0..lj.nrows() {
            for (k, b) in buf.iter_mut().enumerate() {
                *b = lj[(i, k)];
            }
            let lse = log_sum_exp(&buf);
            ll += lse;
            for k in 0..self.len() {
                lj[(i, k)] = exp_or_zero(lj[(i, k)] - lse);
            }
        }
        Ok((lj, ll))
    }

    /// The log-likelihood `sum_i ln sum_k pi_k N(x_i | mu_k, Sigma_k)`.
    pub fn log_likelihood(&self, data: &DMatrix<f64>) -> Result<f64> {
        Ok(self.responsibilities(data)?.1)
    }

    /// Number of free parameters: `(K - 1) + K d + K d (d + 1) / 2`.
    pub fn parameter_count(&self) -> usize {
        let (k, d) = (self.len(), self.means.first().map_or(0, |m| m.len()));
        (k - 1) + k * d + k * d * (d + 1) / 2
    }

    /// Bayesian information criterion `-2 LL + p ln n`.
    pub fn bic(&self, data: &DMatrix<f64>) -> Result<f64> {
        Ok(-2.0 * self.log_likelihood(data)?
            + self.parameter_count() as f64 * (data.nrows() as f64).ln())
    }
}

/// Weighted means and covariances (+ lambda I) of the rows for responsibilities `r` (n x K);
/// components with no weight keep `previous`.
fn m_step(data: &DMatrix<f64>, r: &DMatrix<f64>, lambda: f64, previous: Option<&Gmm>) -> Gmm {
    let (n, d) = (data.nrows(), data.ncols());
    let k = r.ncols();
    let mut gmm = Gmm {
        weights: Vec::with_capacity(k),
        means: Vec::with_capacity(k),
        covariances: Vec::with_capacity(k),
    };
    for c in 0..k {
        let nk: f64 = r.column(c).sum();
        if nk <= f64::MIN_POSITIVE * n as f64 {
            gmm.weights.push(0.0);
            match previous {
                Some(p) => {
                    gmm.means.push(p.means[c].clone());
                    gmm.covariances.push(p.covariances[c].clone());
                }
                None => {
                    gmm.means.push(DVector::zeros(d));
                    gmm.covariances.push(DMatrix::identity(d, d));
                }
            }
            continue;
        }
        let mut mu = DVector::zeros(d);
        for i in 0..n {
            for j in 0..d {
                mu[j] += r[(i, c)] * data[(i, j)];
            }
        }
        mu /= nk;
        let mut cov = DMatrix::zeros(d, d);
        for i in 0..n {
            let w = r[(i, c)];
            if w == 0.0 {
                continue;
            }
            for a in 0..d {
                let da = data[(i, a)] - mu[a];
                for b in a..d {
                    cov[(a, b)] += w * da * (data[(i, b)] - mu[b]);
                }
            }
        }
        for a in 0..d {
            for b in a..d {
                let v = cov[(a, b)] / nk;
                cov[(a, b)] = v;
                cov[(b, a)] = v;
            }
        }
        super::linalg::add_to_diagonal(&mut cov, lambda);
        gmm.weights.push(nk / n as f64);
        gmm.means.push(mu);
        gmm.covariances.push(cov);
    }
    gmm
}

/// Hard assignments as one-hot responsibilities.
pub(super) fn one_hot(labels: &[usize], k: usize) -> DMatrix<f64> {
    let mut r = DMatrix::zeros(labels.len(), k);
    for (i, &l) in labels.iter().enumerate() {
        r[(i, l)] = 1.0;
    }
    r
}

/// pbdlib's time-based initialisation: K equal slices of the first column's range
/// ([`phase_slices`]).
pub fn time_based(data: &DMatrix<f64>, k: usize) -> Vec<usize> {
    // Column-major storage: the first column is the first `nrows` values.
    phase_slices(&data.as_slice()[..data.nrows()], k)
}

/// The label of each time in `k` equal slices of the times' range,
/// `min(floor((t - lo) / (hi - lo) k), k - 1)` (the last slice closed): pbdlib's
/// `init_GMM_timeBased`.
pub fn phase_slices(times: &[f64], k: usize) -> Vec<usize> {
    let (lo, hi) = times
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(*t), b.max(*t))
        });
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    times
        .iter()
        .map(|v| (((v - lo) / span * k as f64) as usize).min(k - 1))
        .collect()
}

/// k-means++ seeding, then Lloyd iterations until the labels no longer change (at most 100).
fn kmeans_pp(data: &DMatrix<f64>, k: usize, seed: u64) -> Vec<usize> {
    let n = data.nrows();
    let mut rng = crate::rng::Rng::new(seed);
    let dist2 = |i: usize, c: &DVector<f64>| {
        (0..data.ncols())
            .map(|j| (data[(i, j)] - c[j]).powi(2))
            .sum::<f64>()
    };
    let row = |i: usize| data.row(i).transpose();
    let mut centres = vec![row((rng.next_u64() % n as u64) as usize)];
    let mut d2: Vec<f64> = (0..n).map(|i| dist2(i, &centres[0])).collect();
    while centres.len() < k {
        let total: f64 = d2.iter().sum();
        let pick = if total > 0.0 {
            let mut u = rng.uniform(0.0, total);
            let mut chosen = n - 1;
            for (i, v) in d2.iter().enumerate() {
                if u < *v {
                    chosen = i;
                    break;
                }
                u -= v;
            }
            chosen
        } else {
            (rng.next_u64() % n as u64) as usize
        };
        centres.push(row(pick));
        for (i, d) in d2.iter_mut().enumerate() {
            *d = d.min(dist2(i, &centres[centres.len() - 1]));
        }
    }
    let mut labels = vec![usize::MAX; n];
    for _ in 0..100 {
        let mut changed = false;
        for (i, l) in labels.iter_mut().enumerate() {
            let best = (0..k)
                .min_by(|a, b| dist2(i, &centres[*a]).total_cmp(&dist2(i, &centres[*b])))
                .unwrap_or(0);
            if *l != best {
                *l = best;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        for (c, centre) in centres.iter_mut().enumerate() {
            let members: Vec<usize> = (0..n).filter(|i| labels[*i] == c).collect();
            if members.is_empty() {
                continue;
            }
            *centre = members.iter().map(|&i| row(i)).sum::<DVector<f64>>() / members.len() as f64;
        }
    }
    labels
}

/// Fits a GMM to the rows of `data` (n x d) by EM.
pub fn fit_gmm(data: &DMatrix<f64>, settings: &GmmSettings) -> Result<GmmFit> {
    settings.validate()?;
    let (n, k) = (data.nrows(), settings.components);
    if n < k {
        return Err(Error::TooFewSamples {
            samples: n,
            components: k,
        });
    }
    if data.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "data" });
    }
    let labels = match settings.init {
        GmmInit::TimeBased => time_based(data, k),
        GmmInit::KMeansPlusPlus => kmeans_pp(data, k, settings.seed),
    };
    let mut gmm = m_step(data, &one_hot(&labels, k), settings.regularization, None);
    let (mut r, mut ll) = gmm.responsibilities(data)?;
    let mut history = vec![ll];
    let mut status = EmStatus::MaxIterations;
    let mut iterations = 0;
    for _ in 0..settings.max_iterations {
        iterations += 1;
        gmm = m_step(data, &r, settings.regularization, Some(&gmm));
        let (r2, ll2) = gmm.responsibilities(data)?;
        r = r2;
        history.push(ll2);
        let prev = ll;
        ll = ll2;
        if settings.settled(iterations, n, prev, ll) {
            status = EmStatus::Converged;
            break;
        }
    }
    Ok(GmmFit {
        gmm,
        log_likelihood: ll,
        iterations,
        status,
        history,
    })
}

/// Checks that there are `n` labels, each in `0..k`, and that every component has one.
pub(super) fn check_labels(labels: &[usize], n: usize, k: usize) -> Result<()> {
    if labels.len() != n {
        return Err(Error::Length {
            what: "labels",
            expected: n,
            got: labels.len(),
        });
    }
    if let Some(&bad) = labels.iter().find(|&&l| l >= k) {
        return Err(Error::BadLabel {
            label: bad,
            components: k,
        });
    }
    if let Some(empty) = (0..k).find(|c| !labels.contains(c)) {
        return Err(Error::EmptyComponent { component: empty });
    }
    Ok(())
}

/// Fits one component to each label's samples: the M-step of EM with hard responsibilities,
/// `pi_k = n_k / n`, `mu_k` the mean and `Sigma_k = 1/n_k sum (x - mu_k)(x - mu_k)^T + lambda I`
/// of the rows labelled `k`. No EM follows: the status is [`EmStatus::Labelled`], with no
/// iterations and the log-likelihood of the data under the result. Labels must be in
/// `0..components`, and every component needs at least one sample.
pub fn fit_gmm_to_labels(
    data: &DMatrix<f64>,
    labels: &[usize],
    settings: &GmmSettings,
) -> Result<GmmFit> {
    settings.validate()?;
    let k = settings.components;
    check_labels(labels, data.nrows(), k)?;
    if data.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "data" });
    }
    let gmm = m_step(data, &one_hot(labels, k), settings.regularization, None);
    let ll = gmm.log_likelihood(data)?;
    Ok(GmmFit {
        gmm,
        log_likelihood: ll,
        iterations: 0,
        status: EmStatus::Labelled,
        history: vec![ll],
    })
}

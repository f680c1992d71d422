//! Small dense helpers shared by the statistics, the Skill and the controllers: the regularised
//! covariance, the Cholesky factor with its log-determinant, and the inverse of a symmetric
//! positive definite matrix.

use nalgebra::{Cholesky, DMatrix, Dyn};

use crate::error::{Error, Result};

/// `Sigma + lambda I`: the regulariser, applied only where a density or a precision is computed
/// (covariances are reported without it).
pub fn regularised(covariance: &DMatrix<f64>, lambda: f64) -> DMatrix<f64> {
    let mut m = covariance.clone();
    add_to_diagonal(&mut m, lambda);
    m
}

/// `m <- m + lambda I`, in place.
pub fn add_to_diagonal(m: &mut DMatrix<f64>, lambda: f64) {
    for i in 0..m.nrows().min(m.ncols()) {
        m[(i, i)] += lambda;
    }
}

/// The Cholesky factorisation `m = L L^T` and `ln |m| = 2 sum_i ln L_ii`; an error when `m` is not
/// positive definite.
pub fn cholesky_log_det(m: &DMatrix<f64>) -> Result<(Cholesky<f64, Dyn>, f64)> {
    let chol = m.clone().cholesky().ok_or(Error::NotPositiveDefinite {
        dimension: m.nrows(),
    })?;
    let log_det = 2.0
        * chol
            .l_dirty()
            .diagonal()
            .iter()
            .map(|v| v.ln())
            .sum::<f64>();
    Ok((chol, log_det))
}

/// The inverse of a symmetric positive definite matrix, by Cholesky, symmetrised against
/// rounding.
pub fn invert_spd(m: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let inverse = cholesky_log_det(m)?.0.inverse();
    Ok((&inverse + inverse.transpose()) * 0.5)
}

//! Small dense kernels for the iLQR's blocks (`d x n` residual Jacobians, `n x n` Hessians with
//! `d <= 6`, `n` the arm's joints): plain loops over nalgebra's column-major storage into
//! preallocated outputs. At these sizes a general GEMM's packing and the temporaries of
//! operator expressions cost more than the arithmetic.
//!
//! **Cholesky factorisations, one per use.** geomimic factors symmetric positive definite
//! matrices three ways, each where it fits:
//! - nalgebra's `Cholesky`, for a matrix factored once: covariances and their
//!   log-determinants ([`crate::stats::linalg::cholesky_log_det`]), the LQR's `R + B^T P B`,
//!   and at fixed sizes (`Matrix6` in the impedance's damped least squares, the iLQR's
//!   `N x N` blocks when the joint count is a constant);
//! - faer's `llt`, for the batch iLQR's `(N-1) n` square normal matrix (A.7), where a blocked
//!   factorisation pays;
//! - [`cholesky_in_place`] here, for the recursive iLQR's `n x n` `Q_uu` with a run-time `n`:
//!   one per knot in every backward pass, into a buffer reused across knots, where nalgebra's
//!   `cholesky()` would take the matrix by value and allocate its factor each time. The pass is
//!   what `cargo bench --bench control -- ilqr_iteration_panda_100_knots` measures.

use nalgebra::DMatrix;

/// `out = a b` (`a` is `r x k`, `b` is `k x c`, `out` is `r x c`): each output column a sum of
/// `a`'s columns (contiguous in column-major storage).
pub(crate) fn mul_into(a: &DMatrix<f64>, b: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    let (r, k) = a.shape();
    debug_assert_eq!(b.nrows(), k);
    debug_assert_eq!(out.shape(), (r, b.ncols()));
    let a = a.as_slice();
    for (out_col, b_col) in out
        .as_mut_slice()
        .chunks_exact_mut(r)
        .zip(b.as_slice().chunks_exact(k))
    {
        out_col.fill(0.0);
        for (a_col, &bpj) in a.chunks_exact(r).zip(b_col) {
            for (o, &x) in out_col.iter_mut().zip(a_col) {
                *o += x * bpj;
            }
        }
    }
}

/// The lower Cholesky factor `L` of the symmetric positive definite `a` (its lower triangle is
/// read), in place; the strict upper triangle is left as it was. `false` if `a` is not positive
/// definite.
pub(crate) fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    let a = a.as_mut_slice();
    // Left-looking by columns: column j of L from the columns k < j (contiguous).
    for j in 0..n {
        for k in 0..j {
            let (left, right) = a.split_at_mut(j * n);
            let l_k = &left[k * n..(k + 1) * n];
            let ljk = l_k[j];
            for (x, &lik) in right[j..n].iter_mut().zip(&l_k[j..]) {
                *x -= lik * ljk;
            }
        }
        let col = &mut a[j * n..(j + 1) * n];
        let d = col[j];
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        col[j] = d;
        for x in &mut col[j + 1..] {
            *x /= d;
        }
    }
    true
}

/// Solves `L y = b` in place for each column of `b` (`n` rows), `L` from
/// [`cholesky_in_place`], by columns of `L` (contiguous in column-major storage).
pub(crate) fn forward_substitute_in_place(l: &DMatrix<f64>, b: &mut [f64]) {
    let n = l.nrows();
    let l = l.as_slice();
    for col in b.chunks_exact_mut(n) {
        for k in 0..n {
            let l_col = &l[k * n..(k + 1) * n];
            let x = col[k] / l_col[k];
            col[k] = x;
            for (c, &lik) in col[k + 1..].iter_mut().zip(&l_col[k + 1..]) {
                *c -= lik * x;
            }
        }
    }
}

/// Solves `L^T x = y` in place for each column of `y`, by dot products with the columns of `L`.
pub(crate) fn back_substitute_in_place(l: &DMatrix<f64>, b: &mut [f64]) {
    let n = l.nrows();
    let l = l.as_slice();
    for col in b.chunks_exact_mut(n) {
        for i in (0..n).rev() {
            let l_col = &l[i * n..(i + 1) * n];
            let dot: f64 = l_col[i + 1..]
                .iter()
                .zip(&col[i + 1..])
                .map(|(a, b)| a * b)
                .sum();
            col[i] = (col[i] - dot) / l_col[i];
        }
    }
}

/// `out = W^T W` for `W` (`r` rows, column-major), by dot products of its columns; `out` is
/// `c x c`, exactly symmetric.
pub(crate) fn gram_into(w: &[f64], r: usize, out: &mut DMatrix<f64>) {
    let c = w.len() / r;
    for b in 0..c {
        let cb = &w[b * r..(b + 1) * r];
        for a in 0..=b {
            let ca = &w[a * r..(a + 1) * r];
            let v: f64 = ca.iter().zip(cb).map(|(x, y)| x * y).sum();
            out[(a, b)] = v;
            out[(b, a)] = v;
        }
    }
}

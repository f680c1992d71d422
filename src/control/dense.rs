//! Small dense kernels for the iLQR's blocks (`d x n` residual Jacobians, `n x n` Hessians with
//! `d <= 6`, `n` the arm's joints): plain loops over nalgebra's column-major storage into
//! preallocated outputs. At these sizes a general GEMM's packing and the temporaries of
//! operator expressions cost more than the arithmetic.

use nalgebra::{DMatrix, DVector};

/// `out = a b` (`a` is `r x k`, `b` is `k x c`, `out` is `r x c`).
pub(crate) fn mul_into(a: &DMatrix<f64>, b: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    let (r, k) = a.shape();
    let c = b.ncols();
    debug_assert_eq!(b.nrows(), k);
    debug_assert_eq!(out.shape(), (r, c));
    out.fill(0.0);
    for j in 0..c {
        for p in 0..k {
            let bpj = b[(p, j)];
            for i in 0..r {
                out[(i, j)] += a[(i, p)] * bpj;
            }
        }
    }
}

/// The Gauss-Newton model of `|r + J dq|^2_Q + b(q)`: `h = 2 J^T Q J + diag(bh)` and
/// `g = 2 J^T Q r + bg` (`J` is `d x n`, `Q` is `d x d` symmetric, `r` has `d` values).
pub(crate) fn gauss_newton_into(
    j: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &[f64],
    bh: &DVector<f64>,
    bg: &DVector<f64>,
    h: &mut DMatrix<f64>,
    g: &mut DVector<f64>,
) {
    let (d, n) = j.shape();
    // QJ (d x n) and Qr (d <= 6).
    let mut qj = DMatrix::zeros(d, n);
    mul_into(q, j, &mut qj);
    let mut qr = [0.0; 6];
    for (i, v) in qr.iter_mut().enumerate().take(d) {
        *v = (0..d).map(|k| q[(i, k)] * r[k]).sum();
    }
    for b in 0..n {
        for a in 0..=b {
            let v = 2.0 * (0..d).map(|i| j[(i, a)] * qj[(i, b)]).sum::<f64>();
            h[(a, b)] = v;
            h[(b, a)] = v;
        }
        h[(b, b)] += bh[b];
        g[b] = 2.0 * (0..d).map(|i| j[(i, b)] * qr[i]).sum::<f64>() + bg[b];
    }
}

/// The lower Cholesky factor `L` of the symmetric positive definite `a` (its lower triangle is
/// read), in place; the strict upper triangle is left as it was. `false` if `a` is not positive
/// definite.
pub(crate) fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in j + 1..n {
            let mut v = a[(i, j)];
            for k in 0..j {
                v -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = v / d;
        }
    }
    true
}

/// Solves `L L^T x = b` in place for each column of `b` (`n` rows), `L` from
/// [`cholesky_in_place`].
pub(crate) fn cholesky_solve_in_place(l: &DMatrix<f64>, b: &mut [f64]) {
    let n = l.nrows();
    for col in b.chunks_mut(n) {
        for i in 0..n {
            let mut v = col[i];
            for k in 0..i {
                v -= l[(i, k)] * col[k];
            }
            col[i] = v / l[(i, i)];
        }
        for i in (0..n).rev() {
            let mut v = col[i];
            for k in i + 1..n {
                v -= l[(k, i)] * col[k];
            }
            col[i] = v / l[(i, i)];
        }
    }
}

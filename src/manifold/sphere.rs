use super::{Manifold, dot, norm, weight};

/// The unit sphere S^d = { x in R^(d+1) : |x| = 1 } with the round metric.
///
/// Maps (paper eqs. 5-6):
/// - `Exp_x(v) = x cos|v| + v/|v| sin|v|` (eq. 5);
/// - `Log_x(y) = acos(x.y) (y - (x.y) x) / |y - (x.y) x|` (eq. 6), computed with
///   `atan2(|y - (x.y) x|, x.y)` in place of `acos(x.y)`, which is the same angle but accurate
///   for nearby points. At the antipode `y = -x` every direction is minimising; geomimic picks
///   the first basis vector, so the result is deterministic and never NaN.
///
/// Tangent basis at x: for S^1, `(-x_2, x_1)` (anticlockwise, so the coordinate is the signed
/// angle); for d >= 2, the first d columns of the Householder reflection that maps x to
/// `-sign(x_(d+1)) e_(d+1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sphere {
    d: usize,
}

impl Sphere {
    /// S^d (embedded in R^(d+1)). `d` must be at least 1.
    pub fn new(d: usize) -> Self {
        Self::new_const(d)
    }

    /// `const` form of [`Sphere::new`].
    pub const fn new_const(d: usize) -> Self {
        Self {
            d: if d == 0 { 1 } else { d },
        }
    }

    /// Coordinate `j` of the Householder basis, applied to `v`: `b_j . v` with
    /// `b_j = e_j - w w_j / (1 + |x_n|)`, `w = x + sign(x_n) e_n`.
    fn householder_coords(x: &[f64], v: &[f64], out: &mut [f64]) {
        let n = x.len() - 1;
        let s = if x[n] >= 0.0 { 1.0 } else { -1.0 };
        let denom = 1.0 + x[n].abs();
        // w . v, with w = x except w_n = x_n + s.
        let wv = dot(x, v) + s * v[n];
        for (j, o) in out.iter_mut().enumerate() {
            *o = v[j] - x[j] * wv / denom;
        }
    }

    fn householder_vector(x: &[f64], c: &[f64], out: &mut [f64]) {
        let n = x.len() - 1;
        let s = if x[n] >= 0.0 { 1.0 } else { -1.0 };
        let denom = 1.0 + x[n].abs();
        // v = sum_j c_j b_j = c_pad - w (w . c_pad) / denom; w . c_pad = x[..n] . c.
        let wc = dot(&x[..n], c);
        for j in 0..n {
            out[j] = c[j] - x[j] * wc / denom;
        }
        out[n] = -(x[n] + s) * wc / denom;
    }
}

/// Eq. (6) on arrays of length `N`; `false` (nothing written) when `x` is at or next to the
/// antipode or equal to the base, which the general path handles.
#[inline]
fn log_fixed<const N: usize>(base: &[f64], x: &[f64], out: &mut [f64]) -> bool {
    let (Ok(b), Ok(y), Ok(o)) = (
        <&[f64; N]>::try_from(base),
        <&[f64; N]>::try_from(x),
        <&mut [f64; N]>::try_from(out),
    ) else {
        return false;
    };
    let mut c = 0.0;
    for i in 0..N {
        c += b[i] * y[i];
    }
    let mut w = [0.0; N];
    let mut s2 = 0.0;
    for i in 0..N {
        w[i] = y[i] - c * b[i];
        s2 += w[i] * w[i];
    }
    let s = s2.sqrt();
    if s <= f64::MIN_POSITIVE {
        return false;
    }
    let f = atan2_nonnegative(s, c) / s;
    for i in 0..N {
        o[i] = w[i] * f;
    }
    true
}

/// `Log_b(y_k)` (eq. 6) of a block of `B` points on `S^(N-1)` at one base `b`:
/// the arithmetic of the sphere's `Log` for one point, bit for bit, with the arc tangents of
/// the block in one pass
/// ([`atan2_over_y_block`]), so that their divisions overlap. Returns, per point, whether it
/// was done; a point at the base or its antipode (`|y - (b.y) b|` zero or subnormal) is left
/// to [`Manifold::log_into`](crate::manifold::Manifold::log_into), which treats those cases.
pub fn log_block<const N: usize, const B: usize>(
    base: &[f64; N],
    ys: &[[f64; N]; B],
    out: &mut [[f64; N]; B],
) -> [bool; B] {
    let mut c = [0.0; B];
    let mut s = [0.0; B];
    for k in 0..B {
        let mut ck = 0.0;
        for i in 0..N {
            ck += base[i] * ys[k][i];
        }
        let mut s2 = 0.0;
        for i in 0..N {
            let w = ys[k][i] - ck * base[i];
            out[k][i] = w;
            s2 += w * w;
        }
        c[k] = ck;
        s[k] = s2.sqrt();
    }
    let mut f = [0.0; B];
    atan2_over_y_block(&s, &c, 0.0, &mut f);
    let mut done = [false; B];
    for k in 0..B {
        done[k] = s[k] > f64::MIN_POSITIVE;
        for o in out[k].iter_mut() {
            *o *= f[k];
        }
    }
    done
}

/// Cephes' rational approximation of `atan` (numerator, highest power first).
pub(crate) const ATAN_P: [f64; 5] = [
    -8.750_608_600_031_904e-1,
    -1.615_753_718_733_365e1,
    -7.500_855_792_314_705e1,
    -1.228_866_684_490_136_2e2,
    -6.485_021_904_942_025e1,
];
/// Its denominator (after a leading 1, highest power first).
pub(crate) const ATAN_Q: [f64; 5] = [
    2.485_846_490_142_306_3e1,
    1.650_270_098_316_988_6e2,
    4.328_810_604_912_903e2,
    4.853_903_996_359_137e2,
    1.945_506_571_482_614e2,
];
/// `pi/4` minus its `f64` rounding, to add back.
pub(crate) const PI_4_LOW: f64 = 3.061_616_997_868_383e-17;

/// The argument reduction of [`atan2_nonnegative`]: with `(num, den)` the smaller and the
/// larger of `y` and `|x|` (`swap` where `y` is the larger), `z = num/den`, or above 0.66
/// (`big`) `z = (num - den)/(num + den)`; `(z, swap, big)`.
#[inline(always)]
fn atan_reduce(y: f64, x: f64) -> (f64, bool, bool) {
    let ax = x.abs();
    let swap = y > ax;
    let (num, den) = if swap { (ax, y) } else { (y, ax) };
    let big = num > 0.66 * den;
    let (zn, zd) = if big {
        (num - den, num + den)
    } else {
        (num, den)
    };
    (if zd > 0.0 { zn / zd } else { 0.0 }, swap, big)
}

/// Cephes' `atan(z) = z + z^3 P(z^2)/Q(z^2)` on the reduced range `|z| <= 0.66`.
#[inline(always)]
fn atan_poly(z: f64) -> f64 {
    let z2 = z * z;
    let p = (((ATAN_P[0] * z2 + ATAN_P[1]) * z2 + ATAN_P[2]) * z2 + ATAN_P[3]) * z2 + ATAN_P[4];
    let q =
        ((((z2 + ATAN_Q[0]) * z2 + ATAN_Q[1]) * z2 + ATAN_Q[2]) * z2 + ATAN_Q[3]) * z2 + ATAN_Q[4];
    z + z * (z2 * p / q)
}

/// Undoes [`atan_reduce`]: `pi/4 + r` where `big`, then `pi/2 - a` where `swap` and `pi - a`
/// where `x < 0` (`negative`), each with the low part of `pi/4` added back.
#[inline(always)]
fn atan_unreduce(r: f64, swap: bool, big: bool, negative: bool) -> f64 {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let a = if big { FRAC_PI_4 + (r + PI_4_LOW) } else { r };
    let a = if swap {
        FRAC_PI_2 - a + 2.0 * PI_4_LOW
    } else {
        a
    };
    if negative { PI - a + 4.0 * PI_4_LOW } else { a }
}

/// `atan2(y, x)` for `y >= 0` (an angle in `[0, pi]`), without branches, so that a loop of
/// them vectorises: with `t = min(y, |x|) / max(y, |x|)` in `[0, 1]`, Cephes' `atan(t)`
/// (`t` itself, or `pi/4 + atan((t - 1)/(t + 1))` above 0.66, then
/// `z + z^3 P(z^2)/Q(z^2)`), then `pi/2 - a` where `y > |x|` and `pi - a` where `x < 0`.
/// Within 2 ulp of the correctly rounded value (tested against the standard library's).
#[inline(always)]
pub fn atan2_nonnegative(y: f64, x: f64) -> f64 {
    let (z, swap, big) = atan_reduce(y, x);
    atan_unreduce(atan_poly(z), swap, big, x < 0.0)
}

/// `atan2(y_k, x_k) / y_k` for a block of `y_k >= 0` (and `one` where `y_k` is 0 or
/// subnormal): [`atan2_nonnegative`]'s arithmetic, bit for bit, split into passes with one
/// division each, so that the divisions of many points are in flight at once instead of
/// three dependent ones per point.
#[inline(always)]
pub fn atan2_over_y_block<const B: usize>(
    y: &[f64; B],
    x: &[f64; B],
    one: f64,
    out: &mut [f64; B],
) {
    let mut z = [0.0; B];
    for k in 0..B {
        z[k] = atan_reduce(y[k], x[k]).0;
    }
    let mut r = [0.0; B];
    for k in 0..B {
        r[k] = atan_poly(z[k]);
    }
    for k in 0..B {
        let (_, swap, big) = atan_reduce(y[k], x[k]);
        let t = atan_unreduce(r[k], swap, big, x[k] < 0.0);
        out[k] = if y[k] > f64::MIN_POSITIVE {
            t / y[k]
        } else {
            one
        };
    }
}

/// `atan2(y, x)` for any `y`: [`atan2_nonnegative`] of `|y|` with the sign of `y`.
#[inline(always)]
pub fn atan2_branchless(y: f64, x: f64) -> f64 {
    atan2_nonnegative(y.abs(), x).copysign(y)
}

/// `sin(t) / t`, accurate near 0.
/// The Jacobian of the sphere's `Log_b(y) = (theta / s) w` (`c = b . y`, `w = y - c b`,
/// `s = |w|`, `theta = atan2(s, c)`) with respect to `y` in the ambient space, `n x n`
/// row-major into `out` (`n = b.len()`):
///
/// `J = f P + w ((1/s) grad theta - (theta/s^2) grad s)^T`, with `P = I - b b^T`, `f = theta / s`,
/// `grad s = w / s` and `grad theta = (c grad s - s b) / (s^2 + c^2)`;
///
/// at `s = 0` (y = b) the limit `P / c`.
pub(super) fn sphere_log_jacobian(b: &[f64], y: &[f64], out: &mut [f64]) {
    let n = b.len();
    let c = dot(b, y);
    let mut w = [0.0; 8];
    let mut big = Vec::new();
    let w: &mut [f64] = if n <= 8 {
        &mut w[..n]
    } else {
        big.resize(n, 0.0);
        &mut big
    };
    for i in 0..n {
        w[i] = y[i] - c * b[i];
    }
    let s = norm(w);
    let projector = |i: usize, j: usize| if i == j { 1.0 } else { 0.0 } - b[i] * b[j];
    if s < 1e-12 {
        for i in 0..n {
            for j in 0..n {
                out[i * n + j] = projector(i, j) / c;
            }
        }
        return;
    }
    let theta = atan2_nonnegative(s, c);
    let f = theta / s;
    let r2 = s * s + c * c;
    for i in 0..n {
        for j in 0..n {
            let grad_s = w[j] / s;
            let grad_theta = (c * grad_s - s * b[j]) / r2;
            out[i * n + j] =
                f * projector(i, j) + w[i] * (grad_theta / s - theta / (s * s) * grad_s);
        }
    }
}

fn sinc(t: f64) -> f64 {
    if t.abs() < 1e-4 {
        1.0 - t * t / 6.0
    } else {
        t.sin() / t
    }
}

impl Manifold for Sphere {
    fn ambient_dim(&self) -> usize {
        self.d + 1
    }

    fn dim(&self) -> usize {
        self.d
    }

    /// `Exp_x(v) = x cos|v| + v sin|v| / |v|` (eq. 5), renormalised against rounding.
    fn exp_into(&self, base: &[f64], v: &[f64], out: &mut [f64]) {
        let t = norm(v);
        let (c, s) = (t.cos(), sinc(t));
        for ((o, x), v) in out.iter_mut().zip(base).zip(v) {
            *o = x * c + v * s;
        }
        let n = norm(out);
        for o in out.iter_mut() {
            *o /= n;
        }
    }

    /// `Log_x(y) = theta (y - (x.y) x) / |y - (x.y) x|`, `theta = atan2(|y - (x.y) x|, x.y)`
    /// (eq. 6).
    fn log_into(&self, base: &[f64], x: &[f64], out: &mut [f64]) {
        // Fixed-size fast paths for the spheres geomimic uses most (S^1, S^2, S^3).
        let done = match self.d {
            1 => log_fixed::<2>(base, x, out),
            2 => log_fixed::<3>(base, x, out),
            3 => log_fixed::<4>(base, x, out),
            _ => false,
        };
        if done {
            return;
        }
        let c = dot(base, x);
        for ((o, b), y) in out.iter_mut().zip(base).zip(x) {
            *o = y - c * b;
        }
        let s = norm(out);
        if s <= f64::MIN_POSITIVE {
            if c >= 0.0 {
                out.fill(0.0);
            } else {
                // Antipode: pi along the first basis vector.
                let mut e = vec![0.0; self.d];
                e[0] = std::f64::consts::PI;
                self.vector_from_coords_into(base, &e, out);
            }
            return;
        }
        let theta = atan2_nonnegative(s, c);
        let f = theta / s;
        for o in out.iter_mut() {
            *o *= f;
        }
    }

    /// Transport along the geodesic `x cos t + u sin t`, `u = Log_x(y)/theta`:
    /// `P(v) = v + (cos(theta) - 1)(u.v) u - sin(theta) (u.v) x`.
    fn transport_into(&self, from: &[f64], to: &[f64], v: &[f64], out: &mut [f64]) {
        let mut u = vec![0.0; self.d + 1];
        self.log_into(from, to, &mut u);
        let theta = norm(&u);
        out.copy_from_slice(v);
        if theta <= f64::MIN_POSITIVE {
            return;
        }
        for e in u.iter_mut() {
            *e /= theta;
        }
        let uv = dot(&u, v);
        let (a, b) = ((theta.cos() - 1.0) * uv, theta.sin() * uv);
        for ((o, u), x) in out.iter_mut().zip(&u).zip(from) {
            *o += a * u - b * x;
        }
    }

    /// `atan2(|y - (x.y) x|, x.y)`, the angle between x and y.
    fn dist(&self, a: &[f64], b: &[f64]) -> f64 {
        let c = dot(a, b);
        let s = a
            .iter()
            .zip(b)
            .map(|(x, y)| (y - c * x) * (y - c * x))
            .sum::<f64>()
            .sqrt();
        atan2_nonnegative(s, c)
    }

    /// The coordinates of each column of `sphere_log_jacobian` (the Jacobian of `Log`).
    fn log_coords_jacobian_into(&self, base: &[f64], x: &[f64], out: &mut [f64]) {
        let n = self.d + 1;
        // On the stack for the spheres geomimic uses (n <= 8), else on the heap.
        let (mut stack, mut heap) = ([0.0; 64 + 16], Vec::new());
        let buf: &mut [f64] = if n <= 8 {
            &mut stack[..n * n + 2 * n]
        } else {
            heap.resize(n * n + 2 * n, 0.0);
            &mut heap
        };
        let (jac, rest) = buf.split_at_mut(n * n);
        let (col, coords) = rest.split_at_mut(n);
        sphere_log_jacobian(base, x, jac);
        for j in 0..n {
            for i in 0..n {
                col[i] = jac[i * n + j];
            }
            self.to_coords_into(base, col, &mut coords[..self.d]);
            for r in 0..self.d {
                out[r * n + j] = coords[r];
            }
        }
    }

    #[inline]
    fn to_coords_into(&self, base: &[f64], v: &[f64], out: &mut [f64]) {
        if self.d == 1 {
            out[0] = -base[1] * v[0] + base[0] * v[1];
        } else {
            Self::householder_coords(base, v, out);
        }
    }

    fn vector_from_coords_into(&self, base: &[f64], c: &[f64], out: &mut [f64]) {
        if self.d == 1 {
            out[0] = -base[1] * c[0];
            out[1] = base[0] * c[0];
        } else {
            Self::householder_vector(base, c, out);
        }
    }

    /// `x / |x|`; `false` for a zero or non-finite vector.
    fn project_into(&self, x: &[f64], out: &mut [f64]) -> bool {
        let n = norm(x);
        if !(n.is_finite() && n > 1e-300) {
            return false;
        }
        for (o, x) in out.iter_mut().zip(x) {
            *o = x / n;
        }
        true
    }

    /// `sum_n w_n x_n / |sum_n w_n x_n|`, or the first point where the sum vanishes.
    fn extrinsic_mean_into(
        &self,
        data: &[f64],
        stride: usize,
        offset: usize,
        weights: Option<&[f64]>,
        out: &mut [f64],
    ) {
        // The same code with the length a constant for the spheres geomimic uses most.
        match self.d {
            1 => extrinsic_sphere_mean(data, stride, offset, 2, weights, false, out),
            2 => extrinsic_sphere_mean(data, stride, offset, 3, weights, false, out),
            d => extrinsic_sphere_mean(data, stride, offset, d + 1, weights, false, out),
        }
    }
}

/// Normalised weighted mean of unit vectors of length `n` at column `offset` of each row; with
/// `align`, each row is first flipped into the first row's hemisphere (quaternions). Inlined,
/// so that where `n` is a constant the row loops are unrolled.
#[inline(always)]
pub(super) fn extrinsic_sphere_mean(
    data: &[f64],
    stride: usize,
    offset: usize,
    n: usize,
    weights: Option<&[f64]>,
    align: bool,
    out: &mut [f64],
) {
    let out = &mut out[..n];
    out.fill(0.0);
    let mut rows = data.chunks_exact(stride);
    let first = match rows.next() {
        Some(r) => &r[offset..offset + n],
        None => return,
    };
    let mut total = 0.0;
    for (i, row) in data.chunks_exact(stride).enumerate() {
        let x = &row[offset..offset + n];
        let mut w = weight(weights, i);
        if w == 0.0 {
            // Adds nothing (0 x is a zero, and x + 0 = x): the sums are the same bit for bit.
            continue;
        }
        total += w.abs();
        if align && dot(first, x) < 0.0 {
            w = -w;
        }
        for (o, x) in out.iter_mut().zip(x) {
            *o += w * x;
        }
    }
    let m = norm(out);
    if m > 1e-12 * total && m.is_finite() {
        for o in out.iter_mut() {
            *o /= m;
        }
    } else {
        out.copy_from_slice(first);
    }
}

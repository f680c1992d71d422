use super::sphere::{extrinsic_sphere_mean, sphere_log_jacobian};
use super::{Manifold, Sphere, dot};

/// Unit quaternions `(w, x, y, z)` on S^3 with q and -q identified: the rotations.
///
/// Every map first brings the argument into the base point's hemisphere (`mu . q >= 0`) and then
/// uses the sphere maps of eqs. (5) and (6). The tangent basis at `mu` is
/// `{mu * i, mu * j, mu * k}` (quaternion products), so the coordinates of `Log_mu(q)` are the
/// vector part of `log(mu^-1 q)`: half the rotation vector of `mu^-1 q` (pbdlib's
/// convention). The distance is `acos(|mu . q|)`, half the rotation angle between the two.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UnitQuaternions;

const S3: Sphere = Sphere::new_const(3);

/// `q` or `-q`, whichever lies in the hemisphere of `base`.
#[inline]
pub(super) fn aligned(base: &[f64], q: &[f64]) -> [f64; 4] {
    let s = if dot(base, q) < 0.0 { -1.0 } else { 1.0 };
    [s * q[0], s * q[1], s * q[2], s * q[3]]
}

/// The basis vectors `mu * i`, `mu * j`, `mu * k` of the tangent space at `mu`.
pub(super) fn basis(mu: &[f64]) -> [[f64; 4]; 3] {
    let (a0, a1, a2, a3) = (mu[0], mu[1], mu[2], mu[3]);
    [[-a1, a0, a3, -a2], [-a2, -a3, a0, a1], [-a3, a2, -a1, a0]]
}

impl Manifold for UnitQuaternions {
    fn ambient_dim(&self) -> usize {
        4
    }

    fn dim(&self) -> usize {
        3
    }

    /// `Exp_mu(v)` of eq. (5) on S^3.
    fn exp_into(&self, base: &[f64], v: &[f64], out: &mut [f64]) {
        S3.exp_into(base, v, out);
    }

    /// `Log_mu(q)` of eq. (6) on S^3, q first brought into mu's hemisphere.
    fn log_into(&self, base: &[f64], x: &[f64], out: &mut [f64]) {
        S3.log_into(base, &aligned(base, x), out);
    }

    /// Sphere transport to the representative `s to` (`s = ±1`) of `to` in `from`'s hemisphere,
    /// multiplied by `s`: the antipodal map's differential is `-I`, so a tangent vector `v` at
    /// `-q` stands for `-v` at `q`.
    fn transport_into(&self, from: &[f64], to: &[f64], v: &[f64], out: &mut [f64]) {
        let target = aligned(from, to);
        S3.transport_into(from, &target, v, out);
        if dot(&target, to) < 0.0 {
            for o in out.iter_mut() {
                *o = -*o;
            }
        }
    }

    /// `atan2(|q - (mu.q) mu|, |mu.q|)`, i.e. `acos(|mu . q|)`.
    fn dist(&self, a: &[f64], b: &[f64]) -> f64 {
        S3.dist(a, &aligned(a, b))
    }

    /// The sphere's Jacobian at the aligned `x`, times the sign of the alignment.
    fn log_coords_jacobian_into(&self, base: &[f64], x: &[f64], out: &mut [f64]) {
        let y = aligned(base, x);
        let s = if dot(base, x) < 0.0 { -1.0 } else { 1.0 };
        let mut log_jac = [0.0; 16];
        sphere_log_jacobian(base, &y, &mut log_jac);
        // Rows: the basis vectors b_r; out = B^T J_log, times s.
        for (r, b) in basis(base).iter().enumerate() {
            for c in 0..4 {
                out[r * 4 + c] = s * (0..4).map(|k| b[k] * log_jac[k * 4 + c]).sum::<f64>();
            }
        }
    }

    #[inline]
    fn to_coords_into(&self, base: &[f64], v: &[f64], out: &mut [f64]) {
        for (o, b) in out.iter_mut().zip(basis(base)) {
            *o = dot(&b, v);
        }
    }

    fn vector_from_coords_into(&self, base: &[f64], c: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for (b, c) in basis(base).iter().zip(c) {
            for (o, b) in out.iter_mut().zip(b) {
                *o += c * b;
            }
        }
    }

    fn project_into(&self, x: &[f64], out: &mut [f64]) -> bool {
        S3.project_into(x, out)
    }

    /// The normalised mean of the quaternions, each first aligned to the first one's
    /// hemisphere.
    fn extrinsic_mean_into(
        &self,
        data: &[f64],
        stride: usize,
        offset: usize,
        weights: Option<&[f64]>,
        out: &mut [f64],
    ) {
        extrinsic_sphere_mean(data, stride, offset, 4, weights, true, out);
    }
}

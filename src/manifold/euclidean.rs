use super::{Manifold, weight};

/// The Euclidean space R^d, with `Log_x(y) = y - x` (eq. 7) and `Exp_x(v) = x + v`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Euclidean {
    d: usize,
}

impl Euclidean {
    /// R^d.
    pub fn new(d: usize) -> Self {
        Self { d }
    }
}

impl Manifold for Euclidean {
    fn ambient_dim(&self) -> usize {
        self.d
    }

    fn dim(&self) -> usize {
        self.d
    }

    /// `Exp_x(v) = x + v`.
    fn exp_into(&self, base: &[f64], v: &[f64], out: &mut [f64]) {
        for ((o, b), v) in out.iter_mut().zip(base).zip(v) {
            *o = b + v;
        }
    }

    /// `Log_x(y) = y - x` (eq. 7).
    fn log_into(&self, base: &[f64], x: &[f64], out: &mut [f64]) {
        for ((o, b), x) in out.iter_mut().zip(base).zip(x) {
            *o = x - b;
        }
    }

    /// The identity: R^d is flat.
    fn transport_into(&self, _from: &[f64], _to: &[f64], v: &[f64], out: &mut [f64]) {
        out.copy_from_slice(v);
    }

    /// `|a - b|`.
    fn dist(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    }

    /// The standard basis: coordinates are the vector itself.
    #[inline]
    fn to_coords_into(&self, _base: &[f64], v: &[f64], out: &mut [f64]) {
        out.copy_from_slice(v);
    }

    /// `d (x - base) / dx = I`.
    fn log_coords_jacobian_into(&self, _base: &[f64], _x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for i in 0..self.d {
            out[i * self.d + i] = 1.0;
        }
    }

    fn vector_from_coords_into(&self, _base: &[f64], c: &[f64], out: &mut [f64]) {
        out.copy_from_slice(c);
    }

    fn project_into(&self, x: &[f64], out: &mut [f64]) -> bool {
        out.copy_from_slice(x);
        x.iter().all(|v| v.is_finite())
    }

    /// The weighted arithmetic mean `sum_n w_n x_n / sum_n w_n`.
    fn extrinsic_mean_into(
        &self,
        data: &[f64],
        stride: usize,
        offset: usize,
        weights: Option<&[f64]>,
        out: &mut [f64],
    ) {
        // The same code with the dimension a constant for the spaces geomimic uses most.
        match self.d {
            1 => arithmetic_mean(data, stride, offset, 1, weights, out),
            2 => arithmetic_mean(data, stride, offset, 2, weights, out),
            3 => arithmetic_mean(data, stride, offset, 3, weights, out),
            d => arithmetic_mean(data, stride, offset, d, weights, out),
        }
    }
}

/// `sum_n w_n x_n / sum_n w_n` of the rows' coordinates `offset..offset + d`, inlined where
/// `d` is a constant.
#[inline(always)]
fn arithmetic_mean(
    data: &[f64],
    stride: usize,
    offset: usize,
    d: usize,
    weights: Option<&[f64]>,
    out: &mut [f64],
) {
    let out = &mut out[..d];
    out.fill(0.0);
    let mut total = 0.0;
    for (i, row) in data.chunks_exact(stride).enumerate() {
        let w = weight(weights, i);
        if w == 0.0 {
            // Adds nothing: the sums are the same bit for bit.
            continue;
        }
        total += w;
        for (o, x) in out.iter_mut().zip(&row[offset..offset + d]) {
            *o += w * x;
        }
    }
    for o in out.iter_mut() {
        *o /= total;
    }
}

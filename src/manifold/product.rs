use super::{KnownManifold, Manifold};

/// The Cartesian product M_1 x ... x M_k. Points, tangent vectors and coordinates stack the
/// factors' in order, and every map acts factor by factor (eq. 17):
/// `Log_mu(x) = [Log_mu1(x_1); ...; Log_muk(x_k)]`. The distance is
/// `sqrt(sum_i dist_i^2)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Product {
    factors: Vec<KnownManifold>,
    /// Start of each factor in the ambient coordinates (with the total at the end).
    ambient: Vec<usize>,
    /// Start of each factor in the tangent coordinates (with the total at the end).
    tangent: Vec<usize>,
}

impl Product {
    /// The product of `factors`, in order.
    pub fn new(factors: Vec<KnownManifold>) -> Self {
        let mut ambient = vec![0];
        let mut tangent = vec![0];
        for f in &factors {
            ambient.push(ambient[ambient.len() - 1] + f.ambient_dim());
            tangent.push(tangent[tangent.len() - 1] + f.dim());
        }
        Self {
            factors,
            ambient,
            tangent,
        }
    }

    /// The factors, in order.
    pub fn factors(&self) -> &[KnownManifold] {
        &self.factors
    }

    /// The range of factor `i`'s coordinates in a point (or an ambient tangent vector).
    pub fn ambient_range(&self, i: usize) -> std::ops::Range<usize> {
        self.ambient[i]..self.ambient[i + 1]
    }

    /// The range of factor `i`'s coordinates in a tangent coordinate vector.
    pub fn tangent_range(&self, i: usize) -> std::ops::Range<usize> {
        self.tangent[i]..self.tangent[i + 1]
    }
}

impl Manifold for Product {
    fn ambient_dim(&self) -> usize {
        self.ambient[self.factors.len()]
    }

    fn dim(&self) -> usize {
        self.tangent[self.factors.len()]
    }

    fn exp_into(&self, base: &[f64], v: &[f64], out: &mut [f64]) {
        for (i, f) in self.factors.iter().enumerate() {
            let r = self.ambient_range(i);
            f.exp_into(&base[r.clone()], &v[r.clone()], &mut out[r]);
        }
    }

    fn log_into(&self, base: &[f64], x: &[f64], out: &mut [f64]) {
        for (i, f) in self.factors.iter().enumerate() {
            let r = self.ambient_range(i);
            f.log_into(&base[r.clone()], &x[r.clone()], &mut out[r]);
        }
    }

    fn transport_into(&self, from: &[f64], to: &[f64], v: &[f64], out: &mut [f64]) {
        for (i, f) in self.factors.iter().enumerate() {
            let r = self.ambient_range(i);
            f.transport_into(&from[r.clone()], &to[r.clone()], &v[r.clone()], &mut out[r]);
        }
    }

    fn dist(&self, a: &[f64], b: &[f64]) -> f64 {
        self.factors
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let r = self.ambient_range(i);
                f.dist(&a[r.clone()], &b[r]).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    }

    fn to_coords_into(&self, base: &[f64], v: &[f64], out: &mut [f64]) {
        for (i, f) in self.factors.iter().enumerate() {
            let r = self.ambient_range(i);
            f.to_coords_into(&base[r.clone()], &v[r], &mut out[self.tangent_range(i)]);
        }
    }

    fn vector_from_coords_into(&self, base: &[f64], c: &[f64], out: &mut [f64]) {
        for (i, f) in self.factors.iter().enumerate() {
            let r = self.ambient_range(i);
            f.vector_from_coords_into(&base[r.clone()], &c[self.tangent_range(i)], &mut out[r]);
        }
    }

    /// Block diagonal: factor `i`'s Jacobian in its tangent rows and ambient columns.
    fn log_coords_jacobian_into(&self, base: &[f64], x: &[f64], out: &mut [f64]) {
        let cols = self.ambient_dim();
        out.fill(0.0);
        let mut block = [0.0; 64];
        for (i, f) in self.factors.iter().enumerate() {
            let (ra, rt) = (self.ambient_range(i), self.tangent_range(i));
            let (na, nt) = (ra.len(), rt.len());
            let mut big = Vec::new();
            let block: &mut [f64] = if na * nt <= 64 {
                &mut block[..na * nt]
            } else {
                big.resize(na * nt, 0.0);
                &mut big
            };
            f.log_coords_jacobian_into(&base[ra.clone()], &x[ra.clone()], block);
            for r in 0..nt {
                for c in 0..na {
                    out[(rt.start + r) * cols + ra.start + c] = block[r * na + c];
                }
            }
        }
    }

    fn project_into(&self, x: &[f64], out: &mut [f64]) -> bool {
        let mut ok = true;
        for (i, f) in self.factors.iter().enumerate() {
            let r = self.ambient_range(i);
            ok &= f.project_into(&x[r.clone()], &mut out[r]);
        }
        ok
    }

    fn extrinsic_mean_into(
        &self,
        data: &[f64],
        stride: usize,
        offset: usize,
        weights: Option<&[f64]>,
        out: &mut [f64],
    ) {
        for (i, f) in self.factors.iter().enumerate() {
            let r = self.ambient_range(i);
            f.extrinsic_mean_into(data, stride, offset + r.start, weights, &mut out[r]);
        }
    }
}

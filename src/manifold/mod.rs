//! Riemannian manifolds used by geomimic (paper Sec. 3.2, eqs. 5-7 and 17).
//!
//! The [`Manifold`] trait follows pymanopt: the base point comes first, `exp(base, v)`,
//! `log(base, x)`, `transport(from, to, v)`, `dist(a, b)`. Points are stored in their ambient
//! (embedding) coordinates as `&[f64]`: a unit vector in R^(d+1) for S^d, `(w, x, y, z)` for a
//! unit quaternion, the concatenation of the factors for a product. Tangent vectors are ambient
//! vectors too (orthogonal to the base point on a sphere); [`Manifold::to_coords`] expresses one
//! in an orthonormal basis of the tangent space, which is how covariances are reported (so a
//! covariance on S^1 x R^2 is 3x3).
//!
//! The known manifolds are gathered in [`KnownManifold`] for static dispatch. The `*_into`
//! methods write into a caller-provided buffer and do not allocate; the methods without suffix
//! allocate and are for convenience.
//!
//! All methods expect slices of the right lengths ([`Manifold::ambient_dim`] for points and
//! ambient tangent vectors, [`Manifold::dim`] for coordinates) and panic otherwise: lengths are
//! checked where user data enters (for example in [`Points::push`]).

mod euclidean;
mod product;
mod quaternion;
mod sphere;

pub use euclidean::Euclidean;
pub use product::Product;
pub use quaternion::UnitQuaternions;
pub use sphere::{Sphere, atan2_branchless, atan2_nonnegative, atan2_over_y_block, log_block};

use crate::error::{Error, Result};

/// A Riemannian manifold embedded in R^n with the induced metric.
pub trait Manifold {
    /// Length of a point's (and an ambient tangent vector's) coordinates in the embedding.
    fn ambient_dim(&self) -> usize;

    /// Dimension of the manifold, i.e. of its tangent spaces.
    fn dim(&self) -> usize;

    /// Exponential map: the point reached at time 1 along the geodesic leaving `base` with
    /// velocity `v` (an ambient tangent vector at `base`).
    fn exp_into(&self, base: &[f64], v: &[f64], out: &mut [f64]);

    /// Logarithmic map, the inverse of [`Manifold::exp_into`]: the ambient tangent vector at
    /// `base` whose geodesic reaches `x` at time 1, of norm `dist(base, x)`.
    fn log_into(&self, base: &[f64], x: &[f64], out: &mut [f64]);

    /// Parallel transport of the tangent vector `v` at `from` along the minimising geodesic to
    /// `to`. It preserves inner products.
    fn transport_into(&self, from: &[f64], to: &[f64], v: &[f64], out: &mut [f64]);

    /// Geodesic distance.
    fn dist(&self, a: &[f64], b: &[f64]) -> f64;

    /// Coordinates (length [`Manifold::dim`]) of the ambient tangent vector `v` at `base` in this
    /// manifold's orthonormal basis of the tangent space at `base`.
    fn to_coords_into(&self, base: &[f64], v: &[f64], out: &mut [f64]);

    /// The Jacobian of `y -> to_coords(base, log(base, y))` at `y = x` with respect to `y`'s
    /// ambient coordinates: [`Manifold::dim`] rows by [`Manifold::ambient_dim`] columns,
    /// row-major into `out`. Chained with the derivative of a map into the manifold it gives the
    /// derivative of a residual in tangent coordinates (the iLQR's `D_t`) without finite
    /// differences of `Log`.
    fn log_coords_jacobian_into(&self, base: &[f64], x: &[f64], out: &mut [f64]);

    /// The ambient tangent vector at `base` with coordinates `c` (inverse of
    /// [`Manifold::to_coords_into`]).
    fn vector_from_coords_into(&self, base: &[f64], c: &[f64], out: &mut [f64]);

    /// The point of the manifold nearest to the ambient vector `x` (normalisation for spheres).
    /// Returns `false` if there is none (a zero vector for a sphere); `out` is then unspecified.
    fn project_into(&self, x: &[f64], out: &mut [f64]) -> bool;

    /// The weighted extrinsic mean of points stored as rows of `data` with row length `stride`,
    /// this manifold's coordinates starting at column `offset`: the arithmetic mean for
    /// Euclidean spaces, the normalised arithmetic mean for spheres (quaternions first aligned to
    /// the first point's hemisphere). It initialises the Fréchet mean (eq. 10). Where the
    /// normalised mean is undefined (points cancelling out) the first point is used.
    /// `weights` is `None` for equal weights; the caller guarantees at least one row and a
    /// positive weight sum.
    fn extrinsic_mean_into(
        &self,
        data: &[f64],
        stride: usize,
        offset: usize,
        weights: Option<&[f64]>,
        out: &mut [f64],
    );

    /// Riemannian inner product of two tangent vectors at a point: the Euclidean inner product
    /// of their ambient representations (every manifold here is isometrically embedded).
    fn inner(&self, _base: &[f64], u: &[f64], v: &[f64]) -> f64 {
        dot(u, v)
    }

    /// Allocating form of [`Manifold::exp_into`].
    fn exp(&self, base: &[f64], v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.ambient_dim()];
        self.exp_into(base, v, &mut out);
        out
    }

    /// Allocating form of [`Manifold::log_into`].
    fn log(&self, base: &[f64], x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.ambient_dim()];
        self.log_into(base, x, &mut out);
        out
    }

    /// Allocating form of [`Manifold::transport_into`].
    fn transport(&self, from: &[f64], to: &[f64], v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.ambient_dim()];
        self.transport_into(from, to, v, &mut out);
        out
    }

    /// Allocating form of [`Manifold::to_coords_into`].
    fn to_coords(&self, base: &[f64], v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.dim()];
        self.to_coords_into(base, v, &mut out);
        out
    }

    /// Allocating form of [`Manifold::vector_from_coords_into`].
    fn vector_from_coords(&self, base: &[f64], c: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.ambient_dim()];
        self.vector_from_coords_into(base, c, &mut out);
        out
    }

    /// `Log_base(x)` in tangent coordinates: `to_coords(base, log(base, x))`.
    fn log_coords(&self, base: &[f64], x: &[f64]) -> Vec<f64> {
        self.to_coords(base, &self.log(base, x))
    }

    /// `Exp_base(v)` of the tangent vector with coordinates `c`.
    fn exp_coords(&self, base: &[f64], c: &[f64]) -> Vec<f64> {
        self.exp(base, &self.vector_from_coords(base, c))
    }
}

/// The manifolds geomimic knows, for static dispatch.
#[derive(Debug, Clone, PartialEq)]
pub enum KnownManifold {
    /// R^d.
    Euclidean(Euclidean),
    /// S^d as unit vectors in R^(d+1).
    Sphere(Sphere),
    /// Unit quaternions with q and -q identified (rotations).
    Quaternion(UnitQuaternions),
    /// A Cartesian product (eq. 17).
    Product(Product),
}

impl KnownManifold {
    /// R^d.
    pub fn euclidean(d: usize) -> Self {
        Self::Euclidean(Euclidean::new(d))
    }

    /// S^d.
    pub fn sphere(d: usize) -> Self {
        Self::Sphere(Sphere::new(d))
    }

    /// Unit quaternions (rotations).
    pub fn quaternion() -> Self {
        Self::Quaternion(UnitQuaternions)
    }

    /// The product of `factors`, in order.
    pub fn product(factors: Vec<KnownManifold>) -> Self {
        Self::Product(Product::new(factors))
    }

    /// A short name: `R^3`, `S^2`, `S^3/±1`, products joined with ` x `.
    pub fn name(&self) -> String {
        match self {
            Self::Euclidean(m) => format!("R^{}", m.dim()),
            Self::Sphere(m) => format!("S^{}", m.dim()),
            Self::Quaternion(_) => "S^3/±1".to_string(),
            Self::Product(p) => p
                .factors()
                .iter()
                .map(KnownManifold::name)
                .collect::<Vec<_>>()
                .join(" x "),
        }
    }

    /// The tangent coordinates of `Log_base(x_i)` ([`Manifold::log_into`], then
    /// [`Manifold::to_coords_into`]) of the points `first..first + count` of `points`: row `k`
    /// into `out[k * stride + offset..]` (`dim` values). The same bits as the two calls point by
    /// point. The points are taken [`LOG_BLOCK`] at a time, and in a block a product's factors
    /// one at a time over the rows, each with its own type: a Euclidean factor's `x - base`
    /// directly, a sphere or quaternion factor of `S^1`, `S^2` or `S^3` through [`log_block`]
    /// (their arc tangents in one pass) and then its basis, computed once for the block (for a
    /// quaternion `{mu i, mu j, mu k}`, eq. 6's coordinates).
    #[allow(clippy::too_many_arguments)]
    pub fn log_coords_rows_into(
        &self,
        base: &[f64],
        points: &Points,
        first: usize,
        count: usize,
        out: &mut [f64],
        stride: usize,
        offset: usize,
    ) {
        let na = self.ambient_dim();
        let rows = &points.as_slice()[first * na..(first + count) * na];
        for (k, block) in rows.chunks(LOG_BLOCK * na.max(1)).enumerate() {
            let out = &mut out[k * LOG_BLOCK * stride..];
            self.log_coords_block(base, block, out, (stride, offset));
        }
    }

    /// [`KnownManifold::log_coords_rows_into`] of the points whose ambient coordinates are
    /// `rows` (at most [`LOG_BLOCK`] of them), into `out` laid out as `(stride, offset)`.
    fn log_coords_block(
        &self,
        base: &[f64],
        rows: &[f64],
        out: &mut [f64],
        layout: (usize, usize),
    ) {
        let (stride, offset) = layout;
        let na = self.ambient_dim();
        let count = rows.len() / na;
        debug_assert!(count <= LOG_BLOCK);
        let factors: &[KnownManifold] = match self {
            Self::Product(p) => p.factors(),
            _ => std::slice::from_ref(self),
        };
        let (mut a0, mut t0) = (0, offset);
        for f in factors {
            let (ra, rt) = (a0..a0 + f.ambient_dim(), t0..t0 + f.dim());
            (a0, t0) = (ra.end, rt.end);
            let b = &base[ra.clone()];
            let block = FactorBlock {
                rows,
                na,
                count,
                ra: &ra,
                rt: &rt,
                stride,
            };
            match f {
                Self::Euclidean(_) => {
                    for k in 0..count {
                        let (x, o) = (k * na + ra.start, k * stride + rt.start);
                        for (j, b) in b.iter().enumerate() {
                            out[o + j] = rows[x + j] - b;
                        }
                    }
                }
                Self::Sphere(s) if s.dim() == 1 => {
                    block.sphere::<2, 1>(f, b, false, out, |b, v| [-b[1] * v[0] + b[0] * v[1]]);
                }
                Self::Sphere(s) if s.dim() == 2 => {
                    block.sphere::<3, 2>(f, b, false, out, |b, v| {
                        let mut c = [0.0; 2];
                        s.to_coords_into(b, v, &mut c);
                        c
                    })
                }
                Self::Sphere(s) if s.dim() == 3 => {
                    block.sphere::<4, 3>(f, b, false, out, |b, v| {
                        let mut c = [0.0; 3];
                        s.to_coords_into(b, v, &mut c);
                        c
                    })
                }
                Self::Quaternion(_) => {
                    let [e1, e2, e3] = quaternion::basis(b);
                    block.sphere::<4, 3>(f, b, true, out, |_, v| {
                        [dot(&e1, v), dot(&e2, v), dot(&e3, v)]
                    });
                }
                _ => block.generic(f, b, out),
            }
        }
        debug_assert_eq!((a0, t0), (na, offset + self.dim()));
    }

    /// The one-letter kind used in reports: `R` Euclidean, `S` sphere, `Q` quaternion, `P`
    /// product.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Euclidean(_) => "R",
            Self::Sphere(_) => "S",
            Self::Quaternion(_) => "Q",
            Self::Product(_) => "P",
        }
    }
}

/// The points [`KnownManifold::log_coords_rows_into`] takes at once: a block.
pub const LOG_BLOCK: usize = 8;

/// One factor of [`KnownManifold::log_coords_rows_into`]: the block's rows (`na` ambient
/// values each, `count` of them), the factor's ambient range `ra` in a row and its coordinates'
/// range `rt` in an output row of `stride` values.
struct FactorBlock<'a> {
    rows: &'a [f64],
    na: usize,
    count: usize,
    ra: &'a std::ops::Range<usize>,
    rt: &'a std::ops::Range<usize>,
    stride: usize,
}

impl FactorBlock<'_> {
    /// Any factor: its `log_into` and `to_coords_into` point by point.
    fn generic(&self, f: &KnownManifold, b: &[f64], out: &mut [f64]) {
        let mut log = vec![0.0; f.ambient_dim()];
        for (x, o) in self
            .rows
            .chunks_exact(self.na)
            .zip(out.chunks_mut(self.stride))
        {
            f.log_into(b, &x[self.ra.clone()], &mut log);
            f.to_coords_into(b, &log, &mut o[self.rt.clone()]);
        }
    }

    /// A sphere (or, `aligned`, quaternion) factor in `R^N` with `D` coordinates: each
    /// point's coordinates `ra` (brought into the base's hemisphere first for a quaternion, as
    /// its `log_into` does) through [`log_block`], then `coords(base, log)`; a point at or next
    /// to the antipode or at the base through the factor's own `log_into`.
    fn sphere<const N: usize, const D: usize>(
        &self,
        f: &KnownManifold,
        b: &[f64],
        aligned: bool,
        out: &mut [f64],
        coords: impl Fn(&[f64], &[f64]) -> [f64; D],
    ) {
        let (Ok(base), true) = (<[f64; N]>::try_from(b), self.rt.len() == D) else {
            self.generic(f, b, out);
            return;
        };
        let mut ys = [[0.0; N]; LOG_BLOCK];
        for (k, y) in ys.iter_mut().enumerate().take(self.count) {
            let x = &self.rows[k * self.na + self.ra.start..][..N];
            if aligned {
                let a = quaternion::aligned(&base, x);
                y.copy_from_slice(&a[..N]);
            } else {
                y.copy_from_slice(x);
            }
        }
        let mut logs = [[0.0; N]; LOG_BLOCK];
        let done = log_block(&base, &ys, &mut logs);
        for (k, log) in logs.iter_mut().enumerate().take(self.count) {
            if !done[k] {
                let x = &self.rows[k * self.na + self.ra.start..][..N];
                f.log_into(&base, x, log);
            }
            let o = k * self.stride + self.rt.start;
            out[o..o + D].copy_from_slice(&coords(&base, log));
        }
    }
}

macro_rules! dispatch {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            KnownManifold::Euclidean($m) => $e,
            KnownManifold::Sphere($m) => $e,
            KnownManifold::Quaternion($m) => $e,
            KnownManifold::Product($m) => $e,
        }
    };
}

impl Manifold for KnownManifold {
    fn ambient_dim(&self) -> usize {
        dispatch!(self, m => m.ambient_dim())
    }
    fn dim(&self) -> usize {
        dispatch!(self, m => m.dim())
    }
    fn exp_into(&self, base: &[f64], v: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.exp_into(base, v, out))
    }
    fn log_into(&self, base: &[f64], x: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.log_into(base, x, out))
    }
    fn transport_into(&self, from: &[f64], to: &[f64], v: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.transport_into(from, to, v, out))
    }
    fn dist(&self, a: &[f64], b: &[f64]) -> f64 {
        dispatch!(self, m => m.dist(a, b))
    }
    fn to_coords_into(&self, base: &[f64], v: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.to_coords_into(base, v, out))
    }
    fn vector_from_coords_into(&self, base: &[f64], c: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.vector_from_coords_into(base, c, out))
    }
    fn project_into(&self, x: &[f64], out: &mut [f64]) -> bool {
        dispatch!(self, m => m.project_into(x, out))
    }
    fn log_coords_jacobian_into(&self, base: &[f64], x: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.log_coords_jacobian_into(base, x, out))
    }
    fn extrinsic_mean_into(
        &self,
        data: &[f64],
        stride: usize,
        offset: usize,
        weights: Option<&[f64]>,
        out: &mut [f64],
    ) {
        dispatch!(self, m => m.extrinsic_mean_into(data, stride, offset, weights, out))
    }
}

/// A set of points of one manifold, stored row by row in their ambient coordinates.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Points {
    ambient_dim: usize,
    data: Vec<f64>,
}

impl Points {
    /// An empty set of points with `ambient_dim` coordinates each.
    pub fn new(ambient_dim: usize) -> Self {
        Self {
            ambient_dim,
            data: Vec::new(),
        }
    }

    /// An empty set with room for `n` points.
    pub fn with_capacity(ambient_dim: usize, n: usize) -> Self {
        Self {
            ambient_dim,
            data: Vec::with_capacity(ambient_dim * n),
        }
    }

    /// Appends a point; its length must be the ambient dimension.
    pub fn push(&mut self, point: &[f64]) -> Result<()> {
        if point.len() != self.ambient_dim {
            return Err(Error::Length {
                what: "point",
                expected: self.ambient_dim,
                got: point.len(),
            });
        }
        self.data.extend_from_slice(point);
        Ok(())
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.data.len().checked_div(self.ambient_dim).unwrap_or(0)
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Coordinates per point.
    pub fn ambient_dim(&self) -> usize {
        self.ambient_dim
    }

    /// The `i`-th point. Panics if `i >= len()`.
    pub fn get(&self, i: usize) -> &[f64] {
        &self.data[i * self.ambient_dim..(i + 1) * self.ambient_dim]
    }

    /// All coordinates, row by row.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// Iterates over the points.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &[f64]> + '_ {
        self.data.chunks_exact(self.ambient_dim.max(1))
    }
}

/// Euclidean inner product of two slices of equal length.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Euclidean norm.
pub(crate) fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Weight of row `i` (1 when `weights` is `None`).
pub(crate) fn weight(weights: Option<&[f64]>, i: usize) -> f64 {
    weights.map_or(1.0, |w| w[i])
}

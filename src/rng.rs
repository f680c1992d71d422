//! A seeded random number generator: SplitMix64 with Box-Muller normals. Small, fast, and the
//! same stream on every platform and version, so seeded outputs are byte-identical.

use std::f64::consts::PI;

use nalgebra::{UnitQuaternion, Vector3};

/// SplitMix64 with Box-Muller normals: small, fast and stable across versions.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// Normal with standard deviation `sd`.
    pub fn normal(&mut self, sd: f64) -> f64 {
        let u1 = self.uniform(0.0, 1.0).max(1e-300);
        let u2 = self.uniform(0.0, 1.0);
        sd * (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }

    /// A random rotation with rotation-vector components of standard deviation `sd` (rad).
    pub fn rotation(&mut self, sd: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(Vector3::new(
            self.normal(sd),
            self.normal(sd),
            self.normal(sd),
        ))
    }
}

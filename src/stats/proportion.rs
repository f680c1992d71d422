//! Confidence intervals of a success rate.

/// The two-sided 95 % standard normal quantile `z = Phi^-1(0.975)`.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The Wilson score interval of `successes` out of `trials` at the normal quantile `z`
/// (Wilson 1927):
///
/// `(p + z^2 / 2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)`, `p = successes / n`,
///
/// clamped to `[0, 1]`. Unlike the normal approximation it stays inside `[0, 1]` and is not
/// empty at 0 or `n` successes. `None` for no trials or more successes than trials.
pub fn wilson_interval(successes: usize, trials: usize, z: f64) -> Option<(f64, f64)> {
    if trials == 0 || successes > trials {
        return None;
    }
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn matches_a_hand_calculation() {
        // 8 of 10: p = 0.8, z^2 = 3.841459, denominator 1.3841459,
        // centre (0.8 + 0.192073) / 1.3841459 = 0.716740,
        // half 1.959964 sqrt(0.016 + 0.009604) / 1.3841459 = 0.226578 (published: [0.4902, 0.9433]).
        let (lo, hi) = wilson_interval(8, 10, Z95).expect("interval");
        assert!((lo - 0.490_162).abs() < 1e-5, "{lo}");
        assert!((hi - 0.943_318).abs() < 1e-5, "{hi}");
        // 0 of 20: [0, z^2 / (n + z^2)].
        let (lo, hi) = wilson_interval(0, 20, Z95).expect("interval");
        assert_eq!(lo, 0.0);
        assert!((hi - Z95 * Z95 / (20.0 + Z95 * Z95)).abs() < 1e-12, "{hi}");
        assert_eq!(wilson_interval(1, 0, Z95), None);
        assert_eq!(wilson_interval(3, 2, Z95), None);
    }

    proptest! {
        #[test]
        fn holds_the_rate_and_mirrors_failures(n in 1usize..500, frac in 0.0f64..=1.0) {
            let s = ((n as f64) * frac).floor() as usize;
            let (lo, hi) = wilson_interval(s, n, Z95).expect("interval");
            let p = s as f64 / n as f64;
            prop_assert!(0.0 <= lo && lo <= p + 1e-12 && p <= hi + 1e-12 && hi <= 1.0);
            // Counting failures instead mirrors the interval about 1/2.
            let (flo, fhi) = wilson_interval(n - s, n, Z95).expect("interval");
            prop_assert!((flo - (1.0 - hi)).abs() < 1e-12 && (fhi - (1.0 - lo)).abs() < 1e-12);
        }
    }
}

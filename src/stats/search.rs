//! One-dimensional minimisation.

/// Golden-section search for a minimum of `f` on `[lo, hi]`: each iteration keeps the part of
/// the bracket that holds the lower of two interior values at the golden ratio, shrinking it by
/// `(sqrt(5) - 1) / 2 ~ 0.618`; returns the final bracket's midpoint. Finds the minimum of a
/// unimodal `f`, a local one otherwise.
pub fn golden_section(f: impl Fn(f64) -> f64, lo: f64, hi: f64, iterations: usize) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..iterations {
        if fc <= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}

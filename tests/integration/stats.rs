//! The Riemannian Gaussian: Fréchet means against closed forms and a brute-force search,
//! covariance and log-density against hand calculations.

use geomimic::Error;
use geomimic::error::SettingsError;
use geomimic::manifold::{KnownManifold, Manifold, Points};
use geomimic::stats::{
    MeanSettings, MeanStatus, RiemannianGaussian, frechet_mean, spectrum, tangent_covariance,
};
use nalgebra::{DMatrix, UnitQuaternion, Vector3};

use crate::common::{Rng, unit};

fn points(dim: usize, rows: &[Vec<f64>]) -> Points {
    let mut p = Points::new(dim);
    for r in rows {
        p.push(r).expect("length");
    }
    p
}

fn normalized(v: &[f64]) -> Vec<f64> {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.iter().map(|x| x / n).collect()
}

/// A point on the great circle through orthonormal `a` and `b` at angle `t`.
fn on_circle(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    a.iter()
        .zip(b)
        .map(|(a, b)| a * t.cos() + b * t.sin())
        .collect()
}

#[test]
fn mean_of_points_on_a_great_circle_is_the_mean_angle() {
    // On a geodesic the Logs are angle differences, so the Fréchet mean (eq. 9) is at the
    // arithmetic mean of the angles; the extrinsic mean (the start) is not.
    let m = KnownManifold::sphere(2);
    let a = normalized(&[1.0, 2.0, 2.0]);
    let b = normalized(&[2.0, -1.0, 0.0]);
    let angles = [0.0, 0.2, 1.5, -0.4, 0.9];
    let rows: Vec<Vec<f64>> = angles.iter().map(|t| on_circle(&a, &b, *t)).collect();
    let fm = frechet_mean(&m, &points(3, &rows), None, &MeanSettings::default()).expect("mean");
    let expected = on_circle(&a, &b, angles.iter().sum::<f64>() / angles.len() as f64);
    assert!(
        m.dist(&fm.mean, &expected) < 1e-12,
        "{:?} vs {expected:?}",
        fm.mean
    );
    assert_eq!(fm.status, MeanStatus::Converged);
    assert!(fm.iterations > 1, "the start is not the answer");
    assert!(fm.final_step < 1e-12);
    assert_eq!(fm.history.len(), fm.iterations);
}

#[test]
fn weighted_two_point_mean_is_on_the_geodesic() {
    // Two points with weights w1, w2: the minimiser of w1 d(x, a)^2 + w2 d(x, b)^2 lies on the
    // geodesic at the fraction w2 / (w1 + w2) of the way from a to b.
    let m = KnownManifold::sphere(2);
    let a = normalized(&[0.3, -0.2, 0.9]);
    let b = normalized(&[-0.5, 0.6, 0.4]);
    let (w1, w2) = (1.0, 3.0);
    let fm = frechet_mean(
        &m,
        &points(3, &[a.clone(), b.clone()]),
        Some(&[w1, w2]),
        &MeanSettings::default(),
    )
    .expect("mean");
    let d = m.dist(&a, &b);
    assert!((m.dist(&a, &fm.mean) - d * w2 / (w1 + w2)).abs() < 1e-12);
    assert!((m.dist(&b, &fm.mean) - d * w1 / (w1 + w2)).abs() < 1e-12);

    // On S^3 (rotations) the same mean is nalgebra's slerp, an independent construction.
    let q = KnownManifold::quaternion();
    let qa = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.2));
    let qb = UnitQuaternion::from_scaled_axis(Vector3::new(-0.4, 0.9, 1.1));
    let as_row = |q: &UnitQuaternion<f64>| vec![q.w, q.i, q.j, q.k];
    // Give b with the opposite sign: it is the same rotation.
    let neg_b: Vec<f64> = as_row(&qb).iter().map(|v| -v).collect();
    let fm = frechet_mean(
        &q,
        &points(4, &[as_row(&qa), neg_b]),
        Some(&[w1, w2]),
        &MeanSettings::default(),
    )
    .expect("mean");
    let expected = qa.slerp(&qb, w2 / (w1 + w2));
    assert!(q.dist(&fm.mean, &as_row(&expected)) < 1e-12);
}

#[test]
fn mean_of_a_symmetric_configuration_is_its_centre() {
    // Points Exp_mu(+-a e1), Exp_mu(+-b e2) (and for S^3 also +-c e3) average to mu.
    for m in [KnownManifold::sphere(2), KnownManifold::quaternion()] {
        let mu = normalized(&if m.ambient_dim() == 3 {
            vec![0.2, -0.4, 0.8]
        } else {
            vec![0.7, 0.1, -0.3, 0.5]
        });
        let d = m.dim();
        let mut rows = Vec::new();
        for (k, size) in [0.7, 0.3, 0.5][..d].iter().enumerate() {
            for sign in [1.0, -1.0] {
                let mut c = vec![0.0; d];
                c[k] = sign * size;
                rows.push(m.exp_coords(&mu, &c));
            }
        }
        let fm = frechet_mean(
            &m,
            &points(m.ambient_dim(), &rows),
            None,
            &MeanSettings::default(),
        )
        .expect("mean");
        assert!(m.dist(&fm.mean, &mu) < 1e-12);
        // The covariance is diagonal with the squared sizes / 2 (two of 2d points each).
        let cov =
            tangent_covariance(&m, &fm.mean, &points(m.ambient_dim(), &rows), None).expect("cov");
        let n = rows.len() as f64;
        let mut expected: Vec<f64> = [0.7f64, 0.3, 0.5][..d]
            .iter()
            .map(|s| 2.0 * s * s / n)
            .collect();
        expected.sort_by(f64::total_cmp);
        let eig = spectrum(&cov).eigenvalues;
        for (e, x) in eig.iter().zip(&expected) {
            assert!((e - x).abs() < 1e-12, "{eig:?} vs {expected:?}");
        }
    }
}

/// Minimises `sum_n d(p, x_n)^2` by a coarse-to-fine grid in the tangent coordinates around
/// `start`: a second method, independent of the Gauss-Newton iteration.
fn grid_minimum(m: &KnownManifold, rows: &[Vec<f64>], start: &[f64]) -> Vec<f64> {
    let cost = |p: &[f64]| rows.iter().map(|x| m.dist(p, x).powi(2)).sum::<f64>();
    let mut centre = start.to_vec();
    let mut half = 0.5;
    let steps = 10i32;
    for _ in 0..8 {
        let d = m.dim();
        let mut best = (cost(&centre), centre.clone());
        let total = (2 * steps + 1).pow(d as u32);
        for k in 0..total {
            let mut c = vec![0.0; d];
            let mut r = k;
            for ci in c.iter_mut() {
                let i = (r % (2 * steps + 1)) - steps;
                r /= 2 * steps + 1;
                *ci = half * i as f64 / steps as f64;
            }
            let p = m.exp_coords(&centre, &c);
            let f = cost(&p);
            if f < best.0 {
                best = (f, p);
            }
        }
        centre = best.1;
        half /= 5.0;
    }
    centre
}

#[test]
fn mean_agrees_with_a_brute_force_search() {
    let mut rng = Rng::new(7);
    for m in [KnownManifold::sphere(2), KnownManifold::quaternion()] {
        let centre = unit(&mut rng, m.ambient_dim());
        let rows: Vec<Vec<f64>> = (0..7)
            .map(|_| {
                let c: Vec<f64> = (0..m.dim()).map(|_| 0.4 * rng.normal(1.0)).collect();
                let mut p = m.exp_coords(&centre, &c);
                if m.ambient_dim() == 4 && rng.uniform(0.0, 1.0) < 0.5 {
                    p.iter_mut().for_each(|v| *v = -*v);
                }
                p
            })
            .collect();
        let fm = frechet_mean(
            &m,
            &points(m.ambient_dim(), &rows),
            None,
            &MeanSettings::default(),
        )
        .expect("mean");
        let brute = grid_minimum(&m, &rows, &centre);
        // The last grid step is 0.5 / 5^7 / 10 ~ 6e-7.
        assert!(m.dist(&fm.mean, &brute) < 2e-6, "{} vs grid", m.name());
        // And it is a stationary point: the mean of the Logs vanishes.
        let mut g = vec![0.0; m.dim()];
        for x in &rows {
            for (gi, c) in g.iter_mut().zip(m.log_coords(&fm.mean, x)) {
                *gi += c;
            }
        }
        assert!(g.iter().all(|v| v.abs() < 1e-11), "{g:?}");
    }
}

#[test]
fn iteration_limit_is_reported_not_an_error() {
    let m = KnownManifold::sphere(2);
    let a = normalized(&[1.0, 0.0, 0.0]);
    let b = normalized(&[0.0, 1.0, 0.0]);
    let rows: Vec<Vec<f64>> = [0.0, 0.1, 1.4]
        .iter()
        .map(|t| on_circle(&a, &b, *t))
        .collect();
    let settings = MeanSettings {
        max_iterations: 1,
        ..MeanSettings::default()
    };
    let fm = frechet_mean(&m, &points(3, &rows), None, &settings).expect("mean");
    assert_eq!(fm.status, MeanStatus::MaxIterations);
    assert_eq!(fm.iterations, 1);
    assert!(fm.final_step > 1e-12);
    assert!(matches!(
        MeanSettings {
            max_iterations: 0,
            ..MeanSettings::default()
        }
        .validate(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "max_iterations",
            ..
        }))
    ));
}

#[test]
fn bad_statistics_inputs_are_errors() {
    let m = KnownManifold::sphere(2);
    let empty = Points::new(3);
    assert!(matches!(
        frechet_mean(&m, &empty, None, &MeanSettings::default()),
        Err(Error::Empty { .. })
    ));
    let p = points(3, &[vec![1.0, 0.0, 0.0]]);
    assert!(matches!(
        frechet_mean(&m, &p, Some(&[0.0]), &MeanSettings::default()),
        Err(Error::ZeroWeights)
    ));
    assert!(matches!(
        frechet_mean(&m, &p, Some(&[-1.0]), &MeanSettings::default()),
        Err(Error::BadWeight { value }) if value == -1.0
    ));
    assert!(matches!(
        frechet_mean(&m, &p, Some(&[1.0, 2.0]), &MeanSettings::default()),
        Err(geomimic::Error::Length { .. })
    ));
    let wrong = points(2, &[vec![1.0, 0.0]]);
    assert!(matches!(
        frechet_mean(&m, &wrong, None, &MeanSettings::default()),
        Err(geomimic::Error::Length { .. })
    ));
}

#[test]
fn euclidean_covariance_and_density_by_hand() {
    let m = KnownManifold::euclidean(2);
    // The corners of a 2 x 2 square: mean (1, 1), covariance (1/N) = I.
    let p = points(
        2,
        &[
            vec![0.0, 0.0],
            vec![2.0, 0.0],
            vec![0.0, 2.0],
            vec![2.0, 2.0],
        ],
    );
    let fit = RiemannianGaussian::fit(&m, &p, None, &MeanSettings::default()).expect("fit");
    assert!(
        (fit.gaussian.mean[0] - 1.0).abs() < 1e-15 && (fit.gaussian.mean[1] - 1.0).abs() < 1e-15
    );
    assert!((fit.gaussian.covariance.clone() - DMatrix::identity(2, 2)).norm() < 1e-15);

    // Sigma = [[2, 1], [1, 2]], |Sigma| = 3, x - mu = (1, 0): quadratic form 2/3, so
    // ln N = -ln(2 pi) - ln(3)/2 - 1/3 (eq. 8).
    let g = RiemannianGaussian {
        manifold: m.clone(),
        mean: vec![0.5, -1.0],
        covariance: DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]),
    };
    let expected = -(2.0 * std::f64::consts::PI).ln() - 3f64.ln() / 2.0 - 1.0 / 3.0;
    assert!((g.log_density(&[1.5, -1.0], 0.0).expect("density") - expected).abs() < 1e-14);
    // The regulariser is added to the diagonal: Sigma + I = [[3, 1], [1, 3]], det 8, quad 3/8.
    let expected = -(2.0 * std::f64::consts::PI).ln() - 8f64.ln() / 2.0 - 3.0 / 16.0;
    assert!((g.log_density(&[1.5, -1.0], 1.0).expect("density") - expected).abs() < 1e-14);
}

#[test]
fn log_density_does_not_underflow() {
    // Sigma = 1e-200 I: |Sigma| = 1e-400 underflows in f64, its logarithm does not.
    // x - mu = (1e-99, 0): quadratic form 100, so
    // ln N = -ln(2 pi) + 200 ln(10) - 50.
    let g = RiemannianGaussian {
        manifold: KnownManifold::euclidean(2),
        mean: vec![0.0, 0.0],
        covariance: DMatrix::identity(2, 2) * 1e-200,
    };
    let expected = -(2.0 * std::f64::consts::PI).ln() + 200.0 * 10f64.ln() - 50.0;
    let got = g.log_density(&[1e-99, 0.0], 0.0).expect("density");
    assert!(
        (got - expected).abs() < 1e-9 * expected.abs(),
        "{got} vs {expected}"
    );
    // A singular covariance is an error unless regularised.
    let singular = RiemannianGaussian {
        covariance: DMatrix::zeros(2, 2),
        ..g
    };
    assert!(matches!(
        singular.log_density(&[0.0, 0.0], 0.0),
        Err(Error::NotPositiveDefinite { dimension: 2 })
    ));
    assert!(
        singular
            .log_density(&[0.0, 0.0], 1e-6)
            .expect("regularised")
            .is_finite()
    );
}

#[test]
fn density_on_the_sphere_uses_the_tangent_residual() {
    // On S^2 with Sigma = s^2 I, ln N(x) = -ln(2 pi s^2) - d(mu, x)^2 / (2 s^2) (eq. 8).
    let s = 0.2;
    let mu = normalized(&[0.1, 0.2, 0.9]);
    let g = RiemannianGaussian {
        manifold: KnownManifold::sphere(2),
        mean: mu.clone(),
        covariance: DMatrix::identity(2, 2) * (s * s),
    };
    let x = normalized(&[0.5, -0.1, 0.7]);
    let d = g.manifold.dist(&mu, &x);
    let expected = -(2.0 * std::f64::consts::PI * s * s).ln() - d * d / (2.0 * s * s);
    assert!((g.log_density(&x, 0.0).expect("density") - expected).abs() < 1e-12);
}

#[test]
fn spectrum_reports_rank_and_log_determinant() {
    let full = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1e-30, 2e-10, 3.0]));
    let s = spectrum(&full);
    assert_eq!(s.rank, 2, "1e-30 is below 3 * eps * 3");
    assert_eq!(s.log_determinant, None);
    assert_eq!(s.determinant, 0.0);
    let ok = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1e-10, 2e-10, 3.0]));
    let s = spectrum(&ok);
    assert_eq!(s.rank, 3);
    let expected = (1e-10f64).ln() + (2e-10f64).ln() + 3f64.ln();
    assert!((s.log_determinant.expect("full rank") - expected).abs() < 1e-12);
    assert!((s.determinant - 6e-20).abs() < 1e-32);
}

#[test]
fn golden_section_finds_the_minimum_of_a_parabola_and_of_a_cosine() {
    use geomimic::stats::golden_section;
    let x = golden_section(|x| (x - 0.3).powi(2), 0.0, 1.0, 60);
    assert!((x - 0.3).abs() < 1e-8, "{x}");
    // cos has its minimum at pi on [2, 4].
    let x = golden_section(f64::cos, 2.0, 4.0, 60);
    assert!((x - std::f64::consts::PI).abs() < 1e-7, "{x}");
    // A minimum at the bracket's end is approached.
    let x = golden_section(|x| x, 0.0, 1.0, 60);
    assert!(x < 1e-9, "{x}");
}

/// Points around `centre` on S^(a-1): tangent offsets of standard deviation `sd` (rad), mapped
/// by Exp.
fn cloud(m: &KnownManifold, centre: &[f64], n: usize, sd: f64, rng: &mut Rng) -> Points {
    let a = centre.len();
    let mut p = Points::new(a);
    let mut v = vec![0.0; a];
    let mut x = vec![0.0; a];
    for _ in 0..n {
        let r: Vec<f64> = (0..a).map(|_| rng.normal(sd)).collect();
        let c: f64 = r.iter().zip(centre).map(|(r, c)| r * c).sum();
        for k in 0..a {
            v[k] = r[k] - c * centre[k];
        }
        m.exp_into(centre, &v, &mut x);
        p.push(&x).expect("length");
    }
    p
}

/// The fit's mean on spheres and quaternions (Newton's method, `sphere_mean`) is eq. (10)'s
/// fixed point: the same mean as eq. (10) run to convergence, in fewer steps, for narrow and
/// wide clouds, weighted or not, and the same bits with one thread or two.
#[test]
fn the_newton_mean_is_the_fixed_point_of_eq_10() {
    let mut rng = Rng::new(11);
    let cases = [
        (KnownManifold::sphere(1), 0.3),
        (KnownManifold::sphere(2), 0.05),
        (KnownManifold::sphere(2), 0.9),
        (KnownManifold::sphere(3), 0.5),
        (KnownManifold::quaternion(), 0.02),
        (KnownManifold::quaternion(), 0.6),
    ];
    let long = MeanSettings {
        max_iterations: 100_000,
        ..MeanSettings::default()
    };
    for (m, sd) in cases {
        let centre = normalized(
            &(0..m.ambient_dim())
                .map(|k| 1.0 + k as f64)
                .collect::<Vec<_>>(),
        );
        let pts = cloud(&m, &centre, 9_000, sd, &mut rng);
        let w: Vec<f64> = (0..pts.len()).map(|i| 0.5 + (i % 7) as f64).collect();
        for weights in [None, Some(w.as_slice())] {
            let newton = RiemannianGaussian::fit(&m, &pts, weights, &MeanSettings::default())
                .expect("fit")
                .mean;
            let eq10 = frechet_mean(&m, &pts, weights, &long).expect("mean");
            assert_eq!(eq10.status, MeanStatus::Converged, "{m:?} sd {sd}");
            assert_eq!(newton.status, MeanStatus::Converged, "{m:?} sd {sd}");
            assert!(
                m.dist(&newton.mean, &eq10.mean) < 1e-11,
                "{m:?} sd {sd}: {:?} vs {:?}",
                newton.mean,
                eq10.mean
            );
            assert!(newton.iterations <= eq10.iterations, "{m:?} sd {sd}");
            assert!(newton.final_step < 1e-12);
            if sd >= 0.5 {
                assert!(
                    newton.iterations < eq10.iterations,
                    "{m:?} sd {sd}: {} Newton steps, {} of eq. (10)",
                    newton.iterations,
                    eq10.iterations
                );
            }
            let fit_in = |threads: usize| {
                crate::common::in_threads(threads, || {
                    RiemannianGaussian::fit(&m, &pts, weights, &MeanSettings::default())
                        .expect("fit")
                })
            };
            assert_eq!(fit_in(1), fit_in(2));
        }
    }
}

/// The dispatched mean (AVX2 where the CPU has it) is the baseline instruction set's, bit for
/// bit: no multiply-add is fused, so the wider vectors change nothing but the speed. On a CPU
/// with AVX2 and FMA the dispatched path must be pulp's `V3` (or wider), so that two different
/// paths are compared; the test prints which ones it compared.
#[test]
fn the_sphere_mean_has_the_same_bits_with_and_without_simd_dispatch() {
    use geomimic::stats::sphere_mean::{dispatched_instruction_set, portable_mean};
    let dispatched = dispatched_instruction_set();
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        assert_ne!(dispatched, "Scalar", "this CPU has AVX2 and FMA");
    }
    eprintln!("compared: pulp's dispatched `{dispatched}` against the baseline `Scalar`");
    let mut rng = Rng::new(12);
    for (m, sd) in [
        (KnownManifold::sphere(2), 0.4),
        (KnownManifold::sphere(3), 0.9),
        (KnownManifold::quaternion(), 0.7),
    ] {
        let centre = normalized(&vec![1.0; m.ambient_dim()]);
        // 9,000 points: two full chunks and a short one with a short last block.
        let pts = cloud(&m, &centre, 9_000, sd, &mut rng);
        let w: Vec<f64> = (0..pts.len()).map(|i| 0.25 + (i % 5) as f64).collect();
        for weights in [None, Some(w.as_slice())] {
            let fit = RiemannianGaussian::fit(&m, &pts, weights, &MeanSettings::default())
                .expect("fit")
                .mean;
            let portable = portable_mean(&m, &pts, weights, &MeanSettings::default())
                .expect("valid")
                .expect("a sphere");
            assert!(fit.iterations > 2, "{m:?}: the chord steps are exercised");
            assert_eq!(fit, portable, "{m:?}: `{dispatched}` against `Scalar`");
        }
    }
}

/// Points next to the antipode of a sphere's mean have a large `theta / s`: their Log must come
/// from the tangent itself (the sine from `sqrt(1 - c^2)` would be off by orders of magnitude
/// there). Eq. (10) with the manifold's own Log is the second method.
#[test]
fn the_sphere_mean_is_exact_with_points_next_to_the_antipode() {
    let mut rng = Rng::new(13);
    let m = KnownManifold::sphere(2);
    let centre = normalized(&[0.2, -0.3, 1.0]);
    let mut pts = cloud(&m, &centre, 6_000, 0.3, &mut rng);
    let anti: Vec<f64> = centre.iter().map(|c| -c).collect();
    for p in cloud(&m, &anti, 40, 1e-7, &mut rng).iter() {
        pts.push(p).expect("length");
    }
    let long = MeanSettings {
        max_iterations: 100_000,
        ..MeanSettings::default()
    };
    let newton = RiemannianGaussian::fit(&m, &pts, None, &MeanSettings::default())
        .expect("fit")
        .mean;
    let eq10 = frechet_mean(&m, &pts, None, &long).expect("mean");
    assert_eq!(newton.status, MeanStatus::Converged);
    assert!(
        m.dist(&newton.mean, &eq10.mean) < 1e-11,
        "{:?} vs {:?}",
        newton.mean,
        eq10.mean
    );
}

proptest::proptest! {
    /// The block arc tangent over the sine is the scalar one divided by the sine, bit for bit
    /// (and the given value where the sine is 0).
    #[test]
    fn the_block_atan2_over_y_is_the_scalar_one(
        ys in proptest::collection::vec(0.0f64..4.0, 8),
        xs in proptest::collection::vec(-4.0f64..4.0, 8),
        e in -30i32..30,
    ) {
        let scale = 10f64.powi(e);
        let mut y: [f64; 8] = std::array::from_fn(|k| ys[k] * scale);
        let x: [f64; 8] = std::array::from_fn(|k| xs[k] * scale);
        y[3] = 0.0;
        let mut out = [0.0; 8];
        geomimic::stats::sphere_mean::atan2_over_y_block(&y, &x, 7.0, &mut out);
        for k in 0..8 {
            let expected = if y[k] > f64::MIN_POSITIVE {
                geomimic::stats::sphere_mean::atan2_nonnegative(y[k], x[k]) / y[k]
            } else {
                7.0
            };
            proptest::prop_assert_eq!(out[k].to_bits(), expected.to_bits(), "{} {}", y[k], x[k]);
        }
    }
}

proptest::proptest! {
    /// The branch-free arc tangent of the sphere means agrees with the standard library's to
    /// 2 ulp of the angle (and of pi/2 for tiny angles).
    #[test]
    fn the_branch_free_atan2_is_the_standard_one(y in 0.0f64..10.0, x in -10.0f64..10.0, e in -300i32..300) {
        let scale = 10f64.powi(e / 10);
        let (y, x) = (y * scale, x * scale);
        let a = geomimic::stats::sphere_mean::atan2_nonnegative(y, x);
        let b = y.atan2(x);
        proptest::prop_assert!((a - b).abs() <= 2.0 * f64::EPSILON * b.abs().max(f64::MIN_POSITIVE), "{y} {x}: {a} vs {b}");
    }
}

#[test]
fn the_branch_free_atan2_at_the_edges() {
    use geomimic::stats::sphere_mean::atan2_nonnegative as f;
    for (y, x) in [
        (0.0, 1.0),
        (0.0, -1.0),
        (1.0, 0.0),
        (1.0, 1.0),
        (1.0, -1.0),
        (0.0, 0.0),
        (1e-300, 1.0),
        (1.0, 1e-300),
        (0.66, 1.0),
        (0.6600001, 1.0),
    ] {
        let (a, b) = (f(y, x), f64::atan2(y, x));
        assert!(
            (a - b).abs() <= 2.0 * f64::EPSILON * b.abs(),
            "{y} {x}: {a} vs {b}"
        );
    }
}

proptest::proptest! {
    #[test]
    fn the_signed_branch_free_atan2_is_the_standard_one(y in -10.0f64..10.0, x in -10.0f64..10.0) {
        let a = geomimic::manifold::atan2_branchless(y, x);
        let b = y.atan2(x);
        proptest::prop_assert!((a - b).abs() <= 2.0 * f64::EPSILON * b.abs().max(f64::MIN_POSITIVE), "{y} {x}: {a} vs {b}");
    }
}

proptest::proptest! {
    /// `exp_or_zero` is libm's `exp`, bit for bit, on both sides of the underflow threshold
    /// where it skips the call (libm's own value is the independent source).
    #[test]
    fn exp_or_zero_is_exp(x in -800.0f64..20.0, tiny in -1.0f64..1.0) {
        for v in [x, -745.1332191019412 + tiny * 1e-3, -746.0 + tiny, -708.4 + tiny] {
            proptest::prop_assert_eq!(
                geomimic::stats::exp_or_zero(v).to_bits(),
                v.exp().to_bits(),
                "{}",
                v
            );
        }
    }
}

/// A weighted mean whose weights are 0 in long runs (as the EM's responsibilities are: the
/// M-step skips such blocks) is the unweighted mean of the points that have weight, on each
/// sphere and on the quaternions, with runs shorter and longer than a block, at the start, in the
/// middle and at the end.
#[test]
fn a_mean_with_runs_of_zero_weight_is_the_mean_of_the_weighted_points() {
    let mut rng = Rng::new(23);
    for m in [
        KnownManifold::sphere(1),
        KnownManifold::sphere(2),
        KnownManifold::quaternion(),
    ] {
        let centre = normalized(
            &(0..m.ambient_dim())
                .map(|k| 2.0 - k as f64)
                .collect::<Vec<_>>(),
        );
        let pts = cloud(&m, &centre, 1_000, 0.4, &mut rng);
        // Weight 1 on [0, 3), [40, 45), [300, 333), [600, 601) and [990, 1000), 0 elsewhere.
        let kept = |i: usize| {
            [(0, 3), (40, 45), (300, 333), (600, 601), (990, 1000)]
                .iter()
                .any(|&(a, b)| (a..b).contains(&i))
        };
        let w: Vec<f64> = (0..pts.len())
            .map(|i| f64::from(u8::from(kept(i))))
            .collect();
        let mut sub = Points::new(m.ambient_dim());
        for (i, x) in pts.iter().enumerate() {
            if kept(i) {
                sub.push(x).expect("length");
            }
        }
        let weighted = RiemannianGaussian::fit(&m, &pts, Some(&w), &MeanSettings::default())
            .expect("fit")
            .mean;
        let plain = RiemannianGaussian::fit(&m, &sub, None, &MeanSettings::default())
            .expect("fit")
            .mean;
        assert_eq!(weighted.status, MeanStatus::Converged, "{m:?}");
        let d = m.dist(&weighted.mean, &plain.mean);
        assert!(d < 1e-12, "{m:?}: {d}");
    }
}

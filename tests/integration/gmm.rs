//! EM for Gaussian mixtures: recovery of known parameters, monotone log-likelihood, regularised
//! degenerate components, initialisations, BIC.

use geomimic::Error;
use geomimic::error::SettingsError;
use geomimic::rng::Rng;
use geomimic::stats::{EmStatus, GmmInit, GmmSettings, fit_gmm, fit_gmm_to_labels};
use nalgebra::{DMatrix, DVector, Matrix2};

/// A component: weight, mean, covariance.
type Component = (f64, [f64; 2], Matrix2<f64>);

/// Samples from a known 2-D mixture (through the covariances' Cholesky factors).
fn sample(n: usize, seed: u64) -> (DMatrix<f64>, Vec<Component>) {
    let truth = vec![
        (0.5, [0.0, 0.0], Matrix2::new(1.0, 0.3, 0.3, 0.5)),
        (0.3, [5.0, 1.0], Matrix2::new(0.4, -0.1, -0.1, 0.2)),
        (0.2, [1.0, 6.0], Matrix2::new(0.3, 0.0, 0.0, 1.2)),
    ];
    let mut rng = Rng::new(seed);
    let mut rows = Vec::with_capacity(2 * n);
    for _ in 0..n {
        let u = rng.uniform(0.0, 1.0);
        let k = if u < 0.5 {
            0
        } else if u < 0.8 {
            1
        } else {
            2
        };
        let (_, mu, cov) = &truth[k];
        let l = cov.cholesky().expect("pd").l();
        let z = nalgebra::Vector2::new(rng.normal(1.0), rng.normal(1.0));
        let x = l * z;
        rows.push(mu[0] + x[0]);
        rows.push(mu[1] + x[1]);
    }
    (DMatrix::from_row_slice(n, 2, &rows), truth)
}

#[test]
fn em_recovers_a_known_mixture() {
    let (data, truth) = sample(6000, 11);
    let settings = GmmSettings {
        components: 3,
        init: GmmInit::KMeansPlusPlus,
        seed: 3,
        ..GmmSettings::default()
    };
    let fit = fit_gmm(&data, &settings).expect("fit");
    assert_eq!(fit.status, EmStatus::Converged);
    for (w, mu, cov) in &truth {
        // Match each true component to the nearest fitted mean.
        let k = (0..3)
            .min_by(|a, b| {
                let da = (fit.gmm.means[*a].clone() - DVector::from_row_slice(mu)).norm();
                let db = (fit.gmm.means[*b].clone() - DVector::from_row_slice(mu)).norm();
                da.total_cmp(&db)
            })
            .expect("component");
        assert!(
            (fit.gmm.weights[k] - w).abs() < 0.03,
            "weight {} vs {w}",
            fit.gmm.weights[k]
        );
        // Standard errors are about sqrt(sigma^2 / (n w)) ~ 0.02; allow 5 of them.
        assert!((fit.gmm.means[k].clone() - DVector::from_row_slice(mu)).norm() < 0.1);
        let c = &fit.gmm.covariances[k];
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (c[(i, j)] - cov[(i, j)]).abs() < 0.1 * cov.norm(),
                    "{c} vs {cov}"
                );
            }
        }
    }
    // EM never decreases the log-likelihood.
    for w in fit.history.windows(2) {
        assert!(w[1] >= w[0] - 1e-9 * w[0].abs(), "{} -> {}", w[0], w[1]);
    }
    // Same seed, same result.
    let again = fit_gmm(&data, &settings).expect("fit");
    assert_eq!(again.gmm, fit.gmm);
}

#[test]
fn one_component_is_the_sample_gaussian_and_bic_follows() {
    let (data, _) = sample(500, 5);
    let settings = GmmSettings {
        components: 1,
        regularization: 0.0,
        ..GmmSettings::default()
    };
    let fit = fit_gmm(&data, &settings).expect("fit");
    // Closed form: the maximum-likelihood Gaussian's log-likelihood is
    // -n/2 (d ln(2 pi) + ln|S| + d) with S the 1/n sample covariance.
    let n = data.nrows() as f64;
    let mean = data.row_mean();
    let mut s = DMatrix::zeros(2, 2);
    for r in data.row_iter() {
        let d = (r - &mean).transpose();
        s += &d * d.transpose();
    }
    s /= n;
    let expected =
        -n / 2.0 * (2.0 * (2.0 * std::f64::consts::PI).ln() + s.determinant().ln() + 2.0);
    assert!((fit.log_likelihood - expected).abs() < 1e-9 * expected.abs());
    // BIC = -2 LL + p ln n with p = 2 + 3 for one 2-D Gaussian.
    let bic = fit.gmm.bic(&data).expect("bic");
    assert!((bic - (-2.0 * expected + 5.0 * n.ln())).abs() < 1e-8 * bic.abs());
}

#[test]
fn degenerate_components_are_regularised_not_nan() {
    // Two clusters of identical points: each component's covariance is exactly lambda I.
    let mut rows = Vec::new();
    for i in 0..40 {
        let t = i as f64 / 39.0;
        let (x, y) = if i < 20 { (1.0, 1.0) } else { (3.0, -2.0) };
        rows.extend([t, x, y]);
    }
    let data = DMatrix::from_row_slice(40, 3, &rows);
    let settings = GmmSettings {
        components: 2,
        regularization: 1e-6,
        ..GmmSettings::default()
    };
    let fit = fit_gmm(&data, &settings).expect("fit");
    assert!(fit.log_likelihood.is_finite());
    for c in &fit.gmm.covariances {
        assert!(c.iter().all(|v| v.is_finite()));
        // Spatial variance is exactly the regulariser.
        assert!((c[(1, 1)] - 1e-6).abs() < 1e-15 && (c[(2, 2)] - 1e-6).abs() < 1e-15);
    }
    let (r, _) = fit.gmm.responsibilities(&data).expect("responsibilities");
    assert!(r.iter().all(|v| v.is_finite()));
    // Responsibilities are normalised.
    for i in 0..r.nrows() {
        assert!((r.row(i).sum() - 1.0).abs() < 1e-12);
    }
    // More components than samples, and bad settings, are errors.
    assert!(matches!(
        fit_gmm(&data.rows(0, 1).into_owned(), &settings),
        Err(geomimic::Error::TooFewSamples { .. })
    ));
    assert!(matches!(
        fit_gmm(
            &data,
            &GmmSettings {
                components: 0,
                ..settings
            }
        ),
        Err(Error::Settings(SettingsError::Invalid {
            field: "components",
            ..
        }))
    ));
}

#[test]
fn time_based_initialisation_orders_components_in_time() {
    // Three stages along time with distinct positions.
    let mut rng = Rng::new(9);
    let mut rows = Vec::new();
    for i in 0..300 {
        let t = i as f64 / 299.0;
        let stage = (t * 3.0).min(2.999) as usize;
        let centre = [0.0, 2.0, 5.0][stage];
        rows.extend([t, centre + rng.normal(0.1), rng.normal(0.1)]);
    }
    let data = DMatrix::from_row_slice(300, 3, &rows);
    let fit = fit_gmm(
        &data,
        &GmmSettings {
            components: 3,
            ..GmmSettings::default()
        },
    )
    .expect("fit");
    let times: Vec<f64> = fit.gmm.means.iter().map(|m| m[0]).collect();
    assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
    for (m, c) in fit.gmm.means.iter().zip([0.0, 2.0, 5.0]) {
        assert!((m[1] - c).abs() < 0.05);
    }
}

#[test]
fn components_fitted_to_labels_are_the_labelled_samples_gaussians() {
    // 1-D data, two labels: the weights, means, variances and log-likelihood by hand.
    let x = [0.0, 1.0, 2.0, 10.0, 14.0];
    let labels = [0, 0, 0, 1, 1];
    let data = DMatrix::from_column_slice(5, 1, &x);
    let lambda = 1e-3;
    let settings = GmmSettings {
        components: 2,
        regularization: lambda,
        ..GmmSettings::default()
    };
    let fit = fit_gmm_to_labels(&data, &labels, &settings).expect("fit");
    assert_eq!(fit.status, EmStatus::Labelled);
    assert_eq!(fit.iterations, 0);
    // Label 0: mean 1, variance (1 + 0 + 1) / 3; label 1: mean 12, variance (4 + 4) / 2.
    let (m, v) = ([1.0, 12.0], [2.0 / 3.0 + lambda, 4.0 + lambda]);
    let w = [0.6, 0.4];
    for k in 0..2 {
        assert!((fit.gmm.weights[k] - w[k]).abs() < 1e-15);
        assert!((fit.gmm.means[k][0] - m[k]).abs() < 1e-12);
        assert!((fit.gmm.covariances[k][(0, 0)] - v[k]).abs() < 1e-12);
    }
    let ll: f64 = x
        .iter()
        .map(|xi| {
            (0..2)
                .map(|k| {
                    w[k] * (-(xi - m[k]).powi(2) / (2.0 * v[k])).exp()
                        / (2.0 * std::f64::consts::PI * v[k]).sqrt()
                })
                .sum::<f64>()
                .ln()
        })
        .sum();
    assert!((fit.log_likelihood - ll).abs() < 1e-10 * ll.abs());
    // Bad labels are errors, not panics.
    assert!(matches!(
        fit_gmm_to_labels(&data, &[0, 0, 0, 0, 0], &settings),
        Err(geomimic::Error::EmptyComponent { .. })
    ));
    assert!(matches!(
        fit_gmm_to_labels(&data, &[0, 0, 2, 1, 1], &settings),
        Err(geomimic::Error::BadLabel { .. })
    ));
    assert!(matches!(
        fit_gmm_to_labels(&data, &[0, 1], &settings),
        Err(geomimic::Error::Length { .. })
    ));
}

//! GMR: real human handwriting (LASA) over time, and a known geodesic on S^2.

use geomimic::manifold::{KnownManifold, Manifold, Points};
use geomimic::rng::Rng;
use geomimic::stats::{GmmSettings, MeanSettings, fit_gmm, fit_riemannian_gmm, gmr};
use nalgebra::DMatrix;

use crate::common::fixture;

/// `(demo, t, x, y)` rows of a LASA shape.
fn lasa(shape: &str) -> Vec<[f64; 4]> {
    let text = std::fs::read_to_string(fixture(&format!("lasa/{shape}.csv"))).expect("read");
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            [v[0], v[1], v[2], v[3]]
        })
        .collect()
}

#[test]
fn gmr_over_time_reproduces_the_mean_lasa_demonstration() {
    for (shape, tolerance) in [("CShape", 0.03), ("Sine", 0.03), ("Angle", 0.03)] {
        let rows = lasa(shape);
        let demos = 7;
        let per = rows.len() / demos;
        // The fixture keeps every 9th of the 1000 samples of each demonstration.
        assert_eq!(per, 112);
        // Phase in [0, 1] per demonstration (sample index over the take, as they are uniform).
        let mut data = Vec::with_capacity(rows.len() * 3);
        for (i, r) in rows.iter().enumerate() {
            data.extend([(i % per) as f64 / (per - 1) as f64, r[2], r[3]]);
        }
        let data = DMatrix::from_row_slice(rows.len(), 3, &data);
        let fit = fit_gmm(
            &data,
            &GmmSettings {
                components: 8,
                regularization: 1e-6,
                ..GmmSettings::default()
            },
        )
        .expect("fit");
        let phases = DMatrix::from_fn(per, 1, |i, _| i as f64 / (per - 1) as f64);
        let out = gmr(&fit.gmm, 1, &phases).expect("gmr");
        // The mean demonstration at each phase, and the shape's size for a relative error.
        let mut sq = 0.0;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for i in 0..per {
            let mut m = [0.0; 2];
            for d in 0..demos {
                let r = rows[d * per + i];
                m[0] += r[2] / demos as f64;
                m[1] += r[3] / demos as f64;
                for k in 0..2 {
                    lo[k] = lo[k].min(r[2 + k]);
                    hi[k] = hi[k].max(r[2 + k]);
                }
            }
            sq += (out[i].0[0] - m[0]).powi(2) + (out[i].0[1] - m[1]).powi(2);
            assert!(out[i].1.iter().all(|v| v.is_finite()));
        }
        let rmse = (sq / per as f64).sqrt();
        let size = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt();
        eprintln!(
            "LASA {shape}: GMR RMSE {rmse:.3} (size {size:.1}, {:.2} %)",
            100.0 * rmse / size
        );
        assert!(
            rmse < tolerance * size,
            "{shape}: RMSE {rmse} vs size {size}"
        );
    }
}

#[test]
fn riemannian_gmr_on_the_sphere_follows_a_known_geodesic() {
    let m = KnownManifold::sphere(2);
    let p = [0.0, 0.6, 0.8];
    // A unit tangent vector at p, and the geodesic x(t) = Exp_p(1.5 t v) for t in [0, 1].
    let v = [1.0, 0.0, 0.0];
    let geodesic = |t: f64| m.exp(&p, &v.map(|c| c * 1.5 * t));
    for (noise, tol) in [(0.0, 1e-6), (0.01, 0.02)] {
        let mut rng = Rng::new(5);
        let mut times = Vec::new();
        let mut points = Points::new(3);
        for _ in 0..5 {
            for i in 0..200 {
                let t = i as f64 / 199.0;
                let x = geodesic(t);
                let jitter = m.vector_from_coords(&x, &[rng.normal(noise), rng.normal(noise)]);
                times.push(t);
                points.push(&m.exp(&x, &jitter)).expect("point");
            }
        }
        let fit = fit_riemannian_gmm(
            &m,
            &times,
            &points,
            &GmmSettings {
                components: 5,
                regularization: 1e-9,
                ..GmmSettings::default()
            },
            &MeanSettings::default(),
        )
        .expect("fit");
        for w in fit.history.windows(2) {
            assert!(w[1] >= w[0] - 1e-6 * w[0].abs(), "LL {} -> {}", w[0], w[1]);
        }
        for i in 0..=20 {
            let t = i as f64 / 20.0;
            let pred = fit.gmm.regress(t, &MeanSettings::default()).expect("gmr");
            let err = m.dist(&pred.mean, &geodesic(t));
            assert!(err < tol, "noise {noise}, t {t}: {err}");
            assert!(pred.covariance.iter().all(|c| c.is_finite()));
        }
    }
}

/// R^3 x S^3, the Cartesian system's manifold.
fn r3_s3() -> KnownManifold {
    KnownManifold::product(vec![
        KnownManifold::euclidean(3),
        KnownManifold::quaternion(),
    ])
}

/// `n` samples on R^3 x S^3 at times `t = i / (n - 1)`: the position `(t, y(t) + N(0.05),
/// N(0.1))` and a uniformly random orientation (a normalised Gaussian 4-vector, drawn first).
fn spread_poses(seed: u64, n: usize, y: impl Fn(f64) -> f64) -> (Vec<f64>, Points) {
    let mut rng = Rng::new(seed);
    let mut times = Vec::new();
    let mut points = Points::new(7);
    for i in 0..n {
        let t = i as f64 / (n - 1) as f64;
        let raw: Vec<f64> = (0..4).map(|_| rng.normal(1.0)).collect();
        let norm = raw.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut x = vec![t, y(t) + rng.normal(0.05), rng.normal(0.1)];
        x.extend(raw.iter().map(|v| v / norm));
        times.push(t);
        points.push(&x).expect("point");
    }
    (times, points)
}

/// The E-step of a Riemannian GMM written out (eq. 8 with `[t - mu_t; Log_mu(x)]`, Cholesky
/// solve and log-determinant by nalgebra): the responsibilities and the log-likelihood.
fn direct_e_step(
    m: &KnownManifold,
    times: &[f64],
    points: &Points,
    g: &geomimic::stats::RiemannianGmm,
) -> (DMatrix<f64>, f64) {
    let d = m.dim();
    let k = g.weights.len();
    let mut r = DMatrix::zeros(points.len(), k);
    let mut ll = 0.0;
    for i in 0..points.len() {
        let lj: Vec<f64> = (0..k)
            .map(|c| {
                let mut res = vec![times[i] - g.time_means[c]];
                res.extend(m.log_coords(&g.means[c], points.get(i)));
                let chol = g.covariances[c].clone().cholesky().expect("SPD");
                let y = chol
                    .l()
                    .solve_lower_triangular(&nalgebra::DVector::from_vec(res));
                let y = y.expect("solve");
                let log_det = 2.0 * chol.l().diagonal().map(f64::ln).sum();
                g.weights[c].ln()
                    - 0.5
                        * ((1 + d) as f64 * (2.0 * std::f64::consts::PI).ln()
                            + log_det
                            + y.norm_squared())
            })
            .collect();
        let top = lj.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lse = top + lj.iter().map(|v| (v - top).exp()).sum::<f64>().ln();
        ll += lse;
        for c in 0..k {
            r[(i, c)] = (lj[c] - lse).exp();
        }
    }
    (r, ll)
}

/// The Riemannian EM against a direct computation of its equations, on R^3 x S^3 (the
/// Cartesian system's manifold) with spread data: the E-step's densities (eq. 8 with
/// `[t - mu_t; Log_mu(x)]`, Cholesky solve and log-determinant by nalgebra) and the M-step
/// that follows (weights, time means, weighted Fréchet means, eq. 10, and joint covariances
/// `sum_i r_i res_i res_i^T / N_k + lambda I`), taken from the responsibilities of the fit one
/// iteration shorter.
#[test]
fn riemannian_em_steps_match_their_equations() {
    let m = r3_s3();
    let (times, points) = spread_poses(11, 300, |t| 0.3 * t * t);
    let settings = |iterations| GmmSettings {
        components: 4,
        regularization: 1e-4,
        max_iterations: iterations,
        tolerance: 1e-300,
        ..GmmSettings::default()
    };
    let fit = |iterations| {
        fit_riemannian_gmm(
            &m,
            &times,
            &points,
            &settings(iterations),
            &MeanSettings::default(),
        )
        .expect("fit")
    };
    let (before, after) = (fit(2), fit(3));
    let d = m.dim();
    // E-step: responsibilities and log-likelihood of `before`.
    let (r, ll) = direct_e_step(&m, &times, &points, &before.gmm);
    assert!(
        (ll - before.log_likelihood).abs() <= 1e-12 * ll.abs(),
        "log-likelihood {} against {ll}",
        before.log_likelihood
    );
    let (r_fit, _) = before
        .gmm
        .responsibilities(&times, &points)
        .expect("E-step");
    assert!((&r - &r_fit).amax() < 1e-12, "responsibilities");
    // M-step from those responsibilities: `after`'s parameters.
    for c in 0..4 {
        let w: Vec<f64> = r.column(c).iter().copied().collect();
        let nk: f64 = w.iter().sum();
        let g = &after.gmm;
        assert!((g.weights[c] - nk / points.len() as f64).abs() < 1e-12);
        let tm = w.iter().zip(&times).map(|(a, b)| a * b).sum::<f64>() / nk;
        assert!((g.time_means[c] - tm).abs() < 1e-12);
        let mu =
            geomimic::stats::frechet_mean_known(&m, &points, Some(&w), &MeanSettings::default())
                .expect("mean")
                .mean;
        assert!(m.dist(&mu, &g.means[c]) < 1e-10, "component {c}: mean");
        let mut cov = DMatrix::<f64>::identity(1 + d, 1 + d) * 1e-4;
        for (i, wi) in w.iter().enumerate() {
            let mut res = vec![times[i] - tm];
            res.extend(m.log_coords(&mu, points.get(i)));
            let v = nalgebra::DVector::from_vec(res);
            cov += &v * v.transpose() * (wi / nk);
        }
        let err = (&cov - &g.covariances[c]).amax();
        assert!(
            err < 1e-10 * cov.amax(),
            "component {c}: covariance off by {err}"
        );
        assert_eq!(g.covariances[c], g.covariances[c].transpose(), "symmetric");
    }
}

/// The average tolerance (pbdlib's `EM_GMM` rule) stops the Riemannian EM at the first
/// iteration `i >= 5` where `|LL_i - LL_(i-1)| / n <= tol`, found here in the history of the
/// fit without it: the same iterations are the same numbers, so the shorter fit's history is
/// that history's first `i + 1` values. The Euclidean EM follows the same rule.
#[test]
fn an_average_tolerance_stops_the_em_where_its_rule_first_holds() {
    let m = r3_s3();
    let (times, points) = spread_poses(3, 400, |t| (3.0 * t).sin());
    let n = points.len() as f64;
    let settings = |average_tolerance| GmmSettings {
        components: 5,
        regularization: 1e-4,
        average_tolerance,
        ..GmmSettings::default()
    };
    let fit = |s: &GmmSettings| {
        fit_riemannian_gmm(&m, &times, &points, s, &MeanSettings::default()).expect("fit")
    };
    let long = fit(&settings(None));
    let h = &long.history;
    for tol in [1e-2, 1e-3, 1e-4] {
        let expected = (5..h.len())
            .find(|&i| (h[i] - h[i - 1]).abs() / n <= tol)
            .expect("the rule holds somewhere in the long fit");
        assert!(
            expected < long.iterations,
            "tol {tol}: stops at {expected}, the long fit ran {}",
            long.iterations
        );
        let short = fit(&settings(Some(tol)));
        assert_eq!(short.iterations, expected, "tol {tol}");
        assert_eq!(short.status, geomimic::stats::EmStatus::Converged);
        assert_eq!(short.history[..], h[..=expected], "tol {tol}");
        assert_eq!(short.log_likelihood, h[expected]);
    }
    // The Euclidean EM on the positions, likewise.
    let data = DMatrix::from_fn(points.len(), 3, |i, j| {
        if j == 0 { times[i] } else { points.get(i)[j] }
    });
    let euclid = |average_tolerance| {
        fit_gmm(
            &data,
            &GmmSettings {
                components: 5,
                regularization: 1e-6,
                tolerance: 1e-14,
                average_tolerance,
                ..GmmSettings::default()
            },
        )
        .expect("fit")
    };
    let long = euclid(None);
    let h = &long.history;
    let tol = 1e-4;
    let expected = (5..h.len())
        .find(|&i| (h[i] - h[i - 1]).abs() / n <= tol)
        .expect("the rule holds");
    assert!(expected < long.iterations);
    let short = euclid(Some(tol));
    assert_eq!(short.iterations, expected);
    assert_eq!(short.history[..], h[..=expected]);
    for bad in [-1e-4, f64::NAN, f64::INFINITY] {
        let e = fit_gmm(
            &data,
            &GmmSettings {
                average_tolerance: Some(bad),
                ..GmmSettings::default()
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("average_tolerance"), "{e}");
    }
}

/// The Riemannian EM runs its components in parallel; the fit is the same, every value and
/// the history, on one thread and on three (more threads than this machine's cores, so that
/// the components are split differently), for 3, 8 and 40 components.
#[test]
fn the_riemannian_em_is_the_same_on_any_number_of_threads() {
    let m = r3_s3();
    let (times, points) = spread_poses(23, 300, |t| (3.0 * t).sin());
    for components in [3, 8, 40] {
        let settings = GmmSettings {
            components,
            max_iterations: 30,
            regularization: 1e-6,
            ..GmmSettings::default()
        };
        let fit_in = |threads: usize| {
            crate::common::in_threads(threads, || {
                fit_riemannian_gmm(&m, &times, &points, &settings, &MeanSettings::default())
                    .expect("fit")
            })
        };
        let (one, three) = (fit_in(1), fit_in(3));
        assert!(
            one.iterations > 1,
            "{components}: {} iterations",
            one.iterations
        );
        assert_eq!(one, three, "{components} components");
    }
}

/// The labelled fit (the references' default: pbdlib's time-based GMM, without EM) against
/// its equations on R^3 x S^3: the labels are `min(floor(6 t), 5)` for times spanning [0, 1];
/// per label the weight `n_k / n`, the arithmetic time mean, the Fréchet mean of the label's
/// samples alone (eq. 10: the sum of their Logs vanishes there, computed with the manifold's
/// own Log), the joint covariance `1/n_k sum res res^T + lambda I` over them; the status
/// `labelled` with no iterations, and the log-likelihood of the direct E-step. Bad labels are
/// refused.
#[test]
fn a_labelled_riemannian_fit_is_each_labels_gaussian() {
    use geomimic::stats::{EmStatus, fit_riemannian_gmm_to_labels, phase_slices};
    let m = r3_s3();
    let (times, points) = spread_poses(5, 240, |t| (2.0 * t).cos());
    let k = 6;
    let labels = phase_slices(&times, k);
    for (t, l) in times.iter().zip(&labels) {
        assert_eq!(*l, ((6.0 * t) as usize).min(5), "t = {t}");
    }
    let settings = GmmSettings {
        components: k,
        regularization: 1e-4,
        ..GmmSettings::default()
    };
    let means = MeanSettings::default();
    let fit =
        fit_riemannian_gmm_to_labels(&m, &times, &points, &labels, &settings, &means).expect("fit");
    assert_eq!(fit.status, EmStatus::Labelled);
    assert_eq!(fit.iterations, 0);
    assert_eq!(fit.history, vec![fit.log_likelihood]);
    let (_, ll) = direct_e_step(&m, &times, &points, &fit.gmm);
    assert!(
        (ll - fit.log_likelihood).abs() <= 1e-12 * ll.abs(),
        "log-likelihood {} against {ll}",
        fit.log_likelihood
    );
    let d = m.dim();
    let g = &fit.gmm;
    for c in 0..k {
        let members: Vec<usize> = (0..times.len()).filter(|&i| labels[i] == c).collect();
        let nk = members.len() as f64;
        assert!(nk >= 30.0, "label {c}: {nk} samples");
        assert_eq!(g.weights[c], nk / times.len() as f64);
        let tm = members.iter().map(|&i| times[i]).sum::<f64>() / nk;
        assert!((g.time_means[c] - tm).abs() < 1e-14, "label {c}: time mean");
        // The mean: the Logs of its members sum to zero (relative to their size).
        let mut sum = vec![0.0; d];
        let mut size = 0.0;
        for &i in &members {
            for (s, v) in sum.iter_mut().zip(m.log_coords(&g.means[c], points.get(i))) {
                *s += v;
                size += v.abs();
            }
        }
        let worst = sum.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        assert!(worst <= 1e-10 * size, "label {c}: Logs sum to {sum:?}");
        let mut cov = DMatrix::<f64>::identity(1 + d, 1 + d) * 1e-4;
        for &i in &members {
            let mut res = vec![times[i] - tm];
            res.extend(m.log_coords(&g.means[c], points.get(i)));
            let v = nalgebra::DVector::from_vec(res);
            cov += &v * v.transpose() / nk;
        }
        let err = (&cov - &g.covariances[c]).amax();
        assert!(
            err < 1e-12 * cov.amax(),
            "label {c}: covariance off by {err}"
        );
    }
    let fit = |labels: &[usize]| {
        fit_riemannian_gmm_to_labels(&m, &times, &points, labels, &settings, &means)
            .map(|_| ())
            .unwrap_err()
    };
    let mut bad = labels.clone();
    bad[7] = k;
    assert!(matches!(
        fit(&bad),
        geomimic::Error::BadLabel {
            label: 6,
            components: 6
        }
    ));
    let empty: Vec<usize> = labels.iter().map(|&l| if l == 2 { 3 } else { l }).collect();
    assert!(matches!(
        fit(&empty),
        geomimic::Error::EmptyComponent { component: 2 }
    ));
    assert!(matches!(
        fit(&labels[1..]),
        geomimic::Error::Length { what: "labels", .. }
    ));
}

/// Where the demonstrations disagree, the phase-interval references are their mean: two
/// demonstrations at every time, turned by +a and -a (a = 50 degrees; 100 degrees apart)
/// about z, moving along x as `x = t`. The GMR of the labelled fit gives at every phase the position `(t, 0, 0)`
/// (each interval's regression on phase is exact for a linear motion), the orientation
/// midway (the identity), and the orientation's variance about z `(a / 2)^2 + lambda` (the
/// half-angle tangent coordinates of DESIGN: each sample's Log is `+-a / 2`), closed forms
/// (lambda = 1e-12, so that its bias of the regression on phase stays below 1e-10).
#[test]
fn phase_interval_references_average_disagreeing_demonstrations() {
    use geomimic::stats::{fit_riemannian_gmm_to_labels, phase_slices};
    let m = r3_s3();
    let a = 50f64.to_radians();
    let (mut times, mut points) = (Vec::new(), Points::new(7));
    for i in 0..200 {
        let t = i as f64 / 199.0;
        for sign in [1.0, -1.0] {
            let h = sign * a / 2.0;
            points
                .push(&[t, 0.0, 0.0, h.cos(), 0.0, 0.0, h.sin()])
                .expect("point");
            times.push(t);
        }
    }
    let settings = GmmSettings {
        components: 8,
        regularization: 1e-12,
        ..GmmSettings::default()
    };
    let means = MeanSettings::default();
    let labels = phase_slices(&times, 8);
    let fit =
        fit_riemannian_gmm_to_labels(&m, &times, &points, &labels, &settings, &means).expect("fit");
    for j in 0..=40 {
        let t = j as f64 / 40.0;
        let p = fit.gmm.regress(t, &means).expect("regress");
        let expected = [t, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        let off = p
            .mean
            .iter()
            .zip(expected)
            .fold(0.0_f64, |w, (x, e)| w.max((x - e).abs()));
        assert!(off < 1e-9, "t = {t}: {:?}", p.mean);
        let var = (a / 2.0).powi(2) + 1e-12;
        assert!(
            (p.covariance[(5, 5)] - var).abs() < 1e-9 * var,
            "t = {t}: variance about z {} against {var}",
            p.covariance[(5, 5)]
        );
    }
}

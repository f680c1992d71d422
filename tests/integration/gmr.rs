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

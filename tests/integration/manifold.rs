//! Manifold laws (property tests) and closed forms.

use geomimic::manifold::{KnownManifold, Manifold, UnitQuaternions};
use nalgebra::{Quaternion, UnitQuaternion};
use proptest::prelude::*;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn unit(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.0..1.0f64, n)
        .prop_filter("not too short", |v| norm(v) > 0.1)
        .prop_map(|v| {
            let n = norm(&v);
            v.iter().map(|x| x / n).collect()
        })
}

fn coords(n: usize, max: f64) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.0..1.0f64, n).prop_map(move |v| {
        let n = norm(&v);
        // Scale into the ball of radius `max` (the injectivity radius, minus a margin).
        if n > 1.0 {
            v.iter().map(|x| x / n * max).collect()
        } else {
            v.iter().map(|x| x * max).collect()
        }
    })
}

fn assert_vec_close(a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len());
    let scale = 1f64.max(norm(a)).max(norm(b));
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= tol * scale, "{a:?} != {b:?}");
    }
}

/// The spheres and the quaternions, with a safe tangent-vector radius for each.
fn curved() -> Vec<(KnownManifold, f64)> {
    vec![
        (KnownManifold::sphere(1), 3.0),
        (KnownManifold::sphere(2), 3.0),
        (KnownManifold::sphere(3), 3.0),
        (KnownManifold::quaternion(), 1.5),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn exp_of_log_is_identity(x in unit(4), y in unit(4), x2 in unit(2), y2 in unit(2), x3 in unit(3), y3 in unit(3)) {
        for (m, _) in curved() {
            let (x, y) = match m.ambient_dim() { 2 => (&x2, &y2), 3 => (&x3, &y3), _ => (&x, &y) };
            let is_quat = matches!(m, KnownManifold::Quaternion(_));
            prop_assume!(dot(x, y) > -0.999 || is_quat);
            let back = m.exp(x, &m.log(x, y));
            if is_quat {
                // q and -q are one rotation: compare |x . y|.
                prop_assert!((dot(&back, y).abs() - 1.0).abs() < 1e-12, "{back:?} vs {y:?}");
            } else {
                assert_vec_close(&back, y, 1e-12);
            }
        }
    }

    #[test]
    fn log_of_exp_is_identity(x in unit(4), x2 in unit(2), x3 in unit(3), c in coords(3, 1.0)) {
        for (m, radius) in curved() {
            let x = match m.ambient_dim() { 2 => &x2, 3 => &x3, _ => &x };
            let c: Vec<f64> = c[..m.dim()].iter().map(|v| v * radius).collect();
            let v = m.vector_from_coords(x, &c);
            let back = m.to_coords(x, &m.log(x, &m.exp(x, &v)));
            assert_vec_close(&back, &c, 1e-10);
        }
    }

    #[test]
    fn log_norm_is_distance(x in unit(4), y in unit(4), x3 in unit(3), y3 in unit(3)) {
        for (m, _) in curved() {
            let (x, y) = match m.ambient_dim() { 3 => (&x3, &y3), 4 => (&x, &y), _ => continue };
            let l = m.log(x, y);
            prop_assert!((norm(&l) - m.dist(x, y)).abs() < 1e-12);
            // The coordinates are in an orthonormal basis, so they have the same norm.
            prop_assert!((norm(&m.to_coords(x, &l)) - norm(&l)).abs() < 1e-12);
            // The distance is symmetric and at most pi (pi/2 for rotations).
            prop_assert!((m.dist(x, y) - m.dist(y, x)).abs() < 1e-12);
        }
    }

    #[test]
    fn transport_keeps_inner_products(
        x in unit(4), y in unit(4), x3 in unit(3), y3 in unit(3),
        a in coords(3, 1.0), b in coords(3, 1.0)
    ) {
        for (m, _) in curved() {
            let (x, y) = match m.ambient_dim() { 3 => (&x3, &y3), 4 => (&x, &y), _ => continue };
            prop_assume!(dot(x, y) > -0.999);
            let u = m.vector_from_coords(x, &a[..m.dim()]);
            let v = m.vector_from_coords(x, &b[..m.dim()]);
            let pu = m.transport(x, y, &u);
            let pv = m.transport(x, y, &v);
            prop_assert!((dot(&pu, &pv) - dot(&u, &v)).abs() < 1e-12);
            // The result is tangent at y.
            prop_assert!(dot(&pu, y).abs() < 1e-12);
            // Transporting Log_x(y) gives -Log_y(x) (the geodesic's velocity).
            let lxy = m.log(x, y);
            let lyx = m.log(y, x);
            let t = m.transport(x, y, &lxy);
            assert_vec_close(&t, &lyx.iter().map(|v| -v).collect::<Vec<_>>(), 1e-10);
        }
    }

    #[test]
    fn quaternion_sign_does_not_matter(mu in unit(4), q in unit(4)) {
        let m = UnitQuaternions;
        let neg: Vec<f64> = q.iter().map(|v| -v).collect();
        assert_vec_close(&m.log(&mu, &q), &m.log(&mu, &neg), 1e-14);
        prop_assert!(m.dist(&q, &neg) < 1e-7);
        prop_assert!((m.dist(&mu, &q) - m.dist(&mu, &neg)).abs() < 1e-14);
    }

    #[test]
    fn quaternion_coordinates_are_half_the_rotation_vector(mu in unit(4), q in unit(4)) {
        let m = UnitQuaternions;
        let c = m.log_coords(&mu, &q);
        // Independent: nalgebra's rotation vector of mu^-1 q, halved.
        let qm = UnitQuaternion::from_quaternion(Quaternion::new(mu[0], mu[1], mu[2], mu[3]));
        let qq = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
        let rv = (qm.inverse() * qq).scaled_axis() / 2.0;
        prop_assume!(rv.norm() < std::f64::consts::FRAC_PI_2 - 1e-6);
        assert_vec_close(&c, rv.as_slice(), 1e-10);
    }

    #[test]
    fn coordinates_round_trip_in_an_orthonormal_basis(x in unit(4), x3 in unit(3), x2 in unit(2), c in coords(3, 1.0)) {
        for (m, _) in curved() {
            let x = match m.ambient_dim() { 2 => &x2, 3 => &x3, _ => &x };
            let d = m.dim();
            // Basis vectors are orthonormal and tangent.
            for i in 0..d {
                let mut e = vec![0.0; d];
                e[i] = 1.0;
                let bi = m.vector_from_coords(x, &e);
                prop_assert!(dot(&bi, x).abs() < 1e-14);
                for j in 0..d {
                    let mut f = vec![0.0; d];
                    f[j] = 1.0;
                    let bj = m.vector_from_coords(x, &f);
                    let expected = if i == j { 1.0 } else { 0.0 };
                    prop_assert!((dot(&bi, &bj) - expected).abs() < 1e-14);
                }
            }
            let v = m.vector_from_coords(x, &c[..d]);
            assert_vec_close(&m.to_coords(x, &v), &c[..d], 1e-14);
        }
    }

    #[test]
    fn circle_coordinate_is_the_signed_angle(a in -3.1..3.1f64, b in -3.1..3.1f64) {
        let m = KnownManifold::sphere(1);
        let x = [a.cos(), a.sin()];
        let y = [b.cos(), b.sin()];
        let mut expected = b - a;
        while expected > std::f64::consts::PI { expected -= 2.0 * std::f64::consts::PI; }
        while expected < -std::f64::consts::PI { expected += 2.0 * std::f64::consts::PI; }
        prop_assume!(expected.abs() < std::f64::consts::PI - 1e-9);
        prop_assert!((m.log_coords(&x, &y)[0] - expected).abs() < 1e-12);
    }

    #[test]
    fn products_stack_their_factors(
        p in prop::collection::vec(-2.0..2.0f64, 3), s in unit(3), q in unit(4),
        p2 in prop::collection::vec(-2.0..2.0f64, 3), s2 in unit(3), q2 in unit(4),
    ) {
        prop_assume!(dot(&s, &s2) > -0.999);
        let factors = vec![KnownManifold::euclidean(3), KnownManifold::sphere(2), KnownManifold::quaternion()];
        let m = KnownManifold::product(factors.clone());
        prop_assert_eq!(m.dim(), 3 + 2 + 3);
        prop_assert_eq!(m.ambient_dim(), 3 + 3 + 4);
        let x: Vec<f64> = [p.clone(), s.clone(), q.clone()].concat();
        let y: Vec<f64> = [p2.clone(), s2.clone(), q2.clone()].concat();
        let parts = [(&p, &p2), (&s, &s2), (&q, &q2)];
        let stacked: Vec<f64> = factors.iter().zip(parts).flat_map(|(f, (a, b))| f.log(a, b)).collect();
        assert_vec_close(&m.log(&x, &y), &stacked, 1e-14);
        let stacked_c: Vec<f64> = factors.iter().zip(parts).flat_map(|(f, (a, b))| f.log_coords(a, b)).collect();
        assert_vec_close(&m.log_coords(&x, &y), &stacked_c, 1e-14);
        let d2: f64 = factors.iter().zip(parts).map(|(f, (a, b))| f.dist(a, b).powi(2)).sum();
        prop_assert!((m.dist(&x, &y) - d2.sqrt()).abs() < 1e-12);
        // Euclidean factor: Log_x(y) = y - x (eq. 7).
        let l = m.log(&x, &y);
        for i in 0..3 {
            prop_assert!((l[i] - (p2[i] - p[i])).abs() < 1e-14);
        }
    }
}

#[test]
fn antipodal_log_is_finite_and_of_length_pi() {
    for d in 1..=3 {
        let m = KnownManifold::sphere(d);
        let mut x = vec![0.0; d + 1];
        x[0] = 1.0;
        let y: Vec<f64> = x.iter().map(|v| -v).collect();
        let l = m.log(&x, &y);
        assert!(l.iter().all(|v| v.is_finite()));
        assert!((norm(&l) - std::f64::consts::PI).abs() < 1e-12);
        assert!(dot(&l, &x).abs() < 1e-15);
        let back = m.exp(&x, &l);
        assert_vec_close(&back, &y, 1e-12);
    }
}

#[test]
fn sphere_exp_matches_the_great_circle() {
    // Exp from the north pole of S^2 along e_x by t reaches (sin t, 0, cos t) (eq. 5).
    let m = KnownManifold::sphere(2);
    for t in [1e-9, 0.3, 1.5, 3.0] {
        let y = m.exp(&[0.0, 0.0, 1.0], &[t, 0.0, 0.0]);
        assert_vec_close(&y, &[t.sin(), 0.0, t.cos()], 1e-15);
        assert!((m.dist(&[0.0, 0.0, 1.0], &y) - t).abs() < 1e-12);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// The analytic Jacobian of `y -> to_coords(base, Log_base(y))` against central differences
    /// along random ambient directions, on every factor and on a product of all three kinds
    /// (points within 2.5 rad of the base, away from the cut locus where Log is not smooth;
    /// quaternions within 1.4 rad of alignment, away from the sign switch).
    #[test]
    fn log_coordinates_jacobian_matches_central_differences(
        p in prop::collection::vec(-2.0..2.0f64, 3), p2 in prop::collection::vec(-2.0..2.0f64, 3),
        s in unit(3), s2 in unit(3), c in unit(2), c2 in unit(2), q in unit(4), q2 in unit(4),
        dir in prop::collection::vec(-1.0..1.0f64, 12),
    ) {
        prop_assume!(dot(&s, &s2) > -0.8 && dot(&c, &c2) > -0.8 && dot(&q, &q2).abs() > 0.17);
        let m = KnownManifold::product(vec![
            KnownManifold::euclidean(3),
            KnownManifold::sphere(2),
            KnownManifold::sphere(1),
            KnownManifold::quaternion(),
        ]);
        let base: Vec<f64> = [p.clone(), s.clone(), c.clone(), q.clone()].concat();
        let x: Vec<f64> = [p2.clone(), s2.clone(), c2.clone(), q2.clone()].concat();
        let (d, n) = (m.dim(), m.ambient_dim());
        let mut jac = vec![0.0; d * n];
        m.log_coords_jacobian_into(&base, &x, &mut jac);
        let h = 1e-6;
        let v = &dir[..n];
        let shifted = |t: f64| -> Vec<f64> {
            let y: Vec<f64> = x.iter().zip(v).map(|(a, b)| a + t * b).collect();
            m.log_coords(&base, &y)
        };
        let (plus, minus) = (shifted(h), shifted(-h));
        let fd: Vec<f64> = plus.iter().zip(&minus).map(|(a, b)| (a - b) / (2.0 * h)).collect();
        let analytic: Vec<f64> = (0..d).map(|r| (0..n).map(|k| jac[r * n + k] * v[k]).sum()).collect();
        assert_vec_close(&analytic, &fd, 1e-6);
        // At the base itself the limit P / c (here P) applies: no NaN.
        m.log_coords_jacobian_into(&base, &base, &mut jac);
        prop_assert!(jac.iter().all(|v| v.is_finite()));
    }
}

/// The Logs' coordinates a block at a time (`log_coords_rows_into`) equal the point-by-point
/// ones (`log_into`, then `to_coords_into`) bit for bit, on the products the coordinate systems
/// use (R^3 x S^3, S^1 x R^2 x S^3, S^2 x R x S^3, R^2 x S^1), a product inside a product and
/// lone factors, with points at the base, at the sphere's antipode and in the quaternion's other
/// hemisphere among them; in blocks of `LOG_BLOCK` (the last one shorter) and all the points in
/// one call.
#[test]
fn block_logs_equal_point_logs_bit_for_bit() {
    use geomimic::manifold::{LOG_BLOCK, Points};
    let q = KnownManifold::quaternion;
    let manifolds = [
        KnownManifold::product(vec![KnownManifold::euclidean(3), q()]),
        KnownManifold::product(vec![
            KnownManifold::sphere(1),
            KnownManifold::euclidean(2),
            q(),
        ]),
        KnownManifold::product(vec![
            KnownManifold::sphere(2),
            KnownManifold::euclidean(1),
            q(),
        ]),
        KnownManifold::product(vec![KnownManifold::euclidean(2), KnownManifold::sphere(1)]),
        KnownManifold::product(vec![
            KnownManifold::product(vec![KnownManifold::euclidean(1), KnownManifold::sphere(1)]),
            KnownManifold::sphere(3),
        ]),
        KnownManifold::sphere(2),
        q(),
        KnownManifold::euclidean(2),
    ];
    let mut rng = crate::common::Rng::new(17);
    for m in &manifolds {
        let na = m.ambient_dim();
        let random_point = |rng: &mut crate::common::Rng| {
            let raw: Vec<f64> = (0..na).map(|_| rng.normal(1.0)).collect();
            let mut p = vec![0.0; na];
            assert!(m.project_into(&raw, &mut p));
            p
        };
        let base = random_point(&mut rng);
        let mut points = Points::new(na);
        points.push(&base).expect("push");
        // The antipode of the base in every factor: a sphere's cut locus, the same rotation for
        // a quaternion; and the base's negation (the quaternion's other hemisphere).
        let neg: Vec<f64> = base.iter().map(|v| -v).collect();
        points.push(&neg).expect("push");
        for _ in 0..19 {
            points.push(&random_point(&mut rng)).expect("push");
        }
        let n = points.len();
        let (nt, stride) = (m.dim(), m.dim() + 3);
        let mut one = vec![0.0; na];
        let mut one_coords = vec![0.0; nt];
        let same_bits = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        let mut first = 0;
        while first < n {
            let count = (n - first).min(LOG_BLOCK);
            // The coordinates from column 2 on, one column past them left alone.
            let mut coords = vec![f64::NAN; count * stride];
            m.log_coords_rows_into(&base, &points, first, count, &mut coords, stride, 2);
            for k in 0..count {
                m.log_into(&base, points.get(first + k), &mut one);
                m.to_coords_into(&base, &one, &mut one_coords);
                let row = &coords[k * stride..(k + 1) * stride];
                let got = &row[2..2 + nt];
                assert!(
                    same_bits(got, &one_coords),
                    "{}: coordinates of point {}: {got:?} against {one_coords:?}",
                    m.name(),
                    first + k
                );
                assert!(
                    row[..2].iter().chain(&row[2 + nt..]).all(|v| v.is_nan()),
                    "{}: point {}: wrote outside its coordinates: {row:?}",
                    m.name(),
                    first + k
                );
            }
            first += count;
        }
        // All the points in one call: the same rows.
        let mut all = vec![f64::NAN; n * stride];
        m.log_coords_rows_into(&base, &points, 0, n, &mut all, stride, 2);
        for k in 0..n {
            m.log_into(&base, points.get(k), &mut one);
            m.to_coords_into(&base, &one, &mut one_coords);
            let got = &all[k * stride + 2..k * stride + 2 + nt];
            assert!(
                same_bits(got, &one_coords),
                "{}: all at once, point {k}: {got:?} against {one_coords:?}",
                m.name()
            );
        }
    }
}

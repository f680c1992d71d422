//! Coordinate systems: the worked examples of `tests/fixtures/conventions/points.json`, round trips,
//! invariances and the cases that cannot be represented.

use geomimic::Error;
use geomimic::coords::{Axis, Pose2, Pose3, System};
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use proptest::prelude::*;

use crate::common::{fixture, quat, read_json, transported_frame};

fn as_vec(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[test]
fn points_match_the_worked_examples() {
    let doc = read_json(&fixture("conventions/points.json"));
    let poses = doc["poses"].as_array().expect("poses");
    assert_eq!(poses.len(), 4);
    let mut checked = 0;
    for pose in poses {
        let p = as_vec(&pose["position"]);
        let q = as_vec(&pose["orientation_wxyz"]);
        let pose3 = Pose3 {
            position: Vector3::new(p[0], p[1], p[2]),
            orientation: quat(q[0], q[1], q[2], q[3]),
        };
        for (name, factors) in pose["systems"].as_object().expect("systems") {
            let system: System = name.parse().expect("known system");
            let point = system.encode3(&pose3).expect("representable");
            let expected: Vec<(String, Vec<f64>)> = factors
                .as_array()
                .expect("factors")
                .iter()
                .map(|f| {
                    (
                        f["factor"].as_str().expect("kind").to_string(),
                        as_vec(&f["value"]),
                    )
                })
                .collect();
            let mut at = 0;
            for (kind, value) in &expected {
                let got = &point[at..at + value.len()];
                // q and -q are one rotation.
                let sign = if kind == "Q"
                    && got.iter().zip(value).map(|(a, b)| a * b).sum::<f64>() < 0.0
                {
                    -1.0
                } else {
                    1.0
                };
                for (g, e) in got.iter().zip(value) {
                    assert!(
                        (sign * g - e).abs() < 1e-12,
                        "{name} {kind}: got {got:?}, expected {value:?} (pose {p:?})"
                    );
                }
                at += value.len();
            }
            assert_eq!(at, point.len(), "{name}: factor lengths");
            checked += 1;
        }
    }
    assert_eq!(checked, 20);
}

fn pose_strategy() -> impl Strategy<Value = Pose3> {
    (
        prop::array::uniform3(-1.0..1.0f64),
        prop::array::uniform3(-3.2..3.2f64),
    )
        .prop_map(|(p, r)| Pose3 {
            position: Vector3::from(p),
            orientation: UnitQuaternion::from_scaled_axis(Vector3::from(r)),
        })
}

fn same_rotation(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, tol: f64) -> bool {
    a.angle_to(b) < tol
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn three_d_round_trips(pose in pose_strategy()) {
        for system in System::candidates(geomimic::coords::Dimension::Spatial) {
            let p = &pose.position;
            // Stay away from the axes, the origin and the antipode.
            let far = match system {
                System::Cylindrical(a) => {
                    let i = a.index();
                    p[(i + 1) % 3].hypot(p[(i + 2) % 3]) > 1e-3
                }
                System::Spherical => p.norm() > 1e-3 && (p / p.norm() + Vector3::z()).norm() > 1e-3,
                _ => true,
            };
            if !far { continue; }
            let point = system.encode3(&pose).expect("representable");
            prop_assert!(point.iter().all(|v| v.is_finite()));
            let back = system.decode3(&point).expect("decodable");
            prop_assert!((back.position - pose.position).norm() < 1e-12, "{system}: {back:?} vs {pose:?}");
            prop_assert!(same_rotation(&back.orientation, &pose.orientation, 1e-7), "{system}");
        }
    }

    #[test]
    fn two_d_round_trips(x in -1.0..1.0f64, y in -1.0..1.0f64, h in -3.1..3.1f64) {
        prop_assume!(x.hypot(y) > 1e-3);
        let pose = Pose2 { position: Vector2::new(x, y), heading: h };
        for system in System::candidates(geomimic::coords::Dimension::Planar) {
            let back = system.decode2(&system.encode2(&pose).expect("representable")).expect("decodable");
            prop_assert!((back.position - pose.position).norm() < 1e-12);
            let dh = (back.heading - h).sin().abs() + (1.0 - (back.heading - h).cos());
            prop_assert!(dh < 1e-12, "{system}: {} vs {h}", back.heading);
        }
        // Polar: r, I and the heading relative to theta.
        let point = System::Polar.encode2(&pose).expect("representable");
        let theta = y.atan2(x);
        prop_assert!((point[0] - x.hypot(y)).abs() < 1e-15);
        prop_assert!((point[3] - (h - theta).cos()).abs() < 1e-12);
        prop_assert!((point[4] - (h - theta).sin()).abs() < 1e-12);
    }

    #[test]
    fn rotating_about_z_changes_only_the_angle(pose in pose_strategy(), phi in -3.1..3.1f64) {
        prop_assume!(pose.position.xy().norm() > 1e-3);
        let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), phi);
        let turned = Pose3 { position: rz * pose.position, orientation: rz * pose.orientation };
        let s = System::Cylindrical(Axis::Z);
        let a = s.encode3(&pose).expect("representable");
        let b = s.encode3(&turned).expect("representable");
        // r and h unchanged.
        prop_assert!((a[0] - b[0]).abs() < 1e-12);
        prop_assert!((a[3] - b[3]).abs() < 1e-12);
        // I rotated by phi.
        let (c, sn) = (phi.cos(), phi.sin());
        prop_assert!((b[1] - (c * a[1] - sn * a[2])).abs() < 1e-12);
        prop_assert!((b[2] - (sn * a[1] + c * a[2])).abs() < 1e-12);
        // The local orientation is the same rotation.
        let qa = quat(a[4], a[5], a[6], a[7]);
        let qb = quat(b[4], b[5], b[6], b[7]);
        prop_assert!(same_rotation(&qa, &qb, 1e-7));
    }

    #[test]
    fn cylindrical_z_frame_is_a_rotation_by_theta(x in -1.0..1.0f64, y in -1.0..1.0f64, z in -1.0..1.0f64) {
        prop_assume!(x.hypot(y) > 1e-6);
        let f = System::Cylindrical(Axis::Z).local_frame(&Vector3::new(x, y, z)).expect("frame");
        let expected = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), y.atan2(x));
        prop_assert!(same_rotation(&f, &expected, 1e-7));
        // Its x axis points away from the axis.
        let ex = f * Vector3::x();
        prop_assert!((ex - Vector3::new(x, y, 0.0).normalize()).norm() < 1e-12);
    }

    #[test]
    fn spherical_frame_maps_ez_to_the_direction(p in prop::array::uniform3(-1.0..1.0f64)) {
        let p = Vector3::from(p);
        prop_assume!(p.norm() > 1e-3 && (p / p.norm() + Vector3::z()).norm() > 1e-3);
        let f = System::Spherical.local_frame(&p).expect("frame");
        let i = p / p.norm();
        prop_assert!((f * Vector3::z() - i).norm() < 1e-12);
        // It is the minimal rotation (about e_z x I), as nalgebra builds it independently.
        prop_assert!(same_rotation(&f, &transported_frame(&i), 1e-7));
        // Vectors orthogonal to both e_z and I are fixed.
        let axis = Vector3::z().cross(&i);
        if axis.norm() > 1e-6 {
            prop_assert!((f * axis - axis).norm() < 1e-12);
        }
    }
}

#[test]
fn unrepresentable_poses_give_typed_errors() {
    let q = UnitQuaternion::identity();
    let at = |x: f64, y: f64, z: f64| Pose3 {
        position: Vector3::new(x, y, z),
        orientation: q,
    };
    let cases = [
        (System::Cylindrical(Axis::Z), at(0.0, 0.0, 0.3), "z axis"),
        (
            System::Cylindrical(Axis::Z),
            at(1e-10, -1e-10, 0.3),
            "z axis",
        ),
        (System::Cylindrical(Axis::X), at(0.4, 0.0, 0.0), "x axis"),
        (System::Cylindrical(Axis::Y), at(0.0, 0.2, 0.0), "y axis"),
        (System::Spherical, at(0.0, 0.0, 0.0), "origin"),
        (System::Spherical, at(0.0, 0.0, -0.2), "antipode"),
        (System::Spherical, at(1e-12, 0.0, -0.2), "antipode"),
    ];
    for (system, pose, what) in cases {
        match system.encode3(&pose) {
            Err(Error::Unrepresentable { system: s, reason }) => {
                assert_eq!(s, system.name());
                assert!(reason.contains(what), "{system}: {reason}");
            }
            other => panic!(
                "{system} at {:?}: expected an error, got {other:?}",
                pose.position
            ),
        }
    }
    // Just outside the thresholds everything is finite.
    for pose in [at(2e-9, 0.0, 0.3), at(0.0, 3e-9, -0.2)] {
        let point = System::Cylindrical(Axis::Z)
            .encode3(&pose)
            .expect("representable");
        assert!(point.iter().all(|v| v.is_finite()));
    }
    let near_antipode = at(1e-6, 0.0, -0.2);
    let point = System::Spherical
        .encode3(&near_antipode)
        .expect("representable");
    assert!(point.iter().all(|v| v.is_finite()));
    let back = System::Spherical.decode3(&point).expect("decodable");
    assert!((back.position - near_antipode.position).norm() < 1e-12);
    assert!(back.orientation.angle_to(&q) < 1e-6);

    let origin = Pose2 {
        position: Vector2::new(0.0, 0.0),
        heading: 0.3,
    };
    assert!(matches!(
        System::Polar.encode2(&origin),
        Err(Error::Unrepresentable {
            system: "polar",
            ..
        })
    ));
}

#[test]
fn systems_apply_to_their_dimension_only() {
    let pose = Pose2 {
        position: Vector2::new(0.1, 0.2),
        heading: 0.0,
    };
    assert!(matches!(
        System::Spherical.encode2(&pose),
        Err(Error::WrongDimension {
            system: "spherical",
            dimension: 2
        })
    ));
    assert!(matches!(
        System::Polar.encode3(&Pose3 {
            position: Vector3::new(0.1, 0.2, 0.3),
            orientation: UnitQuaternion::identity()
        }),
        Err(Error::WrongDimension {
            system: "polar",
            dimension: 3
        })
    ));
    assert!(matches!(
        "cylindrical-w".parse::<System>(),
        Err(geomimic::Error::UnknownSystem { .. })
    ));
    for s in System::candidates(geomimic::coords::Dimension::Spatial)
        .iter()
        .chain(System::candidates(geomimic::coords::Dimension::Planar))
    {
        assert_eq!(s.name().parse::<System>().expect("round trip"), *s);
    }
}

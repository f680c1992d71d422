//! Kinematics: the built-in Panda and the reference URDF against pinocchio's values
//! (`tests/fixtures/panda/fk_reference.json`), the Jacobian against central finite differences, and
//! the errors.

use geomimic::Error;
use geomimic::error::RobotError;
use geomimic::robot::{Chain, Robot};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

use crate::common::{Rng, fixture, read_json};

const FRAMES: [&str; 3] = ["panda_link8", "panda_hand", "panda_hand_tcp"];

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn robots() -> Vec<(&'static str, Robot)> {
    vec![
        ("built-in", Robot::panda().expect("built-in panda")),
        (
            "reference",
            Robot::from_urdf_file(&fixture("panda/panda.urdf")).expect("reference urdf"),
        ),
    ]
}

#[test]
fn both_pandas_reproduce_pinocchio() {
    let doc = read_json(&fixture("panda/fk_reference.json"));
    let configs = doc["configurations"].as_array().expect("configurations");
    assert_eq!(configs.len(), 5);
    for (label, robot) in robots() {
        for frame in FRAMES {
            let chain = robot.chain(frame).expect("chain");
            assert_eq!(chain.dof(), 7, "{label} {frame}");
            for c in configs {
                let q = floats(&c["q"]);
                let f = &c["frames"][frame];
                let s = chain.forward(&q, true).expect("fk");
                let p = floats(&f["position"]);
                for i in 0..3 {
                    assert!(
                        (s.position[i] - p[i]).abs() < 1e-9,
                        "{label} {frame} position"
                    );
                }
                let r = floats(&f["rotation_row_major"]);
                for i in 0..3 {
                    for j in 0..3 {
                        assert!(
                            (s.rotation[(i, j)] - r[3 * i + j]).abs() < 1e-9,
                            "{label} {frame} R"
                        );
                    }
                }
                let quat = floats(&f["quaternion_wxyz"]);
                let o = s.orientation();
                let got = [o.w, o.i, o.j, o.k];
                let sign = if got.iter().zip(&quat).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                    -1.0
                } else {
                    1.0
                };
                for i in 0..4 {
                    assert!(
                        (sign * got[i] - quat[i]).abs() < 1e-9,
                        "{label} {frame} q {got:?} vs {quat:?}"
                    );
                }
                let jac = floats(&f["jacobian_local_world_aligned_row_major"]);
                let j = s.jacobian.expect("jacobian");
                for row in 0..6 {
                    for col in 0..7 {
                        assert!(
                            (j[(row, col)] - jac[7 * row + col]).abs() < 1e-9,
                            "{label} {frame} J[{row},{col}]"
                        );
                    }
                }
            }
        }
    }
}

/// The rotation vector of `R` (world frame), `log(R)^vee`.
fn rotation_vector(r: &Matrix3<f64>) -> nalgebra::Vector3<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)).scaled_axis()
}

fn finite_difference_jacobian(chain: &Chain, q: &[f64], h: f64) -> nalgebra::Matrix6xX<f64> {
    let mut j = nalgebra::Matrix6xX::zeros(chain.dof());
    for i in 0..chain.dof() {
        let mut qp = q.to_vec();
        let mut qm = q.to_vec();
        qp[i] += h;
        qm[i] -= h;
        let sp = chain.forward_unchecked(&qp, false);
        let sm = chain.forward_unchecked(&qm, false);
        let lin = (sp.position - sm.position) / (2.0 * h);
        // Angular velocity in world axes: log(R(q+h) R(q-h)^T) / 2h.
        let ang = rotation_vector(&(sp.rotation * sm.rotation.transpose())) / (2.0 * h);
        for k in 0..3 {
            j[(k, i)] = lin[k];
            j[(k + 3, i)] = ang[k];
        }
    }
    j
}

#[test]
fn jacobian_matches_central_differences() {
    let mut rng = Rng::new(42);
    for (label, robot) in robots() {
        let chain = robot.chain("panda_hand_tcp").expect("chain");
        for _ in 0..20 {
            let q: Vec<f64> = chain
                .joints
                .iter()
                .map(|j| rng.uniform(j.bounds().0 + 1e-3, j.bounds().1 - 1e-3))
                .collect();
            let j = chain
                .forward(&q, true)
                .expect("fk")
                .jacobian
                .expect("jacobian");
            let fd = finite_difference_jacobian(&chain, &q, 1e-6);
            let err = (j - &fd).abs().max();
            assert!(err < 1e-8, "{label}: max |J - J_fd| = {err}");
        }
    }
}

#[test]
fn bad_joint_vectors_name_the_joint() {
    let robot = Robot::panda().expect("panda");
    let chain = robot.chain("panda_hand").expect("chain");
    match chain.forward(&[0.0; 6], false) {
        Err(Error::Robot(RobotError::JointCount {
            expected: 7,
            got: 6,
            joints,
        })) => {
            assert!(joints.contains("panda_joint7"))
        }
        other => panic!("expected a count error, got {other:?}"),
    }
    // Joint 4's limits are [-3.0718, -0.0698]: 0 is outside.
    let q = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    match chain.forward(&q, false) {
        Err(Error::Robot(RobotError::JointOutOfLimit { joint, q, lo, hi })) => {
            assert_eq!(joint, "panda_joint4");
            assert_eq!(q, 0.0);
            assert_eq!((lo, hi), (-3.0718, -0.0698));
        }
        other => panic!("expected a limit error, got {other:?}"),
    }
    let nan = [0.0, 0.0, 0.0, -1.0, 0.0, f64::NAN, 0.0];
    assert!(
        matches!(chain.forward(&nan, false), Err(Error::Robot(RobotError::JointOutOfLimit { joint, .. })) if joint == "panda_joint6")
    );
    assert!(matches!(
        robot.chain("panda_link9"),
        Err(Error::Robot(RobotError::UnknownFrame { .. }))
    ));
}

#[test]
fn urdf_structure_is_read() {
    let r = Robot::from_urdf_file(&fixture("panda/panda.urdf")).expect("urdf");
    assert_eq!(r.root, "panda_link0");
    assert_eq!(r.default_frame(), "panda_hand_tcp");
    // The mimic finger is treated as fixed: the left finger's chain has 8 joints, the right 7.
    assert_eq!(r.chain("panda_leftfinger").expect("chain").dof(), 8);
    assert_eq!(r.chain("panda_rightfinger").expect("chain").dof(), 7);
    assert!(r.joints.iter().any(|j| j.mimic));
    assert!(matches!(
        Robot::from_urdf_str(
            "<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint></robot>",
            "test"
        ),
        Err(Error::Robot(RobotError::UnsupportedRobot { .. }))
    ));
    assert!(matches!(
        Robot::from_urdf_str("not xml", "test"),
        Err(Error::Robot(RobotError::Urdf { .. }))
    ));
}

/// Joint kinds as the URDF gives them: the kind carries its unit axis, a revolute or prismatic
/// joint its limits, a continuous one none (`k`'s model); values outside are refused, a
/// continuous joint takes any finite value.
#[test]
fn joint_kinds_carry_their_axis_and_limits() {
    use geomimic::robot::JointKind;
    let urdf = r#"<robot name="kinds">
  <link name="base"/><link name="a"/><link name="b"/><link name="tip"/>
  <joint name="turn" type="continuous"><parent link="base"/><child link="a"/>
    <axis xyz="0 0 2"/></joint>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
    <axis xyz="3 0 4"/><limit lower="-0.1" upper="0.25" effort="1" velocity="0.5"/></joint>
  <joint name="tip" type="fixed"><parent link="b"/><child link="tip"/></joint>
</robot>"#;
    let robot = Robot::from_urdf_str(urdf, "kinds.urdf").expect("urdf");
    let [turn, slide, tip] = [&robot.joints[0], &robot.joints[1], &robot.joints[2]];
    let axis = |j: &geomimic::robot::Joint| j.kind.axis().map(|a| a.into_inner());
    assert!(matches!(turn.kind, JointKind::Rotational { .. }));
    assert_eq!(axis(turn), Some(nalgebra::Vector3::z()));
    assert_eq!(
        (turn.limits.clone(), turn.urdf_type()),
        (None, "continuous")
    );
    assert!(matches!(slide.kind, JointKind::Linear { .. }));
    // (3, 0, 4) / 5.
    assert_eq!(axis(slide), Some(nalgebra::Vector3::new(0.6, 0.0, 0.8)));
    assert_eq!(
        (slide.limits.clone(), slide.urdf_type()),
        (Some(-0.1..0.25), "prismatic")
    );
    assert_eq!(
        (tip.kind, tip.urdf_type(), axis(tip)),
        (JointKind::Fixed, "fixed", None)
    );
    let chain = robot.chain("tip").expect("chain");
    assert!(chain.check(&[100.0, 0.25]).is_ok());
    assert!(matches!(
        chain.check(&[0.0, 0.3]),
        Err(Error::Robot(RobotError::JointOutOfLimit { ref joint, lo, hi, .. }))
            if joint == "slide" && (lo, hi) == (-0.1, 0.25)
    ));
    // The slide moves the tip along its unit axis by q.
    let p = chain.forward(&[0.0, 0.2], false).expect("fk").position;
    assert!(
        (p - nalgebra::Vector3::new(0.12, 0.0, 0.16)).norm() < 1e-15,
        "{p}"
    );
}

/// A chain whose joints turn about x, y and -z (the general Rodrigues path and the `-z` fast
/// path of the forward kinematics), against the product of hand-written rotation matrices,
/// and its Jacobian against central differences.
#[test]
fn joints_about_any_axis_follow_the_closed_form() {
    let urdf = r#"<robot name="axes">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/><link name="tip"/>
  <joint name="jx" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.2"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="jy" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="jz" type="revolute"><parent link="b"/><child link="c"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 0 -1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="fixed_tip" type="fixed"><parent link="c"/><child link="tip"/>
    <origin xyz="0.3 0.05 0"/></joint>
</robot>"#;
    let robot = Robot::from_urdf_str(urdf, "axes.urdf").expect("urdf");
    let chain = robot.chain("tip").expect("chain");
    let rx = |a: f64| Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos());
    let ry = |a: f64| Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos());
    let rz = |a: f64| Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0);
    let v = nalgebra::Vector3::new;
    let mut rng = Rng::new(7);
    for _ in 0..10 {
        let q = [
            rng.uniform(-3.0, 3.0),
            rng.uniform(-3.0, 3.0),
            rng.uniform(-3.0, 3.0),
        ];
        let (r1, r2, r3) = (
            rx(q[0]),
            rx(q[0]) * ry(q[1]),
            rx(q[0]) * ry(q[1]) * rz(-q[2]),
        );
        let p = v(0.0, 0.0, 0.2)
            + r1 * v(0.0, 0.0, 0.5)
            + r2 * v(0.1, 0.0, 0.0)
            + r3 * v(0.3, 0.05, 0.0);
        let s = chain.forward(&q, true).expect("fk");
        assert!(
            (s.position - p).norm() < 1e-12,
            "{q:?}: {} vs {p}",
            s.position
        );
        assert!((s.rotation - r3).abs().max() < 1e-12);
        let fd = finite_difference_jacobian(&chain, &q, 1e-6);
        let err = (s.jacobian.expect("jacobian") - fd).abs().max();
        assert!(err < 1e-8, "max |J - J_fd| = {err}");
    }
}

/// Errors of other libraries keep them as their source.
#[test]
fn a_malformed_urdf_keeps_the_parser_error_as_source() {
    let e = Robot::from_urdf_str("<robot name=\"x\"><link></robot>", "bad.urdf").unwrap_err();
    assert!(matches!(e, Error::Robot(RobotError::Urdf { .. })), "{e}");
    let source = std::error::Error::source(&e).expect("source");
    assert!(
        source.downcast_ref::<urdf_rs::UrdfError>().is_some(),
        "{source}"
    );
    assert!(e.to_string().starts_with("bad.urdf: invalid URDF"), "{e}");
}

//! Inverse kinematics, the trials' placements (DESIGN "Trials and success": upright, home,
//! workspace), the impedance's speed limits and the hand-over between systems.

use geomimic::Error;
use geomimic::control::{
    IkSettings, IkStatus, ImpedanceSettings, TrackingSettings, frame_pose, impedance_offset_limits,
    inverse_kinematics,
};
use geomimic::coords::Pose3;
use geomimic::error::SettingsError;
use geomimic::object::Shape;
use geomimic::replay::protocol::yaw_of;
use geomimic::replay::{PLACEMENT_BOX, Placement, StartSampler, place_trial};
use geomimic::rng::Rng;
use geomimic::robot::{PANDA_HOME, Robot};
use nalgebra::{UnitQuaternion, Vector3};

/// The Panda, the bundled chips can's skill, its shape and its start sampler.
fn can_trials() -> (
    geomimic::robot::Chain,
    &'static geomimic::skill::Skill,
    Shape,
    StartSampler,
) {
    let skill = crate::common::chips_can_skill();
    let shape = Shape::from_spec(&skill.object).expect("shape");
    let sampler = StartSampler::new(skill, shape).expect("sampler");
    (panda(), skill, shape, sampler)
}

fn panda() -> geomimic::robot::Chain {
    let robot = Robot::panda().expect("panda");
    robot.chain(robot.default_frame()).expect("chain")
}

/// A round trip: the pose of a configuration drawn near home, solved for from home, is reached
/// within the tolerances, and the configuration found has that pose (FK of the answer).
#[test]
fn inverse_kinematics_reaches_the_pose_of_a_drawn_configuration() {
    let chain = panda();
    let mut rng = Rng::new(11);
    let settings = IkSettings::default();
    for _ in 0..40 {
        let q: Vec<f64> = PANDA_HOME
            .iter()
            .zip(&chain.joints)
            .map(|(h, j)| {
                (h + rng.uniform(-0.6, 0.6)).clamp(j.bounds().0 + 0.05, j.bounds().1 - 0.05)
            })
            .collect();
        let target = frame_pose(&chain, &q);
        let ik = inverse_kinematics(&chain, &target, &PANDA_HOME, &settings);
        assert_eq!(ik.status, IkStatus::Converged, "{q:?}: {ik:?}");
        let got = frame_pose(&chain, &ik.q);
        assert!((got.position - target.position).norm() <= settings.position_tolerance);
        assert!(got.orientation.angle_to(&target.orientation) <= settings.rotation_tolerance);
        chain.check(&ik.q).expect("within the limits");
    }
    // Two metres away: out of reach, said by the status, never a NaN.
    let far = Pose3 {
        position: Vector3::new(2.0, 0.0, 0.5),
        orientation: UnitQuaternion::identity(),
    };
    let ik = inverse_kinematics(&chain, &far, &PANDA_HOME, &settings);
    assert_eq!(ik.status, IkStatus::MaxIterations);
    assert!(ik.position_error > 1.0 && ik.q.iter().all(|v| v.is_finite()));
}

/// The yaw of a tilted rotation is its twist about z: `Rz(a) Rx(b)` has yaw `a`, whatever `b`
/// (below pi/2).
#[test]
fn the_yaw_of_a_rotation_is_its_twist_about_z() {
    for (a, b) in [(0.3, 0.0), (-2.5, 0.7), (3.0, -1.2), (1.0, 1.5)] {
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), b);
        assert!((yaw_of(&q) - a).abs() < 1e-12, "{a} {b}: {}", yaw_of(&q));
    }
}

/// The speed limits on the arm, in the impedance's terms: `v_max Kv / Kp` with the paper's
/// gains, by hand: `Kv = sqrt(2 Kp) / 2`, so `1.7 sqrt(2400) / 2 / 1200` m and
/// `2.5 sqrt(200) / 2 / 100` rad.
#[test]
fn the_command_offset_limits_follow_from_the_impedance_gains() {
    let [lin, ang] =
        impedance_offset_limits(&TrackingSettings::default(), &ImpedanceSettings::default());
    assert!((lin - 1.7 * 2400f64.sqrt() / 2.0 / 1200.0).abs() < 1e-15);
    assert!((ang - 2.5 * 200f64.sqrt() / 2.0 / 100.0).abs() < 1e-15);
    assert!((ang - 0.1768).abs() < 1e-4);
}

/// Upright placements: the object's z is the world's, it stands in the box, the side of the
/// drawn start faces the robot's home pose within 0.3 rad, the robot's first configuration
/// reaches the drawn start (within DESIGN's 1 mm and 0.01 rad), the recorded start is that
/// configuration's FK in the object frame exactly, and every demonstrated end pose is in reach
/// from it.
#[test]
fn upright_placements_stand_in_reach_and_start_at_the_drawn_start() {
    let (chain, skill, _, sampler) = can_trials();
    let home_pose = frame_pose(&chain, &PANDA_HOME);
    let mut redraws = 0;
    let mut first_kept = 0;
    for k in 0..20 {
        let mut rng = Rng::new(500 + k);
        let drawn = sampler.draw(&mut rng.clone()).expect("draw");
        let t = place_trial(
            Placement::Upright,
            &sampler,
            &skill.end_poses,
            &chain,
            &PANDA_HOME,
            &mut rng,
        )
        .expect("placement");
        redraws += t.placement_redraws;
        let wo = t.world_t_object;
        let z = wo.orientation * Vector3::z();
        assert!((z - Vector3::z()).norm() < 1e-12, "{z:?}");
        for (i, [lo, hi]) in PLACEMENT_BOX.iter().enumerate() {
            assert!((*lo..=*hi).contains(&wo.position[i]), "{:?}", wo.position);
        }
        // The side the start lies on faces the home pose, within the 0.3 rad spread: the
        // start's horizontal direction from the axis, in the world, against the direction
        // from the object to the home pose.
        let s =
            wo.orientation * Vector3::new(t.start.pose.position.x, t.start.pose.position.y, 0.0);
        let h = home_pose.position - wo.position;
        let dyaw = (h.y.atan2(h.x) - s.y.atan2(s.x) + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        assert!(dyaw.abs() <= 0.3 + 1e-9, "{dyaw}");
        // The robot starts where the drawn start is (the first draw, when it was kept).
        let fk = frame_pose(&chain, &t.q);
        if t.placement_redraws == 0 {
            first_kept += 1;
            let want = wo.compose(&drawn.pose);
            assert!((fk.position - want.position).norm() < 1e-3);
            assert!(fk.orientation.angle_to(&want.orientation) < 0.01);
        }
        let recorded = wo.inverse().compose(&fk);
        assert_eq!(t.start.pose, recorded);
        chain.check(&t.q).expect("within the limits");
        // Every end pose is in reach from the start configuration or from home (or the same
        // grasp turned by pi about the approach axis).
        for g in &skill.end_poses {
            let w = wo.compose(g);
            let flipped = Pose3 {
                position: w.position,
                orientation: w.orientation
                    * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
            };
            let ok = [w, flipped].iter().any(|p| {
                [&t.q[..], &PANDA_HOME[..]].iter().any(|q0| {
                    inverse_kinematics(&chain, p, q0, &IkSettings::default()).status
                        == IkStatus::Converged
                })
            });
            assert!(ok, "end pose out of reach: {w:?}");
        }
    }
    // The can's ends surround it: many draws are out of reach and drawn again, and counted;
    // some first draws are kept (their IK start is checked against the draw above).
    assert!(redraws > 0, "{redraws}");
    assert!(first_kept > 0, "{first_kept} of 20");
}

/// The home placement is the earlier convention (the robot at home, the object at
/// `FK(home) start^-1`), and the workspace placement starts the robot at home with the object
/// upright at any yaw.
#[test]
fn home_and_workspace_placements_start_the_robot_at_home() {
    let (chain, skill, shape, sampler) = can_trials();
    let home_pose = frame_pose(&chain, &PANDA_HOME);
    let mut rng = Rng::new(3);
    let drawn = sampler.draw(&mut rng.clone()).expect("draw");
    let t = place_trial(
        Placement::Home,
        &sampler,
        &skill.end_poses,
        &chain,
        &PANDA_HOME,
        &mut rng,
    )
    .expect("home");
    assert_eq!(t.q, PANDA_HOME.to_vec());
    assert_eq!(t.placement_redraws, 0);
    let p = t.world_t_object.compose(&drawn.pose);
    assert!((p.position - home_pose.position).norm() < 1e-12);
    let mut yaws = Vec::new();
    for k in 0..10 {
        let t = place_trial(
            Placement::Workspace,
            &sampler,
            &skill.end_poses,
            &chain,
            &PANDA_HOME,
            &mut Rng::new(k),
        )
        .expect("workspace");
        assert_eq!(t.q, PANDA_HOME.to_vec());
        let z = t.world_t_object.orientation * Vector3::z();
        assert!((z - Vector3::z()).norm() < 1e-12);
        // The start is the home pose in the object frame, clear of the can.
        let back = t.world_t_object.compose(&t.start.pose);
        assert!((back.position - home_pose.position).norm() < 1e-12);
        assert!(
            shape
                .signed_distance(&t.start.pose.position)
                .expect("distance")
                >= 0.02
        );
        yaws.push(yaw_of(&t.world_t_object.orientation));
    }
    // Uniform yaw: spread over more than a half turn in ten draws.
    let spread = yaws.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - yaws.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(spread > std::f64::consts::PI, "{yaws:?}");
}

/// `--placement` and the settings name the placements; anything else is refused with the
/// names it knows.
#[test]
fn placements_parse_by_name() {
    for p in [Placement::Upright, Placement::Home, Placement::Workspace] {
        assert_eq!(p.name().parse::<Placement>().expect("parse"), p);
    }
    let e = "tilted".parse::<Placement>().unwrap_err();
    assert!(
        matches!(
            &e,
            Error::Settings(SettingsError::Invalid {
                field: "placement",
                ..
            })
        ),
        "{e}"
    );
    assert_eq!(Placement::default(), Placement::Upright);
}

//! Success criteria of the replay trials: the symmetries, the signed distances, the opening of a
//! hinge and the order of the criteria, against hand calculations.

use geomimic::coords::Pose3;
use geomimic::object::Shape;
use geomimic::object::{Hinge, ObjectSpec};
use geomimic::replay::{Symmetry, TrialPath, check_opening, judge, match_final_pose};
use nalgebra::{UnitQuaternion, Vector3};

fn pose(p: [f64; 3], q: UnitQuaternion<f64>) -> Pose3 {
    Pose3 {
        position: Vector3::from(p),
        orientation: q,
    }
}

fn rz(a: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
}

fn rx(a: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a)
}

/// A grasp from the side: the gripper's approach axis z towards -x.
fn side_grasp() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2)
}

#[test]
fn signed_distances_follow_the_closed_forms() {
    let can: ObjectSpec = "cylinder:radius=0.04,height=0.2".parse().expect("spec");
    let s = Shape::from_spec(&can).expect("shape");
    let d = |p: [f64; 3]| s.signed_distance(&Vector3::from(p)).expect("distance");
    // Beside the wall, above the cap, past the rim (3-4-5), inside.
    assert!((d([0.1, 0.0, 0.0]) - 0.06).abs() < 1e-12);
    assert!((d([0.0, 0.0, 0.15]) - 0.05).abs() < 1e-12);
    assert!((d([0.07, 0.0, 0.14]) - 0.05).abs() < 1e-12);
    assert!((d([0.0, 0.03, 0.0]) + 0.01).abs() < 1e-12);
    let b: ObjectSpec = "box:x=0.3,y=0.2,z=0.1".parse().expect("spec");
    let s = Shape::from_spec(&b).expect("shape");
    let d = |p: [f64; 3]| s.signed_distance(&Vector3::from(p)).expect("distance");
    assert!((d([0.25, 0.0, 0.0]) - 0.1).abs() < 1e-12);
    assert!((d([0.18, 0.14, 0.0]) - 0.05).abs() < 1e-12);
    assert!((d([0.0, 0.0, 0.0]) + 0.05).abs() < 1e-12);
    let ball: ObjectSpec = "sphere:radius=0.05".parse().expect("spec");
    let s = Shape::from_spec(&ball).expect("shape");
    assert!(
        (s.signed_distance(&Vector3::new(0.0, 0.06, 0.08))
            .expect("d")
            - 0.05)
            .abs()
            < 1e-12
    );
    // A missing dimension names itself.
    let bad: ObjectSpec = "cylinder:radius=0.04".parse().expect("spec");
    let e = Shape::from_spec(&bad).unwrap_err().to_string();
    assert!(e.contains("height"), "{e}");
}

#[test]
fn a_cylinder_grasp_matches_from_any_side_and_flipped() {
    let can: ObjectSpec = "cylinder:radius=0.04,height=0.2".parse().expect("spec");
    let goal = pose([0.06, 0.0, 0.02], side_grasp());
    let goals = [goal];
    let sym = Symmetry::of(&can, geomimic::coords::Dimension::Spatial, &goals).expect("symmetry");
    assert_eq!(sym, Symmetry::AboutZ);
    // Turned 2 rad about the can's axis: the same grasp.
    let r = rz(2.0);
    let f = pose((r * goal.position).into(), r * goal.orientation);
    let m = match_final_pose(&sym, &f, &goals).expect("match");
    assert!(
        m.position_error_m < 1e-6 && m.orientation_error_deg < 1e-3,
        "{m:?}"
    );
    // Turned by pi about its own approach axis: the same grasp of a parallel gripper.
    let f2 = pose(f.position.into(), f.orientation * rz(std::f64::consts::PI));
    let m = match_final_pose(&sym, &f2, &goals).expect("match");
    assert!(m.meets() && m.flipped, "{m:?}");
    // Tilted by 20 degrees about the gripper's y (its x is the can's axis here, a symmetry):
    // `Rx(theta)^-1 Ry(20 deg)` turns by at least 20 degrees, at theta = 0.
    let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 20f64.to_radians());
    let f3 = pose(f.position.into(), f.orientation * ry);
    let m = match_final_pose(&sym, &f3, &goals).expect("match");
    assert!((m.orientation_error_deg - 20.0).abs() < 1e-3, "{m:?}");
    assert!(!m.meets());
    // 2 cm higher up the can: 2 cm off.
    let f4 = pose([f.position.x, f.position.y, 0.04], f.orientation);
    let m = match_final_pose(&sym, &f4, &goals).expect("match");
    assert!((m.position_error_m - 0.02).abs() < 1e-6, "{m:?}");
}

#[test]
fn a_sphere_grasp_compares_the_centre_in_the_gripper_frame() {
    let ball: ObjectSpec = "sphere:radius=0.035".parse().expect("spec");
    let goal = pose([0.1, 0.0, 0.0], side_grasp());
    let goals = [goal];
    let sym = Symmetry::of(&ball, geomimic::coords::Dimension::Spatial, &goals).expect("symmetry");
    assert_eq!(sym, Symmetry::AboutCentre);
    // Any rotation about the centre, applied to the whole pose.
    let r = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -1.1, 0.7));
    let f = pose((r * goal.position).into(), r * goal.orientation);
    let m = match_final_pose(&sym, &f, &goals).expect("match");
    assert!(
        m.position_error_m < 1e-12 && m.orientation_error_deg < 1e-6,
        "{m:?}"
    );
    // 3 cm further out along the same line: 3 cm off, aligned.
    let f2 = pose(
        (r * Vector3::new(0.13, 0.0, 0.0)).into(),
        r * goal.orientation,
    );
    let m = match_final_pose(&sym, &f2, &goals).expect("match");
    assert!((m.position_error_m - 0.03).abs() < 1e-12, "{m:?}");
    assert!(m.orientation_error_deg < 1e-6);
    // The gripper turned 30 degrees about its x: the centre seen 30 degrees off its z.
    let f3 = pose(
        goal.position.into(),
        goal.orientation * rx(30f64.to_radians()),
    );
    let m = match_final_pose(&sym, &f3, &goals).expect("match");
    assert!((m.orientation_error_deg - 30.0).abs() < 1e-9, "{m:?}");
}

#[test]
fn a_box_grasp_slides_on_its_face_and_not_beyond() {
    let b: ObjectSpec = "box:x=0.3,y=0.2,z=0.1".parse().expect("spec");
    // Grasps on the +x face (x = 0.15) from outside.
    let goals = [
        pose([0.17, 0.0, 0.0], side_grasp()),
        pose([0.17, 0.02, 0.01], side_grasp()),
    ];
    let sym = Symmetry::of(&b, geomimic::coords::Dimension::Spatial, &goals).expect("symmetry");
    assert!(matches!(sym, Symmetry::BoxFace { axis: 0, .. }), "{sym:?}");
    // Elsewhere on the face: the same grasp.
    let f = pose([0.17, -0.08, 0.04], side_grasp());
    let m = match_final_pose(&sym, &f, &goals).expect("match");
    assert!(m.position_error_m < 1e-12, "{m:?}");
    // 3 cm beyond the face's edge in y (y = 0.13 > 0.1): 3 cm off.
    let f2 = pose([0.17, 0.13, 0.0], side_grasp());
    let m = match_final_pose(&sym, &f2, &goals).expect("match");
    assert!((m.position_error_m - 0.03).abs() < 1e-12, "{m:?}");
    // 2 cm further from the face: 2 cm off.
    let f3 = pose([0.19, 0.0, 0.0], side_grasp());
    let m = match_final_pose(&sym, &f3, &goals).expect("match");
    assert!((m.position_error_m - 0.02).abs() < 1e-12, "{m:?}");
}

fn lid() -> ObjectSpec {
    let mut spec: ObjectSpec = "box:x=0.3,y=0.25,z=0.15".parse().expect("spec");
    spec.hinge = Some(Hinge {
        axis: [0.0, 1.0, 0.0],
        point: [-0.15, 0.0, 0.075],
        radius: 0.3,
        opening_deg: 90.0,
    });
    spec
}

/// The handle's position on the hinge circle at `angle` (rad) from closed: about +y through
/// the hinge point, starting at the front edge (x = +0.15).
fn on_circle(angle: f64, radius: f64) -> Vector3<f64> {
    let (s, c) = angle.sin_cos();
    // Rotation about -y lifts the +x edge upwards.
    Vector3::new(-0.15 + radius * c, 0.0, 0.075 + radius * s)
}

#[test]
fn a_hinge_opening_is_checked_along_its_circle() {
    let h = lid().hinge.expect("hinge");
    let arc = |to_deg: f64, radius: f64| -> Vec<Vector3<f64>> {
        (0..=100)
            .map(|i| on_circle((to_deg * i as f64 / 100.0).to_radians(), radius))
            .collect()
    };
    // Opened 85 degrees on the circle: 81 needed, reached.
    let o = check_opening(&h, &arc(85.0, 0.3)).expect("opening");
    assert!(o.opened && o.radius_deviation_m < 1e-12, "{o:?}");
    assert!(o.reached_deg >= 81.0 && o.reached_deg <= 85.0 + 1e-9);
    // Only 45 degrees.
    let o = check_opening(&h, &arc(45.0, 0.3)).expect("opening");
    assert!(!o.opened && (o.reached_deg - 45.0).abs() < 1e-9, "{o:?}");
    // An approach from above the lid before the arc does not count: the angle runs from the
    // handle (the first position at the radius), not from where the hand started (here 45
    // degrees up, which would leave 40 of the 81 degrees).
    let mut approach: Vec<Vector3<f64>> = (0..20)
        .map(|i| {
            let t = i as f64 / 20.0;
            on_circle(45f64.to_radians(), 0.5).lerp(&on_circle(0.0, 0.31), t)
        })
        .collect();
    approach.extend(arc(85.0, 0.3));
    let o = check_opening(&h, &approach).expect("opening");
    assert!(o.opened && o.radius_deviation_m <= 0.015, "{o:?}");
    // On a circle 2 cm too small: never at the handle, nothing opened.
    let o = check_opening(&h, &arc(85.0, 0.28)).expect("opening");
    assert!(!o.opened && o.reached_deg == 0.0, "{o:?}");
    assert!((o.radius_deviation_m - 0.02).abs() < 1e-12, "{o:?}");
}

/// The verdict on the lid for `poses` ending with `command`.
fn verdict(poses: &[Pose3], command: Pose3, goals: &[Pose3]) -> geomimic::replay::Verdict {
    let path = TrialPath {
        poses,
        final_command: command,
        limit_violation: None,
    };
    judge(&lid(), geomimic::coords::Dimension::Spatial, goals, &path).expect("verdict")
}

#[test]
fn the_lowest_failed_criterion_is_reported() {
    let goal_q = side_grasp();
    let open = |deg: f64| -> Vec<Pose3> {
        (0..=100)
            .map(|i| Pose3 {
                position: on_circle((deg * i as f64 / 100.0).to_radians(), 0.3),
                orientation: goal_q,
            })
            .collect()
    };
    let good = open(90.0);
    let goals = [*good.last().expect("last")];
    let last = goals[0];
    let v = verdict(&good, last, &goals);
    assert!(v.success, "{v:?}");
    // A final pose slid along the hinge axis (within the lid) is still a match.
    let mut slid = good.clone();
    for p in &mut slid {
        p.position.y += 0.05;
    }
    let v = verdict(&slid, *slid.last().expect("last"), &goals);
    assert!(v.success, "{v:?}");
    // Stopped at 45 degrees: criterion 1 (the final pose) fails first.
    let half = open(45.0);
    let v = verdict(&half, *half.last().expect("last"), &goals);
    assert_eq!(v.failed_criterion, Some(1), "{v:?}");
    // Reached the goal but the path left the circle by 3 cm on the way: criterion 2.
    let mut bent = good.clone();
    for p in bent.iter_mut().take(60).skip(20) {
        p.position.x += 0.03;
    }
    let v = verdict(&bent, last, &goals);
    assert_eq!(v.failed_criterion, Some(2), "{v:?}");
    // A path through the lid (2 cm deep): criterion 3, with the depth.
    let mut through = good.clone();
    through[10].position = Vector3::new(0.0, 0.0, 0.055);
    let v = verdict(&through, last, &goals);
    assert!(
        v.failed_criterion == Some(2) || v.failed_criterion == Some(3),
        "{v:?}"
    );
    assert!((v.min_signed_distance_m.expect("distance") + 0.02).abs() < 1e-12);
    // Everything met but the command is 3 cm away at the end: criterion 4.
    let off = Pose3 {
        position: last.position + Vector3::new(0.0, 0.0, 0.03),
        ..last
    };
    let v = verdict(&good, off, &goals);
    assert_eq!(v.failed_criterion, Some(4), "{v:?}");
    assert!(v.reason.contains("30.0 mm"), "{}", v.reason);
}

#[test]
fn a_planar_grasp_turns_about_the_origin_without_a_flip() {
    let spec: ObjectSpec = "cylinder:radius=0.0375,height=0.23".parse().expect("spec");
    let goal = pose([0.1, 0.0, 0.0], rz(std::f64::consts::PI));
    let goals = [goal];
    let sym = Symmetry::of(&spec, geomimic::coords::Dimension::Planar, &goals).expect("symmetry");
    assert_eq!(sym, Symmetry::Planar);
    let r = rz(-1.3);
    let f = pose((r * goal.position).into(), r * goal.orientation);
    let m = match_final_pose(&sym, &f, &goals).expect("match");
    assert!(m.meets() && !m.flipped, "{m:?}");
    // The heading reversed is not the same planar grasp.
    let f2 = pose(f.position.into(), f.orientation * rz(std::f64::consts::PI));
    let m = match_final_pose(&sym, &f2, &goals).expect("match");
    assert!(!m.meets(), "{m:?}");
}

/// The planar lid (the bundled `planar-box-opening`: a 0.2 m handle turning 100 degrees about
/// the plane's normal through the origin) is judged as an articulated object, not as a planar
/// grasp: the demonstrated arc succeeds; the demonstrated final pose turned about the origin
/// (a planar grasp's symmetry) is another pose (criterion 1, by the chord `2 r sin(a/2)`); a
/// hand that reaches the final pose along the radius, never sweeping the lid, has not opened
/// it (criterion 2). The lid's trials were once judged as planar grasps without criterion 2:
/// a `workspace` plan that held the handle at 157 degrees for the whole trial counted.
#[test]
fn a_planar_lid_must_be_opened_where_it_was_demonstrated() {
    let mut spec: ObjectSpec = "box:x=0.3,y=0.2,z=0.1".parse().expect("spec");
    spec.hinge = Some(Hinge {
        axis: [0.0, 0.0, 1.0],
        point: [0.0, 0.0, 0.0],
        radius: 0.2,
        opening_deg: 100.0,
    });
    // The handle at angle `a` on the circle, the gripper pointing at the hinge.
    let handle = |a: f64, r: f64| {
        pose(
            [r * a.cos(), r * a.sin(), 0.0],
            rz(a + std::f64::consts::PI),
        )
    };
    let open = 100f64.to_radians();
    let goals = [handle(open, 0.2)];
    let planar = geomimic::coords::Dimension::Planar;
    assert_eq!(
        Symmetry::of(&spec, planar, &goals).expect("symmetry"),
        Symmetry::PlanarHinge
    );
    let verdict = |poses: &[Pose3]| {
        let last = *poses.last().expect("last");
        judge(
            &spec,
            planar,
            &goals,
            &TrialPath {
                poses,
                final_command: last,
                limit_violation: None,
            },
        )
        .expect("verdict")
    };
    let arc: Vec<Pose3> = (0..=100)
        .map(|i| handle(open * i as f64 / 100.0, 0.2))
        .collect();
    let v = verdict(&arc);
    assert!(v.success, "{v:?}");
    let opening = v.opening.expect("opening checked");
    assert!(
        (opening.reached_deg - 90.0).abs() < 1.0 + 1e-9,
        "{opening:?}"
    );
    // The same grasp 1 rad further round: 2 (0.2 m) sin(0.5) = 19.2 cm off.
    let turned: Vec<Pose3> = arc
        .iter()
        .map(|p| pose((rz(1.0) * p.position).into(), rz(1.0) * p.orientation))
        .collect();
    let v = verdict(&turned);
    assert_eq!(v.failed_criterion, Some(1), "{v:?}");
    let chord = 2.0 * 0.2 * 0.5f64.sin();
    assert!((v.pose.position_error_m - chord).abs() < 1e-9, "{v:?}");
    // Straight in along the radius to the open handle: at the goal, nothing swept.
    let radial: Vec<Pose3> = (0..=100)
        .map(|i| handle(open, 0.5 - 0.3 * i as f64 / 100.0))
        .collect();
    let v = verdict(&radial);
    assert_eq!(v.failed_criterion, Some(2), "{v:?}");
    assert!(v.opening.expect("opening").reached_deg < 1e-9, "{v:?}");
}

#[test]
fn a_can_grasp_off_the_surface_or_through_the_can_fails() {
    let can: ObjectSpec = "cylinder:radius=0.04,height=0.2".parse().expect("spec");
    let goal = pose([0.06, 0.0, 0.02], side_grasp());
    let goals = [goal];
    // 2 cm further out along the radius: criterion 1 by 2 cm.
    let off = pose([0.08, 0.0, 0.02], side_grasp());
    let path = [pose([0.2, 0.0, 0.02], side_grasp()), off];
    let v = judge(
        &can,
        geomimic::coords::Dimension::Spatial,
        &goals,
        &TrialPath {
            poses: &path,
            final_command: off,
            limit_violation: None,
        },
    )
    .expect("verdict");
    assert_eq!(v.failed_criterion, Some(1), "{v:?}");
    assert!((v.pose.position_error_m - 0.02).abs() < 1e-6, "{v:?}");
    // Ending at the grasp but passing through the can (its axis, 4 cm deep): criterion 3.
    let through = [
        pose([-0.2, 0.0, 0.02], side_grasp()),
        pose([0.0, 0.0, 0.02], side_grasp()),
        goal,
    ];
    let v = judge(
        &can,
        geomimic::coords::Dimension::Spatial,
        &goals,
        &TrialPath {
            poses: &through,
            final_command: goal,
            limit_violation: None,
        },
    )
    .expect("verdict");
    assert_eq!(v.failed_criterion, Some(3), "{v:?}");
    assert!((v.min_signed_distance_m.expect("distance") + 0.04).abs() < 1e-12);
}

/// The lid's handle moved along the chord from closed to open instead of the arc: the distance
/// to the hinge falls to `r cos(45 deg)` half-way, far beyond 1.5 cm.
#[test]
fn a_lid_opened_along_the_chord_fails_the_opening() {
    let h = lid().hinge.expect("hinge");
    let (a, b) = (on_circle(0.0, 0.3), on_circle(90f64.to_radians(), 0.3));
    let chord: Vec<Vector3<f64>> = (0..=100).map(|i| a.lerp(&b, i as f64 / 100.0)).collect();
    let o = check_opening(&h, &chord).expect("opening");
    // Within 1.5 cm of the radius only near its ends: at angle t from an end the chord is
    // `0.3 cos 45 / cos(45 - t)` from the hinge, at least 0.285 m only for t <= 45 -
    // acos(0.3 cos 45 / 0.285) = 3.10 degrees.
    let stretch = 45.0 - (0.3 * 45f64.to_radians().cos() / 0.285).acos().to_degrees();
    assert!((stretch - 3.10).abs() < 0.01);
    assert!(
        !o.opened && o.reached_deg <= stretch && o.reached_deg > 1.5,
        "{o:?}"
    );
    // It strays by the sagitta at its midpoint (sample 50).
    let expected = 0.3 - 0.3 * 45f64.to_radians().cos();
    assert!((o.radius_deviation_m - expected).abs() < 1e-12, "{o:?}");
}

mod protocol {
    use geomimic::control::frame_pose;
    use geomimic::coords::{Pose3, System};
    use geomimic::manifold::Manifold;
    use geomimic::object::Shape;
    use geomimic::replay::{StartSampler, place_object};
    use geomimic::rng::Rng;
    use geomimic::robot::PANDA_HOME;
    use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

    #[test]
    fn the_object_is_placed_so_that_home_is_the_start() {
        let (chain, _) = crate::replay::panda_and_chips_can();
        let home = frame_pose(&chain, &PANDA_HOME);
        let start = Pose3 {
            position: Vector3::new(0.12, -0.05, 0.3),
            orientation: UnitQuaternion::from_scaled_axis(Vector3::new(0.4, -2.0, 0.3)),
        };
        let wo = place_object(&home, &start);
        // world_T_object start = home, composed by hand: p = R_wo p_s + p_wo, R = R_wo R_s.
        let p = wo.orientation * start.position + wo.position;
        let r = wo.orientation * start.orientation;
        assert!((p - home.position).norm() < 1e-12);
        assert!(r.angle_to(&home.orientation) < 1e-12);
    }

    /// The sample covariance of `n` draws' `Log_start` coordinates against the regularised
    /// covariance, on the coordinates `0..block` (where `Log(Exp(c)) = c`).
    fn check_covariance(skill: &geomimic::skill::Skill, block: usize) {
        let sampler = StartSampler::new(skill, Shape::None).expect("sampler");
        // The covariance the draws must have: the first poses' plus (2 cm)^2 per position and
        // (0.1 rad / 2)^2 per quaternion coordinate (half the rotation vector).
        let mut expected = skill.start_covariance.clone();
        for i in 0..6 {
            expected[(i, i)] += if i < 3 {
                0.02f64.powi(2)
            } else {
                0.05f64.powi(2)
            };
        }
        let m = System::Cartesian
            .manifold(geomimic::coords::Dimension::Spatial)
            .expect("manifold");
        let base = System::Cartesian.encode3(&skill.start_pose).expect("base");
        let mut rng = Rng::new(3);
        let n = 20_000;
        let mut cov = DMatrix::zeros(6, 6);
        for _ in 0..n {
            let draw = sampler.draw(&mut rng).expect("draw");
            assert_eq!(draw.redraws, 0);
            let x = System::Cartesian.encode3(&draw.pose).expect("x");
            let c = DVector::from_vec(m.log_coords(&base, &x));
            cov += &c * c.transpose();
        }
        cov /= n as f64;
        for i in 0..block {
            for j in 0..block {
                let tol = 0.05 * (expected[(i, i)] * expected[(j, j)]).sqrt();
                assert!(
                    (cov[(i, j)] - expected[(i, j)]).abs() <= tol,
                    "({i}, {j}): {} vs {}",
                    cov[(i, j)],
                    expected[(i, j)]
                );
            }
        }
    }

    #[test]
    fn starts_follow_the_regularised_gaussian_and_keep_clear_of_the_object() {
        // The chips can is approached from all around: its first orientations spread beyond
        // the quaternions' injectivity radius, so only the positions are compared there; the
        // box lid's starts are tight enough for all six coordinates.
        let skill = crate::common::chips_can_skill();
        check_covariance(skill, 3);
        let path = crate::common::root().join("analyses/box-opening-3d.toml");
        let settings = geomimic::skill::AnalysisSettings::from_file(&path).expect("settings");
        let lid = geomimic::skill::analyze(&settings).expect("analysis").0;
        check_covariance(&lid, 6);
        // A ball whose surface passes through the lid's mean start: about half the draws land
        // inside or within 2 cm and are drawn again; every start kept is clear.
        let radius = lid.start_pose.position.norm();
        let ball = Shape::Sphere { radius };
        let sampler = StartSampler::new(&lid, ball).expect("sampler");
        let mut rng = Rng::new(4);
        let mut redraws = 0;
        for _ in 0..200 {
            let d = sampler.draw(&mut rng).expect("draw");
            redraws += d.redraws;
            assert!(ball.signed_distance(&d.pose.position).expect("distance") >= 0.02);
        }
        assert!(redraws > 100, "{redraws}");
        // Seeded: the same seed gives the same starts.
        let a = sampler.draw(&mut Rng::new(9)).expect("a");
        let b = sampler.draw(&mut Rng::new(9)).expect("b");
        assert_eq!(a, b);
    }
}

mod trial {
    use geomimic::control::frame_pose;
    use geomimic::replay::{TrialSettings, TrialSetup, run_trial};
    use geomimic::rng::Rng;
    use geomimic::robot::PANDA_HOME;
    use geomimic::skill::Strategy;

    /// A trial's log is what its joints say: the logged end effector is the FK of the logged
    /// joints, in the world and (through the placement) in the object frame; the first sample is
    /// the drawn start at home; the same seed gives the same trial.
    #[test]
    fn a_trial_logs_its_kinematics_and_is_seeded() {
        let (chain, spec) = crate::replay::panda_and_chips_can();
        let setup = crate::replay::can_setup(&chain, &spec, Strategy::Optimal);
        let run =
            run_trial(&setup, &TrialSettings::default(), &[], &mut Rng::new(7)).expect("trial");
        assert!(run.samples.len() > 10);
        let first = &run.samples[0];
        // The recorded start is the first configuration's FK in the object frame, exactly.
        assert_eq!(first.ee_object, run.start.pose);
        // With the earlier placement the robot starts at home.
        let home = TrialSettings {
            placement: geomimic::replay::Placement::Home,
            ..TrialSettings::default()
        };
        let at_home = run_trial(&setup, &home, &[], &mut Rng::new(7)).expect("trial");
        assert_eq!(at_home.samples[0].q, PANDA_HOME.to_vec());
        let wo = run.world_t_object;
        for s in run.samples.iter().step_by(25) {
            let fk = frame_pose(&chain, &s.q);
            assert!((fk.position - s.ee_world.position).norm() < 1e-12);
            let in_object = wo.orientation.inverse() * (fk.position - wo.position);
            assert!((in_object - s.ee_object.position).norm() < 1e-9);
            chain.check(&s.q).expect("joints within limits");
            assert!(s.phase.is_finite() && (0.0..=1.0).contains(&s.phase));
        }
        let again =
            run_trial(&setup, &TrialSettings::default(), &[], &mut Rng::new(7)).expect("trial");
        assert_eq!(again.samples, run.samples);
        assert_eq!(again.verdict, run.verdict);
    }

    #[test]
    fn trial_settings_are_checked() {
        let (chain, spec) = crate::replay::panda_and_chips_can();
        let setup = crate::replay::can_setup(&chain, &spec, Strategy::Optimal);
        let mut s = TrialSettings::default();
        s.tracking.dt = 0.0105;
        let e = run_trial(&setup, &s, &[], &mut Rng::new(1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("tracking.dt"), "{e}");
        let s = TrialSettings {
            timeout: 0.0,
            ..TrialSettings::default()
        };
        let e = run_trial(&setup, &s, &[], &mut Rng::new(1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("timeout"), "{e}");
        let bad_home = [9.0; 7];
        let e = run_trial(
            &TrialSetup {
                home: &bad_home,
                ..setup
            },
            &TrialSettings::default(),
            &[],
            &mut Rng::new(1),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("outside its limits"), "{e}");
    }
}

/// The paper's pattern on the chips can (Table 4: optimal 42-47 of 50, Cartesian 0 of 50), on
/// ten seeded trials each: the optimal strategy (cylindrical about the can's axis on the
/// approach) succeeds in most, the Cartesian one in none, as its references pull every grasp
/// to the demonstrations' mean side of the can.
#[test]
fn on_the_chips_can_the_optimal_strategy_succeeds_where_cartesian_fails() {
    use geomimic::coords::System;
    use geomimic::replay::{TrialSettings, run_trial};
    use geomimic::skill::Strategy;
    let (chain, spec) = crate::replay::panda_and_chips_can();
    let successes = |strategy: Strategy| -> usize {
        let setup = crate::replay::can_setup(&chain, &spec, strategy);
        (0..10u64)
            .filter(|k| {
                let mut rng = geomimic::rng::Rng::new(100 + k);
                run_trial(&setup, &TrialSettings::default(), &[], &mut rng)
                    .expect("trial")
                    .verdict
                    .success
            })
            .count()
    };
    let optimal = successes(Strategy::Optimal);
    let cartesian = successes(Strategy::System(System::Cartesian));
    assert!(optimal >= 6, "optimal: {optimal} of 10");
    assert_eq!(cartesian, 0, "cartesian: {cartesian} of 10");
}

/// The paper's perturbation experiment (Fig. 7b, 14), on five seeded trials with the robot
/// starting at home (`Placement::Home`): a 20 N push for 0.3 s along the can's circumference
/// half-way through the approach is kept under `cylindrical-z` (the grasp succeeds and ends at
/// least half the push further round the circle, within 1 cm of the unpushed radius), one
/// along the radius is rejected (the grasp ends where the unpushed twin's does), and under
/// `cartesian` the circumferential push is pulled back. Each property must hold in at least
/// four of the five seeds (measured: the push is kept in 4 of 5, seed 102's pushed grasp
/// enters the can by 11.5 mm, 5 of 5 with the limit slide off, `limit_gain = 0`; rejected and
/// pulled back in 5 of 5). With the upright placement the push is kept in none of the 5 (1 of
/// 5 before the slide: the arm starting at the IK solution does not realise the pushed twist;
/// see the issue).
#[test]
fn a_push_round_the_can_is_kept_under_cylindrical_z_and_pulled_back_under_cartesian() {
    use geomimic::coords::{Axis, System};
    use geomimic::replay::{Perturbation, Placement, TrialRun, TrialSettings, run_trial};
    use geomimic::skill::Strategy;
    let (chain, spec) = crate::replay::panda_and_chips_can();
    let settings = TrialSettings {
        placement: Placement::Home,
        ..TrialSettings::default()
    };
    // The final grasp's angle about the can's axis and its distance from the axis.
    let end = |r: &TrialRun| {
        let q = r.samples.last().expect("samples").ee_object.position;
        (q.y.atan2(q.x), q.x.hypot(q.y))
    };
    let t_push = 2.5;
    // (base run, tangential push run, radial push run) of a strategy and seed.
    let runs = |strategy: Strategy, seed: u64| -> (TrialRun, TrialRun, TrialRun) {
        let setup = crate::replay::can_setup(&chain, &spec, strategy);
        let run = |push: &[Perturbation]| {
            run_trial(&setup, &settings, push, &mut geomimic::rng::Rng::new(seed)).expect("trial")
        };
        let base = run(&[]);
        let at = base.samples.iter().find(|x| x.t >= t_push).expect("sample");
        let p = at.ee_object.position;
        let radial = Vector3::new(p.x, p.y, 0.0).normalize() * 20.0;
        let tangential = Vector3::new(-radial.y, radial.x, 0.0);
        let push = |f: Vector3<f64>| Perturbation {
            start: t_push,
            duration: 0.3,
            wrench: [f.x, f.y, f.z, 0.0, 0.0, 0.0],
        };
        let t = run(&[push(tangential)]);
        let r = run(&[push(radial)]);
        (base, t, r)
    };
    // How far round the can the push has moved the hand when it ends, against the unpushed
    // twin at that moment (rad).
    let moved = |base: &TrialRun, pushed: &TrialRun| {
        let at = |r: &TrialRun| {
            let p = r
                .samples
                .iter()
                .find(|x| x.t >= t_push + 0.3)
                .expect("sample")
                .ee_object
                .position;
            p.y.atan2(p.x)
        };
        turn(at(base), at(pushed))
    };
    let mut kept = Vec::new();
    let mut rejected = Vec::new();
    let mut pulled_back = Vec::new();
    let seeds = 100..105u64;
    for seed in seeds.clone() {
        let (base, tangential, radial) = runs(Strategy::System(System::Cylindrical(Axis::Z)), seed);
        assert!(base.verdict.success, "seed {seed}: {:?}", base.verdict);
        let (a0, r0) = end(&base);
        let (a1, r1) = end(&tangential);
        let pushed = moved(&base, &tangential);
        assert!(
            pushed.abs() > 0.1,
            "seed {seed}: the push moved the hand {pushed} rad"
        );
        if tangential.verdict.success
            && turn(a0, a1) * pushed.signum() > 0.5 * pushed.abs()
            && (r1 - r0).abs() < 0.01
        {
            kept.push(seed);
        }
        let (a2, r2) = end(&radial);
        if radial.verdict.success && turn(a0, a2).abs() < 0.05 && (r2 - r0).abs() < 0.005 {
            rejected.push(seed);
        }
        let (base, tangential, _) = runs(Strategy::System(System::Cartesian), seed);
        let (a0, _) = end(&base);
        let (a1, _) = end(&tangential);
        let pushed = moved(&base, &tangential);
        if pushed.abs() > 0.02 && turn(a0, a1).abs() < 0.25 * pushed.abs() {
            pulled_back.push(seed);
        }
    }
    assert!(kept.len() >= 4, "kept in {kept:?} of {seeds:?}");
    assert!(rejected.len() >= 4, "rejected in {rejected:?} of {seeds:?}");
    assert!(
        pulled_back.len() >= 4,
        "pulled back in {pulled_back:?} of {seeds:?}"
    );
}

/// The angle from `a` to `b`, in (-pi, pi].
fn turn(a: f64, b: f64) -> f64 {
    let d = (b - a).rem_euclid(std::f64::consts::TAU);
    if d > std::f64::consts::PI {
        d - std::f64::consts::TAU
    } else {
        d
    }
}

/// The bundled bowl grasps straddle the rim at every angle: held out one at a time, each
/// demonstrated final pose matches another one under the bowl's symmetry (rotations about its
/// axis) within criterion 1's tolerances. (The generator once turned the hand by `-2 theta`
/// relative to the rim, leaving 4 of 6 about 30 degrees from all the others.)
#[test]
fn each_bundled_bowl_grasp_matches_another_under_the_symmetry() {
    let dir = crate::common::root().join("recordings/grasp-3d");
    let ends: Vec<Pose3> = (1..=6)
        .map(|k| {
            let t =
                geomimic::store::read_take(&dir.join(format!("bowl-demo-{k}.mcap"))).expect("take");
            t.demo_poses().last().expect("poses").pose
        })
        .collect();
    let spec: ObjectSpec = "cylinder:radius=0.08,height=0.055".parse().expect("spec");
    let sym = Symmetry::of(&spec, geomimic::coords::Dimension::Spatial, &ends).expect("symmetry");
    for (k, end) in ends.iter().enumerate() {
        let others: Vec<Pose3> = ends
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != k)
            .map(|(_, p)| *p)
            .collect();
        let m = match_final_pose(&sym, end, &others).expect("match");
        assert!(m.meets(), "bowl-demo-{}: {m:?}", k + 1);
    }
}

/// A trial starts where the demonstrations start, at phase 0. The bundled planar lid's first
/// stage is the pause at the handle (phases 0-0.22, a tight Gaussian), its second the 100
/// degree sweep (broad along the angle); a start drawn 2 cm and 0.1 rad from the handle costs
/// less in the sweep's precision, and the unregularised first estimate put it at 0.43-0.47:
/// the arm then swept the lid in half the demonstrated time and, at joint 3's limit, cut inside
/// the handle's circle (criterion 2 in 23 of 50 trials). On ten seeded trials the first phase
/// is below 0.1, the sweep from 10 to 90 degrees takes at least 80 % of the demonstration's
/// 1.2 s, and at least 8 open the lid (measured 9; seed 1 started at 0.44 before).
#[test]
fn a_trial_starts_at_phase_zero_and_sweeps_the_lid_at_its_pace() {
    use geomimic::replay::{TrialSettings, TrialSetup, run_trial};
    use geomimic::rng::Rng;
    let skill = crate::common::planar_lid_skill();
    let robot = geomimic::robot::Robot::planar_arm().expect("planar arm");
    let chain = robot.chain(robot.default_frame()).expect("chain");
    let setup = TrialSetup {
        skill,
        strategy: geomimic::skill::Strategy::Optimal,
        chain: &chain,
        home: &geomimic::robot::PLANAR_HOME,
        object: &skill.object,
    };
    let mut opened = 0;
    for k in 0..10u64 {
        let run = run_trial(
            &setup,
            &TrialSettings::default(),
            &[],
            &mut Rng::new(1000 + k),
        )
        .expect("trial");
        let first = run.samples[0].phase;
        assert!(first < 0.1, "seed {k}: first phase {first}");
        // The handle's angle about the hinge from 10 to 90 degrees of the 100 opened.
        let angle = |x: &geomimic::replay::TrialSample| {
            let p = x.ee_object.position;
            p.y.atan2(p.x).to_degrees()
        };
        let at = |deg: f64| run.samples.iter().find(|x| angle(x) >= deg).map(|x| x.t);
        if let (Some(a), Some(b)) = (at(10.0), at(90.0)) {
            // The demonstration's smoothstep `3 t^2 - 2 t^3` covers 10.4-89.6 % of its opening
            // in 0.2-0.8 of its 2 s: 10-90 degrees in about 1.2 s (measured 1.11-1.44 s).
            assert!(
                b - a >= 0.8 * 1.2,
                "seed {k}: swept 10-90 degrees in {} s",
                b - a
            );
        }
        opened += usize::from(run.verdict.success);
    }
    assert!(opened >= 8, "opened {opened} of 10");
}

/// A trial of the bundled chips can's skill with `strategy` on `chain` from the Panda's home.
fn can_setup<'a>(
    chain: &'a geomimic::robot::Chain,
    spec: &'a ObjectSpec,
    strategy: geomimic::skill::Strategy,
) -> geomimic::replay::TrialSetup<'a> {
    geomimic::replay::TrialSetup {
        skill: crate::common::chips_can_skill(),
        strategy,
        chain,
        home: &geomimic::robot::PANDA_HOME,
        object: spec,
    }
}

/// The Panda's chain to its tool centre point and the chips can's object spec.
fn panda_and_chips_can() -> (geomimic::robot::Chain, ObjectSpec) {
    let robot = geomimic::robot::Robot::panda().expect("panda");
    let chain = robot.chain(robot.default_frame()).expect("chain");
    let spec = "cylinder:radius=0.0375,height=0.23".parse().expect("spec");
    (chain, spec)
}

/// The open-loop kinematic plan (paper Fig. 7a), executed exactly: on the chips can the optimal
/// strategy's plans end at a demonstrated grasp up to the can's symmetry (at least 4 of 5), the
/// Cartesian ones (pulled to the demonstrations' mean side of the can) at most once (0 to 5 of
/// 50 on seeds 0-2 in Table 4); every logged configuration is
/// within the joint limits and one command period apart.
#[test]
fn open_loop_plans_grasp_the_can_under_the_optimal_strategy_only() {
    use geomimic::coords::System;
    use geomimic::replay::{TrialSettings, run_ilqr_trial};
    use geomimic::skill::Strategy;
    let skill = crate::common::chips_can_skill();
    let (chain, spec) = crate::replay::panda_and_chips_can();
    let settings = TrialSettings::default();
    let successes = |strategy: Strategy| -> usize {
        let setup = crate::replay::can_setup(&chain, &spec, strategy);
        (0..5u64)
            .filter(|k| {
                let run = run_ilqr_trial(&setup, &settings, &mut geomimic::rng::Rng::new(200 + k))
                    .expect("trial");
                let dt = skill.duration / (run.samples.len() - 1) as f64;
                assert!((dt - settings.tracking.dt).abs() < 1e-3, "{dt}");
                for s in &run.samples {
                    chain.check(&s.q).expect("within limits");
                    // The command is the plan, which the kinematic arm executes exactly.
                    assert_eq!(s.command, s.ee_object);
                }
                // The plan starts at the trial's first configuration: its FK is the start.
                assert_eq!(run.samples[0].ee_object, run.start.pose);
                run.verdict.success
            })
            .count()
    };
    let optimal = successes(Strategy::Optimal);
    let cartesian = successes(Strategy::System(System::Cartesian));
    assert!(optimal >= 4, "optimal: {optimal} of 5");
    assert!(cartesian <= 1, "cartesian: {cartesian} of 5");
}

//! Controllers: LQR (batch against recursive, the scalar Riccati recursion by hand) and
//! point-mass reaching on each system's manifold (the geometry of the paths).

use geomimic::Error;
use geomimic::control::{LqrProblem, LqrStatus, ReachSettings, reach};
use geomimic::coords::{Axis, Pose3, System};
use geomimic::error::SettingsError;
use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

use crate::common::{Rng, close, geomimic};

/// A Cartesian track of `intervals + 1` knots at phases `j / intervals`: the pose `pose(s)` with
/// the precision `precision(s)`.
fn cartesian_track(
    intervals: usize,
    pose: impl Fn(f64) -> Pose3,
    precision: impl Fn(f64) -> DMatrix<f64>,
) -> geomimic::control::Track {
    let knots = (0..=intervals)
        .map(|j| {
            let s = j as f64 / intervals as f64;
            geomimic::control::Knot {
                phase: s,
                system: System::Cartesian,
                point: DVector::from_vec(System::Cartesian.encode3(&pose(s)).expect("encode")),
                precision: precision(s),
            }
        })
        .collect();
    geomimic::control::Track::new(geomimic::coords::Dimension::Spatial, knots).expect("track")
}

/// The pose at `p` with the identity orientation.
fn at_position(p: Vector3<f64>) -> Pose3 {
    Pose3 {
        position: p,
        orientation: UnitQuaternion::identity(),
    }
}

/// A random symmetric positive semi-definite n x n matrix of rank `rank`, scaled by `scale`.
fn random_psd(rng: &mut Rng, n: usize, rank: usize, scale: f64) -> DMatrix<f64> {
    let l = DMatrix::from_fn(n, rank, |_, _| rng.normal(1.0));
    (&l * l.transpose()) * scale
}

#[test]
fn batch_and_recursive_lqr_give_the_same_controls() {
    let mut rng = Rng::new(7);
    for case in 0..20 {
        let n = 1 + case % 4;
        let m = 1 + case % 3;
        let steps = 5 + 3 * case;
        let a = DMatrix::from_fn(n, n, |i, j| {
            f64::from(u8::from(i == j)) + 0.03 * rng.normal(1.0)
        });
        let b = DMatrix::from_fn(n, m, |_, _| 0.5 * rng.normal(1.0));
        let q = (0..steps)
            .map(|t| random_psd(&mut rng, n, 1 + t % n, 1.0))
            .collect();
        let r = (0..steps - 1)
            .map(|_| random_psd(&mut rng, m, m, 0.1) + DMatrix::identity(m, m) * 0.01)
            .collect();
        let p = LqrProblem { a, b, q, r };
        let sol = p.solve().expect("solve");
        assert_eq!(sol.status, LqrStatus::Solved);
        let x0 = DVector::from_fn(n, |_, _| rng.normal(1.0));
        let rec = p.rollout(&sol, &x0);
        let batch = p
            .solve_batch(&x0)
            .expect("batch")
            .expect("positive definite");
        assert_eq!(batch.len(), rec.controls.len());
        let scale = rec.controls.iter().map(|u| u.amax()).fold(1.0, f64::max);
        for (t, (u, v)) in rec.controls.iter().zip(&batch).enumerate() {
            let diff = (u - v).amax();
            assert!(
                diff <= 1e-9 * scale,
                "case {case}, step {t}: {diff:e} (scale {scale})"
            );
        }
        // The rollout's cost is the cost-to-go x0^T P_0 x0 (a second way to the same number).
        let v0 = x0.dot(&(&sol.cost_to_go[0] * &x0));
        assert!(
            close(rec.cost, v0, 1e-9),
            "case {case}: {} vs {v0}",
            rec.cost
        );
    }
}

#[test]
fn scalar_riccati_recursion_matches_the_hand_solution() {
    // A = 1, B = dt, Q only at the end (q), R = r. By hand: p_{N-1} = q and
    // p_t = p_{t+1} r / (r + dt^2 p_{t+1}), i.e. 1/p_t = 1/q + (N-1-t) dt^2 / r, and
    // k_t = p_{t+1} dt / (r + dt^2 p_{t+1}). The final error is e_0 / (1 + (N-1) dt^2 q / r).
    let (dt, q, r, states) = (0.01, 3.0, 0.02, 151);
    let mut qs = vec![DMatrix::zeros(1, 1); states];
    qs[states - 1] = DMatrix::from_element(1, 1, q);
    let p = LqrProblem::point_mass(1, dt, qs, r);
    let sol = p.solve().expect("solve");
    for t in 0..states - 1 {
        let p_next = 1.0 / (1.0 / q + (states - 2 - t) as f64 * dt * dt / r);
        let k = p_next * dt / (r + dt * dt * p_next);
        assert!(close(sol.gains[t][(0, 0)], k, 1e-12), "step {t}");
        let p_t = 1.0 / (1.0 / q + (states - 1 - t) as f64 * dt * dt / r);
        assert!(close(sol.cost_to_go[t][(0, 0)], p_t, 1e-12), "step {t}");
    }
    let roll = p.rollout(&sol, &DVector::from_element(1, 1.0));
    let expected = 1.0 / (1.0 + (states - 1) as f64 * dt * dt * q / r);
    assert!(close(roll.states[states - 1][0], expected, 1e-12));
}

#[test]
fn malformed_lqr_problems_are_errors() {
    let q = vec![DMatrix::identity(2, 2); 3];
    let mut p = LqrProblem::point_mass(2, 0.1, q, 0.1);
    p.r[1] = DMatrix::from_element(2, 2, 1.0); // singular
    let e = p.solve().expect_err("singular R");
    assert!(e.to_string().contains("R_1"), "{e}");
    let mut p = LqrProblem::point_mass(2, 0.1, vec![DMatrix::identity(2, 2); 3], 0.1);
    p.q[2][(0, 1)] = f64::NAN;
    assert!(p.solve().expect_err("nan").to_string().contains("Q_2"));
    p.q.truncate(1);
    assert!(matches!(
        p.solve(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "lqr.q",
            ..
        }))
    ));
}

fn pose(p: [f64; 3], axis: Vector3<f64>, angle: f64) -> Pose3 {
    Pose3 {
        position: Vector3::from(p),
        orientation: UnitQuaternion::from_scaled_axis(axis * angle),
    }
}

#[test]
fn cartesian_reaching_is_a_straight_line() {
    let start = pose(
        [0.4, -0.3, 0.2],
        Vector3::new(1.0, 2.0, 0.5).normalize(),
        1.0,
    );
    let target = pose([-0.1, 0.25, 0.5], Vector3::z(), 0.3);
    let s = ReachSettings {
        q: vec![100.0; 6],
        ..ReachSettings::default()
    };
    let m = reach(System::Cartesian, &start, &target, &s).expect("reach");
    assert_eq!(m.poses.len(), s.steps() + 1);
    let dir = (target.position - start.position).normalize();
    let mut last = f64::INFINITY;
    for p in &m.poses {
        let d = p.position - start.position;
        let off_line = (d - dir * d.dot(&dir)).norm();
        assert!(off_line < 1e-12, "{off_line:e}");
        let to_go = (target.position - p.position).norm();
        assert!(to_go <= last + 1e-15);
        last = to_go;
    }
    // Closed form of the final error, as in the scalar case: e_0 / (1 + N dt^2 q / r).
    let n = s.steps() as f64;
    let fraction = 1.0 / (1.0 + n * s.dt * s.dt * 100.0 / s.r);
    let end = m.poses.last().expect("poses");
    let expected = (start.position - target.position).norm() * fraction;
    assert!(close(
        (end.position - target.position).norm(),
        expected,
        1e-9
    ));
    // The orientation turns along the geodesic towards the target's.
    let a0 = start.orientation.angle_to(&target.orientation);
    let a1 = end.orientation.angle_to(&target.orientation);
    assert!(close(a1, a0 * fraction, 1e-9), "{a1} vs {}", a0 * fraction);
}

#[test]
fn cylindrical_reaching_moves_angle_and_radius_in_step() {
    let start = pose([0.3, 0.1, 0.05], Vector3::x(), 0.4);
    let target = pose([-0.05, 0.12, 0.2], Vector3::y(), 0.2);
    let s = ReachSettings::default();
    let m = reach(System::Cylindrical(Axis::Z), &start, &target, &s).expect("reach");
    let polar = |p: &Pose3| {
        (
            p.position.x.hypot(p.position.y),
            p.position.y.atan2(p.position.x),
        )
    };
    let (r0, th0) = polar(&start);
    let (rt, tht) = polar(&target);
    for p in &m.poses[1..] {
        let (r, th) = polar(p);
        let fr = (r - rt) / (r0 - rt);
        let fth = (th - tht) / (th0 - tht);
        let fh = (p.position.z - target.position.z) / (start.position.z - target.position.z);
        assert!(
            (fr - fth).abs() < 1e-9 && (fh - fth).abs() < 1e-9,
            "{fr} {fth} {fh}"
        );
    }
}

#[test]
fn spherical_reaching_follows_the_great_circle() {
    let start = pose([0.1, -0.35, 0.3], Vector3::x(), 0.4);
    let target = pose([0.2, 0.15, 0.1], Vector3::z(), -0.5);
    let s = ReachSettings::default();
    let m = reach(System::Spherical, &start, &target, &s).expect("reach");
    let (d0, dt) = (start.position.normalize(), target.position.normalize());
    let normal = d0.cross(&dt).normalize();
    let (mut last_angle, mut last_r) = (f64::INFINITY, f64::INFINITY);
    for p in &m.poses {
        let d = p.position.normalize();
        assert!(d.dot(&normal).abs() < 1e-12, "off the great circle");
        let angle = d.dot(&dt).clamp(-1.0, 1.0).acos();
        // Between the two directions, and approaching the target's.
        assert!(angle <= d0.dot(&dt).acos() + 1e-12 && angle <= last_angle + 1e-15);
        let r = p.position.norm();
        assert!(r <= last_r + 1e-15, "radius grew");
        (last_angle, last_r) = (angle, r);
    }
}

#[test]
fn reaching_a_target_a_system_cannot_represent_is_an_error() {
    let on_axis = pose([0.0, 0.0, 0.3], Vector3::z(), 0.0);
    let start = pose([0.2, 0.1, 0.0], Vector3::z(), 0.0);
    let e = reach(
        System::Cylindrical(Axis::Z),
        &start,
        &on_axis,
        &ReachSettings::default(),
    )
    .expect_err("on the axis");
    assert!(e.to_string().contains("cylindrical-z"), "{e}");
    let bad = ReachSettings {
        q: vec![1.0; 5],
        ..ReachSettings::default()
    };
    assert!(matches!(
        reach(System::Cartesian, &start, &on_axis, &bad),
        Err(Error::Settings(SettingsError::Invalid { field: "q", .. }))
    ));
}

#[test]
fn the_reaching_study_runs_every_system_from_the_same_seeded_starts() {
    use geomimic::jobs::reach::{ReachStudy, run};
    let target = Pose3 {
        position: Vector3::new(-0.1, 0.2, -0.3),
        orientation: UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.0, 1.0, 0.0, 0.0)),
    };
    let study = ReachStudy {
        systems: vec![System::Spherical],
        target,
        starts: 3,
        seed: 3,
        spread: 0.3,
        weightings: vec![ReachSettings::default()],
    };
    let one = run(&study, None, false).expect("reach");
    // A motion's first pose is its start, round-tripped through the system's coordinates.
    let same = |a: &Pose3, b: &Pose3| {
        (a.position - b.position).norm() <= 1e-12 && a.orientation.angle_to(&b.orientation) <= 1e-7
    };
    assert_eq!((one.runs.len(), one.starts.len()), (1, 3));
    assert!(one.figures.is_empty());
    let t = &one.runs[0].trajectories;
    assert_eq!(t.len(), 3);
    assert_eq!(t[0].len(), ReachSettings::default().steps() + 1);
    for (traj, start) in t.iter().zip(&one.starts) {
        assert!(same(&traj[0], start), "each motion begins at its start");
        // Starts within the box and the turn the study documents.
        assert!((start.position - target.position).amax() <= study.spread);
        assert!(start.orientation.angle_to(&target.orientation) <= 60f64.to_radians() + 1e-12);
    }
    // One run is printed as an object, with poses as x, y, z, qw, qx, qy, qz.
    let v: serde_json::Value = serde_json::from_slice(&one.to_json().expect("json")).expect("json");
    assert_eq!(v["system"], "spherical");
    assert_eq!(v["steps"], 200);
    assert_eq!(v["target"][0], -0.1);
    assert_eq!(v["target"][4], 1.0);
    // All five systems under two weightings: ten runs, row-major, from the same starts.
    let weightings = [vec![1.0; 6], vec![50.0, 50.0, 50.0, 5.0, 5.0, 5.0]].map(|q| ReachSettings {
        q,
        ..ReachSettings::default()
    });
    let all = ReachStudy {
        systems: System::candidates(geomimic::coords::Dimension::Spatial).to_vec(),
        weightings: weightings.to_vec(),
        ..study.clone()
    };
    let both = run(&all, None, false).expect("reach");
    assert_eq!(both.runs.len(), 10);
    assert_eq!(both.runs[5].system, all.systems[0]);
    assert_eq!(both.runs[5].settings.q, weightings[1].q);
    assert!(both.runs.iter().all(|r| {
        r.trajectories
            .iter()
            .zip(&both.starts)
            .all(|(t, s)| same(&t[0], s))
    }));
    let v: serde_json::Value =
        serde_json::from_slice(&both.to_json().expect("json")).expect("json");
    assert_eq!(v.as_array().expect("list").len(), 10);
    // Bad studies, by field.
    for (bad, field) in [
        (
            ReachStudy {
                starts: 0,
                ..study.clone()
            },
            "starts",
        ),
        (
            ReachStudy {
                spread: f64::NAN,
                ..study.clone()
            },
            "spread",
        ),
        (
            ReachStudy {
                systems: vec![System::Polar],
                ..study.clone()
            },
            "system",
        ),
        (
            ReachStudy {
                systems: vec![System::Cylindrical(Axis::Z)],
                target: Pose3 {
                    position: Vector3::new(0.0, 0.0, 0.3),
                    ..target
                },
                ..study.clone()
            },
            "target",
        ),
    ] {
        let e = run(&bad, None, false).expect_err("refused");
        assert!(
            matches!(&e, Error::Settings(SettingsError::Invalid { field: f, .. }) if *f == field),
            "{field}: {e}"
        );
    }
}

#[test]
fn reach_command_prints_trajectories_and_writes_the_figure() {
    // All systems and two weightings: a list, and the figure; negative numbers after `=`.
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().display().to_string();
    let args = [
        "reach",
        "--target=-0.1,0.2,-0.3,0,1,0,0",
        "--starts",
        "2",
        "--q",
        "1,1,1,1,1,1",
        "--q",
        "50,50,50,5,5,5",
        "--json",
        "--out",
        &out,
    ];
    let o = geomimic(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v.as_array().expect("list").len(), 10);
    assert_eq!(v[0]["target"][0], -0.1);
    assert!(dir.path().join("reaching.svg").exists() && dir.path().join("reaching.png").exists());
    // Not overwritten without --force.
    let o = geomimic(&args);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
}

#[test]
fn reach_command_rejects_bad_input_by_name() {
    for (args, needle) in [
        (
            vec!["--system", "conical", "--target", "0.1,0,0,1,0,0,0"],
            "conical",
        ),
        (
            vec!["--system", "polar", "--target", "0.1,0,0,1,0,0,0"],
            "3-D",
        ),
        (
            vec!["--system", "cylindrical-z", "--target", "0,0,0.3,1,0,0,0"],
            "z axis",
        ),
        (vec!["--target", "0.1,0,0,1,0,0"], "7 values"),
        (vec!["--target", "0.1,0.1,0.1,0,0,0,0"], "zero"),
        (
            vec!["--target", "0.1,0.1,0.1,1,0,0,0", "--q", "1,1,x,1,1,1"],
            "`x`",
        ),
        (
            vec!["--target", "0.1,0.1,0.1,1,0,0,0", "--q", "1,1,1"],
            "6 entries",
        ),
        (vec!["--target", "0.1,0.1,0.1,1,0,0,0", "--dt", "-1"], "dt"),
        (vec!["--target", "0.1,0.1,0.1,1,0,0,0", "--r", "0"], "r"),
    ] {
        let mut all = vec!["reach"];
        all.extend(args.iter().copied());
        let o = geomimic(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{all:?}: {err}");
        assert!(err.contains(needle), "{all:?}: {err}");
        assert!(!err.contains("NaN") && !err.contains("panicked"), "{err}");
    }
}

mod phase {
    use geomimic::control::{PhaseSettings, Track, estimate_phase};
    use geomimic::coords::{Axis, Pose3, System};
    use geomimic::skill::Strategy;
    use nalgebra::{DMatrix, UnitQuaternion, Vector3};

    /// A Cartesian track through `path(s)` on 101 knots, identity orientation, precision
    /// 1e4 I (1 cm standard deviation).
    fn track(path: impl Fn(f64) -> Vector3<f64>) -> Track {
        super::cartesian_track(100, |s| at(path(s)), |_| DMatrix::identity(6, 6) * 1e4)
    }

    fn at(p: Vector3<f64>) -> Pose3 {
        super::at_position(p)
    }

    #[test]
    fn points_of_the_reference_give_their_phase_back() {
        let path = |s: f64| Vector3::new(0.5 * s, 0.2 + 0.1 * s * s, 0.1);
        let t = track(path);
        let eq18 = PhaseSettings {
            lambda: 0.0,
            ..PhaseSettings::default()
        };
        for s in [0.0, 0.123, 0.5, 0.777, 1.0] {
            let e = estimate_phase(&t, &at(path(s)), None, &eq18).expect("phase");
            assert!((e.phase - s).abs() < 1e-3, "{s}: {}", e.phase);
        }
    }

    #[test]
    fn the_regulariser_keeps_the_branch_of_a_loop() {
        // A figure-eight: x = sin(2 pi s) / 5, y = sin(4 pi s) / 10, crossing itself at the
        // origin at s = 0, 0.5 and 1. The robot just past the crossing on the branch of s near 0
        // (slightly off towards it) while its phase was 0.49 before: eq. (18) jumps to the
        // first branch, eq. (19) stays near 0.5.
        let tau = std::f64::consts::TAU;
        let path =
            move |s: f64| Vector3::new((tau * s).sin() / 5.0, (2.0 * tau * s).sin() / 10.0, 0.0);
        let t = track(path);
        let pose = at(path(0.01) + Vector3::new(0.0, 0.002, 0.0));
        let eq18 = estimate_phase(
            &t,
            &pose,
            None,
            &PhaseSettings {
                lambda: 0.0,
                ..PhaseSettings::default()
            },
        )
        .expect("eq. 18");
        assert!(
            eq18.phase < 0.1,
            "eq. (18) stays at the first branch: {}",
            eq18.phase
        );
        let eq19 = estimate_phase(&t, &pose, Some(0.49 + 0.01), &PhaseSettings::default())
            .expect("eq. 19");
        assert!(
            (eq19.phase - 0.5).abs() < 0.03,
            "eq. (19) keeps the branch: {}",
            eq19.phase
        );
    }

    /// The pruned scan and the first-order refinement against a brute-force search: the exact
    /// objective `|Log_{x_d(s)}(x)|^2_Q(s) + lambda (s - s_pred)^2` (geodesic reference,
    /// interpolated precision) on a grid 200 times finer than the knots, for poses off the
    /// chips can's reference and predictions anywhere.
    #[test]
    fn the_estimate_is_the_brute_force_minimum() {
        let skill = crate::common::chips_can_skill();
        let cz = System::Cylindrical(Axis::Z);
        let t = Track::from_skill(skill, Strategy::System(cz)).expect("track");
        let settings = PhaseSettings::default();
        let mut rng = crate::common::Rng::new(11);
        for _ in 0..20 {
            let s0 = rng.uniform(0.05, 0.95);
            let p = cz
                .decode3(skill.reference_point(cz, s0).expect("point").as_slice())
                .expect("pose");
            let off = Vector3::new(
                rng.uniform(-0.01, 0.01),
                rng.uniform(-0.01, 0.01),
                rng.uniform(-0.01, 0.01),
            );
            let pose = Pose3 {
                position: p.position + off,
                orientation: UnitQuaternion::from_scaled_axis(Vector3::new(
                    rng.uniform(-0.05, 0.05),
                    rng.uniform(-0.05, 0.05),
                    0.0,
                )) * p.orientation,
            };
            let predicted = (s0 + rng.uniform(-0.1, 0.1)).clamp(0.0, 1.0);
            let objective = |s: f64| {
                t.tracking_cost(&t.at(s), &pose) + settings.lambda * (s - predicted).powi(2)
            };
            let n = (t.knots.len() - 1) * 200;
            let (best_s, best) = (0..=n)
                .map(|i| i as f64 / n as f64)
                .map(|s| (s, objective(s)))
                .fold((0.0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            let e = estimate_phase(&t, &pose, Some(predicted), &settings).expect("phase");
            let got = objective(e.phase);
            assert!(
                got <= best * (1.0 + 1e-3) + 1e-9,
                "s0 {s0:.3}, predicted {predicted:.3}: estimate {:.5} costs {got}, brute force {best_s:.5} costs {best}",
                e.phase
            );
            // Without the prediction (eq. 18, the whole grid).
            let e18 = estimate_phase(
                &t,
                &pose,
                None,
                &PhaseSettings {
                    lambda: 0.0,
                    ..settings
                },
            )
            .expect("phase");
            let (_, best18) = (0..=n)
                .map(|i| i as f64 / n as f64)
                .map(|s| t.tracking_cost(&t.at(s), &pose))
                .fold((0, f64::INFINITY), |a, b| if b < a.1 { (0, b) } else { a });
            let got18 = t.tracking_cost(&t.at(e18.phase), &pose);
            assert!(got18 <= best18 * (1.0 + 1e-3) + 1e-9, "{got18} vs {best18}");
        }
    }

    /// Across a change of system the reference moves continuously: between a Cartesian knot
    /// and a cylindrical one it runs along the geodesic in the Cartesian system to the
    /// cylindrical knot's pose, so it reaches that pose as the phase reaches the knot, and a
    /// phase estimate on the way is not stuck at the switch.
    #[test]
    fn the_reference_crosses_a_change_of_system_continuously() {
        let cz = System::Cylindrical(Axis::Z);
        let pose = |x: f64| super::at_position(Vector3::new(x, 0.1, 0.05));
        let knot = |phase: f64, system: System, p: &Pose3| geomimic::control::Knot {
            phase,
            system,
            point: nalgebra::DVector::from_vec(system.encode3(p).expect("encode")),
            precision: DMatrix::identity(6, 6) * 1e4,
        };
        let (pa, pb, pc) = (pose(0.30), pose(0.20), pose(0.10));
        let t = Track::new(
            geomimic::coords::Dimension::Spatial,
            vec![
                knot(0.0, System::Cartesian, &pa),
                knot(0.5, cz, &pb),
                knot(1.0, cz, &pc),
            ],
        )
        .expect("track");
        let decoded = |s: f64| {
            let k = t.at(s);
            k.system.decode3(k.point.as_slice()).expect("decode")
        };
        // Half-way between the Cartesian and the cylindrical knot: half-way in position.
        let mid = decoded(0.25);
        assert_eq!(t.at(0.25).system, System::Cartesian);
        assert!(
            (mid.position - Vector3::new(0.25, 0.1, 0.05)).norm() < 1e-12,
            "{mid:?}"
        );
        // Just before the switch: the cylindrical knot's pose.
        let near = decoded(0.5 - 1e-9);
        assert!((near.position - pb.position).norm() < 1e-9, "{near:?}");
        // A pose on the way is given its phase back (eq. 18).
        let eq18 = PhaseSettings {
            lambda: 0.0,
            ..PhaseSettings::default()
        };
        let e = estimate_phase(&t, &pose(0.23), None, &eq18).expect("phase");
        assert!((e.phase - 0.35).abs() < 1e-3, "{}", e.phase);
    }

    #[test]
    fn a_push_round_the_can_keeps_the_phase() {
        let skill = crate::common::chips_can_skill();
        let cz = System::Cylindrical(Axis::Z);
        let t = Track::from_skill(skill, Strategy::System(cz)).expect("track");
        let eq18 = PhaseSettings {
            lambda: 0.0,
            ..PhaseSettings::default()
        };
        // Where the approach moves (radius falling), the reference's own poses give their phase.
        for s in [0.15, 0.3, 0.45, 0.6] {
            let p = cz
                .decode3(skill.reference_point(cz, s).expect("point").as_slice())
                .expect("pose");
            let e = estimate_phase(&t, &p, None, &eq18).expect("phase");
            assert!((e.phase - s).abs() < 1e-3, "{s}: {}", e.phase);
            // Turned round the can's axis by 1 rad (a do-not-matter direction): same phase.
            let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0);
            let pushed = Pose3 {
                position: turn * p.position,
                orientation: turn * p.orientation,
            };
            let e2 = estimate_phase(&t, &pushed, None, &eq18).expect("phase");
            assert!(
                (e2.phase - e.phase).abs() < 1e-3,
                "{s}: {} vs {}",
                e2.phase,
                e.phase
            );
        }
    }
}

mod impedance {
    use geomimic::control::{
        Arm, Damping, EndEffector, ImpedanceSettings, Period, dls_step, dls_velocities,
        follow_command, frame_pose, impedance_step, pose_error,
    };
    use geomimic::coords::Pose3;
    use geomimic::robot::{PANDA_HOME, Robot};
    use nalgebra::{UnitQuaternion, Vector3, Vector6};

    use crate::common::close;

    fn rest(pose: Pose3) -> EndEffector {
        EndEffector {
            pose,
            twist: Vector6::zeros(),
        }
    }

    /// A command 90 degrees about the flange axis and 30 cm away from the home pose pulls the
    /// free arm's joints beyond their speed limits in its first 100 ms. With the limits on, no
    /// joint moves more than `v_j dt` in any 1 ms step (the Panda's 2.175 and 2.61 rad/s), and the
    /// arm still closes most of the error over 2 s: the motion is slowed, not stopped.
    #[test]
    fn the_closed_loop_keeps_to_the_joints_speed_limits() {
        let robot = Robot::panda().expect("panda");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let home = frame_pose(&chain, &PANDA_HOME);
        let command = Pose3 {
            position: home.position + Vector3::new(0.0, 0.3, -0.1),
            orientation: home.orientation
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        };
        let period = |steps| Period {
            command,
            stiffness: ImpedanceSettings::default().stiffness,
            wrench: Vector6::zeros(),
            null_target: Some(&PANDA_HOME),
            precise: None,
            steps,
        };
        // The largest |dq_j| / (v_j dt) over 100 single steps.
        let fastest = |s: &ImpedanceSettings| {
            let mut arm = Arm::at_rest(&PANDA_HOME);
            let mut worst: f64 = 0.0;
            for _ in 0..100 {
                let before = arm.q.clone();
                follow_command(&chain, &mut arm, &period(1), s);
                for ((j, a), b) in chain.joints.iter().zip(&arm.q).zip(&before) {
                    let limit = j.speed_limit().expect("the Panda's limits");
                    worst = worst.max((a - b).abs() / (limit * s.dt));
                }
            }
            worst
        };
        let free = ImpedanceSettings {
            joint_speed_limits: false,
            ..ImpedanceSettings::default()
        };
        assert!(fastest(&free) > 1.2, "{}", fastest(&free));
        let limited = ImpedanceSettings::default();
        assert!(fastest(&limited) <= 1.0 + 1e-9, "{}", fastest(&limited));
        let mut arm = Arm::at_rest(&PANDA_HOME);
        let start = pose_error(&command, &home).norm();
        follow_command(&chain, &mut arm, &period(2000), &limited);
        let end = pose_error(&command, &frame_pose(&chain, &arm.q)).norm();
        assert!(end < 0.1 * start, "{start} -> {end}");
    }

    /// The limit slide moves a joint that stands past its band back towards home, only along
    /// the free twists: with the orientation free (`P` = the position rows), joint 7 at 2.8 rad
    /// (its limit 2.8973, home 0.785, so its band starts at 1.84) turns back while the flange's
    /// position stays put (to first order: `|dp|` under 1e-3 of the joints' travel); with every
    /// direction precise only the arm's self-motion is left; without a slide nothing moves.
    #[test]
    fn the_limit_slide_moves_only_along_the_free_directions() {
        use geomimic::control::dls_step_within;
        use nalgebra::Matrix6;
        let robot = Robot::panda().expect("panda");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let mut q = PANDA_HOME.to_vec();
        q[6] = 2.8;
        let s = ImpedanceSettings {
            limit_gain: 30.0,
            null_space_gain: 0.0,
            ..ImpedanceSettings::default()
        };
        let mut position_rows = Matrix6::zeros();
        for i in 0..3 {
            position_rows[(i, i)] = 1.0;
        }
        let zero = Vector6::zeros();
        let step = |p: Option<&Matrix6<f64>>, s: &ImpedanceSettings| {
            dls_step_within(&chain, &q, &zero, Some(&PANDA_HOME), p, s)
        };
        let moved = step(Some(&position_rows), &s);
        let dq: Vec<f64> = moved.iter().zip(&q).map(|(a, b)| a - b).collect();
        // g_7 = -30 (2.8 - 2.8973 + 0.5 (2.8973 - 0.785)) = -28.8 rad/s before the projection.
        assert!(dq[6] < -1e-3, "{dq:?}");
        let before = frame_pose(&chain, &q);
        let after = frame_pose(&chain, &moved);
        let travel: f64 = dq.iter().map(|v| v.abs()).sum();
        assert!(
            (after.position - before.position).norm() < 1e-3 * travel,
            "{} m for {travel} rad",
            (after.position - before.position).norm()
        );
        // Every direction precise: only the arm's own null space is left, the flange's whole
        // pose stays put.
        let selfmotion = step(Some(&Matrix6::identity()), &s);
        let travel: f64 = selfmotion.iter().zip(&q).map(|(a, b)| (a - b).abs()).sum();
        let pose = frame_pose(&chain, &selfmotion);
        assert!(pose_error(&pose, &before).norm() < 1e-3 * travel.max(1e-12));
        for (p, settings) in [
            (
                Some(&position_rows),
                ImpedanceSettings {
                    limit_gain: 0.0,
                    ..s.clone()
                },
            ),
            (None, s.clone()),
        ] {
            let still = step(p, &settings);
            let change = still
                .iter()
                .zip(&q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(change < 1e-9, "{change}");
        }
        // Settings out of range are refused by name.
        for (bad, field) in [
            (
                ImpedanceSettings {
                    limit_band: 1.0,
                    ..s.clone()
                },
                "impedance.limit_band",
            ),
            (
                ImpedanceSettings {
                    limit_gain: -1.0,
                    ..s.clone()
                },
                "impedance.limit_gain",
            ),
            (
                ImpedanceSettings {
                    free_threshold: 0.0,
                    ..s.clone()
                },
                "impedance.free_threshold",
            ),
        ] {
            assert!(matches!(
                bad.validate(),
                Err(geomimic::Error::Settings(geomimic::error::SettingsError::Invalid { field: f, .. })) if f == field
            ));
        }
    }

    /// A joint held at its limit leaves the slide to the joints still moving: joint 2 at its
    /// lower limit (-1.7628 rad, home -0.785: 0.49 rad inside its band, so `g_2` = 14.7 rad/s
    /// before the projection) with a twist that drives it further down (50 rad/s through its
    /// own column) is held, and with the orientation free (`P` = the position rows) the step
    /// with the slide puts the flange where the step without it does: joint 2 is the only one
    /// the slide asks to move, and it cannot. The slide once came from the full Jacobian and was added to
    /// the joints still moving after the held one's share was dropped; their motion then
    /// fought the task, and on the chips can the arm stalled at a limit until the trial's end
    /// (29 of 50 failed at `limit_band = 0.8`).
    #[test]
    fn a_joint_held_at_its_limit_leaves_the_slide_to_the_others() {
        use geomimic::control::dls_step_within;
        use nalgebra::Matrix6;
        let robot = Robot::panda().expect("panda");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let mut q = PANDA_HOME.to_vec();
        let (lower, _) = chain.joints[1].bounds();
        q[1] = lower;
        let jacobian = chain
            .forward_unchecked(&q, true)
            .jacobian
            .expect("jacobian");
        let twist: Vector6<f64> = jacobian.column(1) * -50.0;
        let slide = ImpedanceSettings {
            limit_gain: 30.0,
            null_space_gain: 0.0,
            ..ImpedanceSettings::default()
        };
        let still = ImpedanceSettings {
            limit_gain: 0.0,
            ..slide.clone()
        };
        let mut precise = Matrix6::zeros();
        for i in 0..3 {
            precise[(i, i)] = 1.0;
        }
        let with = dls_step_within(
            &chain,
            &q,
            &twist,
            Some(&PANDA_HOME),
            Some(&precise),
            &slide,
        );
        let without = dls_step_within(
            &chain,
            &q,
            &twist,
            Some(&PANDA_HOME),
            Some(&precise),
            &still,
        );
        assert_eq!(with[1], lower, "joint 2 is held: {with:?}");
        assert_eq!(without[1], lower, "{without:?}");
        let moved: f64 = with.iter().zip(&q).map(|(a, b)| (a - b).abs()).sum();
        assert!(moved > 1e-3, "the task moves the other joints: {moved} rad");
        let apart = pose_error(&frame_pose(&chain, &with), &frame_pose(&chain, &without)).norm();
        assert!(apart < 1e-9, "{apart} apart for a step of {moved} rad");
    }

    /// `speed_scale` is `min(1, min_j v_j / |qdot_j|)`: by hand on the Panda's limits.
    #[test]
    fn the_speed_scale_is_the_tightest_joints_ratio() {
        let robot = Robot::panda().expect("panda");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        assert_eq!(chain.speed_scale([0.0; 7]), 1.0);
        assert_eq!(chain.speed_scale([1.0, -2.0, 0.0, 0.0, 0.0, 0.0, 2.6]), 1.0);
        // Joint 2 at twice its 2.175 rad/s, joint 7 at 1.5 times its 2.61 rad/s.
        let s = chain.speed_scale([0.0, -4.35, 0.0, 0.0, 0.0, 0.0, 3.915]);
        assert!((s - 0.5).abs() < 1e-15, "{s}");
    }

    #[test]
    fn one_axis_step_response_is_the_discrete_damped_oscillator() {
        for damping in [Damping::Paper, Damping::Libfranka] {
            let s = ImpedanceSettings {
                damping,
                inertia: [2.0, 1.0, 1.0, 1.0, 1.0, 1.0],
                ..ImpedanceSettings::default()
            };
            let (kp, kv, m, dt) = (s.stiffness[0], s.damping_gains()[0], s.inertia[0], s.dt);
            // Semi-implicit Euler on y = x - x_c: (y, v) <- M (y, v) with
            // M = [[1 - dt^2 kp/m, dt (1 - dt kv/m)], [-dt kp/m, 1 - dt kv/m]]; det M = 1 - dt kv/m,
            // tr M = 2 - dt^2 kp/m - dt kv/m. For complex eigenvalues r e^(+-i th):
            // y_k = r^k (A cos k th + B sin k th), A = y_0, B from y_1 = (1 - dt^2 kp/m) y_0.
            let det = 1.0 - dt * kv / m;
            let tr = 2.0 - dt * dt * kp / m - dt * kv / m;
            let r = det.sqrt();
            let cos_th = tr / (2.0 * r);
            assert!(cos_th.abs() < 1.0, "underdamped in discrete time");
            let th = cos_th.acos();
            let y0 = -0.05;
            let y1 = (1.0 - dt * dt * kp / m) * y0;
            let (a, b) = (y0, (y1 / r - y0 * th.cos()) / th.sin());
            let command = Pose3 {
                position: Vector3::new(0.3, 0.0, 0.5),
                orientation: UnitQuaternion::identity(),
            };
            let mut ee = rest(Pose3 {
                position: command.position + Vector3::new(y0, 0.0, 0.0),
                ..command
            });
            for k in 1..=800 {
                ee = impedance_step(&ee, &command, &Vector6::zeros(), &s);
                let kf = k as f64;
                let expected = r.powf(kf) * (a * (kf * th).cos() + b * (kf * th).sin());
                let y = ee.pose.position.x - command.position.x;
                assert!(
                    (y - expected).abs() <= 1e-12,
                    "{damping:?} step {k}: {y} vs {expected}"
                );
                assert_eq!(ee.pose.position.y, 0.0);
            }
        }
    }

    #[test]
    fn a_constant_wrench_displaces_by_the_compliance() {
        let s = ImpedanceSettings {
            damping: Damping::Libfranka,
            ..ImpedanceSettings::default()
        };
        let command = Pose3 {
            position: Vector3::new(0.4, -0.1, 0.3),
            orientation: UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.2, -0.3)),
        };
        let f = Vector6::new(3.0, -5.0, 7.0, 0.2, -0.1, 0.3);
        let mut ee = rest(command);
        for _ in 0..20_000 {
            ee = impedance_step(&ee, &command, &f, &s);
        }
        // At rest: Kp e + f = 0, e = [p_c - p; rotvec(R_c R^T)].
        let e = pose_error(&command, &ee.pose);
        for i in 0..6 {
            assert!(
                close(e[i], -f[i] / s.stiffness[i], 1e-9),
                "{i}: {} vs {}",
                e[i],
                -f[i] / s.stiffness[i]
            );
        }
        assert!(ee.twist.amax() < 1e-9);
    }

    #[test]
    fn damped_least_squares_reaches_a_reachable_pose_within_limits() {
        let robot = Robot::panda().expect("panda");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let q_target = [0.4, -0.2, -0.3, -2.0, 0.2, 1.9, 0.5];
        let target = frame_pose(&chain, &q_target);
        let s = ImpedanceSettings::default();
        // Without and with the null-space attractor (which must not disturb the task).
        for home in [None, Some(&PANDA_HOME[..])] {
            let mut q = PANDA_HOME.to_vec();
            for _ in 0..4000 {
                let twist = pose_error(&target, &frame_pose(&chain, &q)) * 10.0;
                q = dls_step(&chain, &q, &twist, home, &s);
                chain.check(&q).expect("within limits");
            }
            let e = pose_error(&target, &frame_pose(&chain, &q));
            let (dp, dr) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            assert!(dp < 1e-6 && dr < 1e-6, "{home:?}: {dp:e} m, {dr:e} rad");
        }
    }

    #[test]
    fn a_singular_arm_gets_finite_joint_velocities() {
        let robot = Robot::panda().expect("panda");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        // Stretched out: joint 4 at its upper limit, everything else at 0.
        let q = [0.0, 0.0, 0.0, -0.0698, 0.0, 0.0, 0.0];
        let state = chain.forward(&q, true).expect("fk");
        let jac = state.jacobian.expect("jacobian");
        let qdot = dls_velocities(
            &jac,
            &Vector6::new(1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
            &q,
            Some(&PANDA_HOME),
            &ImpedanceSettings::default(),
        );
        assert!(qdot.iter().all(|v| v.is_finite()));
        // A zero Jacobian (no joint moves the frame): zero task velocities, no NaN.
        let qdot = dls_velocities(
            &nalgebra::Matrix6xX::zeros(3),
            &Vector6::repeat(1.0),
            &[0.0; 3],
            None,
            &ImpedanceSettings::default(),
        );
        assert!(qdot.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn the_planar_arm_has_its_documented_links() {
        let robot = Robot::planar_arm().expect("planar arm");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        assert_eq!(chain.dof(), 3);
        let q = [0.3, -0.5, 0.2];
        let p = frame_pose(&chain, &q);
        // x = sum l_i cos(q_1 + ... + q_i), likewise y (links 0.4, 0.3, 0.15 m).
        let (mut x, mut y, mut a) = (0.0, 0.0, 0.0);
        for (l, qi) in [0.4, 0.3, 0.15].iter().zip(q) {
            a += qi;
            x += l * f64::cos(a);
            y += l * f64::sin(a);
        }
        assert!(close(p.position.x, x, 1e-12) && close(p.position.y, y, 1e-12));
        assert!(p.position.z.abs() < 1e-15);
        assert!(close(p.orientation.euler_angles().2, a, 1e-12));
        // Home (0, pi/2, -pi/2): the elbow at (0.4, 0), the wrist 0.3 m up at (0.4, 0.3), the
        // tool 0.15 m along x from there, pointing along x.
        let home = frame_pose(&chain, &geomimic::robot::PLANAR_HOME);
        assert!((home.position - nalgebra::Vector3::new(0.55, 0.3, 0.0)).norm() < 1e-12);
        assert!(home.orientation.angle() < 1e-12);
    }
}

mod ilqr {
    use geomimic::Error;
    use geomimic::control::{
        BackwardPass, IlqrProblem, IlqrSettings, IlqrStatus, Track, frame_pose, solve_ilqr,
    };
    use geomimic::coords::Pose3;
    use geomimic::error::SettingsError;
    use geomimic::robot::{Chain, PANDA_HOME, PLANAR_HOME, Robot};
    use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

    use crate::common::Rng;

    /// A Cartesian track to `target` over `knots` knots: weight `w_run` on every knot but the
    /// last, `w_end` on the last (positions; orientations a hundredth of it).
    fn track(target: &Pose3, knots: usize, w_run: f64, w_end: f64) -> Track {
        let q = |w: f64| {
            DMatrix::from_diagonal(&DVector::from_column_slice(&[
                w,
                w,
                w,
                w / 100.0,
                w / 100.0,
                w / 100.0,
            ]))
        };
        super::cartesian_track(
            knots - 1,
            |_| *target,
            |s| q(if s == 1.0 { w_end } else { w_run }),
        )
    }

    fn setup() -> (Robot, Pose3) {
        let robot = Robot::panda().expect("panda");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let target = frame_pose(&chain, &[0.3, -0.5, 0.2, -2.2, 0.1, 1.8, 0.9]);
        (robot, target)
    }

    /// The Panda from home tracking `track` (object frame = world frame), `dt` 0.05 s, `R = r I`.
    fn problem<'a>(chain: &'a Chain, track: &'a Track, r: f64) -> IlqrProblem<'a> {
        problem_from(chain, track, PANDA_HOME.to_vec(), r)
    }

    /// `chain` from `q0` tracking `track` (object frame = world frame), `dt` 0.05 s, `R = r I`.
    fn problem_from<'a>(
        chain: &'a Chain,
        track: &'a Track,
        q0: Vec<f64>,
        r: f64,
    ) -> IlqrProblem<'a> {
        IlqrProblem {
            chain,
            track,
            world_t_object: Pose3 {
                position: Vector3::zeros(),
                orientation: UnitQuaternion::identity(),
            },
            dt: 0.05,
            r: vec![r; q0.len()],
            q0,
        }
    }

    #[test]
    fn gradient_matches_central_differences() {
        assert_gradient_matches_central_differences(0.3);
    }

    /// Controls of 3 rad/s standard deviation: many beyond the Panda's speed limits (2.175 and
    /// 2.61 rad/s), so the speed barrier's gradient is part of what is checked.
    #[test]
    fn gradient_matches_central_differences_beyond_the_speed_limits() {
        assert_gradient_matches_central_differences(3.0);
    }

    /// Controls `u ~ N(0, sd^2)` (seeded) for the 8-knot problem of the gradient tests.
    fn random_controls(sd: f64) -> Vec<DVector<f64>> {
        let mut rng = Rng::new(5);
        (0..7)
            .map(|_| DVector::from_fn(7, |_, _| rng.normal(sd)))
            .collect()
    }

    /// Whether some control exceeds its joint's speed limit.
    fn too_fast(chain: &Chain, u: &[DVector<f64>]) -> bool {
        u.iter().any(|ut| {
            chain
                .joints
                .iter()
                .zip(ut.iter())
                .any(|(j, v)| j.speed_limit().is_some_and(|l| v.abs() > l))
        })
    }

    fn assert_gradient_matches_central_differences(sd: f64) {
        let (robot, target) = setup();
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let t = track(&target, 8, 50.0, 500.0);
        let p = problem(&chain, &t, 0.1);
        let s = IlqrSettings::default();
        let u = random_controls(sd);
        assert_eq!(too_fast(&chain, &u), sd > 1.0, "sd {sd}");
        let roll = |u: &[DVector<f64>]| {
            let mut q = vec![DVector::from_column_slice(&PANDA_HOME)];
            for ut in u {
                let next = &q[q.len() - 1] + ut * 0.05;
                q.push(next);
            }
            q
        };
        let g = p.gradient(&roll(&u), &u, &s).expect("gradient");
        let scale = g.iter().map(|v| v.amax()).fold(0.0, f64::max);
        let h = 1e-5;
        for step in [0, 3, 6] {
            for j in 0..7 {
                let mut up = u.clone();
                up[step][j] += h;
                let mut dn = u.clone();
                dn[step][j] -= h;
                let cp = p.cost(&roll(&up), &up, &s).expect("cost").total();
                let cm = p.cost(&roll(&dn), &dn, &s).expect("cost").total();
                let fd = (cp - cm) / (2.0 * h);
                assert!(
                    (fd - g[step][j]).abs() <= 1e-5 * scale,
                    "u[{step}][{j}]: {fd} vs {}",
                    g[step][j]
                );
            }
        }
    }

    #[test]
    fn batch_and_recursive_steps_agree() {
        let (robot, target) = setup();
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let t = track(&target, 12, 10.0, 1000.0);
        assert_passes_agree(&problem(&chain, &t, 0.05));
    }

    /// The cost history never rises but where the barrier's weight grew (the same plan's cost
    /// under the new weight), and there the weight did grow.
    fn assert_rises_only_where_the_weight_grew(res: &geomimic::control::IlqrResult) {
        for (i, w) in res.history.windows(2).enumerate() {
            assert!(
                w[1] <= w[0] || res.weight_raised_at.contains(&(i + 1)),
                "history rises at {}: {:?}",
                i + 1,
                res.history
            );
        }
    }

    /// The largest distance of a plan's joints beyond their limits (0 within them).
    fn worst_violation(chain: &Chain, q: &[DVector<f64>]) -> f64 {
        q.iter()
            .flat_map(|qt| {
                chain.joints.iter().zip(qt.iter()).map(|(j, &v)| {
                    let (lo, hi) = j.bounds();
                    (lo - v).max(v - hi).max(0.0)
                })
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn the_barrier_grows_while_the_plan_leaves_the_limits() {
        // The planar arm (limits +-2.9 rad) reaching the pose of q = (0.3, 0.8, 3.3): joint 3
        // 0.4 rad past its upper limit (and, as 3.3 - 2 pi, past its lower one). A weak barrier
        // gives way to the tracking (precision 1e6 on the position at the end, 1e4 on the
        // orientation); at w = 1e6 the barrier outweighs the orientation's pull.
        let robot = Robot::planar_arm().expect("planar arm");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let target = frame_pose(&chain, &[0.3, 0.8, 3.3]);
        let t = track(&target, 40, 0.0, 1e6);
        let p = problem_from(&chain, &t, PLANAR_HOME.to_vec(), 1e-2);
        let fixed = IlqrSettings {
            barrier_weight: 1e2,
            barrier_growth: 1.0,
            ..IlqrSettings::default()
        };
        let weak = solve_ilqr(&p, &fixed).expect("solve");
        assert!(weak.weight_raised_at.is_empty() && weak.barrier_weight == 1e2);
        let before = worst_violation(&chain, &weak.q);
        assert!(
            before > 1e-3,
            "the weak barrier holds: {before}; {:?} {:?} q_end {:?}",
            weak.status,
            weak.history.last(),
            weak.q.last()
        );
        let growing = IlqrSettings {
            barrier_growth: 10.0,
            max_barrier_weight: 1e6,
            ..fixed
        };
        let res = solve_ilqr(&p, &growing).expect("solve");
        // The weight grew by whole factors of 10 from 1e2, once per entry of weight_raised_at.
        let raised = res.weight_raised_at.len();
        assert!(raised >= 1, "{:?}", res.history);
        assert!(
            (res.barrier_weight - 1e2 * 10f64.powi(raised as i32)).abs()
                <= 1e-9 * res.barrier_weight
        );
        assert!(res.barrier_weight <= 1e6);
        assert_rises_only_where_the_weight_grew(&res);
        // The exterior penalty's violation shrinks about as 1/w: at least tenfold here.
        let after = worst_violation(&chain, &res.q);
        assert!(after < 0.1 * before, "{before} -> {after}");
        // Growth stops at the maximum, and bad growth settings are refused by name.
        for (bad, field) in [
            (
                IlqrSettings {
                    barrier_growth: 0.5,
                    ..growing.clone()
                },
                "ilqr.barrier_growth",
            ),
            (
                IlqrSettings {
                    max_barrier_weight: 10.0,
                    ..growing.clone()
                },
                "ilqr.max_barrier_weight",
            ),
        ] {
            assert!(matches!(
                solve_ilqr(&p, &bad),
                Err(Error::Settings(SettingsError::Invalid { field: f, .. })) if f == field
            ));
        }
    }

    /// From controls beyond the speed limits (the speed barrier's Hessian in `Q_uu`), the
    /// recursive and the batch steps still agree; both move the controls back towards the
    /// limits.
    #[test]
    fn batch_and_recursive_steps_agree_beyond_the_speed_limits() {
        let (robot, target) = setup();
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let t = track(&target, 8, 10.0, 1000.0);
        let p = problem(&chain, &t, 0.05);
        let u = random_controls(3.0);
        assert!(too_fast(&chain, &u));
        let s = IlqrSettings::default();
        let a = p
            .step_from(&u, &s, BackwardPass::Recursive)
            .expect("recursive");
        let b = p.step_from(&u, &s, BackwardPass::Batch).expect("batch");
        assert_steps_agree(&a, &b);
        let stepped: Vec<DVector<f64>> = u.iter().zip(&a).map(|(x, d)| x + d).collect();
        let excess =
            |u: &[DVector<f64>]| {
                u.iter()
                    .flat_map(|ut| {
                        chain.joints.iter().zip(ut.iter()).map(|(j, v)| {
                            (v.abs() - j.speed_limit().unwrap_or(f64::INFINITY)).max(0.0)
                        })
                    })
                    .sum::<f64>()
            };
        assert!(
            excess(&stepped) < 0.1 * excess(&u),
            "{} -> {}",
            excess(&u),
            excess(&stepped)
        );
        // A control vector of the wrong length is refused by name.
        assert!(matches!(
            p.step_from(&u[1..], &s, BackwardPass::Recursive),
            Err(Error::Settings(SettingsError::Invalid { field: "u", .. }))
        ));
    }

    /// A target 1.2 rad away on joint 1 and 1.5 rad on joint 4, to be reached in 0.4 s: 1.4 and
    /// 1.7 times the Panda's 2.175 rad/s. Without the speed barrier the plan goes as fast as the
    /// tracking asks and arrives; with it every joint keeps to its limit (within 5 %, where the
    /// weight stops growing) and the plan ends short of the target.
    #[test]
    fn plans_keep_to_the_joints_speed_limits() {
        let robot = Robot::panda().expect("panda");
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let mut goal = PANDA_HOME.to_vec();
        goal[0] += 1.2;
        goal[3] += 1.5;
        let target = frame_pose(&chain, &goal);
        let t = track(&target, 9, 0.0, 1e6);
        let p = problem(&chain, &t, 1e-3);
        let fastest = |u: &[DVector<f64>]| {
            u.iter()
                .flat_map(|ut| {
                    chain
                        .joints
                        .iter()
                        .zip(ut.iter())
                        .map(|(j, v)| v.abs() / j.speed_limit().expect("the Panda's limits"))
                })
                .fold(0.0, f64::max)
        };
        let free = IlqrSettings {
            joint_speed_limits: false,
            ..IlqrSettings::default()
        };
        let fast = solve_ilqr(&p, &free).expect("solve");
        assert!(fastest(&fast.u) > 1.5, "{}", fastest(&fast.u));
        let reached = frame_pose(&chain, fast.q.last().expect("q").as_slice());
        assert!((reached.position - target.position).norm() < 1e-3);
        let limited = solve_ilqr(&p, &IlqrSettings::default()).expect("solve");
        assert!(fastest(&limited.u) <= 1.05, "{}", fastest(&limited.u));
        assert_rises_only_where_the_weight_grew(&limited);
        assert!(limited.tracking_cost > 10.0 * fast.tracking_cost);
    }

    /// The recursive and the batch first steps of `p` agree to 1e-8 of their size (not zero).
    fn assert_passes_agree(p: &IlqrProblem<'_>) {
        let s = IlqrSettings::default();
        let a = p
            .first_step(&s, BackwardPass::Recursive)
            .expect("recursive");
        let b = p.first_step(&s, BackwardPass::Batch).expect("batch");
        assert_steps_agree(&a, &b);
    }

    /// Two steps agree to 1e-8 of their size (not zero).
    fn assert_steps_agree(a: &[DVector<f64>], b: &[DVector<f64>]) {
        let scale = a.iter().map(|v| v.amax()).fold(0.0, f64::max);
        assert!(scale > 0.0);
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).amax() <= 1e-8 * scale, "{:e}", (x - y).amax());
        }
    }

    /// The general (dynamically sized) recursion, on a 6-joint chain (the Panda up to its
    /// sixth link; the 7-joint arm takes the fixed-size path), against the batch step.
    #[test]
    fn batch_and_recursive_steps_agree_on_a_six_joint_chain() {
        let robot = Robot::panda().expect("panda");
        let chain = robot.chain("panda_link6").expect("chain");
        assert_eq!(chain.dof(), 6);
        let q0 = PANDA_HOME[..6].to_vec();
        let target = frame_pose(&chain, &[0.2, -0.4, 0.1, -2.0, 0.2, 1.6]);
        let t = track(&target, 12, 10.0, 1000.0);
        let p = problem_from(&chain, &t, q0, 0.05);
        assert_passes_agree(&p);
    }

    #[test]
    fn a_reachable_target_is_reached_within_limits_and_the_cost_never_rises() {
        let (robot, target) = setup();
        let chain = robot.chain(robot.default_frame()).expect("chain");
        let t = track(&target, 40, 0.0, 1e8);
        let p = problem(&chain, &t, 1e-2);
        for backward in [BackwardPass::Recursive, BackwardPass::Batch] {
            let s = IlqrSettings {
                backward,
                ..IlqrSettings::default()
            };
            let res = solve_ilqr(&p, &s).expect("solve");
            assert_eq!(
                res.status,
                IlqrStatus::Converged,
                "{backward:?}: {:?}",
                res.history
            );
            assert_rises_only_where_the_weight_grew(&res);
            for q in &res.q {
                chain.check(q.as_slice()).expect("within limits");
            }
            let end = frame_pose(&chain, res.q.last().expect("q").as_slice());
            let dp = (end.position - target.position).norm();
            assert!(dp < 1e-4, "{backward:?}: {dp:e} m");
            assert!(end.orientation.angle_to(&target.orientation) < 1e-2);
        }
    }
}

#[test]
fn the_plan_job_plans_every_knot_and_names_bad_starts() {
    use geomimic::error::RobotError;
    use geomimic::jobs::plan::{PlanSettings, plan};
    let skill = crate::common::planar_grasp_skill();
    let settings = PlanSettings {
        strategy: "polar".parse().expect("strategy"),
        knots: 30,
        ..PlanSettings::default()
    };
    let p = plan(skill, &settings).expect("plan");
    assert_eq!(p.frame, "planar_tcp");
    assert_eq!(p.knots.len(), 30);
    // The knots span the mean demonstration duration.
    let last = p.knots.last().expect("knots");
    assert!((last.t - skill.duration).abs() <= 1e-12 * skill.duration);
    assert!((last.phase - 1.0).abs() <= 1e-12);
    for k in &p.knots {
        assert_eq!((k.q.len(), k.u.len(), k.precision.len()), (3, 3, 3));
        assert_eq!(k.system, "polar");
    }
    assert_eq!(last.u, vec![0.0; 3], "no command from the last knot");
    assert_eq!(p.r, vec![settings.r; 3]);
    for (i, w) in p.history.windows(2).enumerate() {
        assert!(
            w[1] <= w[0] || p.weight_raised_at.contains(&(i + 1)),
            "{:?}",
            p.history
        );
    }
    let parts = p.tracking_cost + p.effort_cost + p.barrier_cost;
    assert!((parts - p.cost).abs() <= 1e-9 * parts.max(1.0));
    // The JSON names the object's pose as DESIGN does.
    let v: serde_json::Value = serde_json::from_slice(&p.to_json().expect("json")).expect("json");
    assert_eq!(v["strategy"], "polar");
    assert_eq!(v["world_T_object"].as_array().expect("pose").len(), 7);
    assert_eq!(
        v["knots"][0]["reference_pose"]
            .as_array()
            .expect("pose")
            .len(),
        7
    );
    assert!(v.get("final_residual").is_none());
    // Bad input, by variant.
    let bad = |s: PlanSettings| plan(skill, &s).expect_err("refused");
    assert!(matches!(
        bad(PlanSettings {
            knots: 1,
            ..settings.clone()
        }),
        Error::Settings(SettingsError::Invalid { field: "knots", .. })
    ));
    assert!(matches!(
        bad(PlanSettings {
            r: 0.0,
            ..settings.clone()
        }),
        Error::Settings(SettingsError::Invalid { field: "r", .. })
    ));
    assert!(matches!(
        bad(PlanSettings { q0: Some(vec![0.0, 0.0, 9.0]), ..settings.clone() }),
        Error::Robot(RobotError::JointOutOfLimit { joint, q: 9.0, .. }) if joint == "planar_joint3"
    ));
    assert!(matches!(
        bad(PlanSettings {
            q0: Some(vec![-0.1, 0.2]),
            ..settings.clone()
        }),
        Error::Robot(RobotError::JointCount {
            expected: 3,
            got: 2,
            ..
        })
    ));
}

#[test]
fn plan_command_writes_its_json_and_names_bad_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let analysis = root
        .join("analyses/planar-grasp.toml")
        .display()
        .to_string();
    let plan = dir.path().join("plan.json");
    let o = geomimic(&[
        "plan",
        &analysis,
        "--strategy",
        "polar",
        "--knots",
        "30",
        "--json",
        "--out",
        &plan.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["knots"].as_array().expect("knots").len(), 30);
    assert_eq!(
        std::fs::read(&plan).expect("plan"),
        o.stdout[..o.stdout.len() - 1]
    );
    // Not overwritten without --force.
    let o = geomimic(&["plan", &analysis, "--out", &plan.display().to_string()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    // Bad input, named.
    let broken = dir.path().join("broken.json");
    std::fs::write(&broken, "{\"name\": \"x\"}").expect("write");
    for (args, needle) in [
        (
            vec!["plan", &analysis, "--strategy", "conical"],
            "--strategy conical",
        ),
        (
            vec!["plan", &analysis, "--q0", "0,0,9"],
            "--q0: joint `planar_joint3`",
        ),
        (
            vec!["plan", &analysis, "--q0=-0.1,0.2"],
            "--q0: expected 3 joint values",
        ),
        (
            vec!["plan", &analysis, "--knots", "1"],
            "--knots: invalid setting `knots`",
        ),
        (vec!["plan", &broken.display().to_string()], "broken.json"),
    ] {
        let o = geomimic(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

mod tracking {
    use geomimic::control::{ManifoldLqr, Track, TrackingSettings};
    use geomimic::coords::{Axis, Pose3, System};
    use geomimic::skill::Strategy;
    use nalgebra::{DMatrix, UnitQuaternion, Vector3};

    /// The precise directions of a Cartesian track are those its precision weights: with the
    /// x position's precision zero (and the rest positive), the projector is `I - e_x e_x^T`
    /// (the Cartesian residual's position block is the identity in the twist, decoupled from
    /// the orientation), symmetric and idempotent; with a full precision, `I`.
    #[test]
    fn precise_directions_leave_the_unweighted_twists_free() {
        let pose = |_: f64| Pose3 {
            position: Vector3::new(0.4, -0.1, 0.3),
            orientation: UnitQuaternion::from_scaled_axis(Vector3::new(0.2, -0.4, 0.7)),
        };
        let x = Pose3 {
            position: Vector3::new(0.35, 0.0, 0.25),
            orientation: UnitQuaternion::from_scaled_axis(Vector3::new(0.1, -0.3, 0.9)),
        };
        let free_x = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&[
            0.0, 1e3, 1e3, 10.0, 10.0, 10.0,
        ]));
        for (precision, expected_rank) in [(free_x, 5), (DMatrix::identity(6, 6) * 1e3, 6)] {
            let track = super::cartesian_track(10, pose, |_| precision.clone());
            let c = ManifoldLqr::new(track, 2.0, TrackingSettings::default()).expect("lqr");
            let p = c.precise_directions(&x, 0.5, 1e-6).expect("projector");
            assert!((p - p.transpose()).amax() < 1e-12);
            assert!((p * p - p).amax() < 1e-9);
            assert!(
                (p.trace() - expected_rank as f64).abs() < 1e-9,
                "{}",
                p.trace()
            );
            if expected_rank == 5 {
                let mut e = nalgebra::Vector6::zeros();
                e[0] = 1.0;
                assert!((p * e).norm() < 1e-9, "{}", p * e);
                e[0] = 0.0;
                e[1] = 1.0;
                assert!((p * e - e).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn the_point_mass_follows_a_moving_reference_within_the_rate_limit() {
        // A Cartesian reference moving 0.3 m along x over T = 2 s, precision 1e3 throughout.
        let path = |s: f64| Vector3::new(0.3 * s, 0.1, 0.2);
        let track = super::cartesian_track(
            50,
            |s| super::at_position(path(s)),
            |_| DMatrix::identity(6, 6) * 1e3,
        );
        let settings = TrackingSettings::default();
        let c = ManifoldLqr::new(track, 2.0, settings).expect("lqr");
        let mut x = Pose3 {
            position: Vector3::new(-0.2, 0.3, 0.1),
            orientation: UnitQuaternion::from_scaled_axis(Vector3::new(0.3, 0.0, 0.0)),
        };
        let mut limited = 0;
        let steps = 200;
        for k in 0..steps {
            let s = k as f64 / steps as f64;
            let cmd = c.command(&x, s).expect("command");
            let dp = (cmd.pose.position - x.position).norm();
            assert!(
                dp <= settings.max_linear_speed * settings.dt * (1.0 + 1e-12),
                "{dp}"
            );
            let dr = cmd.pose.orientation.angle_to(&x.orientation);
            assert!(
                dr <= settings.max_angular_speed * settings.dt * (1.0 + 1e-9),
                "{dr}"
            );
            limited += usize::from(cmd.limited);
            x = cmd.pose;
        }
        // The start is 0.3 m off: the first commands are limited, the end is on the reference.
        assert!(limited > 0);
        let err = (x.position - path(1.0)).norm();
        assert!(err < 5e-3, "{err}");
        assert!(x.orientation.angle() < 1e-2);
    }

    /// The optimal strategy of a skill whose stages select several systems (the baseball:
    /// cylindrical-z, then spherical) costs `sum_i h_i(s) |Log_{x_{d,n*_i}(s)}(phi_{n*_i}(x))|^2`
    /// weighted by `Q_{n*_i,i}`: each stage in its own system. Checked against that sum
    /// written out from the skill's stages, at knots on both sides of the switch, for a pose
    /// off both references; a single-system skill's track is its own single part.
    #[test]
    fn the_optimal_cost_sums_each_stage_in_its_own_system() {
        use geomimic::control::{Knot, PhaseSettings, estimate_phase};
        let skill = crate::common::baseball_skill();
        let track = Track::from_skill(skill, Strategy::Optimal).expect("track");
        assert_eq!(track.parts().len(), 2);
        let can = crate::common::chips_can_skill();
        let single = Track::from_skill(can, Strategy::Optimal).expect("track");
        assert_eq!(single.parts(), std::slice::from_ref(&single));
        // A regulariser of 1e12 pins the estimate to the previous phase to within ~1e-9,
        // which moves the cost by a relative ~1e-8.
        let pinned = PhaseSettings {
            lambda: 1e12,
            ..PhaseSettings::default()
        };
        let mut checked = 0;
        let step = (track.knots.len() / 7).max(1);
        for j in (0..track.knots.len()).step_by(step) {
            let s = track.knots[j].phase;
            let pose = Pose3 {
                position: Vector3::new(0.12, -0.05, 0.16),
                orientation: UnitQuaternion::from_euler_angles(2.8, 0.3, -0.4),
            };
            let h = skill.responsibilities(s);
            let mut expected = 0.0;
            for (stage, w) in skill.stages.iter().zip(&h) {
                let n = stage.selected;
                let own = Track::from_skill(skill, Strategy::System(n)).expect("track");
                let knot = Knot {
                    phase: s,
                    system: n,
                    point: skill.reference_point(n, s).expect("point"),
                    precision: stage.fit(n).expect("fit").precision.clone(),
                };
                expected += w * own.tracking_cost(&knot, &pose);
            }
            let got = estimate_phase(&track, &pose, Some(s), &pinned).expect("phase");
            assert!((got.phase - s).abs() < 1e-7, "phase {} != {s}", got.phase);
            assert!(
                (got.tracking_cost - expected).abs() <= 1e-6 * expected.abs().max(1.0),
                "phase {s}: cost {} != {expected}",
                got.tracking_cost
            );
            checked += 1;
        }
        assert!(checked >= 5);
    }

    /// A switch is a hand-over (DESIGN, "Manifold LQR"): at the baseball's switch from
    /// cylindrical-z to spherical the command for a fixed pose changes continuously with the
    /// phase, while the two systems' own commands there stand centimetres apart (a switch
    /// from one to the other would jump by that much). Speed limits lifted, so that the
    /// limiter cannot hide a jump.
    #[test]
    fn the_command_hands_over_at_a_switch_without_a_jump() {
        let skill = crate::common::baseball_skill();
        let settings = TrackingSettings {
            max_linear_speed: 1e6,
            max_angular_speed: 1e6,
            ..TrackingSettings::default()
        };
        let lqr = |strategy| {
            let track = Track::from_skill(skill, strategy).expect("track");
            ManifoldLqr::new(track, skill.duration, settings).expect("lqr")
        };
        let optimal = lqr(Strategy::Optimal);
        // The switch: the first phase of the grid whose system differs from the first one's.
        let knots = &optimal.track().knots;
        let switch = knots
            .iter()
            .find(|k| k.system != knots[0].system)
            .expect("a switch")
            .phase;
        let cz = System::Cylindrical(Axis::Z);
        let x = cz
            .decode3(skill.reference_point(cz, switch).expect("point").as_slice())
            .expect("pose");
        let apart = |a: &Pose3, b: &Pose3| {
            (
                (a.position - b.position).norm(),
                a.orientation.angle_to(&b.orientation),
            )
        };
        let own = |n| {
            lqr(Strategy::System(n))
                .command(&x, switch)
                .expect("command")
                .pose
        };
        let (dp, dr) = apart(&own(cz), &own(System::Spherical));
        assert!(dp > 0.02 || dr > 0.2, "the systems agree: {dp} m, {dr} rad");
        let eps = 1e-4;
        let before = optimal.command(&x, switch - eps).expect("command").pose;
        let after = optimal.command(&x, switch + eps).expect("command").pose;
        let (dp, dr) = apart(&before, &after);
        assert!(
            dp < 1e-3 && dr < 1e-2,
            "the command jumps: {dp} m, {dr} rad"
        );
    }

    #[test]
    fn a_push_round_the_can_is_kept_and_a_push_off_the_radius_is_rejected() {
        let skill = crate::common::chips_can_skill();
        let cz = System::Cylindrical(Axis::Z);
        let track = Track::from_skill(skill, Strategy::System(cz)).expect("track");
        let c = ManifoldLqr::new(track, skill.duration, TrackingSettings::default()).expect("lqr");
        let phase = 0.3;
        let on = cz
            .decode3(skill.reference_point(cz, phase).expect("point").as_slice())
            .expect("pose");
        let angle = |p: &Pose3| p.position.y.atan2(p.position.x);
        let radius = |p: &Pose3| p.position.x.hypot(p.position.y);
        // Turned 1 rad round the can: the command keeps the new angle.
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0);
        let pushed = Pose3 {
            position: turn * on.position,
            orientation: turn * on.orientation,
        };
        let cmd = c.command(&pushed, phase).expect("command");
        assert!(
            (angle(&cmd.pose) - angle(&pushed)).abs() < 1e-3,
            "angle pulled back: {} -> {} (reference {} -> {})",
            angle(&pushed),
            angle(&cmd.pose),
            angle(&on),
            angle(
                &cz.decode3(
                    skill
                        .reference_point(cz, phase + 0.01 / skill.duration)
                        .expect("point")
                        .as_slice()
                )
                .expect("pose")
            )
        );
        // Pushed 3 cm out from the axis: the command pulls the radius back.
        let out = Pose3 {
            position: on.position * (1.0 + 0.03 / radius(&on)),
            ..on
        };
        let cmd = c.command(&out, phase).expect("command");
        assert!(
            radius(&cmd.pose) < radius(&out) - 1e-3,
            "radius not restored"
        );
    }
}

/// At a joint limit the other joints take over the clamped joint's share of the twist (the
/// clamping loop): the Panda's wrist (joint 6) at its lower limit, asked to pitch the hand back
/// about +y. Simply clamping the DLS step loses the pitch; the loop keeps most of it, and the
/// clamped joint ends exactly at its limit.
#[test]
fn dls_at_a_limit_gives_the_clamped_joints_share_to_the_others() {
    use geomimic::control::{ImpedanceSettings, dls_step, dls_velocities, frame_pose, pose_error};
    let robot = geomimic::robot::Robot::panda().expect("panda");
    let chain = robot.chain(robot.default_frame()).expect("chain");
    let mut q = geomimic::robot::PANDA_HOME.to_vec();
    let lo = chain.joints[5].bounds().0;
    q[5] = lo + 1e-4;
    let settings = ImpedanceSettings::default();
    let twist = nalgebra::Vector6::new(0.0, 0.0, 0.0, 0.0, 0.5, 0.0);
    let dt = settings.dt;
    let start = frame_pose(&chain, &q);
    let achieved = |q1: &[f64]| pose_error(&frame_pose(&chain, q1), &start) / dt;
    // Clamping alone.
    let jac = chain
        .forward(&q, true)
        .expect("fk")
        .jacobian
        .expect("jacobian");
    let qdot = dls_velocities(&jac, &twist, &q, None, &settings);
    let clamped: Vec<f64> = q
        .iter()
        .zip(&chain.joints)
        .zip(qdot.iter())
        .map(|((qi, j), v)| j.clamp(qi + dt * v))
        .collect();
    assert_eq!(clamped[5], lo, "the wrist would pass its limit");
    let lost = (achieved(&clamped) - twist).norm() / twist.norm();
    // The loop.
    let stepped = dls_step(&chain, &q, &twist, None, &settings);
    assert_eq!(stepped[5], lo);
    let kept = (achieved(&stepped) - twist).norm() / twist.norm();
    assert!(lost > 0.15, "clamping alone keeps the twist: {lost}");
    assert!(
        kept < 0.1 && kept < lost / 2.0,
        "loop {kept}, clamping {lost}"
    );
    // Away from any limit the loop changes nothing.
    let home = geomimic::robot::PANDA_HOME.to_vec();
    let jac = chain
        .forward(&home, true)
        .expect("fk")
        .jacobian
        .expect("jacobian");
    let free: Vec<f64> = dls_velocities(&jac, &twist, &home, None, &settings)
        .iter()
        .zip(&home)
        .map(|(v, qi)| qi + dt * v)
        .collect();
    assert_eq!(dls_step(&chain, &home, &twist, None, &settings), free);
}

#[test]
fn trial_settings_files_set_the_plans_ilqr_and_name_a_bad_value() {
    use geomimic::replay::TrialSettings;
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("trial.toml");
    std::fs::write(&path, "[ilqr]\nmax_iterations = 50\nbarrier_growth = 1.0\n").expect("write");
    let s = TrialSettings::from_file(&path).expect("settings");
    assert_eq!((s.ilqr.max_iterations, s.ilqr.barrier_growth), (50, 1.0));
    // What the file leaves out keeps its default.
    assert_eq!(
        s.ilqr.barrier_weight,
        geomimic::control::IlqrSettings::default().barrier_weight
    );
    std::fs::write(&path, "[ilqr]\nmax_barrier_weight = 1.0\n").expect("write");
    assert!(matches!(
        TrialSettings::from_file(&path),
        Err(Error::Settings(SettingsError::Invalid {
            field: "ilqr.max_barrier_weight",
            ..
        }))
    ));
    std::fs::write(&path, "[ilqr]\nbarrier = 1.0\n").expect("write");
    assert!(matches!(
        TrialSettings::from_file(&path),
        Err(Error::Settings(SettingsError::Toml { .. }))
    ));
}

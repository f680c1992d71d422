//! Controllers: the Riccati recursion over 4,000 steps of a 6-D point mass (time-varying Q), one
//! kinematic iLQR iteration of the Panda with 100 knots, one impedance + DLS + FK step, and one
//! closed-loop step (phase, manifold LQR command, impedance, DLS, FK).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use geomimic::control::{
    BackwardPass, EndEffector, IlqrProblem, IlqrSettings, ImpedanceSettings, Knot, LqrProblem,
    ManifoldLqr, PhaseSettings, Track, TrackingSettings, dls_step, estimate_phase, frame_pose,
    impedance_step, pose_error,
};
use geomimic::coords::{Axis, Pose3, System};
use geomimic::robot::{PANDA_HOME, Robot};
use geomimic::skill::{AnalysisSettings, Strategy, analyze};
use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3, Vector6};

fn bench(c: &mut Criterion) {
    let steps = 4000;
    let q: Vec<DMatrix<f64>> = (0..=steps)
        .map(|t| {
            let w = 1.0 + (t as f64 * 0.01).sin().abs();
            DMatrix::from_fn(6, 6, |i, j| if i == j { w * (1 + i) as f64 } else { 0.01 })
        })
        .collect();
    let problem = LqrProblem::point_mass(6, 0.001, q, 0.01);
    let mut group = c.benchmark_group("control");
    group.bench_function("riccati_6d_4000_steps", |b| {
        b.iter(|| black_box(problem.solve().expect("solve")))
    });

    // One Gauss-Newton iteration (linearisation of every knot and the backward pass) of the
    // Panda tracking a moving Cartesian reference over 100 knots.
    let robot = Robot::panda().expect("panda");
    let chain = robot.chain(robot.default_frame()).expect("chain");
    let start = frame_pose(&chain, &PANDA_HOME);
    let knots = (0..100)
        .map(|k| {
            let s = k as f64 / 99.0;
            let pose = Pose3 {
                position: start.position + Vector3::new(0.1 * s, -0.2 * s, 0.05 * s),
                orientation: UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.5 * s))
                    * start.orientation,
            };
            Knot {
                phase: s,
                system: System::Cartesian,
                point: DVector::from_vec(System::Cartesian.encode3(&pose).expect("encode")),
                precision: DMatrix::identity(6, 6) * 1e3,
            }
        })
        .collect();
    let track = Track::new(geomimic::coords::Dimension::Spatial, knots).expect("track");
    let ilqr = IlqrProblem {
        chain: &chain,
        track: &track,
        world_t_object: Pose3 {
            position: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
        },
        dt: 0.04,
        r: vec![1e-3; 7],
        q0: PANDA_HOME.to_vec(),
    };
    let settings = IlqrSettings::default();
    group.bench_function("ilqr_iteration_panda_100_knots", |b| {
        b.iter(|| {
            black_box(
                ilqr.first_step(&settings, BackwardPass::Recursive)
                    .expect("step"),
            )
        })
    });

    // One 1 kHz step of the impedance model, DLS to the joints and FK of the result.
    let s = ImpedanceSettings::default();
    let s_imp = s.clone();
    let command = Pose3 {
        position: start.position + Vector3::new(0.01, 0.0, 0.0),
        ..start
    };
    let ee = EndEffector {
        pose: start,
        twist: Vector6::zeros(),
    };
    group.bench_function("fk_with_jacobian_panda", |b| {
        b.iter(|| black_box(chain.forward_unchecked(black_box(&PANDA_HOME), true)))
    });
    group.bench_function("impedance_dls_fk_step", |b| {
        b.iter(|| {
            let next = impedance_step(&ee, &command, &Vector6::zeros(), &s);
            let q = dls_step(&chain, &PANDA_HOME, &next.twist, Some(&PANDA_HOME), &s);
            black_box(pose_error(&next.pose, &frame_pose(&chain, &q)))
        })
    });
    // One closed-loop step on the chips can's skill (cylindrical-z): phase estimate, manifold
    // LQR command, impedance step, DLS, FK (the world and object frames coincide here).
    let analysis = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("analyses/grasp-3d-chips_can.toml");
    if let Ok((skill, _)) = AnalysisSettings::from_file(&analysis).and_then(|a| analyze(&a)) {
        let cz = System::Cylindrical(Axis::Z);
        let track = Track::from_skill(&skill, Strategy::System(cz)).expect("track");
        let lqr = ManifoldLqr::new(track.clone(), skill.duration, TrackingSettings::default())
            .expect("lqr");
        let phase = PhaseSettings::default();
        let x = cz
            .decode3(skill.reference_point(cz, 0.3).expect("point").as_slice())
            .expect("pose");
        let ee = EndEffector {
            pose: x,
            twist: Vector6::zeros(),
        };
        group.bench_function("phase_estimate_chips_can", |b| {
            b.iter(|| black_box(estimate_phase(&track, &ee.pose, Some(0.3), &phase)))
        });
        group.bench_function("lqr_command_chips_can", |b| {
            b.iter(|| black_box(lqr.command(&ee.pose, 0.3)))
        });
        // One whole trial (start draw, placement, closed loop at 1 kHz until settled or
        // 1.5 T, the verdict) of the optimal strategy on the chips can.
        let spec: geomimic::object::ObjectSpec =
            "cylinder:radius=0.0375,height=0.23".parse().expect("spec");
        let setup = geomimic::replay::TrialSetup {
            skill: &skill,
            strategy: Strategy::Optimal,
            chain: &chain,
            home: &PANDA_HOME,
            object: &spec,
        };
        let trial_settings = geomimic::replay::TrialSettings::default();
        group.sample_size(10);
        group.bench_function("trial_chips_can_optimal", |b| {
            b.iter(|| {
                let mut rng = geomimic::rng::Rng::new(102);
                black_box(
                    geomimic::replay::run_trial(&setup, &trial_settings, &[], &mut rng)
                        .expect("trial"),
                )
            })
        });
        group.sample_size(100);
        group.bench_function("closed_loop_step_chips_can", |b| {
            b.iter(|| {
                let s = estimate_phase(&track, &ee.pose, Some(0.3), &phase).expect("phase");
                let cmd = lqr.command(&ee.pose, s.phase).expect("command");
                let next = impedance_step(&ee, &cmd.pose, &Vector6::zeros(), &s_imp);
                let q = dls_step(&chain, &PANDA_HOME, &next.twist, Some(&PANDA_HOME), &s_imp);
                black_box(frame_pose(&chain, &q))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Shared control with adaptive virtual guides (`geomimic guide`, paper Sec. 5.6): intention,
//! compliance beyond the threshold, the can's do-not-matter freedom, determinism and bad input.

use geomimic::rng::Rng;
use geomimic::robot::{PANDA_HOME, Robot};
use geomimic::shared_control::{
    GuideObject, GuideSettings, OperatorSpec, fade, place_objects, plan_operator, probe_stiffness,
    run_guided_trial,
};

use crate::common::{baseball_skill, chips_can_skill, fails, geomimic, tree};

/// The Panda's chain and the two placed objects (chips can, baseball) of seed 0.
fn setup(settings: &GuideSettings) -> (geomimic::robot::Chain, Vec<GuideObject<'static>>) {
    let robot = Robot::panda().expect("panda");
    let chain = robot.chain(robot.default_frame()).expect("chain");
    let skills = [chips_can_skill(), baseball_skill()];
    let placed = place_objects(&skills, &chain, &PANDA_HOME, settings, &mut Rng::new(0))
        .expect("placements");
    let objects = skills
        .iter()
        .zip(&placed)
        .map(|(s, wo)| GuideObject::new(s, *wo, settings).expect("guide"))
        .collect();
    (chain, objects)
}

fn start(chain: &geomimic::robot::Chain) -> nalgebra::Vector3<f64> {
    geomimic::control::frame_pose(chain, &PANDA_HOME).position
}

/// Plans trial `trial` of `operator` (its stream seeded `seed`) and runs it with the guides.
fn guided_trial(
    chain: &geomimic::robot::Chain,
    objects: &[GuideObject<'_>],
    settings: &GuideSettings,
    operator: &OperatorSpec,
    trial: usize,
    seed: u64,
) -> geomimic::shared_control::GuideRun {
    let plan =
        plan_operator(objects, &start(chain), operator, trial, &mut Rng::new(seed)).expect("plan");
    run_guided_trial(objects, chain, &PANDA_HOME, settings, operator, &plan, true).expect("trial")
}

/// An operator who switches from the baseball to the chips can: the recognised object follows
/// within the stated delay, the time the operator's target needs to cover the way between the
/// two pre-grasp points at its speed plus 1 s of the arm's lag behind the target. Before the
/// switch the baseball is recognised, after it the can.
#[test]
fn intention_switches_from_one_object_to_the_other_when_the_operator_does() {
    let settings = GuideSettings::default();
    let (chain, objects) = setup(&settings);
    let operator = OperatorSpec {
        switch: 1.0,
        ..OperatorSpec::default()
    };
    // Trial 1 starts with object 1, the baseball. The operator switches once the hand is near
    // the first pre-grasp point, which the guide towards the baseball's grasps may keep it
    // from (the noise's seed decides): the first of ten seeds in which the operator switches.
    let run = (5..15)
        .map(|seed| guided_trial(&chain, &objects, &settings, &operator, 1, seed))
        .find(|run| run.goal_times.len() == 2)
        .expect("the operator switched in one of ten seeds");
    let plan = &run.plan;
    assert_eq!(
        plan.goals.iter().map(|g| g.object).collect::<Vec<_>>(),
        [1, 0]
    );
    let t_switch = run.goal_times[1];
    let at_switch = run
        .samples
        .iter()
        .find(|s| s.t >= t_switch)
        .expect("sample at the switch");
    assert_eq!(
        at_switch.intention.object,
        Some(1),
        "the baseball before the switch"
    );
    let way = (nalgebra::Vector3::from(plan.goals[0].pre_grasp)
        - nalgebra::Vector3::from(plan.goals[1].pre_grasp))
    .norm();
    let bound = way / operator.speed + 1.0;
    let delay = run.switch_delay().expect("the can is recognised");
    assert!(
        delay <= bound,
        "switch recognised after {delay} s, bound {bound} s"
    );
    // Once recognised, the can stays recognised to the end.
    let after: Vec<_> = run
        .samples
        .iter()
        .filter(|s| s.t >= t_switch + delay)
        .collect();
    assert!(after.iter().all(|s| s.intention.object == Some(0)));
    assert!(run.verdict.success, "{}", run.verdict.reason);
}

/// Beyond the threshold the impedance has zero stiffness and commands `-Kv v` exactly, `Kv` the
/// paper's `sqrt(2 Kp) / 2` of the default `Kp` (by hand: sqrt(2400) / 2 = 24.4949 N s/m,
/// sqrt(200) / 2 = 7.0711 N m s/rad); within half the threshold the full stiffness.
#[test]
fn beyond_the_threshold_the_commanded_force_is_damping_only() {
    let settings = GuideSettings::default();
    let (chain, objects) = setup(&settings);
    let operator = OperatorSpec::default();
    let run = guided_trial(&chain, &objects, &settings, &operator, 0, 3);
    let kv = [24.494_897_427_831_78; 3]
        .into_iter()
        .chain([7.071_067_811_865_475; 3])
        .collect::<Vec<_>>();
    let outside: Vec<_> = run
        .samples
        .iter()
        .filter(|s| s.intention.distance > settings.threshold)
        .collect();
    assert!(
        outside.len() > 10,
        "the trial starts outside every threshold"
    );
    for s in &outside {
        assert_eq!(s.intention.object, None);
        assert_eq!(s.stiffness, [0.0; 6]);
        for i in 0..6 {
            let expected = -kv[i] * s.twist[i];
            assert!(
                (s.guide_wrench[i] - expected).abs() <= 1e-12 * (1.0 + expected.abs()),
                "t {}: {:?} vs -Kv v {:?}",
                s.t,
                s.guide_wrench,
                s.twist
            );
        }
    }
    let inside = run
        .samples
        .iter()
        .filter(|s| s.intention.distance < 0.5 * settings.threshold)
        .count();
    assert!(inside > 10);
    for s in run
        .samples
        .iter()
        .filter(|s| s.intention.distance < 0.5 * settings.threshold)
    {
        assert_eq!(s.stiffness, settings.trial.impedance.stiffness);
    }
    // The fade between: 1 at half the threshold, 0 at it, halfway at three quarters.
    assert_eq!(fade(0.075, 0.15), 1.0);
    assert_eq!(fade(0.15, 0.15), 0.0);
    assert!((fade(0.1125, 0.15) - 0.5).abs() < 1e-12);
}

/// Near the can the guide is stiff along the radius and the axis and nearly free round the
/// axis (below 10 % of the radial stiffness, the force per cm), and an arm turned 30 degrees
/// round the can comes to point at its axis again.
#[test]
fn the_can_guide_leaves_the_circumference_free() {
    let settings = GuideSettings::default();
    let (_, objects) = setup(&settings);
    let (stiffness, pointing) = probe_stiffness(&objects[0], 0.9, &settings).expect("probe");
    let get = |d: &str| {
        stiffness
            .iter()
            .find(|s| s.direction.name() == d)
            .map(|s| s.newton_per_cm)
            .expect("direction")
    };
    let (radial, round, axial) = (get("radial"), get("circumferential"), get("axial"));
    // Kp = 1200 N/m is 12 N/cm: a precise direction is held with about that.
    assert!(radial > 5.0 && radial <= 12.0 + 1e-9, "{radial}");
    assert!(axial > 5.0, "{axial}");
    assert!(
        round.abs() < 0.1 * radial,
        "round {round} vs radial {radial}"
    );
    let pointing = pointing.expect("a cylinder");
    assert!(pointing < 5.0, "{pointing} deg off the axis");
}

/// The analysis files of the two skills, written once as `analysis.json` (so that each run of
/// the binary reads them instead of analysing again).
fn analyses(dir: &std::path::Path) -> (String, String) {
    let can = dir.join("can.json");
    let ball = dir.join("ball.json");
    std::fs::write(&can, chips_can_skill().to_json().expect("json")).expect("write");
    std::fs::write(&ball, baseball_skill().to_json().expect("json")).expect("write");
    (can.display().to_string(), ball.display().to_string())
}

/// The same seed gives the same bytes: tables, runs, figures, page and summary (the `.rrd` the
/// same chunks).
#[test]
fn the_same_seed_gives_the_same_bytes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (can, ball) = analyses(dir.path());
    let out = |name: &str| dir.path().join(name).display().to_string();
    for name in ["a", "b"] {
        let o = geomimic(&[
            "guide",
            &can,
            &ball,
            "--trials",
            "2",
            "--record",
            "all",
            "--seed",
            "4",
            "--out",
            &out(name),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // Each `.rrd` as its decoded chunks: Rerun's encoder does not write the same bytes twice
    // (see `geomimic::report::rrd`).
    let files = |d: &str| -> Vec<(std::path::PathBuf, Vec<u8>)> {
        let root = dir.path().join(d);
        tree(&root)
            .into_iter()
            .map(|(p, bytes)| {
                if p.extension().is_some_and(|e| e == "rrd") {
                    let (stores, chunks) = crate::bundle::rrd_chunks(&root.join(&p));
                    assert!(chunks.len() > 20, "{} chunks", chunks.len());
                    (p, format!("{stores:?}\n{chunks:?}").into_bytes())
                } else {
                    (p, bytes)
                }
            })
            .collect()
    };
    let a = files("a");
    for f in [
        "runs/guided/trial-1.mcap",
        "runs/compliant/trial-1.mcap",
        "figures/guide.png",
        "guide.rrd",
        "index.html",
        "tables/guide.csv",
        "tables/stiffness.csv",
    ] {
        assert!(a.iter().any(|(p, _)| p.ends_with(f)), "{f} written");
    }
    let b = files("b");
    let names =
        |t: &[(std::path::PathBuf, Vec<u8>)]| t.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b));
    for ((p, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{} differs", p.display());
    }
    // Not overwritten without --force.
    fails(
        &["guide", &can, &ball, "--trials", "1", "--out", &out("a")],
        &["already exists", "--force"],
    );
}

/// Bad input exits 1 with a message: one skill only, overlapping placements, an unknown
/// operator key.
#[test]
fn bad_guide_input_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (can, ball) = analyses(dir.path());
    let out = dir.path().join("out").display().to_string();
    fails(&["guide", &can, "--out", &out], &["two or more analyses"]);
    fails(
        &[
            "guide",
            &can,
            &ball,
            "--placements",
            "0.4,0.1,0.3;0.42,0.12,0.3",
            "--out",
            &out,
        ],
        &["--placements", "overlap"],
    );
    for (spec, count) in [
        ("0.4,0.1,0.3", 1),
        ("0.4,0.3,0.3;0.4,-0.3,0.3;0.2,0.0,0.3", 3),
    ] {
        fails(
            &["guide", &can, &ball, "--placements", spec, "--out", &out],
            &["--placements", &format!("{count} positions for 2 analyses")],
        );
    }
    fails(
        &[
            "guide",
            &can,
            &ball,
            "--operator",
            "speed=0.1,grip=3",
            "--out",
            &out,
        ],
        &["--operator", "unknown key `grip`"],
    );
    fails(
        &[
            "guide",
            &can,
            &ball,
            "--operator",
            "speed=-1",
            "--out",
            &out,
        ],
        &["operator.speed", "positive"],
    );
    assert!(!std::path::Path::new(&out).exists(), "nothing written");
}

//! The whole of Table 4: 1,800 closed-loop trials (six `grasp-3d` objects, 50 trials of each of
//! the six strategies, impedance controller, recording off) through `run_sweep`, as
//! `geomimic replay analyses/grasp-3d-*.toml --record none` runs them (the analyses themselves
//! are not timed). Trials per second follow from it; the control step inside a trial is in
//! `benches/control.rs` (`closed_loop_step_chips_can`).

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use geomimic::replay::TrialSettings;
use geomimic::replay::sweep::{Controller, SweepPlan, run_sweep, strategies};
use geomimic::robot::{PANDA_HOME, Robot};
use geomimic::skill::{AnalysisSettings, analyze};

const OBJECTS: [&str; 6] = [
    "chips_can",
    "baseball",
    "bowl",
    "rubiks_cube",
    "cracker_box",
    "pitcher_handle",
];

fn bench(c: &mut Criterion) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let skills: Vec<_> = OBJECTS
        .iter()
        .map(|o| {
            let s = AnalysisSettings::from_file(&root.join(format!("analyses/grasp-3d-{o}.toml")))
                .expect("settings");
            analyze(&s).expect("analysis").0
        })
        .collect();
    let robot = Robot::panda().expect("panda");
    let chain = robot.chain(robot.default_frame()).expect("chain");
    let plans: Vec<SweepPlan> = skills
        .iter()
        .map(|s| SweepPlan {
            strategies: strategies(s, "all").expect("strategies"),
            trials: 50,
            seed: 0,
            controller: Controller::Impedance,
            perturbations: Vec::new(),
            shard: None,
            settings: TrialSettings::default(),
        })
        .collect();
    let total: usize = plans.iter().map(|p| p.jobs().len()).sum();
    assert_eq!(total, 1800);
    let mut group = c.benchmark_group("replay");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(90));
    group.bench_function("table4_1800_trials", |b| {
        b.iter(|| {
            let mut successes = 0;
            for (skill, plan) in skills.iter().zip(&plans) {
                let ok = run_sweep(skill, &chain, &PANDA_HOME, plan, |t| {
                    Ok(t.verdict().success)
                })
                .expect("sweep");
                successes += ok.iter().filter(|s| **s).count();
            }
            black_box(successes)
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

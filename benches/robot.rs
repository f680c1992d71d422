//! Forward kinematics and the geometric Jacobian of the built-in Panda.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use geomimic::robot::Robot;

fn bench_fk(c: &mut Criterion) {
    let Ok(robot) = Robot::panda() else {
        return;
    };
    let Ok(chain) = robot.chain("panda_hand_tcp") else {
        return;
    };
    let q = [0.1, -0.6, 0.2, -2.2, 0.05, 1.7, 0.8];
    c.bench_function("panda_fk", |b| {
        b.iter(|| chain.forward_unchecked(black_box(&q), false))
    });
    c.bench_function("panda_fk_jacobian", |b| {
        b.iter(|| chain.forward_unchecked(black_box(&q), true))
    });
}

criterion_group!(benches, bench_fk);
criterion_main!(benches);

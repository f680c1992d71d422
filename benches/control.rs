//! Controllers: the Riccati recursion over 4,000 steps of a 6-D point mass (time-varying Q).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use geomimic::control::LqrProblem;
use nalgebra::DMatrix;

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
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

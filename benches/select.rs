//! Fitting and selecting over the five 3-D candidates for 1,000 and 100,000 poses.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use geomimic::coords::{Pose3, PoseSet};
use geomimic::select::{SelectSettings, select};
use nalgebra::{UnitQuaternion, Vector3};

/// Deterministic side grasps of a can: golden-angle directions, radius, height and orientation
/// wobbling with incommensurate frequencies.
fn can_poses(n: usize) -> PoseSet {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let point = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2);
    PoseSet::Spatial(
        (0..n)
            .map(|i| {
                let t = i as f64;
                let theta = t * golden;
                let r = 0.08 + 0.003 * (1.7 * t).sin();
                let h = 0.05 + 0.01 * (2.3 * t).cos();
                let wobble = Vector3::new((3.1 * t).sin(), (4.3 * t).cos(), (5.9 * t).sin()) * 0.05;
                Pose3 {
                    position: Vector3::new(r * theta.cos(), r * theta.sin(), h),
                    orientation: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta)
                        * point
                        * UnitQuaternion::from_scaled_axis(wobble),
                }
            })
            .collect(),
    )
}

fn bench_select(c: &mut Criterion) {
    let mut group = c.benchmark_group("select_5_candidates");
    group.sample_size(10);
    for n in [1_000usize, 100_000] {
        let poses = can_poses(n);
        let settings = SelectSettings::default();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &poses, |b, poses| {
            b.iter(|| select(black_box(poses), &settings))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_select);
criterion_main!(benches);

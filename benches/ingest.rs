//! Ingest throughput: a CSV of demonstrated poses into an MCAP recording (poses per second).

use std::fmt::Write as _;
use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use geomimic::ingest::{DemoOptions, ingest_demos};

fn bench_ingest(c: &mut Criterion) {
    let Ok(dir) = tempfile::tempdir() else {
        return;
    };
    let n = 200_000usize;
    let mut text = String::from("t,x,y,z,qw,qx,qy,qz\n");
    for i in 0..n {
        let t = i as f64 * 0.001;
        let (s, co) = (t.sin(), t.cos());
        let _ = writeln!(
            text,
            "{:.3},{},{},{},{},0,0,{}",
            t,
            0.1 * co,
            0.1 * s,
            0.05 + 0.01 * s,
            (t / 2.0).cos(),
            (t / 2.0).sin()
        );
    }
    let src = dir.path().join("poses.csv");
    if std::fs::write(&src, text).is_err() {
        return;
    }
    let out = dir.path().join("out");
    let opts = DemoOptions {
        force: true,
        ..DemoOptions::default()
    };
    let mut group = c.benchmark_group("ingest_csv_to_mcap");
    group.sample_size(10);
    group.throughput(Throughput::Elements(n as u64));
    group.bench_function("200k_poses", |b| {
        b.iter(|| ingest_demos(black_box(&src), &out, &opts))
    });
    group.finish();
}

criterion_group!(benches, bench_ingest);
criterion_main!(benches);

//! Ingest throughput: a CSV of demonstrated poses into an MCAP recording (poses per second),
//! end to end as `geomimic ingest demos` runs it: read and hash the file, parse and validate
//! it, write and compress the recording, flush it to disk and rename it. The goal is over a
//! million poses per second on one core: `taskset -c 0 cargo bench --bench ingest`.
//!
//! Two inputs of 200k poses on a helix: values printed in full (shortest round-trip text, 17
//! significant digits, the hardest case for the parser, the JSON and zstd) and values with six
//! decimals (micrometres, as motion capture exports them).

use std::fmt::Write as _;
use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use geomimic::ingest::{DemoOptions, ingest_demos};

/// `n` rows of `t,x,y,z,qw,qx,qy,qz`: times in milliseconds, values with `decimals` decimals
/// (`None`: shortest round-trip text).
fn table(n: usize, decimals: Option<usize>) -> String {
    let mut text = String::from("t,x,y,z,qw,qx,qy,qz\n");
    for i in 0..n {
        let t = i as f64 * 0.001;
        let (s, co) = (t.sin(), t.cos());
        let row = [
            0.1 * co,
            0.1 * s,
            0.05 + 0.01 * s,
            (t / 2.0).cos(),
            0.0,
            0.0,
            (t / 2.0).sin(),
        ];
        let _ = write!(text, "{t:.3}");
        for v in row {
            let _ = match decimals {
                Some(d) => write!(text, ",{v:.d$}"),
                None => write!(text, ",{v}"),
            };
        }
        text.push('\n');
    }
    text
}

fn bench_ingest(c: &mut Criterion) {
    let Ok(dir) = tempfile::tempdir() else {
        return;
    };
    let n = 200_000usize;
    let opts = DemoOptions {
        force: true,
        ..DemoOptions::default()
    };
    let mut group = c.benchmark_group("ingest_csv_to_mcap");
    group.sample_size(10);
    group.throughput(Throughput::Elements(n as u64));
    for (name, decimals) in [("200k_poses", None), ("200k_poses_6_decimals", Some(6))] {
        let src = dir.path().join(format!("{name}.csv"));
        if std::fs::write(&src, table(n, decimals)).is_err() {
            return;
        }
        let out = dir.path().join(name);
        group.bench_function(name, |b| {
            b.iter(|| ingest_demos(black_box(&src), &out, &opts))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_ingest);
criterion_main!(benches);

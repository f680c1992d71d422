//! The whole analysis of `grasp-3d` (six objects) and one EM run of a staging GMM.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use geomimic::skill::{AnalysisSettings, TakeData, analyze_takes};
use geomimic::stats::{GmmSettings, fit_gmm};
use geomimic::store::expand_recordings;
use nalgebra::DMatrix;

const OBJECTS: [&str; 6] = [
    "chips_can",
    "baseball",
    "bowl",
    "rubiks_cube",
    "cracker_box",
    "pitcher_handle",
];

fn takes(object: &str) -> Option<Vec<TakeData>> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("recordings/grasp-3d");
    let files = expand_recordings(&[dir.join(format!("{object}-demo-*.mcap"))]).ok()?;
    files.iter().map(|f| TakeData::read(f).ok()).collect()
}

fn bench(c: &mut Criterion) {
    let Some(all): Option<Vec<(String, Vec<TakeData>)>> = OBJECTS
        .iter()
        .map(|o| Some((o.to_string(), takes(o)?)))
        .collect()
    else {
        return;
    };
    let mut group = c.benchmark_group("analyze");
    group.sample_size(10);
    group.bench_function("grasp_3d_six_objects", |b| {
        b.iter(|| {
            for (name, t) in &all {
                let s = AnalysisSettings::new(name.clone(), vec![PathBuf::from(name)]);
                let _ = black_box(analyze_takes(&s, t));
            }
        })
    });
    // One EM run: the chips can's staging GMM on [phase, x, y, z].
    let t = &all[0].1;
    let mut rows = Vec::new();
    for take in t {
        for ((_, p), s) in take.samples.iter().zip(take.phases()) {
            rows.extend([s, p.position.x, p.position.y, p.position.z]);
        }
    }
    let data = DMatrix::from_row_slice(rows.len() / 4, 4, &rows);
    group.bench_function("em_staging_gmm_chips_can", |b| {
        b.iter(|| {
            fit_gmm(
                black_box(&data),
                &GmmSettings {
                    regularization: geomimic::skill::settings::DEFAULT_REGULARIZATION,
                    ..GmmSettings::default()
                },
            )
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Every bundled analysis (`analyses/*.toml`) as `geomimic analyze` runs it, less the process:
//! the recordings read, the analysis, `analysis.json` and its figures written (into a
//! temporary folder). Then the references' fits on their own, for the chips can's spherical
//! reference: the default's Gaussians of the phase intervals, and the EM's
//! (`reference_fit = "em"`) start and one iteration (`max_iterations = 1`: the time-based
//! start's M-step and E-step, then one M-step and E-step); and the staging GMM's whole EM.
//!
//! `cargo bench --bench analyze [-- FILTER]`

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{Criterion, criterion_group, criterion_main};
use geomimic::coords::{PoseSet, System};
use geomimic::select::encode_poses;
use geomimic::skill::{AnalysisSettings, ReferenceFit, TakeData, analyze};
use geomimic::stats::{
    GmmSettings, MeanSettings, fit_gmm, fit_riemannian_gmm, fit_riemannian_gmm_to_labels,
    phase_slices,
};
use nalgebra::DMatrix;

/// The bundled analysis files, sorted.
fn analysis_files(root: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root.join("analyses"))
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

/// The analysis, its JSON and its figures into `dir`.
fn analyze_and_write(settings: &AnalysisSettings, dir: &Path) {
    let (skill, takes) = analyze(settings).expect("analysis");
    std::fs::create_dir_all(dir).expect("folder");
    std::fs::write(dir.join("analysis.json"), skill.to_json().expect("json")).expect("write");
    geomimic::jobs::report::analysis_figures(dir, &skill, &takes).expect("figures");
}

fn bench(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("geomimic-bench-analyze-{}", std::process::id()));
    let mut group = c.benchmark_group("analyze");
    group.sample_size(10);
    for file in analysis_files(&root) {
        let settings = AnalysisSettings::from_file(&file).expect("analysis file");
        let dir = out.join(&settings.name);
        group.bench_function(settings.name.clone(), |b| {
            b.iter(|| analyze_and_write(black_box(&settings), &dir))
        });
    }
    let _ = std::fs::remove_dir_all(&out);

    // The chips can's demonstrations, as the analysis collects them.
    let chips = AnalysisSettings::from_file(&root.join("analyses/grasp-3d-chips_can.toml"))
        .expect("analysis file");
    let files = geomimic::store::expand_recordings(&chips.recordings).expect("recordings");
    let takes: Vec<TakeData> = files
        .iter()
        .map(|f| TakeData::read(f).expect("take"))
        .collect();
    let mut phases = Vec::new();
    let mut poses = Vec::new();
    for take in &takes {
        phases.extend(take.phases());
        poses.extend(take.samples.iter().map(|s| s.1));
    }
    let poses = PoseSet::Spatial(poses);
    let system = System::Spherical;
    let points = encode_poses(system, &poses)
        .expect("encode")
        .expect("every pose representable");
    let manifold = system
        .manifold(geomimic::coords::Dimension::Spatial)
        .expect("manifold");
    // One iteration of the references' EM (`reference_fit = "em"`, two components per stage).
    let mut with_em = chips.clone();
    with_em.reference_fit = ReferenceFit::Em;
    let em = GmmSettings {
        max_iterations: 1,
        ..with_em.reference_gmm_settings()
    };
    group.bench_function("riemannian_em_one_iteration_chips_can_spherical", |b| {
        b.iter(|| {
            fit_riemannian_gmm(
                &manifold,
                black_box(&phases),
                black_box(&points),
                &em,
                &MeanSettings::default(),
            )
            .expect("em")
        })
    });

    // The default references' fit: the Gaussians of the phase intervals, without EM.
    let intervals = chips.reference_gmm_settings();
    let labels = phase_slices(&phases, intervals.components);
    group.bench_function("reference_phase_intervals_chips_can_spherical", |b| {
        b.iter(|| {
            fit_riemannian_gmm_to_labels(
                &manifold,
                black_box(&phases),
                black_box(&points),
                &labels,
                &intervals,
                &MeanSettings::default(),
            )
            .expect("fit")
        })
    });

    // The staging GMM's EM on [phase, x, y, z].
    let mut rows = Vec::new();
    for take in &takes {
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

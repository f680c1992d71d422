//! The Skill: precisions with do-not-matter directions by hand, phases of uneven sampling, the
//! analysis.json round trip, strategies and references between grid points.

use geomimic::Error;
use geomimic::coords::{Axis, System};
use geomimic::error::SettingsError;
use geomimic::manifold::Manifold;
use geomimic::skill::{Skill, Strategy, phases, stage_precision};
use nalgebra::DMatrix;

use crate::common::{close, geomimic, root};

#[test]
fn precision_frees_wide_angular_directions_only() {
    let lambda = 1e-6;
    // Cylindrical: coordinates (r, angle, h, 3 x orientation). Angle variance 3 rad^2 (all
    // round): zero precision there; the others are 1 / (sigma^2 + lambda).
    let var = [4e-4, 3.0, 1e-2, 1e-3, 2e-3, 5e-3];
    let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&var));
    let q = stage_precision(System::Cylindrical(Axis::Z), &sigma, lambda).expect("q");
    for i in 0..6 {
        let expected = if i == 1 { 0.0 } else { 1.0 / (var[i] + lambda) };
        assert!(
            close(q[(i, i)], expected, 1e-9),
            "{i}: {} vs {expected}",
            q[(i, i)]
        );
    }
    // With the angle at 0.5 rad^2 it matters: the plain inverse.
    let mut narrow = sigma.clone();
    narrow[(1, 1)] = 0.5;
    let q = stage_precision(System::Cylindrical(Axis::Z), &narrow, lambda).expect("q");
    assert!(close(q[(1, 1)], 1.0 / (0.5 + lambda), 1e-9));
    // Correlated radius and angle: the remaining radius keeps its *marginal* precision
    // 1 / (Sigma_rr + lambda), not the conditional one (hand calculation).
    let mut corr = sigma.clone();
    corr[(0, 1)] = 0.02;
    corr[(1, 0)] = 0.02;
    let q = stage_precision(System::Cylindrical(Axis::Z), &corr, lambda).expect("q");
    assert!(
        close(q[(0, 0)], 1.0 / (4e-4 + lambda), 1e-9),
        "{}",
        q[(0, 0)]
    );
    assert!(q.row(1).amax() < 1e-9 * q.amax());
    // Spherical: the S^2 block (coordinates 1, 2) has eigenvalues 2.5 and 0.1 along
    // (1, 1)/sqrt 2 and (1, -1)/sqrt 2. Only the first is freed: Q restricted to the second is
    // 1 / (0.1 + lambda), i.e. Q_[1..3, 1..3] = v v^T / (0.1 + lambda), v = (1, -1)/sqrt 2.
    let mut s = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&[
        1e-4, 1.3, 1.3, 1e-3, 1e-3, 1e-3,
    ]));
    s[(1, 2)] = 1.2;
    s[(2, 1)] = 1.2;
    let q = stage_precision(System::Spherical, &s, lambda).expect("q");
    let k = 1.0 / (0.1 + lambda);
    assert!(close(q[(1, 1)], 0.5 * k, 1e-9) && close(q[(1, 2)], -0.5 * k, 1e-9));
    assert!(close(q[(0, 0)], 1.0 / (1e-4 + lambda), 1e-9));
    // Cartesian has no angular position coordinate: always the inverse.
    let q = stage_precision(System::Cartesian, &sigma, lambda).expect("q");
    assert!(close(q[(1, 1)], 1.0 / (3.0 + lambda), 1e-9));
}

#[test]
fn phase_follows_log_time_not_sample_index() {
    // Uneven sampling: times 0, 1, 3, 10 s give phases 0, 0.1, 0.3, 1.
    let ns = |s: f64| (s * 1e9) as u64;
    let p = phases(&[ns(5.0), ns(6.0), ns(8.0), ns(15.0)]);
    for (a, b) in p.iter().zip([0.0, 0.1, 0.3, 1.0]) {
        assert!(close(*a, b, 1e-15), "{p:?}");
    }
    assert_eq!(phases(&[7]), vec![0.0]);
    assert!(phases(&[]).is_empty());
}

fn chips_can() -> Skill {
    crate::common::chips_can_skill().clone()
}

#[test]
fn analysis_json_round_trips_to_the_same_bytes() {
    let skill = chips_can();
    let bytes = skill.to_json().expect("json");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("analysis.json");
    std::fs::write(&path, &bytes).expect("write");
    let back = Skill::read(&path).expect("read");
    assert_eq!(back, skill);
    assert_eq!(back.to_json().expect("json"), bytes);
    // The command writes the same bytes.
    let o = geomimic(&[
        std::ffi::OsStr::new("analyze"),
        root().join("analyses/grasp-3d-chips_can.toml").as_os_str(),
        std::ffi::OsStr::new("--out"),
        dir.path().as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let written = std::fs::read(dir.path().join("grasp-3d-chips_can/analysis.json")).expect("read");
    assert_eq!(written, bytes);
}

/// With `reference_fit = "em"`, each reference records how its EM ended, and the record says
/// the truth: a status
/// `converged` where the last change of the log-likelihood is within the tolerance (`1e-10`
/// relative, `GmmSettings`' default) and no earlier one was, `max_iterations` with 200
/// iterations where none was, one log-likelihood per iteration and the start, the last the
/// fit's. On the chips can the cylindrical-z EM never settles: from iteration 28 it alternates
/// between two mixtures, so over its last 50 iterations the log-likelihood goes down about as
/// often as up, by tens of nats.
#[test]
fn references_record_how_their_em_ended() {
    use geomimic::skill::{AnalysisSettings, ReferenceFit, analyze};
    let path = crate::common::root().join("analyses/grasp-3d-chips_can.toml");
    let mut settings = AnalysisSettings::from_file(&path).expect("settings");
    settings.reference_fit = ReferenceFit::Em;
    let (skill, _) = analyze(&settings).expect("analysis");
    assert_eq!(skill.references.len(), 5);
    for r in &skill.references {
        let em = r.em.as_ref().expect("recorded");
        let name = r.system.name();
        let h = &em.history;
        assert_eq!(h.len(), em.iterations + 1, "{name}");
        assert_eq!(h.last(), Some(&em.log_likelihood), "{name}");
        // The first iteration where the change is within the tolerance: the last for a fit
        // that converged, none for one that ran to the limit.
        let first = (1..h.len()).find(|&t| (h[t] - h[t - 1]).abs() <= 1e-10 * h[t - 1].abs());
        match em.status {
            geomimic::stats::EmStatus::Converged => {
                assert_eq!(first, Some(em.iterations), "{name}");
            }
            geomimic::stats::EmStatus::MaxIterations => {
                assert_eq!(em.iterations, 200, "{name}");
                assert_eq!(first, None, "{name}");
            }
            s => panic!("{name}: {s:?}"),
        }
    }
    let z = skill
        .references
        .iter()
        .find(|r| r.system == System::Cylindrical(Axis::Z))
        .and_then(|r| r.em.as_ref())
        .expect("cylindrical-z");
    assert_eq!(z.status, geomimic::stats::EmStatus::MaxIterations);
    let tail = &z.history[z.history.len() - 50..];
    let downs = tail.windows(2).filter(|w| w[1] < w[0]).count();
    assert!((15..=35).contains(&downs), "{downs} decreases");
    let swing = tail
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    assert!(swing > 10.0, "largest change {swing}");
}

/// By default each reference is fitted to its phase intervals without EM: every record says
/// `labelled`, with no iterations and the one log-likelihood of the fit, and the
/// intervals are four per stage.
#[test]
fn default_references_are_fitted_to_phase_intervals() {
    let skill = chips_can();
    assert_eq!(skill.references.len(), 5);
    for r in &skill.references {
        let em = r.em.as_ref().expect("recorded");
        assert_eq!(
            em.status,
            geomimic::stats::EmStatus::Labelled,
            "{:?}",
            r.system
        );
        assert_eq!(em.iterations, 0);
        assert_eq!(em.history, vec![em.log_likelihood]);
    }
    let path = crate::common::root().join("analyses/grasp-3d-chips_can.toml");
    let settings = geomimic::skill::AnalysisSettings::from_file(&path).expect("settings");
    assert_eq!(settings.reference_component_count(), 4 * settings.stages);
}

#[test]
fn malformed_analysis_json_names_the_field() {
    let skill = chips_can();
    let text = String::from_utf8(skill.to_json().expect("json")).expect("utf8");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["stages"][1]["candidates"][0]["mean"] = serde_json::json!(null);
    let e = Skill::from_json(v.to_string().as_bytes(), std::path::Path::new("a.json"))
        .expect_err("malformed");
    assert!(
        matches!(&e, geomimic::Error::MalformedSkill { path: Some(p), field, .. }
            if p.as_path() == std::path::Path::new("a.json") && field.starts_with("stages[1].candidates[0]")),
        "{e:?}"
    );
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["references"]["spherical"]["em"]["history"] = serde_json::json!([1.0, 2.0]);
    let e = Skill::from_json(v.to_string().as_bytes(), std::path::Path::new("a.json"))
        .expect_err("a history that is not the iterations'");
    assert!(
        matches!(&e, geomimic::Error::MalformedSkill { field, .. } if field == "references.spherical.em"),
        "{e:?}"
    );
    // A file written before the EM was recorded still reads, without the record.
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    for r in v["references"]
        .as_object_mut()
        .expect("references")
        .values_mut()
    {
        r.as_object_mut().expect("reference").remove("em");
    }
    let old = Skill::from_json(v.to_string().as_bytes(), std::path::Path::new("a.json"))
        .expect("an analysis.json without EM records");
    assert!(old.references.iter().all(|r| r.em.is_none()));
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["stages"][0]["selected"] = serde_json::json!("conical");
    let e = Skill::from_json(v.to_string().as_bytes(), std::path::Path::new("a.json"))
        .expect_err("unknown system");
    assert!(e.to_string().contains("conical"), "{e}");
    let e = Skill::from_json(b"{\"name\": 1}", std::path::Path::new("a.json")).expect_err("bad");
    assert!(
        matches!(&e, geomimic::Error::SkillJson { path, .. } if path.as_path() == std::path::Path::new("a.json")),
        "{e:?}"
    );
    assert!(
        e.to_string().starts_with("a.json: not an analysis: "),
        "{e}"
    );
    assert!(
        std::error::Error::source(&e).is_some(),
        "serde_json's error kept"
    );
}

#[test]
fn strategies_ask_the_skill_for_reference_and_precision() {
    let skill = chips_can();
    let cz = System::Cylindrical(Axis::Z);
    let r = skill.reference(cz).expect("reference");
    let m = cz
        .manifold(geomimic::coords::Dimension::Spatial)
        .expect("manifold");
    // On grid points the reference is the grid's; half way it is the geodesic midpoint.
    for j in [0, 37, 99] {
        let a = skill.reference_point(cz, r.phase[j]).expect("point");
        assert!((a - &r.mean[j]).amax() < 1e-12);
        let mid = skill
            .reference_point(cz, 0.5 * (r.phase[j] + r.phase[j + 1]))
            .expect("mid");
        let (pa, pb) = (r.mean[j].as_slice(), r.mean[j + 1].as_slice());
        let d = m.dist(pa, pb);
        assert!(close(m.dist(pa, mid.as_slice()), 0.5 * d, 1e-9));
        assert!(close(m.dist(mid.as_slice(), pb), 0.5 * d, 1e-9));
    }
    // Every stage selects cylindrical-z here, so `optimal` is that system, and its precision
    // on the grid is the stored blend.
    for (j, &s) in skill.precision.phase.iter().enumerate() {
        let t = skill.target(Strategy::Optimal, s).expect("target");
        assert_eq!(t.system, cz);
        let diff = (&t.precision - &skill.precision.matrices[j]).amax();
        assert!(diff <= 1e-12 * t.precision.amax(), "{diff:e}");
        let h = skill.responsibilities(s);
        assert!(close(h.iter().sum::<f64>(), 1.0, 1e-12));
    }
    // A single-system strategy blends that system's own stage precisions.
    let t = skill
        .target(Strategy::System(System::Cartesian), 0.5)
        .expect("target");
    let h = skill.responsibilities(0.5);
    let mut expected = DMatrix::zeros(6, 6);
    for (st, w) in skill.stages.iter().zip(&h) {
        expected += &st.fit(System::Cartesian).expect("fit").precision * *w;
    }
    assert!((&t.precision - &expected).amax() <= 1e-12 * expected.amax());
    assert_eq!(
        "optimal".parse::<Strategy>().expect("parse"),
        Strategy::Optimal
    );
    assert!(matches!(
        "conical".parse::<Strategy>(),
        Err(geomimic::Error::UnknownSystem { .. })
    ));
}

/// The Skill keeps each take's last demonstrated pose, as the recordings hold it, and the
/// first poses' covariance about the start (its position block is the plain covariance of the
/// first positions about the start's position: the Cartesian manifold's Euclidean factor).
#[test]
fn end_poses_and_the_start_covariance_come_from_the_takes() {
    let skill = crate::common::chips_can_skill();
    let dir = root().join("recordings/grasp-3d");
    let mut firsts = Vec::new();
    for (take, end) in skill.takes.iter().zip(&skill.end_poses) {
        let t = geomimic::store::read_take(&dir.join(take)).expect("take");
        let poses = t.demo_poses();
        let last = poses.last().expect("poses").pose;
        assert!((last.position - end.position).norm() < 1e-12, "{take}");
        assert!(
            last.orientation.angle_to(&end.orientation) < 1e-12,
            "{take}"
        );
        firsts.push(poses[0].pose.position);
    }
    assert_eq!(skill.end_poses.len(), skill.takes.len());
    let mean = skill.start_pose.position;
    for i in 0..3 {
        for j in 0..3 {
            let c: f64 = firsts
                .iter()
                .map(|p| (p[i] - mean[i]) * (p[j] - mean[j]))
                .sum::<f64>()
                / firsts.len() as f64;
            assert!(
                (skill.start_covariance[(i, j)] - c).abs() < 1e-12,
                "({i}, {j})"
            );
        }
    }
}

/// A settings file that is not the TOML it should be names the file and keeps toml's error
/// (with its line) as the source.
#[test]
fn a_malformed_settings_file_keeps_the_toml_error_as_source() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "name = \"x\"\nrecordings = [\n").expect("write");
    let e = geomimic::skill::AnalysisSettings::from_file(&path).expect_err("malformed");
    assert!(
        matches!(&e, Error::Settings(SettingsError::Toml { path: p, .. }) if *p == path),
        "{e:?}"
    );
    let source = std::error::Error::source(&e).expect("toml's error kept");
    assert!(source.to_string().contains("line 2"), "{source}");
    assert!(
        e.to_string().starts_with(&path.display().to_string()),
        "{e}"
    );
}

//! `geomimic analyze` end to end on a bundled dataset: the JSON shape of issue 4 and the
//! selections the paper reports.

use crate::common::{geomimic, root};

fn analyze(toml: &str, out: &std::path::Path) -> serde_json::Value {
    let o = geomimic(&[
        "analyze",
        &root().join("analyses").join(toml).display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let name = toml.trim_end_matches(".toml");
    let text =
        std::fs::read_to_string(out.join(name).join("analysis.json")).expect("analysis.json");
    serde_json::from_str(&text).expect("json")
}

#[test]
fn analysis_json_has_the_documented_shape() {
    let dir = tempfile::tempdir().expect("tempdir");
    let v = analyze("grasp-3d-chips_can.toml", dir.path());
    assert_eq!(v["name"], "grasp-3d-chips_can");
    assert_eq!(v["criterion"], "metric");
    // The recordings' object, as their metadata gives it (trials are judged against it).
    assert_eq!(v["task"], "grasp");
    assert_eq!(v["object"]["primitive"], "cylinder");
    assert_eq!(v["object"]["dimensions"]["radius"], 0.0375);
    assert!(v["object"].get("hinge").is_none());
    let stages = v["stages"].as_array().expect("stages");
    assert_eq!(stages.len(), 4);
    let mut total = 0;
    for (i, s) in stages.iter().enumerate() {
        assert_eq!(s["index"], i);
        let r = s["phase_range"].as_array().expect("range");
        assert!(r[0].as_f64().expect("a") <= r[1].as_f64().expect("b"));
        total += s["samples"].as_u64().expect("samples");
        // The chips can is cylindrical about z in every stage (paper Fig. 10).
        assert_eq!(s["selected"], "cylindrical-z");
        let c = s["candidates"].as_array().expect("candidates");
        assert_eq!(c.len(), 5);
        for f in [
            "name",
            "determinant",
            "metric_determinant",
            "mean",
            "covariance",
        ] {
            assert!(!c[0][f].is_null(), "{f}");
        }
    }
    // Stages are in time order.
    let starts: Vec<f64> = v["gmm"]["means"]
        .as_array()
        .expect("means")
        .iter()
        .map(|m| m[0].as_f64().expect("t"))
        .collect();
    assert!(starts.windows(2).all(|w| w[0] < w[1]));
    // Every sample is assigned, in take order.
    let assignments = v["assignments"].as_array().expect("assignments");
    assert_eq!(assignments.len(), 6);
    let assigned: u64 = assignments
        .iter()
        .map(|a| a["stage"].as_array().expect("stage").len() as u64)
        .sum();
    assert_eq!(assigned, total);
    assert_eq!(assignments[0]["take"], "chips_can-demo-1.mcap");
    for f in [
        "weights",
        "means",
        "covariances",
        "log_likelihood",
        "iterations",
        "status",
    ] {
        assert!(!v["gmm"][f].is_null(), "gmm.{f}");
    }
    let refs = v["references"].as_object().expect("references");
    assert_eq!(refs.len(), 5);
    let cz = &refs["cylindrical-z"];
    assert_eq!(cz["phase"].as_array().expect("phase").len(), 101);
    assert_eq!(cz["mean"][0].as_array().expect("mean").len(), 8);
    assert_eq!(cz["covariance"][0].as_array().expect("cov").len(), 6);
    let p = &v["precision"];
    assert_eq!(p["matrices"].as_array().expect("matrices").len(), 101);
    assert_eq!(p["selected"][0], "cylindrical-z");
    // Precision matrices are symmetric; the can is grasped from every side, so the angle about
    // its axis (tangent coordinate 1 of cylindrical-z) is a do-not-matter direction with zero
    // precision, and the other five coordinates are positive definite (checked by Cholesky).
    for m in p["matrices"].as_array().expect("matrices") {
        let q = nalgebra::DMatrix::from_fn(6, 6, |i, j| m[i][j].as_f64().expect("q"));
        assert!((q.clone() - q.transpose()).abs().max() < 1e-6 * q.abs().max());
        assert!(
            q.row(1).amax() <= 1e-9 * q.amax(),
            "angle precision {}",
            q.row(1).amax()
        );
        let rest = [0, 2, 3, 4, 5];
        let sub = nalgebra::DMatrix::from_fn(5, 5, |i, j| q[(rest[i], rest[j])]);
        assert!(sub.cholesky().is_some());
    }
    // Figures, each as SVG and PNG: a real PNG of the stated size and an SVG with its labels.
    let figures = dir.path().join("grasp-3d-chips_can/figures");
    for (stem, label) in [
        ("determinants", "stage 0"),
        ("demonstrations", "stage 0"),
        ("timelines", "phase (selected system)"),
        ("ellipses", "stage 0 (cylindrical-z)"),
    ] {
        let png = std::fs::read(figures.join(format!("{stem}.png"))).expect("png");
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let width = u32::from_be_bytes([png[16], png[17], png[18], png[19]]);
        assert!(width >= 1000, "{stem}: width {width}");
        let svg = std::fs::read_to_string(figures.join(format!("{stem}.svg"))).expect("svg");
        assert!(svg.starts_with("<svg") && svg.contains(label), "{stem}");
    }
    let svg = std::fs::read_to_string(figures.join("determinants.svg")).expect("svg");
    assert!(svg.contains("cylindrical-z") && svg.contains("det of the metric-scaled covariance"));
    // No overwriting without --force.
    let o = geomimic(&[
        "analyze",
        &root()
            .join("analyses/grasp-3d-chips_can.toml")
            .display()
            .to_string(),
        "--out",
        &dir.path().display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("already exists"));
}

#[test]
fn box_opening_is_cylindrical_about_the_hinge_while_opening() {
    let dir = tempfile::tempdir().expect("tempdir");
    let v = analyze("box-opening-3d.toml", dir.path());
    let selected: Vec<&str> = v["stages"]
        .as_array()
        .expect("stages")
        .iter()
        .map(|s| s["selected"].as_str().expect("s"))
        .collect();
    assert!(selected.contains(&"cylindrical-x"), "{selected:?}");
    let v = analyze("planar-box-opening.toml", dir.path());
    assert_eq!(v["stages"][1]["selected"], "polar");
}

fn selected(v: &serde_json::Value) -> Vec<String> {
    v["stages"]
        .as_array()
        .expect("stages")
        .iter()
        .map(|s| s["selected"].as_str().expect("selected").to_string())
        .collect()
}

#[test]
fn planar_grasp_by_phase_is_polar_in_every_stage_with_planar_figures() {
    let dir = tempfile::tempdir().expect("tempdir");
    let v = analyze("planar-grasp.toml", dir.path());
    // Paper Table 3: M_2 (polar) in all three stages.
    assert_eq!(selected(&v), ["polar", "polar", "polar"]);
    // Phase staging: every sample is in the slice of its phase (samples are evenly timed, so
    // the phase of sample i of n is i / (n - 1)), and the staging GMM's weights are the
    // slices' shares.
    let mut counts = [0usize; 3];
    let mut total = 0;
    for a in v["assignments"].as_array().expect("assignments") {
        let st = a["stage"].as_array().expect("stage");
        let n = st.len();
        for (i, s) in st.iter().enumerate() {
            let phase = i as f64 / (n - 1) as f64;
            let slice = ((phase * 3.0) as usize).min(2);
            assert_eq!(s.as_u64(), Some(slice as u64), "sample {i} of {n}");
            counts[slice] += 1;
            total += 1;
        }
    }
    assert_eq!(v["gmm"]["status"], "labelled");
    assert_eq!(v["gmm"]["iterations"], 0);
    for (k, c) in counts.iter().enumerate() {
        let w = v["gmm"]["weights"][k].as_f64().expect("weight");
        assert!((w - *c as f64 / total as f64).abs() < 1e-12);
    }
    // The planar figures: timelines in cartesian and polar, ellipses in both planes.
    let figures = dir.path().join("planar-grasp/figures");
    let timelines = std::fs::read_to_string(figures.join("timelines.svg")).expect("svg");
    assert!(timelines.contains("heading - theta (rad)") && timelines.contains("heading (rad)"));
    let ellipses = std::fs::read_to_string(figures.join("ellipses.svg")).expect("svg");
    assert!(ellipses.contains("stage 2: polar (selected)") && ellipses.contains("theta (rad)"));
    assert!(figures.join("ellipses.png").exists() && figures.join("timelines.png").exists());
    // Demonstrations: the x-y plane and the heading over phase (there is no x-z plane in 2-D).
    let demos = std::fs::read_to_string(figures.join("demonstrations.svg")).expect("svg");
    assert!(demos.contains("heading (rad)") && !demos.contains("z (m)"));
}

#[test]
fn prismatic_objects_are_cartesian_from_the_pre_grasp_on() {
    let dir = tempfile::tempdir().expect("tempdir");
    for object in ["rubiks_cube", "cracker_box", "pitcher_handle"] {
        let v = analyze(&format!("grasp-3d-{object}.toml"), dir.path());
        let s = selected(&v);
        assert_eq!(s[2..], ["cartesian", "cartesian"], "{object}: {s:?}");
        // The paper's own criterion (eq. 11 as printed) picks M_1 in every stage (Fig. 10).
        for st in v["stages"].as_array().expect("stages") {
            assert_eq!(st["winners"]["paper"], "cartesian", "{object}: {st}");
        }
    }
}

#[test]
fn several_analyses_run_in_one_call_and_none_is_overwritten() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "analyze".to_string(),
            root()
                .join("analyses/planar-box-opening.toml")
                .display()
                .to_string(),
            root()
                .join("analyses/planar-grasp.toml")
                .display()
                .to_string(),
            "--out".into(),
            dir.path().display().to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        geomimic(&args)
    };
    // One report exists already: nothing is written, not even the other one.
    std::fs::create_dir_all(dir.path().join("planar-grasp")).expect("dir");
    std::fs::write(dir.path().join("planar-grasp/analysis.json"), "{}").expect("write");
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("already exists"));
    assert!(!dir.path().join("planar-box-opening").exists());
    let o = run(&["--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("planar-box-opening: 1 takes") && out.contains("planar-grasp: 6 takes"));
    // Quiet off a terminal: no progress line on stderr.
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // The same analysis twice would write one report twice.
    let toml = root()
        .join("analyses/planar-grasp.toml")
        .display()
        .to_string();
    let o = geomimic(&[
        "analyze",
        &toml,
        &toml,
        "--out",
        &dir.path().display().to_string(),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("named `planar-grasp`"));
}

/// The takes of one analysis must name one object, and a box-opening task must say where its
/// hinge is: both errors name the recording.
#[test]
fn takes_of_different_objects_or_a_lid_without_hinge_are_refused() {
    use geomimic::skill::{AnalysisSettings, TakeData, analyze_takes};
    let root = crate::common::root().join("recordings");
    let read = |rel: &str| TakeData::read(&root.join(rel)).expect("take");
    let settings = AnalysisSettings::new("mixed", vec![root.clone()]);
    let mut takes = vec![
        read("grasp-3d/chips_can-demo-1.mcap"),
        read("grasp-3d/bowl-demo-2.mcap"),
    ];
    let e = analyze_takes(&settings, &takes).unwrap_err().to_string();
    assert!(
        e.contains("bowl-demo-2.mcap") && e.contains("chips_can-demo-1.mcap"),
        "{e}"
    );
    takes = vec![read("box-opening-3d/demo-1.mcap")];
    assert!(takes[0].object.hinge.is_some());
    takes[0].object.hinge = None;
    let e = analyze_takes(&settings, &takes).unwrap_err().to_string();
    assert!(e.contains("demo-1.mcap") && e.contains("hinge"), "{e}");
}

/// The bowl's demonstrations all end on the rim (z = 2.75 cm) after a 0.6 s pause. With one GMR
/// component per stage the last component's conditional mean, linear in phase, runs on past
/// the pause (1.2 cm with the phase intervals, 2.4 cm with EM); with the default (four phase intervals per stage) the reference ends on the rim.
#[test]
fn references_end_where_the_demonstrations_end() {
    use geomimic::coords::{Axis, System};
    use geomimic::skill::{AnalysisSettings, analyze};
    let path = crate::common::root().join("analyses/grasp-3d-bowl.toml");
    let mut settings = AnalysisSettings::from_file(&path).expect("settings");
    let end_z = |settings: &AnalysisSettings| -> (f64, f64) {
        let (skill, _) = analyze(settings).expect("analysis");
        let mean_end = skill.end_poses.iter().map(|p| p.position.z).sum::<f64>()
            / skill.end_poses.len() as f64;
        let r = skill
            .reference(System::Cylindrical(Axis::Z))
            .expect("reference");
        // Cylindrical coordinates (r, cos, sin, z, quaternion): z is the fourth.
        (r.mean.last().expect("last")[3], mean_end)
    };
    assert_eq!(settings.reference_component_count(), 16);
    let (z, rim) = end_z(&settings);
    assert!(
        (rim - 0.0275).abs() < 0.002,
        "the demonstrations end at {rim}"
    );
    assert!(
        (z - rim).abs() < 0.005,
        "reference ends at {z}, demonstrations at {rim}"
    );
    settings.reference_components = Some(settings.stages);
    let (z, rim) = end_z(&settings);
    assert!(rim - z > 0.01, "one component per stage: {z} vs {rim}");
    settings.reference_components = Some(0);
    let e = settings.validate().unwrap_err().to_string();
    assert!(e.contains("reference_components"), "{e}");
}

/// `[reference_em]` sets the references' stopping rule (with `reference_fit = "em"`; refused
/// without it): with at most 7 iterations every
/// reference's EM records at most 7, and those that did not settle say `max_iterations` after
/// exactly 7; bad values are refused naming the field.
#[test]
fn reference_em_settings_bound_every_reference_fit() {
    use geomimic::skill::{AnalysisSettings, ReferenceEmSettings, analyze};
    use geomimic::stats::EmStatus;
    let path = crate::common::root().join("analyses/planar-grasp.toml");
    let mut settings = AnalysisSettings::from_file(&path).expect("settings");
    let seven = ReferenceEmSettings {
        max_iterations: 7,
        average_tolerance: None,
    };
    // Only the EM has a stopping rule: with the phase intervals it is refused.
    settings.reference_em = Some(seven);
    let e = settings.validate().unwrap_err().to_string();
    assert!(
        e.contains("reference_em") && e.contains("reference_fit"),
        "{e}"
    );
    settings.reference_fit = geomimic::skill::ReferenceFit::Em;
    let (skill, _) = analyze(&settings).expect("analysis");
    assert!(!skill.references.is_empty());
    for r in &skill.references {
        let em = r.em.as_ref().expect("em");
        assert!(em.iterations <= 7, "{:?}: {}", r.system, em.iterations);
        assert_eq!(em.history.len(), em.iterations + 1);
        if em.status == EmStatus::MaxIterations {
            assert_eq!(em.iterations, 7);
        }
    }
    for (em, field) in [
        (
            ReferenceEmSettings {
                max_iterations: 0,
                average_tolerance: None,
            },
            "reference_em.max_iterations",
        ),
        (
            ReferenceEmSettings {
                max_iterations: 100,
                average_tolerance: Some(-1.0),
            },
            "reference_em.average_tolerance",
        ),
    ] {
        settings.reference_em = Some(em);
        let e = settings.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}

/// The start Gaussian's mean is the Fréchet mean of the takes' first poses (eq. 10): the mean
/// tangent vector `sum_k Log_mu(x_k)` on the Cartesian manifold vanishes at it (computed here
/// with the manifold's own Log), while at the normalised arithmetic quaternion mean it does
/// not (on the chips can the two are degrees apart).
#[test]
fn the_start_mean_is_the_frechet_mean_of_the_first_poses() {
    use geomimic::coords::System;
    use geomimic::manifold::Manifold;
    use geomimic::skill::TakeData;
    let skill = crate::common::chips_can_skill();
    let root = crate::common::root();
    let firsts: Vec<geomimic::coords::Pose3> = skill
        .takes
        .iter()
        .map(|t| {
            let take = TakeData::read(&root.join("recordings/grasp-3d").join(t)).expect("take");
            take.samples[0].1
        })
        .collect();
    let m = System::Cartesian
        .manifold(geomimic::coords::Dimension::Spatial)
        .expect("manifold");
    let mean_step = |mu: &geomimic::coords::Pose3| -> f64 {
        let base = System::Cartesian.encode3(mu).expect("base");
        let mut sum = [0.0; 6];
        for p in &firsts {
            let x = System::Cartesian.encode3(p).expect("x");
            for (s, c) in sum.iter_mut().zip(m.log_coords(&base, &x)) {
                *s += c / firsts.len() as f64;
            }
        }
        sum.iter().map(|v| v * v).sum::<f64>().sqrt()
    };
    assert!(
        mean_step(&skill.start_pose) < 1e-10,
        "{}",
        mean_step(&skill.start_pose)
    );
    // The arithmetic quaternion mean (aligned to the first take's hemisphere), as before.
    let q0 = firsts[0].orientation.into_inner();
    let mut q = nalgebra::Quaternion::new(0.0, 0.0, 0.0, 0.0);
    for p in &firsts {
        let o = p.orientation.into_inner();
        q += if o.dot(&q0) < 0.0 { -o } else { o };
    }
    let extrinsic = geomimic::coords::Pose3 {
        position: skill.start_pose.position,
        orientation: nalgebra::UnitQuaternion::from_quaternion(q),
    };
    let apart = extrinsic
        .orientation
        .angle_to(&skill.start_pose.orientation)
        .to_degrees();
    assert!(apart > 1.0, "{apart} degrees");
    assert!(mean_step(&extrinsic) > 1e-3);
}

/// `analyze --recordings` takes the references' fit on the command line: by default the phase
/// intervals (every reference `labelled`, no iterations), with `--reference-fit em` the EM
/// (every reference
/// `converged` or `max_iterations`, at least one iteration); an unknown fit is a usage error
/// (exit 2) naming the option.
#[test]
fn analyze_from_recordings_takes_the_reference_fit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recordings = root().join("recordings/planar-grasp").display().to_string();
    let statuses = |fit: Option<&str>, name: &str| -> Vec<(String, u64)> {
        let out = dir.path().display().to_string();
        let mut args = vec![
            "analyze",
            "--recordings",
            &recordings,
            "--stages",
            "3",
            "--staging",
            "phase",
            "--name",
            name,
            "--out",
            &out,
        ];
        if let Some(f) = fit {
            args.extend(["--reference-fit", f]);
        }
        crate::common::run_ok(&args);
        let text = std::fs::read_to_string(dir.path().join(name).join("analysis.json"))
            .expect("analysis.json");
        let v: serde_json::Value = serde_json::from_str(&text).expect("json");
        let refs = v["references"].as_object().expect("references");
        assert_eq!(refs.len(), 2, "cartesian and polar");
        refs.values()
            .map(|r| {
                let em = &r["em"];
                (
                    em["status"].as_str().expect("status").to_string(),
                    em["iterations"].as_u64().expect("iterations"),
                )
            })
            .collect()
    };
    for (status, iterations) in statuses(None, "intervals") {
        assert_eq!((status.as_str(), iterations), ("labelled", 0));
    }
    for (status, iterations) in statuses(Some("em"), "em") {
        assert!(
            ["converged", "max_iterations"].contains(&status.as_str()) && iterations >= 1,
            "{status} after {iterations}"
        );
    }
    let o = geomimic(&[
        "analyze",
        "--recordings",
        &recordings,
        "--reference-fit",
        "kmeans",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("--reference-fit") && e.contains("phase, em"),
        "{e}"
    );
}

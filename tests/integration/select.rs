//! Coordinate-system selection: the worked examples of `tests/fixtures/conventions/`, synthetic
//! grasps of the paper's primitive shapes, the scale effect, exclusions and ties.

use geomimic::coords::{Axis, Pose3, PoseSet, System};
use geomimic::ingest::read_poses;
use geomimic::select::{Candidate, Criterion, SelectSettings, select};
use nalgebra::{UnitQuaternion, Vector3};

use crate::common::{
    ball_grasps, box_grasps, can_grasps, fixture, read_json, rel_close, rotated, spatial, z_to_x,
};

fn metric() -> SelectSettings {
    SelectSettings::default()
}

#[test]
fn worked_examples_match_the_independent_implementation() {
    for name in ["can_side_grasps", "ball_grasps", "planar_grasps"] {
        let poses = read_poses(&fixture(&format!("conventions/{name}.csv"))).expect("poses");
        for (criterion, suffix) in [(Criterion::Metric, "metric"), (Criterion::Paper, "paper")] {
            let expected = read_json(&fixture(&format!(
                "conventions/{name}.select-{suffix}.json"
            )));
            let settings = SelectSettings {
                criterion,
                ..SelectSettings::default()
            };
            let s = select(&poses, &settings).expect("selection");
            assert_eq!(s.count as u64, expected["count"].as_u64().expect("count"));
            assert_eq!(
                s.dimension.get() as u64,
                expected["dimension"].as_u64().expect("dim")
            );
            assert_eq!(
                s.selected.name(),
                expected["selected"].as_str().expect("selected"),
                "{name} {suffix}"
            );
            let cands = expected["candidates"].as_array().expect("candidates");
            assert_eq!(cands.len(), s.candidates.len());
            for (c, e) in s.candidates.iter().zip(cands) {
                assert_eq!(c.system().name(), e["name"].as_str().expect("name"));
                let f = c.fit().expect("fitted");
                let det = e["determinant"].as_f64().expect("det");
                let mdet = e["metric_determinant"].as_f64().expect("metric det");
                assert!(
                    rel_close(f.paper.determinant, det, 1e-6),
                    "{name} {}: {} vs {det}",
                    c.system(),
                    f.paper.determinant
                );
                assert!(
                    rel_close(f.metric.determinant, mdet, 1e-6),
                    "{name} {}: {} vs {mdet}",
                    c.system(),
                    f.metric.determinant
                );
                let eig: Vec<f64> = e["eigenvalues"]
                    .as_array()
                    .expect("eig")
                    .iter()
                    .map(|v| v.as_f64().expect("num"))
                    .collect();
                let max = eig.iter().cloned().fold(0.0, f64::max);
                for (a, b) in f.paper.eigenvalues.iter().zip(&eig) {
                    assert!(
                        (a - b).abs() < 1e-9 * max,
                        "{name} {}: {:?} vs {eig:?}",
                        c.system(),
                        f.paper.eigenvalues
                    );
                }
            }
        }
    }
}

#[test]
fn can_grasped_from_many_sides_selects_its_axis() {
    let z = can_grasps(60, 0.08, 0.05, 11);
    let sz = select(&spatial(z.clone()), &metric()).expect("selection");
    assert_eq!(sz.selected, System::Cylindrical(Axis::Z));
    assert_eq!(sz.paper_winner, System::Cylindrical(Axis::Z));

    // The same can lying along x, then along y: a rotation permuting the axes cyclically.
    let r = z_to_x();
    let x = rotated(&z, &r);
    let y = rotated(&x, &r);
    for (poses, axis) in [(x, Axis::X), (y, Axis::Y)] {
        let s = select(&spatial(poses), &metric()).expect("selection");
        assert_eq!(s.selected, System::Cylindrical(axis));
        assert_eq!(s.paper_winner, System::Cylindrical(axis));
        // The cylindrical coordinates about the new axis are those about z (the local
        // orientation differs by a constant rotation, which the residual mu^-1 q cancels), so
        // the determinants agree.
        let a = sz.fit(System::Cylindrical(Axis::Z)).expect("fit");
        let b = s.fit(System::Cylindrical(axis)).expect("fit");
        assert!(rel_close(a.paper.determinant, b.paper.determinant, 1e-8));
        assert!(rel_close(a.metric.determinant, b.metric.determinant, 1e-8));
    }
}

#[test]
fn box_grasped_from_one_side_selects_cartesian() {
    let s = select(&spatial(box_grasps(60, 0.11, 0.04, 5)), &metric()).expect("selection");
    assert_eq!(s.selected, System::Cartesian);
    assert_eq!(s.paper_winner, System::Cartesian);
}

#[test]
fn ball_grasped_from_all_around_selects_spherical_and_shows_the_scale_effect() {
    let small = ball_grasps(80, 0.08, 3);
    let s = select(&spatial(small.clone()), &metric()).expect("selection");
    assert_eq!(s.selected, System::Spherical);
    let big = PoseSet::Spatial(small).scaled(10.0);
    let b = select(&big, &metric()).expect("selection");
    assert_eq!(
        b.selected,
        System::Spherical,
        "metric winner is invariant to scale"
    );
    // Under `paper`, radians against metres: the small ball goes Cartesian, the big one not.
    assert_eq!(s.paper_winner, System::Cartesian);
    assert_eq!(b.paper_winner, System::Spherical);
}

#[test]
fn determinants_scale_as_the_units_say() {
    // Scaling positions by k multiplies every metric determinant by k^6 (three lengths), and
    // the paper determinant by k^(2 * number of length coordinates): 6 for Cartesian, 4 for
    // cylindrical (r, h), 2 for spherical (r).
    let poses = PoseSet::Spatial(ball_grasps(40, 0.1, 9));
    let k: f64 = 3.0;
    let a = select(&poses, &metric()).expect("selection");
    let b = select(&poses.scaled(k), &metric()).expect("selection");
    for (ca, cb) in a.candidates.iter().zip(&b.candidates) {
        let (fa, fb) = (ca.fit().expect("fit"), cb.fit().expect("fit"));
        assert!(rel_close(
            fb.metric.determinant,
            fa.metric.determinant * k.powi(6),
            1e-8
        ));
        let lengths = 3 - fa.system.angular_coordinates().len() as i32;
        assert!(
            rel_close(
                fb.paper.determinant,
                fa.paper.determinant * k.powi(2 * lengths),
                1e-8
            ),
            "{}",
            fa.system
        );
    }
}

#[test]
fn unrepresentable_poses_exclude_a_candidate_only() {
    let mut poses = can_grasps(30, 0.08, 0.05, 2);
    // Rows 4 and 9 (1-based) on the z axis.
    for i in [3, 8] {
        poses[i].position = Vector3::new(0.0, 0.0, 0.05);
    }
    let s = select(&spatial(poses), &metric()).expect("selection");
    match &s.candidates[3] {
        Candidate::Excluded(e) => {
            assert_eq!(e.system, System::Cylindrical(Axis::Z));
            assert_eq!(e.rows, vec![4, 9]);
            assert!(e.reason.contains("z axis"));
        }
        other => panic!("expected cylindrical-z excluded, got {other:?}"),
    }
    assert_ne!(s.selected, System::Cylindrical(Axis::Z));
    assert_eq!(s.candidates.iter().filter(|c| c.fit().is_some()).count(), 4);

    // All excluded: an error naming the reasons.
    let origin = vec![
        Pose3 {
            position: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
        };
        3
    ];
    let only_spherical = SelectSettings {
        candidates: Some(vec![System::Spherical]),
        ..SelectSettings::default()
    };
    let err = select(&spatial(origin), &only_spherical).expect_err("nothing to compare");
    assert!(err.to_string().contains("origin"), "{err}");
}

#[test]
fn candidates_are_compared_in_design_order_and_ties_go_to_the_first() {
    let poses = spatial(can_grasps(20, 0.08, 0.05, 4));
    let settings = SelectSettings {
        candidates: Some(vec![System::Spherical, System::Cartesian]),
        ..SelectSettings::default()
    };
    let s = select(&poses, &settings).expect("selection");
    let names: Vec<&str> = s.candidates.iter().map(|c| c.system().name()).collect();
    assert_eq!(names, ["cartesian", "spherical"]);

    // One pose repeated: every covariance is zero, every determinant ties at 0.
    let same = spatial(vec![can_grasps(1, 0.08, 0.05, 4)[0]; 5]);
    let s = select(&same, &metric()).expect("selection");
    assert_eq!(s.selected, System::Cartesian);
    assert_eq!(s.paper_winner, System::Cartesian);
    for c in &s.candidates {
        let f = c.fit().expect("fit");
        assert_eq!(f.paper.determinant, 0.0);
        assert_eq!(f.paper.log_determinant, None);
    }

    // Systems of the wrong dimension are rejected.
    let wrong = SelectSettings {
        candidates: Some(vec![System::Polar]),
        ..SelectSettings::default()
    };
    assert!(matches!(
        select(&poses, &wrong),
        Err(geomimic::Error::WrongDimension { .. })
    ));
}

/// A mean that did not converge makes its determinant unreliable, and every output that shows
/// the determinant says so: the selection's JSON, the bundle's stage table and
/// `determinants.csv`. (One iteration cannot converge on a spread set.)
#[test]
fn a_mean_that_did_not_converge_is_marked_unreliable_wherever_its_determinant_is_shown() {
    use geomimic::stats::{MeanSettings, MeanStatus};
    let poses = PoseSet::Spatial(crate::common::can_grasps(200, 0.04, 0.1, 5));
    let cut = SelectSettings {
        mean: MeanSettings {
            max_iterations: 1,
            ..MeanSettings::default()
        },
        ..metric()
    };
    for (settings, reliable) in [(metric(), true), (cut, false)] {
        let s = select(&poses, &settings).expect("select");
        let report = geomimic::select::report::SelectionReport::from(&s);
        let json = serde_json::to_value(&report).expect("json");
        for c in json["candidates"].as_array().expect("candidates") {
            assert_eq!(c["reliable"], reliable, "{c}");
            let converged = c["status"] == "converged";
            assert_eq!(converged, reliable, "{c}");
        }
    }
    // The bundle's outputs, from a skill one of whose candidates did not converge.
    let mut skill = crate::common::chips_can_skill().clone();
    let fit = skill.stages[1].candidates[0]
        .fit
        .as_mut()
        .expect("cartesian fit");
    assert!(fit.reliable());
    fit.mean_status = MeanStatus::MaxIterations;
    let cells = geomimic::report::bundle::stage_cells(&skill.stages[1]);
    assert_eq!(cells[6], "cartesian");
    assert_eq!(
        geomimic::report::bundle::stage_cells(&skill.stages[0])[6],
        "-"
    );
    let csv = geomimic::report::bundle::determinants_csv(&skill);
    let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
    assert_eq!(header.last(), Some(&"reliable"));
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    for r in &rows {
        let expected = if r[0] == "1" && r[3] == "cartesian" {
            "false"
        } else {
            "true"
        };
        assert_eq!(r[7], expected, "{r:?}");
    }
    // It survives the round trip through analysis.json.
    let back = geomimic::skill::Skill::from_json(
        &skill.to_json().expect("json"),
        std::path::Path::new("analysis.json"),
    )
    .expect("read");
    assert_eq!(
        back.stages[1].candidates[0]
            .fit
            .as_ref()
            .expect("fit")
            .mean_status,
        MeanStatus::MaxIterations
    );
}

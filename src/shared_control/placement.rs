//! Where the objects stand: seeded placements and their check.

use crate::error::{Result, SettingsError};
use nalgebra::Vector3;

use super::{GuideSettings, ReferencePath, reference_paths};
use crate::control::frame_pose;
use crate::coords::Pose3;
use crate::object::Shape;
use crate::replay::place_object;
use crate::rng::Rng;
use crate::robot::Chain;
use crate::skill::Skill;

/// The Panda's reach from its shoulder (m), for the placements' check.
const REACH: f64 = 0.8;
/// The Panda's shoulder in its base frame (m).
const SHOULDER: [f64; 3] = [0.0, 0.0, 0.333];

/// The horizontal radius of a primitive's footprint (m).
fn footprint(shape: &Shape) -> f64 {
    match *shape {
        Shape::Sphere { radius } | Shape::Cylinder { radius, .. } => radius,
        Shape::Box { half } => half[0].hypot(half[1]),
        Shape::None => 0.0,
    }
}

/// The objects' placements: each skill's object where the Panda's home is its skill's start
/// (as in replays), moved in the horizontal plane by a seeded offset (x in [-0.05, 0.15] m,
/// y in [-0.35, 0.35] m) until the objects are apart ([`check_placements`]) and every reference
/// point is within reach. Errors after 1,000 draws.
pub fn place_objects(
    skills: &[&Skill],
    chain: &Chain,
    home: &[f64],
    settings: &GuideSettings,
    rng: &mut Rng,
) -> Result<Vec<Pose3>> {
    let home_pose = frame_pose(chain, home);
    let paths = reference_paths(skills)?;
    let bases: Vec<Pose3> = skills
        .iter()
        .map(|s| place_object(&home_pose, &s.start_pose))
        .collect();
    for _ in 0..1000 {
        let placed: Vec<Pose3> = bases
            .iter()
            .map(|b| Pose3 {
                position: b.position
                    + Vector3::new(rng.uniform(-0.05, 0.15), rng.uniform(-0.35, 0.35), 0.0),
                orientation: b.orientation,
            })
            .collect();
        if check_with_paths(skills, &paths, &placed, &home_pose.position, settings).is_ok() {
            return Ok(placed);
        }
    }
    Err(SettingsError::Invalid {
        field: "placements",
        reason: format!(
            "no placement of the {} objects apart and within reach in 1000 draws",
            skills.len()
        ),
    }
    .into())
}

/// Checks placements: the objects' footprints (horizontal) at least `2 threshold` apart between
/// centres and not overlapping, every reference position of each skill within the Panda's
/// reach (0.8 m from the shoulder) and above the floor, and farther than the threshold from
/// the arm's `start` (the operator starts where the arm is fully compliant).
pub fn check_placements(
    skills: &[&Skill],
    placed: &[Pose3],
    start: &Vector3<f64>,
    settings: &GuideSettings,
) -> Result<()> {
    check_with_paths(skills, &reference_paths(skills)?, placed, start, settings)
}

/// [`check_placements`] with the skills' reference paths computed once.
fn check_with_paths(
    skills: &[&Skill],
    paths: &[ReferencePath],
    placed: &[Pose3],
    start: &Vector3<f64>,
    settings: &GuideSettings,
) -> Result<()> {
    if skills.len() != placed.len() {
        return Err(SettingsError::Invalid {
            field: "placements",
            reason: format!("{} placements for {} objects", placed.len(), skills.len()),
        }
        .into());
    }
    let shapes: Vec<Shape> = skills
        .iter()
        .map(|s| Shape::from_spec(&s.object))
        .collect::<Result<_>>()?;
    for i in 0..placed.len() {
        for j in i + 1..placed.len() {
            let d = placed[i].position - placed[j].position;
            let apart = d.x.hypot(d.y);
            let need = (footprint(&shapes[i]) + footprint(&shapes[j]) + 0.02)
                .max(2.0 * settings.threshold);
            if apart < need {
                return Err(SettingsError::Invalid {
                    field: "placements",
                    reason: format!(
                        "objects {} (`{}`) and {} (`{}`) overlap: centres {apart:.3} m apart, \
                         at least {need:.3} m needed (footprints and twice the threshold)",
                        i + 1,
                        skills[i].name,
                        j + 1,
                        skills[j].name
                    ),
                }
                .into());
            }
        }
    }
    let shoulder = Vector3::from(SHOULDER);
    for ((skill, wo), path) in skills.iter().zip(placed).zip(paths) {
        for (phase, local) in path {
            let p = wo.transform(local);
            if (p - start).norm() <= settings.threshold {
                return Err(SettingsError::Invalid {
                    field: "placements",
                    reason: format!(
                        "`{}` at ({:.3}, {:.3}, {:.3}): its reference at phase {:.2} passes \
                         {:.3} m from the arm's start, within the threshold {} m (the operator \
                         starts where the arm is fully compliant)",
                        skill.name,
                        wo.position.x,
                        wo.position.y,
                        wo.position.z,
                        phase,
                        (p - start).norm(),
                        settings.threshold
                    ),
                }
                .into());
            }
            if (p - shoulder).norm() > REACH || p.z < 0.0 {
                return Err(SettingsError::Invalid {
                    field: "placements",
                    reason: format!(
                        "`{}` at ({:.3}, {:.3}, {:.3}): its reference at phase {:.2} is at \
                         ({:.3}, {:.3}, {:.3}), out of reach",
                        skill.name,
                        wo.position.x,
                        wo.position.y,
                        wo.position.z,
                        phase,
                        p.x,
                        p.y,
                        p.z
                    ),
                }
                .into());
            }
        }
    }
    Ok(())
}

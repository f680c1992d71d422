//! The simulated operator (module docs of [`super`]): its settings and its plan of a trial.

use crate::error::{Error, Result, SettingsError};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::GuideObject;
use crate::coords::Pose3;
use crate::object::Shape;
use crate::rng::Rng;

/// The operator comes to a grasp from this far back along the gripper's approach axis (m), as
/// a person does, not through the object.
pub const PRE_GRASP: f64 = 0.1;
/// Within this distance (m) of its first goal's pre-grasp point a switching operator turns to
/// the second.
pub const SWITCH_DISTANCE: f64 = 0.06;

/// The simulated operator (module docs); `key=value,...` on the command line, anything left out
/// keeps its default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OperatorSpec {
    /// `k`: the spring towards the moving target, N/m. Default 150.
    pub stiffness: f64,
    /// `c`: the operator's own damping, N s/m. Default 15.
    pub damping: f64,
    /// The target's speed towards the goal, m/s. Default 0.1.
    pub speed: f64,
    /// Standard deviation of the heading error, degrees. Default 15.
    pub heading_deg: f64,
    /// Standard deviation of the force noise, N. Default 1.
    pub noise: f64,
    /// Correlation time of the force noise, s. Default 0.3.
    pub noise_time: f64,
    /// Largest turn of the goal about the object's symmetry, degrees. Default 30.
    pub spread_deg: f64,
    /// Share of the trials in which the operator switches objects, in [0, 1]. Default 0.5.
    pub switch: f64,
}

impl Default for OperatorSpec {
    fn default() -> Self {
        Self {
            stiffness: 150.0,
            damping: 15.0,
            speed: 0.1,
            heading_deg: 15.0,
            noise: 1.0,
            noise_time: 0.3,
            spread_deg: 30.0,
            switch: 0.5,
        }
    }
}

impl OperatorSpec {
    /// The keys of the command-line form, in order.
    pub const KEYS: [&'static str; 8] = [
        "stiffness",
        "damping",
        "speed",
        "heading_deg",
        "noise",
        "noise_time",
        "spread_deg",
        "switch",
    ];

    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| {
            Err(SettingsError::Invalid { field, reason }.into())
        };
        for (field, v, positive) in [
            ("operator.stiffness", self.stiffness, true),
            ("operator.damping", self.damping, false),
            ("operator.speed", self.speed, true),
            ("operator.heading_deg", self.heading_deg, false),
            ("operator.noise", self.noise, false),
            ("operator.noise_time", self.noise_time, true),
            ("operator.spread_deg", self.spread_deg, false),
        ] {
            if !(v.is_finite() && (v > 0.0 || (!positive && v == 0.0))) {
                let what = if positive { "positive" } else { "non-negative" };
                return bad(field, format!("must be finite and {what}, got {v}"));
            }
        }
        if !(0.0..=1.0).contains(&self.switch) {
            return bad(
                "operator.switch",
                format!("must be in [0, 1], got {}", self.switch),
            );
        }
        Ok(())
    }
}

impl std::str::FromStr for OperatorSpec {
    type Err = Error;

    /// `key=value,...` with the keys of [`OperatorSpec::KEYS`]; `default` alone for the defaults.
    fn from_str(s: &str) -> Result<Self> {
        let mut spec = Self::default();
        let s = s.trim();
        if s.is_empty() || s == "default" {
            return Ok(spec);
        }
        for item in s.split(',') {
            let Some((key, value)) = item.split_once('=') else {
                return Err(SettingsError::Invalid {
                    field: "operator",
                    reason: format!(
                        "`{item}` is not key=value (keys: {})",
                        Self::KEYS.join(", ")
                    ),
                }
                .into());
            };
            let key = key.trim();
            let v: f64 = value.trim().parse().map_err(|_| SettingsError::Invalid {
                field: "operator",
                reason: format!("`{key}`: `{}` is not a number", value.trim()),
            })?;
            let slot = match key {
                "stiffness" => &mut spec.stiffness,
                "damping" => &mut spec.damping,
                "speed" => &mut spec.speed,
                "heading_deg" => &mut spec.heading_deg,
                "noise" => &mut spec.noise,
                "noise_time" => &mut spec.noise_time,
                "spread_deg" => &mut spec.spread_deg,
                "switch" => &mut spec.switch,
                _ => {
                    return Err(SettingsError::Invalid {
                        field: "operator",
                        reason: format!("unknown key `{key}` (keys: {})", Self::KEYS.join(", ")),
                    }
                    .into());
                }
            };
            *slot = v;
        }
        spec.validate()?;
        Ok(spec)
    }
}

/// Where the operator goes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Goal {
    /// The object's index.
    pub object: usize,
    /// The grasp position, world frame.
    pub position: [f64; 3],
    /// The heading error at the start of the approach, rad (a turn about the vertical).
    pub heading_error: f64,
    /// The pre-grasp point the operator passes first, world frame: [`PRE_GRASP`] back from
    /// the grasp along the demonstration's approach axis.
    pub pre_grasp: [f64; 3],
}

/// A trial's operator: one goal, or two when it switches.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatorPlan {
    /// The goals in order.
    pub goals: Vec<Goal>,
    /// The noise's seed.
    pub noise_seed: u64,
}

/// The operator's plan of trial `trial` (its own stream `rng`) from the arm's `start` (world):
/// the first object by turns, the second (if it switches) the next one. Each goal is a
/// demonstrated final pose turned about the object's vertical axis to the side that faces where
/// the operator comes from (the start, then the previous pre-grasp point), give or take
/// `spread_deg`.
pub fn plan_operator(
    objects: &[GuideObject<'_>],
    start: &Vector3<f64>,
    operator: &OperatorSpec,
    trial: usize,
    rng: &mut Rng,
) -> Result<OperatorPlan> {
    let mut from = *start;
    let n = objects.len();
    let first = trial % n;
    let switches = rng.uniform(0.0, 1.0) < operator.switch;
    let order: Vec<usize> = if switches {
        vec![first, (first + 1) % n]
    } else {
        vec![first]
    };
    let mut goals = Vec::new();
    for o in order {
        let obj = &objects[o];
        let ends = &obj.skill.end_poses;
        if ends.is_empty() {
            return Err(SettingsError::Invalid {
                field: "analyses",
                reason: format!("`{}` has no demonstrated final pose", obj.skill.name),
            }
            .into());
        }
        let k = ((rng.uniform(0.0, 1.0) * ends.len() as f64) as usize).min(ends.len() - 1);
        let spread = operator.spread_deg.to_radians();
        let p = ends[k].position;
        // Turned about the object's axis to the side facing where the operator comes from,
        // within the spread (a person does not reach round an object).
        let facing = {
            let f = obj.world_t_object.inverse().transform(&from);
            f.y.atan2(f.x) - p.y.atan2(p.x)
        };
        let turn = match obj.shape {
            Shape::Cylinder { .. } | Shape::Sphere { .. } => UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                facing + rng.uniform(-spread, spread),
            ),
            _ => UnitQuaternion::identity(),
        };
        let grasp = obj.world_t_object.compose(&Pose3 {
            position: turn * p,
            orientation: turn * ends[k].orientation,
        });
        let pre = grasp.position - grasp.orientation * Vector3::z() * PRE_GRASP;
        from = pre;
        let w = grasp.position;
        goals.push(Goal {
            object: o,
            position: [w.x, w.y, w.z],
            heading_error: rng.normal(operator.heading_deg.to_radians()),
            pre_grasp: [pre.x, pre.y, pre.z],
        });
    }
    Ok(OperatorPlan {
        goals,
        noise_seed: rng.next_u64(),
    })
}

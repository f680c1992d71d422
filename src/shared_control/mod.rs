//! Shared control (paper Sec. 5.6) with adaptive virtual guides (paper Sec. 5.6, Fig. 19): a person drags the
//! end effector; far from every object the arm is fully compliant, near one it recognises the
//! object and the phase and applies that skill's learned gains, so that the directions the
//! demonstrations agree on are corrected and the person keeps the rest.
//!
//! **Intention and phase** (eq. 18 with the Cartesian position distance, as the paper does:
//! `x'_t = x_{M1,t}`, `M = M1`). For each placed object `o`, the tool centre point `p` in the
//! object's frame is compared with the position path of its skill's reference (the knots of the
//! optimal strategy's track, decoded to Cartesian positions, linear between knots):
//!
//! `s_o = argmin_s |p_o - r_o(s)|`, `d_o = |p_o - r_o(s_o)|`,
//!
//! the recognised object is `o* = argmin_o d_o` if `d_o* <= threshold`, else none.
//!
//! **The guide.** With no object recognised the impedance has zero stiffness: the commanded
//! wrench is damping only, `-Kv v` (`Kv` of the default stiffness, [`ImpedanceSettings`](crate::control::ImpedanceSettings)). With
//! `o*` recognised the impedance (`w Kp`, `Kv`) pulls towards the manifold LQR command of `o*`'s
//! skill (eqs. 12-16, [`ManifoldLqr::command`]) at the phase `min(s_o* + lookahead, 1)`: the
//! gains "at some `delta s` ahead of the current phase" of the paper. `w` ([`fade`]) is 1 within
//! half the threshold and falls smoothly to 0 at it: a guide whose full stiffness began at the
//! threshold would jump there and, being stronger than a person, hold the arm inside. Along a direction of zero
//! precision the command follows the arm (zero gain), so the person moves it freely; along a
//! precise one the command holds the reference.
//!
//! **The simulated operator** ([`OperatorSpec`]): a force on the end effector (no torque) that
//! pulls it towards a target point moving at `speed` towards the operator's goal, a grasp
//! position of the chosen object (a demonstrated final pose turned about the object's vertical
//! axis to the side facing the operator, give or take `spread_deg`: round a can, over a ball),
//! first to a pre-grasp point [`PRE_GRASP`] back along the gripper's approach axis, with a
//! heading error (a turn about the vertical, drawn with `heading_deg`, that shrinks as the
//! point nears, as a person corrects), then straight in; with coloured noise:
//!
//! `f = k (target - p) - c v + n`, `n` an Ornstein-Uhlenbeck force of standard deviation
//! `noise` and correlation time `noise_time`.
//!
//! In a share `switch` of the trials the operator first goes near one object and, once within
//! [`SWITCH_DISTANCE`] of it, turns to the other (the paper: "first near the baseball, then near
//! the chips can"). A trial ends when the operator's target has reached its last goal and the
//! arm has settled there, or at the time limit; the final object's criteria (DESIGN "Trials and
//! success") judge it. Every trial also runs with the same operator and no guides (fully
//! compliant throughout) as its twin.
//!
//! The module's parts: the operator model ([`operator`]), the guided trial ([`trial`]), the
//! objects' placements ([`placement`]), the guides' stiffness ([`stiffness`]), a trial written
//! as a robot run ([`record`]) and the outcome's summary ([`summary`]). Here: the settings, the
//! placed objects with their guides, the intention (eq. 18) and the guide's command.

pub mod operator;
pub mod placement;
pub mod record;
pub mod stiffness;
pub mod summary;
pub mod trial;

pub use operator::{Goal, OperatorPlan, OperatorSpec, PRE_GRASP, SWITCH_DISTANCE, plan_operator};
pub use placement::{check_placements, place_objects};
pub use record::{GuideInfo, write_guide_run};
pub use stiffness::{Direction, Stiffness, probe_stiffness};
pub use trial::{GOAL_TOLERANCE, GuideRun, GuideSample, run_guided_trial};

use crate::error::{Result, SettingsError};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::control::{ManifoldLqr, Track};
use crate::coords::Dimension;
use crate::coords::Pose3;
use crate::object::Shape;
use crate::replay::TrialSettings;
use crate::skill::{Skill, Strategy};

/// Settings of guided trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GuideSettings {
    /// `delta s`: the guide's gains are those of the phase this far ahead of the estimate.
    /// Default 0.05.
    pub lookahead: f64,
    /// Beyond this Cartesian distance (m) from every object's reference the arm is fully
    /// compliant. Default 0.15.
    pub threshold: f64,
    /// The trial's time limit, s. Default 30.
    pub time_limit: f64,
    /// The controllers (command period, impedance, DLS) and the settling speeds.
    pub trial: TrialSettings,
}

impl Default for GuideSettings {
    fn default() -> Self {
        Self {
            lookahead: 0.05,
            threshold: 0.15,
            time_limit: 30.0,
            trial: TrialSettings::default(),
        }
    }
}

impl GuideSettings {
    /// Checks ranges (the trial settings included).
    pub fn validate(&self) -> Result<()> {
        self.trial.validate()?;
        let bad = |field: &'static str, reason: String| {
            Err(SettingsError::Invalid { field, reason }.into())
        };
        if !(self.lookahead.is_finite() && (0.0..=1.0).contains(&self.lookahead)) {
            return bad(
                "lookahead",
                format!("must be in [0, 1] (a phase), got {}", self.lookahead),
            );
        }
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            return bad(
                "threshold",
                format!("must be positive (m), got {}", self.threshold),
            );
        }
        if !(self.time_limit.is_finite() && self.time_limit >= self.trial.tracking.dt) {
            return bad(
                "time_limit",
                format!(
                    "must be at least one command period, got {}",
                    self.time_limit
                ),
            );
        }
        Ok(())
    }
}

/// A placed object with its skill's guide.
#[derive(Debug, Clone)]
pub struct GuideObject<'a> {
    /// The skill.
    pub skill: &'a Skill,
    /// Its primitive.
    pub shape: Shape,
    /// The object's pose in the world (the robot's root frame).
    pub world_t_object: Pose3,
    /// The optimal strategy's controller.
    pub lqr: ManifoldLqr,
    /// The reference's positions (object frame) at the track's knots, with their phases.
    pub path: Vec<(f64, Vector3<f64>)>,
}

/// A reference path: positions (object frame) at the knots, with their phases.
pub(crate) type ReferencePath = Vec<(f64, Vector3<f64>)>;

/// A track's reference positions (object frame) at its knots, with their phases.
fn reference_path(track: &Track) -> Result<ReferencePath> {
    track
        .knots
        .iter()
        .map(|k| Ok((k.phase, track.knot_pose(k)?.position)))
        .collect()
}

/// The reference path of each skill's optimal strategy ([`reference_path`]).
pub(crate) fn reference_paths(skills: &[&Skill]) -> Result<Vec<ReferencePath>> {
    skills
        .iter()
        .map(|s| reference_path(&Track::from_skill(s, Strategy::Optimal)?))
        .collect()
}

/// Refuses a planar skill: guided trials run on the Panda.
pub fn check_spatial(skill: &Skill) -> Result<()> {
    if skill.dimension != Dimension::Spatial {
        return Err(SettingsError::Invalid {
            field: "analyses",
            reason: format!(
                "`{}` is planar; guided trials run on the Panda (3-D skills)",
                skill.name
            ),
        }
        .into());
    }
    Ok(())
}

impl<'a> GuideObject<'a> {
    /// The guide of `skill` with its object at `world_t_object`.
    pub fn new(skill: &'a Skill, world_t_object: Pose3, settings: &GuideSettings) -> Result<Self> {
        check_spatial(skill)?;
        let track = Track::from_skill(skill, Strategy::Optimal)?;
        let path = reference_path(&track)?;
        let lqr = ManifoldLqr::new(track, skill.duration, settings.trial.tracking)?
            .under_impedance(&settings.trial.impedance);
        Ok(Self {
            skill,
            shape: Shape::from_spec(&skill.object)?,
            world_t_object,
            lqr,
            path,
        })
    }

    /// Eq. (18) with the Cartesian distance: the phase of the reference point nearest to
    /// `p` (object frame) and the distance to it, the path linear between knots.
    pub fn nearest(&self, p: &Vector3<f64>) -> (f64, f64) {
        let mut best = (0.0, f64::INFINITY);
        if let [(s, a)] = self.path.as_slice() {
            return (*s, (p - a).norm());
        }
        for w in self.path.windows(2) {
            let ((sa, a), (sb, b)) = (w[0], w[1]);
            let ab = b - a;
            let len2 = ab.norm_squared();
            let t = if len2 > 0.0 {
                ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (p - (a + ab * t)).norm();
            if d < best.1 {
                best = (sa + t * (sb - sa), d);
            }
        }
        best
    }
}

/// Which object the arm is near (module docs), at which phase and how far.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Intention {
    /// The recognised object's index, `None` beyond the threshold of all.
    pub object: Option<usize>,
    /// The nearest object's index (recognised or not).
    pub nearest: usize,
    /// The phase on the nearest object's reference.
    pub phase: f64,
    /// The distance to it, m.
    pub distance: f64,
}

/// The intention at the tool centre point `ee` (world frame).
pub fn recognise(objects: &[GuideObject<'_>], ee: &Vector3<f64>, threshold: f64) -> Intention {
    let mut best = Intention {
        object: None,
        nearest: 0,
        phase: 0.0,
        distance: f64::INFINITY,
    };
    for (i, o) in objects.iter().enumerate() {
        let p = o.world_t_object.inverse().transform(ee);
        let (phase, distance) = o.nearest(&p);
        if distance < best.distance {
            best = Intention {
                object: None,
                nearest: i,
                phase,
                distance,
            };
        }
    }
    if best.distance <= threshold {
        best.object = Some(best.nearest);
    }
    best
}

/// The guide's weight at distance `d` from the recognised reference: 1 within half the
/// threshold, then `(1 + cos(pi u)) / 2` with `u = (d - threshold/2) / (threshold/2)`, 0 at the
/// threshold and beyond. The learned stiffness is scaled by it, so that it does not jump where
/// the guide begins and the operator can pull the arm out of it.
pub fn fade(d: f64, threshold: f64) -> f64 {
    let half = 0.5 * threshold;
    if d <= half {
        1.0
    } else if d >= threshold {
        0.0
    } else {
        0.5 * (1.0 + (std::f64::consts::PI * (d - half) / half).cos())
    }
}

/// The guide's command and gains at the measured pose `ee` (world frame) for `intention`:
/// the command (world frame) and `Kp`; with no object recognised (or `guides` off) the
/// pose itself and zero stiffness.
pub fn guide_command(
    objects: &[GuideObject<'_>],
    intention: &Intention,
    ee: &Pose3,
    settings: &GuideSettings,
    guides: bool,
) -> Result<(Pose3, [f64; 6])> {
    match intention.object {
        Some(i) if guides => {
            let o = &objects[i];
            let ow = o.world_t_object.inverse();
            let s = (intention.phase + settings.lookahead).min(1.0);
            let c = o.lqr.command(&ow.compose(ee), s)?;
            let w = fade(intention.distance, settings.threshold);
            Ok((
                o.world_t_object.compose(&c.pose),
                settings.trial.impedance.stiffness.map(|k| k * w),
            ))
        }
        _ => Ok((*ee, [0.0; 6])),
    }
}

//! Shared control with adaptive virtual guides (paper Sec. 5.6, Fig. 19): a person drags the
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
//! wrench is damping only, `-Kv v` (`Kv` of the default stiffness, [`ImpedanceSettings`]). With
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

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::control::{
    Arm, EndEffector, ManifoldLqr, Period, Track, commanded_wrench, follow_command, frame_pose,
    pose_error,
};
use crate::coords::Pose3;
use crate::error::{Error, Result};
use crate::replay::{Shape, TrialPath, TrialSettings, Verdict, judge, place_object};
use crate::rng::Rng;
use crate::robot::Chain;
use crate::skill::{Skill, Strategy};

/// The operator comes to a grasp from this far back along the gripper's approach axis (m), as
/// a person does, not through the object.
pub const PRE_GRASP: f64 = 0.1;
/// Within this distance (m) of its first goal's pre-grasp point a switching operator turns to
/// the second.
pub const SWITCH_DISTANCE: f64 = 0.06;
/// The operator lets go within this distance (m) of its last goal once the arm has settled.
pub const GOAL_TOLERANCE: f64 = 0.01;
/// The Panda's reach from its shoulder (m), for the placements' check.
const REACH: f64 = 0.8;
/// The Panda's shoulder in its base frame (m).
const SHOULDER: [f64; 3] = [0.0, 0.0, 0.333];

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
        let bad =
            |field: &'static str, reason: String| Err(Error::InvalidSetting { field, reason });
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
                return Err(Error::InvalidSetting {
                    field: "operator",
                    reason: format!(
                        "`{item}` is not key=value (keys: {})",
                        Self::KEYS.join(", ")
                    ),
                });
            };
            let key = key.trim();
            let v: f64 = value.trim().parse().map_err(|_| Error::InvalidSetting {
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
                    return Err(Error::InvalidSetting {
                        field: "operator",
                        reason: format!("unknown key `{key}` (keys: {})", Self::KEYS.join(", ")),
                    });
                }
            };
            *slot = v;
        }
        spec.validate()?;
        Ok(spec)
    }
}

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
        let bad =
            |field: &'static str, reason: String| Err(Error::InvalidSetting { field, reason });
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
type Path = Vec<(f64, Vector3<f64>)>;

/// A track's reference positions (object frame) at its knots, with their phases.
fn reference_path(track: &Track) -> Result<Path> {
    track
        .knots
        .iter()
        .map(|k| Ok((k.phase, track.knot_pose(k)?.position)))
        .collect()
}

/// The reference path of each skill's optimal strategy ([`reference_path`]).
fn reference_paths(skills: &[&Skill]) -> Result<Vec<Path>> {
    skills
        .iter()
        .map(|s| reference_path(&Track::from_skill(s, Strategy::Optimal)?))
        .collect()
}

/// The horizontal radius of a primitive's footprint (m).
fn footprint(shape: &Shape) -> f64 {
    match *shape {
        Shape::Sphere { radius } | Shape::Cylinder { radius, .. } => radius,
        Shape::Box { half } => half[0].hypot(half[1]),
        Shape::None => 0.0,
    }
}

impl<'a> GuideObject<'a> {
    /// The guide of `skill` with its object at `world_t_object`.
    pub fn new(skill: &'a Skill, world_t_object: Pose3, settings: &GuideSettings) -> Result<Self> {
        if skill.dimension != 3 {
            return Err(Error::InvalidSetting {
                field: "analyses",
                reason: format!(
                    "`{}` is planar; guided trials run on the Panda (3-D skills)",
                    skill.name
                ),
            });
        }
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
            return Err(Error::InvalidSetting {
                field: "analyses",
                reason: format!("`{}` has no demonstrated final pose", obj.skill.name),
            });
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

/// One logged sample of a guided trial (one per command period).
#[derive(Debug, Clone, PartialEq)]
pub struct GuideSample {
    /// Trial time, s.
    pub t: f64,
    /// Joint values.
    pub q: Vec<f64>,
    /// The tool centre point, world frame.
    pub ee_world: Pose3,
    /// The recognised object, phase and distance.
    pub intention: Intention,
    /// The object the operator is heading to.
    pub heading_to: usize,
    /// The guide's command, world frame (the pose itself when compliant).
    pub command: Pose3,
    /// `Kp` in force during the period that follows.
    pub stiffness: [f64; 6],
    /// The wrench the impedance commands, `Kp e - Kv v`, world axes.
    pub guide_wrench: [f64; 6],
    /// The end effector's twist `v`, world axes.
    pub twist: [f64; 6],
    /// The operator's force, N, world axes.
    pub operator_force: [f64; 3],
}

/// A finished guided trial.
#[derive(Debug, Clone, PartialEq)]
pub struct GuideRun {
    /// With the guides (or fully compliant throughout).
    pub guided: bool,
    /// The operator's plan.
    pub plan: OperatorPlan,
    /// The log.
    pub samples: Vec<GuideSample>,
    /// When the operator turned to each goal, s (0 for the first).
    pub goal_times: Vec<f64>,
    /// Whether the operator reached its last goal and the arm settled before the time limit.
    pub settled: bool,
    /// The final object's verdict.
    pub verdict: Verdict,
    /// `integral |f_operator| dt`, N s.
    pub effort: f64,
    /// The threshold it ran with, m.
    pub threshold: f64,
}

impl GuideRun {
    /// The share of samples at which the recognised object is the one the operator heads to,
    /// after the first 20 % of each approach (none recognised counts as wrong); `None` if no
    /// sample qualifies.
    pub fn intention_share(&self) -> Option<f64> {
        let end = self.samples.last().map_or(0.0, |s| s.t);
        let mut hits = 0usize;
        let mut count = 0usize;
        for (k, &t0) in self.goal_times.iter().enumerate() {
            let t1 = self.goal_times.get(k + 1).copied().unwrap_or(end);
            let from = t0 + 0.2 * (t1 - t0);
            for s in self
                .samples
                .iter()
                .filter(|s| s.t >= from && s.t < t1.max(from + 1e-9))
            {
                count += 1;
                hits += usize::from(s.intention.object == Some(s.heading_to));
            }
        }
        (count > 0).then(|| hits as f64 / count as f64)
    }

    /// For a switching operator: the time from the switch until the second object is first
    /// recognised, s (`None` without a switch or if it never is).
    pub fn switch_delay(&self) -> Option<f64> {
        let (t, goal) = (self.goal_times.get(1)?, self.plan.goals.get(1)?);
        self.samples
            .iter()
            .find(|s| s.t >= *t && s.intention.object == Some(goal.object))
            .map(|s| s.t - t)
    }
}

/// Runs one guided trial (module docs) from `home`, with the guides or without.
pub fn run_guided_trial(
    objects: &[GuideObject<'_>],
    chain: &Chain,
    home: &[f64],
    settings: &GuideSettings,
    operator: &OperatorSpec,
    plan: &OperatorPlan,
    guides: bool,
) -> Result<GuideRun> {
    settings.validate()?;
    operator.validate()?;
    chain.check(home)?;
    let Some(last_goal) = plan.goals.last() else {
        return Err(Error::InvalidSetting {
            field: "operator",
            reason: "the plan has no goal".into(),
        });
    };
    if plan.goals.iter().any(|g| g.object >= objects.len()) {
        return Err(Error::InvalidSetting {
            field: "operator",
            reason: format!("a goal names an object beyond the {} placed", objects.len()),
        });
    }
    let imp = &settings.trial.impedance;
    let dt = settings.trial.tracking.dt;
    let inner = (dt / imp.dt).round() as usize;
    let periods = (settings.time_limit / dt).ceil() as usize;
    let mut noise_rng = Rng::new(plan.noise_seed);
    let mut arm = Arm::at_rest(home);
    let start = frame_pose(chain, &arm.q);
    let mut target = start.position;
    let mut goal_index = 0usize;
    let mut goal_times = vec![0.0];
    // Where the target's current leg began (the heading error shrinks with the way left).
    let mut approach_start = start.position;
    // 0: towards the goal's pre-grasp point; 1: in to the grasp.
    let mut leg = 0u8;
    let mut noise = Vector3::zeros();
    let decay = (-dt / operator.noise_time).exp();
    let kick = operator.noise * (1.0 - decay * decay).sqrt();
    let mut samples = Vec::with_capacity(periods + 1);
    let mut settled = false;
    let mut effort = 0.0;
    for k in 0..=periods {
        let t = k as f64 * dt;
        let ee_pose = frame_pose(chain, &arm.q);
        let ee = EndEffector {
            pose: ee_pose,
            twist: arm.twist,
        };
        // The switch: near the first goal's pre-grasp point the operator turns to the next.
        let pre = Vector3::from(plan.goals[goal_index].pre_grasp);
        if goal_index + 1 < plan.goals.len() && (ee_pose.position - pre).norm() < SWITCH_DISTANCE {
            goal_index += 1;
            goal_times.push(t);
            approach_start = target;
            leg = 0;
        }
        let goal = plan.goals[goal_index];
        let goal_p = Vector3::from(goal.position);
        let last = goal_index + 1 == plan.goals.len();
        let intention = recognise(objects, &ee_pose.position, settings.threshold);
        let (command, kp) = guide_command(objects, &intention, &ee_pose, settings, guides)?;
        let guide_wrench = commanded_wrench(&command, &ee, &kp, imp);
        // The operator: a spring to a target moving towards the pre-grasp point (turned by a
        // heading error that shrinks with the remaining distance), then, at the last goal,
        // straight in to the grasp.
        let waypoint = if leg == 0 {
            Vector3::from(goal.pre_grasp)
        } else {
            goal_p
        };
        let to_goal = waypoint - target;
        let remaining = to_goal.norm();
        if remaining > 0.0 {
            let initial = (waypoint - approach_start).norm().max(1e-9);
            let error = if leg == 0 { goal.heading_error } else { 0.0 };
            let turn = UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                error * (remaining / initial).min(1.0),
            );
            let step = (operator.speed * dt).min(remaining);
            let dir = turn * (to_goal / remaining);
            target += dir * step;
            // Never beyond the waypoint's distance: the turned step may not close in; the
            // last steps go straight.
            if (waypoint - target).norm() >= remaining {
                target = waypoint - to_goal * ((remaining - step).max(0.0) / remaining);
            }
        } else if leg == 0 && last {
            leg = 1;
            approach_start = target;
        }
        noise = noise * decay
            + Vector3::new(
                noise_rng.normal(kick),
                noise_rng.normal(kick),
                noise_rng.normal(kick),
            );
        let twist = arm.twist;
        let v = Vector3::new(twist[0], twist[1], twist[2]);
        let f = (target - ee_pose.position) * operator.stiffness - v * operator.damping + noise;
        let operator_force = [f.x, f.y, f.z];
        samples.push(GuideSample {
            t,
            q: arm.q.clone(),
            ee_world: ee_pose,
            intention,
            heading_to: goal.object,
            command,
            stiffness: kp,
            guide_wrench,
            twist: std::array::from_fn(|i| twist[i]),
            operator_force,
        });
        let speed = v.norm();
        let spin = Vector3::new(twist[3], twist[4], twist[5]).norm();
        if last
            && leg == 1
            && (target - goal_p).norm() < 1e-12
            && (ee_pose.position - goal_p).norm() < GOAL_TOLERANCE
            && k > 0
            && speed < settings.trial.settle_linear_speed
            && spin < settings.trial.settle_angular_speed
        {
            settled = true;
            break;
        }
        if k == periods {
            break;
        }
        effort += f.norm() * dt;
        let force = Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
        follow_command(
            chain,
            &mut arm,
            &Period {
                command,
                stiffness: kp,
                wrench: force,
                null_target: Some(home),
                steps: inner,
            },
            imp,
        );
    }
    let fin = &objects[last_goal.object];
    let ow = fin.world_t_object.inverse();
    let poses: Vec<Pose3> = samples.iter().map(|s| ow.compose(&s.ee_world)).collect();
    let final_command = samples
        .last()
        .map_or(ow.compose(&start), |s| ow.compose(&s.command));
    let limit_violation = samples.iter().find_map(|s| match chain.check(&s.q) {
        Err(Error::JointOutOfLimit { joint, q, lo, hi }) => Some((joint, q, lo, hi)),
        _ => None,
    });
    let verdict = judge(
        &fin.skill.object,
        3,
        &fin.skill.end_poses,
        &TrialPath {
            poses: &poses,
            final_command,
            limit_violation,
        },
    )?;
    Ok(GuideRun {
        guided: guides,
        plan: plan.clone(),
        samples,
        goal_times,
        settled,
        verdict,
        effort,
        threshold: settings.threshold,
    })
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
    Err(Error::InvalidSetting {
        field: "placements",
        reason: format!(
            "no placement of the {} objects apart and within reach in 1000 draws",
            skills.len()
        ),
    })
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
    paths: &[Path],
    placed: &[Pose3],
    start: &Vector3<f64>,
    settings: &GuideSettings,
) -> Result<()> {
    if skills.len() != placed.len() {
        return Err(Error::InvalidSetting {
            field: "placements",
            reason: format!("{} placements for {} objects", placed.len(), skills.len()),
        });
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
                return Err(Error::InvalidSetting {
                    field: "placements",
                    reason: format!(
                        "objects {} (`{}`) and {} (`{}`) overlap: centres {apart:.3} m apart, \
                         at least {need:.3} m needed (footprints and twice the threshold)",
                        i + 1,
                        skills[i].name,
                        j + 1,
                        skills[j].name
                    ),
                });
            }
        }
    }
    let shoulder = Vector3::from(SHOULDER);
    for ((skill, wo), path) in skills.iter().zip(placed).zip(paths) {
        for (phase, local) in path {
            let p = wo.transform(local);
            if (p - start).norm() <= settings.threshold {
                return Err(Error::InvalidSetting {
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
                });
            }
            if (p - shoulder).norm() > REACH || p.z < 0.0 {
                return Err(Error::InvalidSetting {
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
                });
            }
        }
    }
    Ok(())
}

/// The guide's stiffness along a direction: the restoring force per cm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stiffness {
    /// The skill.
    pub object: String,
    /// The estimated phase held during the probe.
    pub phase: f64,
    /// `radial`, `circumferential`, `axial` (cylinder) or `radial`, `tangential-1`,
    /// `tangential-2` (sphere), or `x`, `y`, `z`.
    pub direction: String,
    /// `-u . (F(x + h u) - F(x - h u)) / 2h` with `h` = 1 cm, N/cm.
    pub newton_per_cm: f64,
    /// The unit direction `u`, object frame.
    pub axis: [f64; 3],
    /// The reference position `x` probed, object frame.
    pub at: [f64; 3],
}

/// The guide's stiffness at phase `phase` of `object`'s reference: the arm is put on the
/// reference pose `x` (object frame), displaced by 1 cm either way along each direction of the
/// object's geometry, and the force the guide commands there at rest (`Kp` times the command's
/// offset, the phase held, `lookahead` ahead) is differenced: `-u . (F(x + h u) - F(x - h u)) /
/// 2h`. Also returns, for a cylinder, the angle (degrees, horizontal) between the gripper's
/// approach axis and the direction to the axis once the arm, turned 30 degrees round the axis
/// with its orientation unchanged and held there, has let its orientation follow the command for
/// 10 s (`None` for other primitives).
pub fn probe_stiffness(
    object: &GuideObject<'_>,
    phase: f64,
    settings: &GuideSettings,
) -> Result<(Vec<Stiffness>, Option<f64>)> {
    let track = object.lqr.track();
    let x0 = track.knot_pose(&track.at(phase))?;
    let s = (phase + settings.lookahead).min(1.0);
    let kp = settings.trial.impedance.stiffness;
    let force = |x: &Pose3| -> Result<Vector3<f64>> {
        let c = object.lqr.command(x, s)?;
        let e = pose_error(&c.pose, x);
        Ok(Vector3::new(kp[0] * e[0], kp[1] * e[1], kp[2] * e[2]))
    };
    let p = x0.position;
    let horizontal = Vector3::new(p.x, p.y, 0.0);
    let radial3 = p.norm();
    let dirs: Vec<(&str, Vector3<f64>)> = match object.shape {
        Shape::Cylinder { .. } if horizontal.norm() > 1e-6 => {
            let r = horizontal / horizontal.norm();
            vec![
                ("radial", r),
                ("circumferential", Vector3::z().cross(&r)),
                ("axial", Vector3::z()),
            ]
        }
        Shape::Sphere { .. } if radial3 > 1e-6 => {
            let r = p / radial3;
            let a = if r.z.abs() < 0.9 {
                Vector3::z()
            } else {
                Vector3::x()
            };
            let t1 = a.cross(&r).normalize();
            let t2 = r.cross(&t1);
            vec![("radial", r), ("tangential-1", t1), ("tangential-2", t2)]
        }
        _ => vec![
            ("x", Vector3::x()),
            ("y", Vector3::y()),
            ("z", Vector3::z()),
        ],
    };
    let h = 0.01;
    let mut out = Vec::new();
    for (name, u) in dirs {
        let moved = |sign: f64| Pose3 {
            position: p + u * (sign * h),
            orientation: x0.orientation,
        };
        let df = force(&moved(1.0))? - force(&moved(-1.0))?;
        out.push(Stiffness {
            object: object.skill.name.clone(),
            phase,
            direction: name.to_string(),
            // Per cm: the difference spans 2 cm.
            newton_per_cm: -u.dot(&df) / 2.0,
            axis: [u.x, u.y, u.z],
            at: [p.x, p.y, p.z],
        });
    }
    let pointing = match object.shape {
        Shape::Cylinder { .. } if horizontal.norm() > 1e-6 => {
            let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians());
            let x = Pose3 {
                position: turn * p,
                orientation: x0.orientation,
            };
            // Held there (the operator applies no torque): the orientation follows the
            // command until it settles, 10 s of command periods.
            let mut x = x;
            for _ in 0..(10.0 / settings.trial.tracking.dt) as usize {
                x.orientation = object.lqr.command(&x, s)?.pose.orientation;
            }
            let approach = x.orientation * Vector3::z();
            let to_axis = -Vector3::new(x.position.x, x.position.y, 0.0);
            let a = Vector3::new(approach.x, approach.y, 0.0);
            Some(if a.norm() > 1e-9 && to_axis.norm() > 1e-9 {
                a.angle(&to_axis).to_degrees()
            } else {
                90.0
            })
        }
        _ => None,
    };
    Ok((out, pointing))
}

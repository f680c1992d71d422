//! One guided trial: the operator drags the arm, the guide (or none) answers.

use crate::error::{Error, Result, RobotError, SettingsError};
use nalgebra::{UnitQuaternion, Vector3, Vector6};

use super::operator::{Goal, OperatorPlan, OperatorSpec, SWITCH_DISTANCE};
use super::{GuideObject, GuideSettings, Intention, guide_command, recognise};
use crate::control::{Arm, EndEffector, Period, commanded_wrench, follow_command, frame_pose};
use crate::coords::Pose3;
use crate::replay::{TrialPath, Verdict, judge};
use crate::rng::Rng;
use crate::robot::Chain;

/// The operator lets go within this distance (m) of its last goal once the arm has settled.
pub const GOAL_TOLERANCE: f64 = 0.01;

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

/// The simulated operator during a trial (paper Sec. 5.6): a spring to a target that walks
/// towards the current goal's pre-grasp point, turned by a heading error that shrinks with the
/// way left, then, at the last goal, straight in to the grasp; plus coloured noise.
struct Walker<'a> {
    plan: &'a OperatorPlan,
    spec: &'a OperatorSpec,
    dt: f64,
    rng: Rng,
    /// The spring's anchor.
    target: Vector3<f64>,
    goal_index: usize,
    /// When the operator turned to each goal, s.
    goal_times: Vec<f64>,
    /// Where the target's current leg began (the heading error shrinks with the way left).
    approach_start: Vector3<f64>,
    /// 0: towards the goal's pre-grasp point; 1: in to the grasp.
    leg: u8,
    noise: Vector3<f64>,
    /// The noise's decay per period and the kick that keeps its standard deviation.
    decay: f64,
    kick: f64,
}

impl<'a> Walker<'a> {
    fn new(plan: &'a OperatorPlan, spec: &'a OperatorSpec, start: Vector3<f64>, dt: f64) -> Self {
        let decay = (-dt / spec.noise_time).exp();
        Self {
            plan,
            spec,
            dt,
            rng: Rng::new(plan.noise_seed),
            target: start,
            goal_index: 0,
            goal_times: vec![0.0],
            approach_start: start,
            leg: 0,
            noise: Vector3::zeros(),
            decay,
            kick: spec.noise * (1.0 - decay * decay).sqrt(),
        }
    }

    /// The goal the operator heads to.
    fn goal(&self) -> Goal {
        self.plan.goals[self.goal_index]
    }

    /// Whether the current goal is the last.
    fn at_last_goal(&self) -> bool {
        self.goal_index + 1 == self.plan.goals.len()
    }

    /// The switch: near a goal's pre-grasp point the operator turns to the next, at `t`.
    fn turn_if_near(&mut self, ee: &Vector3<f64>, t: f64) {
        let pre = Vector3::from(self.goal().pre_grasp);
        if !self.at_last_goal() && (ee - pre).norm() < SWITCH_DISTANCE {
            self.goal_index += 1;
            self.goal_times.push(t);
            self.approach_start = self.target;
            self.leg = 0;
        }
    }

    /// Moves the target one period towards the waypoint (the pre-grasp point, then the
    /// grasp), never beyond the waypoint's distance.
    fn walk(&mut self) {
        let goal = self.goal();
        let waypoint = if self.leg == 0 {
            Vector3::from(goal.pre_grasp)
        } else {
            Vector3::from(goal.position)
        };
        let to_goal = waypoint - self.target;
        let remaining = to_goal.norm();
        if remaining > 0.0 {
            let initial = (waypoint - self.approach_start).norm().max(1e-9);
            let error = if self.leg == 0 {
                goal.heading_error
            } else {
                0.0
            };
            let turn = UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                error * (remaining / initial).min(1.0),
            );
            let step = (self.spec.speed * self.dt).min(remaining);
            let dir = turn * (to_goal / remaining);
            self.target += dir * step;
            // Never beyond the waypoint's distance: the turned step may not close in; the
            // last steps go straight.
            if (waypoint - self.target).norm() >= remaining {
                self.target = waypoint - to_goal * ((remaining - step).max(0.0) / remaining);
            }
        } else if self.leg == 0 && self.at_last_goal() {
            self.leg = 1;
            self.approach_start = self.target;
        }
    }

    /// The operator's force on the arm at `ee` moving at `v`: the spring and damper to the
    /// target, plus the noise advanced one period.
    fn push(&mut self, ee: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        let kick = self.kick;
        self.noise = self.noise * self.decay
            + Vector3::new(
                self.rng.normal(kick),
                self.rng.normal(kick),
                self.rng.normal(kick),
            );
        (self.target - ee) * self.spec.stiffness - v * self.spec.damping + self.noise
    }

    /// Whether the target has come to rest on the last goal's grasp.
    fn holds_last_grasp(&self) -> bool {
        self.at_last_goal()
            && self.leg == 1
            && (self.target - Vector3::from(self.goal().position)).norm() < 1e-12
    }
}

/// Checks a trial's inputs: valid settings, a valid home, a plan whose goals name placed
/// objects. Returns the last goal.
fn check_trial(
    objects: &[GuideObject<'_>],
    chain: &Chain,
    home: &[f64],
    settings: &GuideSettings,
    operator: &OperatorSpec,
    plan: &OperatorPlan,
) -> Result<Goal> {
    settings.validate()?;
    operator.validate()?;
    chain.check(home)?;
    let Some(&last_goal) = plan.goals.last() else {
        return Err(SettingsError::Invalid {
            field: "operator",
            reason: "the plan has no goal".into(),
        }
        .into());
    };
    if plan.goals.iter().any(|g| g.object >= objects.len()) {
        return Err(SettingsError::Invalid {
            field: "operator",
            reason: format!("a goal names an object beyond the {} placed", objects.len()),
        }
        .into());
    }
    Ok(last_goal)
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
    let last_goal = check_trial(objects, chain, home, settings, operator, plan)?;
    let imp = &settings.trial.impedance;
    let dt = settings.trial.tracking.dt;
    let inner = (dt / imp.dt).round() as usize;
    let periods = (settings.time_limit / dt).ceil() as usize;
    let mut arm = Arm::at_rest(home);
    let start = frame_pose(chain, &arm.q);
    let mut walker = Walker::new(plan, operator, start.position, dt);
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
        walker.turn_if_near(&ee_pose.position, t);
        let goal = walker.goal();
        let intention = recognise(objects, &ee_pose.position, settings.threshold);
        let (command, kp) = guide_command(objects, &intention, &ee_pose, settings, guides)?;
        let guide_wrench = commanded_wrench(&command, &ee, &kp, imp);
        walker.walk();
        let twist = arm.twist;
        let v = Vector3::new(twist[0], twist[1], twist[2]);
        let f = walker.push(&ee_pose.position, &v);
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
            operator_force: [f.x, f.y, f.z],
        });
        let spin = Vector3::new(twist[3], twist[4], twist[5]).norm();
        if walker.holds_last_grasp()
            && (ee_pose.position - Vector3::from(goal.position)).norm() < GOAL_TOLERANCE
            && k > 0
            && v.norm() < settings.trial.settle_linear_speed
            && spin < settings.trial.settle_angular_speed
        {
            settled = true;
            break;
        }
        if k == periods {
            break;
        }
        effort += f.norm() * dt;
        follow_command(
            chain,
            &mut arm,
            &Period {
                command,
                stiffness: kp,
                wrench: Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0),
                null_target: Some(home),
                precise: None,
                steps: inner,
            },
            imp,
        );
    }
    let verdict = final_verdict(&objects[last_goal.object], chain, &start, &samples)?;
    Ok(GuideRun {
        guided: guides,
        plan: plan.clone(),
        samples,
        goal_times: walker.goal_times,
        settled,
        verdict,
        effort,
        threshold: settings.threshold,
    })
}

/// The verdict on the final object (DESIGN, "Trials and success"): the path and the last
/// command in its frame, and the first sample outside a joint limit.
fn final_verdict(
    fin: &GuideObject<'_>,
    chain: &Chain,
    start: &Pose3,
    samples: &[GuideSample],
) -> Result<Verdict> {
    let ow = fin.world_t_object.inverse();
    let poses: Vec<Pose3> = samples.iter().map(|s| ow.compose(&s.ee_world)).collect();
    let final_command = samples
        .last()
        .map_or(ow.compose(start), |s| ow.compose(&s.command));
    let limit_violation = samples.iter().find_map(|s| match chain.check(&s.q) {
        Err(Error::Robot(RobotError::JointOutOfLimit { joint, q, lo, hi })) => {
            Some((joint, q, lo, hi))
        }
        _ => None,
    });
    judge(
        &fin.skill.object,
        crate::coords::Dimension::Spatial,
        &fin.skill.end_poses,
        &TrialPath {
            poses: &poses,
            final_command,
            limit_violation,
        },
    )
}

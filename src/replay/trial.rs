//! One closed-loop trial on a kinematic arm (paper Sec. 5.4, Table 4): phase estimate (eq. 19),
//! manifold LQR command (eqs. 12-16) and Cartesian impedance with damped least squares.
//!
//! The object's placement and the robot's first configuration come from the settings'
//! [`Placement`] ([`place_trial`]; by default upright in reach, the robot at the inverse
//! kinematics solution of the drawn start). Every command period (`tracking.dt`, 100 Hz by
//! default) the measured pose `x = T_wo^-1 FK(q)` gives the phase `s = argmin ...` (predicted
//! `s_prev + dt/T`; 0 at the first step), the LQR the command `x_c`, and for the
//! `tracking.dt / impedance.dt` impedance steps that follow (1 kHz) the end effector moves
//! towards `T_wo x_c` under the external wrench of any active [`Perturbation`], the joints
//! following its twist by damped least squares (null space towards home, or with
//! `[impedance] null_space = "plan"` towards the posture of the iLQR plan from the start at the
//! current phase; clamped to the limits): the one closed-loop stepper [`follow_command`] that
//! the guided trials share. One [`TrialSample`] is logged per command
//! period. The trial ends when the phase has reached 1 and the arm has settled (twist below
//! [`TrialSettings::settle_linear_speed`] and [`TrialSettings::settle_angular_speed`]), or after
//! [`TrialSettings::timeout`] `T`; then the four criteria of [`crate::replay::success`] judge it.
//!
//! **The first phase.** A trial's start is drawn from the demonstrations' first poses, so its
//! phase is 0: the first estimate is regularised about 0 like every later one about its
//! prediction. Unregularised, the precision-weighted estimate of eq. (18) put the planar lid's
//! start (at the handle, 2 cm and 0.1 rad from the demonstrated start by the start draw's
//! regularisation) at phase 0.43-0.47, in the broad sweep stage rather than the tight pause at
//! the handle, and the arm swept the lid in half the time; with joint 3 at its limit it cut
//! inside the handle's circle. `planar-box-opening`, closed loop, optimal, seeds 0-5: 44-46 of
//! 50 (25-36 unregularised), `workspace` 13 (0); the other objects within 2 on each seed.

use crate::error::{Error, Result, RobotError, SettingsError};
use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::control::{
    Arm, IlqrProblem, IlqrSettings, ImpedanceSettings, ManifoldLqr, NullSpace, Period,
    PhaseSettings, Track, TrackingSettings, estimate_phase, follow_command, frame_pose, solve_ilqr,
};
use crate::coords::{Pose3, System};
use crate::object::ObjectSpec;
use crate::object::Shape;
use crate::replay::{
    Placement, StartDraw, StartSampler, TrialPath, TrialStart, Verdict, judge, place_trial,
};
use crate::rng::Rng;
use crate::robot::Chain;
use crate::skill::{Skill, Strategy};

/// Settings of a trial, with the controllers' own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrialSettings {
    /// The manifold LQR (command period, `R`, rate limits).
    pub tracking: TrackingSettings,
    /// The impedance model and the DLS.
    pub impedance: ImpedanceSettings,
    /// The phase estimate.
    pub phase: PhaseSettings,
    /// The iLQR of the open-loop plan (`--controller ilqr`, and the posture of
    /// `[impedance] null_space = "plan"`).
    pub ilqr: IlqrSettings,
    /// Where the object stands and where the robot starts. Default
    /// [`Placement::Upright`].
    pub placement: Placement,
    /// The trial's time limit in units of the skill's duration `T`. Default 1.5.
    pub timeout: f64,
    /// Settled below this end-effector speed, m/s. Default 0.01.
    pub settle_linear_speed: f64,
    /// Settled below this angular speed, rad/s. Default 0.05.
    pub settle_angular_speed: f64,
}

impl Default for TrialSettings {
    fn default() -> Self {
        Self {
            tracking: TrackingSettings::default(),
            impedance: ImpedanceSettings::default(),
            phase: PhaseSettings::default(),
            ilqr: IlqrSettings::default(),
            placement: Placement::default(),
            timeout: 1.5,
            settle_linear_speed: 0.01,
            settle_angular_speed: 0.05,
        }
    }
}

impl TrialSettings {
    /// Reads a TOML file of these settings (sections `[tracking]`, `[impedance]`, `[phase]`;
    /// anything left out keeps its default) and validates it.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let s: Self = crate::settings::read_toml(path, "trial settings")?;
        s.validate()?;
        Ok(s)
    }

    /// Checks ranges (the controllers' settings included).
    pub fn validate(&self) -> Result<()> {
        self.tracking.validate()?;
        self.impedance.validate()?;
        self.phase.validate()?;
        self.ilqr.validate()?;
        let ratio = self.tracking.dt / self.impedance.dt;
        if !(ratio.is_finite() && ratio >= 1.0 && (ratio - ratio.round()).abs() < 1e-9) {
            return Err(SettingsError::Invalid {
                field: "tracking.dt",
                reason: format!(
                    "must be a whole multiple of impedance.dt ({} s), got {} s",
                    self.impedance.dt, self.tracking.dt
                ),
            }
            .into());
        }
        for (field, v) in [
            ("timeout", self.timeout),
            ("settle_linear_speed", self.settle_linear_speed),
            ("settle_angular_speed", self.settle_angular_speed),
        ] {
            crate::settings::positive(field, v)?;
        }
        Ok(())
    }
}

/// An external wrench on the end effector during `[start, start + duration)` seconds of trial
/// time: force (N) then torque (N m), in the object frame's axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Perturbation {
    /// Start, s.
    pub start: f64,
    /// Duration, s.
    pub duration: f64,
    /// `[f; tau]`, object axes.
    pub wrench: [f64; 6],
}

/// One logged sample of a trial (one per command period).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSample {
    /// Trial time, s.
    pub t: f64,
    /// Joint values.
    pub q: Vec<f64>,
    /// The end effector (FK of `q`), world frame.
    pub ee_world: Pose3,
    /// The end effector in the object frame.
    pub ee_object: Pose3,
    /// The command, object frame.
    pub command: Pose3,
    /// The estimated phase.
    pub phase: f64,
    /// The system of the residual at that phase.
    pub system: System,
    /// The tracking cost of the command step.
    pub cost: f64,
    /// The external wrench applied during the period that follows, object axes.
    pub wrench: [f64; 6],
}

/// A finished trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRun {
    /// The drawn start (object frame) and its redraws.
    pub start: StartDraw,
    /// The object's pose in the world.
    pub world_t_object: Pose3,
    /// Placements drawn again because they were out of reach.
    pub placement_redraws: usize,
    /// The log.
    pub samples: Vec<TrialSample>,
    /// Whether the phase reached 1 and the arm settled before the time limit.
    pub settled: bool,
    /// The verdict.
    pub verdict: Verdict,
}

/// What a trial runs on.
#[derive(Debug, Clone, Copy)]
pub struct TrialSetup<'a> {
    /// The skill.
    pub skill: &'a Skill,
    /// The strategy it is replayed with.
    pub strategy: Strategy,
    /// The arm's chain to its tool frame.
    pub chain: &'a Chain,
    /// The arm's home (start) configuration.
    pub home: &'a [f64],
    /// The object (primitive, dimensions, hinge).
    pub object: &'a ObjectSpec,
}

/// Runs one trial (module docs) with its own random stream `rng` (the start is its only draw).
///
/// # Example
///
/// Trial 0 of the planar grasp's optimal strategy, as the main job ran it (seed 0): its
/// verdict is the one `reports/baselines/planar-grasp/tables/trials.csv` records, a success.
///
/// ```
/// use geomimic::replay::sweep::trial_seed;
/// use geomimic::replay::{TrialSettings, TrialSetup, run_trial};
/// use geomimic::rng::Rng;
/// use geomimic::robot::{PLANAR_HOME, Robot};
/// use geomimic::skill::{Skill, Strategy};
/// let skill = Skill::read("reports/baselines/planar-grasp/analysis.json".as_ref())?;
/// let robot = Robot::planar_arm()?;
/// let chain = robot.chain(robot.default_frame())?;
/// let setup = TrialSetup {
///     skill: &skill,
///     strategy: Strategy::Optimal,
///     chain: &chain,
///     home: &PLANAR_HOME,
///     object: &skill.object,
/// };
/// let run = run_trial(&setup, &TrialSettings::default(), &[], &mut Rng::new(trial_seed(0, 0)))?;
/// assert!(run.verdict.success, "{}", run.verdict.reason);
/// # Ok::<(), geomimic::Error>(())
/// ```
pub fn run_trial(
    setup: &TrialSetup<'_>,
    settings: &TrialSettings,
    perturbations: &[Perturbation],
    rng: &mut Rng,
) -> Result<TrialRun> {
    let placed = trial_start(setup, settings, rng)?;
    run_trial_from(setup, settings, perturbations, placed)
}

/// [`run_trial`] from a start already drawn ([`trial_start`]): the start does not depend on the
/// strategy or the perturbations, so a sweep draws each trial's once for all its strategies.
pub fn run_trial_from(
    setup: &TrialSetup<'_>,
    settings: &TrialSettings,
    perturbations: &[Perturbation],
    placed: TrialStart,
) -> Result<TrialRun> {
    settings.validate()?;
    let wo = placed.world_t_object;
    let skill = setup.skill;
    let ow = wo.inverse();
    let track = Track::from_skill(skill, setup.strategy)?;
    let lqr = ManifoldLqr::new(track.clone(), skill.duration, settings.tracking)?
        .under_impedance(&settings.impedance);
    let posture = match settings.impedance.null_space {
        NullSpace::Home => None,
        NullSpace::Plan => {
            let knots = knots_every(skill.duration, settings.impedance.plan_period);
            Some(plan(setup, settings, &placed, knots)?.1)
        }
    };
    let dt = settings.tracking.dt;
    let inner = (dt / settings.impedance.dt).round() as usize;
    let periods = (settings.timeout * skill.duration / dt).ceil() as usize;
    let mut arm = Arm::at_rest(&placed.q);
    let mut phase: Option<f64> = None;
    let mut samples = Vec::with_capacity(periods + 1);
    let mut settled = false;
    for k in 0..=periods {
        let t = k as f64 * dt;
        let ee_world = frame_pose(setup.chain, &arm.q);
        let ee_object = ow.compose(&ee_world);
        // The trial starts where the demonstrations start: the first estimate is regularised
        // about phase 0 (module docs).
        let predicted = Some(phase.map_or(0.0, |s| (s + dt / skill.duration).min(1.0)));
        let est = estimate_phase(&track, &ee_object, predicted, &settings.phase)?;
        let s = est.phase;
        phase = Some(s);
        let command = lqr.command(&ee_object, s)?;
        let wrench = perturbations
            .iter()
            .filter(|p| t >= p.start && t < p.start + p.duration)
            .fold([0.0; 6], |mut w, p| {
                for (a, b) in w.iter_mut().zip(p.wrench) {
                    *a += b;
                }
                w
            });
        samples.push(TrialSample {
            t,
            q: arm.q.clone(),
            ee_world,
            ee_object,
            command: command.pose,
            phase: s,
            system: track.at(s).system,
            cost: command.cost,
            wrench,
        });
        let speed = arm.twist.fixed_rows::<3>(0).norm();
        let spin = arm.twist.fixed_rows::<3>(3).norm();
        if s >= 1.0 - 1e-9
            && k > 0
            && speed < settings.settle_linear_speed
            && spin < settings.settle_angular_speed
        {
            settled = true;
            break;
        }
        if k == periods {
            break;
        }
        // The precise twists in world axes: A P A^T, A = diag(R_wo, R_wo).
        let precise = if settings.impedance.limit_gain > 0.0 {
            let p = lqr.precise_directions(&ee_object, s, settings.impedance.free_threshold)?;
            let r = wo.orientation.to_rotation_matrix().into_inner();
            let mut a = nalgebra::Matrix6::<f64>::zeros();
            a.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            a.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
            Some(a * p * a.transpose())
        } else {
            None
        };
        // The wrench in world axes.
        let f = wo.orientation * Vector3::new(wrench[0], wrench[1], wrench[2]);
        let tau = wo.orientation * Vector3::new(wrench[3], wrench[4], wrench[5]);
        let wrench_world = Vector6::new(f.x, f.y, f.z, tau.x, tau.y, tau.z);
        follow_command(
            setup.chain,
            &mut arm,
            &Period {
                command: wo.compose(&command.pose),
                stiffness: settings.impedance.stiffness,
                wrench: wrench_world,
                null_target: Some(posture.as_ref().map_or(setup.home, |p| p.at(s))),
                precise,
                steps: inner,
            },
            &settings.impedance,
        );
    }
    finish(setup, placed, samples, settled, None)
}

/// The start draw and the placement of a trial from its random stream `rng` (after checking
/// the settings and the home configuration): the same for every strategy of the skill.
pub fn trial_start(
    setup: &TrialSetup<'_>,
    settings: &TrialSettings,
    rng: &mut Rng,
) -> Result<TrialStart> {
    settings.validate()?;
    setup.chain.check(setup.home)?;
    let shape = Shape::from_spec(setup.object)?;
    let sampler = StartSampler::new(setup.skill, shape)?;
    place_trial(
        settings.placement,
        &sampler,
        &setup.skill.end_poses,
        setup.chain,
        setup.home,
        rng,
    )
}

/// Judges the logged samples and assembles the trial.
fn finish(
    setup: &TrialSetup<'_>,
    placed: TrialStart,
    samples: Vec<TrialSample>,
    settled: bool,
    limit_violation: Option<(String, f64, f64, f64)>,
) -> Result<TrialRun> {
    let poses: Vec<Pose3> = samples.iter().map(|s| s.ee_object).collect();
    let final_command = samples.last().map_or(placed.start.pose, |s| s.command);
    let verdict = judge(
        setup.object,
        setup.skill.dimension,
        &setup.skill.end_poses,
        &TrialPath {
            poses: &poses,
            final_command,
            limit_violation,
        },
    )?;
    Ok(TrialRun {
        start: placed.start,
        world_t_object: placed.world_t_object,
        placement_redraws: placed.placement_redraws,
        samples,
        settled,
        verdict,
    })
}

/// Runs one trial of the open-loop kinematic plan (paper Fig. 7a, App. A.6-A.7): the same start
/// draw and placement as [`run_trial`], then the iLQR plan from home over `T` with one knot per
/// command period (`tracking.dt`), `R = tracking.r I`, executed exactly (the robot is
/// kinematic) and judged on the same four criteria. The phase of a sample is its knot's, the
/// command the planned pose and the cost the knot's tracking cost.
pub fn run_ilqr_trial(
    setup: &TrialSetup<'_>,
    settings: &TrialSettings,
    rng: &mut Rng,
) -> Result<TrialRun> {
    let placed = trial_start(setup, settings, rng)?;
    run_ilqr_trial_from(setup, settings, placed)
}

/// [`run_ilqr_trial`] from a start already drawn ([`trial_start`]).
pub fn run_ilqr_trial_from(
    setup: &TrialSetup<'_>,
    settings: &TrialSettings,
    placed: TrialStart,
) -> Result<TrialRun> {
    settings.validate()?;
    let ow = placed.world_t_object.inverse();
    let knots = knots_every(setup.skill.duration, settings.tracking.dt);
    let (track, plan) = plan(setup, settings, &placed, knots)?;
    let plan_dt = setup.skill.duration / (knots - 1) as f64;
    let mut samples = Vec::with_capacity(knots);
    for (k, (q, knot)) in plan.q.iter().zip(&track.knots).enumerate() {
        let ee_world = frame_pose(setup.chain, q);
        let ee_object = ow.compose(&ee_world);
        samples.push(TrialSample {
            t: k as f64 * plan_dt,
            cost: track.tracking_cost(knot, &ee_object),
            // The plan is the command, executed exactly (a knot's reference pose is not one:
            // along a do-not-matter direction it holds the demonstrations' mean).
            command: ee_object,
            q: q.clone(),
            ee_world,
            ee_object,
            phase: knot.phase,
            system: knot.system,
            wrench: [0.0; 6],
        });
    }
    // The plan keeps to the limits by a barrier, not a constraint: check it.
    let limit_violation = samples.iter().find_map(|s| match setup.chain.check(&s.q) {
        Err(Error::Robot(RobotError::JointOutOfLimit { joint, q, lo, hi })) => {
            Some((joint, q, lo, hi))
        }
        _ => None,
    });
    finish(setup, placed, samples, true, limit_violation)
}

/// The number of knots of a plan over `duration` with one every `period` seconds (at least
/// two).
fn knots_every(duration: f64, period: f64) -> usize {
    ((duration / period).round() as usize).max(1) + 1
}

/// A kinematic plan's configurations over phase: knot `k` at phase `k / (N - 1)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Posture {
    /// `q` at each knot.
    pub q: Vec<Vec<f64>>,
}

impl Posture {
    /// The configuration of the knot nearest to phase `s` (clamped to [0, 1]): the posture is
    /// an attractor, not a reference, and the DLS pulls towards it at `k_null` per second.
    pub fn at(&self, s: f64) -> &[f64] {
        let n = self.q.len() - 1;
        &self.q[((s.clamp(0.0, 1.0) * n as f64).round() as usize).min(n)]
    }
}

/// The iLQR plan (App. A.6-A.7) of the trial's strategy from its first configuration with
/// `knots` knots evenly over `T` and `R = tracking.r I`: its track and its configurations.
fn plan(
    setup: &TrialSetup<'_>,
    settings: &TrialSettings,
    placed: &TrialStart,
    knots: usize,
) -> Result<(Track, Posture)> {
    let skill = setup.skill;
    let phases: Vec<f64> = (0..knots).map(|k| k as f64 / (knots - 1) as f64).collect();
    let track = Track::from_skill_at(skill, setup.strategy, &phases)?;
    let problem = IlqrProblem {
        chain: setup.chain,
        track: &track,
        world_t_object: placed.world_t_object,
        dt: skill.duration / (knots - 1) as f64,
        r: vec![settings.tracking.r; setup.chain.dof()],
        q0: placed.q.clone(),
    };
    let result = solve_ilqr(&problem, &settings.ilqr)?;
    let q = result
        .q
        .iter()
        .map(|q| q.iter().copied().collect())
        .collect();
    Ok((track, Posture { q }))
}

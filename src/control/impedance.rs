//! Cartesian impedance on a kinematic robot (paper Sec. 5.4), and damped least squares to the
//! joints.
//!
//! **The end-effector as a mass-spring-damper.** With the pose error
//! `e = [p_c - p; rotvec(R_c R^T)]` (position, then the rotation vector of the commanded
//! orientation relative to the current one, world axes), the twist `v = [v_lin; omega]` and an
//! external wrench `f_ext`,
//!
//! `Lambda a = Kp e - Kv v + f_ext`,
//!
//! integrated by semi-implicit Euler at `dt` (1 kHz by default): `v <- v + dt a`, then the pose
//! moves by `dt v` (the orientation by `Exp(dt omega) R`). Defaults as the paper prints them:
//! `Kp = diag(1200, 1200, 1200, 100, 100, 100)` and `Kv = sqrt(2 Kp) / 2` (element-wise; a
//! damping ratio of about 0.35 with a unit inertia); libfranka's examples use
//! `Kv = 2 sqrt(Kp)` (critical damping with a unit inertia), available as
//! [`Damping::Libfranka`]. The inertia `Lambda` is a parameter, identity by default (kg for the
//! translation, kg m^2 for the rotation).
//!
//! At rest under a constant wrench the displacement is `Kp^-1 f_ext`; a push along a direction
//! whose commanded pose follows the robot (a do-not-matter direction of the manifold LQR above)
//! is therefore kept, one along a precise direction is rejected.
//!
//! **Damped least squares.** The joints follow the twist by
//!
//! `qdot = J^T (J J^T + mu^2 I)^-1 v + (I - J^T (J J^T + eps I)^-1 J) k_null (q_home - q)`,
//!
//! `J` the 6 x n geometric Jacobian, then `q <- q + dt qdot` clamped to the joint limits. The
//! damping `mu` keeps `qdot` finite at a singularity (never a NaN); the null-space term pulls a
//! redundant arm towards its home configuration through a projector built with a tiny `eps`
//! ([`NULL_SPACE_EPS`]): its eigenvalues `eps / (sigma^2 + eps)` lie in (0, 1] whatever the
//! singular values `sigma`, so it stays bounded at a singularity, and away from one it is the
//! exact null-space projector (the damped one would leak the null-space motion into the task).
//!
//! **Free directions** (`limit_gain`, on by default). Where the task does not care (round a can,
//! round a bowl, the angle about a planar object), the arm may move without leaving the task,
//! and the closed loop can use that to stay clear of the joint limits. With `P` the projector
//! onto the twists the task is precise about (the track's precision pulled back to the twist at
//! the measured pose, `H = sum_n D_n^T P_n D_n`,
//! [`crate::control::ManifoldLqr::precise_directions`]),
//!
//! `qdot += (I - (P J)^T (P J (P J)^T + eps I)^-1 P J) k_lim g(q)`,
//! `g_i = max(0, lo_i + f (h_i - lo_i) - q_i) - max(0, q_i - hi_i + f (hi_i - h_i))`,
//!
//! a push out of the band that starts the fraction `f` ([`ImpedanceSettings::limit_band`]) of
//! the way from the null-space attractor `h` (home) to each limit, projected so that it moves
//! only along the free directions and the arm's null space: the Liegeois gradient of
//! joint-limit avoidance, given the task's own null space rather than only the arm's.
//!
//! Without it the closed loop is local. On `planar-grasp` trial 1 it turned the gripper by
//! 256 degrees at a fixed angle round the object until joints 2 and 3 met their limits; the
//! plan moved 186 degrees round the object instead. The slide is on by default (`k_lim = 30`,
//! `f = 0.5`). Optimal, closed loop, 50 trials on each of seeds 0-9, with it (and with
//! `limit_gain = 0`):
//! - chips can 45-50, 483 of 500 (39-47, 427);
//! - planar grasp 43-48, 455 (38-44, 417);
//! - baseball 38-46, 419 (39-46, 414);
//! - box opening 49-50, 497 (500); the other five within 2 of their sums without it.
//!
//! Every remaining failure meets a joint limit: with the limits lifted (a build whose URDF
//! limits are +-9 rad) the closed loop reaches 49-50 of 50 on every object (seeds 0-2).
//! `k_lim` of 10 or 100 gives the same counts within 2.
//!
//! A joint held at a limit (the clamping loop of [`dls_step`]) leaves the slide to the joints
//! still moving: the slide is projected with the Jacobian whose held columns are zero, so the
//! others take it without moving the precise directions. Projected with the full Jacobian,
//! the others' share fought the task, and on the chips can the arm stalled at joint 2's limit
//! until the trial's end (21 of 50 at `f = 0.8`; 49 with the held columns out).
//!
//! It spends the freedom a push uses: where the pushed arm stands in a band, the slide takes
//! it back round the can. Fig. 14's push round the can (`Placement::Home`, seeds 100-104) is
//! kept in 4 of 5 with it (seed 102's pushed grasp enters the can by 11.5 mm) and 5 of 5
//! without; at `f = 0.7` or `0.8` it is kept in none of the 5.
//!
//! **Joint speed limits.** A real arm refuses joint velocities beyond its limits (libfranka
//! aborts the motion with a velocity violation), so the replay keeps to them: where the step's
//! `qdot` exceeds a joint's limit `v_j` (the URDF's `velocity`; the Panda's 2.175 rad/s on
//! joints 1-4 and 2.61 rad/s on 5-7), the whole step is scaled by
//! `s = min(1, min_j v_j / |qdot_j|)` ([`Chain::speed_scale`]): `q <- q + s dt qdot`. The
//! direction is kept, so the end effector stays on its path and slows down, and the simulated
//! twist is scaled with it (`v <- s v`), so that the damping acts on the speed the arm really
//! has. Without the limit the recorded Table-4 trials of the baseball exceeded them by a
//! factor of 1.1-5.4, and in more than half of the steps of some trials.

use crate::error::{Result, SettingsError};
use crate::settings::{non_negative, positive};
use nalgebra::{DVector, Matrix6, Matrix6xX, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::coords::Pose3;
use crate::robot::Chain;

/// The damping gains' rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Damping {
    /// `Kv = sqrt(2 Kp) / 2`, as the paper prints (Sec. 5.4). The default.
    #[default]
    Paper,
    /// `Kv = 2 sqrt(Kp)`, as libfranka's Cartesian impedance example.
    Libfranka,
}

/// The null-space attractor of the damped least squares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum NullSpace {
    /// The home configuration (DESIGN). The default.
    #[default]
    Home,
    /// The configuration of the kinematic iLQR plan from the trial's start at the current
    /// phase (App. A.6-A.7; [`ImpedanceSettings::plan_period`] between its knots), so that a
    /// redundant arm keeps the plan's posture.
    Plan,
}

/// Settings of the impedance model and of the damped least squares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImpedanceSettings {
    /// Stiffness diagonal `Kp` (N/m for the translation, N m/rad for the rotation). Default
    /// `(1200, 1200, 1200, 100, 100, 100)`.
    pub stiffness: [f64; 6],
    /// How `Kv` follows from `Kp`. Default [`Damping::Paper`].
    pub damping: Damping,
    /// Inertia diagonal `Lambda`. Default all ones.
    pub inertia: [f64; 6],
    /// Integration step (s). Default 0.001 (1 kHz).
    pub dt: f64,
    /// DLS damping `mu`. Default 0.05.
    pub dls_damping: f64,
    /// Null-space gain `k_null` (1/s) towards the attractor. Default 1.
    pub null_space_gain: f64,
    /// The null-space attractor. Default [`NullSpace::Home`].
    pub null_space: NullSpace,
    /// The time between the knots of the posture plan of [`NullSpace::Plan`], s. Default 0.1
    /// (a tenth of the knots of one per command period: the posture changes slowly).
    pub plan_period: f64,
    /// Whether the joints keep to their speed limits (the URDF's `velocity`; module docs,
    /// "Joint speed limits"). Default true; false lets the joints move as fast as the damped
    /// least squares asks (the replays before the limits, for comparison).
    pub joint_speed_limits: bool,
    /// Gain `k_lim` (1/s) of the joints' slide away from their limits along the track's
    /// do-not-matter directions (module docs, "Free directions"). Default 30; 0 turns the
    /// slide off (a push along a do-not-matter direction is then always kept, Fig. 14).
    pub limit_gain: f64,
    /// Where the slide starts: at this fraction of the way from the null-space attractor
    /// (home) to each limit. Default 0.5.
    pub limit_band: f64,
    /// The precise directions' threshold: eigenvalues of the precision pulled back to the
    /// twist above this fraction of the largest ([`crate::control::ManifoldLqr::precise_directions`]).
    /// Default 1e-6.
    pub free_threshold: f64,
}

impl Default for ImpedanceSettings {
    fn default() -> Self {
        Self {
            stiffness: [1200.0, 1200.0, 1200.0, 100.0, 100.0, 100.0],
            damping: Damping::Paper,
            inertia: [1.0; 6],
            dt: 0.001,
            dls_damping: 0.05,
            null_space_gain: 1.0,
            null_space: NullSpace::Home,
            plan_period: 0.1,
            joint_speed_limits: true,
            limit_gain: 30.0,
            limit_band: 0.5,
            free_threshold: 1e-6,
        }
    }
}

impl ImpedanceSettings {
    /// `Kv`, element-wise from `Kp` by the damping rule.
    pub fn damping_gains(&self) -> [f64; 6] {
        self.stiffness.map(|k| match self.damping {
            Damping::Paper => (2.0 * k).sqrt() / 2.0,
            Damping::Libfranka => 2.0 * k.sqrt(),
        })
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| {
            Err(SettingsError::Invalid { field, reason }.into())
        };
        if self.stiffness.iter().any(|k| !(k.is_finite() && *k >= 0.0)) {
            return bad(
                "impedance.stiffness",
                format!("must be finite and non-negative, got {:?}", self.stiffness),
            );
        }
        if self.inertia.iter().any(|m| !(m.is_finite() && *m > 0.0)) {
            return bad(
                "impedance.inertia",
                format!("must be positive, got {:?}", self.inertia),
            );
        }
        positive("impedance.dt", self.dt)?;
        positive("impedance.dls_damping", self.dls_damping)?;
        positive("impedance.plan_period", self.plan_period)?;
        non_negative("impedance.limit_gain", self.limit_gain)?;
        if !(self.limit_band > 0.0 && self.limit_band < 1.0) {
            return bad(
                "impedance.limit_band",
                format!("must be in (0, 1), got {}", self.limit_band),
            );
        }
        if !(self.free_threshold > 0.0 && self.free_threshold < 1.0) {
            return bad(
                "impedance.free_threshold",
                format!("must be in (0, 1), got {}", self.free_threshold),
            );
        }
        non_negative("impedance.null_space_gain", self.null_space_gain)
    }
}

/// The simulated end-effector: pose and twist (world axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndEffector {
    /// Pose in the robot's root frame.
    pub pose: Pose3,
    /// `[v_lin; omega]`.
    pub twist: Vector6<f64>,
}

/// `[p_c - p; rotvec(R_c R^T)]`: the error from `pose` to `command`, world axes.
pub fn pose_error(command: &Pose3, pose: &Pose3) -> Vector6<f64> {
    let dp = command.position - pose.position;
    let dr = (command.orientation * pose.orientation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// `Kp e - Kv v`: the wrench the impedance commands towards `command` (world axes) with the
/// stiffness `kp`, and the damping `Kv` of the settings' own stiffness whatever `kp` is (so a
/// stiffness faded to zero leaves damping only).
pub fn commanded_wrench(
    command: &Pose3,
    ee: &EndEffector,
    kp: &[f64; 6],
    settings: &ImpedanceSettings,
) -> [f64; 6] {
    let e = pose_error(command, &ee.pose);
    let kv = settings.damping_gains();
    std::array::from_fn(|i| kp[i] * e[i] - kv[i] * ee.twist[i])
}

/// One step of the mass-spring-damper towards `command` under `wrench` (module docs):
/// semi-implicit Euler.
pub fn impedance_step(
    ee: &EndEffector,
    command: &Pose3,
    wrench: &Vector6<f64>,
    settings: &ImpedanceSettings,
) -> EndEffector {
    impedance_step_with(ee, command, &settings.stiffness, wrench, settings)
}

/// [`impedance_step`] with the stiffness `kp` in place of the settings' (`Kv` stays theirs).
pub fn impedance_step_with(
    ee: &EndEffector,
    command: &Pose3,
    kp: &[f64; 6],
    wrench: &Vector6<f64>,
    settings: &ImpedanceSettings,
) -> EndEffector {
    let w = commanded_wrench(command, ee, kp, settings);
    let total: [f64; 6] = std::array::from_fn(|i| w[i] + wrench[i]);
    integrate(ee, &total, settings)
}

/// A kinematic arm under the impedance: its joint values and the simulated end effector's
/// twist (world axes).
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    /// Joint values.
    pub q: Vec<f64>,
    /// `[v_lin; omega]`, world axes.
    pub twist: Vector6<f64>,
}

impl Arm {
    /// The arm at rest at `q`.
    pub fn at_rest(q: &[f64]) -> Self {
        Self {
            q: q.to_vec(),
            twist: Vector6::zeros(),
        }
    }
}

/// What the arm follows during one command period of the closed loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Period<'a> {
    /// The commanded pose (the chain's root frame).
    pub command: Pose3,
    /// The stiffness `Kp` (`Kv` stays the settings').
    pub stiffness: [f64; 6],
    /// The external wrench, world axes.
    pub wrench: Vector6<f64>,
    /// The null-space attractor of the damped least squares.
    pub null_target: Option<&'a [f64]>,
    /// The projector onto the twists the task is precise about (world axes): the joints slide
    /// away from their limits in its complement ([`ImpedanceSettings::limit_gain`]). `None`:
    /// every direction is precise (no slide).
    pub precise: Option<Matrix6<f64>>,
    /// Impedance steps of `settings.dt` in the period.
    pub steps: usize,
}

/// One command period of the closed loop, shared by the replays and the guided trials:
/// `period.steps` impedance steps of `settings.dt` towards the command with its stiffness under
/// its external wrench, the joints following each step's twist by damped least squares within
/// their limits ([`dls_step`]) with the period's null-space attractor, and within their speed
/// limits ([`ImpedanceSettings::joint_speed_limits`], module docs).
pub fn follow_command(
    chain: &Chain,
    arm: &mut Arm,
    period: &Period<'_>,
    settings: &ImpedanceSettings,
) {
    for _ in 0..period.steps {
        // One forward kinematics per step: the pose for the impedance, the Jacobian for the DLS.
        let state = chain.forward_unchecked(&arm.q, true);
        let ee = EndEffector {
            pose: Pose3 {
                position: state.position,
                orientation: state.orientation(),
            },
            twist: arm.twist,
        };
        let jacobian = state
            .jacobian
            .unwrap_or_else(|| Matrix6xX::zeros(arm.q.len()));
        let next = impedance_step_with(
            &ee,
            &period.command,
            &period.stiffness,
            &period.wrench,
            settings,
        );
        let q = dls_step_from(
            chain,
            &arm.q,
            jacobian,
            &next.twist,
            period.null_target,
            period.precise.as_ref(),
            settings,
        );
        let scale = if settings.joint_speed_limits {
            chain.speed_scale(q.iter().zip(&arm.q).map(|(a, b)| (a - b) / settings.dt))
        } else {
            1.0
        };
        if scale < 1.0 {
            for (qi, target) in arm.q.iter_mut().zip(&q) {
                *qi += scale * (target - *qi);
            }
        } else {
            arm.q = q;
        }
        arm.twist = next.twist * scale;
    }
}

/// Semi-implicit Euler under the total wrench `w` (world axes): `v <- v + dt Lambda^-1 w`,
/// then the pose moves by `dt v` (the orientation by `Exp(dt omega) R`).
pub fn integrate(ee: &EndEffector, w: &[f64; 6], settings: &ImpedanceSettings) -> EndEffector {
    let mut twist = ee.twist;
    for i in 0..6 {
        twist[i] += settings.dt * (w[i] / settings.inertia[i]);
    }
    let lin = Vector3::new(twist[0], twist[1], twist[2]);
    let ang = Vector3::new(twist[3], twist[4], twist[5]);
    EndEffector {
        pose: Pose3 {
            position: ee.pose.position + lin * settings.dt,
            orientation: UnitQuaternion::from_scaled_axis(ang * settings.dt) * ee.pose.orientation,
        },
        twist,
    }
}

/// `eps` of the null-space projector (module docs).
pub const NULL_SPACE_EPS: f64 = 1e-10;

/// The joint velocities of damped least squares for the twist `v` (module docs). `q_home`
/// (one value per joint) is the null-space attractor; `None` for no null-space motion.
pub fn dls_velocities(
    jacobian: &Matrix6xX<f64>,
    twist: &Vector6<f64>,
    q: &[f64],
    q_home: Option<&[f64]>,
    settings: &ImpedanceSettings,
) -> DVector<f64> {
    let n = jacobian.ncols();
    let mu2 = settings.dls_damping * settings.dls_damping;
    let jjt = gram(jacobian);
    // J J^T + mu^2 I is symmetric positive definite for mu > 0.
    let Some(chol) = (jjt + Matrix6::identity() * mu2).cholesky() else {
        return DVector::zeros(n);
    };
    let mut qdot = jacobian.tr_mul(&chol.solve(twist));
    if let Some(home) = q_home {
        let z = DVector::from_fn(n, |i, _| settings.null_space_gain * (home[i] - q[i]));
        if let Some(free) = null_space_projection(jacobian, &jjt, &z) {
            qdot += free;
        }
    }
    qdot
}

/// `A A^T` as a sum of the columns' outer products: a fixed-size 6 x 6 without allocation.
fn gram(a: &Matrix6xX<f64>) -> Matrix6<f64> {
    let mut aat = Matrix6::zeros();
    for c in a.column_iter() {
        aat.ger(1.0, &c, &c, 1.0);
    }
    aat
}

/// `(I - A^T (A A^T + eps I)^-1 A) z`: `z` projected onto the null space of the rows `A`, with
/// `aat` = `A A^T` ([`gram`]; module docs; `eps` = [`NULL_SPACE_EPS`]). `None` where
/// `A A^T + eps I` cannot be factored.
fn null_space_projection(
    a: &Matrix6xX<f64>,
    aat: &Matrix6<f64>,
    z: &DVector<f64>,
) -> Option<DVector<f64>> {
    let near = (aat + Matrix6::identity() * NULL_SPACE_EPS).cholesky()?;
    let az: Vector6<f64> = a * z;
    Some(z - a.tr_mul(&near.solve(&az)))
}

/// The joints' push out of their bands, `k_lim g(q)` with
/// `g_i = max(0, lo_i + f (h_i - lo_i) - q_i) - max(0, q_i - hi_i + f (hi_i - h_i))` (`h` the
/// null-space attractor, `f` [`ImpedanceSettings::limit_band`]); `None` where every joint is
/// outside its bands (no slide).
fn limit_push(
    chain: &Chain,
    q: &[f64],
    home: &[f64],
    settings: &ImpedanceSettings,
) -> Option<DVector<f64>> {
    let f = settings.limit_band;
    let g = DVector::from_fn(q.len(), |i, _| {
        let (lo, hi) = chain.joints[i].bounds();
        let h = home[i].clamp(lo, hi);
        let below = if lo.is_finite() {
            (lo + f * (h - lo) - q[i]).max(0.0)
        } else {
            0.0
        };
        let above = if hi.is_finite() {
            (q[i] - hi + f * (hi - h)).max(0.0)
        } else {
            0.0
        };
        settings.limit_gain * (below - above)
    });
    g.iter().any(|v| *v != 0.0).then_some(g)
}

/// The joints' slide away from their limits along the free directions (module docs, "Free
/// directions"): `N_P k_lim g(q)` ([`limit_push`]), `N_P` the null space of the precise rows
/// `P J`; `None` where no joint stands in a band.
fn limit_slide(
    chain: &Chain,
    q: &[f64],
    home: &[f64],
    precise: &Matrix6<f64>,
    jac: &Matrix6xX<f64>,
    settings: &ImpedanceSettings,
) -> Option<DVector<f64>> {
    let g = limit_push(chain, q, home, settings)?;
    // `P J` column by column: fixed 6 x 6 products (a general product packs for a GEMM).
    let mut rows = Matrix6xX::zeros(jac.ncols());
    for (mut r, c) in rows.column_iter_mut().zip(jac.column_iter()) {
        r.copy_from(&(precise * c));
    }
    Some(null_space_projection(&rows, &gram(&rows), &g).unwrap_or_else(|| DVector::zeros(q.len())))
}

/// One DLS step of the chain: `q <- q + dt qdot` for the twist `v` within the joint limits;
/// returns the new joint values.
///
/// A joint that would pass a limit stops at it and the others take over its share of the
/// twist (the clamping loop of Baerlocher and Boulic): its velocity becomes
/// `qdot_i = (limit_i - q_i) / dt`, its contribution `J_i qdot_i` is taken from the twist, its
/// column is removed from `J`, and the step is solved again, until no free joint passes a
/// limit (at most once per joint). Without the loop, a clamped joint simply drops its share:
/// on the Panda at the wrist's limit the end effector then moves away from its command.
pub fn dls_step(
    chain: &Chain,
    q: &[f64],
    twist: &Vector6<f64>,
    q_home: Option<&[f64]>,
    settings: &ImpedanceSettings,
) -> Vec<f64> {
    dls_step_within(chain, q, twist, q_home, None, settings)
}

/// [`dls_step`] with the joints' slide away from their limits along the twists outside the
/// range of the projector `precise` (world axes; module docs, "Free directions"), where
/// [`ImpedanceSettings::limit_gain`] is positive.
pub fn dls_step_within(
    chain: &Chain,
    q: &[f64],
    twist: &Vector6<f64>,
    q_home: Option<&[f64]>,
    precise: Option<&Matrix6<f64>>,
    settings: &ImpedanceSettings,
) -> Vec<f64> {
    let state = chain.forward_unchecked(q, true);
    let jacobian = state.jacobian.unwrap_or_else(|| Matrix6xX::zeros(q.len()));
    dls_step_from(chain, q, jacobian, twist, q_home, precise, settings)
}

/// [`dls_step_within`] with the frame's Jacobian at `q` already computed.
fn dls_step_from(
    chain: &Chain,
    q: &[f64],
    mut jac: Matrix6xX<f64>,
    twist: &Vector6<f64>,
    q_home: Option<&[f64]>,
    precise: Option<&Matrix6<f64>>,
    settings: &ImpedanceSettings,
) -> Vec<f64> {
    let n = q.len();
    let mut v = *twist;
    let slide_home = match (precise, q_home) {
        (Some(p), Some(home)) if settings.limit_gain > 0.0 => Some((p, home)),
        _ => None,
    };
    let dt = settings.dt;
    // The velocity of each joint held at a limit.
    let mut held: Vec<Option<f64>> = vec![None; n];
    for _ in 0..=n {
        let mut qdot = dls_velocities(&jac, &v, q, q_home, settings);
        // The slide in the null space of the free joints' precise rows (a held joint's column
        // is zero): the joints still moving take it without moving the precise directions.
        if let Some(slide) =
            slide_home.and_then(|(p, home)| limit_slide(chain, q, home, p, &jac, settings))
        {
            qdot += slide;
        }
        for (i, h) in held.iter().enumerate() {
            if let Some(h) = h {
                qdot[i] = *h;
            }
        }
        let mut passed = false;
        for (i, j) in chain.joints.iter().enumerate() {
            if held[i].is_some() {
                continue;
            }
            let next = q[i] + dt * qdot[i];
            let (lower, upper) = j.bounds();
            let limit = if next > upper {
                upper
            } else if next < lower {
                lower
            } else {
                continue;
            };
            let h = (limit - q[i]) / dt;
            held[i] = Some(h);
            v -= jac.column(i) * h;
            jac.column_mut(i).fill(0.0);
            passed = true;
        }
        if !passed {
            return q
                .iter()
                .zip(chain.joints.iter())
                .zip(qdot.iter())
                .map(|((&qi, j), &vi)| j.clamp(qi + dt * vi))
                .collect();
        }
    }
    // Every joint held: each stops at its limit.
    q.iter()
        .zip(chain.joints.iter())
        .zip(held.iter())
        .map(|((&qi, j), h)| j.clamp(qi + dt * h.unwrap_or(0.0)))
        .collect()
}

/// The pose of a chain's frame as a [`Pose3`].
pub fn frame_pose(chain: &Chain, q: &[f64]) -> Pose3 {
    let s = chain.forward_unchecked(q, false);
    Pose3 {
        position: s.position,
        orientation: s.orientation(),
    }
}

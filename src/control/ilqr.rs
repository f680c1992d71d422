//! Kinematic iLQR (paper App. A, A.6-A.7): joint trajectories that track a skill's references
//! in their coordinate systems.
//!
//! State `q_t` (joint angles), control `u_t = qdot_t`, dynamics `q_{t+1} = q_t + u_t dt`, cost
//!
//! `c = sum_t |r_t(q_t)|^2_{Q_t} + sum_t u_t^T R u_t + sum_t b(q_t) + sum_t b_u(u_t)`,
//!
//! with the residual `r_t(q) = Log_{mu_t}(phi_{n_t}(T_wo^-1 FK(q)))` of knot `t` in its system
//! `n_t` (tangent coordinates at the reference `mu_t`, the pose in the object frame), the
//! joint-limit barrier `b(q) = w sum_j (max(0, lo_j + m - q_j)^2 + max(0, q_j - hi_j + m)^2)`
//! (margin `m`, weight `w`) and the speed barrier `b_u(u) = w sum_j max(0, |u_j| - (v_j - m))^2`
//! over the joints' speed limits `v_j` (the URDF's `velocity`; the Panda's 2.175 rad/s on
//! joints 1-4 and 2.61 rad/s on 5-7). Without the speed barrier a plan is free to move as fast
//! as the tracking asks, since `R` is small: on the baseball (optimal, 50 trials, seed 0) every
//! plan moved some joint 24-129 times faster than its limit (joint 7 by 3.6 rad in 0.19 s), so
//! the plans could not be run on an arm, and 44 of them succeeded. With it the plans keep to
//! the limits (the largest excess 1.1 times a limit, where the weight stops growing) and 42
//! succeed; on the bowl, whose plans stalled in a slow descent, 49 against 40.
//!
//! **Gauss-Newton.** Around the current trajectory, `r_t(q + dq) ~ r_t + J_t dq` with the
//! residual Jacobian by the chain rule, `J_t = D_t Ad J_geo(q_t)`: the geometric Jacobian (world
//! twist per joint), rotated into the object frame, times `D_t = d r / d twist`, the derivative
//! of the coordinate map and of `Log` with respect to a twist of the pose (central differences
//! of that cheap map, step 1e-6). The quadratic model
//! `sum (r_t + J_t dq_t)^T Q_t (r_t + J_t dq_t) + (u_t + du_t)^T R (u_t + du_t)` plus the
//! barriers' Gauss-Newton models (each active term `w e^2` contributes `2 w` to the Hessian's
//! diagonal and `2 w e de/dx` to the gradient) is minimised over `du` subject to `dq_{t+1} = dq_t + dt du_t`,
//! `dq_0 = 0`:
//! - **recursive** (the backward Riccati pass with affine terms): `k_t`, `K_t` and the step
//!   `du_t = alpha k_t + K_t dq_t`;
//! - **batch** (A.7): `du = -(S^T H S + R)^-1 (S^T g + R u)` with `dq = S du`, `H` and `g` the
//!   stacked Hessians `J^T Q J` and gradients `J^T Q r` (faer's Cholesky). Both give the same
//!   step; the batch form is the recursive one's test.
//!
//! **Line search.** Armijo's rule on the nonlinear rollout
//! `u_t' = u_t + alpha k_t + K_t (q_t' - q_t)`: `alpha` halves from 1 until
//! `c(alpha) <= c(0) + 1e-4 alpha Delta`, `Delta` the model's predicted change; the cost never
//! increases. The result carries a status and the cost history.
//!
//! **Penalty continuation.** The barrier is an exterior penalty: a weight too small lets the
//! tracking pull joints past their limits, one too large from the start slows the descent. The
//! iteration starts with `w`; while the plan it ends with leaves a joint's limits (a position
//! outside its range or a velocity beyond its speed limit), `w` grows by
//! `barrier_growth` (up to `max_barrier_weight`) and the iteration resumes from that plan with
//! a fresh iteration budget (Nocedal and Wright, Numerical Optimization, Sec. 17.1). Within a
//! weight the cost never increases; where the weight grows, the history records the same plan's
//! cost under the new weight ([`IlqrResult::weight_raised_at`]). On the six bundled grasps (optimal,
//! 50 trials each, seed 0, `replay --controller ilqr`) the plans succeed in 35-47 of 50 with
//! `w = 1e4` held and 100 iterations, in 40-48 with these defaults before the speed barrier,
//! and in 42-49 with it (README, Table 4).

use crate::error::{Error, Result, SettingsError};
use crate::settings::{non_negative, positive};
use nalgebra::{DMatrix, DMatrixView, DVector, DVectorView, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::control::dense::{
    back_substitute_in_place, cholesky_in_place, forward_substitute_in_place, gram_into, mul_into,
};
use crate::control::phase::{Track, quadratic_form};
use crate::coords::Pose3;
use crate::robot::{Chain, FrameState};

/// Which backward pass computes the Gauss-Newton step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackwardPass {
    /// The Riccati recursion (the default; linear in the horizon).
    #[default]
    Recursive,
    /// The batch normal equations (A.7; cubic in the horizon).
    Batch,
}

/// Settings of the iLQR.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IlqrSettings {
    /// Gauss-Newton iterations at most, for each barrier weight. Default 200.
    pub max_iterations: usize,
    /// Converged when the relative decrease of the cost falls below this. Default 1e-9.
    pub tolerance: f64,
    /// Armijo's constant. Default 1e-4.
    pub armijo: f64,
    /// Halvings of the step before the line search fails. Default 20.
    pub max_halvings: usize,
    /// Barrier weight `w` to start with. Default 3e4.
    pub barrier_weight: f64,
    /// The factor by which `w` grows while the plan leaves a joint's limits (module docs);
    /// 1 keeps `w`. Default 10.
    pub barrier_growth: f64,
    /// The largest `w` the growth reaches. Default 1e6.
    pub max_barrier_weight: f64,
    /// Barrier margin `m` inside each limit (rad or m; rad/s or m/s for the speed limits).
    /// Default 0.05.
    pub barrier_margin: f64,
    /// Whether the barrier also keeps the joint velocities `u_t` within the joints' speed limits
    /// (module docs). Default true; false plans without them (the plans before the limits).
    pub joint_speed_limits: bool,
    /// The backward pass. Default recursive.
    pub backward: BackwardPass,
}

impl IlqrSettings {
    /// Checks ranges: a positive tolerance, Armijo's constant in (0, 1), a positive barrier
    /// weight no larger than its maximum, a growth of at least 1, a non-negative margin.
    pub fn validate(&self) -> Result<()> {
        positive("ilqr.tolerance", self.tolerance)?;
        if !(self.armijo > 0.0 && self.armijo < 1.0) {
            return Err(SettingsError::Invalid {
                field: "ilqr.armijo",
                reason: format!("must be in (0, 1), got {}", self.armijo),
            }
            .into());
        }
        positive("ilqr.barrier_weight", self.barrier_weight)?;
        if !(self.barrier_growth.is_finite() && self.barrier_growth >= 1.0) {
            return Err(SettingsError::Invalid {
                field: "ilqr.barrier_growth",
                reason: format!("must be at least 1, got {}", self.barrier_growth),
            }
            .into());
        }
        if !(self.max_barrier_weight.is_finite() && self.max_barrier_weight >= self.barrier_weight)
        {
            return Err(SettingsError::Invalid {
                field: "ilqr.max_barrier_weight",
                reason: format!(
                    "must be at least the barrier weight {}, got {}",
                    self.barrier_weight, self.max_barrier_weight
                ),
            }
            .into());
        }
        non_negative("ilqr.barrier_margin", self.barrier_margin)
    }
}

impl Default for IlqrSettings {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            tolerance: 1e-9,
            armijo: 1e-4,
            max_halvings: 20,
            barrier_weight: 3e4,
            barrier_growth: 10.0,
            max_barrier_weight: 1e6,
            barrier_margin: 0.05,
            joint_speed_limits: true,
            backward: BackwardPass::Recursive,
        }
    }
}

/// How the iLQR ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum IlqrStatus {
    /// The relative decrease fell below the tolerance.
    Converged,
    /// The iteration limit came first.
    MaxIterations,
    /// No step length satisfied Armijo's rule (the last accepted trajectory is returned).
    LineSearchFailed,
    /// The backward pass met a Hessian of the control that is not positive definite (round-off
    /// in an ill-conditioned Riccati step); the last accepted trajectory is returned.
    BackwardPassFailed,
}

/// A kinematic tracking problem.
#[derive(Debug, Clone)]
pub struct IlqrProblem<'a> {
    /// The robot's chain to the tracked frame.
    pub chain: &'a Chain,
    /// The references, one knot per state.
    pub track: &'a Track,
    /// The object's pose in the robot's root frame.
    pub world_t_object: Pose3,
    /// Time step between knots (s).
    pub dt: f64,
    /// Diagonal of `R`, one value per joint.
    pub r: Vec<f64>,
    /// The start configuration `q_0`.
    pub q0: Vec<f64>,
}

/// The result of [`solve_ilqr`].
#[derive(Debug, Clone, PartialEq)]
pub struct IlqrResult {
    /// `q_0, ..., q_{N-1}`.
    pub q: Vec<DVector<f64>>,
    /// `u_0, ..., u_{N-2}`.
    pub u: Vec<DVector<f64>>,
    /// `sum |r_t|^2_{Q_t}`.
    pub tracking_cost: f64,
    /// `sum u^T R u`.
    pub effort_cost: f64,
    /// `sum b(q_t)`.
    pub barrier_cost: f64,
    /// The total.
    pub cost: f64,
    /// The cost after the initialisation and after every accepted iteration.
    pub history: Vec<f64>,
    /// Iterations run.
    pub iterations: usize,
    /// How it ended (the last weight's iteration).
    pub status: IlqrStatus,
    /// The barrier weight in force at the end.
    pub barrier_weight: f64,
    /// The indices into `history` at which the barrier weight grew (module docs): the cost there
    /// is the previous plan's under the new weight, and may be higher than the one before it.
    pub weight_raised_at: Vec<usize>,
}

/// The three parts of the cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost {
    /// Tracking.
    pub tracking: f64,
    /// Effort.
    pub effort: f64,
    /// Barrier.
    pub barrier: f64,
}

impl Cost {
    /// The total.
    pub fn total(&self) -> f64 {
        self.tracking + self.effort + self.barrier
    }
}

/// A Gauss-Newton step: feed-forward terms `k_t`, feedback gains `K_t`, and the model's
/// predicted change of the cost for the full step.
struct Step {
    /// Joints.
    n: usize,
    /// `k_t`, `n` values per step.
    k: Vec<f64>,
    /// `K_t`, `n x n` column-major per step.
    gains: Vec<f64>,
    predicted: f64,
}

impl Step {
    fn k(&self, t: usize) -> DVectorView<'_, f64> {
        DVectorView::from_slice(&self.k[t * self.n..(t + 1) * self.n], self.n)
    }

    fn gain(&self, t: usize) -> DMatrixView<'_, f64> {
        let nn = self.n * self.n;
        DMatrixView::from_slice(&self.gains[t * nn..(t + 1) * nn], self.n, self.n)
    }
}

/// The knots' quadratic models `(H_t, g_t)` in the state, stored flat (`H_t` column-major),
/// and the controls' diagonal models `(diag H^u_t, g^u_t)` of the effort and the speed barrier:
/// `H^u_t = 2 R + diag(b_u'')`, `g^u_t = 2 R u_t + b_u'`.
struct Models {
    n: usize,
    h: Vec<f64>,
    g: Vec<f64>,
    hu: Vec<f64>,
    gu: Vec<f64>,
}

impl Models {
    fn h_slice(&self, t: usize) -> &[f64] {
        let nn = self.n * self.n;
        &self.h[t * nn..(t + 1) * nn]
    }

    fn h(&self, t: usize) -> DMatrixView<'_, f64> {
        DMatrixView::from_slice(self.h_slice(t), self.n, self.n)
    }

    fn g(&self, t: usize) -> DVectorView<'_, f64> {
        DVectorView::from_slice(&self.g[t * self.n..(t + 1) * self.n], self.n)
    }

    fn hu(&self, t: usize) -> &[f64] {
        &self.hu[t * self.n..(t + 1) * self.n]
    }

    fn gu(&self, t: usize) -> &[f64] {
        &self.gu[t * self.n..(t + 1) * self.n]
    }
}

/// One knot's linearisation (and scratch): the residual `r`, its Jacobian `J` (`d x n`), the
/// barrier's gradient and Hessian diagonal.
pub(crate) struct Linearised {
    pub(crate) r: DVector<f64>,
    pub(crate) j: DMatrix<f64>,
    pub(crate) bg: DVector<f64>,
    pub(crate) bh: DVector<f64>,
    /// Scratch for `Q J`.
    pub(crate) qj: DMatrix<f64>,
    /// The geometric Jacobian of the forward kinematics.
    pub(crate) jg: nalgebra::Matrix6xX<f64>,
}

/// The Gauss-Newton model of `|r + J dq|^2_Q + b(q)` of a linearised knot:
/// `h = 2 J^T Q J + diag(bh)` and `g = 2 J^T Q r + bg` (`J` is `d x n`, `Q` is `d x d`
/// symmetric; `h` column-major `n x n`).
pub(crate) fn gauss_newton_into(
    l: &mut Linearised,
    q: &DMatrix<f64>,
    h: &mut [f64],
    g: &mut [f64],
) {
    let (d, n) = l.j.shape();
    mul_into(q, &l.j, &mut l.qj);
    let (j, qj) = (l.j.as_slice(), l.qj.as_slice());
    // Q r = sum of Q's columns weighted by r.
    let mut qr = [0.0; 6];
    for (q_col, &rk) in q.as_slice().chunks_exact(d).zip(l.r.iter()) {
        for (v, &x) in qr.iter_mut().zip(q_col) {
            *v += x * rk;
        }
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    for b in 0..n {
        let qj_b = &qj[b * d..(b + 1) * d];
        for a in 0..=b {
            let v = 2.0 * dot(&j[a * d..(a + 1) * d], qj_b);
            h[a + b * n] = v;
            h[b + a * n] = v;
        }
        h[b + b * n] += l.bh[b];
        g[b] = 2.0 * dot(&j[b * d..(b + 1) * d], &qr[..d]) + l.bg[b];
    }
}

impl<'a> IlqrProblem<'a> {
    /// Checks shapes and the start.
    pub fn validate(&self) -> Result<()> {
        let n = self.chain.dof();
        self.chain.check(&self.q0)?;
        if self.r.len() != n || self.r.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(SettingsError::Invalid {
                field: "r",
                reason: format!(
                    "needs {n} positive values (one per joint), got {:?}",
                    self.r
                ),
            }
            .into());
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(SettingsError::Invalid {
                field: "dt",
                reason: format!("must be positive, got {}", self.dt),
            }
            .into());
        }
        Ok(())
    }

    /// The tracked frame's pose in the object frame.
    pub fn object_pose(&self, q: &[f64]) -> Pose3 {
        let s = self.chain.forward_unchecked(q, false);
        let inv = self.world_t_object.orientation.inverse();
        Pose3 {
            position: inv * (s.position - self.world_t_object.position),
            orientation: inv * s.orientation(),
        }
    }

    /// The residual of knot `t` on the stack (its first `d` values), or the error naming the
    /// knot where its system cannot represent the pose.
    fn residual(&self, t: usize, pose: &Pose3) -> Result<[f64; 6]> {
        let knot = &self.track.knots[t];
        self.track
            .residual_fixed(knot, pose)
            .ok_or_else(|| self.unrepresentable(t))
    }

    /// The error for a planned pose that knot `t`'s system cannot represent.
    fn unrepresentable(&self, t: usize) -> Error {
        let knot = &self.track.knots[t];
        Error::Unrepresentable {
            system: knot.system.name(),
            reason: format!("the planned pose at knot {t} (phase {:.3})", knot.phase),
        }
    }

    fn barrier(
        &self,
        q: &[f64],
        settings: &IlqrSettings,
        mut derivatives: impl FnMut(usize, f64, f64),
    ) -> f64 {
        let mut b = 0.0;
        let (w, m) = (settings.barrier_weight, settings.barrier_margin);
        for (i, (joint, &qi)) in self.chain.joints.iter().zip(q).enumerate() {
            let (lower, upper) = joint.bounds();
            let lo = lower + m - qi;
            let hi = qi - (upper - m);
            let (mut g, mut h) = (0.0, 0.0);
            if lo > 0.0 {
                b += w * lo * lo;
                g -= 2.0 * w * lo;
                h += 2.0 * w;
            }
            if hi > 0.0 {
                b += w * hi * hi;
                g += 2.0 * w * hi;
                h += 2.0 * w;
            }
            derivatives(i, g, h);
        }
        b
    }

    /// The speed barrier of the controls `u` (module docs):
    /// `b_u(u) = w sum_j max(0, |u_j| - (v_j - m))^2` over the joints with a speed limit `v_j`,
    /// with `derivatives(j, b_u', b_u'')` per joint; 0 without [`IlqrSettings::joint_speed_limits`].
    fn speed_barrier(
        &self,
        u: &[f64],
        settings: &IlqrSettings,
        mut derivatives: impl FnMut(usize, f64, f64),
    ) -> f64 {
        let mut b = 0.0;
        let (w, m) = (settings.barrier_weight, settings.barrier_margin);
        for (i, (joint, &ui)) in self.chain.joints.iter().zip(u).enumerate() {
            let (mut g, mut h) = (0.0, 0.0);
            if let Some(v) = joint.speed_limit().filter(|_| settings.joint_speed_limits) {
                let excess = ui.abs() - (v - m).max(0.0);
                if excess > 0.0 {
                    b += w * excess * excess;
                    g = 2.0 * w * excess * ui.signum();
                    h = 2.0 * w;
                }
            }
            derivatives(i, g, h);
        }
        b
    }

    /// Whether a plan leaves the joints' limits: a position outside its range, or with
    /// [`IlqrSettings::joint_speed_limits`] a velocity beyond its speed limit.
    pub fn leaves_limits(
        &self,
        q: &[DVector<f64>],
        u: &[DVector<f64>],
        settings: &IlqrSettings,
    ) -> bool {
        let too_fast = |ut: &DVector<f64>| {
            settings.joint_speed_limits
                && self
                    .chain
                    .joints
                    .iter()
                    .zip(ut.iter())
                    .any(|(j, v)| j.speed_limit().is_some_and(|limit| v.abs() > limit))
        };
        q.iter().any(|qt| self.chain.check(qt.as_slice()).is_err()) || u.iter().any(too_fast)
    }

    /// The cost of a trajectory.
    pub fn cost(
        &self,
        q: &[DVector<f64>],
        u: &[DVector<f64>],
        settings: &IlqrSettings,
    ) -> Result<Cost> {
        let mut c = Cost {
            tracking: 0.0,
            effort: 0.0,
            barrier: 0.0,
        };
        for (t, qt) in q.iter().enumerate() {
            let e = self.residual(t, &self.object_pose(qt.as_slice()))?;
            c.tracking += quadratic_form(&self.track.knots[t].precision, &e);
            c.barrier += self.barrier(qt.as_slice(), settings, |_, _, _| {});
        }
        for ut in u {
            c.effort += ut.iter().zip(&self.r).map(|(v, r)| r * v * v).sum::<f64>();
            c.barrier += self.speed_barrier(ut.as_slice(), settings, |_, _, _| {});
        }
        Ok(c)
    }

    /// `r_t` and `J_t = D_t Ad J_geo` at `q` (module docs).
    fn linearise(
        &self,
        t: usize,
        q: &[f64],
        settings: &IlqrSettings,
        l: &mut Linearised,
    ) -> Result<()> {
        let n = q.len();
        let (position, rotation) = self.chain.forward_into(q, Some(&mut l.jg));
        let state = FrameState {
            position,
            rotation,
            jacobian: None,
        };
        let inv = self.world_t_object.orientation.inverse();
        let pose = Pose3 {
            position: inv * (state.position - self.world_t_object.position),
            orientation: inv * state.orientation(),
        };
        let knot = &self.track.knots[t];
        let d = knot.precision.nrows();
        // D_t: derivative of the residual with respect to an object-frame twist of the pose.
        let (r, d_t) = self
            .track
            .residual_jacobian(knot, &pose)
            .ok_or_else(|| self.unrepresentable(t))?;
        l.r.copy_from_slice(&r[..d]);
        // J_t = D_t Ad J_geo: each geometric Jacobian column rotated into the object frame.
        let jg = &l.jg;
        let rot = inv.to_rotation_matrix();
        for c in 0..n {
            let lin = rot * Vector3::new(jg[(0, c)], jg[(1, c)], jg[(2, c)]);
            let ang = rot * Vector3::new(jg[(3, c)], jg[(4, c)], jg[(5, c)]);
            let col = [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z];
            for (i, row) in d_t.iter().enumerate().take(d) {
                l.j[(i, c)] = (0..6).map(|k| row[k] * col[k]).sum();
            }
        }
        let (bg, bh) = (&mut l.bg, &mut l.bh);
        self.barrier(q, settings, |i, g, h| {
            bg[i] = g;
            bh[i] = h;
        });
        Ok(())
    }

    /// The linearisation's buffers, reused for every knot.
    fn workspace(&self) -> Linearised {
        let (d, n) = (self.track.knots[0].precision.nrows(), self.chain.dof());
        Linearised {
            r: DVector::zeros(d),
            j: DMatrix::zeros(d, n),
            bg: DVector::zeros(n),
            bh: DVector::zeros(n),
            qj: DMatrix::zeros(d, n),
            jg: nalgebra::Matrix6xX::zeros(n),
        }
    }

    /// The gradient of the cost with respect to the controls `u` (for tests and diagnostics):
    /// `dc/du_s = 2 R u_s + grad b_u(u_s) + dt sum_{t > s} (2 J_t^T Q_t r_t + grad b(q_t))`.
    pub fn gradient(
        &self,
        q: &[DVector<f64>],
        u: &[DVector<f64>],
        settings: &IlqrSettings,
    ) -> Result<Vec<DVector<f64>>> {
        let n = self.chain.dof();
        let mut g_q: Vec<DVector<f64>> = Vec::with_capacity(q.len());
        let mut l = self.workspace();
        for (t, qt) in q.iter().enumerate() {
            self.linearise(t, qt.as_slice(), settings, &mut l)?;
            let qm = &self.track.knots[t].precision;
            g_q.push(l.j.transpose() * (qm * &l.r) * 2.0 + &l.bg);
        }
        let mut out = vec![DVector::zeros(n); u.len()];
        let mut acc = DVector::zeros(n);
        for s in (0..u.len()).rev() {
            acc += &g_q[s + 1];
            let mut speed = DVector::zeros(n);
            self.speed_barrier(u[s].as_slice(), settings, |i, g, _| speed[i] = g);
            out[s] = DVector::from_fn(n, |i, _| 2.0 * self.r[i] * u[s][i]) + speed + &acc * self.dt;
        }
        Ok(out)
    }

    fn rollout(&self, u: &[DVector<f64>]) -> Vec<DVector<f64>> {
        let mut q = vec![DVector::from_column_slice(&self.q0)];
        for ut in u {
            let next = &q[q.len() - 1] + ut * self.dt;
            q.push(next);
        }
        q
    }

    /// The Gauss-Newton step `(k_t, K_t)` and the model's predicted change, by the chosen
    /// backward pass. Batch steps have `K_t = 0` and `k_t` the whole open-loop step.
    fn step(
        &self,
        q: &[DVector<f64>],
        u: &[DVector<f64>],
        settings: &IlqrSettings,
        backward: BackwardPass,
    ) -> Result<Step> {
        let models = self.models(q, u, settings)?;
        match backward {
            // The Panda: the same recursion on fixed-size 7 x 7 matrices (unrolled).
            BackwardPass::Recursive if models.n == 7 => riccati_fixed::<7>(&models, self.dt),
            BackwardPass::Recursive => riccati_dynamic(&models, self.dt),
            BackwardPass::Batch => batch_step(&models, self.dt),
        }
    }

    /// The Gauss-Newton model `(H_t, g_t)` of the tracking and barrier costs at every knot of
    /// the trajectory `q`, and the controls' model of the effort and the speed barrier at `u`.
    fn models(
        &self,
        q: &[DVector<f64>],
        u: &[DVector<f64>],
        settings: &IlqrSettings,
    ) -> Result<Models> {
        let n = self.chain.dof();
        let steps = q.len();
        let mut models = Models {
            n,
            h: vec![0.0; steps * n * n],
            g: vec![0.0; steps * n],
            hu: vec![0.0; u.len() * n],
            gu: vec![0.0; u.len() * n],
        };
        for (t, ut) in u.iter().enumerate() {
            let (hu, gu) = (
                &mut models.hu[t * n..(t + 1) * n],
                &mut models.gu[t * n..(t + 1) * n],
            );
            self.speed_barrier(ut.as_slice(), settings, |i, g, h| {
                hu[i] = 2.0 * self.r[i] + h;
                gu[i] = 2.0 * self.r[i] * ut[i] + g;
            });
        }
        let mut l = self.workspace();
        for (t, qt) in q.iter().enumerate() {
            self.linearise(t, qt.as_slice(), settings, &mut l)?;
            let qm = &self.track.knots[t].precision;
            gauss_newton_into(
                &mut l,
                qm,
                &mut models.h[t * n * n..(t + 1) * n * n],
                &mut models.g[t * n..(t + 1) * n],
            );
        }
        Ok(models)
    }

    /// The first Gauss-Newton step's open-loop control change `du` from the zero-control start,
    /// by the given backward pass (for the test that both passes agree).
    pub fn first_step(
        &self,
        settings: &IlqrSettings,
        backward: BackwardPass,
    ) -> Result<Vec<DVector<f64>>> {
        let u = vec![DVector::zeros(self.chain.dof()); self.track.knots.len() - 1];
        self.step_from(&u, settings, backward)
    }

    /// The Gauss-Newton step's open-loop control change `du` from the controls `u` (one per
    /// knot but the last), by the given backward pass (for the tests that both passes agree
    /// where the speed barrier is active).
    pub fn step_from(
        &self,
        u: &[DVector<f64>],
        settings: &IlqrSettings,
        backward: BackwardPass,
    ) -> Result<Vec<DVector<f64>>> {
        self.validate()?;
        let n = self.chain.dof();
        if u.len() + 1 != self.track.knots.len() || u.iter().any(|ut| ut.len() != n) {
            return Err(SettingsError::Invalid {
                field: "u",
                reason: format!(
                    "needs {} controls of {n} values (one per knot but the last)",
                    self.track.knots.len() - 1
                ),
            }
            .into());
        }
        let q = self.rollout(u);
        let step = self.step(&q, u, settings, backward)?;
        // Linear rollout of du_t = k_t + K_t dq_t.
        let mut dq = DVector::zeros(self.chain.dof());
        let mut out = Vec::with_capacity(u.len());
        for t in 0..u.len() {
            let du = step.k(t) + step.gain(t) * &dq;
            dq += &du * self.dt;
            out.push(du);
        }
        Ok(out)
    }
}

/// Solves `L Y = B` in place (`L` lower triangular with a positive diagonal), fixed sizes.
fn forward_fixed<const N: usize, const C: usize>(
    l: &SMatrix<f64, N, N>,
    b: &mut SMatrix<f64, N, C>,
) {
    for c in 0..C {
        for k in 0..N {
            let x = b[(k, c)] / l[(k, k)];
            b[(k, c)] = x;
            for i in k + 1..N {
                b[(i, c)] -= l[(i, k)] * x;
            }
        }
    }
}

/// Solves `L^T X = Y` in place, fixed sizes.
fn back_fixed<const N: usize, const C: usize>(l: &SMatrix<f64, N, N>, b: &mut SMatrix<f64, N, C>) {
    for c in 0..C {
        for i in (0..N).rev() {
            let mut x = b[(i, c)];
            for k in i + 1..N {
                x -= l[(k, i)] * b[(k, c)];
            }
            b[(i, c)] = x / l[(i, i)];
        }
    }
}

/// The Riccati recursion of the backward pass on dynamically sized matrices, for any number
/// of joints (the Panda's 7 take [`riccati_fixed`]).
fn riccati_dynamic(models: &Models, dt: f64) -> Result<Step> {
    let n = models.n;
    let steps = models.hu.len() / n + 1;
    // With A = I and B = dt I: Q_uu = H^u + dt^2 S = L L^T, Q_ux = dt S,
    // Q_u = g^u + dt s; with W = L^-1 S:
    // k = -Q_uu^-1 Q_u, K = -dt L^-T W, s <- g + s + dt S k,
    // S <- H + S - dt^2 S Q_uu^-1 S = H + S - dt^2 W^T W (symmetric by construction).
    let mut s_mat = models.h(steps - 1).into_owned();
    let mut s_vec = models.g(steps - 1).into_owned();
    let mut ks = vec![0.0; (steps - 1) * n];
    let mut kk = vec![0.0; (steps - 1) * n * n];
    let mut quu = DMatrix::zeros(n, n);
    let mut qu = DVector::zeros(n);
    let mut sk = DVector::zeros(n);
    let mut wtw = DMatrix::zeros(n, n);
    let mut predicted = 0.0;
    for t in (0..steps - 1).rev() {
        quu.copy_from(&s_mat);
        quu *= dt * dt;
        qu.copy_from(&s_vec);
        qu *= dt;
        for (i, (&h, &g)) in models.hu(t).iter().zip(models.gu(t)).enumerate() {
            quu[(i, i)] += h;
            qu[i] += g;
        }
        if !cholesky_in_place(&mut quu) {
            return Err(Error::NotPositiveDefinite { dimension: n });
        }
        let k = &mut ks[t * n..(t + 1) * n];
        k.copy_from_slice(qu.as_slice());
        forward_substitute_in_place(&quu, k);
        back_substitute_in_place(&quu, k);
        k.iter_mut().for_each(|x| *x = -*x);
        // big_k holds W = L^-1 S, then K.
        let big_k = &mut kk[t * n * n..(t + 1) * n * n];
        big_k.copy_from_slice(s_mat.as_slice());
        forward_substitute_in_place(&quu, big_k);
        gram_into(big_k, n, &mut wtw);
        back_substitute_in_place(&quu, big_k);
        big_k.iter_mut().for_each(|x| *x *= -dt);
        predicted += 0.5 * qu.iter().zip(k.iter()).map(|(a, b)| a * b).sum::<f64>();
        sk.fill(0.0);
        for (s_col, &kc) in s_mat.as_slice().chunks_exact(n).zip(k.iter()) {
            for (v, &x) in sk.iter_mut().zip(s_col) {
                *v += x * kc;
            }
        }
        s_vec += models.g(t);
        s_vec.axpy(dt, &sk, 1.0);
        s_mat += models.h(t);
        s_mat.zip_apply(&wtw, |a, b| *a -= dt * dt * b);
    }
    Ok(Step {
        n,
        k: ks,
        gains: kk,
        predicted,
    })
}

/// The batch step: the whole open-loop control change `du` from one dense solve of the
/// model's normal equations (faer's Cholesky), `K_t = 0`.
fn batch_step(models: &Models, dt: f64) -> Result<Step> {
    let n = models.n;
    let steps = models.hu.len() / n + 1;
    use faer::Mat;
    use faer::linalg::solvers::Solve;
    let nu = (steps - 1) * n;
    // dq_t = dt sum_{s < t} du_s: the Hessian of the model in du is
    // sum_t S_t^T H_t S_t + R, S_t the selector of du_0..du_{t-1} times dt.
    let mut a = Mat::<f64>::zeros(nu, nu);
    let mut b = Mat::<f64>::zeros(nu, 1);
    // Suffix sums of H and g: H_>s = sum_{t > max(s, s')} H_t.
    let mut suffix_h = vec![DMatrix::zeros(n, n); steps + 1];
    let mut suffix_g = vec![DVector::zeros(n); steps + 1];
    for t in (0..steps).rev() {
        suffix_h[t] = &suffix_h[t + 1] + models.h(t);
        suffix_g[t] = &suffix_g[t + 1] + models.g(t);
    }
    for s1 in 0..steps - 1 {
        for s2 in 0..steps - 1 {
            let blk = &suffix_h[s1.max(s2) + 1] * (dt * dt);
            for i in 0..n {
                for j in 0..n {
                    a[(s1 * n + i, s2 * n + j)] = blk[(i, j)]
                        + if s1 == s2 && i == j {
                            models.hu(s1)[i]
                        } else {
                            0.0
                        };
                }
            }
        }
        let g = &suffix_g[s1 + 1] * dt + DVectorView::from_slice(models.gu(s1), n);
        for i in 0..n {
            b[(s1 * n + i, 0)] = g[i];
        }
    }
    let llt = a
        .llt(faer::Side::Lower)
        .map_err(|_| Error::NotPositiveDefinite { dimension: nu })?;
    let du = llt.solve(&b);
    let ks: Vec<f64> = (0..nu).map(|i| -du[(i, 0)]).collect();
    let predicted = -0.5 * (0..nu).map(|i| b[(i, 0)] * du[(i, 0)]).sum::<f64>();
    Ok(Step {
        n,
        k: ks,
        gains: vec![0.0; (steps - 1) * n * n],
        predicted,
    })
}

/// The recursive backward pass of [`IlqrProblem`] (module docs) on `N x N` fixed-size
/// matrices: `Q_uu = R + dt^2 S = L L^T`, `W = L^-1 S`, `k = -Q_uu^-1 Q_u`, `K = -dt L^-T W`,
/// `s <- g + s + dt S k`, `S <- H + S - dt^2 W^T W`, with `H^u_t` and `g^u_t` the controls'
/// model ([`Models`]).
fn riccati_fixed<const N: usize>(models: &Models, dt: f64) -> Result<Step> {
    let steps = models.hu.len() / N + 1;
    let m = |t: usize| SMatrix::<f64, N, N>::from_column_slice(models.h_slice(t));
    let v = |a: &[f64]| SVector::<f64, N>::from_column_slice(a);
    let not_pd = || Error::NotPositiveDefinite { dimension: N };
    let mut s_mat = m(steps - 1);
    let mut s_vec = v(&models.g[(steps - 1) * N..]);
    let mut ks = vec![0.0; (steps - 1) * N];
    let mut kk = vec![0.0; (steps - 1) * N * N];
    let mut predicted = 0.0;
    for t in (0..steps - 1).rev() {
        let mut quu = s_mat * (dt * dt);
        for (i, h) in models.hu(t).iter().enumerate() {
            quu[(i, i)] += h;
        }
        let qu = s_vec * dt + v(models.gu(t));
        let l = quu.cholesky().ok_or_else(not_pd)?.unpack();
        let mut k = qu;
        forward_fixed(&l, &mut k);
        back_fixed(&l, &mut k);
        let k = -k;
        let mut w = s_mat;
        forward_fixed(&l, &mut w);
        let mut big_k = w;
        back_fixed(&l, &mut big_k);
        let big_k = big_k * -dt;
        predicted += 0.5 * qu.dot(&k);
        s_vec += v(&models.g[t * N..(t + 1) * N]) + s_mat * k * dt;
        s_mat += m(t) - w.tr_mul(&w) * (dt * dt);
        ks[t * N..(t + 1) * N].copy_from_slice(k.as_slice());
        kk[t * N * N..(t + 1) * N * N].copy_from_slice(big_k.as_slice());
    }
    Ok(Step {
        n: N,
        k: ks,
        gains: kk,
        predicted,
    })
}

/// Solves the problem from zero controls (the robot held at `q_0`).
pub fn solve_ilqr(problem: &IlqrProblem<'_>, settings: &IlqrSettings) -> Result<IlqrResult> {
    problem.validate()?;
    settings.validate()?;
    let n = problem.chain.dof();
    let steps = problem.track.knots.len();
    let mut weighted = settings.clone();
    let u = vec![DVector::zeros(n); steps - 1];
    let q = problem.rollout(&u);
    let cost = problem.cost(&q, &u, &weighted)?;
    let mut d = Descent {
        history: vec![cost.total()],
        q,
        u,
        cost,
        iterations: 0,
    };
    let mut weight_raised_at = Vec::new();
    loop {
        let status = d.iterate(problem, &weighted)?;
        let next = weighted.barrier_weight * weighted.barrier_growth;
        let leaves_limits = || problem.leaves_limits(&d.q, &d.u, &weighted);
        if next > weighted.barrier_weight && next <= weighted.max_barrier_weight && leaves_limits()
        {
            weighted.barrier_weight = next;
            d.cost = problem.cost(&d.q, &d.u, &weighted)?;
            weight_raised_at.push(d.history.len());
            d.history.push(d.cost.total());
            continue;
        }
        return Ok(IlqrResult {
            tracking_cost: d.cost.tracking,
            effort_cost: d.cost.effort,
            barrier_cost: d.cost.barrier,
            cost: d.cost.total(),
            q: d.q,
            u: d.u,
            history: d.history,
            iterations: d.iterations,
            status,
            barrier_weight: weighted.barrier_weight,
            weight_raised_at,
        });
    }
}

/// A rolled-out plan: `q`, `u` and their cost.
type Rollout = (Vec<DVector<f64>>, Vec<DVector<f64>>, Cost);

/// The Gauss-Newton descent's state: the plan, its cost under the barrier weight in force, the
/// cost history and the iterations run.
struct Descent {
    q: Vec<DVector<f64>>,
    u: Vec<DVector<f64>>,
    cost: Cost,
    history: Vec<f64>,
    iterations: usize,
}

impl Descent {
    /// Up to `settings.max_iterations` Gauss-Newton steps, each with Armijo's line search;
    /// how they ended.
    fn iterate(
        &mut self,
        problem: &IlqrProblem<'_>,
        settings: &IlqrSettings,
    ) -> Result<IlqrStatus> {
        for _ in 0..settings.max_iterations {
            self.iterations += 1;
            let step = match problem.step(&self.q, &self.u, settings, settings.backward) {
                Ok(step) => step,
                Err(Error::NotPositiveDefinite { .. }) => {
                    return Ok(IlqrStatus::BackwardPassFailed);
                }
                Err(e) => return Err(e),
            };
            let Some((q, u, c)) = self.line_search(problem, settings, &step) else {
                return Ok(IlqrStatus::LineSearchFailed);
            };
            let decrease = self.cost.total() - c.total();
            self.q = q;
            self.u = u;
            self.cost = c;
            self.history.push(self.cost.total());
            if decrease <= settings.tolerance * self.cost.total().max(1e-300) {
                return Ok(IlqrStatus::Converged);
            }
        }
        Ok(IlqrStatus::MaxIterations)
    }

    /// Armijo's rule on the nonlinear rollout `u_t' = u_t + alpha k_t + K_t (q_t' - q_t)`
    /// (module docs): the plan and cost of the first `alpha = 1, 1/2, ...` with
    /// `c(alpha) <= c(0) + armijo alpha Delta`; `None` after `max_halvings`.
    fn line_search(
        &self,
        problem: &IlqrProblem<'_>,
        settings: &IlqrSettings,
        step: &Step,
    ) -> Option<Rollout> {
        let (q, u) = (&self.q, &self.u);
        let mut alpha = 1.0;
        for _ in 0..=settings.max_halvings {
            let mut q_new = vec![q[0].clone()];
            let mut u_new = Vec::with_capacity(u.len());
            for t in 0..u.len() {
                let ut = &u[t] + step.k(t) * alpha + step.gain(t) * (&q_new[t] - &q[t]);
                let next = &q_new[t] + &ut * problem.dt;
                u_new.push(ut);
                q_new.push(next);
            }
            if let Ok(c) = problem.cost(&q_new, &u_new, settings)
                && c.total()
                    <= self.cost.total() + settings.armijo * alpha * step.predicted.min(0.0)
            {
                return Some((q_new, u_new, c));
            }
            alpha *= 0.5;
        }
        None
    }
}

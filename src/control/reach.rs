//! Point-mass reaching on a coordinate system's manifold (paper Sec. 4.2, 5.1, Fig. 4-5).
//!
//! The target pose `x_T` is a fixed reference `mu` on the system's manifold `M` (its point by
//! [`System::encode3`]). From a start `x_0` the error is `e_0 = Log_mu(x_0)` in tangent
//! coordinates (eq. 12), the point mass moves by `e_{t+1} = e_t + u_t dt` (eq. 14) under
//! `u_t = -K_t e_t` (eq. 16), with the cost only at the final step,
//! `e_N^T diag(q) e_N + sum_t u_t^T (r I) u_t` (eq. 13), and each state is mapped back by
//! `x_t = Exp_mu(e_t)` (eq. 15) and decoded to a Cartesian pose.
//!
//! Because the dynamics are the identity in tangent coordinates, every coordinate of the error
//! decays with the same profile when the weights are equal, and the path is the image under
//! `Exp_mu` of a straight segment of the tangent space at the target: a straight line in
//! `cartesian`, a helix-like path (angle, radius and height in step) in `cylindrical-a`, the great
//! circle to the target's direction with a monotonic radius in `spherical`.

use crate::error::{Result, SettingsError};
use serde::{Deserialize, Serialize};

use nalgebra::{DMatrix, DVector};

use crate::control::lqr::{LqrProblem, LqrStatus};
use crate::coords::{Dimension, Pose3, System};
use crate::manifold::Manifold;

/// Settings of a reaching motion. Defaults: `dt` 0.01 s, `duration` 2 s, `q` all ones,
/// `r` 0.01 (the paper's Fig. 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReachSettings {
    /// Time step (s).
    pub dt: f64,
    /// Duration (s); the number of steps is `round(duration / dt)`.
    pub duration: f64,
    /// Diagonal of the final precision `Q_N`, one entry per tangent coordinate (6 in 3-D:
    /// position coordinates of the system first, then orientation).
    pub q: Vec<f64>,
    /// Control weight: `R = r I`.
    pub r: f64,
}

impl Default for ReachSettings {
    fn default() -> Self {
        Self {
            dt: 0.01,
            duration: 2.0,
            q: vec![1.0; 6],
            r: 0.01,
        }
    }
}

impl ReachSettings {
    /// Number of control steps.
    pub fn steps(&self) -> usize {
        (self.duration / self.dt).round() as usize
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| {
            Err(SettingsError::Invalid { field, reason }.into())
        };
        crate::settings::positive("dt", self.dt)?;
        if !(self.duration.is_finite() && self.duration >= self.dt) {
            return bad(
                "duration",
                format!("must be at least dt ({}), got {}", self.dt, self.duration),
            );
        }
        if self.steps() > 1_000_000 {
            return bad(
                "duration",
                format!("{} steps is too many (at most 1e6)", self.steps()),
            );
        }
        if self.q.len() != 6 {
            return bad(
                "q",
                format!(
                    "needs 6 entries (one per tangent coordinate), got {}",
                    self.q.len()
                ),
            );
        }
        if let Some(v) = self.q.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return bad(
                "q",
                format!("entries must be finite and non-negative, got {v}"),
            );
        }
        crate::settings::positive("r", self.r)?;
        Ok(())
    }
}

/// One reaching motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Reaching {
    /// The system it was planned in.
    pub system: System,
    /// Poses `x_0 (the start), ..., x_N`, in the frame of the start and target.
    pub poses: Vec<Pose3>,
    /// Errors `e_t = Log_mu(x_t)` in tangent coordinates.
    pub errors: Vec<DVector<f64>>,
    /// The LQR cost of the motion.
    pub cost: f64,
    /// How the Riccati recursion ended.
    pub status: LqrStatus,
}

/// Reaches `target` from `start` in `system` (module docs). Errors: a pose the system cannot
/// represent ([`crate::Error::Unrepresentable`]), invalid settings.
pub fn reach(
    system: System,
    start: &Pose3,
    target: &Pose3,
    settings: &ReachSettings,
) -> Result<Reaching> {
    settings.validate()?;
    let manifold = system.manifold(Dimension::Spatial)?;
    let mu = system.encode3(target)?;
    let x0 = system.encode3(start)?;
    let d = manifold.dim();
    let steps = settings.steps();
    let mut q = vec![DMatrix::zeros(d, d); steps + 1];
    q[steps] = DMatrix::from_diagonal(&DVector::from_column_slice(&settings.q));
    let problem = LqrProblem::point_mass(d, settings.dt, q, settings.r);
    let solution = problem.solve()?;
    let e0 = DVector::from_vec(manifold.log_coords(&mu, &x0));
    let rollout = problem.rollout(&solution, &e0);
    let poses = rollout
        .states
        .iter()
        .map(|e| system.decode3(&manifold.exp_coords(&mu, e.as_slice())))
        .collect::<Result<Vec<_>>>()?;
    Ok(Reaching {
        system,
        poses,
        errors: rollout.states,
        cost: rollout.cost,
        status: solution.status,
    })
}

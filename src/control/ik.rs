//! Inverse kinematics by damped least squares: the configuration that puts a chain's frame at a
//! pose, from a given configuration (the trials' starts, DESIGN "Trials and success").
//!
//! Each iteration takes the pose error `e = [p* - p; rotvec(R* R^T)]` (world axes, as the
//! impedance's [`pose_error`]), shortened to at most [`IkSettings::max_step_position`] and
//! [`IkSettings::max_step_rotation`], and moves the joints by the damped least-squares step of
//! that twist for a unit time step ([`dls_step`]: `dq = J^T (J J^T + mu^2 I)^-1 e`, a joint
//! that would pass a limit held at it and the others taking over its share), with a weak pull
//! towards the start configuration in the null space. It stops when the position is within
//! [`IkSettings::position_tolerance`] and the rotation within
//! [`IkSettings::rotation_tolerance`] ([`IkStatus::Converged`]), or after
//! [`IkSettings::max_iterations`] ([`IkStatus::MaxIterations`]: the pose is out of reach from
//! there, or needs another branch of the arm). Damped least squares is Levenberg-Marquardt on
//! the pose error: near a reachable pose it converges quadratically once `mu^2` is small
//! against `J J^T`'s eigenvalues, and a pose out of reach ends at the nearest configuration it
//! finds, with the status saying so.

use serde::Serialize;

use crate::control::impedance::{ImpedanceSettings, dls_step, frame_pose, pose_error};
use crate::coords::Pose3;
use crate::robot::Chain;

/// Settings of the inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSettings {
    /// Converged within this distance, m. Default 1e-4 (a tenth of DESIGN's 1 mm).
    pub position_tolerance: f64,
    /// Converged within this rotation angle, rad. Default 1e-3 (a tenth of DESIGN's 0.01 rad).
    pub rotation_tolerance: f64,
    /// Iterations before giving up. Default 200.
    pub max_iterations: usize,
    /// The longest position step of one iteration, m. Default 0.1.
    pub max_step_position: f64,
    /// The largest rotation step of one iteration, rad. Default 0.3.
    pub max_step_rotation: f64,
    /// The damping `mu` of the least squares. Default 0.05.
    pub damping: f64,
    /// The null-space pull towards the start configuration per iteration. Default 0.1.
    pub null_space_gain: f64,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            position_tolerance: 1e-4,
            rotation_tolerance: 1e-3,
            max_iterations: 200,
            max_step_position: 0.1,
            max_step_rotation: 0.3,
            damping: 0.05,
            null_space_gain: 0.1,
        }
    }
}

/// How the inverse kinematics ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum IkStatus {
    /// Within both tolerances.
    Converged,
    /// The iteration limit was reached first.
    MaxIterations,
}

/// The result of [`inverse_kinematics`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// The last configuration (within the joint limits).
    pub q: Vec<f64>,
    /// How it ended.
    pub status: IkStatus,
    /// Iterations taken.
    pub iterations: usize,
    /// Distance of the frame from the target at `q`, m.
    pub position_error: f64,
    /// Rotation angle between the frame and the target at `q`, rad.
    pub rotation_error: f64,
}

impl IkSolution {
    /// Whether the target was reached.
    pub fn converged(&self) -> bool {
        self.status == IkStatus::Converged
    }
}

/// The configuration that puts `chain`'s frame at `target` (its root frame), by damped least
/// squares from `q0` (module docs). `q0` must have one value per joint within the limits.
pub fn inverse_kinematics(
    chain: &Chain,
    target: &Pose3,
    q0: &[f64],
    settings: &IkSettings,
) -> IkSolution {
    let dls = ImpedanceSettings {
        dt: 1.0,
        dls_damping: settings.damping,
        null_space_gain: settings.null_space_gain,
        ..ImpedanceSettings::default()
    };
    let mut q = q0.to_vec();
    let mut iterations = 0;
    loop {
        let e = pose_error(target, &frame_pose(chain, &q));
        let (dp, dr) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if dp <= settings.position_tolerance && dr <= settings.rotation_tolerance {
            return IkSolution {
                q,
                status: IkStatus::Converged,
                iterations,
                position_error: dp,
                rotation_error: dr,
            };
        }
        if iterations == settings.max_iterations {
            return IkSolution {
                q,
                status: IkStatus::MaxIterations,
                iterations,
                position_error: dp,
                rotation_error: dr,
            };
        }
        let mut step = e;
        let shrink_p = (settings.max_step_position / dp.max(f64::MIN_POSITIVE)).min(1.0);
        let shrink_r = (settings.max_step_rotation / dr.max(f64::MIN_POSITIVE)).min(1.0);
        for i in 0..3 {
            step[i] *= shrink_p;
            step[3 + i] *= shrink_r;
        }
        q = dls_step(chain, &q, &step, Some(q0), &dls);
        iterations += 1;
    }
}

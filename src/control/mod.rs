//! Controllers (paper Sec. 4.2-4.3, 5.4, App. A): linear-quadratic regulators, the point mass on
//! a coordinate system's manifold (manifold LQR, eqs. 12-16), phase estimation (eqs. 18-19),
//! Cartesian impedance and damped least squares on a kinematic robot (Sec. 5.4), kinematic
//! iLQR (App. A.6-A.7).
//!
//! The manifold LQR treats the end-effector as a point mass on the selected system's manifold:
//! the state is the error `e_t = Log_{mu_t}(x_t)` in tangent coordinates (eq. 12), the dynamics
//! `e_{t+1} = e_t + u_t dt` (eq. 14, `A = I`, `B = dt I`), the cost
//! `sum e_t^T Q_t e_t + u_t^T R u_t` (eq. 13), the control `u_t = -K_t e_t` with the gains of the
//! backward Riccati recursion (eq. 16, [`lqr`]), and the next point
//! `x_{t+1} = Exp_{mu_{t+1}}(e_{t+1})` (eq. 15). The error is carried to the next reference point,
//! so the reference's own motion moves the point mass.

mod dense;
pub mod ik;
pub mod ilqr;
pub mod impedance;
pub mod lqr;
pub mod phase;
pub mod reach;
pub mod tracking;

pub use ik::{IkSettings, IkSolution, IkStatus, inverse_kinematics};
pub use ilqr::{BackwardPass, Cost, IlqrProblem, IlqrResult, IlqrSettings, IlqrStatus, solve_ilqr};
pub use impedance::{
    Arm, Damping, EndEffector, ImpedanceSettings, NULL_SPACE_EPS, NullSpace, Period,
    commanded_wrench, dls_step, dls_step_within, dls_velocities, follow_command, frame_pose,
    impedance_step, impedance_step_with, pose_error,
};
pub use lqr::{LqrProblem, LqrSolution, LqrStatus, Rollout};
pub use phase::{Knot, PhaseEstimate, PhaseSettings, Track, estimate_phase};
pub use reach::{ReachSettings, Reaching, reach};
pub use tracking::{Command, ManifoldLqr, TrackingSettings, impedance_offset_limits};

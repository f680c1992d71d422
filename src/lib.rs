#![doc = include_str!("../README.md")]
//!
//! # Library layout
//!
//! Modules in dependency order: each imports only modules listed before it (besides [`error`],
//! which every module uses, and the small [`rng`] and [`settings`] helpers).
//!
//! 1. Mathematics: [`manifold`] (Riemannian maps), [`coords`] (candidate coordinate systems),
//!    [`stats`] (Riemannian Gaussians, GMM, GMR), [`select`] (coordinate-system selection,
//!    eq. 11). No math module imports mcap, plotters, polars or clap.
//! 2. The world: [`robot`] (kinematics from URDF), [`object`] (the manipulated object's
//!    primitive, dimensions and hinge), [`store`] (MCAP recordings and their provenance).
//! 3. Learning: [`skill`] (the analysis pipeline and the Skill, reading takes from [`store`]),
//!    [`ingest`] (tables, marker tracks, robot runs into recordings).
//! 4. Control and replay: [`control`] (manifold LQR, iLQR, impedance), [`replay`] (closed-loop
//!    trials, success criteria, sweeps), [`shared_control`] (paper Sec. 5.6).
//! 5. Outputs: [`metrics`] (a bundle's data model), [`compare`] (two bundles or runs),
//!    [`report`] (figures, pages, Rerun recordings).
//! 6. [`jobs`]: the product's jobs (replay, run, report, merge, guide) as library calls, which
//!    the command line parses arguments for and prints the outcome of.
//!
//! Errors are [`Error`].

//! # Conventions
//!
//! These conventions are part of the contract: the JSON outputs, the figures and the tests
//! depend on them. Each is stated here once and in full in the module that implements it; equation
//! numbers are those of *A Geometric Optimal Control Approach for Imitation and Generalization of
//! Manipulation Skills*.
//!
//! **Frames and poses.** A pose is a position `p` in metres and a unit quaternion
//! `q = (w, x, y, z)`: Hamilton convention, active, so `R(q)` maps end-effector axes into the
//! parent frame. Demonstrations are expressed in the *object frame*: origin at the centre of the
//! object's primitive, `z` along its symmetry axis where it has one. `q` and `-q` are the same
//! rotation everywhere ([`coords::Pose3`], [`manifold::UnitQuaternions`]).
//!
//! **Candidate coordinate systems** (paper Table 2, Sec. 4.2; [`coords`]). 3-D: `cartesian`
//! (M1, R^3 x S^3), `cylindrical-x`, `cylindrical-y`, `cylindrical-z` (M2 about each axis,
//! R x S^1 x R x S^3), `spherical` (M3, R x S^2 x S^3); 2-D: `cartesian` (R^2 x S^1) and `polar`
//! (R x S^1 x S^1). They are always compared and reported in this order, and ties go to the first.
//! - `cylindrical-a` takes the coordinates `(u, v, h)` in cyclic order (about z: `x, y, z`; about
//!   x: `y, z, x`; about y: `z, x, y`), `r = sqrt(u^2 + v^2)`, `I = (u, v)/r` on S^1. Its local
//!   base frame is the rotation about `a` by `theta = atan2(v, u)`.
//! - `spherical` has `r = |p|`, `I = p/r` on S^2; its local base frame is the parallel transport
//!   of the object frame from the pole `e_z` to `I` along the great circle, the rotation about
//!   `e_z x I` by `acos(e_z . I)`, undefined at `I = -e_z`.
//! - `polar` (2-D) has `r`, `I = (x, y)/r` on S^1, and the heading relative to `theta`.
//! - The orientation is expressed in the local frame, `q_local = q_frame^-1 q`.
//! - A pose with `r < 1e-9` (on the axis, at the origin) or at the spherical frame's antipode
//!   cannot be represented: [`Error::Unrepresentable`], never a NaN.
//!
//! **Exponential and logarithmic maps** (eqs. 5-7, 17; [`manifold`]). On R^d,
//! `Log_x(y) = y - x`; on S^d, `Exp_x(e) = x cos|e| + (e/|e|) sin|e|` (eq. 5) and
//! `Log_x(y) = acos(x^T y) (y - (x^T y) x) / |y - (x^T y) x|` (eq. 6); on a product the factors
//! stack (eq. 17). Tangent vectors are reported in an orthonormal basis of the tangent space, so a
//! covariance on S^1 x R^2 is 3x3, on S^2 x R 3x3, on S^3 3x3, and a full 3-D pose covariance is
//! 6x6, position coordinates first. The orientation residual on S^3 first chooses the
//! hemisphere `mu . q >= 0`, then applies eq. (6) in the basis `{mu i, mu j, mu k}`: it equals the
//! vector part of `log(mu^-1 q)`, half the rotation vector (pbdlib's convention; RCFS uses the
//! full angle).
//!
//! **Riemannian Gaussian** (Sec. 3.3, eqs. 8-10; [`stats`]). The mean is the Gauss-Newton
//! iteration of eq. (10), `e = (1/N) sum_n Log_mu(x_n)`, `mu <- Exp_mu(e)`, started at the
//! normalised extrinsic mean of each sphere factor (the arithmetic mean for Euclidean factors;
//! quaternions first aligned to the first sample's hemisphere) and stopped when `|e| < 1e-12` or
//! after 100 iterations ([`stats::MeanSettings`]); EM uses the weighted version. The covariance
//! is the maximum-likelihood `Sigma = (1/N) sum_n Log_mu(x_n) Log_mu(x_n)^T`, reported without
//! regularisation: `Sigma + lambda I` is formed only where a density (eq. 8) or a precision is
//! computed.
//!
//! **Selection** (Sec. 4.1, eq. 11; [`select`]). `n* = argmin_n |Sigma_n|` over the candidates,
//! ties to the first. Both criteria are always reported:
//! - `paper`: the determinant in the tangent coordinates above, exactly eq. (11). Its angular
//!   coordinates are radians and its Cartesian ones metres, so the winner changes with the
//!   object's size (a ball of radius 8 cm grasped from all sides selects `cartesian`).
//! - `metric` (the default): each angular *position* coordinate scaled by the mean radius
//!   `r_bar` (arc length, from `ds^2 = dr^2 + r^2 dtheta^2 + dh^2` and
//!   `ds^2 = dr^2 + r^2 dOmega^2`), i.e. `|Sigma_n| r_bar^(2k)` for `k` angular coordinates, so
//!   every position coordinate is a length and the choice does not depend on scale. Orientation
//!   coordinates are the same in every candidate and are not scaled.
//!
//! **Analysis: phase, stages, references, precisions** (Sec. 4.1, 5.4, eq. 20;
//! [`skill`]). Each take's time becomes the phase `s = (t - t_0)/(t_end - t_0)` in
//! [0, 1]. A staging GMM on `[s, position]` (time-based initialisation) splits the samples into
//! stages, each sample to its most responsible component (or K equal phase intervals with
//! `staging = "phase"`); each stage selects a system; a Riemannian GMM over `[s, point]` per
//! candidate gives its reference over phase by GMR. The precision of stage `i` in system `n` is
//! `Q_{n,i} = (Sigma_{n,i} + lambda I)^-1` (`lambda` = 1e-6 by default), with zero precision
//! along do-not-matter directions (an angular position direction whose stage variance exceeds
//! 1 rad^2). Eq. (20) as printed weighs the stages by `w_i = (t - mu_i)^T Sigma_i (t - mu_i)`,
//! which grows with the distance to a stage and cannot be intended: geomimic weighs them by the
//! staging GMM's responsibilities of the phase,
//! `h_i(s) = pi_i N(s | mu_s^i, Sigma_s^i) / sum_j pi_j N(s | mu_s^j, Sigma_s^j)`. And where
//! eq. (20) sums precisions of different systems (only defined where they agree), geomimic
//! blends within one system and switches systems between stages: a single-system strategy `n`
//! uses `Q_n(s) = sum_i h_i(s) Q_{n,i}`; `optimal` uses the system of the most responsible
//! stage with its blended precision (the [`skill`] module's docs).
//!
//! **Controllers** ([`control`]). The manifold LQR treats the end-effector as a point mass on
//! the system's manifold: `e_t = Log_{mu_t}(x_t)` (eq. 12), `e_{t+1} = e_t + u_t dt` (eq. 14,
//! `A = I`, `B = dt I`), cost `sum e^T Q_t e + u^T R u` (eq. 13), `u_t = -K_t e_t` from the
//! backward Riccati recursion (eq. 16), `x_{t+1} = Exp_{mu_{t+1}}(e_{t+1})` (eq. 15). The batch
//! form (A.1-A.5) gives the same controls and is the recursion's test.
//!
//! **Random numbers** ([`rng`]). Every random choice takes a seed and uses the crate's own
//! SplitMix64 generator, so the same inputs give the same bytes on every machine.
//!
//! **Recordings** ([`store`]). One MCAP file per take, JSON messages with JSON Schemas, poses as
//! Foxglove's `foxglove.PoseInFrame` (quaternion fields x, y, z, w), log times in u64 nanoseconds
//! monotonic per channel, provenance in the metadata record `geomimic.recording`, the URDF as an
//! attachment; files are written under a temporary name and renamed when complete.

/// Lets a type with `Display` and `FromStr<Err = Error>` be written and read by serde as its
/// name: `#[serde(try_from = "String", into = "String")]` on the type, `as_name!(Type)` beside
/// it. Enums thus stay enums in every file the crate writes and reads.
macro_rules! as_name {
    ($t:ty) => {
        impl TryFrom<String> for $t {
            type Error = $crate::error::Error;
            fn try_from(s: String) -> $crate::error::Result<Self> {
                s.parse()
            }
        }

        impl From<$t> for String {
            fn from(v: $t) -> String {
                v.to_string()
            }
        }
    };
}

pub mod compare;
pub mod control;
pub mod coords;
pub mod error;
pub mod ingest;
pub mod jobs;
pub mod manifold;
pub mod metrics;
pub mod object;
pub mod replay;
pub mod report;
pub mod rng;
pub mod robot;
pub mod select;
pub mod settings;
pub mod shared_control;
pub mod skill;
pub mod stats;
pub mod store;

pub use error::{Error, Result};

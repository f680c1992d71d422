//! The analysis pipeline and its product, the [`Skill`] (paper Sec. 4.1, 5.4, eq. 20).
//!
//! Steps ([`analyze_takes`]):
//! 1. **Samples and phases.** Each take's log times become the phase
//!    `s = (t - t_0) / (t_end - t_0)` in [0, 1] ([`phases`], the one definition used by the
//!    analysis, the figures and the controllers).
//! 2. **Staging.** A GMM on `[s, position]` (Cartesian, time-based initialisation, Sec. 5.4),
//!    its components ordered by their phase mean, each sample to its most responsible component;
//!    or, with [`Staging::Phase`], K equal phase intervals whose Gaussians form the staging GMM
//!    (the paper's manual segmentation of its simulated demonstrations, App. B.1).
//! 3. **Per-stage selection.** Each stage's samples are fitted in every candidate system
//!    (Riemannian Gaussian, eqs. 8-10) and the configured criterion selects `n*_i` (eq. 11; both
//!    criteria are reported). Each fit also gets its precision `Q_{n,i}`
//!    ([`stage_precision`]).
//! 4. **References.** A Riemannian GMM over `[s, point]` per candidate gives the reference
//!    `x_{d,n}(s)` on the phase grid by GMR; between grid points it is interpolated along the
//!    geodesic, `Exp_a(tau Log_a(b))` ([`Skill::reference_point`]). Its components are by
//!    default the Gaussians of equal phase intervals, four per stage, without EM
//!    ([`ReferenceFit::Phase`]: each averages every demonstration at its phases), or EM's
//!    ([`ReferenceFit::Em`]).
//! 5. **Precisions.** `Q_{n,i} = (Sigma_{n,i} + lambda I)^-1`, except along do-not-matter
//!    directions, blended over phase (below).
//!
//! # The blend, and where it departs from eq. (20)
//!
//! Eq. (20) prints `Q_t = (1/z_t) sum_i w_{i,t} Q_{n*_i}` with weights
//! `w_{i,t} = (t - mu_i)^T Sigma_i (t - mu_i)`. Two departures:
//! - Those weights *grow* with the distance to stage `i`, which cannot be intended; geomimic
//!   uses the staging GMM's responsibilities of the phase,
//!   `h_i(s) = pi_i N(s | mu_s^i, Sigma_s^i) / sum_j pi_j N(s | mu_s^j, Sigma_s^j)`
//!   ([`Skill::responsibilities`]).
//! - The printed sum adds precisions of *different* systems `n*_i`, whose tangent coordinates
//!   differ (an angle in one, a length in another): it is only defined where the systems agree.
//!   geomimic blends within one system and switches systems between stages:
//!   - a single-system [`Strategy::System`] `n` uses `x_{d,n}(s)` and
//!     `Q_n(s) = sum_i h_i(s) Q_{n,i}`, all matrices in `n`'s tangent space;
//!   - [`Strategy::Optimal`] uses at phase `s` the system `n*_{i(s)}` of the most responsible
//!     stage `i(s) = argmax_i h_i(s)`, with its reference and its blended `Q_{n*}(s)`. On a switch
//!     the controller re-expresses its state in the new system.
//!
//! # Do-not-matter directions
//!
//! In an angular position factor (the S^1 of the cylindrical systems, the S^2 of the spherical
//! one), an eigen-direction of the factor's block of `Sigma` whose variance exceeds 1 rad^2
//! (demonstrations spread beyond about +-57 degrees, e.g. all round a can) gets zero precision,
//! and the others keep their marginal precision: `Q = B (B^T (Sigma + lambda I) B)^-1 B^T`, `B`
//! an orthonormal basis of the remaining directions. A low but non-zero precision would still
//! pull the robot to the demonstrations' mean angle and reject a push round the can, against
//! Sec. 5.2 and Fig. 14.
//!
//! The [`Skill`] round-trips through `analysis.json` ([`Skill::to_json`], [`Skill::read`]):
//! written, read and written again, the bytes are the same.

pub mod json;
mod model;
mod pipeline;
pub mod settings;

pub use model::{
    Assignment, DO_NOT_MATTER_VARIANCE, Precision, Reference, ReferenceEm, Skill, Stage,
    StageCandidate, StageFit, StagingGmm, Strategy, Target, stage_precision,
};
pub use pipeline::{TakeData, analyze, analyze_takes, phases, planar};
pub use settings::{AnalysisSettings, ReferenceEmSettings, ReferenceFit, Staging};

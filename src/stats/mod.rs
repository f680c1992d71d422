//! Statistics: Riemannian Gaussians (paper Sec. 3.3) and Gaussian mixtures by EM (Sec. 5.4).

mod gaussian;
mod gmm;
mod gmr;
pub mod linalg;
mod mean;
pub mod proportion;
mod search;
pub mod sphere_mean;

pub use gaussian::{
    GaussianFit, RiemannianGaussian, Spectrum, frechet_mean, frechet_mean_known, spectrum,
    tangent_covariance,
};
pub use gmm::{
    EmStatus, Gmm, GmmFit, GmmInit, GmmSettings, MIN_ITERATIONS_AVERAGE, exp_or_zero, fit_gmm,
    fit_gmm_to_labels, ln_weight, log_sum_exp, phase_slices, time_based,
};
pub use gmr::{
    ManifoldPrediction, RiemannianGmm, RiemannianGmmFit, fit_riemannian_gmm,
    fit_riemannian_gmm_to_labels, gmr,
};
pub use mean::{FrechetMean, MeanSettings, MeanStatus};
pub use search::golden_section;

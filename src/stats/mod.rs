//! Statistics on Riemannian manifolds (paper Sec. 3.3).

mod gaussian;

pub use gaussian::{
    FrechetMean, GaussianFit, MeanSettings, MeanStatus, RiemannianGaussian, Spectrum, frechet_mean,
    spectrum, tangent_covariance,
};

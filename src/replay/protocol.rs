//! The trial protocol (paper Table 4): where a trial starts and where the object stands.
//!
//! A trial's start pose is drawn from the Gaussian of the demonstrations' first poses on the
//! Cartesian manifold (object frame): mean `start_pose`, covariance `start_covariance`
//! regularised by `(2 cm)^2` per position coordinate and `(0.1 rad)^2` per rotation angle
//! (the unit quaternions' tangent coordinates are half the rotation vector, so `0.05^2` there;
//! a planar heading's coordinate is the angle itself). `x = Exp_mu(L z)`, `z ~ N(0, I)`,
//! `L L^T` the regularised covariance. A draw closer than [`START_CLEARANCE`] to the primitive
//! (or inside it) is drawn again; the number of redraws is reported.
//!
//! The robot starts at home and the object is placed at
//! `world_T_object = FK(q_home) start^-1`, so that the home pose is the drawn start: each trial
//! is a random placement of the object in the workspace.

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

use crate::coords::{Pose2, Pose3, System};
use crate::error::{Error, Result};
use crate::manifold::{KnownManifold, Manifold};
use crate::replay::Shape;
use crate::rng::Rng;
use crate::skill::{Skill, planar};

/// Standard deviation added to each start position coordinate, metres.
pub const START_POSITION_SD: f64 = 0.02;
/// Standard deviation added to each start rotation angle, radians.
pub const START_ROTATION_SD: f64 = 0.1;
/// A start closer than this to the primitive's surface (or inside it) is drawn again, metres.
pub const START_CLEARANCE: f64 = 0.02;
/// Draws before giving up on a clear start.
pub const MAX_REDRAWS: usize = 10_000;

/// A drawn start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartDraw {
    /// The start pose in the object frame.
    pub pose: Pose3,
    /// Draws rejected before it (too close to the primitive).
    pub redraws: usize,
}

/// Draws trial starts (module docs).
#[derive(Debug, Clone)]
pub struct StartSampler {
    dimension: usize,
    manifold: KnownManifold,
    mean: Vec<f64>,
    /// Lower Cholesky factor of the regularised covariance.
    factor: DMatrix<f64>,
    shape: Shape,
}

impl StartSampler {
    /// The sampler of a skill's starts around the object `shape`. Errors on a covariance of the
    /// wrong size or one that is not positive semi-definite.
    pub fn new(skill: &Skill, shape: Shape) -> Result<Self> {
        let dimension = skill.dimension;
        let system = System::Cartesian;
        let manifold = system.manifold(dimension)?;
        let d = manifold.dim();
        let cov = &skill.start_covariance;
        if cov.shape() != (d, d) {
            return Err(Error::MalformedSkill {
                field: "start_covariance".into(),
                reason: format!("must be {d} x {d}, got {} x {}", cov.nrows(), cov.ncols()),
            });
        }
        // Position coordinates first, then the rotation's: 3 + 3 in 3-D, 2 + 1 planar.
        let positions = if dimension == 2 { 2 } else { 3 };
        let rotation_coordinate_sd = if dimension == 2 {
            START_ROTATION_SD
        } else {
            0.5 * START_ROTATION_SD
        };
        let mut reg = cov.clone();
        for i in 0..d {
            let sd = if i < positions {
                START_POSITION_SD
            } else {
                rotation_coordinate_sd
            };
            reg[(i, i)] += sd * sd;
        }
        let factor = reg
            .cholesky()
            .ok_or(Error::NotPositiveDefinite { dimension: d })?
            .unpack();
        Ok(Self {
            dimension,
            mean: encode(dimension, &skill.start_pose)?,
            manifold,
            factor,
            shape,
        })
    }

    /// One start: draws until one is at least [`START_CLEARANCE`] from the primitive. Errors
    /// after [`MAX_REDRAWS`] rejected draws.
    pub fn draw(&self, rng: &mut Rng) -> Result<StartDraw> {
        let d = self.factor.nrows();
        for redraws in 0..=MAX_REDRAWS {
            let z = DVector::from_fn(d, |_, _| rng.normal(1.0));
            let c = &self.factor * z;
            let point = self.manifold.exp_coords(&self.mean, c.as_slice());
            let pose = decode(self.dimension, &point)?;
            let clear = self
                .shape
                .signed_distance(&pose.position)
                .is_none_or(|s| s >= START_CLEARANCE);
            if clear {
                return Ok(StartDraw { pose, redraws });
            }
        }
        Err(Error::InvalidSetting {
            field: "start",
            reason: format!(
                "no start {START_CLEARANCE} m clear of the object in {MAX_REDRAWS} draws"
            ),
        })
    }
}

fn encode(dimension: usize, pose: &Pose3) -> Result<Vec<f64>> {
    if dimension == 2 {
        System::Cartesian.encode2(&planar(pose))
    } else {
        System::Cartesian.encode3(pose)
    }
}

fn decode(dimension: usize, point: &[f64]) -> Result<Pose3> {
    if dimension == 2 {
        let p: Pose2 = System::Cartesian.decode2(point)?;
        Ok(Pose3 {
            position: Vector3::new(p.position.x, p.position.y, 0.0),
            orientation: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p.heading),
        })
    } else {
        System::Cartesian.decode3(point)
    }
}

/// `world_T_object = home start^-1`: the object's pose in the world that puts the end effector's
/// `home` pose (world frame) at `start` (object frame).
pub fn place_object(home: &Pose3, start: &Pose3) -> Pose3 {
    home.compose(&start.inverse())
}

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
//! Where the object stands and where the robot starts is the [`Placement`]:
//! - [`Placement::Upright`] (the default; the paper's simulation in a physical scene): the
//!   object stands upright (object `z` = world `z`) at a uniform position in [`PLACEMENT_BOX`]
//!   (Panda base frame; planar skills in `z = 0`), turned about z so that the side the drawn
//!   start lies on faces the robot's home pose (`facing_yaw`) plus `U(-0.3, 0.3)` rad, and
//!   the robot starts at the inverse kinematics solution of
//!   `world_T_object start` (damped least squares from home, [`inverse_kinematics`]). A draw
//!   (start and placement) whose start, or any of whose demonstrated end poses (from the start
//!   configuration or from home; a parallel gripper turned by pi about its approach axis
//!   counts as the same grasp), is out of reach is drawn again, and the redraws are counted
//!   ([`TrialStart::placement_redraws`]).
//! - [`Placement::Home`] (the earlier convention): the robot starts at home and the object is
//!   placed at `world_T_object = FK(q_home) start^-1`, so that the home pose is the drawn start.
//!   The object's axis then tilts with the demonstrations' start (on the chips can nearly
//!   horizontal) and it may stand out of reach.
//!
//! DESIGN words the upright yaw as "the yaw of `FK(q_home) start^-1`". Where the demonstrations
//! start beside the object with the gripper horizontal (the cracker box, the Rubik's cube, the
//! pitcher), that placement tilts the object by 90 degrees and its yaw is unrelated to which
//! side faces the robot: no upright placement in 10,000 draws put those starts in reach. The
//! facing yaw is the same where the home placement is upright, and falls back to it where
//! the start lies on the object's axis.
//! - [`Placement::Workspace`] (the paper's real-robot protocol, Sec. 5.4): the robot starts at
//!   home; the object stands upright at a uniform position in the box with a uniform yaw, and
//!   the start is the home pose in the object frame, whatever the demonstrations. A draw whose
//!   start is within [`START_CLEARANCE`] of the object or whose end poses are out of reach is
//!   drawn again.
//!
//! The recorded start is `FK(q_start)` in the object frame, exactly.

use crate::error::{Error, Result, SettingsError};
use std::str::FromStr;

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::control::{IkSettings, frame_pose, inverse_kinematics};
use crate::coords::{Dimension, Pose3, System};
use crate::manifold::{KnownManifold, Manifold};
use crate::object::Shape;
use crate::rng::Rng;
use crate::robot::Chain;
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
    dimension: Dimension,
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
                path: None,
                field: "start_covariance".into(),
                reason: format!("must be {d} x {d}, got {} x {}", cov.nrows(), cov.ncols()),
            });
        }
        // Position coordinates first, then the rotation's: 3 + 3 in 3-D, 2 + 1 planar.
        let positions = if dimension.is_planar() { 2 } else { 3 };
        let rotation_coordinate_sd = if dimension.is_planar() {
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
        Err(SettingsError::Invalid {
            field: "start",
            reason: format!(
                "no start {START_CLEARANCE} m clear of the object in {MAX_REDRAWS} draws"
            ),
        }
        .into())
    }
}

fn encode(dimension: Dimension, pose: &Pose3) -> Result<Vec<f64>> {
    if dimension.is_planar() {
        System::Cartesian.encode2(&planar(pose))
    } else {
        System::Cartesian.encode3(pose)
    }
}

fn decode(dimension: Dimension, point: &[f64]) -> Result<Pose3> {
    System::Cartesian.decode_lifted(dimension, point)
}

/// `world_T_object = home start^-1`: the object's pose in the world that puts the end effector's
/// `home` pose (world frame) at `start` (object frame).
pub fn place_object(home: &Pose3, start: &Pose3) -> Pose3 {
    home.compose(&start.inverse())
}

/// The box objects are placed in by [`Placement::Upright`] and [`Placement::Workspace`]:
/// `[lo, hi]` of x, y and z in metres, the robot's base frame (planar skills: z = 0).
pub const PLACEMENT_BOX: [[f64; 2]; 3] = [[0.35, 0.65], [-0.3, 0.3], [0.0, 0.3]];
/// The spread of [`Placement::Upright`]'s yaw about the home placement's, rad (uniform, +-).
pub const PLACEMENT_YAW_SPREAD: f64 = 0.3;

/// Where a trial's object stands and where the robot starts (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// Upright in reach, the robot at the IK solution of the drawn start. The default.
    #[default]
    Upright,
    /// The robot at home, the object at `FK(q_home) start^-1`.
    Home,
    /// The robot at home, the object upright anywhere in the box with any yaw.
    Workspace,
}

impl Placement {
    /// `upright`, `home` or `workspace`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Upright => "upright",
            Self::Home => "home",
            Self::Workspace => "workspace",
        }
    }
}

impl std::fmt::Display for Placement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Placement {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "upright" => Ok(Self::Upright),
            "home" => Ok(Self::Home),
            "workspace" => Ok(Self::Workspace),
            _ => Err(SettingsError::Invalid {
                field: "placement",
                reason: format!("`{s}` is not `upright`, `home` or `workspace`"),
            }
            .into()),
        }
    }
}

/// Where a trial starts: the object's pose, the robot's first configuration and the start in
/// the object frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialStart {
    /// The start in the object frame, `FK(q)` exactly, with the start draw's redraws.
    pub start: StartDraw,
    /// The object's pose in the world.
    pub world_t_object: Pose3,
    /// The robot's first configuration.
    pub q: Vec<f64>,
    /// Placements drawn again because the start or an end pose was out of reach (or, for
    /// [`Placement::Workspace`], the start too close to the object).
    pub placement_redraws: usize,
}

/// The rotation about `z` nearest to `q` (the twist of its swing-twist decomposition about z):
/// `psi = atan2(R_10 - R_01, R_00 + R_11)`, the maximiser of `tr(R_z(psi)^T R)`.
pub fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    let r = q.to_rotation_matrix();
    let r = r.matrix();
    (r[(1, 0)] - r[(0, 1)]).atan2(r[(0, 0)] + r[(1, 1)])
}

/// Draws a trial's start and placement (module docs) from `rng`: `sampler` draws the start,
/// `home` is the robot's home configuration, `end_poses` the demonstrated final poses (object
/// frame) that must be in reach. Errors after [`MAX_REDRAWS`] placements out of reach.
pub fn place_trial(
    placement: Placement,
    sampler: &StartSampler,
    end_poses: &[Pose3],
    chain: &Chain,
    home: &[f64],
    rng: &mut Rng,
) -> Result<TrialStart> {
    let home_pose = frame_pose(chain, home);
    let planar = sampler.dimension.is_planar();
    match placement {
        Placement::Home => {
            let start = sampler.draw(rng)?;
            let wo = place_object(&home_pose, &start.pose);
            Ok(TrialStart {
                start: StartDraw {
                    pose: wo.inverse().compose(&home_pose),
                    redraws: start.redraws,
                },
                world_t_object: wo,
                q: home.to_vec(),
                placement_redraws: 0,
            })
        }
        Placement::Upright => {
            for redraws in 0..=MAX_REDRAWS {
                let start = sampler.draw(rng)?;
                let home_yaw = yaw_of(&place_object(&home_pose, &start.pose).orientation);
                let position = in_box(rng, planar);
                let yaw = facing_yaw(&position, &start.pose, &home_pose).unwrap_or(home_yaw)
                    + rng.uniform(-PLACEMENT_YAW_SPREAD, PLACEMENT_YAW_SPREAD);
                let wo = upright_at(position, yaw);
                let Some(q) = reach(chain, &wo.compose(&start.pose), home) else {
                    continue;
                };
                if !ends_in_reach(chain, &wo, end_poses, &[&q, home]) {
                    continue;
                }
                let pose = wo.inverse().compose(&frame_pose(chain, &q));
                return Ok(TrialStart {
                    start: StartDraw {
                        pose,
                        redraws: start.redraws,
                    },
                    world_t_object: wo,
                    q,
                    placement_redraws: redraws,
                });
            }
            Err(out_of_reach(placement))
        }
        Placement::Workspace => {
            for redraws in 0..=MAX_REDRAWS {
                let position = in_box(rng, planar);
                let yaw = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
                let wo = upright_at(position, yaw);
                let pose = wo.inverse().compose(&home_pose);
                let clear = sampler
                    .shape
                    .signed_distance(&pose.position)
                    .is_none_or(|s| s >= START_CLEARANCE);
                if !clear || !ends_in_reach(chain, &wo, end_poses, &[home]) {
                    continue;
                }
                return Ok(TrialStart {
                    start: StartDraw { pose, redraws: 0 },
                    world_t_object: wo,
                    q: home.to_vec(),
                    placement_redraws: redraws,
                });
            }
            Err(out_of_reach(placement))
        }
    }
}

fn out_of_reach(placement: Placement) -> Error {
    SettingsError::Invalid {
        field: "placement",
        reason: format!(
            "no `{placement}` placement in reach in {MAX_REDRAWS} draws (box {PLACEMENT_BOX:?} m)"
        ),
    }
    .into()
}

/// A position uniform in [`PLACEMENT_BOX`] (z = 0 when `planar`).
fn in_box(rng: &mut Rng, planar: bool) -> Vector3<f64> {
    let [x, y, z] = PLACEMENT_BOX;
    Vector3::new(
        rng.uniform(x[0], x[1]),
        rng.uniform(y[0], y[1]),
        if planar { 0.0 } else { rng.uniform(z[0], z[1]) },
    )
}

/// The object upright at `position` turned by `yaw` about z.
fn upright_at(position: Vector3<f64>, yaw: f64) -> Pose3 {
    Pose3 {
        position,
        orientation: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    }
}

/// The yaw that turns the start's horizontal direction from the object's axis towards the
/// robot's home pose (horizontally, from the object at `position`): the object faces the robot
/// with the side the demonstrations start from, as the home placement faces it. `None` where
/// the start or the home pose is within 1 cm of the object's vertical axis (the direction is
/// undefined).
fn facing_yaw(position: &Vector3<f64>, start: &Pose3, home: &Pose3) -> Option<f64> {
    let (sx, sy) = (start.position.x, start.position.y);
    let (hx, hy) = (home.position.x - position.x, home.position.y - position.y);
    (sx.hypot(sy) > 0.01 && hx.hypot(hy) > 0.01).then(|| hy.atan2(hx) - sy.atan2(sx))
}

/// The configuration that reaches `target` (world) from `from`, if any.
fn reach(chain: &Chain, target: &Pose3, from: &[f64]) -> Option<Vec<f64>> {
    let ik = inverse_kinematics(chain, target, from, &IkSettings::default());
    ik.converged().then_some(ik.q)
}

/// Whether every demonstrated end pose, placed by `wo`, is in reach: the inverse kinematics
/// converges from one of the configurations `from` (the start's, then home: damped least
/// squares is local, and a pose it misses from one side it may reach from the other), for the
/// pose or the same grasp turned by pi about the gripper's approach axis z.
fn ends_in_reach(chain: &Chain, wo: &Pose3, end_poses: &[Pose3], from: &[&[f64]]) -> bool {
    let flip = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    end_poses.iter().all(|g| {
        let world = wo.compose(g);
        let flipped = Pose3 {
            position: world.position,
            orientation: world.orientation * flip,
        };
        from.iter()
            .any(|q| reach(chain, &world, q).is_some() || reach(chain, &flipped, q).is_some())
    })
}

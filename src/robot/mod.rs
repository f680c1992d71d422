//! Kinematic chains from URDF: forward kinematics of any link, the geometric Jacobian, joint
//! limits; and the built-in Franka Emika Panda.
//!
//! A link's pose is the product of the joint transforms on the path from the root:
//! `T = prod_i T_origin,i M_i(q_i)`, with `M_i` a rotation by `q_i` about the joint axis
//! (revolute, continuous), a translation by `q_i` along it (prismatic) or the identity (fixed).
//! URDF `rpy` origins are `R = R_z(yaw) R_y(pitch) R_x(roll)`. Mimic joints are treated as fixed
//! at 0 and contribute no column; floating, planar and spherical joints are not supported.
//!
//! The geometric Jacobian `J` (6 x n, linear rows first, world-aligned axes, at the frame's
//! origin) maps joint velocities to the frame's linear and angular velocity: for a revolute
//! joint with world axis `z_i` through `o_i`, the column is `[z_i x (p - o_i); z_i]`, for a
//! prismatic one `[z_i; 0]` (pinocchio's `LOCAL_WORLD_ALIGNED`).

mod chain;
mod urdf;

pub use chain::{Chain, FrameState};

use std::collections::BTreeMap;
use std::ops::Range;

use nalgebra::{Matrix3, Unit, Vector3};

use crate::error::Result;

/// The built-in Panda's URDF (kinematics only), embedded in the binary.
pub const PANDA_URDF: &str = include_str!("panda.urdf");

/// The built-in 3-DoF planar arm for the planar datasets: revolute joints about z with links of
/// 0.4, 0.3 and 0.15 m (shoulder to elbow, elbow to wrist, wrist to the tool frame `planar_tcp`),
/// limits +-2.9 rad.
pub const PLANAR_ARM_URDF: &str = include_str!("planar_arm.urdf");

/// The planar arm's home configuration `(0, pi/2, -pi/2)` (rad): an L-shaped arm with the tool at
/// (0.55, 0.3) m pointing along x (the elbow at (0.4, 0), the wrist at (0.4, 0.3)): its null-space
/// attractor and start.
pub const PLANAR_HOME: [f64; 3] = [
    0.0,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
];

/// The Panda's home configuration `(0, -pi/4, 0, -3 pi/4, 0, pi/2, pi/4)`, the null-space
/// attractor of the impedance controller and the trials' start.
pub const PANDA_HOME: [f64; 7] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// The built-in Panda's default frame: the fingertip centre.
pub const PANDA_TCP: &str = "panda_hand_tcp";

/// The built-in planar arm's tool frame.
pub const PLANAR_TCP: &str = "planar_tcp";

/// The kind of a joint and its axis (a unit vector in the joint frame), as openrr's `k` has
/// them: a revolute joint is rotational with limits, a continuous one rotational without.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// Rotation by `q` (rad) about the axis.
    Rotational {
        /// The unit axis, joint frame.
        axis: Unit<Vector3<f64>>,
    },
    /// Translation by `q` (m) along the axis.
    Linear {
        /// The unit axis, joint frame.
        axis: Unit<Vector3<f64>>,
    },
    /// No motion (also used for mimic joints).
    Fixed,
}

impl JointKind {
    /// The axis of a movable joint.
    pub fn axis(&self) -> Option<Unit<Vector3<f64>>> {
        match *self {
            Self::Rotational { axis } | Self::Linear { axis } => Some(axis),
            Self::Fixed => None,
        }
    }
}

/// A joint as read from the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name.
    pub name: String,
    /// Kind, with its axis.
    pub kind: JointKind,
    /// Parent link.
    pub parent: String,
    /// Child link.
    pub child: String,
    /// Rotation of the joint origin in the parent link.
    pub origin_rotation: Matrix3<f64>,
    /// Translation of the joint origin in the parent link.
    pub origin_translation: Vector3<f64>,
    /// The range of `q` (rad or m); `None` for a continuous (or fixed) joint.
    pub limits: Option<Range<f64>>,
    /// Velocity limit (rad/s or m/s), as given.
    pub velocity: f64,
    /// Whether the URDF marks it as mimicking another joint (then it is treated as fixed).
    pub mimic: bool,
}

impl Joint {
    /// The URDF type it was read as: `revolute`, `continuous`, `prismatic` or `fixed` (a
    /// mimic joint is `fixed`).
    pub fn urdf_type(&self) -> &'static str {
        match (&self.kind, &self.limits) {
            (JointKind::Rotational { .. }, Some(_)) => "revolute",
            (JointKind::Rotational { .. }, None) => "continuous",
            (JointKind::Linear { .. }, _) => "prismatic",
            (JointKind::Fixed, _) => "fixed",
        }
    }

    /// `(lower, upper)` for numeric code: the limits, or `(-inf, inf)` without.
    pub fn bounds(&self) -> (f64, f64) {
        self.limits
            .as_ref()
            .map_or((f64::NEG_INFINITY, f64::INFINITY), |r| (r.start, r.end))
    }

    /// `q` clamped into the limits (unchanged without).
    pub fn clamp(&self, q: f64) -> f64 {
        let (lo, hi) = self.bounds();
        q.clamp(lo, hi)
    }

    /// Whether `q` is finite and within the limits (ends included).
    pub fn admits(&self, q: f64) -> bool {
        let (lo, hi) = self.bounds();
        q.is_finite() && q >= lo && q <= hi
    }

    /// The speed limit `|qdot| <= v` (rad/s or m/s): the URDF's `velocity`, or `None` where
    /// it is not positive (URDF leaves it 0 when unknown).
    pub fn speed_limit(&self) -> Option<f64> {
        (self.velocity.is_finite() && self.velocity > 0.0).then_some(self.velocity)
    }
}

/// A robot: its links and joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// The URDF's robot name.
    pub name: String,
    /// The URDF text it was read from (stored with recordings).
    pub urdf: String,
    /// Joints in file order.
    pub joints: Vec<Joint>,
    /// Links in file order.
    pub links: Vec<String>,
    /// The root link.
    pub root: String,
    parent_joint: BTreeMap<String, usize>,
}

impl Robot {
    /// The built-in Panda.
    pub fn panda() -> Result<Self> {
        Self::from_urdf_str(PANDA_URDF, "built-in panda.urdf")
    }

    /// The built-in 3-DoF planar arm ([`PLANAR_ARM_URDF`]).
    pub fn planar_arm() -> Result<Self> {
        Self::from_urdf_str(PLANAR_ARM_URDF, "built-in planar_arm.urdf")
    }

    /// The frame used when none is named: `panda_hand_tcp` where it exists, otherwise the link
    /// with the most movable joints on its path from the root (ties to the first in the file).
    pub fn default_frame(&self) -> &str {
        for tcp in [PANDA_TCP, PLANAR_TCP] {
            if self.links.iter().any(|l| l == tcp) {
                return tcp;
            }
        }
        let mut best = (0, self.root.as_str());
        for l in &self.links {
            let n = self
                .path(l)
                .map(|p| {
                    p.iter()
                        .filter(|j| self.joints[**j].kind != JointKind::Fixed)
                        .count()
                })
                .unwrap_or(0);
            if n > best.0 {
                best = (n, l.as_str());
            }
        }
        best.1
    }
}

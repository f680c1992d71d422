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

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Matrix3, Matrix6xX, Rotation3, UnitQuaternion, Vector3};

use crate::error::{Error, Result};

/// The built-in Panda's URDF (kinematics only), embedded in the binary.
pub const PANDA_URDF: &str = include_str!("panda.urdf");

/// The built-in 3-DoF planar arm for the planar datasets: revolute joints about z with links of
/// 0.4, 0.3 and 0.15 m (shoulder to elbow, elbow to wrist, wrist to the tool frame `planar_tcp`),
/// limits +-2.9 rad.
pub const PLANAR_ARM_URDF: &str = include_str!("planar_arm.urdf");

/// The planar arm's home configuration `(0, pi/2, -pi/2)` (rad): an L-shaped arm with the tool at
/// (0.15, 0.4) m pointing along x: its null-space attractor and start.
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

/// The kind of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Rotation about the axis, within limits.
    Revolute,
    /// Rotation about the axis, unlimited.
    Continuous,
    /// Translation along the axis.
    Prismatic,
    /// No motion (also used for mimic joints).
    Fixed,
}

/// A joint as read from the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name.
    pub name: String,
    /// Kind.
    pub kind: JointKind,
    /// Parent link.
    pub parent: String,
    /// Child link.
    pub child: String,
    /// Rotation of the joint origin in the parent link.
    pub origin_rotation: Matrix3<f64>,
    /// Translation of the joint origin in the parent link.
    pub origin_translation: Vector3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Lower limit (rad or m); `-inf` when unlimited.
    pub lower: f64,
    /// Upper limit; `inf` when unlimited.
    pub upper: f64,
    /// Velocity limit (rad/s or m/s), as given.
    pub velocity: f64,
    /// Whether the URDF marks it as mimicking another joint (then it is treated as fixed).
    pub mimic: bool,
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

fn rpy_matrix(rpy: [f64; 3]) -> Matrix3<f64> {
    *Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).matrix()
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

    /// Reads a URDF file.
    pub fn from_urdf_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_urdf_str(&text, &path.display().to_string())
    }

    /// Parses URDF text; `source` names it in errors.
    pub fn from_urdf_str(text: &str, source: &str) -> Result<Self> {
        let bad = |reason: String| Error::UnsupportedRobot {
            file: source.to_string(),
            reason,
        };
        let urdf = urdf_rs::read_from_string(text).map_err(|e| Error::Urdf {
            file: source.to_string(),
            source: e,
        })?;
        let links: Vec<String> = urdf.links.iter().map(|l| l.name.clone()).collect();
        let mut joints = Vec::with_capacity(urdf.joints.len());
        let mut parent_joint = BTreeMap::new();
        for (i, j) in urdf.joints.iter().enumerate() {
            use urdf_rs::JointType as T;
            let mimic = j.mimic.is_some();
            let kind = match (&j.joint_type, mimic) {
                (_, true) | (T::Fixed, _) => JointKind::Fixed,
                (T::Revolute, _) => JointKind::Revolute,
                (T::Continuous, _) => JointKind::Continuous,
                (T::Prismatic, _) => JointKind::Prismatic,
                (other, _) => {
                    return Err(bad(format!(
                        "joint `{}`: type {other:?} is not supported",
                        j.name
                    )));
                }
            };
            let axis = Vector3::from(j.axis.xyz.0);
            let origin_finite = j
                .origin
                .xyz
                .0
                .iter()
                .chain(&j.origin.rpy.0)
                .all(|v| v.is_finite());
            let other_nan = j
                .axis
                .xyz
                .0
                .iter()
                .chain([&j.limit.lower, &j.limit.upper, &j.limit.velocity])
                .any(|v| v.is_nan());
            if !origin_finite || other_nan {
                return Err(bad(format!(
                    "joint `{}`: an origin, axis or limit that is not a finite number",
                    j.name
                )));
            }
            let norm = axis.norm();
            if kind != JointKind::Fixed && !(norm.is_finite() && norm > 1e-12) {
                return Err(bad(format!("joint `{}`: zero axis", j.name)));
            }
            let (lower, upper) = match kind {
                JointKind::Revolute | JointKind::Prismatic => (j.limit.lower, j.limit.upper),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            if lower > upper {
                return Err(bad(format!(
                    "joint `{}`: lower limit {lower} above upper limit {upper}",
                    j.name
                )));
            }
            if parent_joint.insert(j.child.link.clone(), i).is_some() {
                return Err(bad(format!(
                    "link `{}` has two parent joints",
                    j.child.link
                )));
            }
            for l in [&j.parent.link, &j.child.link] {
                if !links.contains(l) {
                    return Err(bad(format!("joint `{}` names unknown link `{l}`", j.name)));
                }
            }
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                origin_rotation: rpy_matrix(j.origin.rpy.0),
                origin_translation: Vector3::from(j.origin.xyz.0),
                axis: if norm > 0.0 { axis / norm } else { axis },
                lower,
                upper,
                velocity: j.limit.velocity,
                mimic,
            });
        }
        let roots: Vec<&String> = links
            .iter()
            .filter(|l| !parent_joint.contains_key(*l))
            .collect();
        let root = match roots.as_slice() {
            [r] => (*r).clone(),
            [] => return Err(bad("no root link (the joints form a cycle)".into())),
            many => {
                return Err(bad(format!(
                    "several root links: {}",
                    many.iter()
                        .map(|s| s.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        };
        // Every link must reach the root: a cycle beside the tree would leave some without.
        for start in &links {
            let mut link = start;
            let mut steps = 0;
            while let Some(&j) = parent_joint.get(link) {
                steps += 1;
                if steps > joints.len() {
                    return Err(bad(format!(
                        "the joints form a cycle through link `{start}`"
                    )));
                }
                link = &joints[j].parent;
            }
        }
        Ok(Self {
            name: urdf.name,
            urdf: text.to_string(),
            joints,
            links,
            root,
            parent_joint,
        })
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

    /// Joint indices from the root to `frame`.
    fn path(&self, frame: &str) -> Result<Vec<usize>> {
        if !self.links.iter().any(|l| l == frame) {
            return Err(Error::UnknownFrame {
                frame: frame.to_string(),
                known: self.links.join(", "),
            });
        }
        let mut path = Vec::new();
        let mut link = frame;
        while let Some(&j) = self.parent_joint.get(link) {
            path.push(j);
            link = &self.joints[j].parent;
        }
        path.reverse();
        Ok(path)
    }

    /// The serial chain from the root to `frame`.
    pub fn chain(&self, frame: &str) -> Result<Chain> {
        let path = self.path(frame)?;
        let mut steps = Vec::new();
        // Fixed joints are folded into the next movable joint's origin (or the tip offset).
        let mut rot = Matrix3::identity();
        let mut trans = Vector3::zeros();
        let mut joints = Vec::new();
        for j in path {
            let joint = &self.joints[j];
            trans += rot * joint.origin_translation;
            rot *= joint.origin_rotation;
            if joint.kind != JointKind::Fixed {
                let z = Vector3::z();
                steps.push(Step {
                    rotation: rot,
                    identity: rot == Matrix3::identity(),
                    translation: trans,
                    axis: joint.axis,
                    z_sign: if joint.axis == z {
                        Some(1.0)
                    } else if joint.axis == -z {
                        Some(-1.0)
                    } else {
                        None
                    },
                    prismatic: joint.kind == JointKind::Prismatic,
                });
                joints.push(joint.clone());
                rot = Matrix3::identity();
                trans = Vector3::zeros();
            }
        }
        Ok(Chain {
            frame: frame.to_string(),
            joints,
            steps,
            tip_rotation: rot,
            tip_translation: trans,
        })
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Step {
    rotation: Matrix3<f64>,
    /// `rotation` is the identity (the product is skipped).
    identity: bool,
    translation: Vector3<f64>,
    axis: Vector3<f64>,
    /// `Some(1)` or `Some(-1)` for an axis `+z` or `-z` (the common case: the Panda's and the
    /// planar arm's joints), whose rotation touches two columns only.
    z_sign: Option<f64>,
    prismatic: bool,
}

/// A serial chain from the root link to a frame, over its movable joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// The frame at the end.
    pub frame: String,
    /// The movable joints, root first: the order of `q`.
    pub joints: Vec<Joint>,
    steps: Vec<Step>,
    tip_rotation: Matrix3<f64>,
    tip_translation: Vector3<f64>,
}

/// The pose of a frame, and optionally its Jacobian.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameState {
    /// Position of the frame's origin in the root frame.
    pub position: Vector3<f64>,
    /// Rotation `root_R_frame` (`p_root = R p_frame + position`).
    pub rotation: Matrix3<f64>,
    /// The 6 x n geometric Jacobian (linear rows first, world-aligned).
    pub jacobian: Option<Matrix6xX<f64>>,
}

impl FrameState {
    /// The rotation as a unit quaternion with `w >= 0` (Shepperd's direct conversion; the
    /// product of the chain's exact rotations is orthonormal to rounding, so no iterative
    /// re-orthonormalisation is needed).
    pub fn orientation(&self) -> UnitQuaternion<f64> {
        let q = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
            self.rotation,
        ));
        if q.w < 0.0 {
            UnitQuaternion::new_unchecked(-q.into_inner())
        } else {
            q
        }
    }
}

/// Rodrigues: the rotation by `angle` about the unit `axis`,
/// `R = I + sin(angle) [a]x + (1 - cos(angle)) [a]x^2`.
fn axis_rotation(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let k = axis.cross_matrix();
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

impl Chain {
    /// Number of movable joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The joint names in the order of `q`.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Checks that `q` has one finite value per joint, each within its limits.
    pub fn check(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(Error::JointCount {
                expected: self.dof(),
                got: q.len(),
                joints: self.joint_names().join(", "),
            });
        }
        for (j, &v) in self.joints.iter().zip(q) {
            if !v.is_finite() || v < j.lower || v > j.upper {
                return Err(Error::JointOutOfLimit {
                    joint: j.name.clone(),
                    q: v,
                    lo: j.lower,
                    hi: j.upper,
                });
            }
        }
        Ok(())
    }

    /// Forward kinematics, with the Jacobian when `jacobian` is set, after [`Chain::check`].
    pub fn forward(&self, q: &[f64], jacobian: bool) -> Result<FrameState> {
        self.check(q)?;
        Ok(self.forward_unchecked(q, jacobian))
    }

    /// Forward kinematics without checking `q` (it must have [`Chain::dof`] values).
    pub fn forward_unchecked(&self, q: &[f64], jacobian: bool) -> FrameState {
        let mut jac = jacobian.then(|| Matrix6xX::zeros(self.dof()));
        let (position, rotation) = self.forward_into(q, jac.as_mut());
        FrameState {
            position,
            rotation,
            jacobian: jac,
        }
    }

    /// [`Chain::forward_unchecked`] into a caller's Jacobian buffer (`6 x dof`; every entry is
    /// written): the frame's position and rotation.
    pub fn forward_into(
        &self,
        q: &[f64],
        mut jac: Option<&mut Matrix6xX<f64>>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let mut rot = Matrix3::identity();
        let mut pos = Vector3::zeros();
        // While walking the chain, column i holds joint i's world origin (rows 0-2) and world
        // axis (rows 3-5); the linear rows are completed once the frame's position is known.
        for (i, (step, &qi)) in self.steps.iter().zip(q).enumerate() {
            pos += rot * step.translation;
            if !step.identity {
                rot *= step.rotation;
            }
            if let Some(jac) = jac.as_mut() {
                jac.fixed_view_mut::<3, 1>(0, i).copy_from(&pos);
                jac.fixed_view_mut::<3, 1>(3, i)
                    .copy_from(&(rot * step.axis));
            }
            if step.prismatic {
                pos += rot * step.axis * qi;
            } else if let Some(sign) = step.z_sign {
                // R Rz(a): column 0 becomes c R_0 + s R_1, column 1 becomes c R_1 - s R_0.
                let (s, c) = (sign * qi).sin_cos();
                let (c0, c1) = (rot.column(0).into_owned(), rot.column(1).into_owned());
                rot.set_column(0, &(c0 * c + c1 * s));
                rot.set_column(1, &(c1 * c - c0 * s));
            } else {
                rot *= axis_rotation(&step.axis, qi);
            }
        }
        pos += rot * self.tip_translation;
        rot *= self.tip_rotation;
        if let Some(jac) = jac.as_mut() {
            for (i, step) in self.steps.iter().enumerate() {
                let z: Vector3<f64> = jac.fixed_view::<3, 1>(3, i).into_owned();
                if step.prismatic {
                    jac.fixed_view_mut::<3, 1>(0, i).copy_from(&z);
                    jac.fixed_view_mut::<3, 1>(3, i).fill(0.0);
                } else {
                    let o: Vector3<f64> = jac.fixed_view::<3, 1>(0, i).into_owned();
                    jac.fixed_view_mut::<3, 1>(0, i)
                        .copy_from(&z.cross(&(pos - o)));
                }
            }
        }
        (pos, rot)
    }
}

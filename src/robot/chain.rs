//! A serial chain from the root to a frame: forward kinematics and the geometric Jacobian
//! (module docs of [`super`]).

use crate::error::{Result, RobotError};
use nalgebra::{Matrix3, Matrix6xX, UnitQuaternion, Vector3};

use super::{Joint, JointKind, Robot};

impl Robot {
    /// Joint indices from the root to `frame`.
    pub(super) fn path(&self, frame: &str) -> Result<Vec<usize>> {
        if !self.links.iter().any(|l| l == frame) {
            return Err(RobotError::UnknownFrame {
                frame: frame.to_string(),
                known: self.links.join(", "),
            }
            .into());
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
            if let Some(axis) = joint.kind.axis() {
                let axis = axis.into_inner();
                let z = Vector3::z();
                steps.push(Step {
                    rotation: rot,
                    identity: rot == Matrix3::identity(),
                    translation: trans,
                    axis,
                    z_sign: if axis == z {
                        Some(1.0)
                    } else if axis == -z {
                        Some(-1.0)
                    } else {
                        None
                    },
                    prismatic: matches!(joint.kind, JointKind::Linear { .. }),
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

    /// The largest factor `s` in `(0, 1]` that brings the joint velocities `qdot` within the
    /// joints' speed limits: `s = min(1, min_j v_j / |qdot_j|)` over the joints with a limit
    /// ([`Joint::speed_limit`]). Scaling every joint by the same `s` keeps the direction of the
    /// motion, so the end effector stays on its path and only slows down.
    pub fn speed_scale(&self, qdot: impl IntoIterator<Item = f64>) -> f64 {
        self.joints
            .iter()
            .zip(qdot)
            .filter_map(|(j, v)| j.speed_limit().map(|limit| limit / v.abs()))
            .fold(1.0, f64::min)
    }

    /// Checks that `q` has one finite value per joint, each within its limits.
    pub fn check(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(RobotError::JointCount {
                expected: self.dof(),
                got: q.len(),
                joints: self.joint_names().join(", "),
            }
            .into());
        }
        for (j, &v) in self.joints.iter().zip(q) {
            if !j.admits(v) {
                let (lo, hi) = j.bounds();
                return Err(RobotError::JointOutOfLimit {
                    joint: j.name.clone(),
                    q: v,
                    lo,
                    hi,
                }
                .into());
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

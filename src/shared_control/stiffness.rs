//! The guides' stiffness, probed by displacing the arm from the reference.

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use super::{GuideObject, GuideSettings};
use crate::control::pose_error;
use crate::coords::Pose3;
use crate::error::Result;
use crate::object::Shape;

/// A direction the guide's stiffness is probed along, from the object's geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(into = "&'static str")]
pub enum Direction {
    /// Away from the axis (cylinder) or the centre (sphere).
    Radial,
    /// Round a cylinder's axis.
    Circumferential,
    /// Along a cylinder's axis.
    Axial,
    /// The first tangent of a sphere (horizontal unless near a pole).
    Tangential1,
    /// The second tangent of a sphere, `radial x tangential-1`.
    Tangential2,
    /// The object frame's x axis (other primitives).
    X,
    /// Its y axis.
    Y,
    /// Its z axis.
    Z,
}

impl Direction {
    /// The name in tables and JSON: `radial`, `circumferential`, `axial`, `tangential-1`,
    /// `tangential-2`, `x`, `y`, `z`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Radial => "radial",
            Self::Circumferential => "circumferential",
            Self::Axial => "axial",
            Self::Tangential1 => "tangential-1",
            Self::Tangential2 => "tangential-2",
            Self::X => "x",
            Self::Y => "y",
            Self::Z => "z",
        }
    }
}

impl From<Direction> for &'static str {
    fn from(d: Direction) -> Self {
        d.name()
    }
}

impl std::fmt::Display for Direction {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The guide's stiffness along a direction: the restoring force per cm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stiffness {
    /// The skill.
    pub object: String,
    /// The estimated phase held during the probe.
    pub phase: f64,
    /// Radial, circumferential and axial (cylinder), radial and two tangents (sphere), or the
    /// object's axes.
    pub direction: Direction,
    /// `-u . (F(x + h u) - F(x - h u)) / 2h` with `h` = 1 cm, N/cm.
    pub newton_per_cm: f64,
    /// The unit direction `u`, object frame.
    pub axis: [f64; 3],
    /// The reference position `x` probed, object frame.
    pub at: [f64; 3],
}

/// The guide's stiffness at phase `phase` of `object`'s reference: the arm is put on the
/// reference pose `x` (object frame), displaced by 1 cm either way along each direction of the
/// object's geometry, and the force the guide commands there at rest (`Kp` times the command's
/// offset, the phase held, `lookahead` ahead) is differenced: `-u . (F(x + h u) - F(x - h u)) /
/// 2h`. Also returns, for a cylinder, the angle (degrees, horizontal) between the gripper's
/// approach axis and the direction to the axis once the arm, turned 30 degrees round the axis
/// with its orientation unchanged and held there, has let its orientation follow the command for
/// 10 s (`None` for other primitives).
pub fn probe_stiffness(
    object: &GuideObject<'_>,
    phase: f64,
    settings: &GuideSettings,
) -> Result<(Vec<Stiffness>, Option<f64>)> {
    let track = object.lqr.track();
    let x0 = track.knot_pose(&track.at(phase))?;
    let s = (phase + settings.lookahead).min(1.0);
    let kp = settings.trial.impedance.stiffness;
    let force = |x: &Pose3| -> Result<Vector3<f64>> {
        let c = object.lqr.command(x, s)?;
        let e = pose_error(&c.pose, x);
        Ok(Vector3::new(kp[0] * e[0], kp[1] * e[1], kp[2] * e[2]))
    };
    let p = x0.position;
    let horizontal = Vector3::new(p.x, p.y, 0.0);
    let radial3 = p.norm();
    let dirs: Vec<(Direction, Vector3<f64>)> = match object.shape {
        Shape::Cylinder { .. } if horizontal.norm() > 1e-6 => {
            let r = horizontal / horizontal.norm();
            vec![
                (Direction::Radial, r),
                (Direction::Circumferential, Vector3::z().cross(&r)),
                (Direction::Axial, Vector3::z()),
            ]
        }
        Shape::Sphere { .. } if radial3 > 1e-6 => {
            let r = p / radial3;
            let a = if r.z.abs() < 0.9 {
                Vector3::z()
            } else {
                Vector3::x()
            };
            let t1 = a.cross(&r).normalize();
            let t2 = r.cross(&t1);
            vec![
                (Direction::Radial, r),
                (Direction::Tangential1, t1),
                (Direction::Tangential2, t2),
            ]
        }
        _ => vec![
            (Direction::X, Vector3::x()),
            (Direction::Y, Vector3::y()),
            (Direction::Z, Vector3::z()),
        ],
    };
    let h = 0.01;
    let mut out = Vec::new();
    for (name, u) in dirs {
        let moved = |sign: f64| Pose3 {
            position: p + u * (sign * h),
            orientation: x0.orientation,
        };
        let df = force(&moved(1.0))? - force(&moved(-1.0))?;
        out.push(Stiffness {
            object: object.skill.name.clone(),
            phase,
            direction: name,
            // Per cm: the difference spans 2 cm.
            newton_per_cm: -u.dot(&df) / 2.0,
            axis: [u.x, u.y, u.z],
            at: [p.x, p.y, p.z],
        });
    }
    let pointing = match object.shape {
        Shape::Cylinder { .. } if horizontal.norm() > 1e-6 => {
            let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians());
            let x = Pose3 {
                position: turn * p,
                orientation: x0.orientation,
            };
            // Held there (the operator applies no torque): the orientation follows the
            // command until it settles, 10 s of command periods.
            let mut x = x;
            for _ in 0..(10.0 / settings.trial.tracking.dt) as usize {
                x.orientation = object.lqr.command(&x, s)?.pose.orientation;
            }
            let approach = x.orientation * Vector3::z();
            let to_axis = -Vector3::new(x.position.x, x.position.y, 0.0);
            let a = Vector3::new(approach.x, approach.y, 0.0);
            Some(if a.norm() > 1e-9 && to_axis.norm() > 1e-9 {
                a.angle(&to_axis).to_degrees()
            } else {
                90.0
            })
        }
        _ => None,
    };
    Ok((out, pointing))
}

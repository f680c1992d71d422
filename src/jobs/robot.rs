//! The robot's description and forward kinematics as `geomimic robot info|fk` print them.

use serde::Serialize;

use crate::error::Result;
use crate::robot::Robot;

/// A frame's pose and geometric Jacobian at joint values `q`.
#[derive(Debug, Clone, Serialize)]
pub struct FrameKinematics {
    /// The frame (link).
    pub frame: String,
    /// The chain's movable joints, root first.
    pub joints: Vec<String>,
    /// The joint values.
    pub q: Vec<f64>,
    /// The frame's position in the root frame (m).
    pub position: [f64; 3],
    /// Its orientation, `w, x, y, z`.
    pub orientation: [f64; 4],
    /// Its rotation matrix, rows.
    pub rotation: [[f64; 3]; 3],
    /// The geometric Jacobian, rows: linear velocity first, then angular, in world axes.
    pub jacobian: Vec<Vec<f64>>,
}

/// Forward kinematics of `frame` (default: the robot's default frame) at `q`.
pub fn forward_kinematics(
    robot: &Robot,
    frame: Option<&str>,
    q: &[f64],
) -> Result<FrameKinematics> {
    let frame = frame.unwrap_or(robot.default_frame()).to_string();
    let chain = robot.chain(&frame)?;
    let state = chain.forward(q, true)?;
    let o = state.orientation();
    let r = &state.rotation;
    let jacobian = state.jacobian.as_ref().map_or_else(Vec::new, |j| {
        j.row_iter()
            .map(|row| row.iter().copied().collect())
            .collect()
    });
    Ok(FrameKinematics {
        frame,
        joints: chain
            .joint_names()
            .into_iter()
            .map(str::to_string)
            .collect(),
        q: q.to_vec(),
        position: [state.position.x, state.position.y, state.position.z],
        orientation: [o.w, o.i, o.j, o.k],
        rotation: [0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]),
        jacobian,
    })
}

/// One joint of [`RobotInfo`].
#[derive(Debug, Clone, Serialize)]
pub struct JointInfo {
    /// The joint's name.
    pub name: String,
    /// Its URDF type (`revolute`, `prismatic`, `fixed`, ...).
    pub kind: &'static str,
    /// The parent link.
    pub parent: String,
    /// The child link.
    pub child: String,
    /// The lower limit, where the joint has limits.
    pub lower: Option<f64>,
    /// The upper limit.
    pub upper: Option<f64>,
    /// The velocity limit.
    pub velocity: f64,
    /// Whether the joint mimics another (and is then held fixed).
    pub mimic: bool,
}

/// One frame (link) of [`RobotInfo`].
#[derive(Debug, Clone, Serialize)]
pub struct FrameInfo {
    /// The link's name.
    pub name: String,
    /// Movable joints from the root to it.
    pub dof: usize,
}

/// A robot's joints and frames.
#[derive(Debug, Clone, Serialize)]
pub struct RobotInfo {
    /// The robot's name.
    pub name: String,
    /// The root link.
    pub root: String,
    /// The frame used when none is named.
    pub default_frame: String,
    /// The joints, in the URDF's order.
    pub joints: Vec<JointInfo>,
    /// The links, in the URDF's order.
    pub frames: Vec<FrameInfo>,
}

/// The description of `robot`.
pub fn describe(robot: &Robot) -> RobotInfo {
    RobotInfo {
        name: robot.name.clone(),
        root: robot.root.clone(),
        default_frame: robot.default_frame().to_string(),
        joints: robot
            .joints
            .iter()
            .map(|j| JointInfo {
                name: j.name.clone(),
                kind: j.urdf_type(),
                parent: j.parent.clone(),
                child: j.child.clone(),
                lower: j.limits.as_ref().map(|r| r.start),
                upper: j.limits.as_ref().map(|r| r.end),
                velocity: j.velocity,
                mimic: j.mimic,
            })
            .collect(),
        frames: robot
            .links
            .iter()
            .map(|l| FrameInfo {
                name: l.clone(),
                dof: robot.chain(l).map_or(0, |c| c.dof()),
            })
            .collect(),
    }
}

//! The candidate coordinate systems of the paper's Table 2 (conventions: the crate
//! documentation's "Conventions").
//!
//! A pose (position + orientation in 3-D, position + heading in 2-D) is mapped to a point of a
//! product manifold whose position factors come first and whose orientation is expressed in the
//! system's *local base frame* at that position (paper Sec. 4.2, Fig. 3(b)):
//!
//! | system | point (ambient coordinates) | manifold | local frame |
//! |---|---|---|---|
//! | `cartesian` (3-D, M1) | `[x, y, z], q` | R^3 x S^3 | identity |
//! | `cylindrical-a` (M2) | `[r], [I_u, I_v], [h], q_l` | R x S^1 x R x S^3 | rotation about a by theta |
//! | `spherical` (M3) | `[r], [I_x, I_y, I_z], q_l` | R x S^2 x S^3 | transport of the pole's frame to I |
//! | `cartesian` (2-D) | `[x, y], [cos h, sin h]` | R^2 x S^1 | identity |
//! | `polar` (2-D) | `[r], [I_x, I_y], [cos(h - theta), sin(h - theta)]` | R x S^1 x S^1 | rotation by theta |
//!
//! For `cylindrical-a`, `(u, v, h)` are the coordinates in cyclic order (z: `x, y, z`; x:
//! `y, z, x`; y: `z, x, y`), `r = sqrt(u^2 + v^2)`, `I = (u, v)/r`, `theta = atan2(v, u)`. For
//! `spherical`, `r = |p|`, `I = p/r`, and the frame is the rotation about `e_z x I` by
//! `acos(e_z . I)`, undefined at `I = -e_z`. Local orientations are `q_l = q_frame^-1 q`.
//! Tangent coordinates are ordered like the factors, so position coordinates come first.
//!
//! Poses with `r < 1e-9` (on the axis, at the origin) or, for `spherical`, with `I` within 1e-9
//! of `-e_z` cannot be represented and give [`Error::Unrepresentable`], never a NaN.

use crate::error::{Error, Result, SettingsError};
use std::fmt;
use std::str::FromStr;

use nalgebra::{Quaternion, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::manifold::KnownManifold;

/// Radii below this cannot be represented: [`Error::Unrepresentable`], never a NaN.
pub const MIN_RADIUS: f64 = 1e-9;

/// A 3-D pose: position in metres and orientation (Hamilton, active: it maps end-effector axes
/// into the parent frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose3 {
    /// Position p.
    pub position: Vector3<f64>,
    /// Orientation q.
    pub orientation: UnitQuaternion<f64>,
}

impl Pose3 {
    /// The identity transform `(0, 1)`.
    pub fn identity() -> Pose3 {
        Pose3 {
            position: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
        }
    }

    /// The composition `self b` of rigid transforms: `(p_a + q_a p_b, q_a q_b)` (`b` given in
    /// `self`'s frame, the result in `self`'s parent frame).
    pub fn compose(&self, b: &Pose3) -> Pose3 {
        Pose3 {
            position: self.position + self.orientation * b.position,
            orientation: self.orientation * b.orientation,
        }
    }

    /// The point `x` (given in this pose's frame) in the parent frame: `p + q x`.
    pub fn transform(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.position + self.orientation * x
    }

    /// The inverse transform `(-q^-1 p, q^-1)`.
    pub fn inverse(&self) -> Pose3 {
        let r = self.orientation.inverse();
        Pose3 {
            position: -(r * self.position),
            orientation: r,
        }
    }

    /// The planar pose of a pose in the x-y plane: its position's x and y, and as heading the
    /// yaw of its orientation (the rotation about z of the z-y-x Euler angles).
    pub fn to_planar(&self) -> Pose2 {
        let (_, _, yaw) = self.orientation.euler_angles();
        Pose2 {
            position: Vector2::new(self.position.x, self.position.y),
            heading: yaw,
        }
    }
}

/// A 2-D pose: position in metres and heading in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    /// Position (x, y).
    pub position: Vector2<f64>,
    /// Heading, radians, anticlockwise from x.
    pub heading: f64,
}

impl Pose2 {
    /// The planar pose as a pose in the x-y plane (z = 0), turned by its heading about z.
    pub fn lifted(&self) -> Pose3 {
        Pose3 {
            position: Vector3::new(self.position.x, self.position.y, 0.0),
            orientation: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.heading),
        }
    }
}

/// Whether poses are planar (2-D: a position in the plane and a heading) or spatial (3-D: a
/// position and a unit quaternion). Stored as the number 2 or 3.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[serde(try_from = "usize", into = "usize")]
pub enum Dimension {
    /// 2-D poses.
    Planar,
    /// 3-D poses.
    #[default]
    Spatial,
}

impl Dimension {
    /// 2 or 3.
    pub fn get(self) -> usize {
        match self {
            Self::Planar => 2,
            Self::Spatial => 3,
        }
    }

    /// Whether the poses are planar.
    pub fn is_planar(self) -> bool {
        self == Self::Planar
    }
}

impl TryFrom<usize> for Dimension {
    type Error = Error;
    fn try_from(n: usize) -> Result<Self> {
        match n {
            2 => Ok(Self::Planar),
            3 => Ok(Self::Spatial),
            _ => Err(SettingsError::Invalid {
                field: "dimension",
                reason: format!("must be 2 or 3, got {n}"),
            }
            .into()),
        }
    }
}

impl From<Dimension> for usize {
    fn from(d: Dimension) -> usize {
        d.get()
    }
}

impl fmt::Display for Dimension {
    /// `2` or `3`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.get())
    }
}

/// A set of poses of one dimension.
#[derive(Debug, Clone, PartialEq)]
pub enum PoseSet {
    /// 2-D poses.
    Planar(Vec<Pose2>),
    /// 3-D poses.
    Spatial(Vec<Pose3>),
}

impl PoseSet {
    /// Planar or spatial.
    pub fn dimension(&self) -> Dimension {
        match self {
            Self::Planar(_) => Dimension::Planar,
            Self::Spatial(_) => Dimension::Spatial,
        }
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        match self {
            Self::Planar(p) => p.len(),
            Self::Spatial(p) => p.len(),
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The same poses with every position multiplied by `factor` (orientations unchanged).
    pub fn scaled(&self, factor: f64) -> Self {
        match self {
            Self::Planar(p) => Self::Planar(
                p.iter()
                    .map(|p| Pose2 {
                        position: p.position * factor,
                        heading: p.heading,
                    })
                    .collect(),
            ),
            Self::Spatial(p) => Self::Spatial(
                p.iter()
                    .map(|p| Pose3 {
                        position: p.position * factor,
                        orientation: p.orientation,
                    })
                    .collect(),
            ),
        }
    }
}

/// An axis of the object frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// x.
    X,
    /// y.
    Y,
    /// z.
    Z,
}

impl Axis {
    /// 0, 1, 2.
    pub fn index(self) -> usize {
        match self {
            Self::X => 0,
            Self::Y => 1,
            Self::Z => 2,
        }
    }

    /// The unit vector.
    pub fn unit(self) -> Vector3<f64> {
        let mut e = Vector3::zeros();
        e[self.index()] = 1.0;
        e
    }
}

/// A candidate coordinate system (paper Table 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum System {
    /// Cartesian coordinates (M1), 2-D or 3-D.
    Cartesian,
    /// Cylindrical coordinates about an axis (M2), 3-D.
    Cylindrical(Axis),
    /// Spherical coordinates (M3), 3-D.
    Spherical,
    /// Polar coordinates (M2 in 2-D).
    Polar,
}

/// The 3-D candidates in their reporting order: cartesian, cylindrical about x, y, z, spherical.
pub const CANDIDATES_3D: [System; 5] = [
    System::Cartesian,
    System::Cylindrical(Axis::X),
    System::Cylindrical(Axis::Y),
    System::Cylindrical(Axis::Z),
    System::Spherical,
];

/// The 2-D candidates in their reporting order: cartesian, polar.
pub const CANDIDATES_2D: [System; 2] = [System::Cartesian, System::Polar];

const KNOWN: &str = "cartesian, cylindrical-x, cylindrical-y, cylindrical-z, spherical, polar";

impl System {
    /// The candidates for poses of `dimension` (2 or 3), in their reporting order (ties in the
    /// selection go to the first).
    pub fn candidates(dimension: Dimension) -> &'static [System] {
        if dimension.is_planar() {
            &CANDIDATES_2D
        } else {
            &CANDIDATES_3D
        }
    }

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cartesian => "cartesian",
            Self::Cylindrical(Axis::X) => "cylindrical-x",
            Self::Cylindrical(Axis::Y) => "cylindrical-y",
            Self::Cylindrical(Axis::Z) => "cylindrical-z",
            Self::Spherical => "spherical",
            Self::Polar => "polar",
        }
    }

    /// Whether the system applies to poses of `dimension`.
    pub fn applies_to(self, dimension: Dimension) -> bool {
        match self {
            Self::Cartesian => true,
            Self::Cylindrical(_) | Self::Spherical => dimension == Dimension::Spatial,
            Self::Polar => dimension == Dimension::Planar,
        }
    }

    fn check(self, dimension: Dimension) -> Result<()> {
        if self.applies_to(dimension) {
            Ok(())
        } else {
            Err(wrong_dimension(self, dimension))
        }
    }

    /// The product manifold of the system's points for poses of `dimension` (Table 2).
    pub fn manifold(self, dimension: Dimension) -> Result<KnownManifold> {
        self.check(dimension)?;
        use KnownManifold as K;
        Ok(match (self, dimension) {
            (Self::Cartesian, Dimension::Spatial) => {
                K::product(vec![K::euclidean(3), K::quaternion()])
            }
            (Self::Cylindrical(_), _) => K::product(vec![
                K::euclidean(1),
                K::sphere(1),
                K::euclidean(1),
                K::quaternion(),
            ]),
            (Self::Spherical, _) => {
                K::product(vec![K::euclidean(1), K::sphere(2), K::quaternion()])
            }
            (Self::Cartesian, _) => K::product(vec![K::euclidean(2), K::sphere(1)]),
            (Self::Polar, _) => K::product(vec![K::euclidean(1), K::sphere(1), K::sphere(1)]),
        })
    }

    /// Length of a point's ambient coordinates.
    pub fn ambient_dim(self, dimension: Dimension) -> usize {
        match (self, dimension) {
            (Self::Cartesian, Dimension::Spatial) => 7,
            (Self::Cylindrical(_), _) => 8,
            (Self::Spherical, _) => 8,
            (Self::Cartesian, _) => 4,
            (Self::Polar, _) => 5,
        }
    }

    /// Indices of the angular *position* coordinates in the tangent coordinates (those that
    /// the `metric` criterion scales by the mean radius): the S^1 angle of cylindrical and
    /// polar systems, the two S^2 coordinates of the spherical system, none for Cartesian.
    pub fn angular_coordinates(self) -> &'static [usize] {
        match self {
            Self::Cartesian => &[],
            Self::Cylindrical(_) | Self::Polar => &[1],
            Self::Spherical => &[1, 2],
        }
    }

    /// Names of the tangent coordinates, in order.
    pub fn tangent_labels(self, dimension: Dimension) -> Vec<String> {
        let ori = ["ori_x", "ori_y", "ori_z"];
        let mut v: Vec<String> = match (self, dimension) {
            (Self::Cartesian, Dimension::Spatial) => {
                ["x", "y", "z"].iter().map(|s| s.to_string()).collect()
            }
            (Self::Cylindrical(a), _) => {
                vec![
                    "r".into(),
                    "theta".into(),
                    ["x", "y", "z"][a.index()].into(),
                ]
            }
            (Self::Spherical, _) => vec!["r".into(), "I_1".into(), "I_2".into()],
            (Self::Cartesian, _) => vec!["x".into(), "y".into()],
            (Self::Polar, _) => vec!["r".into(), "theta".into()],
        };
        if dimension == Dimension::Spatial {
            v.extend(ori.iter().map(|s| s.to_string()));
        } else {
            v.push("heading".into());
        }
        v
    }

    /// The local base frame at `position` (3-D): identity for Cartesian, the rotation about the
    /// axis by `theta` for cylindrical, the transport of the pole's frame to `I` for spherical.
    pub fn local_frame(self, position: &Vector3<f64>) -> Result<UnitQuaternion<f64>> {
        self.check(Dimension::Spatial)?;
        match self {
            Self::Cartesian => Ok(UnitQuaternion::identity()),
            Self::Cylindrical(a) => {
                let (_, i) = cylinder_direction(self, a, position)?;
                Ok(rotation_about(a, i[1].atan2(i[0])))
            }
            Self::Spherical => {
                let r = position.norm();
                if too_small(r) {
                    return Err(at_origin(r));
                }
                pole_transport(&(position / r))
            }
            Self::Polar => Err(wrong_dimension(self, Dimension::Spatial)),
        }
    }

    /// Maps a 3-D pose to its point (ambient coordinates, see the module docs).
    pub fn encode3(self, pose: &Pose3) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.ambient_dim(Dimension::Spatial)];
        self.encode3_into(pose, &mut out)?;
        Ok(out)
    }

    /// [`System::encode3`] into a buffer of length [`System::ambient_dim`].
    pub fn encode3_into(self, pose: &Pose3, out: &mut [f64]) -> Result<()> {
        self.check(Dimension::Spatial)?;
        let p = &pose.position;
        let q = &pose.orientation;
        let put_q = |out: &mut [f64], q: &UnitQuaternion<f64>| {
            out.copy_from_slice(&[q.w, q.i, q.j, q.k]);
        };
        match self {
            Self::Cartesian => {
                out[..3].copy_from_slice(p.as_slice());
                put_q(&mut out[3..7], q);
            }
            Self::Cylindrical(a) => {
                let (r, i) = cylinder_direction(self, a, p)?;
                let frame = rotation_about(a, i[1].atan2(i[0]));
                out[0] = r;
                out[1] = i[0];
                out[2] = i[1];
                out[3] = p[a.index()];
                put_q(&mut out[4..8], &(frame.inverse() * q));
            }
            Self::Spherical => {
                let r = p.norm();
                if too_small(r) {
                    return Err(at_origin(r));
                }
                let dir = p / r;
                let frame = pole_transport(&dir)?;
                out[0] = r;
                out[1..4].copy_from_slice(dir.as_slice());
                put_q(&mut out[4..8], &(frame.inverse() * q));
            }
            Self::Polar => return Err(wrong_dimension(self, Dimension::Spatial)),
        }
        Ok(())
    }

    /// Maps a point back to its 3-D pose (the inverse of [`System::encode3`]). Sphere factors
    /// are normalised first.
    pub fn decode3(self, point: &[f64]) -> Result<Pose3> {
        self.check(Dimension::Spatial)?;
        check_len(point, self.ambient_dim(Dimension::Spatial))?;
        let quat =
            |c: &[f64]| UnitQuaternion::from_quaternion(Quaternion::new(c[0], c[1], c[2], c[3]));
        Ok(match self {
            Self::Cartesian => Pose3 {
                position: Vector3::new(point[0], point[1], point[2]),
                orientation: quat(&point[3..7]),
            },
            Self::Cylindrical(a) => {
                let n = point[1].hypot(point[2]);
                let (iu, iv) = (point[1] / n, point[2] / n);
                let mut p = Vector3::zeros();
                p[(a.index() + 1) % 3] = point[0] * iu;
                p[(a.index() + 2) % 3] = point[0] * iv;
                p[a.index()] = point[3];
                Pose3 {
                    position: p,
                    orientation: rotation_about(a, iv.atan2(iu)) * quat(&point[4..8]),
                }
            }
            Self::Spherical => {
                let dir = Vector3::new(point[1], point[2], point[3]).normalize();
                Pose3 {
                    position: dir * point[0],
                    orientation: pole_transport(&dir)? * quat(&point[4..8]),
                }
            }
            Self::Polar => return Err(wrong_dimension(self, Dimension::Spatial)),
        })
    }

    /// Maps a point of a `dimension`-D system back to a 3-D pose: [`System::decode3`], or for
    /// a planar point [`System::decode2`] lifted to 3-D ([`Pose2::lifted`]: in `z = 0`,
    /// turned about `z`).
    pub fn decode_lifted(self, dimension: Dimension, point: &[f64]) -> Result<Pose3> {
        if dimension.is_planar() {
            Ok(self.decode2(point)?.lifted())
        } else {
            self.decode3(point)
        }
    }

    /// Maps a 2-D pose to its point (ambient coordinates, see the module docs).
    pub fn encode2(self, pose: &Pose2) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.ambient_dim(Dimension::Planar)];
        self.encode2_into(pose, &mut out)?;
        Ok(out)
    }

    /// [`System::encode2`] into a buffer of length [`System::ambient_dim`].
    pub fn encode2_into(self, pose: &Pose2, out: &mut [f64]) -> Result<()> {
        self.check(Dimension::Planar)?;
        let (x, y) = (pose.position.x, pose.position.y);
        let (s, c) = pose.heading.sin_cos();
        match self {
            Self::Cartesian => out.copy_from_slice(&[x, y, c, s]),
            _ => {
                let r = x.hypot(y);
                if too_small(r) {
                    return Err(Error::Unrepresentable {
                        system: self.name(),
                        reason: format!("at the origin (r = {r:e} < {MIN_RADIUS:e})"),
                    });
                }
                let (ix, iy) = (x / r, y / r);
                // (cos, sin) of heading - theta: (c + i s)(ix - i iy).
                out.copy_from_slice(&[r, ix, iy, c * ix + s * iy, s * ix - c * iy]);
            }
        }
        Ok(())
    }

    /// Maps a point back to its 2-D pose; the heading is in (-pi, pi].
    pub fn decode2(self, point: &[f64]) -> Result<Pose2> {
        self.check(Dimension::Planar)?;
        check_len(point, self.ambient_dim(Dimension::Planar))?;
        Ok(match self {
            Self::Cartesian => Pose2 {
                position: Vector2::new(point[0], point[1]),
                heading: point[3].atan2(point[2]),
            },
            _ => {
                let theta = point[2].atan2(point[1]);
                let rel = point[4].atan2(point[3]);
                let h = theta + rel;
                Pose2 {
                    position: Vector2::new(theta.cos(), theta.sin()) * point[0],
                    heading: h.sin().atan2(h.cos()),
                }
            }
        })
    }
}

/// `r < MIN_RADIUS`, NaN included.
fn too_small(r: f64) -> bool {
    r.is_nan() || r < MIN_RADIUS
}

fn check_len(point: &[f64], expected: usize) -> Result<()> {
    if point.len() == expected {
        Ok(())
    } else {
        Err(Error::Length {
            what: "point",
            expected,
            got: point.len(),
        })
    }
}

fn wrong_dimension(s: System, dimension: Dimension) -> Error {
    Error::WrongDimension {
        system: s.name(),
        dimension: dimension.get(),
    }
}

fn at_origin(r: f64) -> Error {
    Error::Unrepresentable {
        system: "spherical",
        reason: format!("at the origin (r = {r:e} < {MIN_RADIUS:e})"),
    }
}

/// `(r, I)` of a cylindrical system about `a`.
fn cylinder_direction(s: System, a: Axis, p: &Vector3<f64>) -> Result<(f64, [f64; 2])> {
    let (u, v) = (p[(a.index() + 1) % 3], p[(a.index() + 2) % 3]);
    let r = u.hypot(v);
    if too_small(r) {
        return Err(Error::Unrepresentable {
            system: s.name(),
            reason: format!(
                "on the {} axis (r = {r:e} < {MIN_RADIUS:e})",
                ["x", "y", "z"][a.index()]
            ),
        });
    }
    Ok((r, [u / r, v / r]))
}

/// The rotation about axis `a` by `theta`: `(cos(theta/2), sin(theta/2) e_a)`.
fn rotation_about(a: Axis, theta: f64) -> UnitQuaternion<f64> {
    let (s, c) = (theta / 2.0).sin_cos();
    let e = a.unit() * s;
    UnitQuaternion::new_unchecked(Quaternion::new(c, e.x, e.y, e.z))
}

/// The rotation about `e_z x I` by `acos(e_z . I)`, taking `e_z` to the unit vector `I`:
/// `q = (1 + I_z, -I_y, I_x, 0)` normalised, with `1 + I_z` computed as
/// `(I_x^2 + I_y^2) / (1 - I_z)` on the lower hemisphere to avoid cancellation.
fn pole_transport(i: &Vector3<f64>) -> Result<UnitQuaternion<f64>> {
    let t2 = i.x * i.x + i.y * i.y;
    if i.z < 0.0 && t2.sqrt() < MIN_RADIUS {
        return Err(Error::Unrepresentable {
            system: "spherical",
            reason: format!(
                "at the antipode of the frame's pole (-z direction, |I + e_z| = {:e})",
                (i + Vector3::z()).norm()
            ),
        });
    }
    let w = if i.z >= 0.0 {
        1.0 + i.z
    } else {
        t2 / (1.0 - i.z)
    };
    Ok(UnitQuaternion::from_quaternion(Quaternion::new(
        w, -i.y, i.x, 0.0,
    )))
}

impl fmt::Display for System {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for System {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Ok(match s.trim().to_ascii_lowercase().as_str() {
            "cartesian" => Self::Cartesian,
            "cylindrical-x" => Self::Cylindrical(Axis::X),
            "cylindrical-y" => Self::Cylindrical(Axis::Y),
            "cylindrical-z" => Self::Cylindrical(Axis::Z),
            "spherical" => Self::Spherical,
            "polar" => Self::Polar,
            _ => {
                return Err(Error::UnknownSystem {
                    name: s.to_string(),
                    known: KNOWN.to_string(),
                });
            }
        })
    }
}

as_name!(System);

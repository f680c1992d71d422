//! The manipulated object (DESIGN "Data model"): its primitive and dimensions as recordings
//! and skills store them ([`ObjectSpec`], `PRIMITIVE[:NAME=VALUE,...]` on the command line), its
//! hinge if it is articulated ([`Hinge`]), and the geometry typed per primitive that the
//! success criteria, the placements and the figures use ([`Shape`]).
//!
//! The object frame: origin at the centre of the primitive, `z` along a cylinder's axis; a
//! box's edges along the axes.

use crate::error::{Error, Result, SettingsError};
use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The shape of the manipulated object, which fixes its frame (`z` along the symmetry axis of a
/// cylinder; a sphere's centre; a box's centre and faces).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Primitive {
    /// A cylinder (`radius`, `height`).
    Cylinder,
    /// A sphere (`radius`).
    Sphere,
    /// A box (`x`, `y`, `z` edge lengths).
    Box,
    /// No primitive given.
    #[default]
    None,
}

impl Primitive {
    /// Every primitive, in the order of the docs.
    pub const ALL: [Primitive; 4] = [Self::Cylinder, Self::Sphere, Self::Box, Self::None];

    /// The name in metadata and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cylinder => "cylinder",
            Self::Sphere => "sphere",
            Self::Box => "box",
            Self::None => "none",
        }
    }
}

impl fmt::Display for Primitive {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Primitive {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let s = s.trim().to_ascii_lowercase();
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                SettingsError::Invalid {
                    field: "object",
                    reason: format!("primitive `{s}` is not one of cylinder, sphere, box, none"),
                }
                .into()
            })
    }
}

/// The manipulated object: a geometric primitive and its dimensions in metres.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectSpec {
    /// Object name (free text, e.g. `chips_can`).
    #[serde(default)]
    pub name: String,
    /// Its shape.
    pub primitive: Primitive,
    /// Dimensions by name (`radius`, `height`, `x`, `y`, `z`, ...), metres.
    #[serde(default)]
    pub dimensions: BTreeMap<String, f64>,
    /// The hinge of an articulated object (a lid), in the object frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hinge: Option<Hinge>,
}

/// The hinge of an articulated object, in the object frame:
/// `{"axis": [ax, ay, az], "point": [px, py, pz], "radius": r, "opening_deg": d}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hinge {
    /// Direction of the hinge axis (normalised where used).
    pub axis: [f64; 3],
    /// A point on the axis, metres.
    pub point: [f64; 3],
    /// Distance of the grasped handle from the axis, metres.
    pub radius: f64,
    /// The demonstrated opening angle, degrees.
    pub opening_deg: f64,
}

impl Hinge {
    /// Checks that the axis is not zero and the numbers are finite and positive.
    pub fn validate(&self) -> Result<()> {
        let bad = |reason: String| {
            Err(SettingsError::Invalid {
                field: "object.hinge",
                reason,
            }
            .into())
        };
        let n = self.axis.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(n.is_finite() && n > 1e-9) {
            return bad(format!("axis {:?} is zero or not finite", self.axis));
        }
        if !self.point.iter().all(|v| v.is_finite()) {
            return bad(format!("point {:?} is not finite", self.point));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return bad(format!("radius must be positive, got {}", self.radius));
        }
        if !(self.opening_deg.is_finite() && self.opening_deg > 0.0 && self.opening_deg <= 360.0) {
            return bad(format!(
                "opening_deg must be in (0, 360], got {}",
                self.opening_deg
            ));
        }
        Ok(())
    }
}

impl fmt::Display for ObjectSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.primitive.name())?;
        let dims: Vec<String> = self
            .dimensions
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        if !dims.is_empty() {
            write!(f, ":{}", dims.join(","))?;
        }
        Ok(())
    }
}

impl FromStr for ObjectSpec {
    type Err = Error;
    /// `PRIMITIVE[:NAME=VALUE,...]`, e.g. `cylinder:radius=0.0375,height=0.23`.
    fn from_str(s: &str) -> Result<Self> {
        let bad = |reason: String| {
            SettingsError::Invalid {
                field: "object",
                reason,
            }
            .into()
        };
        let (primitive, rest) = s.split_once(':').unwrap_or((s, ""));
        let primitive: Primitive = primitive.parse()?;
        let mut dimensions = BTreeMap::new();
        for part in rest.split(',').filter(|p| !p.trim().is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| bad(format!("`{part}` is not NAME=VALUE")))?;
            let v: f64 = v
                .trim()
                .parse()
                .map_err(|_| bad(format!("`{v}` is not a number")))?;
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(format!("dimension `{k}` must be positive, got {v}")));
            }
            dimensions.insert(k.trim().to_string(), v);
        }
        Ok(Self {
            name: String::new(),
            primitive,
            dimensions,
            hinge: None,
        })
    }
}

/// The primitive's geometry, from an [`ObjectSpec`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A cylinder about `z`, centred on the origin.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Full height, metres.
        height: f64,
    },
    /// A sphere about the origin.
    Sphere {
        /// Radius, metres.
        radius: f64,
    },
    /// A box centred on the origin, axis-aligned.
    Box {
        /// Half the edge lengths `x/2, y/2, z/2`, metres.
        half: Vector3<f64>,
    },
    /// No primitive: nothing to penetrate.
    None,
}

impl Shape {
    /// The shape of `spec`: `radius` and `height` for a cylinder, `radius` for a sphere, `x`,
    /// `y`, `z` for a box. A missing or non-positive dimension is an error naming it.
    pub fn from_spec(spec: &ObjectSpec) -> Result<Self> {
        let get = |name: &'static str| -> Result<f64> {
            match spec.dimensions.get(name) {
                Some(&v) if v.is_finite() && v > 0.0 => Ok(v),
                Some(&v) => Err(SettingsError::Invalid {
                    field: "object.dimensions",
                    reason: format!(
                        "`{name}` of the {} must be positive, got {v}",
                        spec.primitive
                    ),
                }
                .into()),
                None => Err(SettingsError::Invalid {
                    field: "object.dimensions",
                    reason: format!("the {} needs `{name}`", spec.primitive),
                }
                .into()),
            }
        };
        Ok(match spec.primitive {
            Primitive::Cylinder => Self::Cylinder {
                radius: get("radius")?,
                height: get("height")?,
            },
            Primitive::Sphere => Self::Sphere {
                radius: get("radius")?,
            },
            Primitive::Box => Self::Box {
                half: Vector3::new(get("x")?, get("y")?, get("z")?) * 0.5,
            },
            Primitive::None => Self::None,
        })
    }

    /// The signed distance of `p` (object frame) to the shape's surface: positive outside,
    /// negative inside; `None` without a primitive.
    ///
    /// Sphere `|p| - R`; box `|max(q, 0)| + min(max_i q_i, 0)` with `q = |p| - h`; cylinder the
    /// same in `(sqrt(x^2 + y^2) - R, |z| - H/2)`.
    pub fn signed_distance(&self, p: &Vector3<f64>) -> Option<f64> {
        let boxed = |q: &[f64]| -> f64 {
            let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
            let inside = q.iter().fold(f64::NEG_INFINITY, |a, &v| a.max(v)).min(0.0);
            outside + inside
        };
        match *self {
            Self::Sphere { radius } => Some(p.norm() - radius),
            Self::Box { half } => Some(boxed(&[
                p.x.abs() - half.x,
                p.y.abs() - half.y,
                p.z.abs() - half.z,
            ])),
            Self::Cylinder { radius, height } => {
                Some(boxed(&[p.x.hypot(p.y) - radius, p.z.abs() - 0.5 * height]))
            }
            Self::None => None,
        }
    }

    /// Half the extent of the shape along the unit direction `a` (its support function);
    /// infinite without a primitive.
    pub fn half_extent(&self, a: &Vector3<f64>) -> f64 {
        match *self {
            Self::Sphere { radius } => radius,
            Self::Box { half } => a.x.abs() * half.x + a.y.abs() * half.y + a.z.abs() * half.z,
            Self::Cylinder { radius, height } => {
                a.z.abs() * 0.5 * height + radius * (1.0 - a.z * a.z).max(0.0).sqrt()
            }
            Self::None => f64::INFINITY,
        }
    }
}

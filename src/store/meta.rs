//! Provenance of a recording: the `geomimic.recording` metadata record.

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// What a recording holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordingKind {
    /// Demonstrated end-effector poses in the object frame.
    Demonstration,
    /// Raw ArUco marker tracks and the hand's pose derived from them.
    MarkerTrack,
    /// A robot's joint states and their forward kinematics.
    RobotRun,
}

impl RecordingKind {
    /// `demonstration`, `marker_track`, `robot_run`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Demonstration => "demonstration",
            Self::MarkerTrack => "marker_track",
            Self::RobotRun => "robot_run",
        }
    }
}

impl FromStr for RecordingKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "demonstration" => Ok(Self::Demonstration),
            "marker_track" => Ok(Self::MarkerTrack),
            "robot_run" => Ok(Self::RobotRun),
            _ => Err(Error::InvalidSetting {
                field: "kind",
                reason: format!("unknown recording kind `{s}`"),
            }),
        }
    }
}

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
            .ok_or_else(|| Error::InvalidSetting {
                field: "object",
                reason: format!("primitive `{s}` is not one of cylinder, sphere, box, none"),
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
            Err(Error::InvalidSetting {
                field: "object.hinge",
                reason,
            })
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
        let bad = |reason: String| Error::InvalidSetting {
            field: "object",
            reason,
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

/// Provenance stored in every recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingMeta {
    /// What the recording holds.
    pub kind: RecordingKind,
    /// The task (free text, e.g. `grasp`).
    pub task: String,
    /// The object.
    pub object: ObjectSpec,
    /// The source file (or generator) it was made from.
    pub source: String,
    /// SHA-256 of the source file's bytes (hex), empty for generated data.
    pub source_sha256: String,
    /// The geomimic version that wrote it.
    pub geomimic_version: String,
    /// Generator seed, for generated data.
    pub seed: Option<u64>,
    /// The dimension of the demonstrated poses: 2 (planar) or 3. Stored as the key
    /// `dimension`; a recording without it is 3-D.
    pub dimension: usize,
    /// Further key-value pairs (sorted).
    pub extra: BTreeMap<String, String>,
}

impl RecordingMeta {
    /// A record for `kind` from `source`, stamped with this geomimic's version.
    pub fn new(kind: RecordingKind, source: &str, source_sha256: &str) -> Self {
        Self {
            kind,
            task: String::new(),
            object: ObjectSpec::default(),
            source: source.to_string(),
            source_sha256: source_sha256.to_string(),
            geomimic_version: env!("CARGO_PKG_VERSION").to_string(),
            seed: None,
            dimension: 3,
            extra: BTreeMap::new(),
        }
    }

    /// The dimension of the demonstrated poses (2 or 3).
    pub fn dimension(&self) -> usize {
        self.dimension
    }

    /// The MCAP metadata map: string values, the object as JSON.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = self.extra.clone();
        m.insert("kind".into(), self.kind.name().into());
        m.insert("task".into(), self.task.clone());
        m.insert(
            "object".into(),
            serde_json::to_string(&self.object).unwrap_or_default(),
        );
        m.insert("source".into(), self.source.clone());
        m.insert("source_sha256".into(), self.source_sha256.clone());
        m.insert("geomimic_version".into(), self.geomimic_version.clone());
        if let Some(seed) = self.seed {
            m.insert("seed".into(), seed.to_string());
        }
        if self.dimension != 3 {
            m.insert("dimension".into(), self.dimension.to_string());
        }
        m
    }

    /// Reads the map written by [`RecordingMeta::to_map`].
    pub fn from_map(map: &BTreeMap<String, String>) -> Result<Self> {
        let get = |k: &'static str| {
            map.get(k).cloned().ok_or(Error::InvalidSetting {
                field: k,
                reason: "missing from the geomimic.recording metadata".into(),
            })
        };
        let object: ObjectSpec =
            serde_json::from_str(&get("object")?).map_err(|e| Error::InvalidSetting {
                field: "object",
                reason: e.to_string(),
            })?;
        let seed = match map.get("seed") {
            Some(s) => Some(s.parse().map_err(|_| Error::InvalidSetting {
                field: "seed",
                reason: format!("`{s}` is not an integer"),
            })?),
            None => None,
        };
        let dimension = match map.get("dimension").map(String::as_str) {
            None | Some("3") => 3,
            Some("2") => 2,
            Some(other) => {
                return Err(Error::InvalidSetting {
                    field: "dimension",
                    reason: format!("`{other}` is neither 2 nor 3"),
                });
            }
        };
        let known = [
            "dimension",
            "kind",
            "task",
            "object",
            "source",
            "source_sha256",
            "geomimic_version",
            "seed",
        ];
        Ok(Self {
            kind: get("kind")?.parse()?,
            task: get("task")?,
            object,
            source: get("source")?,
            source_sha256: get("source_sha256")?,
            geomimic_version: get("geomimic_version")?,
            seed,
            dimension,
            extra: map
                .iter()
                .filter(|(k, _)| !known.contains(&k.as_str()))
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect(),
        })
    }
}

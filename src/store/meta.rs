//! Provenance of a recording: the `geomimic.recording` metadata record.

use crate::error::{Error, Result, SettingsError};
use std::collections::BTreeMap;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::coords::Dimension;
use crate::object::ObjectSpec;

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
            _ => Err(SettingsError::Invalid {
                field: "kind",
                reason: format!("unknown recording kind `{s}`"),
            }
            .into()),
        }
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
    /// Whether the demonstrated poses are planar or spatial. Stored as the key `dimension`
    /// (`2`); a recording without it is spatial.
    pub dimension: Dimension,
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
            dimension: Dimension::Spatial,
            extra: BTreeMap::new(),
        }
    }

    /// Whether the demonstrated poses are planar or spatial.
    pub fn dimension(&self) -> Dimension {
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
        if self.dimension.is_planar() {
            m.insert("dimension".into(), self.dimension.to_string());
        }
        m
    }

    /// Reads the map written by [`RecordingMeta::to_map`].
    pub fn from_map(map: &BTreeMap<String, String>) -> Result<Self> {
        let get = |k: &'static str| {
            map.get(k).cloned().ok_or(SettingsError::Invalid {
                field: k,
                reason: "missing from the geomimic.recording metadata".into(),
            })
        };
        let object: ObjectSpec =
            serde_json::from_str(&get("object")?).map_err(|e| SettingsError::Invalid {
                field: "object",
                reason: e.to_string(),
            })?;
        let seed = match map.get("seed") {
            Some(s) => Some(s.parse().map_err(|_| SettingsError::Invalid {
                field: "seed",
                reason: format!("`{s}` is not an integer"),
            })?),
            None => None,
        };
        let dimension = match map.get("dimension").map(String::as_str) {
            None | Some("3") => Dimension::Spatial,
            Some("2") => Dimension::Planar,
            Some(other) => {
                return Err(SettingsError::Invalid {
                    field: "dimension",
                    reason: format!("`{other}` is neither 2 nor 3"),
                }
                .into());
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

//! Reading a robot from URDF text (urdf-rs): links, joints with their kinds, axes and limits,
//! checked for what the chain needs (one root, no cycles, known links, finite numbers).

use crate::error::{Error, Result, RobotError};
use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

use super::{Joint, JointKind, Robot};

fn rpy_matrix(rpy: [f64; 3]) -> Matrix3<f64> {
    *Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).matrix()
}

impl Robot {
    /// The robot of a URDF file, or the built-in Panda without one.
    pub fn from_urdf_or_panda(urdf: Option<&Path>) -> Result<Self> {
        match urdf {
            Some(p) => Self::from_urdf_file(p),
            None => Self::panda(),
        }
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
        let bad = |reason: String| {
            RobotError::UnsupportedRobot {
                file: source.to_string(),
                reason,
            }
            .into()
        };
        let urdf = urdf_rs::read_from_string(text).map_err(|e| RobotError::Urdf {
            file: source.to_string(),
            source: e,
        })?;
        let links: Vec<String> = urdf.links.iter().map(|l| l.name.clone()).collect();
        let mut joints = Vec::with_capacity(urdf.joints.len());
        let mut parent_joint = BTreeMap::new();
        for (i, j) in urdf.joints.iter().enumerate() {
            let joint = read_joint(j).map_err(bad)?;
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
            joints.push(joint);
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
}

/// One URDF joint: its kind with the unit axis, its limits (revolute and prismatic joints) and
/// origin; the reason it cannot be used otherwise.
fn read_joint(j: &urdf_rs::Joint) -> std::result::Result<Joint, String> {
    use urdf_rs::JointType as T;
    let finite = j
        .origin
        .xyz
        .0
        .iter()
        .chain(&j.origin.rpy.0)
        .all(|v| v.is_finite());
    let nan = j
        .axis
        .xyz
        .0
        .iter()
        .chain([&j.limit.lower, &j.limit.upper, &j.limit.velocity])
        .any(|v| v.is_nan());
    if !finite || nan {
        return Err(format!(
            "joint `{}`: an origin, axis or limit that is not a finite number",
            j.name
        ));
    }
    let mimic = j.mimic.is_some();
    let axis = || {
        let a = Vector3::from(j.axis.xyz.0);
        let norm = a.norm();
        if norm.is_finite() && norm > 1e-12 {
            Ok(Unit::new_unchecked(a / norm))
        } else {
            Err(format!("joint `{}`: zero axis", j.name))
        }
    };
    let limits = || {
        let (lower, upper) = (j.limit.lower, j.limit.upper);
        if lower > upper {
            Err(format!(
                "joint `{}`: lower limit {lower} above upper limit {upper}",
                j.name
            ))
        } else {
            Ok(Some(lower..upper))
        }
    };
    let (kind, limits) = match (&j.joint_type, mimic) {
        (_, true) | (T::Fixed, _) => (JointKind::Fixed, None),
        (T::Revolute, _) => (JointKind::Rotational { axis: axis()? }, limits()?),
        (T::Continuous, _) => (JointKind::Rotational { axis: axis()? }, None),
        (T::Prismatic, _) => (JointKind::Linear { axis: axis()? }, limits()?),
        (other, _) => {
            return Err(format!(
                "joint `{}`: type {other:?} is not supported",
                j.name
            ));
        }
    };
    Ok(Joint {
        name: j.name.clone(),
        kind,
        parent: j.parent.link.clone(),
        child: j.child.link.clone(),
        origin_rotation: rpy_matrix(j.origin.rpy.0),
        origin_translation: Vector3::from(j.origin.xyz.0),
        limits,
        velocity: j.limit.velocity,
        mimic,
    })
}

//! Success of a trial (paper Sec. 5, Table 4), judged on the tool centre point's poses in the
//! object frame at the logged samples.
//!
//! 1. **Final pose.** The final pose `f` matches some demonstrated final pose `g_k` up to the
//!    object's symmetry within [`POSITION_TOLERANCE`] and [`ORIENTATION_TOLERANCE_DEG`] (the
//!    rotation angle between the orientations); one `k` and one symmetry element must meet
//!    both. A parallel gripper turned by pi about its approach axis `z` is the same grasp, so
//!    each `g_k` is also tried as `g_k Rz(pi)`. The symmetries ([`Symmetry`]):
//!    - cylinder: rotations about the object's `z` axis, `Rz(theta) g_k`, `theta` searched on a
//!      0.5 degree grid and refined by golden section on the score
//!      `max(|dp| / 1.5 cm, angle / 15 deg)`;
//!    - sphere: rotations about the centre, which leave the centre's position in the gripper
//!      frame `c = R^T (0 - p)` unchanged: compared are the distances `| |c_f| - |c_g| |` and the
//!      angle between the directions `c_f / |c_f|` and `c_g / |c_g|`;
//!    - box: translations within the plane of the grasped face (the face whose plane is nearest
//!      the mean demonstrated final position), staying on the face: `g_k`'s in-plane coordinates
//!      become `f`'s, clamped to the face;
//!    - articulated object (a hinge in the object spec): translations along the hinge axis
//!      within the object's extent along it;
//!    - planar grasp: rotations about the origin (the planar poses lie in `z = 0`; no flip, which
//!      would reverse the heading); a planar lid (a hinge about the plane's normal) has no
//!      symmetry and no flip.
//! 2. **Opening** (articulated objects, planar lids included): while the angle about the hinge
//!    goes from its start to [`OPENING_FRACTION`] of the demonstrated opening, the distance to
//!    the hinge axis stays within [`HINGE_RADIUS_TOLERANCE`] of the hinge radius: some stretch
//!    of consecutive samples at the radius sweeps that angle ([`check_opening`]; the lid's start is where the hand
//!    reaches the handle, not where the trial started).
//! 3. **No penetration**: the signed distance of the tool centre point to the primitive
//!    (centred on the object origin, box dimensions full edge lengths) never falls below
//!    `-`[`PENETRATION_TOLERANCE`].
//! 4. **Tracking**: the final Cartesian error between the command and the arm is below
//!    [`TRACKING_POSITION_TOLERANCE`] and [`TRACKING_ORIENTATION_TOLERANCE_DEG`], and the joints
//!    stayed within their limits.
//!
//! A failed trial reports the lowest-numbered criterion that fails and by how much.

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use crate::coords::{Dimension, Pose3};
use crate::error::{Error, Result};
use crate::object::{Hinge, ObjectSpec, Shape};
use crate::stats::golden_section;

/// Criterion 1: position tolerance, metres.
pub const POSITION_TOLERANCE: f64 = 0.015;
/// Criterion 1: orientation tolerance, degrees.
pub const ORIENTATION_TOLERANCE_DEG: f64 = 15.0;
/// Criterion 2: allowed deviation of the distance to the hinge axis from the radius, metres.
pub const HINGE_RADIUS_TOLERANCE: f64 = 0.015;
/// Criterion 2: the fraction of the demonstrated opening that must be reached.
pub const OPENING_FRACTION: f64 = 0.9;
/// Criterion 3: allowed penetration of the primitive, metres.
pub const PENETRATION_TOLERANCE: f64 = 0.01;
/// Criterion 4: final tracking error in position, metres.
pub const TRACKING_POSITION_TOLERANCE: f64 = 0.02;
/// Criterion 4: final tracking error in orientation, degrees.
pub const TRACKING_ORIENTATION_TOLERANCE_DEG: f64 = 10.0;

/// The symmetry under which final poses are compared (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Symmetry {
    /// None: the poses are compared as they are.
    None,
    /// Rotations about the object's `z` axis (a cylinder).
    AboutZ,
    /// Rotations about the centre (a sphere).
    AboutCentre,
    /// Translations within a face of a box, staying on it.
    BoxFace {
        /// The face's normal axis (0, 1, 2).
        axis: usize,
        /// Half the box's edge lengths.
        half: Vector3<f64>,
    },
    /// Translations along a hinge axis within the object.
    Hinge {
        /// The unit axis.
        axis: Vector3<f64>,
        /// Half the object's extent along it.
        half_extent: f64,
    },
    /// Rotations about the origin of a planar grasp.
    Planar,
    /// A planar articulated object (a lid turning about the plane's normal): translations
    /// along the hinge axis leave the plane, so the poses are compared as they are, without the
    /// flip (which would reverse the heading).
    PlanarHinge,
}

impl Symmetry {
    /// The symmetry of an object: its hinge if it has one, else its primitive's; planar grasps
    /// (`dimension` 2) rotate about the origin, a planar lid has none. `goals` (the
    /// demonstrated final poses) choose the grasped face of a box.
    pub fn of(spec: &ObjectSpec, dimension: Dimension, goals: &[Pose3]) -> Result<Self> {
        if dimension.is_planar() {
            return Ok(match &spec.hinge {
                Some(h) => {
                    h.validate()?;
                    Self::PlanarHinge
                }
                None => Self::Planar,
            });
        }
        let shape = Shape::from_spec(spec)?;
        if let Some(h) = &spec.hinge {
            h.validate()?;
            let axis = Vector3::from(h.axis).normalize();
            return Ok(Self::Hinge {
                axis,
                half_extent: shape.half_extent(&axis),
            });
        }
        Ok(match shape {
            Shape::Cylinder { .. } => Self::AboutZ,
            Shape::Sphere { .. } => Self::AboutCentre,
            Shape::Box { half } => {
                if goals.is_empty() {
                    return Err(Error::Empty {
                        what: "demonstrated final poses",
                    });
                }
                let mean =
                    goals.iter().map(|g| g.position).sum::<Vector3<f64>>() / goals.len() as f64;
                // The face whose plane is nearest the mean final position.
                let axis = (0..3)
                    .min_by(|&a, &b| {
                        let d = |i: usize| (mean[i].abs() - half[i]).abs();
                        d(a).total_cmp(&d(b))
                    })
                    .unwrap_or(0);
                Self::BoxFace { axis, half }
            }
            Shape::None => Self::None,
        })
    }
}

/// The best match of a final pose among the demonstrated ones (criterion 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoseMatch {
    /// The demonstrated final pose matched (0-based).
    pub goal: usize,
    /// Whether it is matched turned by pi about the approach axis.
    pub flipped: bool,
    /// Position error after the symmetry, metres.
    pub position_error_m: f64,
    /// Orientation error after the symmetry, degrees.
    pub orientation_error_deg: f64,
}

impl PoseMatch {
    /// `max(position error / tolerance, orientation error / tolerance)`: at most 1 when both
    /// are met.
    pub fn score(&self) -> f64 {
        (self.position_error_m / POSITION_TOLERANCE)
            .max(self.orientation_error_deg / ORIENTATION_TOLERANCE_DEG)
    }

    /// Both tolerances met.
    pub fn meets(&self) -> bool {
        self.position_error_m <= POSITION_TOLERANCE
            && self.orientation_error_deg <= ORIENTATION_TOLERANCE_DEG
    }
}

fn angle_deg(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b).to_degrees()
}

/// The best `(position error, orientation error in degrees)` of `f` against `g` under the
/// symmetry.
fn compare(symmetry: &Symmetry, f: &Pose3, g: &Pose3) -> (f64, f64) {
    match *symmetry {
        Symmetry::None | Symmetry::PlanarHinge => (
            (f.position - g.position).norm(),
            angle_deg(&f.orientation, &g.orientation),
        ),
        Symmetry::AboutZ | Symmetry::Planar => {
            let err = |theta: f64| {
                let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
                (
                    (f.position - r * g.position).norm(),
                    angle_deg(&f.orientation, &(r * g.orientation)),
                )
            };
            let score = |theta: f64| {
                let (p, a) = err(theta);
                (p / POSITION_TOLERANCE).max(a / ORIENTATION_TOLERANCE_DEG)
            };
            let step = 0.5f64.to_radians();
            let n = (std::f64::consts::TAU / step).round() as usize;
            let best = (0..n)
                .map(|i| i as f64 * step)
                .min_by(|a, b| score(*a).total_cmp(&score(*b)))
                .unwrap_or(0.0);
            // Golden section on the bracket around the best grid angle.
            let refined = golden_section(score, best - step, best + step, 40);
            let theta = if score(refined) <= score(best) {
                refined
            } else {
                best
            };
            err(theta)
        }
        Symmetry::AboutCentre => {
            let c_f = f.orientation.inverse() * (-f.position);
            let c_g = g.orientation.inverse() * (-g.position);
            let (nf, ng) = (c_f.norm(), c_g.norm());
            let angle = if nf > 0.0 && ng > 0.0 {
                (c_f / nf)
                    .dot(&(c_g / ng))
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees()
            } else {
                0.0
            };
            ((nf - ng).abs(), angle)
        }
        Symmetry::BoxFace { axis, half } => {
            let mut moved = g.position;
            for i in (0..3).filter(|&i| i != axis) {
                moved[i] = f.position[i].clamp(-half[i], half[i]);
            }
            (
                (f.position - moved).norm(),
                angle_deg(&f.orientation, &g.orientation),
            )
        }
        Symmetry::Hinge { axis, half_extent } => {
            let along = axis.dot(&g.position);
            let target = axis.dot(&f.position);
            let t = if half_extent.is_finite() {
                target.clamp(-half_extent, half_extent) - along
            } else {
                target - along
            };
            (
                (f.position - (g.position + axis * t)).norm(),
                angle_deg(&f.orientation, &g.orientation),
            )
        }
    }
}

/// The best match of the final pose `f` among `goals` under `symmetry` (criterion 1): the
/// lowest [`PoseMatch::score`] over goals and the pi flip (not for planar tasks). Errors on no
/// goals.
pub fn match_final_pose(symmetry: &Symmetry, f: &Pose3, goals: &[Pose3]) -> Result<PoseMatch> {
    let flip = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    let flips: &[bool] = if matches!(symmetry, Symmetry::Planar | Symmetry::PlanarHinge) {
        &[false]
    } else {
        &[false, true]
    };
    let mut best: Option<PoseMatch> = None;
    for (k, g) in goals.iter().enumerate() {
        for &flipped in flips {
            let g = if flipped {
                Pose3 {
                    position: g.position,
                    orientation: g.orientation * flip,
                }
            } else {
                *g
            };
            let (p, a) = compare(symmetry, f, &g);
            let m = PoseMatch {
                goal: k,
                flipped,
                position_error_m: p,
                orientation_error_deg: a,
            };
            if best.is_none_or(|b| m.score() < b.score()) {
                best = Some(m);
            }
        }
    }
    best.ok_or(Error::Empty {
        what: "demonstrated final poses",
    })
}

/// The opening check of criterion 2 on the tool centre point's positions (object frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Opening {
    /// The largest angle about the hinge swept within the tolerance of the radius, degrees.
    pub reached_deg: f64,
    /// The largest deviation of the distance to the axis from the radius from the first sample
    /// at the radius until the lid counts as opened (or the last sample at the radius; without
    /// any, the closest approach), metres.
    pub radius_deviation_m: f64,
    /// Whether the angle reached [`OPENING_FRACTION`] of the demonstrated opening.
    pub opened: bool,
}

/// Criterion 2 along `positions`: the largest angle about the hinge swept in one stretch of
/// consecutive positions within [`HINGE_RADIUS_TOLERANCE`] of the radius (the angle unwrapped;
/// the sweep at a position is its distance from the stretch's extreme angle so far, so an
/// approach along the lid towards its closed edge does not count against the opening that
/// follows). Opened when that sweep reaches [`OPENING_FRACTION`] of the demonstrated opening.
/// The deviation is the largest distance from the radius between the first position at the
/// radius and the point where the lid counts as opened (or the last position at the radius);
/// without any position at the radius it is the closest approach to it.
pub fn check_opening(hinge: &Hinge, positions: &[Vector3<f64>]) -> Result<Opening> {
    hinge.validate()?;
    let a = Vector3::from(hinge.axis).normalize();
    let o = Vector3::from(hinge.point);
    let radial = |p: &Vector3<f64>| {
        let v = p - o;
        v - a * a.dot(&v)
    };
    if positions.is_empty() {
        return Err(Error::Empty {
            what: "positions to check the opening on",
        });
    }
    let off = |p: &Vector3<f64>| (radial(p).norm() - hinge.radius).abs();
    let at_radius = |p: &Vector3<f64>| off(p) <= HINGE_RADIUS_TOLERANCE;
    let (Some(first), Some(last)) = (
        positions.iter().position(at_radius),
        positions.iter().rposition(at_radius),
    ) else {
        return Ok(Opening {
            reached_deg: 0.0,
            radius_deviation_m: positions.iter().map(off).fold(f64::INFINITY, f64::min),
            opened: false,
        });
    };
    let goal = OPENING_FRACTION * hinge.opening_deg;
    let mut angle = 0.0f64;
    let mut prev = radial(&positions[first]);
    // The current stretch's extreme angles.
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    let (mut reached, mut deviation) = (0.0f64, 0.0f64);
    let mut opened = false;
    let mut end = last;
    let mut in_stretch = false;
    for (i, p) in positions.iter().enumerate().skip(first) {
        let r = radial(p);
        // Signed increment of the angle about `a` from the previous radial vector.
        angle += a.dot(&prev.cross(&r)).atan2(prev.dot(&r));
        prev = r;
        if !at_radius(p) {
            in_stretch = false;
            continue;
        }
        if !in_stretch {
            (lo, hi, in_stretch) = (angle, angle, true);
        }
        lo = lo.min(angle);
        hi = hi.max(angle);
        reached = reached.max((angle - lo).max(hi - angle).to_degrees());
        if reached >= goal {
            opened = true;
            end = i;
            break;
        }
    }
    for p in &positions[first..=end] {
        deviation = deviation.max(off(p));
    }
    Ok(Opening {
        reached_deg: reached,
        radius_deviation_m: deviation,
        opened,
    })
}

/// What a trial did, in the object frame, for [`judge`].
#[derive(Debug, Clone)]
pub struct TrialPath<'a> {
    /// The tool centre point's poses at the logged samples (from the joint states by FK).
    pub poses: &'a [Pose3],
    /// The last command.
    pub final_command: Pose3,
    /// The first joint outside its limits, if any: `(joint, q, lo, hi)`.
    pub limit_violation: Option<(String, f64, f64, f64)>,
}

/// The verdict on one trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// All four criteria met.
    pub success: bool,
    /// The lowest-numbered criterion that failed (1-4).
    pub failed_criterion: Option<u8>,
    /// By how much it failed, in words with the numbers.
    pub reason: String,
    /// Criterion 1's match.
    pub pose: PoseMatch,
    /// The lowest signed distance to the primitive over the trial (`None` without one), metres.
    pub min_signed_distance_m: Option<f64>,
    /// Criterion 2's check, for articulated objects.
    pub opening: Option<Opening>,
}

/// Judges a trial against the four criteria (module docs).
pub fn judge(
    spec: &ObjectSpec,
    dimension: Dimension,
    goals: &[Pose3],
    path: &TrialPath<'_>,
) -> Result<Verdict> {
    let symmetry = Symmetry::of(spec, dimension, goals)?;
    let shape = Shape::from_spec(spec)?;
    let Some(last) = path.poses.last() else {
        return Err(Error::Empty {
            what: "poses of the trial",
        });
    };
    let pose = match_final_pose(&symmetry, last, goals)?;
    let opening = match &spec.hinge {
        Some(h) => {
            let positions: Vec<Vector3<f64>> = path.poses.iter().map(|p| p.position).collect();
            Some(check_opening(h, &positions)?)
        }
        None => None,
    };
    let min_signed_distance_m = path
        .poses
        .iter()
        .filter_map(|p| shape.signed_distance(&p.position))
        .reduce(f64::min);
    let tracking_p = (path.final_command.position - last.position).norm();
    let tracking_a = angle_deg(&path.final_command.orientation, &last.orientation);
    let failure: Option<(u8, String)> = if !pose.meets() {
        Some((
            1,
            format!(
                "final pose {:.1} mm and {:.1} deg from demonstration {} (tolerances {:.0} mm, {:.0} deg)",
                pose.position_error_m * 1e3,
                pose.orientation_error_deg,
                pose.goal,
                POSITION_TOLERANCE * 1e3,
                ORIENTATION_TOLERANCE_DEG
            ),
        ))
    } else if let Some(o) = opening.filter(|o| !o.opened) {
        let goal = spec.hinge.map_or(0.0, |h| OPENING_FRACTION * h.opening_deg);
        Some((
            2,
            format!(
                "opened {:.1} deg within {:.0} mm of the hinge radius of the {goal:.1} needed (strayed up to {:.1} mm from it)",
                o.reached_deg,
                HINGE_RADIUS_TOLERANCE * 1e3,
                o.radius_deviation_m * 1e3
            ),
        ))
    } else if let Some(d) = min_signed_distance_m.filter(|d| *d < -PENETRATION_TOLERANCE) {
        Some((
            3,
            format!(
                "entered the {} by {:.1} mm (tolerance {:.0} mm)",
                spec.primitive,
                -d * 1e3,
                PENETRATION_TOLERANCE * 1e3
            ),
        ))
    } else if let Some((joint, q, lo, hi)) = &path.limit_violation {
        Some((
            4,
            format!("joint `{joint}` at {q} outside its limits [{lo}, {hi}]"),
        ))
    } else if tracking_p >= TRACKING_POSITION_TOLERANCE
        || tracking_a >= TRACKING_ORIENTATION_TOLERANCE_DEG
    {
        Some((
            4,
            format!(
                "final tracking error {:.1} mm and {:.1} deg (tolerances {:.0} mm, {:.0} deg)",
                tracking_p * 1e3,
                tracking_a,
                TRACKING_POSITION_TOLERANCE * 1e3,
                TRACKING_ORIENTATION_TOLERANCE_DEG
            ),
        ))
    } else {
        None
    };
    Ok(Verdict {
        success: failure.is_none(),
        failed_criterion: failure.as_ref().map(|f| f.0),
        reason: failure.map(|f| f.1).unwrap_or_default(),
        pose,
        min_signed_distance_m,
        opening,
    })
}

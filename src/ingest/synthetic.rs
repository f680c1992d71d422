//! Seeded synthetic demonstrations following the paper's experiments (Sec. 5.2-5.5, Appendix
//! B.1), written as recordings: the bundled default data of the main job.
//!
//! Every demonstration is a sequence of key poses in the object frame, joined by smooth
//! (smoothstep) motions with pauses at the key poses, sampled at 50 Hz, plus per-sample jitter
//! (1 mm, 0.5 degrees) and per-demonstration "habits" drawn once. All randomness comes from a
//! SplitMix64 generator seeded by `--seed` and the dataset's and demonstration's index, so the
//! same seed gives the same bytes.

use crate::error::{Error, Result, SettingsError};
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};

use crate::coords::{Dimension, Pose3};
use crate::object::ObjectSpec;
use crate::rng::Rng;
use crate::store::schema::TOPIC_DEMO_EE_POSE;
use crate::store::{RecordingKind, RecordingMeta, RecordingWriter};

/// The bundled synthetic datasets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Dataset {
    /// `planar-grasp`: six planar grasps of the chips can (paper Sec. 5.1).
    PlanarGrasp,
    /// `planar-box-opening`: one planar opening of a box lid about its hinge.
    PlanarBoxOpening,
    /// `grasp-3d`: grasps of a cylinder, a sphere and a box in 3-D.
    Grasp3d,
    /// `box-opening-3d`: 3-D openings of a box lid about its hinge.
    BoxOpening3d,
}

impl Dataset {
    /// Every dataset, in the order `generate --all` writes them.
    pub const ALL: [Dataset; 4] = [
        Self::PlanarGrasp,
        Self::PlanarBoxOpening,
        Self::Grasp3d,
        Self::BoxOpening3d,
    ];

    /// The name on the command line, in metadata and of the output folder.
    pub fn name(self) -> &'static str {
        match self {
            Self::PlanarGrasp => "planar-grasp",
            Self::PlanarBoxOpening => "planar-box-opening",
            Self::Grasp3d => "grasp-3d",
            Self::BoxOpening3d => "box-opening-3d",
        }
    }

    /// Whether its poses are planar or spatial.
    pub fn dimension(self) -> Dimension {
        match self {
            Self::PlanarGrasp | Self::PlanarBoxOpening => Dimension::Planar,
            Self::Grasp3d | Self::BoxOpening3d => Dimension::Spatial,
        }
    }
}

impl std::fmt::Display for Dataset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Dataset {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|d| d.name() == s)
            .ok_or_else(|| {
                SettingsError::Invalid {
                    field: "dataset",
                    reason: format!(
                        "unknown dataset `{s}` (known: {})",
                        Self::ALL.map(Dataset::name).join(", ")
                    ),
                }
                .into()
            })
    }
}

/// Sampling period, ns (50 Hz).
const DT_NS: u64 = 20_000_000;

/// A key pose: where to go, how long the motion there takes and how long to pause.
struct Key {
    pose: Pose3,
    move_s: f64,
    pause_s: f64,
    /// Orientation jitter (rad) while moving towards and pausing at this key.
    jitter: f64,
    /// Move along a circle about the object's x axis (a hinge) instead of a straight line.
    arc_x: bool,
}

fn smoothstep(s: f64) -> f64 {
    s * s * (3.0 - 2.0 * s)
}

/// Samples the motion through `keys` (the first is the start) at 50 Hz with jitter.
fn sample(keys: &[Key], rng: &mut Rng) -> Vec<Pose3> {
    let mut out = Vec::new();
    let mut push = |p: Pose3, jitter: f64, rng: &mut Rng| {
        out.push(Pose3 {
            position: p.position
                + Vector3::new(rng.normal(0.001), rng.normal(0.001), rng.normal(0.001)),
            orientation: p.orientation * rng.rotation(jitter),
        });
    };
    let dt = DT_NS as f64 * 1e-9;
    for (i, k) in keys.iter().enumerate() {
        if i > 0 {
            let a = &keys[i - 1].pose;
            let n = (k.move_s / dt).round().max(1.0) as usize;
            for j in 1..=n {
                let s = smoothstep(j as f64 / n as f64);
                let p = if k.arc_x {
                    // The rotation about x taking a's (y, z) direction to k's.
                    let angle = |p: &Vector3<f64>| p.z.atan2(-p.y);
                    let turn = angle(&k.pose.position) - angle(&a.position);
                    let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -s * turn);
                    Pose3 {
                        position: r * a.position,
                        orientation: r * a.orientation,
                    }
                } else {
                    Pose3 {
                        position: a.position.lerp(&k.pose.position, s),
                        orientation: a.orientation.slerp(&k.pose.orientation, s),
                    }
                };
                push(p, k.jitter, rng);
            }
        }
        for _ in 0..(k.pause_s / dt).round() as usize {
            push(k.pose, k.jitter, rng);
        }
    }
    out
}

/// The gripper's approach axis (its z) pointing along `dir` (unit), with its y axis as close to
/// `up`-orthogonal as possible: fingers close horizontally for side grasps.
fn pointing(dir: &Vector3<f64>, twist: f64) -> UnitQuaternion<f64> {
    let z = dir.normalize();
    let helper = if z.z.abs() < 0.9 {
        Vector3::z()
    } else {
        Vector3::x()
    };
    let y = z.cross(&helper).normalize();
    let x = y.cross(&z);
    let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
    UnitQuaternion::from_matrix(&m) * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), twist)
}

fn key(
    position: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
    move_s: f64,
    pause_s: f64,
    jitter: f64,
) -> Key {
    Key {
        pose: Pose3 {
            position,
            orientation,
        },
        move_s,
        pause_s,
        jitter,
        arc_x: false,
    }
}

/// One object of `grasp-3d`: its name, primitive and a generator of one demonstration's keys.
struct Object {
    name: &'static str,
    spec: &'static str,
    keys: fn(&mut Rng) -> Vec<Key>,
}

/// Four stages for every grasp: the start far away, a way point, the pre-grasp and the grasp
/// (the demonstrations end at the grasp, as in the paper's Fig. 9).
fn side_grasp(dir: Vector3<f64>, grasp: Vector3<f64>, rng: &mut Rng) -> Vec<Key> {
    let d = dir.normalize();
    let q = pointing(&-d, 0.0);
    let start =
        grasp + d * 0.35 + Vector3::new(rng.normal(0.02), rng.normal(0.02), 0.1 + rng.normal(0.02));
    let way = grasp + d * 0.22 + Vector3::new(0.0, 0.0, 0.04);
    vec![
        key(
            start,
            pointing(&(grasp - start), 0.0) * rng.rotation(0.15),
            0.0,
            0.4,
            0.08,
        ),
        key(way, pointing(&(grasp - way), 0.0), 1.0, 0.2, 0.05),
        key(grasp + d * 0.10, q, 0.8, 0.3, 0.02),
        key(grasp, q, 0.7, 0.6, 0.01),
    ]
}

fn chips_can(rng: &mut Rng) -> Vec<Key> {
    // Side grasp from any direction around the can (radius 3.75 cm), at a habitual height.
    let theta = rng.uniform(-PI, PI);
    let dir = Vector3::new(theta.cos(), theta.sin(), 0.0);
    side_grasp(
        dir,
        dir * 0.0375 + Vector3::new(0.0, 0.0, 0.03 + rng.normal(0.01)),
        rng,
    )
}

fn baseball(rng: &mut Rng) -> Vec<Key> {
    // Towards the centre of a ball (radius 3.66 cm) from directions over the upper hemisphere.
    let az = rng.uniform(-PI, PI);
    let colat = rng.uniform(0.15 * FRAC_PI_2, 0.95 * FRAC_PI_2);
    let dir = Vector3::new(colat.sin() * az.cos(), colat.sin() * az.sin(), colat.cos());
    let grasp = dir * 0.0366;
    // The twist follows the frame transported from the pole (the gripper pointing down there):
    // a human turning the wrist around the ball.
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &dir)
        .unwrap_or_else(UnitQuaternion::identity)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
    let start = dir * 0.40 + Vector3::new(rng.normal(0.02), rng.normal(0.02), 0.05);
    vec![
        key(
            start,
            pointing(&-start, 0.0) * rng.rotation(0.15),
            0.0,
            0.4,
            0.08,
        ),
        key(dir * 0.25, q * rng.rotation(0.05), 1.0, 0.2, 0.05),
        key(dir * 0.12, q, 0.8, 0.3, 0.02),
        key(grasp, q, 0.7, 0.6, 0.01),
    ]
}

fn bowl(rng: &mut Rng) -> Vec<Key> {
    // The rim (radius 8 cm, 5.5 cm high) from above, anywhere around, fingers across the rim.
    let theta = rng.uniform(-PI, PI);
    let rim = Vector3::new(0.08 * theta.cos(), 0.08 * theta.sin(), 0.0275);
    // Pointing down, the gripper's y axis (the fingers' closing direction) is
    // `(-sin t, -cos t, 0)` for a twist `t` about the approach axis; `t = -theta - pi/2` makes it
    // the rim's radial direction `(cos theta, sin theta, 0)`: the fingers straddle the rim at
    // every angle (a twist of `theta` turned them by `-2 theta` relative to the rim).
    let q = pointing(&-Vector3::z(), -theta - FRAC_PI_2);
    let start = rim * 3.0 + Vector3::new(0.0, 0.0, 0.30 + rng.normal(0.02));
    vec![
        key(start, q * rng.rotation(0.15), 0.0, 0.4, 0.08),
        key(
            rim * 1.8 + Vector3::new(0.0, 0.0, 0.2),
            q * rng.rotation(0.05),
            1.0,
            0.2,
            0.05,
        ),
        key(rim + Vector3::new(0.0, 0.0, 0.10), q, 0.8, 0.3, 0.02),
        key(rim, q, 0.7, 0.6, 0.01),
    ]
}

/// Four stages of a grasp on a flat face with outward normal `normal` (unit, horizontal) at
/// `grasp` on the face. The hand stays square to the face (approach axis along `-normal`) and
/// moves along lines parallel to it: the start and the way point are offset along the face by a
/// habit drawn once per demonstration, and the grasp point lies anywhere on the face. The
/// spread is a translation with a constant orientation, which Cartesian coordinates describe
/// best (the paper selects `M_1` for its prismatic objects, Sec. 5.5).
///
/// The hand's x axis points down the face (a twist of pi about the approach axis; the same grasp
/// for a parallel gripper): the start lies above the grasp, so a robot that starts with its
/// x axis pointing away from its base, as the Panda's home does, finds the grasp away from its
/// base rather than under its shoulder (with the twist 0 the trials' placement put most grasps
/// out of the Panda's reach).
fn face_grasp(normal: Vector3<f64>, grasp: Vector3<f64>, rng: &mut Rng) -> Vec<Key> {
    let d = normal.normalize();
    let q = pointing(&-d, PI);
    let along = d.cross(&Vector3::z()).normalize();
    let habit = along * rng.normal(0.10) + Vector3::z() * rng.normal(0.04);
    let start = grasp + d * 0.35 + habit + Vector3::new(0.0, 0.0, 0.1);
    let way = grasp + d * 0.22 + habit * 0.3;
    vec![
        key(start, q * rng.rotation(0.05), 0.0, 0.4, 0.04),
        key(way, q * rng.rotation(0.03), 1.0, 0.2, 0.04),
        key(grasp + d * 0.10, q, 0.8, 0.3, 0.02),
        key(grasp, q, 0.7, 0.6, 0.01),
    ]
}

fn rubiks_cube(rng: &mut Rng) -> Vec<Key> {
    // The front face (x = +2.85 cm) of a 5.7 cm cube, anywhere on it.
    let grasp = Vector3::new(
        0.0285,
        rng.uniform(-0.012, 0.012),
        rng.uniform(-0.015, 0.015),
    );
    face_grasp(Vector3::x(), grasp, rng)
}

fn cracker_box(rng: &mut Rng) -> Vec<Key> {
    // The wide face (x = +3 cm) of a 6 x 15.8 x 21 cm box, anywhere along its width and height.
    let grasp = Vector3::new(0.03, rng.uniform(-0.05, 0.05), rng.uniform(-0.06, 0.06));
    face_grasp(Vector3::x(), grasp, rng)
}

fn pitcher_handle(rng: &mut Rng) -> Vec<Key> {
    // The handle: a 2 x 3 x 12 cm bar, grasped on its back face (y = -1.5 cm) along its height.
    let grasp = Vector3::new(rng.uniform(-0.004, 0.004), -0.015, rng.uniform(-0.04, 0.04));
    face_grasp(-Vector3::y(), grasp, rng)
}

const OBJECTS: [Object; 6] = [
    Object {
        name: "chips_can",
        spec: "cylinder:radius=0.0375,height=0.23",
        keys: chips_can,
    },
    Object {
        name: "baseball",
        spec: "sphere:radius=0.0366",
        keys: baseball,
    },
    Object {
        name: "bowl",
        spec: "cylinder:radius=0.08,height=0.055",
        keys: bowl,
    },
    Object {
        name: "rubiks_cube",
        spec: "box:x=0.057,y=0.057,z=0.057",
        keys: rubiks_cube,
    },
    Object {
        name: "cracker_box",
        spec: "box:x=0.06,y=0.158,z=0.21",
        keys: cracker_box,
    },
    Object {
        name: "pitcher_handle",
        spec: "box:x=0.02,y=0.03,z=0.12",
        keys: pitcher_handle,
    },
];

fn planar_pose(x: f64, y: f64, heading: f64) -> Pose3 {
    Pose3 {
        position: Vector3::new(x, y, 0.0),
        orientation: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading),
    }
}

/// Planar grasp: three via points at radii 0.35, 0.22 and 0.10 m along one direction, the
/// gripper pointing at the object with noise decreasing from 0.25 to 0.02 rad.
fn planar_grasp(rng: &mut Rng) -> Vec<Key> {
    let theta = rng.uniform(-PI, PI);
    let keys = [(0.35, 0.25), (0.22, 0.08), (0.10, 0.02)];
    keys.iter()
        .enumerate()
        .map(|(i, (r, noise))| {
            let th = theta + rng.normal(0.02);
            let mut p = planar_pose(r * th.cos(), r * th.sin(), th + PI + rng.normal(*noise));
            p.position.z = 0.0;
            Key {
                pose: p,
                move_s: if i == 0 { 0.0 } else { 1.0 },
                pause_s: 0.6,
                jitter: 0.0,
                arc_x: false,
            }
        })
        .collect()
}

/// The planar lid's handle radius, metres.
pub const PLANAR_LID_RADIUS: f64 = 0.2;
/// The planar lid's demonstrated opening, degrees.
pub const PLANAR_LID_OPENING_DEG: f64 = 100.0;

/// Planar box opening: the gripper on the lid's edge 0.2 m from the hinge, pausing, sweeping
/// 100 degrees at constant radius, pausing.
fn planar_box_arc(rng: &mut Rng) -> Vec<Pose3> {
    let r = PLANAR_LID_RADIUS;
    let mut out = Vec::new();
    let dt = DT_NS as f64 * 1e-9;
    let pose = |a: f64, rng: &mut Rng| {
        let rr = r + rng.normal(0.001);
        planar_pose(rr * a.cos(), rr * a.sin(), a + PI + rng.normal(0.01))
    };
    for _ in 0..(0.8 / dt) as usize {
        out.push(pose(0.0, rng));
    }
    let n = (2.0 / dt) as usize;
    for j in 1..=n {
        out.push(pose(
            PLANAR_LID_OPENING_DEG.to_radians() * smoothstep(j as f64 / n as f64),
            rng,
        ));
    }
    for _ in 0..(0.8 / dt) as usize {
        out.push(pose(PLANAR_LID_OPENING_DEG.to_radians(), rng));
    }
    out
}

/// The 3-D box's lid depth: the radius of the handle's arc about the hinge, metres.
pub const LID_DEPTH: f64 = 0.15;
/// The 3-D box's demonstrated opening, degrees.
pub const LID_OPENING_DEG: f64 = 90.0;

/// Box opening in 3-D: the hinge is the object frame's x axis, the lid [`LID_DEPTH`] deep, its
/// front edge towards -y; the person stands in front of the box, the hinge on its far side.
/// The hand starts above the lid, its x axis pointing away from the person (towards the hinge,
/// as the Panda's home points it away from the base), grasps the lid's front edge at a point
/// spread along its 0.3 m length, opens it by [`LID_OPENING_DEG`] at constant radius, and
/// withdraws. The start is 0.15 m above the lid, 5 cm in from the edge. (The hand once pointed
/// its x axis towards the person: the trials' placement then put the hinge under the Panda's
/// base; with the hinge beyond the lid, a lid 0.25 m deep opened by 110 degrees from 0.25 m
/// above put the opened handle out of the Panda's reach and past its wrist's limit.)
fn box_opening(rng: &mut Rng, k: usize, n: usize) -> Vec<Key> {
    let along = -0.12 + 0.24 * (k as f64 + 0.5) / n as f64 + rng.normal(0.01);
    let r = LID_DEPTH;
    let edge = |a: f64| Vector3::new(along, -r * a.cos(), r * a.sin());
    // Gripper pointing down at the closed lid, its x axis towards the hinge (+y), then following
    // the lid's normal as it turns.
    let q = |a: f64| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -a)
            * pointing(&-Vector3::z(), -FRAC_PI_2)
    };
    let start = edge(0.0) + Vector3::new(rng.normal(0.02), 0.05 + rng.normal(0.02), 0.15);
    let mut keys = vec![
        key(start, q(0.0) * rng.rotation(0.1), 0.0, 0.3, 0.05),
        key(
            edge(0.0) + Vector3::new(0.0, 0.0, 0.01),
            q(0.0),
            1.0,
            0.4,
            0.01,
        ),
    ];
    let opened = LID_OPENING_DEG.to_radians();
    keys.push(Key {
        arc_x: true,
        ..key(edge(opened), q(opened), 1.8, 0.3, 0.01)
    });
    let a = opened;
    keys.push(key(
        edge(a) + (edge(a) - Vector3::new(along, 0.0, 0.0)).normalize() * 0.1,
        q(a),
        0.8,
        0.3,
        0.02,
    ));
    keys
}

/// A dataset written by [`generate`].
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    /// The dataset.
    pub dataset: String,
    /// The recordings written.
    pub files: Vec<PathBuf>,
}

fn write_demo(
    out: &Path,
    name: &str,
    poses: &[Pose3],
    meta: &RecordingMeta,
    force: bool,
) -> Result<PathBuf> {
    let path = out.join(format!("{name}.mcap"));
    let mut w = RecordingWriter::create(&path, force)?;
    w.write_meta(meta)?;
    for (i, p) in poses.iter().enumerate() {
        w.write_pose(TOPIC_DEMO_EE_POSE, "object", i as u64 * DT_NS, p)?;
    }
    w.finish()
}

/// Writes `dataset` into `out/<dataset>/` with `seed`; returns the files written.
pub fn generate(dataset: Dataset, seed: u64, out: &Path, force: bool) -> Result<Generated> {
    let g = Generator {
        dataset,
        seed,
        index: Dataset::ALL
            .iter()
            .position(|d| *d == dataset)
            .unwrap_or_default(),
        dir: out.join(dataset.name()),
        force,
    };
    std::fs::create_dir_all(&g.dir).map_err(|source| Error::Io {
        path: g.dir.clone(),
        source,
    })?;
    let files = match dataset {
        Dataset::PlanarGrasp => g.planar_grasps()?,
        Dataset::PlanarBoxOpening => g.planar_lid()?,
        Dataset::Grasp3d => g.grasps_3d()?,
        Dataset::BoxOpening3d => g.lids_3d()?,
    };
    Ok(Generated {
        dataset: dataset.to_string(),
        files,
    })
}

/// What the demonstrations of one dataset are written with.
struct Generator {
    dataset: Dataset,
    seed: u64,
    /// The dataset's place in [`Dataset::ALL`], which separates the datasets' streams.
    index: usize,
    /// `out/<dataset>`.
    dir: PathBuf,
    force: bool,
}

impl Generator {
    /// The metadata of a demonstration of `task` with the object `spec`.
    fn meta(&self, task: &str, spec: &str) -> Result<RecordingMeta> {
        let dataset = self.dataset;
        let mut m = RecordingMeta::new(
            RecordingKind::Demonstration,
            &format!("geomimic generate {dataset}"),
            "",
        );
        m.task = task.to_string();
        m.object = spec.parse::<ObjectSpec>()?;
        m.seed = Some(self.seed);
        m.extra.insert("dataset".into(), dataset.name().to_string());
        m.dimension = dataset.dimension();
        Ok(m)
    }

    /// The random stream of demonstration `k` of the dataset.
    fn rng(&self, k: u64) -> Rng {
        Rng::new(
            self.seed
                ^ (self.index as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03)
                ^ k.wrapping_mul(0x8CB9_2BA7_2F3D_8DD7),
        )
    }

    /// Writes one demonstration `name` of the dataset's folder.
    fn write(&self, name: &str, poses: &[Pose3], meta: &RecordingMeta) -> Result<PathBuf> {
        write_demo(&self.dir, name, poses, meta, self.force)
    }

    /// Six planar grasps of the chips can, headings pure rotations about z.
    fn planar_grasps(&self) -> Result<Vec<PathBuf>> {
        let mut files = Vec::new();
        let mut m = self.meta("grasp", "cylinder:radius=0.0375,height=0.23")?;
        m.object.name = "chips_can".into();

        for k in 0..6 {
            let mut rng = self.rng(k);
            let poses = sample(&planar_grasp(&mut rng), &mut rng);
            let poses: Vec<Pose3> = poses
                .into_iter()
                .map(|mut p| {
                    p.position.z = 0.0;
                    // Keep the heading a pure rotation about z.
                    let yaw = p.to_planar().heading;
                    p.orientation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
                    p
                })
                .collect();
            files.push(self.write(&format!("demo-{}", k + 1), &poses, &m)?);
        }
        Ok(files)
    }

    /// One planar opening of the box's lid about z.
    fn planar_lid(&self) -> Result<Vec<PathBuf>> {
        let mut files = Vec::new();
        let mut m = self.meta("box-opening", "box:x=0.3,y=0.2,z=0.1")?;
        m.object.name = "box_lid".into();
        // The lid turns about z through the origin (the planar rotation), 0.2 m handle.
        m.object.hinge = Some(crate::object::Hinge {
            axis: [0.0, 0.0, 1.0],
            point: [0.0, 0.0, 0.0],
            radius: PLANAR_LID_RADIUS,
            opening_deg: PLANAR_LID_OPENING_DEG,
        });

        let mut rng = self.rng(0);
        files.push(self.write("demo-1", &planar_box_arc(&mut rng), &m)?);
        Ok(files)
    }

    /// Six grasps of each object of [`OBJECTS`].
    fn grasps_3d(&self) -> Result<Vec<PathBuf>> {
        let mut files = Vec::new();
        for (oi, o) in OBJECTS.iter().enumerate() {
            let mut m = self.meta("grasp", o.spec)?;
            m.object.name = o.name.into();
            for k in 0..6 {
                let mut rng = self.rng((oi * 6 + k) as u64);
                let keys = (o.keys)(&mut rng);
                let poses = sample(&keys, &mut rng);
                files.push(self.write(&format!("{}-demo-{}", o.name, k + 1), &poses, &m)?);
            }
        }
        Ok(files)
    }

    /// Six openings of the box's lid about x.
    fn lids_3d(&self) -> Result<Vec<PathBuf>> {
        let mut files = Vec::new();
        let mut m = self.meta("box-opening", "box:x=0.3,y=0.15,z=0.1")?;
        m.object.name = "box_lid".into();
        m.object.hinge = Some(crate::object::Hinge {
            axis: [1.0, 0.0, 0.0],
            point: [0.0, 0.0, 0.0],
            radius: LID_DEPTH,
            opening_deg: LID_OPENING_DEG,
        });
        for k in 0..6 {
            let mut rng = self.rng(k as u64);
            let keys = box_opening(&mut rng, k, 6);
            let poses = sample(&keys, &mut rng);
            files.push(self.write(&format!("demo-{}", k + 1), &poses, &m)?);
        }
        Ok(files)
    }
}

//! The bundle's Rerun recording (`<name>.rrd`, DESIGN "Report bundles"): the object, the
//! demonstrations coloured by stage, each stage's Gaussian, the references, and every recorded
//! trial on the `sim_time` timeline (the robot's links, the tool centre point's trail, the
//! command, the applied force, scalars under `plots/`).
//!
//! Entity paths: `world/object`, `world/robot/<link>`, `world/demos/<take>`,
//! `world/stages/<i>`, `world/reference/<system>`, `world/trials/<strategy>/<k>`,
//! `world/command`, `world/force`, `plots/<quantity>/<strategy>`. Timelines:
//! - `phase`: a sequence in thousandths of the phase (Rerun's timelines are integers or
//!   times), carrying each demonstration's and each reference's current pose;
//! - `sim_time`: the recorded trials one after another (in the order of
//!   [`read_runs`](crate::replay::runs::read_runs)), each starting [`GAP`] seconds after the
//!   previous one ends, so that one robot replays them all.
//!
//! Demonstrations, stages and references are in the object frame; their parents
//! (`world/object`, `world/demos`, `world/stages`, `world/reference`) carry the object's pose
//! in the world on `sim_time` from each trial's start, so on that timeline everything is in the
//! robot's base frame. Trails are static line strips in the world frame, one point per
//! recorded pose.
//!
//! Same input, same content: every chunk and row id is a counter under a fixed time stamp, no
//! `log_time` or `log_tick` is added, and the recording id is the bundle's name. The file's
//! bytes still differ between two processes: Rerun 0.36's encoder writes each Arrow schema's
//! metadata from a hash map (in a per-process order) and gives the store-info message a random
//! row id, neither of which the SDK lets a caller set. The chunks decoded from two such files
//! are equal (tested).
//! Everything here is f64 until it is handed to Rerun as f32.

use crate::error::{Error, RerunError, Result};
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rerun::archetypes as ar;
use rerun::log::{Chunk, ChunkId, RowId, TimeColumn};
use rerun::{AsComponents, Color, TimePoint, Timeline};

use crate::coords::Dimension;
use crate::coords::{Pose3, System};
use crate::object::Shape;
use crate::replay::runs::RecordedRun;
use crate::robot::Robot;
use crate::skill::{Skill, TakeData};

/// Seconds between the end of one trial and the start of the next on `sim_time`.
pub const GAP: f64 = 0.5;
/// The fixed time stamp (2026-01-01T00:00:00Z, ns) in the upper half of every id.
const ID_TIME: u128 = 1_767_225_600_000_000_000;
/// Radius of the drawn robot links, metres.
const LINK_RADIUS: f32 = 0.04;
/// Metres of arrow per newton of applied force.
const FORCE_SCALE: f64 = 0.01;

/// Builds chunks with ids from a counter and sends them to a recording held in memory.
struct Writer {
    rec: rerun::RecordingStream,
    storage: rerun::sink::MemorySinkStorage,
    next: u64,
    path: PathBuf,
}

impl Writer {
    /// A recording with id `recording_id`, without properties or `log_time` (same content
    /// for the same input); `path` names it in errors.
    fn new(path: &Path, recording_id: &str) -> Result<Self> {
        let err = |e: rerun::RecordingStreamError| RerunError {
            path: path.to_path_buf(),
            source: Box::new(e),
        };
        let (rec, storage) = rerun::RecordingStreamBuilder::new("geomimic")
            .recording_id(recording_id.to_string())
            .send_properties(false)
            .memory()
            .map_err(err)?;
        rec.set_log_time_enabled(false);
        Ok(Self {
            rec,
            storage,
            next: 0,
            path: path.to_path_buf(),
        })
    }

    /// The recording as `.rrd` bytes.
    fn finish(self) -> Result<Vec<u8>> {
        self.rec.flush_blocking().map_err(|e| self.error(e))?;
        self.storage.drain_as_bytes().map_err(|e| self.error(e))
    }

    fn id(&mut self) -> u128 {
        self.next += 1;
        (ID_TIME << 64) | self.next as u128
    }

    fn error(&self, e: impl std::error::Error + Send + Sync + 'static) -> Error {
        RerunError {
            path: self.path.clone(),
            source: Box::new(e),
        }
        .into()
    }

    /// One chunk of `entity` with one row per `(time point, data)`.
    fn rows<A: AsComponents>(&mut self, entity: &str, rows: &[(TimePoint, A)]) -> Result<()> {
        if rows.is_empty() {
            return Ok(());
        }
        let mut b = Chunk::builder_with_id(ChunkId::from_u128(self.id()), entity);
        for (t, a) in rows {
            b = b.with_archetype(RowId::from_u128(self.id()), t.clone(), a);
        }
        let chunk = b.build().map_err(|e| self.error(e))?;
        self.rec.send_chunk(chunk);
        Ok(())
    }

    /// One chunk of `entity` built column by column: a row per entry of `times`, and the
    /// component `columns` of an archetype whose every component has one entry per row
    /// (`columns_of_unit_batches`). The same chunk as [`Self::rows`] of the rows, without
    /// serialising and joining each row on its own.
    fn columns(
        &mut self,
        entity: &str,
        times: TimeColumn,
        columns: rerun::SerializationResult<impl Iterator<Item = rerun::SerializedComponentColumn>>,
    ) -> Result<()> {
        let n = times.num_rows();
        if n == 0 {
            return Ok(());
        }
        let id = ChunkId::from_u128(self.id());
        let row_ids: Vec<RowId> = (0..n).map(|_| RowId::from_u128(self.id())).collect();
        let components = columns.map_err(|e| self.error(e))?.collect();
        let timelines = std::iter::once((*times.timeline().name(), times)).collect();
        let chunk =
            Chunk::from_native_row_ids(id, entity.into(), None, &row_ids, timelines, components)
                .map_err(|e| self.error(e))?;
        self.rec.send_chunk(chunk);
        Ok(())
    }

    /// Static data of `entity` (visible on every timeline at every time).
    fn fixed<A: AsComponents>(&mut self, entity: &str, a: A) -> Result<()> {
        self.rows(entity, &[(TimePoint::default(), a)])
    }
}

fn v32(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn colour(c: plotters::style::RGBColor) -> Color {
    Color::from_rgb(c.0, c.1, c.2)
}

fn quat(q: &UnitQuaternion<f64>) -> rerun::Quaternion {
    let q = q.quaternion();
    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

fn transform(p: &Pose3) -> ar::Transform3D {
    ar::Transform3D::from_translation(v32(&p.position)).with_quaternion(quat(&p.orientation))
}

fn sim_time(t: f64) -> TimePoint {
    TimePoint::from([(Timeline::new_duration("sim_time"), (t * 1e9).round() as i64)])
}

/// The `sim_time` column of the times `t` (s), as [`sim_time`] gives each.
fn sim_times(t: impl IntoIterator<Item = f64>) -> TimeColumn {
    TimeColumn::new_duration_nanos("sim_time", t.into_iter().map(|t| (t * 1e9).round() as i64))
}

/// The `phase` column (a sequence in thousandths) of the phases `s`.
fn phase_times(s: impl IntoIterator<Item = f64>) -> TimeColumn {
    TimeColumn::new_sequence("phase", s.into_iter().map(|s| (s * 1e3).round() as i64))
}

/// The object's primitive in its own frame.
fn log_object(w: &mut Writer, skill: &Skill) -> Result<()> {
    log_object_at(w, "world/object", skill)
}

/// The object's primitive at `entity` (in that entity's frame).
fn log_object_at(w: &mut Writer, entity: &str, skill: &Skill) -> Result<()> {
    let o = &skill.object;
    let grey = Color::from_unmultiplied_rgba(150, 150, 160, 200);
    // An object without its dimensions is drawn as a point at its origin.
    match Shape::from_spec(o).unwrap_or(Shape::None) {
        Shape::Cylinder { radius, height } => w.fixed(
            entity,
            ar::Cylinders3D::from_lengths_and_radii([height as f32], [radius as f32])
                .with_colors([grey])
                .with_labels([o.name.clone()]),
        ),
        Shape::Sphere { radius } => w.fixed(
            entity,
            ar::Ellipsoids3D::from_radii([radius as f32])
                .with_colors([grey])
                .with_labels([o.name.clone()]),
        ),
        Shape::Box { half } => w.fixed(
            entity,
            ar::Boxes3D::from_half_sizes([[half.x as f32, half.y as f32, half.z as f32]])
                .with_colors([grey])
                .with_labels([o.name.clone()]),
        ),
        Shape::None => w.fixed(
            entity,
            ar::Points3D::new([[0.0f32, 0.0, 0.0]])
                .with_radii([0.01f32])
                .with_colors([grey])
                .with_labels([o.name.clone()]),
        ),
    }
}

/// A take's stages: `(stage, first index, last index)` of each run of equal stage labels.
fn stage_runs(stage: &[usize]) -> Vec<(usize, usize, usize)> {
    let mut out: Vec<(usize, usize, usize)> = Vec::new();
    for (i, &s) in stage.iter().enumerate() {
        match out.last_mut() {
            Some(last) if last.0 == s => last.2 = i,
            _ => out.push((s, i, i)),
        }
    }
    out
}

fn log_demos(w: &mut Writer, skill: &Skill, takes: &[TakeData]) -> Result<()> {
    for take in takes {
        let stage = skill
            .assignments
            .iter()
            .find(|a| a.take == take.name)
            .map(|a| a.stage.clone())
            .unwrap_or_default();
        let pos: Vec<[f32; 3]> = take.samples.iter().map(|(_, p)| v32(&p.position)).collect();
        let runs = stage_runs(&stage);
        // Each run of one stage joins the next one's first point, so the strip is unbroken.
        let strips: Vec<Vec<[f32; 3]>> = runs
            .iter()
            .map(|&(_, a, b)| pos[a..=(b + 1).min(pos.len() - 1)].to_vec())
            .collect();
        let colours: Vec<Color> = runs
            .iter()
            .map(|&(s, _, _)| colour(super::figures::stage_colour(s)))
            .collect();
        let stem = take.name.strip_suffix(".mcap").unwrap_or(&take.name);
        let entity = format!("world/demos/{stem}");
        if strips.is_empty() {
            w.fixed(&entity, ar::LineStrips3D::new([pos.clone()]))?;
        } else {
            w.fixed(
                &entity,
                ar::LineStrips3D::new(strips)
                    .with_colors(colours)
                    .with_radii([0.0015f32]),
            )?;
        }
        let phases = take.phases();
        let n = phases.len().min(pos.len());
        w.columns(
            &format!("{entity}/pose"),
            phase_times(phases[..n].iter().copied()),
            ar::Points3D::new(pos[..n].iter().copied())
                .with_radii(vec![0.006f32; n])
                .columns_of_unit_batches(),
        )?;
    }
    Ok(())
}

/// The 1-sd ellipsoid of a Cartesian position covariance: half sizes and rotation from its
/// eigen-decomposition `Sigma = V diag(l) V^T` (half sizes `sqrt(l)`, `V` made right-handed).
fn ellipsoid(cov: &Matrix3<f64>) -> ([f32; 3], UnitQuaternion<f64>) {
    let e = cov.symmetric_eigen();
    let mut v = e.eigenvectors;
    if v.determinant() < 0.0 {
        v.set_column(2, &(-v.column(2)));
    }
    let half = [
        e.eigenvalues[0].max(0.0).sqrt() as f32,
        e.eigenvalues[1].max(0.0).sqrt() as f32,
        e.eigenvalues[2].max(0.0).sqrt() as f32,
    ];
    let r = nalgebra::Rotation3::from_matrix_unchecked(v);
    (half, UnitQuaternion::from_rotation_matrix(&r))
}

fn log_stages(w: &mut Writer, skill: &Skill) -> Result<()> {
    for st in &skill.stages {
        let Some(fit) = st.fit(st.selected) else {
            continue;
        };
        let c = colour(super::figures::stage_colour(st.index));
        let label = format!("stage {} ({})", st.index, st.selected.name());
        let entity = format!("world/stages/{}", st.index);
        if st.selected == System::Cartesian && skill.dimension == Dimension::Spatial {
            let cov: Matrix3<f64> = fit.covariance.fixed_view::<3, 3>(0, 0).into_owned();
            let (half, rot) = ellipsoid(&cov);
            let centre = [fit.mean[0] as f32, fit.mean[1] as f32, fit.mean[2] as f32];
            w.fixed(
                &entity,
                ar::Ellipsoids3D::from_centers_and_half_sizes([centre], [half])
                    .with_quaternions([quat(&rot)])
                    .with_colors([c])
                    .with_labels([label]),
            )?;
        } else {
            let points: Vec<[f32; 3]> = if skill.dimension == Dimension::Spatial {
                super::figures::shell(st.selected.name(), fit.mean.as_slice(), &fit.covariance)
                    .iter()
                    .map(v32)
                    .collect()
            } else {
                super::figures::planar_ellipse(
                    st.selected.name(),
                    fit.mean.as_slice(),
                    &fit.covariance,
                )
                .iter()
                .map(|p| [p.position.x as f32, p.position.y as f32, 0.0])
                .collect()
            };
            w.fixed(
                &entity,
                ar::Points3D::new(points)
                    .with_radii([0.0015f32])
                    .with_colors([c])
                    .with_labels([label]),
            )?;
        }
    }
    Ok(())
}

/// A point of a system's manifold as a position (`None` where it has none).
fn position(skill: &Skill, system: System, point: &[f64]) -> Option<[f32; 3]> {
    system
        .decode_lifted(skill.dimension, point)
        .ok()
        .map(|p| v32(&p.position))
}

fn log_references(w: &mut Writer, skill: &Skill) -> Result<()> {
    for r in &skill.references {
        let c = colour(super::figures::system_colour(r.system.name()));
        let points: Vec<(f64, [f32; 3])> = r
            .phase
            .iter()
            .zip(&r.mean)
            .filter_map(|(s, m)| position(skill, r.system, m.as_slice()).map(|p| (*s, p)))
            .collect();
        let entity = format!("world/reference/{}", r.system.name());
        w.fixed(
            &entity,
            ar::LineStrips3D::new([points.iter().map(|p| p.1).collect::<Vec<_>>()])
                .with_colors([c])
                .with_radii([0.002f32])
                .with_labels([r.system.name()]),
        )?;
        let colours = vec![c; points.len()];
        let times = phase_times(points.iter().map(|p| p.0));
        let at: Vec<[f32; 3]> = points.iter().map(|p| p.1).collect();
        log_moving_point(w, &format!("{entity}/pose"), times, &at, &colours)?;
    }
    Ok(())
}

/// For each joint of the robot, the link it moves and how to place that link's origin from
/// the logged joint positions (named by the chain's order `names`).
struct LinkFrames {
    links: Vec<Link>,
}

/// A link drawn as a capsule from its parent's origin to its own.
struct Link {
    /// The link's name (`world/robot/<name>`).
    name: String,
    /// The parent link (index into [`LinkFrames::links`]), `None` under the root.
    parent: Option<usize>,
    /// The chain from the root to the link.
    chain: crate::robot::Chain,
    /// For each of the chain's joints, its index in the logged joint positions (`None`: not
    /// logged, placed at 0).
    q_index: Vec<Option<usize>>,
    /// The distance from the parent's origin to the link's, `|origin translation|`, where it
    /// is constant: every joint but a prismatic one moves the link about its own origin.
    length: Option<f32>,
}

impl LinkFrames {
    fn new(robot: &Robot, names: &[String]) -> Result<Self> {
        let mut links = Vec::new();
        let mut index: Vec<&str> = Vec::new();
        // Joints in file order; parents come before children in a tree written root first,
        // and a parent found later is looked up by name.
        for j in &robot.joints {
            let chain = robot.chain(&j.child)?;
            let map = chain
                .joint_names()
                .iter()
                .map(|n| names.iter().position(|m| m == n))
                .collect();
            links.push(Link {
                name: j.child.clone(),
                parent: None,
                chain,
                q_index: map,
                length: match j.kind {
                    crate::robot::JointKind::Linear { .. } => None,
                    _ => Some(j.origin_translation.norm() as f32),
                },
            });
            index.push(j.child.as_str());
        }
        let parents: Vec<Option<usize>> = robot
            .joints
            .iter()
            .map(|j| index.iter().position(|c| *c == j.parent))
            .collect();
        for (l, p) in links.iter_mut().zip(parents) {
            l.parent = p;
        }
        Ok(Self { links })
    }

    /// The origin of every link (in `links` order) for joint positions `q`.
    fn origins(&self, q: &[f64]) -> Vec<Vector3<f64>> {
        self.links
            .iter()
            .map(|l| {
                let qc: Vec<f64> = l
                    .q_index
                    .iter()
                    .map(|i| i.and_then(|i| q.get(i).copied()).unwrap_or(0.0))
                    .collect();
                l.chain.forward_unchecked(&qc, false).position
            })
            .collect()
    }
}

/// The grey of the robot's links.
fn link_colour() -> Color {
    Color::from_rgb(200, 200, 205)
}

/// The static part of the robot's links: each rigid link's capsule length, radius and colour,
/// once, under `world/robot/<link>` ([`log_robot`] logs their poses).
fn log_robot_geometry(w: &mut Writer, links: &LinkFrames) -> Result<()> {
    for link in &links.links {
        if let Some(length) = link.length {
            w.fixed(
                &format!("world/robot/{}", link.name),
                ar::Capsules3D::from_lengths_and_radii([length], [LINK_RADIUS])
                    .with_colors([link_colour()]),
            )?;
        }
    }
    Ok(())
}

/// The robot's links at each time of `times` (one per entry of `qs`, the joint positions): a
/// capsule from each link's parent origin to its own, under `world/robot/<link>`. A rigid link
/// (its joint not prismatic) has only its pose logged at each time, its length statically
/// ([`log_robot_geometry`]); a prismatic one its whole capsule.
fn log_robot(w: &mut Writer, links: &LinkFrames, times: &TimeColumn, qs: &[&[f64]]) -> Result<()> {
    let origins: Vec<Vec<Vector3<f64>>> = qs.iter().map(|q| links.origins(q)).collect();
    let root = Vector3::zeros();
    let n = origins.len();
    for (k, link) in links.links.iter().enumerate() {
        let entity = format!("world/robot/{}", link.name);
        let ends = |o: &[Vector3<f64>]| (*link.parent.map_or(&root, |p| &o[p]), o[k]);
        let (translations, quaternions): (Vec<[f32; 3]>, Vec<rerun::Quaternion>) = origins
            .iter()
            .map(|o| {
                let (a, b) = ends(o);
                capsule_pose(&a, &b)
            })
            .unzip();
        let poses = ar::Capsules3D::update_fields()
            .with_translations(translations)
            .with_quaternions(quaternions);
        let columns = if link.length.is_some() {
            poses.columns_of_unit_batches()
        } else {
            let lengths: Vec<f32> = origins
                .iter()
                .map(|o| {
                    let (a, b) = ends(o);
                    (b - a).norm() as f32
                })
                .collect();
            poses
                .with_lengths(lengths)
                .with_radii(vec![LINK_RADIUS; n])
                .with_colors(vec![link_colour(); n])
                .columns_of_unit_batches()
        };
        w.columns(&entity, times.clone(), columns)?;
    }
    Ok(())
}

/// A point of radius 8 mm moving through `at` (one position and colour per entry of `times`)
/// under `entity`: a trial's tool centre point, a reference's current pose.
fn log_moving_point(
    w: &mut Writer,
    entity: &str,
    times: TimeColumn,
    at: &[[f32; 3]],
    colours: &[Color],
) -> Result<()> {
    w.columns(
        entity,
        times,
        ar::Points3D::new(at.iter().copied())
            .with_radii(vec![0.008f32; at.len()])
            .with_colors(colours.iter().copied())
            .columns_of_unit_batches(),
    )
}

/// The command's position (world frame) at each time of `times`, under `world/command`.
fn log_command(w: &mut Writer, times: TimeColumn, positions: &[Vector3<f64>]) -> Result<()> {
    let n = positions.len();
    w.columns(
        "world/command",
        times,
        ar::Points3D::new(positions.iter().map(v32))
            .with_radii(vec![0.01f32; n])
            .with_colors(vec![Color::from_rgb(255, 200, 0); n])
            .with_labels(vec!["command"; n])
            .columns_of_unit_batches(),
    )
}

/// A force (N, world axes) drawn from a point at each time of `times`, [`FORCE_SCALE`] m per
/// N, under `entity`: `(point, force)` per row.
fn log_force(
    w: &mut Writer,
    entity: &str,
    times: TimeColumn,
    rows: &[(Vector3<f64>, Vector3<f64>)],
) -> Result<()> {
    let n = rows.len();
    w.columns(
        entity,
        times,
        ar::Arrows3D::from_vectors(rows.iter().map(|(_, f)| v32(&(f * FORCE_SCALE))))
            .with_origins(rows.iter().map(|(at, _)| v32(at)))
            .with_colors(vec![Color::from_rgb(0, 190, 220); n])
            .columns_of_unit_batches(),
    )
}

/// The finite values of `values` (one per entry of `t`, seconds on `sim_time`) under `entity`,
/// one scalar per row.
fn log_scalars(
    w: &mut Writer,
    entity: &str,
    t: &[f64],
    values: impl Iterator<Item = Option<f64>>,
) -> Result<()> {
    let (times, values): (Vec<f64>, Vec<f64>) = t
        .iter()
        .zip(values)
        .filter_map(|(t, v)| v.filter(|v| v.is_finite()).map(|v| (*t, v)))
        .unzip();
    w.columns(
        entity,
        sim_times(times),
        ar::Scalars::new(values).columns_of_unit_batches(),
    )
}

/// The pose of a capsule from `a` to `b`: at `a`, its +z turned onto `b - a`.
fn capsule_pose(a: &Vector3<f64>, b: &Vector3<f64>) -> ([f32; 3], rerun::Quaternion) {
    let d = b - a;
    let rot = if d.norm() > 1e-12 {
        UnitQuaternion::rotation_between(&Vector3::z(), &d).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        })
    } else {
        UnitQuaternion::identity()
    };
    (v32(a), quat(&rot))
}

fn log_trials(w: &mut Writer, skill: &Skill, robot: &Robot, runs: &[RecordedRun]) -> Result<()> {
    let names: Vec<String> = robot
        .chain(robot.default_frame())?
        .joint_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let frames = LinkFrames::new(robot, &names)?;
    if !runs.is_empty() {
        log_robot_geometry(w, &frames)?;
    }
    let systems = System::candidates(skill.dimension);
    let mut offset = 0.0;
    for run in runs {
        log_trial(w, &frames, systems, run, offset)?;
        let end = offset + run.samples.last().map_or(0.0, |s| s.t);
        offset = end + GAP;
    }
    Ok(())
}

/// One recorded trial under `world/trials/<strategy>/<name>`, its time shifted by `start` (s):
/// the object's placement, the trail (green for a success, red for a failure), the tool
/// centre point, the robot, the command, the force and the scalars (`systems` numbers the
/// selected system).
fn log_trial(
    w: &mut Writer,
    frames: &LinkFrames,
    systems: &[System],
    run: &RecordedRun,
    start: f64,
) -> Result<()> {
    let entity = format!("world/trials/{}/{}", run.strategy, run.name());
    let at = |t: f64| sim_time(start + t);
    for parent in [
        "world/object",
        "world/demos",
        "world/stages",
        "world/reference",
    ] {
        w.rows(
            parent,
            &[(
                at(run.samples.first().map_or(0.0, |s| s.t)),
                transform(&run.world_t_object),
            )],
        )?;
    }
    let trail: Vec<[f32; 3]> = run
        .samples
        .iter()
        .map(|s| v32(&s.ee_world.position))
        .collect();
    let c = if run.success {
        Color::from_rgb(44, 160, 44)
    } else {
        Color::from_rgb(214, 39, 40)
    };
    w.fixed(
        &entity,
        ar::LineStrips3D::new([trail.clone()])
            .with_colors([c])
            .with_radii([0.002f32])
            .with_labels([format!(
                "{} {} {}",
                run.strategy,
                run.trial,
                if run.success { "success" } else { "failure" }
            )]),
    )?;
    let t: Vec<f64> = run.samples.iter().map(|s| start + s.t).collect();
    let times = sim_times(t.iter().copied());
    let colours = vec![c; t.len()];
    log_moving_point(w, &format!("{entity}/tcp"), times.clone(), &trail, &colours)?;
    if run.samples.iter().any(|s| !s.q.is_empty()) {
        let qs: Vec<&[f64]> = run.samples.iter().map(|s| s.q.as_slice()).collect();
        log_robot(w, frames, &times, &qs)?;
    }
    let command: Vec<Vector3<f64>> = run
        .samples
        .iter()
        .map(|s| run.world_t_object.compose(&s.command).position)
        .collect();
    log_command(w, times.clone(), &command)?;
    let force: Vec<_> = run
        .samples
        .iter()
        .map(|s| {
            let f =
                run.world_t_object.orientation * Vector3::new(s.force[0], s.force[1], s.force[2]);
            (s.ee_world.position, f)
        })
        .collect();
    log_force(w, "world/force", times, &force)?;
    let plot = |name: &str| format!("plots/{name}/{}", run.strategy);
    let samples = || run.samples.iter();
    log_scalars(w, &plot("phase"), &t, samples().map(|s| Some(s.phase)))?;
    log_scalars(
        w,
        &plot("stage"),
        &t,
        samples().map(|s| Some(s.stage as f64)),
    )?;
    log_scalars(
        w,
        &plot("system"),
        &t,
        samples().map(|s| {
            systems
                .iter()
                .position(|c| *c == s.system)
                .map(|i| i as f64)
        }),
    )?;
    log_scalars(w, &plot("cost"), &t, samples().map(|s| s.cost))?;
    Ok(())
}

/// The bundle's recording as `.rrd` bytes (`path` only names it in errors): the object, the
/// demonstrations, the stages, the references and every run in `runs`.
pub fn bundle_recording(
    path: &Path,
    skill: &Skill,
    takes: &[TakeData],
    robot: &Robot,
    runs: &[RecordedRun],
) -> Result<Vec<u8>> {
    let mut w = Writer::new(path, &skill.name)?;
    w.fixed("world", ar::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    log_object(&mut w, skill)?;
    log_demos(&mut w, skill, takes)?;
    log_stages(&mut w, skill)?;
    log_references(&mut w, skill)?;
    log_trials(&mut w, skill, robot, runs)?;
    w.finish()
}

/// The recording of a comparison (`compare.rrd`): each trial pair under `baseline/` and
/// `candidate/` (`<side>/trials/<strategy>/<trial>`: the tool centre point's path as a static
/// strip, its current point under `.../tcp` on `sim_time`), the pairs one after another on
/// `sim_time` ([`GAP`] apart), both trials of a pair from the same start.
pub fn compare_recording(path: &Path, pairs: &[crate::compare::TrialPair]) -> Result<Vec<u8>> {
    let mut w = Writer::new(path, "compare")?;
    w.fixed("baseline", ar::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    w.fixed("candidate", ar::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    let mut offset = 0.0;
    for p in pairs {
        let mut end: f64 = 0.0;
        for (side, track, c) in [
            ("baseline", &p.baseline, Color::from_rgb(31, 119, 180)),
            ("candidate", &p.candidate, Color::from_rgb(255, 127, 14)),
        ] {
            let entity = format!(
                "{side}/trials/{}/{}",
                crate::compare::strategy_label(p.strategy),
                p.name
            );
            let trail: Vec<[f32; 3]> = track.pose.iter().map(|q| v32(&q.position)).collect();
            w.fixed(
                &entity,
                ar::LineStrips3D::new([trail.clone()])
                    .with_colors([c])
                    .with_radii([0.002f32]),
            )?;
            let n = track.t.len().min(trail.len());
            let times = sim_times(track.t[..n].iter().map(|t| offset + t));
            log_moving_point(
                &mut w,
                &format!("{entity}/tcp"),
                times,
                &trail[..n],
                &vec![c; n],
            )?;
            end = end.max(track.t.last().copied().unwrap_or(0.0));
        }
        offset += end + GAP;
    }
    w.finish()
}

/// The recording of guided trials (`geomimic guide`, `guide.rrd`): each object under
/// `world/objects/<frame>` (its pose, its primitive under `.../shape`, its reference path under
/// `.../reference`), and each run in `runs` (label, run) one after another on `sim_time`
/// ([`GAP`] apart) under `world/trials/<label>`: the tool centre point's trail (static, grey
/// where no object is recognised, else the object's colour), its current point, the robot's
/// links, the command, the operator's force (`world/operator_force`), and the scalars
/// `plots/distance`, `plots/phase`, `plots/recognised` (object index, -1 for none) and
/// `plots/stiffness` (the translational `Kp`).
pub fn guide_recording(
    path: &Path,
    objects: &[crate::shared_control::GuideObject<'_>],
    frames: &[String],
    robot: &Robot,
    runs: &[(String, &crate::shared_control::GuideRun)],
) -> Result<Vec<u8>> {
    let mut w = Writer::new(path, "guide")?;
    w.fixed("world", ar::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    for (i, (o, frame)) in objects.iter().zip(frames).enumerate() {
        let entity = format!("world/objects/{frame}");
        w.fixed(&entity, transform(&o.world_t_object))?;
        log_object_at(&mut w, &format!("{entity}/shape"), o.skill)?;
        let path: Vec<[f32; 3]> = o.path.iter().map(|(_, p)| v32(p)).collect();
        w.fixed(
            &format!("{entity}/reference"),
            ar::LineStrips3D::new([path])
                .with_colors([object_colour(Some(i))])
                .with_radii([0.001f32]),
        )?;
    }
    let names: Vec<String> = robot
        .chain(robot.default_frame())?
        .joint_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let links = LinkFrames::new(robot, &names)?;
    log_robot_geometry(&mut w, &links)?;
    let mut offset = 0.0;
    for (label, run) in runs {
        log_guided_run(&mut w, &links, label, run, offset)?;
        let end = offset + run.samples.last().map_or(0.0, |s| s.t);
        offset = end + GAP;
    }
    w.finish()
}

/// The colour of a recognised object (by index) in the guide recording; grey for none.
fn object_colour(object: Option<usize>) -> Color {
    let palette = [
        Color::from_rgb(214, 39, 40),
        Color::from_rgb(31, 119, 180),
        Color::from_rgb(44, 160, 44),
        Color::from_rgb(148, 103, 189),
    ];
    object.map_or(Color::from_rgb(150, 150, 150), |i| {
        palette[i % palette.len()]
    })
}

/// One guided trial under `world/trials/<label>`, its time shifted by `start` (s): the trail,
/// the tool centre point, the robot, the command, the operator's force and the scalars.
fn log_guided_run(
    w: &mut Writer,
    links: &LinkFrames,
    label: &str,
    run: &crate::shared_control::GuideRun,
    start: f64,
) -> Result<()> {
    let entity = format!("world/trials/{label}");
    let trail: Vec<Vec<[f32; 3]>> = run
        .samples
        .windows(2)
        .map(|p| vec![v32(&p[0].ee_world.position), v32(&p[1].ee_world.position)])
        .collect();
    let colours: Vec<Color> = run
        .samples
        .iter()
        .take(trail.len())
        .map(|s| object_colour(s.intention.object))
        .collect();
    w.fixed(
        &entity,
        ar::LineStrips3D::new(trail)
            .with_colors(colours)
            .with_radii([0.002f32]),
    )?;
    let t: Vec<f64> = run.samples.iter().map(|s| start + s.t).collect();
    let times = sim_times(t.iter().copied());
    let at: Vec<[f32; 3]> = run
        .samples
        .iter()
        .map(|s| v32(&s.ee_world.position))
        .collect();
    let colours: Vec<Color> = run
        .samples
        .iter()
        .map(|s| object_colour(s.intention.object))
        .collect();
    log_moving_point(w, &format!("{entity}/tcp"), times.clone(), &at, &colours)?;
    let qs: Vec<&[f64]> = run.samples.iter().map(|s| s.q.as_slice()).collect();
    log_robot(w, links, &times, &qs)?;
    let command: Vec<Vector3<f64>> = run.samples.iter().map(|s| s.command.position).collect();
    log_command(w, times.clone(), &command)?;
    let force: Vec<_> = run
        .samples
        .iter()
        .map(|s| (s.ee_world.position, Vector3::from(s.operator_force)))
        .collect();
    log_force(w, "world/operator_force", times, &force)?;
    type Of = dyn Fn(&crate::shared_control::GuideSample) -> f64;
    let scalars: [(&str, &Of); 4] = [
        ("distance", &|s| s.intention.distance),
        ("phase", &|s| s.intention.phase),
        ("recognised", &|s| {
            s.intention.object.map_or(-1.0, |i| i as f64)
        }),
        ("stiffness", &|s| s.stiffness[0]),
    ];
    for (name, f) in scalars {
        let values = run.samples.iter().map(|s| Some(f(s)));
        log_scalars(w, &format!("plots/{name}/{label}"), &t, values)?;
    }
    Ok(())
}

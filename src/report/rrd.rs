//! The bundle's Rerun recording (`<name>.rrd`, DESIGN "Report bundles"): the object, the
//! demonstrations coloured by stage, each stage's Gaussian, the references, and every recorded
//! trial on the `sim_time` timeline (the robot's links, the tool centre point's trail, the
//! command, the applied force, scalars under `plots/`), with a blueprint: the layout the viewer
//! opens with.
//!
//! Entity paths: `world/object`, `world/demos/<take>`, `world/stages/<i>`,
//! `world/reference/<system>`, and per recorded trial `world/trials/<strategy>/<k>/` with
//! `trail` (static), `tcp`, `robot/<link>`, `command`, `force` and, where its placement differs
//! from the first recorded trial's, `object`; scalars under `plots/<quantity>/<strategy>/<k>`.
//! Timelines:
//! - `phase`: a sequence in thousandths of the phase (Rerun's timelines are integers or
//!   times), carrying each demonstration's and each reference's current pose;
//! - `sim_time`: every trial starts at 0, so that the strategies' trials run side by side and
//!   compare at a glance.
//!
//! Demonstrations, stages and references are in the object frame; their parents
//! (`world/object`, `world/demos`, `world/stages`, `world/reference`) carry statically the
//! object's pose in the world of the first recorded trial (none without trials), so that
//! everything is in the robot's base frame. Trails are static line strips in the world frame,
//! one point per recorded pose; their label (strategy, trial, outcome) is shown on selection
//! only, never as a pile of text over the object.
//!
//! The blueprint ([`Blueprint`]): a large 3-D view of `world` beside one time-series panel per
//! quantity (the strategies' trials as its series, named `<strategy> <k>`), the time panel on
//! `sim_time`. Every recorded trial's trail, tool centre point and command are shown; the
//! robot of the first recorded trial only (the others overlap it; each is one click away in
//! the blueprint panel).
//!
//! Same input, same content: every chunk and row id of the recording is a counter under a
//! fixed time stamp, no `log_time` or `log_tick` is added, and the recording id is the
//! bundle's name. The file's bytes still differ between two processes: Rerun 0.36's encoder
//! writes each Arrow schema's metadata from a hash map (in a per-process order) and gives the
//! store-info message a random row id, and its blueprint API draws the blueprint's store,
//! view, container and row ids at random; the SDK lets a caller set none of these. The
//! recording's chunks decoded from two such files are equal, and so are the blueprints' views
//! and containers but for their ids (tested).
//! Everything here is f64 until it is handed to Rerun as f32.

use crate::error::{Error, RerunError, Result};
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rerun::archetypes as ar;
use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel,
    Spatial3DView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::log::{Chunk, ChunkId, RowId, TimeColumn};
use rerun::{AsComponents, Color, TimePoint};

use crate::coords::Dimension;
use crate::coords::{Pose3, System};
use crate::object::Shape;
use crate::replay::runs::RecordedRun;
use crate::robot::Robot;
use crate::skill::{Skill, TakeData};

/// The fixed time stamp (2026-01-01T00:00:00Z, ns) in the upper half of every id.
const ID_TIME: u128 = 1_767_225_600_000_000_000;
/// Radius of the drawn robot links, metres.
const LINK_RADIUS: f32 = 0.04;
/// Metres of arrow per newton of applied force.
const FORCE_SCALE: f64 = 0.01;

/// Builds chunks with ids from a counter and sends them to a recording held in memory (a
/// file's) or streamed to a viewer (no storage).
struct Writer {
    rec: rerun::RecordingStream,
    storage: Option<rerun::sink::MemorySinkStorage>,
    next: u64,
    path: PathBuf,
}

impl Writer {
    /// A recording with id and name `recording_id`, without the SDK's properties (their start
    /// time) or `log_time` (same content for the same input); `path` names it in errors.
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
        let mut w = Self {
            rec,
            storage: Some(storage),
            next: 0,
            path: path.to_path_buf(),
        };
        w.name(recording_id)?;
        Ok(w)
    }

    /// A recording with id `recording_id` streamed to the viewer at `url` (also its name in
    /// errors).
    fn live(url: &rerun::external::re_uri::ProxyUri, recording_id: &str) -> Result<Self> {
        let path = PathBuf::from(url.to_string());
        let rec = rerun::RecordingStreamBuilder::new("geomimic")
            .recording_id(recording_id.to_string())
            .send_properties(false)
            .connect_grpc_opts(url.to_string())
            .map_err(|e| RerunError {
                path: path.clone(),
                source: Box::new(e),
            })?;
        rec.set_log_time_enabled(false);
        let mut w = Self {
            rec,
            storage: None,
            next: 0,
            path,
        };
        w.name(recording_id)?;
        Ok(w)
    }

    /// Names the recording `name` in the viewer (its `RecordingInfo`, static, counter ids).
    fn name(&mut self, name: &str) -> Result<()> {
        self.fixed(
            "__properties",
            rerun::RecordingInfo::update_fields().with_name(name),
        )
    }

    /// The recording as `.rrd` bytes (none for a streamed one, once all is sent).
    fn finish(self) -> Result<Vec<u8>> {
        self.rec.flush_blocking().map_err(|e| self.error(e))?;
        match &self.storage {
            Some(s) => s.drain_as_bytes().map_err(|e| self.error(e)),
            None => Ok(Vec::new()),
        }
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

    /// Sends `blueprint` as the recording's active and default layout.
    fn blueprint(&mut self, blueprint: &Blueprint) -> Result<()> {
        let activation = BlueprintActivation {
            make_active: true,
            make_default: true,
        };
        blueprint
            .send(&self.rec, activation)
            .map_err(|e| self.error(e))
    }
}

/// The layout of a recording: `main` (the 3-D views) on the left, three fifths of the width,
/// and beside it one time-series panel per quantity of `plots` (`plots/<quantity>`, titled by
/// the quantity), stacked; the time panel on `timeline`. The blueprint, selection and time
/// panels start collapsed, so that the views fill the window (each opens with one click).
fn layout(main: ContainerLike, plots: &[&str], timeline: &str) -> Blueprint {
    let root: ContainerLike = if plots.is_empty() {
        main
    } else {
        let panels = plots.iter().map(|q| {
            TimeSeriesView::new(*q)
                .with_origin(format!("plots/{q}"))
                .into()
        });
        Horizontal::new([main, Vertical::new(panels).into()])
            .with_column_shares([3.0, 2.0])
            .into()
    };
    Blueprint::new(root)
        .with_auto_views(false)
        .with_auto_layout(false)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_timeline(timeline)
                .with_state(PanelState::Collapsed),
        )
}

/// A 3-D view of `origin` named `name`, without the entities under each of `hidden`.
fn view_3d(name: &str, origin: &str, hidden: &[String]) -> ContainerLike {
    let contents = std::iter::once("+ $origin/**".to_string())
        .chain(hidden.iter().map(|h| format!("- /{h}/**")));
    Spatial3DView::new(name)
        .with_origin(origin)
        .with_contents(contents)
        .into()
}

/// A strategy's colour on the viewer's dark background: the figures' colour of its system, and
/// near white for `optimal` (near black in the figures).
fn strategy_colour(s: crate::skill::Strategy) -> Color {
    match s {
        crate::skill::Strategy::Optimal => Color::from_rgb(235, 235, 235),
        crate::skill::Strategy::System(_) => colour(super::figures::strategy_colour(s)),
    }
}

/// Names and colours the series at `entity` (a scalar plot) statically.
fn name_series(w: &mut Writer, entity: &str, name: &str, c: Color) -> Result<()> {
    w.fixed(
        entity,
        ar::SeriesLines::new().with_names([name]).with_colors([c]),
    )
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

/// The `sim_time` column of the times `t` (s), in nanoseconds.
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
                    .with_labels([label])
                    .with_show_labels(false),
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
                    .with_labels([label])
                    .with_show_labels(false),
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
                .with_labels([r.system.name()])
                .with_show_labels(false),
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
/// once, under `<robot>/<link>` ([`log_robot`] logs their poses).
fn log_robot_geometry(w: &mut Writer, links: &LinkFrames, robot: &str) -> Result<()> {
    for link in &links.links {
        if let Some(length) = link.length {
            w.fixed(
                &format!("{robot}/{}", link.name),
                ar::Capsules3D::from_lengths_and_radii([length], [LINK_RADIUS])
                    .with_colors([link_colour()]),
            )?;
        }
    }
    Ok(())
}

/// The robot's links at each time of `times` (one per entry of `qs`, the joint positions): a
/// capsule from each link's parent origin to its own, under `<robot>/<link>`, with the static
/// geometry of [`log_robot_geometry`]. A rigid link (its joint not prismatic) has only its pose
/// logged at each time, its length statically; a prismatic one its whole capsule.
fn log_robot(
    w: &mut Writer,
    links: &LinkFrames,
    robot: &str,
    times: &TimeColumn,
    qs: &[&[f64]],
) -> Result<()> {
    log_robot_geometry(w, links, robot)?;
    let origins: Vec<Vec<Vector3<f64>>> = qs.iter().map(|q| links.origins(q)).collect();
    let root = Vector3::zeros();
    let n = origins.len();
    for (k, link) in links.links.iter().enumerate() {
        let entity = format!("{robot}/{}", link.name);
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

/// The command's position (world frame) at each time of `times`, under `entity`.
fn log_command(
    w: &mut Writer,
    entity: &str,
    times: TimeColumn,
    positions: &[Vector3<f64>],
) -> Result<()> {
    let n = positions.len();
    w.columns(
        entity,
        times,
        ar::Points3D::new(positions.iter().map(v32))
            .with_radii(vec![0.01f32; n])
            .with_colors(vec![Color::from_rgb(255, 200, 0); n])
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

/// The quantities of a bundle's time-series panels, `plots/<quantity>/<strategy>/<k>`.
const BUNDLE_PLOTS: [&str; 4] = ["phase", "stage", "system", "cost"];

/// The entity of a recorded trial, `world/trials/<strategy>/<k>`.
fn trial_entity(run: &RecordedRun) -> String {
    format!("world/trials/{}/{}", run.strategy, run.name())
}

/// Every recorded trial, each from `sim_time` 0; `placement` is the pose of `world/object`.
fn log_trials(
    w: &mut Writer,
    skill: &Skill,
    robot: &Robot,
    runs: &[RecordedRun],
    placement: Option<&Pose3>,
) -> Result<()> {
    let frames = robot_links(robot)?;
    let systems = System::candidates(skill.dimension);
    for run in runs {
        log_trial(w, skill, &frames, systems, run, placement)?;
    }
    Ok(())
}

/// Whether two placements differ (by more than rounding).
fn moved(a: &Pose3, b: &Pose3) -> bool {
    (a.position - b.position).norm() > 1e-9 || a.orientation.angle_to(&b.orientation) > 1e-9
}

/// One recorded trial under `world/trials/<strategy>/<k>`, from `sim_time` 0: its object where
/// its placement differs from `placement` (the pose of `world/object`), the trail (green for a
/// success, red for a failure), the tool centre point, the robot, the command, the force and
/// the scalars (`systems` numbers the selected system).
fn log_trial(
    w: &mut Writer,
    skill: &Skill,
    frames: &LinkFrames,
    systems: &[System],
    run: &RecordedRun,
    placement: Option<&Pose3>,
) -> Result<()> {
    let entity = trial_entity(run);
    if placement.is_some_and(|p| moved(p, &run.world_t_object)) {
        let object = format!("{entity}/object");
        w.fixed(&object, transform(&run.world_t_object))?;
        log_object_at(w, &object, skill)?;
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
        &format!("{entity}/trail"),
        ar::LineStrips3D::new([trail.clone()])
            .with_colors([c])
            .with_radii([0.002f32])
            .with_labels([format!(
                "{} {} {}",
                run.strategy,
                run.trial,
                if run.success { "success" } else { "failure" }
            )])
            .with_show_labels(false),
    )?;
    let t: Vec<f64> = run.samples.iter().map(|s| s.t).collect();
    let times = sim_times(t.iter().copied());
    let colours = vec![c; t.len()];
    log_moving_point(w, &format!("{entity}/tcp"), times.clone(), &trail, &colours)?;
    if run.samples.iter().any(|s| !s.q.is_empty()) {
        let qs: Vec<&[f64]> = run.samples.iter().map(|s| s.q.as_slice()).collect();
        log_robot(w, frames, &format!("{entity}/robot"), &times, &qs)?;
    }
    let command: Vec<Vector3<f64>> = run
        .samples
        .iter()
        .map(|s| run.world_t_object.compose(&s.command).position)
        .collect();
    log_command(w, &format!("{entity}/command"), times.clone(), &command)?;
    let force: Vec<_> = run
        .samples
        .iter()
        .map(|s| {
            let f =
                run.world_t_object.orientation * Vector3::new(s.force[0], s.force[1], s.force[2]);
            (s.ee_world.position, f)
        })
        .collect();
    log_force(w, &format!("{entity}/force"), times, &force)?;
    let series = format!("{} {}", run.strategy, run.name());
    let series_colour = strategy_colour(run.strategy);
    let plot = |name: &str| format!("plots/{name}/{}/{}", run.strategy, run.name());
    for q in BUNDLE_PLOTS {
        name_series(w, &plot(q), &series, series_colour)?;
    }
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

/// The bundle's layout: the 3-D view of `world` with the robot of the first recorded trial
/// only, and the panels of [`BUNDLE_PLOTS`] when there are trials.
fn bundle_blueprint(runs: &[RecordedRun]) -> Blueprint {
    let hidden: Vec<String> = runs
        .iter()
        .skip(1)
        .map(|r| format!("{}/robot", trial_entity(r)))
        .collect();
    let main = view_3d("world", "world", &hidden);
    if runs.is_empty() {
        layout(main, &[], "phase")
    } else {
        layout(main, &BUNDLE_PLOTS, "sim_time")
    }
}

/// The bundle's recording as `.rrd` bytes (`path` only names it in errors): its blueprint, the
/// object, the demonstrations, the stages, the references and every run in `runs`.
pub fn bundle_recording(
    path: &Path,
    skill: &Skill,
    takes: &[TakeData],
    robot: &Robot,
    runs: &[RecordedRun],
) -> Result<Vec<u8>> {
    let mut w = Writer::new(path, &skill.name)?;
    w.blueprint(&bundle_blueprint(runs))?;
    w.fixed("world", ar::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    let placement = runs.first().map(|r| &r.world_t_object);
    if let Some(p) = placement {
        for parent in [
            "world/object",
            "world/demos",
            "world/stages",
            "world/reference",
        ] {
            w.fixed(parent, transform(p))?;
        }
    }
    log_object(&mut w, skill)?;
    log_demos(&mut w, skill, takes)?;
    log_stages(&mut w, skill)?;
    log_references(&mut w, skill)?;
    log_trials(&mut w, skill, robot, runs, placement)?;
    w.finish()
}

/// The recording of a comparison (`compare.rrd`): each trial pair under `baseline/` and
/// `candidate/` (`<side>/trials/<strategy>/<trial>`: the tool centre point's path as a static
/// strip, its current point under `.../tcp` on `sim_time`), every trial from `sim_time` 0. Its
/// blueprint puts a 3-D view of the baseline beside one of the candidate.
pub fn compare_recording(path: &Path, pairs: &[crate::compare::TrialPair]) -> Result<Vec<u8>> {
    let mut w = Writer::new(path, "compare")?;
    let sides = Horizontal::new([
        view_3d("baseline", "baseline", &[]),
        view_3d("candidate", "candidate", &[]),
    ]);
    w.blueprint(&layout(sides.into(), &[], "sim_time"))?;
    w.fixed("baseline", ar::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    w.fixed("candidate", ar::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    for p in pairs {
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
            let times = sim_times(track.t[..n].iter().copied());
            log_moving_point(
                &mut w,
                &format!("{entity}/tcp"),
                times,
                &trail[..n],
                &vec![c; n],
            )?;
        }
    }
    w.finish()
}

/// The quantities of a guide's time-series panels, `plots/<quantity>/<label>`.
const GUIDE_PLOTS: [&str; 4] = ["distance", "phase", "recognised", "stiffness"];

/// The recording of guided trials (`geomimic guide`, `guide.rrd`): each object under
/// `world/objects/<frame>` (its pose, its primitive under `.../shape`, its reference path under
/// `.../reference`), and each run in `runs` (label, run) from `sim_time` 0 under
/// `world/trials/<label>/`: the tool centre point's `trail` (static, grey where no object is
/// recognised, else the object's colour), its current point `tcp`, the robot's links
/// `robot/<link>`, the `command`, the `operator_force`, and the scalars
/// `plots/distance/<label>`, `plots/phase/<label>`, `plots/recognised/<label>` (object index,
/// -1 for none) and `plots/stiffness/<label>` (the translational `Kp`). Its blueprint: the 3-D
/// view (the first run's robot only) beside a panel per quantity.
pub fn guide_recording(
    path: &Path,
    objects: &[crate::shared_control::GuideObject<'_>],
    frames: &[String],
    robot: &Robot,
    runs: &[(String, &crate::shared_control::GuideRun)],
) -> Result<Vec<u8>> {
    let mut w = Writer::new(path, "guide")?;
    w.blueprint(&guide_blueprint(runs.iter().map(|(l, _)| l.as_str())))?;
    log_guide_scene(&mut w, objects, frames)?;
    let links = robot_links(robot)?;
    for (label, run) in runs {
        log_guided_run(&mut w, &links, label, run)?;
    }
    w.finish()
}

/// The guide's layout for the runs labelled `labels`: the 3-D view (the first run's robot
/// only) beside a panel per quantity of [`GUIDE_PLOTS`] when there are runs.
fn guide_blueprint<'a>(labels: impl Iterator<Item = &'a str>) -> Blueprint {
    let labels: Vec<&str> = labels.collect();
    let hidden: Vec<String> = labels
        .iter()
        .skip(1)
        .map(|label| format!("world/trials/{label}/robot"))
        .collect();
    let main = view_3d("world", "world", &hidden);
    let plots: &[&str] = if labels.is_empty() { &[] } else { &GUIDE_PLOTS };
    layout(main, plots, "sim_time")
}

/// The links of `robot`'s default chain.
fn robot_links(robot: &Robot) -> Result<LinkFrames> {
    let names: Vec<String> = robot
        .chain(robot.default_frame())?
        .joint_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    LinkFrames::new(robot, &names)
}

/// The guide's objects: each under `world/objects/<frame>` with its pose, its primitive and its
/// reference path.
fn log_guide_scene(
    w: &mut Writer,
    objects: &[crate::shared_control::GuideObject<'_>],
    frames: &[String],
) -> Result<()> {
    w.fixed("world", ar::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    for (i, (o, frame)) in objects.iter().zip(frames).enumerate() {
        let entity = format!("world/objects/{frame}");
        w.fixed(&entity, transform(&o.world_t_object))?;
        log_object_at(w, &format!("{entity}/shape"), o.skill)?;
        let path: Vec<[f32; 3]> = o.path.iter().map(|(_, p)| v32(p)).collect();
        w.fixed(
            &format!("{entity}/reference"),
            ar::LineStrips3D::new([path])
                .with_colors([object_colour(Some(i))])
                .with_radii([0.001f32]),
        )?;
    }
    Ok(())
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

/// One guided trial under `world/trials/<label>`, from `sim_time` 0: the trail, the tool
/// centre point, the robot, the command, the operator's force and the scalars.
fn log_guided_run(
    w: &mut Writer,
    links: &LinkFrames,
    label: &str,
    run: &crate::shared_control::GuideRun,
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
        &format!("{entity}/trail"),
        ar::LineStrips3D::new(trail)
            .with_colors(colours)
            .with_radii([0.002f32]),
    )?;
    let t: Vec<f64> = run.samples.iter().map(|s| s.t).collect();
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
    log_robot(w, links, &format!("{entity}/robot"), &times, &qs)?;
    let command: Vec<Vector3<f64>> = run.samples.iter().map(|s| s.command.position).collect();
    log_command(w, &format!("{entity}/command"), times.clone(), &command)?;
    let force: Vec<_> = run
        .samples
        .iter()
        .map(|s| (s.ee_world.position, Vector3::from(s.operator_force)))
        .collect();
    log_force(w, &format!("{entity}/operator_force"), times, &force)?;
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
        let plot = format!("plots/{name}/{label}");
        let c = if label.starts_with("compliant") {
            Color::from_rgb(255, 127, 14)
        } else {
            Color::from_rgb(31, 119, 180)
        };
        name_series(w, &plot, label, c)?;
        let values = run.samples.iter().map(|s| Some(f(s)));
        log_scalars(w, &plot, &t, values)?;
    }
    Ok(())
}

/// A Rerun viewer or server to stream recordings to while the work runs (`--connect`,
/// `--spawn`): a `rerun+http://HOST:PORT/proxy` URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveViewer {
    url: rerun::external::re_uri::ProxyUri,
}

impl LiveViewer {
    /// The viewer's default address, where `rerun` listens when started without arguments.
    pub const DEFAULT_URL: &'static str = "rerun+http://127.0.0.1:9876/proxy";

    /// The viewer at `url`; a malformed URL is an error naming it.
    pub fn parse(url: &str) -> Result<Self> {
        let url = url.parse().map_err(|e: rerun::external::re_uri::Error| {
            crate::error::SettingsError::Invalid {
                field: "connect",
                reason: format!(
                    "`{url}` is not a Rerun gRPC URL like {} ({e})",
                    Self::DEFAULT_URL
                ),
            }
        })?;
        Ok(Self { url })
    }

    /// Starts the `rerun` viewer found on `PATH` on the default port (unless something listens
    /// there already) and waits until it listens (the SDK's `wait_for_bind`).
    pub fn spawn() -> Result<Self> {
        let viewer = Self::parse(Self::DEFAULT_URL)?;
        let options = rerun::SpawnOptions {
            wait_for_bind: true,
            hide_welcome_screen: true,
            ..rerun::SpawnOptions::default()
        };
        rerun::spawn(&options).map_err(|e| RerunError {
            path: PathBuf::from("rerun"),
            source: Box::new(e),
        })?;
        Ok(viewer)
    }

    /// The URL.
    pub fn url(&self) -> String {
        self.url.to_string()
    }

    /// Whether something accepts a TCP connection at the URL's host and port within a second.
    pub fn listening(&self) -> bool {
        use std::net::ToSocketAddrs;
        let o = &self.url.origin;
        let host = o.host.to_string();
        let host = host.trim_start_matches('[').trim_end_matches(']');
        let Ok(addrs) = (host, o.port).to_socket_addrs() else {
            return false;
        };
        addrs.into_iter().any(|a| {
            std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_secs(1)).is_ok()
        })
    }

    /// A bundle's recording streamed to the viewer, its skill sent at once ([`Live::skill`],
    /// with the panels of the trials to come).
    pub fn bundle(&self, skill: &Skill, takes: &[TakeData]) -> Result<Live> {
        let live = self.recording(&skill.name)?;
        live.skill(skill, takes, true)?;
        Ok(live)
    }

    /// A new recording with id `recording_id` (a bundle's name) streamed to the viewer.
    pub fn recording(&self, recording_id: &str) -> Result<Live> {
        Ok(Live {
            state: std::sync::Mutex::new(LiveState {
                w: Writer::live(&self.url, recording_id)?,
                lost: false,
                frames: None,
                placement: None,
            }),
        })
    }
}

/// One recording streamed to a viewer as its parts are ready: a bundle's skill when it is
/// analysed, each recorded trial when it is written, a guided run when it is done. The
/// entities and the blueprint are the file's ([`bundle_recording`], [`guide_recording`]);
/// the trials arrive in the order they finish, and the object's pose is the first arrived
/// trial's (the file's is the first in [`read_runs`](crate::replay::runs::read_runs) order).
pub struct Live {
    state: std::sync::Mutex<LiveState>,
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live").finish_non_exhaustive()
    }
}

struct LiveState {
    w: Writer,
    /// Whether the stream was lost (nothing more is sent).
    lost: bool,
    /// The robot's links, from the first trial.
    frames: Option<LinkFrames>,
    /// The pose of `world/object` (the first trial's placement).
    placement: Option<Pose3>,
}

impl Live {
    /// Runs `f` on the stream unless it was lost. A failure (the viewer went away: the SDK
    /// gives up a flush after 5 s without a connection) loses the stream with one warning on
    /// standard error, and the work goes on: streaming never fails a job.
    fn with(&self, f: impl FnOnce(&mut LiveState) -> Result<()>) -> Result<()> {
        let mut state = self
            .state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if state.lost {
            return Ok(());
        }
        if let Err(e) = f(&mut state) {
            state.lost = true;
            eprintln!("warning: {e}; going on without streaming");
        }
        Ok(())
    }

    /// Runs `f` (the last part), then sends everything ([`Self::with`]'s rules).
    fn end(self, f: impl FnOnce(&mut LiveState) -> Result<()>) -> Result<()> {
        self.with(|s| {
            f(s)?;
            s.w.rec.flush_blocking().map_err(|e| s.w.error(e))
        })
    }

    /// The skill's part of a bundle's recording: the blueprint (with the panels of the trials
    /// when `trials` are to come), the object, the demonstrations, the stages and the
    /// references.
    pub fn skill(&self, skill: &Skill, takes: &[TakeData], trials: bool) -> Result<()> {
        self.with(|s| {
            let w = &mut s.w;
            let main = view_3d("world", "world", &[]);
            let bp = if trials {
                layout(main, &BUNDLE_PLOTS, "sim_time")
            } else {
                layout(main, &[], "phase")
            };
            w.blueprint(&bp)?;
            w.fixed("world", ar::ViewCoordinates::RIGHT_HAND_Z_UP())?;
            log_object(w, skill)?;
            log_demos(w, skill, takes)?;
            log_stages(w, skill)?;
            log_references(w, skill)?;
            w.rec.flush_blocking().map_err(|e| w.error(e))
        })
    }

    /// One recorded trial of `skill` on `robot`, as it is written.
    pub fn trial(&self, skill: &Skill, robot: &Robot, run: &RecordedRun) -> Result<()> {
        self.with(|s| {
            if s.frames.is_none() {
                s.frames = Some(robot_links(robot)?);
            }
            if s.placement.is_none() {
                for parent in [
                    "world/object",
                    "world/demos",
                    "world/stages",
                    "world/reference",
                ] {
                    s.w.fixed(parent, transform(&run.world_t_object))?;
                }
                s.placement = Some(run.world_t_object);
            }
            let LiveState {
                w,
                frames,
                placement,
                ..
            } = s;
            let Some(frames) = frames.as_ref() else {
                return Ok(());
            };
            let systems = System::candidates(skill.dimension);
            log_trial(w, skill, frames, systems, run, placement.as_ref())?;
            w.rec.flush_blocking().map_err(|e| w.error(e))
        })
    }

    /// The guide's part before its trials: the blueprint (with the panels to come) and the
    /// objects, as [`guide_recording`] has them.
    pub fn guide_scene(
        &self,
        objects: &[crate::shared_control::GuideObject<'_>],
        frames: &[String],
    ) -> Result<()> {
        self.with(|s| {
            let w = &mut s.w;
            w.blueprint(&layout(
                view_3d("world", "world", &[]),
                &GUIDE_PLOTS,
                "sim_time",
            ))?;
            log_guide_scene(w, objects, frames)?;
            w.rec.flush_blocking().map_err(|e| w.error(e))
        })
    }

    /// One guided run labelled `label` (`guided/<k>`, `compliant/<k>`) on `robot`.
    pub fn guided(
        &self,
        robot: &Robot,
        label: &str,
        run: &crate::shared_control::GuideRun,
    ) -> Result<()> {
        self.with(|s| {
            if s.frames.is_none() {
                s.frames = Some(robot_links(robot)?);
            }
            let LiveState { w, frames, .. } = s;
            if let Some(frames) = frames.as_ref() {
                log_guided_run(w, frames, label, run)?;
            }
            w.rec.flush_blocking().map_err(|e| w.error(e))
        })
    }

    /// The end of a guide: the file's blueprint for the runs labelled `labels`, and
    /// everything sent.
    pub fn finish_guide<'a>(self, labels: impl Iterator<Item = &'a str>) -> Result<()> {
        self.end(|s| s.w.blueprint(&guide_blueprint(labels)))
    }

    /// A sweep's layout: one panel per analysis of `analyses` (`sweep/<analysis>`, its
    /// strategies' success rates as series) on the `cell` timeline.
    pub fn sweep_layout(&self, analyses: &[String]) -> Result<()> {
        self.with(|s| {
            let panels = analyses.iter().map(|a| {
                TimeSeriesView::new(a.as_str())
                    .with_origin(format!("sweep/{a}"))
                    .into()
            });
            let bp = Blueprint::new(Vertical::new(panels))
                .with_auto_views(false)
                .with_auto_layout(false)
                .with_time_panel(TimePanel::new().with_timeline("cell"));
            s.w.blueprint(&bp)?;
            s.w.rec.flush_blocking().map_err(|e| s.w.error(e))
        })
    }

    /// One finished cell of a sweep: each strategy's success rate (`successes / trials`) in
    /// `analysis`' cell `cell`, under `sweep/<analysis>/<strategy>` on the `cell` timeline.
    pub fn sweep_cell(
        &self,
        analysis: &str,
        cell: usize,
        counts: &[crate::replay::sweep::SuccessCount],
    ) -> Result<()> {
        self.with(|s| {
            for c in counts.iter().filter(|c| c.trials > 0) {
                let entity = format!("sweep/{analysis}/{}", c.strategy);
                let colour = strategy_colour(c.strategy);
                name_series(&mut s.w, &entity, &c.strategy.to_string(), colour)?;
                let rate = c.successes as f64 / c.trials as f64;
                let times = TimeColumn::new_sequence("cell", [cell as i64]);
                s.w.columns(
                    &entity,
                    times,
                    ar::Scalars::new([rate]).columns_of_unit_batches(),
                )?;
            }
            s.w.rec.flush_blocking().map_err(|e| s.w.error(e))
        })
    }

    /// Everything sent.
    pub fn finish(self) -> Result<()> {
        self.end(|_| Ok(()))
    }

    /// The end of a bundle: the file's blueprint for its recorded `runs` (the robot of the
    /// first only), and everything sent.
    pub fn finish_bundle(self, runs: &[RecordedRun]) -> Result<()> {
        self.end(|s| {
            if runs.is_empty() {
                Ok(())
            } else {
                s.w.blueprint(&bundle_blueprint(runs))
            }
        })
    }
}

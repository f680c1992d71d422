//! ArUco marker tracks, as OpenCV's `estimatePoseSingleMarkers` gives them: one row per
//! detection, `t,marker_id,tx,ty,tz,rx,ry,rz` with `(rx, ry, rz)` the axis-angle (Rodrigues)
//! rotation vector of the marker in the camera frame. For every camera frame (one `t`) in which
//! both the hand's and the object's markers are seen, the hand's pose in the object marker's
//! frame is `T_obj^-1 T_hand T_offset`; frames missing either marker are skipped and counted.
//! The raw tracks are kept on `/markers/<id>`.

use crate::error::{Result, TableError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use crate::coords::Pose3;
use crate::ingest::Table;
use crate::ingest::demos::provenance;
use crate::object::ObjectSpec;
use crate::store::schema::{TOPIC_DEMO_EE_POSE, TOPIC_MARKERS};
use crate::store::{RecordingKind, RecordingWriter};

const EXPECTED: &str = "expected t,marker_id,tx,ty,tz,rx,ry,rz";

/// Options of [`ingest_markers`].
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerOptions {
    /// The hand's marker id.
    pub hand: u32,
    /// The object's marker id.
    pub object: u32,
    /// The end effector's pose in the hand marker's frame (identity by default).
    pub hand_offset: Pose3,
    /// The task.
    pub task: String,
    /// The object's primitive.
    pub object_spec: Option<ObjectSpec>,
    /// Overwrite an existing recording.
    pub force: bool,
}

/// What [`ingest_markers`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MarkerReport {
    /// The recording written.
    pub file: PathBuf,
    /// Camera frames with both markers (poses written).
    pub frames_used: usize,
    /// Camera frames without the hand marker.
    pub missing_hand: usize,
    /// Camera frames without the object marker.
    pub missing_object: usize,
}

fn iso(p: &Pose3) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p.position), p.orientation)
}

/// Ingests one marker-track table into `out_dir/<stem>.mcap`.
pub fn ingest_markers(file: &Path, out_dir: &Path, opts: &MarkerOptions) -> Result<MarkerReport> {
    let table = Table::read_with_numbers(file, &["marker_id", "tx", "ty", "tz", "rx", "ry", "rz"])?;
    let detections = Detections::read(file, &table)?;
    detections.check_roles(file, opts)?;
    let relative = detections.hand_in_object(opts);
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "markers".into());
    let out = out_dir.join(format!("{stem}.mcap"));
    let mut meta = provenance(
        RecordingKind::MarkerTrack,
        file,
        table.sha256(),
        out_dir,
        &opts.task,
    )?;
    if let Some(o) = &opts.object_spec {
        meta.object = o.clone();
    }
    for (key, value) in [
        ("hand_marker", opts.hand.to_string()),
        ("object_marker", opts.object.to_string()),
        ("frames_used", relative.poses.len().to_string()),
        ("frames_missing_hand", relative.missing_hand.to_string()),
        ("frames_missing_object", relative.missing_object.to_string()),
    ] {
        meta.extra.insert(key.into(), value);
    }
    let mut w = RecordingWriter::create(&out, opts.force)?;
    w.write_meta(&meta)?;
    for (id, track) in &detections.tracks {
        let topic = format!("{TOPIC_MARKERS}{id}");
        for (t, p) in track {
            w.write_pose(&topic, "camera", *t, p)?;
        }
    }
    for (t, p) in &relative.poses {
        w.write_pose(TOPIC_DEMO_EE_POSE, "object", *t, p)?;
    }
    let file = w.finish()?;
    Ok(MarkerReport {
        file,
        frames_used: relative.poses.len(),
        missing_hand: relative.missing_hand,
        missing_object: relative.missing_object,
    })
}

/// A track's detections, by camera frame and by marker.
struct Detections {
    /// Per camera frame (time, ns), the pose of each marker seen.
    frames: BTreeMap<u64, BTreeMap<u32, Pose3>>,
    /// Per marker, its poses in time order.
    tracks: BTreeMap<u32, Vec<(u64, Pose3)>>,
}

/// The hand's poses in the object's frame.
struct Relative {
    /// `(time, pose)` at each frame that saw both markers.
    poses: Vec<(u64, Pose3)>,
    /// Frames without the hand marker.
    missing_hand: usize,
    /// Frames with the hand but without the object marker.
    missing_object: usize,
}

impl Detections {
    /// The detections of `table` (read from `file`): marker ids that are whole numbers, times
    /// that do not go backwards, no marker twice in one camera frame.
    fn read(file: &Path, table: &Table) -> Result<Self> {
        let times = table.times(EXPECTED)?;
        let ids = table.f64_column("marker_id", EXPECTED)?;
        let positions = table.positions(["tx", "ty", "tz"], EXPECTED)?;
        let rvecs = table.positions(["rx", "ry", "rz"], EXPECTED)?;
        if table.height() == 0 {
            return Err(TableError::NoRows {
                path: file.to_path_buf(),
            }
            .into());
        }
        let bad = |row: usize, column: &str, value: String, reason: &'static str| {
            TableError::BadValue {
                path: file.to_path_buf(),
                row: row + 1,
                column: column.to_string(),
                value,
                reason,
            }
            .into()
        };
        let mut frames: BTreeMap<u64, BTreeMap<u32, Pose3>> = BTreeMap::new();
        let mut tracks: BTreeMap<u32, Vec<(u64, Pose3)>> = BTreeMap::new();
        for row in 0..table.height() {
            let id = ids[row];
            if !(id >= 0.0 && id.fract() == 0.0 && id <= f64::from(u32::MAX)) {
                return Err(bad(row, "marker_id", id.to_string(), "not a marker id"));
            }
            let id = id as u32;
            if row > 0 && times[row] < times[row - 1] {
                return Err(TableError::TimeOrder {
                    path: file.to_path_buf(),
                    row: row + 1,
                    previous: times[row - 1],
                    got: times[row],
                    duplicate: false,
                }
                .into());
            }
            let pose = Pose3 {
                position: positions[row],
                orientation: UnitQuaternion::from_scaled_axis(rvecs[row]),
            };
            if frames
                .entry(times[row])
                .or_default()
                .insert(id, pose)
                .is_some()
            {
                return Err(bad(
                    row,
                    "t",
                    times[row].to_string(),
                    "marker seen twice in one camera frame",
                ));
            }
            tracks.entry(id).or_default().push((times[row], pose));
        }
        Ok(Self { frames, tracks })
    }

    /// Refuses a hand or object marker id that the track never shows, naming those it does.
    fn check_roles(&self, file: &Path, opts: &MarkerOptions) -> Result<()> {
        for (id, role) in [(opts.hand, "hand"), (opts.object, "object")] {
            if !self.tracks.contains_key(&id) {
                return Err(TableError::UnknownMarker {
                    path: file.to_path_buf(),
                    id,
                    role,
                    present: self
                        .tracks
                        .keys()
                        .map(|k| k.to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                }
                .into());
            }
        }
        Ok(())
    }

    /// The hand in the object's frame, `T_object^-1 T_hand T_offset`, at every frame that saw
    /// both markers; the others counted.
    fn hand_in_object(&self, opts: &MarkerOptions) -> Relative {
        let offset = iso(&opts.hand_offset);
        let mut poses = Vec::new();
        let (mut missing_hand, mut missing_object) = (0, 0);
        for (t, seen) in &self.frames {
            match (seen.get(&opts.hand), seen.get(&opts.object)) {
                (Some(h), Some(o)) => {
                    let rel = iso(o).inverse() * iso(h) * offset;
                    poses.push((
                        *t,
                        Pose3 {
                            position: rel.translation.vector,
                            orientation: rel.rotation,
                        },
                    ));
                }
                (None, _) => missing_hand += 1,
                (_, None) => missing_object += 1,
            }
        }
        Relative {
            poses,
            missing_hand,
            missing_object,
        }
    }
}

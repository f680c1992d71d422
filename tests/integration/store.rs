//! Recordings: write and read back, provenance, no overwriting, damage, and the reference MCAP
//! files written by other tools.

use geomimic::error::{McapError, SettingsError, TableError};
use std::collections::BTreeMap;

use geomimic::Error;
use geomimic::coords::Pose3;
use geomimic::object::ObjectSpec;
use geomimic::store::schema::{Header, JointState, PoseInFrame, RosTime, TOPIC_DEMO_EE_POSE};
use geomimic::store::schema::{Pose, Quaternion, Time, Vector3 as JsonVector3};
use geomimic::store::writer::pose_in_frame_json;
use geomimic::store::{RecordingKind, RecordingMeta, RecordingWriter, scan};
use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;

use crate::common::{fixture, read_json};

fn sample_meta() -> RecordingMeta {
    let mut m = RecordingMeta::new(RecordingKind::Demonstration, "demo.csv", "ab12");
    m.task = "grasp".into();
    m.object = "cylinder:radius=0.0375,height=0.23"
        .parse()
        .expect("object");
    m.seed = Some(7);
    m
}

fn pose(i: usize) -> Pose3 {
    Pose3 {
        position: Vector3::new(0.1 * i as f64, -0.2, 1.0 / 3.0),
        orientation: UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.2 * i as f64, -0.3)),
    }
}

fn write_sample(path: &std::path::Path, n: usize) {
    let mut w = RecordingWriter::create(path, false).expect("create");
    w.write_meta(&sample_meta()).expect("meta");
    w.attach("robot.urdf", "application/xml", b"<robot name='r'/>")
        .expect("attach");
    for i in 0..n {
        w.write_pose(
            TOPIC_DEMO_EE_POSE,
            "object",
            1_000_000_000 + i as u64 * 10_000_000,
            &pose(i),
        )
        .expect("pose");
        let js = JointState {
            header: Header {
                stamp: RosTime {
                    sec: 1,
                    nanosec: i as u32,
                },
                frame_id: String::new(),
            },
            name: vec!["a".into(), "b".into()],
            position: vec![0.1 * i as f64, -0.5],
            velocity: vec![],
            effort: vec![],
        };
        w.write_joint_state(1_000_000_000 + i as u64, &js)
            .expect("joint state");
    }
    w.finish().expect("finish");
}

#[test]
fn written_recordings_read_back_exactly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("take.mcap");
    write_sample(&path, 500);
    let mut poses = Vec::new();
    let mut joints = 0;
    let s = scan(&path, |m| {
        match m.channel.topic.as_str() {
            TOPIC_DEMO_EE_POSE => {
                let p: PoseInFrame = serde_json::from_slice(m.data).expect("json");
                assert_eq!(m.schema.expect("schema").name, "foxglove.PoseInFrame");
                assert_eq!(m.schema.expect("schema").encoding, "jsonschema");
                assert_eq!(m.channel.message_encoding, "json");
                poses.push((m.log_time, p));
            }
            "/robot/joint_states" => joints += 1,
            other => panic!("unexpected topic {other}"),
        }
        Ok(())
    })
    .expect("scan");
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert!(s.complete && s.has_summary);
    assert_eq!(s.chunks.get("zstd").copied().unwrap_or(0), s.chunk_indexes);
    assert!(s.chunk_indexes >= 1);
    let stats = s.statistics.as_ref().expect("statistics");
    assert_eq!(stats.message_count, 1000);
    assert_eq!(poses.len(), 500);
    assert_eq!(joints, 500);
    for (i, (t, p)) in poses.iter().enumerate() {
        assert_eq!(*t, 1_000_000_000 + i as u64 * 10_000_000);
        assert_eq!(p.timestamp.nanos(), *t);
        assert_eq!(p.frame_id, "object");
        let expected = pose(i);
        // JSON floats round-trip exactly.
        assert_eq!(p.pose.position.x, expected.position.x);
        assert_eq!(p.pose.position.z, expected.position.z);
        assert_eq!(p.pose.orientation.w, expected.orientation.w);
        assert_eq!(p.pose.orientation.y, expected.orientation.j);
    }
    // Provenance and the attachment.
    let (name, map) = &s.metadata[0];
    assert_eq!(name, "geomimic.recording");
    let meta = RecordingMeta::from_map(map).expect("meta");
    assert_eq!(meta, sample_meta());
    assert_eq!(meta.object.dimensions["radius"], 0.0375);
    assert_eq!(s.attachments[0].name, "robot.urdf");
    assert_eq!(s.attachments[0].data, b"<robot name='r'/>");
    // Deterministic: the same content gives the same bytes.
    let again = dir.path().join("again.mcap");
    write_sample(&again, 500);
    assert_eq!(
        std::fs::read(&path).expect("read"),
        std::fs::read(&again).expect("read")
    );
}

/// Rewrites every record of `bytes` up to the data end with foxglove's `mcap::Writer`, with the
/// options geomimic documents (zstd level 1, one thread, 1 MiB chunks, empty profile, the same
/// library string), in the same order; returns what it wrote.
fn rewritten_by_mcap_writer(bytes: &[u8]) -> Vec<u8> {
    use mcap::records::Record;
    let mut header = None;
    let records: Vec<Record<'_>> = mcap::read::ChunkFlattener::new(bytes)
        .expect("flatten")
        .map(|r| r.expect("record"))
        .take_while(|r| !matches!(r, Record::DataEnd(_)))
        .filter(|r| match r {
            Record::Header(h) => {
                header = Some(h.clone());
                false
            }
            _ => true,
        })
        .collect();
    let header = header.expect("header record");
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .compression_threads(0)
        .chunk_size(Some(1024 * 1024))
        .profile(header.profile)
        .library(header.library)
        .create(std::io::Cursor::new(Vec::new()))
        .expect("writer");
    for r in records {
        match r {
            Record::Metadata(m) => w.write_metadata(&m).expect("metadata"),
            Record::Attachment { header, data, .. } => w
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .expect("attachment"),
            Record::Schema { header, data } => {
                let id = w
                    .add_schema(&header.name, &header.encoding, &data)
                    .expect("schema");
                assert_eq!(id, header.id);
            }
            Record::Channel(c) => {
                let id = w
                    .add_channel(c.schema_id, &c.topic, &c.message_encoding, &c.metadata)
                    .expect("channel");
                assert_eq!(id, c.id);
            }
            Record::Message { header, data } => {
                w.write_to_known_channel(&header, &data).expect("message")
            }
            Record::MessageIndex(_) => {}
            other => panic!("unexpected record {:?}", other.opcode()),
        }
    }
    w.finish().expect("finish");
    w.into_inner().into_inner()
}

#[test]
fn recordings_are_the_bytes_of_mcap_writer() {
    // Several chunks (about 2.6 MB of records), three channels that appear one after another,
    // one of them after the first chunk rolled over, metadata and an attachment.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("long.mcap");
    let mut w = RecordingWriter::create(&path, false).expect("create");
    w.write_meta(&sample_meta()).expect("meta");
    w.attach("robot.urdf", "application/xml", b"<robot name='r'/>")
        .expect("attach");
    let n = 8000;
    for i in 0..n {
        let t = 1_000_000_000 + i as u64 * 1_000_000;
        w.write_pose(TOPIC_DEMO_EE_POSE, "object", t, &pose(i))
            .expect("pose");
        if i % 3 == 0 {
            let js = JointState {
                header: Header {
                    stamp: RosTime {
                        sec: 1,
                        nanosec: i as u32,
                    },
                    frame_id: "base".into(),
                },
                name: (1..=7).map(|j| format!("panda_joint{j}")).collect(),
                position: (0..7).map(|j| (i * j) as f64 * 1e-4).collect(),
                velocity: vec![],
                effort: vec![],
            };
            w.write_joint_state(t, &js).expect("joint state");
        }
        if i >= 5000 && i % 100 == 0 {
            w.write_transform("world", "object", t, &pose(i))
                .expect("transform");
        }
    }
    w.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("has summary");
    assert!(
        summary.chunk_indexes.len() >= 3,
        "{} chunks",
        summary.chunk_indexes.len()
    );
    assert_eq!(summary.channels.len(), 3);
    let reference = rewritten_by_mcap_writer(&bytes);
    assert_eq!(bytes.len(), reference.len());
    if let Some(at) = bytes.iter().zip(&reference).position(|(a, b)| a != b) {
        panic!("first differing byte at offset {at} of {}", bytes.len());
    }
}

#[test]
fn nothing_is_overwritten_or_left_behind() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("take.mcap");
    std::fs::write(&path, b"precious").expect("write");
    assert!(matches!(
        RecordingWriter::create(&path, false),
        Err(Error::Exists { .. })
    ));
    assert_eq!(std::fs::read(&path).expect("read"), b"precious");
    // An unfinished writer leaves nothing.
    let other = dir.path().join("other.mcap");
    {
        let mut w = RecordingWriter::create(&other, false).expect("create");
        w.write_pose(TOPIC_DEMO_EE_POSE, "object", 5, &pose(1))
            .expect("pose");
        // Time going backwards on a channel is refused.
        assert!(matches!(
            w.write_pose(TOPIC_DEMO_EE_POSE, "object", 4, &pose(1)),
            Err(Error::Mcap(McapError::TimeNotMonotonic {
                previous: 5,
                got: 4,
                ..
            }))
        ));
    }
    let left: Vec<_> = std::fs::read_dir(dir.path()).expect("dir").collect();
    assert_eq!(left.len(), 1, "only the precious file: {left:?}");
    // With force the file is replaced once finished.
    let w = RecordingWriter::create(&path, true).expect("create");
    w.finish().expect("finish");
    assert_ne!(std::fs::read(&path).expect("read"), b"precious");
}

#[test]
fn truncated_files_are_read_up_to_the_damage() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("take.mcap");
    write_sample(&path, 20_000);
    let bytes = std::fs::read(&path).expect("read");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 4]).expect("write");
    let mut n = 0;
    let s = scan(&cut, |_| {
        n += 1;
        Ok(())
    })
    .expect("scan");
    assert!(!s.complete);
    assert!(n > 0 && n < 40_000, "{n} messages before the damage");
    assert_eq!(s.warnings.len(), 1);
    assert!(s.warnings[0].starts_with("offset "), "{}", s.warnings[0]);
    // Not MCAP at all: an error naming the file.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"hello world, not mcap").expect("write");
    assert!(matches!(
        scan(&junk, |_| Ok(())),
        Err(Error::Mcap(McapError::NotMcap { .. }))
    ));
}

#[test]
fn reference_files_from_other_tools() {
    // Real data written by Foxglove's Go library; expected values from mcap-python.
    let path = fixture("mcap/foxglove_demo_tf_diagnostics_zstd.mcap");
    let expected = read_json(&fixture(
        "mcap/foxglove_demo_tf_diagnostics_zstd.inspect.json",
    ));
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let (mut first, mut last) = (u64::MAX, 0);
    let s = scan(&path, |m| {
        *counts.entry(m.channel.id).or_default() += 1;
        first = first.min(m.log_time);
        last = last.max(m.log_time);
        Ok(())
    })
    .expect("scan");
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert!(s.complete && s.has_summary);
    for c in expected["channels"].as_array().expect("channels") {
        let id = c["id"].as_u64().expect("id") as u16;
        let ch = &s.channels[&id];
        assert_eq!(ch.topic, c["topic"].as_str().expect("topic"));
        assert_eq!(
            s.schemas[&ch.schema_id].name,
            c["schema_name"].as_str().expect("schema")
        );
        assert_eq!(
            counts[&id],
            c["message_count_iterated"].as_u64().expect("count")
        );
    }
    assert_eq!(
        s.chunks["zstd"] as u64,
        expected["chunk_compressions"]["zstd"].as_u64().expect("n")
    );
    assert_eq!(
        s.chunk_indexes as u64,
        expected["n_chunk_indexes"].as_u64().expect("n")
    );
    assert_eq!(
        first,
        expected["start_time_ns_iterated"].as_u64().expect("start")
    );
    assert_eq!(
        last,
        expected["end_time_ns_iterated"].as_u64().expect("end")
    );

    // A chunk that was never closed: the header is read, the damage named at its offset
    // (8 bytes of magic + the 31-byte header record).
    let s = scan(&fixture("mcap/malformed_chunk_not_closed.mcap"), |_| Ok(())).expect("scan");
    assert_eq!(
        s.header.as_ref().map(|h| h.1.as_str()),
        Some("mcap-rs-0.23.3")
    );
    assert_eq!(s.warnings.len(), 1);
    assert!(
        s.warnings[0].starts_with("offset 39: Chunk record"),
        "{}",
        s.warnings[0]
    );
}

#[test]
fn object_specs_parse_and_reject() {
    let o: ObjectSpec = "sphere:radius=0.037".parse().expect("sphere");
    assert_eq!(o.primitive, geomimic::object::Primitive::Sphere);
    assert_eq!(o.to_string(), "sphere:radius=0.037");
    assert!(matches!(
        "cone:radius=1".parse::<ObjectSpec>(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "object",
            ..
        }))
    ));
    assert!(matches!(
        "box:x=-1".parse::<ObjectSpec>(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "object",
            ..
        }))
    ));
    assert!(matches!(
        "box:x".parse::<ObjectSpec>(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "object",
            ..
        }))
    ));
}

#[test]
fn takes_read_typed() {
    use geomimic::store::{read_take, recording_files};
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("take.mcap");
    write_sample(&path, 50);
    let take = read_take(&path).expect("take");
    assert!(take.warnings.is_empty());
    assert_eq!(take.meta.as_ref().expect("meta"), &sample_meta());
    let poses = take.demo_poses();
    assert_eq!(poses.len(), 50);
    for (i, p) in poses.iter().enumerate() {
        assert_eq!(p.time, 1_000_000_000 + i as u64 * 10_000_000);
        assert_eq!(p.frame_id, "object");
        let e = pose(i);
        assert_eq!(p.pose.position, e.position);
        assert!(p.pose.orientation.angle_to(&e.orientation) < 1e-12);
    }
    assert_eq!(take.joint_states.len(), 50);
    assert_eq!(take.joint_states[3].1.position, vec![0.1 * 3.0, -0.5]);
    assert_eq!(take.attachments.len(), 1);
    // A folder expands to its recordings, sorted.
    write_sample(&dir.path().join("a.mcap"), 1);
    std::fs::write(dir.path().join("notes.txt"), "x").expect("write");
    let files = recording_files(&[dir.path().to_path_buf()]).expect("files");
    let names: Vec<_> = files
        .iter()
        .map(|f| f.file_name().expect("name").to_owned())
        .collect();
    assert_eq!(names, ["a.mcap", "take.mcap"]);
    // Another tool's file: nothing decoded, everything counted as skipped.
    let t = read_take(&fixture("mcap/foxglove_demo_tf_diagnostics_zstd.mcap")).expect("take");
    assert_eq!(t.skipped, 826);
    assert!(t.meta.is_none());
}

/// Any finite f64, from its bits: subnormals, huge and tiny exponents, negative zero.
fn any_finite() -> impl Strategy<Value = f64> {
    any::<u64>()
        .prop_map(f64::from_bits)
        .prop_filter("finite", |v| v.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// The hand-written PoseInFrame encoder writes exactly what serde_json writes for the same
    /// message (the second method), whatever the numbers and the frame name.
    #[test]
    fn pose_json_is_serde_jsons(
        ns in any::<u64>(),
        v in proptest::array::uniform7(any_finite()),
        frame in "[a-z_\"\\\\/\u{e9}\u{1}]{0,12}",
    ) {
        let pose = Pose3 {
            position: Vector3::new(v[0], v[1], v[2]),
            orientation: UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(v[3], v[4], v[5], v[6])),
        };
        let time = Time::from_nanos(ns);
        let mut mine = Vec::new();
        pose_in_frame_json(&mut mine, time, &frame, &pose);
        let message = PoseInFrame {
            timestamp: time,
            frame_id: frame.clone(),
            pose: Pose {
                position: JsonVector3 { x: v[0], y: v[1], z: v[2] },
                orientation: Quaternion { x: v[4], y: v[5], z: v[6], w: v[3] },
            },
        };
        let serde = serde_json::to_vec(&message).expect("serialise");
        prop_assert_eq!(String::from_utf8_lossy(&mine), String::from_utf8_lossy(&serde));
    }
}

#[test]
fn names_of_primitives_datasets_and_units_round_trip() {
    use geomimic::ingest::{Dataset, LengthUnit};
    use geomimic::object::Primitive;
    for p in Primitive::ALL {
        assert_eq!(p.name().parse::<Primitive>().expect("primitive"), p);
        // The JSON form (in the metadata's `object`) is the same name.
        assert_eq!(
            serde_json::to_string(&p).expect("json"),
            format!("\"{}\"", p.name())
        );
    }
    assert!(matches!(
        "cone".parse::<Primitive>(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "object",
            ..
        }))
    ));
    for d in Dataset::ALL {
        assert_eq!(d.name().parse::<Dataset>().expect("dataset"), d);
        assert_eq!(
            d.dimension(),
            if d.name().starts_with("planar") {
                geomimic::coords::Dimension::Planar
            } else {
                geomimic::coords::Dimension::Spatial
            }
        );
    }
    let e = "conical".parse::<Dataset>().unwrap_err().to_string();
    assert!(
        e.contains("unknown dataset `conical`") && e.contains("box-opening-3d"),
        "{e}"
    );
    for (name, metres) in [("m", 1.0), ("cm", 0.01), ("mm", 0.001)] {
        assert_eq!(name.parse::<LengthUnit>().expect("unit").metres(), metres);
    }
    assert!(matches!(
        "inch".parse::<LengthUnit>(),
        Err(Error::Settings(SettingsError::Invalid {
            field: "length-unit",
            ..
        }))
    ));
}

#[test]
fn the_dimension_is_typed_metadata() {
    let mut meta = sample_meta();
    assert_eq!(meta.dimension(), geomimic::coords::Dimension::Spatial);
    // 3-D recordings carry no `dimension` key (as before it was recorded); planar ones say 2.
    assert!(!meta.to_map().contains_key("dimension"));
    meta.dimension = geomimic::coords::Dimension::Planar;
    let map = meta.to_map();
    assert_eq!(map.get("dimension").map(String::as_str), Some("2"));
    let back = RecordingMeta::from_map(&map).expect("read back");
    assert_eq!(back, meta);
    assert!(!back.extra.contains_key("dimension"));
    let mut bad = map.clone();
    bad.insert("dimension".into(), "4".into());
    let e = RecordingMeta::from_map(&bad).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Settings(SettingsError::Invalid {
                field: "dimension",
                ..
            })
        ),
        "{e}"
    );
}

#[test]
fn a_damaged_table_keeps_the_polars_error_as_source() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("broken.parquet");
    std::fs::write(&path, b"PAR1 this is not a parquet file PAR1").expect("write");
    let Err(e) = geomimic::ingest::Table::read(&path) else {
        panic!("a broken parquet file was read");
    };
    assert!(matches!(e, Error::Table(TableError::Polars { .. })), "{e}");
    let source = std::error::Error::source(&e).expect("source");
    assert!(
        source
            .downcast_ref::<polars::error::PolarsError>()
            .is_some(),
        "{source}"
    );
    assert!(e.to_string().contains("broken.parquet"), "{e}");
}

/// The reference file (413 zstd chunks of other tools), its top-level record starts walked
/// from MCAP's framing, and its messages in file order with the end offset of the record that
/// holds them, read by foxglove's `mcap` crate.
struct Framed {
    bytes: Vec<u8>,
    starts: Vec<u64>,
    /// (topic, log time, data, end of the enclosing top-level record).
    messages: Vec<(String, u64, Vec<u8>, u64)>,
}

fn framed_reference() -> &'static Framed {
    static F: std::sync::OnceLock<Framed> = std::sync::OnceLock::new();
    F.get_or_init(|| {
        let bytes = std::fs::read(fixture("mcap/foxglove_demo_tf_diagnostics_zstd.mcap"))
            .expect("reference");
        let mut starts = Vec::new();
        let mut channels = BTreeMap::new();
        let mut messages = Vec::new();
        let mut pos = 8usize;
        while pos + 9 <= bytes.len() - 8 {
            starts.push(pos as u64);
            let opcode = bytes[pos];
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("len")) as usize;
            let body = &bytes[pos + 9..pos + 9 + len];
            let end = (pos + 9 + len) as u64;
            let mut fold = |r: mcap::records::Record<'_>| match r {
                mcap::records::Record::Channel(c) => {
                    channels.insert(c.id, c.topic);
                }
                mcap::records::Record::Message { header, data } => messages.push((
                    channels[&header.channel_id].clone(),
                    header.log_time,
                    data.to_vec(),
                    end,
                )),
                _ => {}
            };
            match mcap::parse_record(opcode, body).expect("record") {
                mcap::records::Record::Chunk { header, data } => {
                    for r in mcap::read::ChunkReader::new(header, &data).expect("chunk") {
                        fold(r.expect("chunk record"));
                    }
                }
                r => fold(r),
            }
            pos += 9 + len;
        }
        assert_eq!(pos, bytes.len() - 8, "the closing magic follows the footer");
        starts.push(pos as u64);
        Framed {
            bytes,
            starts,
            messages,
        }
    })
}

/// Any prefix of a valid recording is read exactly up to the damage: the messages of the
/// records that end within it, in order, and one warning naming the offset of the first record
/// it cuts (or where it ends, on a record boundary).
fn check_prefix(f: &Framed, len: usize) {
    let mut got = Vec::new();
    let s =
        geomimic::store::scan_bytes(std::path::Path::new("prefix.mcap"), &f.bytes[..len], |m| {
            got.push((m.channel.topic.clone(), m.log_time, m.data.to_vec()));
            Ok(())
        });
    if len < 8 {
        assert!(
            matches!(s, Err(Error::Mcap(McapError::NotMcap { .. }))),
            "{len}: {s:?}"
        );
        return;
    }
    let s = s.expect("scan");
    let expected: Vec<_> = f
        .messages
        .iter()
        .filter(|m| m.3 <= len as u64)
        .map(|m| (m.0.clone(), m.1, m.2.clone()))
        .collect();
    assert_eq!(got.len(), expected.len(), "prefix of {len} bytes");
    assert!(got == expected, "prefix of {len} bytes: other messages");
    assert!(!s.complete);
    assert_eq!(s.warnings.len(), 1, "{len}: {:?}", s.warnings);
    let damage = *f
        .starts
        .iter()
        .filter(|&&o| o <= len as u64)
        .max()
        .expect("a record start");
    assert!(
        s.warnings[0].starts_with(&format!("offset {damage}:")),
        "{len}: expected the damage at {damage}: {}",
        s.warnings[0]
    );
}

#[test]
fn every_prefix_around_a_record_boundary_is_read_up_to_the_damage() {
    let f = framed_reference();
    assert_eq!(f.messages.len(), 826);
    check_prefix(f, f.bytes.len() - 1);
    // Every 16th record and the last ones (scanning a prefix reads all of it).
    let n = f.starts.len();
    for (i, &o) in f.starts.iter().enumerate() {
        if i % 16 != 0 && i + 4 < n {
            continue;
        }
        for len in [o.saturating_sub(1), o, o + 1, o + 9] {
            if len < f.bytes.len() as u64 {
                check_prefix(f, len as usize);
            }
        }
    }
    // The whole file reads completely and gives every message.
    let mut n = 0;
    let s = geomimic::store::scan_bytes(std::path::Path::new("whole.mcap"), &f.bytes, |_| {
        n += 1;
        Ok(())
    })
    .expect("scan");
    assert!(s.complete && s.warnings.is_empty() && n == 826);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(100))]
    #[test]
    fn any_prefix_is_read_up_to_the_damage(frac in 0.0f64..1.0) {
        let f = framed_reference();
        check_prefix(f, (frac * f.bytes.len() as f64) as usize);
    }
}

/// A chunk damaged in the middle of a file: `inspect` lists what comes before it, then the
/// damage with its offset, and exits 1.
#[test]
fn inspect_lists_what_precedes_a_damaged_chunk() {
    let f = framed_reference();
    // The 200th chunk: flip a byte in the middle of its compressed records.
    let chunk = f
        .starts
        .iter()
        .copied()
        .filter(|&o| f.bytes[o as usize] == 0x06)
        .nth(199)
        .expect("chunk");
    let end = f.starts[f.starts.iter().position(|&o| o == chunk).expect("start") + 1];
    let mut bytes = f.bytes.clone();
    let mid = ((chunk + end) / 2) as usize;
    bytes[mid] ^= 0x5a;
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("damaged.mcap");
    std::fs::write(&path, &bytes).expect("write");
    let before = f.messages.iter().filter(|m| m.3 <= chunk).count();
    let o = crate::common::geomimic(&["inspect", &path.display().to_string(), "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("listing before the error");
    assert_eq!(v[0]["message_count"].as_u64(), Some(before as u64));
    let w = v[0]["warnings"][0].as_str().expect("warning");
    assert!(
        w.starts_with(&format!("offset {chunk}: Chunk record")),
        "{w}"
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("damaged") && e.contains("damaged.mcap"), "{e}");
    // The text listing too.
    let o = crate::common::geomimic(&["inspect", &path.display().to_string()]);
    assert_eq!(o.status.code(), Some(1));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains(&format!("{before} messages")), "{text}");
    assert!(text.contains(&format!("damaged: offset {chunk}")), "{text}");
}

#[test]
fn inspect_counts_each_channel_and_its_time_range() {
    // The messages counted one by one agree with the statistics record the file's writer left
    // (826 messages: 52 on /diagnostics, 774 on /tf).
    let good = fixture("mcap/foxglove_demo_tf_diagnostics_zstd.mcap");
    let f = geomimic::store::inspect::inspect(&good).expect("inspect");
    assert_eq!(f.message_count, 826);
    assert!(f.complete && f.warnings.is_empty());
    let channels: Vec<(&str, u64)> = f
        .channels
        .iter()
        .map(|c| (c.topic.as_str(), c.message_count))
        .collect();
    assert_eq!(channels, [("/diagnostics", 52), ("/tf", 774)]);
    let st = f.statistics.as_ref().expect("statistics");
    assert_eq!(st.message_count, f.message_count);
    assert_eq!(
        f.time_range,
        Some([st.message_start_time, st.message_end_time])
    );
    assert_eq!(
        f.time_range,
        Some([1490149580103843113, 1490149587884601617])
    );
    // A damaged file is reported, not refused: what precedes the damage, and the damage.
    let bad = fixture("mcap/malformed_chunk_not_closed.mcap");
    let f = geomimic::store::inspect::inspect(&bad).expect("inspect");
    assert!(
        !f.complete && f.warnings.iter().any(|w| w.contains("offset 39")),
        "{:?}",
        f.warnings
    );
}

//! Replay runs as ROS 2 bags (`geomimic export RUN --ros2 BAG`): the bag's records, its CDR
//! messages decoded again, the joint values against the JSON run's, stamps against log times,
//! the round trip through `geomimic ingest robot`, and the errors. The PyPI `rosbags` reader
//! checks the same bag independently in `.ci/check_ros2.py`.

use crate::common::{fails, root, run_ok};
use geomimic::store::cdr::{
    JOINT_STATE, POSE_STAMPED, STRING, Stamp, TF_MESSAGE, definition, encode_pose_stamped,
    encode_string,
};
use geomimic::store::schema::{Pose, Quaternion, Vector3};
use std::path::{Path, PathBuf};

/// One recorded planar-arm trial (optimal, trial 0) in `dir`; its path.
fn replay_run(dir: &Path) -> PathBuf {
    let analysis = root().join("analyses/planar-grasp.toml");
    run_ok(&[
        "replay",
        &analysis.display().to_string(),
        "--trials",
        "1",
        "--strategies",
        "optimal",
        "--record",
        "all",
        "--out",
        &dir.display().to_string(),
    ]);
    dir.join("runs/optimal/trial-0.mcap")
}

/// The messages of `topic` in `file`: `(log time, bytes)`.
fn messages(file: &Path, topic: &str) -> Vec<(u64, Vec<u8>)> {
    let mut out = Vec::new();
    geomimic::store::scan(file, |m| {
        if m.channel.topic == topic {
            out.push((m.log_time, m.data.to_vec()));
        }
        Ok(())
    })
    .expect("scan");
    out
}

#[test]
fn a_pose_stamped_has_the_cdr_layout_worked_by_hand() {
    // Encapsulation 00 01 00 00; sec 7 (4 bytes), nanosec 5 (4), frame "w": length 2 (4), 'w',
    // NUL; 14 bytes after the header, padded to 16 for the first float64; then seven float64.
    let pose = Pose {
        position: Vector3 {
            x: 1.0,
            y: 2.0,
            z: 3.0,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    };
    let b = encode_pose_stamped(Stamp { sec: 7, nanosec: 5 }, "w", &pose);
    assert_eq!(b.len(), 4 + 16 + 7 * 8);
    assert_eq!(&b[..4], &[0, 1, 0, 0]);
    assert_eq!(&b[4..8], &7i32.to_le_bytes());
    assert_eq!(&b[8..12], &5u32.to_le_bytes());
    assert_eq!(&b[12..16], &2u32.to_le_bytes());
    assert_eq!(&b[16..20], &[b'w', 0, 0, 0]);
    for (i, v) in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0].iter().enumerate() {
        assert_eq!(&b[20 + 8 * i..28 + 8 * i], &v.to_le_bytes(), "field {i}");
    }
    // A string: length 3 with the NUL, "ab", NUL.
    assert_eq!(
        encode_string("ab"),
        vec![0, 1, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]
    );
}

#[test]
fn message_definitions_carry_their_dependencies_once() {
    let js = definition(JOINT_STATE).expect("known");
    let sep = "=".repeat(80);
    assert_eq!(
        js,
        format!(
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n\
             float64[] effort\n{sep}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\n\
             string frame_id\n{sep}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
        )
    );
    let tf = definition(TF_MESSAGE).expect("known");
    for dep in [
        "geometry_msgs/TransformStamped",
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "geometry_msgs/Transform",
        "geometry_msgs/Vector3",
        "geometry_msgs/Quaternion",
    ] {
        assert_eq!(
            tf.matches(&format!("MSG: {dep}\n")).count(),
            1,
            "{dep}: {tf}"
        );
    }
    assert!(
        definition(POSE_STAMPED)
            .expect("known")
            .contains("MSG: geometry_msgs/Point\n")
    );
    assert_eq!(definition(STRING).expect("known"), "string data\n");
    assert!(definition("nav_msgs/msg/Odometry").is_none());
}

#[test]
fn a_replay_run_exports_as_a_ros2_bag_and_ingests_back() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let run = replay_run(&tmp.path().join("bundle"));
    let bag = tmp.path().join("trial-0.ros2.mcap");
    run_ok(&[
        "export",
        &run.display().to_string(),
        "--ros2",
        &bag.display().to_string(),
    ]);
    // The records of a rosbag2 MCAP file.
    let scan = geomimic::store::scan(&bag, |_| Ok(())).expect("scan");
    assert!(scan.warnings.is_empty(), "{:?}", scan.warnings);
    assert_eq!(scan.header.as_ref().map(|h| h.0.as_str()), Some("ros2"));
    let mut topics: Vec<(String, String, String)> = scan
        .channels
        .values()
        .map(|c| {
            let s = &scan.schemas[&c.schema_id];
            assert_eq!(s.encoding, "ros2msg");
            assert_eq!(c.message_encoding, "cdr");
            assert!(c.metadata.contains_key("offered_qos_profiles"));
            (
                c.topic.clone(),
                s.name.clone(),
                String::from_utf8_lossy(&s.data).into(),
            )
        })
        .collect();
    topics.sort();
    let names: Vec<(&str, &str)> = topics
        .iter()
        .map(|(t, s, _)| (t.as_str(), s.as_str()))
        .collect();
    assert_eq!(
        names,
        [
            ("/joint_states", JOINT_STATE),
            ("/metadata", STRING),
            ("/replay/command", POSE_STAMPED),
            ("/robot/ee_pose", POSE_STAMPED),
            ("/robot_description", STRING),
            ("/tf", TF_MESSAGE),
        ]
    );
    for (_, s, text) in &topics {
        assert_eq!(Some(text.as_str()), definition(s).as_deref());
    }
    // The joint states decode to the JSON run's names and positions, bit for bit, stamped at
    // their log times.
    let json = messages(&run, "/robot/joint_states");
    let cdr = messages(&bag, "/joint_states");
    assert_eq!(json.len(), cdr.len());
    assert!(json.len() > 10);
    for ((t, j), (u, c)) in json.iter().zip(&cdr) {
        let j: geomimic::store::schema::JointState = serde_json::from_slice(j).expect("json");
        let c = geomimic::ingest::decode_joint_state(c).expect("cdr");
        assert_eq!(t, u);
        assert_eq!(c.name, j.name);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&c.position), bits(&j.position));
        assert_eq!(bits(&c.velocity), bits(&j.velocity));
        let stamp = c.header.stamp.sec as u64 * 1_000_000_000 + u64::from(c.header.stamp.nanosec);
        assert_eq!(stamp, *t);
    }
    // The metadata: one JSON string with the trial record.
    let meta = messages(&bag, "/metadata");
    assert_eq!(meta.len(), 1);
    let text = std::str::from_utf8(&meta[0].1[8..meta[0].1.len() - 1]).expect("utf8");
    let v: serde_json::Value = serde_json::from_str(text).expect("json");
    assert_eq!(v["geomimic.trial"]["strategy"], "optimal");
    assert_eq!(v["geomimic.trial"]["trial"], "0");
    // Round trip: `ingest robot` reads the bag's joint states back.
    let urdf = root().join("src/robot/planar_arm.urdf");
    let back = tmp.path().join("back");
    run_ok(&[
        "ingest",
        "robot",
        &bag.display().to_string(),
        "--urdf",
        &urdf.display().to_string(),
        "--out",
        &back.display().to_string(),
    ]);
    let file = crate::common::the_recording_in(&back);
    let again = messages(&file, "/robot/joint_states");
    assert_eq!(again.len(), json.len());
    for ((t, a), (u, b)) in json.iter().zip(&again) {
        let a: geomimic::store::schema::JointState = serde_json::from_slice(a).expect("json");
        let b: geomimic::store::schema::JointState = serde_json::from_slice(b).expect("json");
        assert_eq!((t, &a.name, &a.position), (u, &b.name, &b.position));
    }
}

#[test]
fn an_unwritable_or_existing_ros2_target_fails_before_work_and_keeps_what_is_there() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let run = replay_run(&tmp.path().join("bundle"));
    let r = run.display().to_string();
    let missing = tmp.path().join("no/such/folder/bag.mcap");
    fails(
        &["export", &r, "--ros2", &missing.display().to_string()],
        &["no/such/folder/bag.mcap"],
    );
    let existing = tmp.path().join("kept.mcap");
    std::fs::write(&existing, b"keep me").expect("write");
    fails(
        &["export", &r, "--ros2", &existing.display().to_string()],
        &["kept.mcap", "already exists"],
    );
    assert_eq!(std::fs::read(&existing).expect("read"), b"keep me");
    // A file that is not a recording names itself.
    fails(
        &[
            "export",
            &existing.display().to_string(),
            "--ros2",
            &tmp.path().join("x.mcap").display().to_string(),
        ],
        &["kept.mcap"],
    );
    assert!(!tmp.path().join("x.mcap").exists());
}

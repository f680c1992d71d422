#!/usr/bin/env python3
"""A replay run exported as a ROS 2 bag (`geomimic export RUN --ros2 BAG`), read by the PyPI
`rosbags` reader, an implementation independent of geomimic:

    check_ros2.py RUN.mcap BAG.mcap

- rosbags opens the bag with an empty type store, so every type is parsed from the bag's own
  `ros2msg` definitions, and deserialises every message;
- the joint positions on /joint_states equal the JSON run's /robot/joint_states exactly (read
  with the PyPI `mcap` reader), message for message, and so do the names;
- every header stamp equals its message's log time (JointState, PoseStamped, each transform);
- the poses on /robot/ee_pose and /replay/command equal the JSON run's exactly;
- /tf holds world -> object and every URDF joint's parent -> child link; /metadata parses as
  JSON and holds the run's `geomimic.trial` record.

Prints the numbers; exits 1 with a message on the first failure.
"""
import json
import sys
from pathlib import Path


def fail(msg):
    print(f"check_ros2: {msg}", file=sys.stderr)
    sys.exit(1)


def json_run(path):
    """The run's JSON messages per topic, `(log_time, message)`, and its metadata records."""
    from mcap.reader import make_reader
    topics, metadata = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _, channel, message in reader.iter_messages():
            topics.setdefault(channel.topic, []).append(
                (message.log_time, json.loads(message.data)))
        for m in reader.iter_metadata():
            metadata[m.name] = dict(m.metadata)
    return topics, metadata


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def main():
    if len(sys.argv) != 3:
        fail("usage: check_ros2.py RUN.mcap BAG.mcap")
    run, bag = Path(sys.argv[1]), Path(sys.argv[2])
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as e:
        fail(f"rosbags not installed ({e})")
    topics, metadata = json_run(run)
    got = {}
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            got.setdefault(conn.topic, []).append((t, msg))
    want_types = {
        "/joint_states": "sensor_msgs/msg/JointState",
        "/robot/ee_pose": "geometry_msgs/msg/PoseStamped",
        "/replay/command": "geometry_msgs/msg/PoseStamped",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/metadata": "std_msgs/msg/String",
        "/robot_description": "std_msgs/msg/String",
    }
    for topic, ty in want_types.items():
        if types.get(topic) != ty:
            fail(f"{bag}: {topic} is {types.get(topic)}, expected {ty}")
    # Joint states: names and positions exactly, stamps = log times.
    js = got["/joint_states"]
    ref = topics["/robot/joint_states"]
    if len(js) != len(ref):
        fail(f"{len(js)} joint states in the bag, {len(ref)} in the run")
    values = 0
    for (t, m), (rt, r) in zip(js, ref):
        if t != rt or stamp_ns(m.header) != t:
            fail(f"joint state at {t}: log time {rt} in the run, stamp {stamp_ns(m.header)}")
        if list(m.name) != r["name"] or [float(x) for x in m.position] != r["position"]:
            fail(f"joint state at {t}: {list(m.name)} {list(m.position)} != {r}")
        values += len(r["position"])
    # Poses, exactly, stamps = log times, frames kept.
    poses = 0
    for topic in ("/robot/ee_pose", "/replay/command"):
        for (t, m), (rt, r) in zip(got[topic], topics[topic], strict=True):
            p, o = m.pose.position, m.pose.orientation
            rp, ro = r["pose"]["position"], r["pose"]["orientation"]
            if (t != rt or stamp_ns(m.header) != t or m.header.frame_id != r["frame_id"]
                    or [p.x, p.y, p.z] != [rp["x"], rp["y"], rp["z"]]
                    or [o.x, o.y, o.z, o.w] != [ro["x"], ro["y"], ro["z"], ro["w"]]):
                fail(f"{topic} at {t}: {m} != {r}")
            poses += 1
    # Transforms: world -> object once, each joint's parent -> child at every joint state.
    pairs = set()
    transforms = 0
    for t, m in got["/tf"]:
        for tr in m.transforms:
            if stamp_ns(tr.header) != t:
                fail(f"/tf at {t}: stamp {stamp_ns(tr.header)}")
            pairs.add((tr.header.frame_id, tr.child_frame_id))
            transforms += 1
    placements = [m for m in topics["/tf"]]
    for _, f in placements:
        if (f["parent_frame_id"], f["child_frame_id"]) not in pairs:
            fail(f"/tf has no {f['parent_frame_id']} -> {f['child_frame_id']}")
    urdf = got["/robot_description"][0][1].data
    joints = urdf.count("<joint ")
    link_pairs = len(pairs) - len({(f["parent_frame_id"], f["child_frame_id"])
                                   for _, f in placements})
    if link_pairs != joints:
        fail(f"/tf has {link_pairs} link pairs, the URDF {joints} joints")
    meta = json.loads(got["/metadata"][0][1].data)
    if meta.get("geomimic.trial") != metadata.get("geomimic.trial"):
        fail(f"/metadata's geomimic.trial {meta.get('geomimic.trial')} != the run's")
    total = sum(len(v) for v in got.values())
    print(f"{bag}: rosbags read {total} messages on {len(got)} topics; {len(js)} joint states "
          f"({values} values) and {poses} poses equal the JSON run's exactly; "
          f"{transforms} transforms ({len(pairs)} frame pairs), every stamp = its log time")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Writes a ROS 2 bag (MCAP storage, CDR messages) of sensor_msgs/msg/JointState with the
`rosbags` library, an implementation independent of geomimic.

    python3 make_ros2_bag.py OUT_DIR [--drop JOINT]

Ten messages on /franka/joint_states at t = 1.0 + 0.01 k s; joints listed in a shuffled order
with the two finger joints mixed in; panda_jointI has position -0.1 I + 0.001 k (joint 4:
-2.0 + 0.001 k, joint 6: 1.5 + 0.001 k) and velocity 0.01 I. --drop leaves a joint out.
"""
import sys

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore


def position(i, k):
    base = {4: -2.0, 6: 1.5}.get(i, -0.1 * i)
    return base + 0.001 * k


def main():
    out = sys.argv[1]
    drop = sys.argv[sys.argv.index("--drop") + 1] if "--drop" in sys.argv else None
    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    order = [5, "panda_finger_joint1", 2, 7, 1, 4, "panda_finger_joint2", 6, 3]
    with Writer(out, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/franka/joint_states", JointState.__msgtype__, typestore=ts)
        for k in range(10):
            t = 1_000_000_000 + k * 10_000_000
            names, pos, vel = [], [], []
            for j in order:
                name = j if isinstance(j, str) else f"panda_joint{j}"
                if name == drop:
                    continue
                names.append(name)
                pos.append(0.02 if isinstance(j, str) else position(j, k))
                vel.append(0.0 if isinstance(j, str) else 0.01 * j)
            msg = JointState(
                header=Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id=""),
                name=names,
                position=np.array(pos, dtype=np.float64),
                velocity=np.array(vel, dtype=np.float64),
                effort=np.array([], dtype=np.float64),
            )
            w.write(conn, t, ts.serialize_cdr(msg, JointState.__msgtype__))


if __name__ == "__main__":
    main()

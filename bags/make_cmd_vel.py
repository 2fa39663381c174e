#!/usr/bin/env python3
"""Writes a 1 s rosbag2 (MCAP) of geometry_msgs/Twist on /cmd_vel at 20 Hz, with rosbags.

  make_cmd_vel.py OUT_DIR SPEED_MPS YAW_RATE_RADPS

`swan-bag play OUT_DIR --loop` then drives headless_sim at a constant command while
`swan-bag record` records it (see bags/README.md). Times start at 0.
"""

import sys
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore


def main(argv):
    out, speed, yaw_rate = Path(argv[1]), float(argv[2]), float(argv[3])
    store = get_typestore(Stores.ROS2_JAZZY)
    Twist = store.types["geometry_msgs/msg/Twist"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/cmd_vel", Twist.__msgtype__, typestore=store)
        for i in range(20):
            msg = Twist(linear=Vector3(x=speed, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=yaw_rate))
            w.write(conn, i * 50_000_000, store.serialize_cdr(msg, Twist.__msgtype__))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

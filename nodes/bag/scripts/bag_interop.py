#!/usr/bin/env python3
"""Independent readers and writers for swan-bag's interoperability tests.

Run with the test environment's python (tools/python-env.sh prints it):

  bag_interop.py read <bag_dir>
      Reads the bag with rosbags' AnyReader and, file by file, with mcap + mcap-ros2-support
      (read_ros2_messages), decoding every message with each library's own parser, and prints
      one JSON object: {"rosbags": [...], "mcap_ros2": [...]}, each a list of
      {"topic", "type", "log_time", "msg"} in the order the library yields them, `msg` being
      the decoded message as plain JSON (arrays as lists).

  bag_interop.py write <bag_dir> <storage> [zstd]
      Writes a bag with rosbags' Writer (storage: mcap or sqlite3): 30 LaserScans on /scan
      (scan i at t0 + i*0.1 s, 16 beams, ranges[b] = i + b/4, frame "laser_front"), 20 Twists
      on /cmd_vel (twist j at t0 + j*0.15 s + 0.05 s, linear.x = j/8, angular.z = -j/16), and
      5 messages of a type unknown to Swan, acme_msgs/msg/Widget {string name, int32 id} on
      /widget. t0 = 1700000000 s. The Rust tests expect exactly this content.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

T0 = 1_700_000_000_000_000_000
WIDGET_MSG = "string name\nint32 id\n"


def plain(value):
    """Decoded message (rosbags dataclass or mcap_ros2 dynamic object) to JSON-able data."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (bytes, bytearray, memoryview)):
        return list(bytes(value))
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    fields = getattr(value, "__dataclass_fields__", None)
    if fields is not None:
        names = [n for n in fields if n != "__msgtype__"]
    else:
        names = list(getattr(value, "__slots__", ())) or [
            n for n in vars(value) if not n.startswith("_")
        ]
    return {n: plain(getattr(value, n)) for n in names}


def read_rosbags(path: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([path], default_typestore=store) as reader:
        for conn, timestamp, raw in reader.messages():
            out.append(
                {
                    "topic": conn.topic,
                    "type": conn.msgtype,
                    "log_time": timestamp,
                    "msg": plain(reader.deserialize(raw, conn.msgtype)),
                }
            )
    return out


def read_mcap_ros2(path: Path):
    from mcap_ros2.reader import read_ros2_messages

    files = [path] if path.is_file() else sorted(
        path.glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[-1])
    )
    out = []
    for f in files:
        for m in read_ros2_messages(str(f)):
            out.append(
                {
                    "topic": m.channel.topic,
                    "type": m.schema.name,
                    "log_time": m.log_time_ns,
                    "msg": plain(m.ros_msg),
                }
            )
    return out


def write(path: Path, storage: str, zstd: bool) -> None:
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(WIDGET_MSG, "acme_msgs/msg/Widget"))
    LaserScan = store.types["sensor_msgs/msg/LaserScan"]
    Header = store.types["std_msgs/msg/Header"]
    Stamp = store.types["builtin_interfaces/msg/Time"]
    Twist = store.types["geometry_msgs/msg/Twist"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    Widget = store.types["acme_msgs/msg/Widget"]
    import numpy as np

    inf = QosTime(9223372036, 854775807)
    sensor = Qos(
        QosHistory.KEEP_LAST, 5, QosReliability.BEST_EFFORT, QosDurability.VOLATILE,
        inf, inf, QosLiveliness.AUTOMATIC, inf, False,
    )
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    if zstd:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        scan = writer.add_connection(
            "/scan", LaserScan.__msgtype__, typestore=store, offered_qos_profiles=[sensor]
        )
        cmd = writer.add_connection("/cmd_vel", Twist.__msgtype__, typestore=store)
        widget = writer.add_connection("/widget", Widget.__msgtype__, typestore=store)
        events = []
        for i in range(30):
            t = T0 + i * 100_000_000
            msg = LaserScan(
                header=Header(stamp=Stamp(sec=t // 10**9, nanosec=t % 10**9), frame_id="laser_front"),
                angle_min=-1.0, angle_max=1.0, angle_increment=0.125, time_increment=0.0,
                scan_time=0.1, range_min=0.05, range_max=30.0,
                ranges=np.array([i + b / 4 for b in range(16)], dtype=np.float32),
                intensities=np.array([], dtype=np.float32),
            )
            events.append((t, scan, store.serialize_cdr(msg, LaserScan.__msgtype__)))
        for j in range(20):
            t = T0 + j * 150_000_000 + 50_000_000
            msg = Twist(linear=Vector3(x=j / 8, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=-j / 16))
            events.append((t, cmd, store.serialize_cdr(msg, Twist.__msgtype__)))
        for k in range(5):
            t = T0 + k * 500_000_000 + 10_000_000
            msg = Widget(name=f"w{k}", id=k)
            events.append((t, widget, store.serialize_cdr(msg, Widget.__msgtype__)))
        # Written in arrival order per topic batch, not time order: readers must sort.
        for t, conn, raw in events:
            writer.write(conn, t, raw)


def main(argv: list[str]) -> int:
    if len(argv) >= 3 and argv[1] == "read":
        path = Path(argv[2])
        json.dump({"rosbags": read_rosbags(path), "mcap_ros2": read_mcap_ros2(path)}, sys.stdout)
        return 0
    if len(argv) >= 4 and argv[1] == "write":
        write(Path(argv[2]), argv[3], len(argv) > 4 and argv[4] == "zstd")
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))

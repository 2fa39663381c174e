"""Copies a rosbag2 bag into rosbag2's SQLite storage (.db3) with Python `rosbags` (an
independent writer), for the replay tests: each connection of a type in rosbags' ROS 2 Jazzy
type store (definition and type hash from it) with its QoS, each of its messages with its
log time. Topics of other types (swan_msgs, people_msgs) are left out and listed.

    python bags/to_db3.py SRC_BAG DST_DIR [8|9]
"""

import sys
from pathlib import Path

from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore


def main(argv: list[str]) -> int:
    if len(argv) not in (3, 4):
        print(__doc__, file=sys.stderr)
        return 64
    src, dst = Path(argv[1]), Path(argv[2])
    version = int(argv[3]) if len(argv) == 4 else 8
    with Reader(src) as reader, Writer(dst, version=version, storage_plugin=StoragePlugin.SQLITE3) as writer:
        store = get_typestore(Stores.ROS2_JAZZY)
        out = {}
        for c in reader.connections:
            if c.msgtype not in store.types:
                print(f"left out {c.topic} ({c.msgtype}: not in the Jazzy type store)", file=sys.stderr)
                continue
            out[c.id] = writer.add_connection(
                c.topic,
                c.msgtype,
                typestore=store,
                serialization_format=c.ext.serialization_format,
                offered_qos_profiles=c.ext.offered_qos_profiles,
            )
        for c, t, raw in reader.messages():
            if c.id in out:
                writer.write(out[c.id], t, raw)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

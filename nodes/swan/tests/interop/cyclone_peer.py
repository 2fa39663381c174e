#!/usr/bin/env python3
"""An independent DDS peer for Swan's interop tests: Eclipse Cyclone DDS (PyPI `cyclonedds`).

    cyclone_peer.py sub TYPE --topic /scan --count N [--timeout-s S]
        Takes N samples and prints each as `sample <hex>`: Cyclone's own CDR serialisation
        (encapsulation header included) of what it received.
    cyclone_peer.py pub TYPE --topic /scan --count N [--timeout-s S]
        Waits for a matched reader, publishes N deterministic samples and prints each as
        `sent <hex>`, then waits for the readers to acknowledge them.
    cyclone_peer.py pub-malformed-first laserscan --topic /scan --count N
        The same, after 3 malformed samples of the same type name from a second participant.

TYPE is `laserscan` (sensor_msgs/msg/LaserScan) or `weights` (swan_msgs/msg/PlannerWeights).
Both sides use reliable, volatile, keep-last-16 QoS. Exit status: 0 done, 1 timeout or error.
Run it inside the test's network namespace; the domain is ROS_DOMAIN_ID.
"""

import argparse
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass

# The config must be in place before cyclonedds loads its C library: loopback only, unicast
# discovery (multicast on a namespace's loopback is unreliable), a participant index per process.
_CONFIG = """<?xml version="1.0" encoding="UTF-8"?>
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
"""
if "CYCLONEDDS_URI" not in os.environ:
    _cfg = tempfile.NamedTemporaryFile("w", suffix=".xml", prefix="swan-cyclone-", delete=False)
    _cfg.write(_CONFIG)
    _cfg.close()
    os.environ["CYCLONEDDS_URI"] = "file://" + _cfg.name

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.annotations import final  # noqa: E402
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint32  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


# IDL mirrors of the .msg definitions, with the DDS type names ROS 2 registers.
@final
@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@final
@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@final
@dataclass
class LaserScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    header: Header
    angle_min: float32
    angle_max: float32
    angle_increment: float32
    time_increment: float32
    scan_time: float32
    range_min: float32
    range_max: float32
    ranges: sequence[float32]
    intensities: sequence[float32]


@final
@dataclass
class PlannerWeights(IdlStruct, typename="swan_msgs::msg::dds_::PlannerWeights_"):
    header: Header
    w_time: float64
    w_feasibility: float64
    w_yaw_rate: float64
    w_static: float64
    w_dynamic: float64
    source: uint8
    reason: str


def make_laserscan(i: int) -> LaserScan:
    n = 1080
    fov = 1.5 * math.pi
    ranges = [1.0 + 0.5 * math.sin(j * 0.01 + i) for j in range(n)]
    ranges[7] = math.inf  # a beam without a return
    return LaserScan(
        header=Header(stamp=Time(sec=2000 + i, nanosec=123_456_789), frame_id="cyclone_laser"),
        angle_min=-fov / 2,
        angle_max=fov / 2,
        angle_increment=fov / (n - 1),
        time_increment=0.0,
        scan_time=0.1,
        range_min=0.05,
        range_max=30.0,
        ranges=ranges,
        intensities=[float(j % 7) for j in range(n)],
    )


def make_weights(i: int) -> PlannerWeights:
    return PlannerWeights(
        header=Header(stamp=Time(sec=3000 + i, nanosec=5), frame_id="base_link"),
        w_time=1.0 + i,
        w_feasibility=0.5,
        w_yaw_rate=2.25,
        w_static=4.0,
        w_dynamic=0.125 * i,
        source=i % 3,
        reason=f"cyclone sample {i}",
    )


@final
@dataclass
class BadLaserScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    """Claims to be a LaserScan: a header, then bytes that a LaserScan reader takes as seven
    zero floats and a `ranges` length of about 4e9, with no data behind it. A reader must
    reject it without a huge allocation. (With the 10-byte frame id below the header ends at
    offset 22; the reader pads to 24, so the length sits in the junk's last 4 bytes.)"""

    header: Header
    junk: array[uint8, 34]


def make_bad(i: int) -> BadLaserScan:
    return BadLaserScan(
        header=Header(stamp=Time(sec=i, nanosec=0), frame_id="malformed"),
        junk=[0] * 30 + [0xF0, 0xFF, 0xFF, 0xFF],
    )


TYPES = {"laserscan": (LaserScan, make_laserscan), "weights": (PlannerWeights, make_weights)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("role", choices=["pub", "sub", "pub-malformed-first"])
    ap.add_argument("type", choices=sorted(TYPES))
    ap.add_argument("--topic", required=True, help="ROS topic name, e.g. /scan")
    ap.add_argument("--count", type=int, default=5)
    ap.add_argument("--timeout-s", type=float, default=20.0)
    a = ap.parse_args()
    if not a.topic.startswith("/"):
        ap.error("--topic must be absolute")
    cls, make = TYPES[a.type]
    deadline = time.monotonic() + a.timeout_s
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    dp = DomainParticipant(domain)
    topic = Topic(dp, "rt" + a.topic, cls)
    qos = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(16),
    )
    if a.role == "sub":
        reader = DataReader(dp, topic, qos=qos)
        # A volatile reader takes only what a writer sends after the reader has matched it,
        # so tell the test when that is (on a loaded machine the two sides of discovery can
        # finish far apart).
        while reader.get_subscription_matched_status().current_count < 1:
            if time.monotonic() > deadline:
                print(f"timeout: no writer matched on {a.topic}", file=sys.stderr)
                return 1
            time.sleep(0.01)
        print("matched", file=sys.stderr, flush=True)
        got = 0
        while got < a.count:
            if time.monotonic() > deadline:
                print(f"timeout: {got} of {a.count} samples on {a.topic}", file=sys.stderr)
                return 1
            for s in reader.take(N=a.count - got):
                print("sample " + s.serialize().hex(), flush=True)
                got += 1
            time.sleep(0.005)
        return 0

    def matched(w: DataWriter) -> bool:
        while w.get_publication_matched_status().current_count < 1:
            if time.monotonic() > deadline:
                print(f"timeout: no reader matched on {a.topic}", file=sys.stderr)
                return False
            time.sleep(0.01)
        # The reader has matched us; give its side of discovery a moment to match us back.
        time.sleep(0.2)
        return True

    if a.role == "pub-malformed-first":
        if a.type != "laserscan":
            ap.error("malformed samples exist for laserscan only")
        # A second participant: one participant cannot hold two types under one topic name.
        bad_dp = DomainParticipant(domain)
        bad_writer = DataWriter(bad_dp, Topic(bad_dp, "rt" + a.topic, BadLaserScan), qos=qos)
        if not matched(bad_writer):
            return 1
        for i in range(3):
            bad_writer.write(make_bad(i))
            time.sleep(0.02)
        bad_writer.wait_for_acks(duration(seconds=max(0.1, deadline - time.monotonic())))

    writer = DataWriter(dp, topic, qos=qos)
    if not matched(writer):
        return 1
    for i in range(a.count):
        msg = make(i)
        writer.write(msg)
        print("sent " + msg.serialize().hex(), flush=True)
        time.sleep(0.02)
    writer.wait_for_acks(duration(seconds=max(0.1, deadline - time.monotonic())))
    return 0


if __name__ == "__main__":
    sys.exit(main())

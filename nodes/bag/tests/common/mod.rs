//! Shared helpers of the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use swan_bag::{BagWriter, QosProfile, WriterOptions};
use swan_common::Time;
use swan_msgs::builtin_interfaces::Time as RosTime;
use swan_msgs::geometry_msgs::{Twist, Vector3};
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::std_msgs::Header;

pub const T0: i64 = 1_700_000_000_000_000_000;

pub fn scan(i: usize, beams: usize) -> LaserScan {
    LaserScan {
        header: Header {
            stamp: RosTime::from_nanos(T0 + i as i64 * 100_000_000),
            frame_id: "laser_front".into(),
        },
        angle_min: -1.0,
        angle_max: 1.0,
        angle_increment: 0.125,
        time_increment: 0.0,
        scan_time: 0.1,
        range_min: 0.05,
        range_max: 30.0,
        ranges: (0..beams).map(|b| i as f32 + b as f32 / 4.0).collect(),
        intensities: Vec::new(),
    }
}

pub fn twist(j: usize) -> Twist {
    Twist {
        linear: Vector3 {
            x: j as f64 / 8.0,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: -(j as f64) / 16.0,
        },
    }
}

pub fn scan_time(i: usize) -> Time {
    Time::from_nanos(T0 + i as i64 * 100_000_000)
}

pub fn twist_time(j: usize) -> Time {
    Time::from_nanos(T0 + j as i64 * 150_000_000 + 50_000_000)
}

/// Writes `scans` LaserScans on /scan and `twists` Twists on /cmd_vel, interleaved in time
/// order, and closes the bag.
pub fn write_standard_bag(dir: &Path, options: WriterOptions, scans: usize, twists: usize) {
    let mut w = BagWriter::create(dir, options).expect("create bag");
    let mut events: Vec<(Time, bool, usize)> = (0..scans)
        .map(|i| (scan_time(i), true, i))
        .chain((0..twists).map(|j| (twist_time(j), false, j)))
        .collect();
    events.sort_by_key(|e| e.0);
    for (t, is_scan, k) in events {
        if is_scan {
            w.write("/scan", &[QosProfile::sensor_data()], t, &scan(k, 16))
                .expect("write scan");
        } else {
            w.write("/cmd_vel", &[QosProfile::reliable()], t, &twist(k))
                .expect("write twist");
        }
    }
    w.close().expect("close");
}

/// The test environment's python with rosbags, mcap and mcap-ros2-support. Panics (fails the
/// test) if it cannot be provided: these checks must not silently skip.
pub fn python() -> PathBuf {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/python-env.sh");
    let out = Command::new("bash")
        .arg(&script)
        .output()
        .unwrap_or_else(|e| panic!("running {}: {e}", script.display()));
    assert!(
        out.status.success(),
        "{} failed: {}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let path = String::from_utf8_lossy(&out.stdout).trim().to_owned();
    assert!(!path.is_empty(), "{} printed no python", script.display());
    PathBuf::from(path)
}

/// Runs `scripts/bag_interop.py` with `args`; panics with its stderr on failure.
pub fn interop(args: &[&str]) -> String {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/bag_interop.py");
    let out = Command::new(python())
        .arg(&script)
        .args(args)
        .output()
        .expect("running bag_interop.py");
    assert!(
        out.status.success(),
        "bag_interop.py {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

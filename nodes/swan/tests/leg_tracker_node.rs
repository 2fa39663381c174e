//! The `leg_tracker` node over DDS: its shipped params file, tracking the simulator's crowd
//! against ground truth, and malformed input. Each case in its own network namespace
//! (`tests/support`).

mod support;
use support::*;

use std::process::{Command, ExitCode};
use std::time::Duration;

use swan_common::{DVec2, Pose2, Time};
use swan_msgs::convert;
use swan_msgs::geometry_msgs::TransformStamped;
use swan_msgs::nav_msgs::Odometry;
use swan_msgs::people_msgs::People;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::tf2_msgs::TFMessage;
use swan_ros::Qos;

const CASES: &[Case] = &[
    Case {
        name: "leg_tracker_params_file_is_complete_and_valid",
        run: params_file_is_complete_and_valid,
        needs_python: false,
    },
    Case {
        name: "leg_tracker_tracks_the_sim_crowd_within_0_5_m",
        run: tracks_the_sim_crowd,
        needs_python: false,
    },
    Case {
        name: "leg_tracker_survives_and_counts_malformed_scans",
        run: survives_malformed_scans,
        needs_python: false,
    },
];

fn main() -> ExitCode {
    harness(CASES)
}

/// The file's parameter lines, comments and blank lines left out.
fn param_lines(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| l.split(" #").next().unwrap_or("").trim_end().to_string())
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .collect()
}

/// `params/leg_tracker.yaml` passes `--check-params` and holds exactly the defaults that
/// `--dump-params` prints (every key, none stale); a bad value is refused with exit 2.
fn params_file_is_complete_and_valid() -> CaseResult {
    let file = repo_root().join("params/leg_tracker.yaml");
    let file = file.to_string_lossy();
    check_params_file("leg_tracker")?;
    let dump = Command::new(bin("leg_tracker"))
        .arg("--dump-params")
        .output()
        .map_err(|e| e.to_string())?;
    let dumped = param_lines(&String::from_utf8_lossy(&dump.stdout));
    let shipped = param_lines(&std::fs::read_to_string(&*file).map_err(|e| e.to_string())?);
    if dumped != shipped {
        let missing: Vec<_> = dumped.iter().filter(|l| !shipped.contains(l)).collect();
        let extra: Vec<_> = shipped.iter().filter(|l| !dumped.contains(l)).collect();
        return Err(format!(
            "{file} differs from --dump-params: missing or changed {missing:?}, stale {extra:?}"
        ));
    }
    let bad = Command::new(bin("leg_tracker"))
        .args([
            "--check-params",
            "--ros-args",
            "--params-file",
            &file,
            "-p",
            "tracker.classifier.leg_threshold:=1.5",
        ])
        .output()
        .map_err(|e| e.to_string())?;
    let err =
        String::from_utf8_lossy(&bad.stderr).to_string() + &String::from_utf8_lossy(&bad.stdout);
    if bad.status.code() != Some(2) || !err.contains("tracker.classifier.leg_threshold") {
        return Err(format!("a bad threshold gave {} and `{err}`", bad.status));
    }
    Ok(())
}

/// People of one message: (stamp s, positions).
fn people_of(m: &People) -> (f64, Vec<DVec2>) {
    let (people, _) = convert::people_from_msg(m, 0.3);
    (
        people.stamp.as_secs_f64(),
        people.people.iter().map(|p| p.position_m).collect(),
    )
}

/// `headless_sim` (training world, 4x real time, robot standing) and `leg_tracker` (sim
/// time). Criterion, over every `/people` message from 3 s of sim time on (tracks need a few
/// scans to be confirmed), each paired with the ground-truth `/sim/people` message closest in
/// stamp (within 60 ms): of the true people within 5 m of the robot, at least 80 % have a
/// track within 0.5 m (recall; people hidden behind others count as misses), and at least
/// 80 % of the tracks within 5 m lie within 0.5 m of a true person (precision); at least 100
/// true person-samples scored, over at least 10 s of sim time.
fn tracks_the_sim_crowd() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let node = swan_node("leg_tracker_check")?;
        let people = node
            .subscription::<People>("/people", Qos::reliable().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let truth = node
            .subscription::<People>("/sim/people", Qos::reliable().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let odom = node
            .subscription::<Odometry>("/odom", Qos::reliable().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let mut tracker = Proc::spawn(
            &bin("leg_tracker"),
            &["--ros-args", "-p", "use_sim_time:=true"],
        )?;
        let mut sim = Proc::spawn(
            &bin("headless_sim"),
            &[
                "--ros-args",
                "-p",
                "real_time_factor:=4.0",
                "-p",
                "episodes:=1",
                "-p",
                "sim.episode.time_limit_s:=600.0",
                "-p",
                "sim.scene_file:=training",
            ],
        )?;
        let mut tracked: Vec<(f64, Vec<DVec2>)> = Vec::new();
        let mut truths: Vec<(f64, Vec<DVec2>)> = Vec::new();
        let mut robot: Vec<(f64, DVec2)> = Vec::new();
        let deadline = tokio::time::Instant::now() + WAIT + Duration::from_secs(15);
        loop {
            while let Some(r) = people.try_recv().map_err(|e| e.to_string())? {
                if r.msg.header.frame_id != "odom" {
                    return Err(format!("/people in frame {:?}", r.msg.header.frame_id));
                }
                if let Some(p) = r.msg.people.first()
                    && p.tagnames.first().map(String::as_str) != Some("radius_m")
                {
                    return Err(format!("a person without the radius tag: {p:?}"));
                }
                tracked.push(people_of(&r.msg));
            }
            while let Some(r) = truth.try_recv().map_err(|e| e.to_string())? {
                truths.push(people_of(&r.msg));
            }
            while let Some(r) = odom.try_recv().map_err(|e| e.to_string())? {
                let o = convert::odometry_from_msg(&r.msg).map_err(|e| e.to_string())?;
                robot.push((o.stamp.as_secs_f64(), o.pose.position()));
            }
            if tracked.last().is_some_and(|t| t.0 > 16.0) {
                break;
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!(
                    "{} /people messages, last at {:?} s\n{}\n{}",
                    tracked.len(),
                    tracked.last().map(|t| t.0),
                    tracker.report(),
                    sim.report()
                ));
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let (mut truth_n, mut truth_hit, mut track_n, mut track_hit) = (0, 0, 0, 0);
        let mut span = (f64::INFINITY, 0.0_f64);
        for (t, tracks) in tracked.iter().filter(|(t, _)| *t >= 3.0) {
            let Some((_, gt)) = truths
                .iter()
                .filter(|(s, _)| (s - t).abs() <= 0.06)
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            else {
                continue;
            };
            let Some(&(_, base)) = robot
                .iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            else {
                continue;
            };
            span = (span.0.min(*t), span.1.max(*t));
            for g in gt.iter().filter(|g| g.distance(base) <= 5.0) {
                truth_n += 1;
                if tracks.iter().any(|k| k.distance(*g) <= 0.5) {
                    truth_hit += 1;
                }
            }
            for k in tracks.iter().filter(|k| k.distance(base) <= 5.0) {
                track_n += 1;
                if gt.iter().any(|g| g.distance(*k) <= 0.5) {
                    track_hit += 1;
                }
            }
        }
        let recall = f64::from(truth_hit) / f64::from(truth_n.max(1));
        let precision = f64::from(track_hit) / f64::from(track_n.max(1));
        let figures = format!(
            "recall {recall:.3} ({truth_hit}/{truth_n}), precision {precision:.3} \
             ({track_hit}/{track_n}) within 5 m, over {:.1} .. {:.1} s of sim time",
            span.0, span.1
        );
        println!("{figures}");
        if truth_n < 100 || span.1 - span.0 < 10.0 {
            return Err(format!("too little scored: {figures}"));
        }
        if recall < 0.8 || precision < 0.8 {
            return Err(format!("{figures}\n{}", tracker.report()));
        }
        let s = tracker.interrupt()?;
        expect_success(&mut tracker, s)?;
        let s = sim.interrupt()?;
        expect_success(&mut sim, s)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

fn scan(stamp: Time, frame: &str, beams: usize) -> LaserScan {
    LaserScan {
        header: convert::header(stamp, frame),
        angle_min: -2.356,
        angle_max: 2.356,
        angle_increment: (4.712 / (beams - 1) as f64) as f32,
        time_increment: 0.0,
        scan_time: 0.1,
        range_min: 0.05,
        range_max: 30.0,
        ranges: vec![3.0; beams],
        intensities: Vec::new(),
    }
}

/// `leg_tracker` (wall clock) fed by the test: a mount on `/tf_static`, odometry at 50 Hz,
/// then scans with NaN and infinite ranges and too few intensities, a scan with a NaN angle
/// increment, an empty one, and one from a lidar with no mount. The node keeps running,
/// still publishes `/people` for the usable scans (the NaN one included), logs each kind of
/// fault, and its final counters show them; SIGINT exits 0.
fn survives_malformed_scans() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let node = swan_node("leg_tracker_feeder")?;
        let tf_static = node
            .publisher::<TFMessage>("/tf_static", Qos::latched())
            .map_err(|e| e.to_string())?;
        let odom = node
            .publisher::<Odometry>("/odom", Qos::reliable())
            .map_err(|e| e.to_string())?;
        let scans = node
            .publisher::<LaserScan>("/scan_front", Qos::sensor_data())
            .map_err(|e| e.to_string())?;
        let people = node
            .subscription::<People>("/people", Qos::reliable().with_depth(100))
            .map_err(|e| e.to_string())?;
        let mount: TransformStamped = convert::transform_to_msg(
            Time::ZERO,
            "base_link",
            "laser_front",
            &Pose2::new(0.8, 0.3, 0.7),
        );
        tf_static
            .publish(TFMessage {
                transforms: vec![mount],
            })
            .await
            .map_err(|e| e.to_string())?;
        let mut tracker = Proc::spawn(
            &bin("leg_tracker"),
            &["--ros-args", "-p", "stats_period_s:=0.0"],
        )?;
        people
            .wait_for_publishers(1, WAIT)
            .await
            .map_err(|e| format!("{e}\n{}", tracker.report()))?;
        scans
            .wait_for_subscriptions(1, WAIT)
            .await
            .map_err(|e| e.to_string())?;
        odom.wait_for_subscriptions(1, WAIT)
            .await
            .map_err(|e| e.to_string())?;

        let clock = node.clock().clone();
        let mut received_stamps: Vec<Time> = Vec::new();
        let mut sent_good: Vec<Time> = Vec::new();
        let deadline = tokio::time::Instant::now() + WAIT;
        let mut k: u64 = 0;
        // Until the node has answered a few usable-but-dirty scans (its mount arrived).
        while received_stamps
            .iter()
            .filter(|s| sent_good.contains(s))
            .count()
            < 3
        {
            let now = clock.now();
            odom.publish(convert::odometry_to_msg(
                now,
                "odom",
                "base_link",
                &Pose2::IDENTITY,
                0.0,
                0.0,
            ))
            .await
            .map_err(|e| e.to_string())?;
            k += 1;
            if k.is_multiple_of(5) {
                let mut s = scan(now, "laser_front", 541);
                match (k / 5) % 4 {
                    0 => {
                        // NaN and infinities among the ranges, and too few intensities.
                        for (i, r) in s.ranges.iter_mut().enumerate() {
                            *r = match i % 4 {
                                0 => f32::NAN,
                                1 => f32::INFINITY,
                                2 => f32::NEG_INFINITY,
                                _ => 3.0,
                            };
                        }
                        s.intensities = vec![1.0; 17];
                        sent_good.push(now);
                    }
                    1 => s.angle_increment = f32::NAN,
                    2 => {
                        s.ranges.clear();
                        s.angle_min = f32::NAN;
                    }
                    _ => s.header.frame_id = "laser_unmounted".into(),
                }
                scans.publish(s).await.map_err(|e| e.to_string())?;
            }
            while let Some(r) = people.try_recv().map_err(|e| e.to_string())? {
                received_stamps.push(convert::time_from_msg(&r.msg.header.stamp));
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!(
                    "{} /people for {} usable scans\n{}",
                    received_stamps.len(),
                    sent_good.len(),
                    tracker.report()
                ));
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        for needle in [
            "intensities do not match",
            "malformed LaserScan dropped",
            "no mount on /tf_static",
        ] {
            tracker.wait_for_stderr(needle, WAIT)?;
        }
        let s = tracker.interrupt()?;
        expect_success(&mut tracker, s)?;
        let stats = tracker
            .err_seen
            .iter()
            .rfind(|l| l.contains("stats:"))
            .cloned()
            .ok_or_else(|| format!("no final stats line\n{}", tracker.report()))?;
        let count = |key: &str| -> u64 {
            stats
                .split_whitespace()
                .find_map(|w| w.strip_prefix(&format!("{key}=")))
                .and_then(|v| v.parse().ok())
                .unwrap_or(0)
        };
        for key in [
            "beams_nan",
            "beams_no_return",
            "beams_negative_inf",
            "intensity_mismatch",
            "bad_scan",
            "unknown_mount",
        ] {
            if count(key) == 0 {
                return Err(format!("{key} not counted: {stats}"));
            }
        }
        Ok(())
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

//! `traj_tracker` over DDS against `headless_sim`: it follows a straight trajectory, stops for
//! a wall before touching it, stops at a trajectory's end and when the trajectory goes stale,
//! publishes `/cmd_vel` at its rate in sim time, drives forward on the front lidar alone but
//! does not back out without the rear one, slows for a person on `/people` walking close
//! beside it, and never moves on NaN odometry. Each case
//! runs in its own network namespace (see `support`).
//!
//! The scene is an empty hall written by the test: the robot starts at the origin facing +x,
//! a wall 10 m ahead, no pedestrians, the goal off the path (so the episode never ends).

mod support;

use std::path::PathBuf;
use std::process::{Command, ExitCode};
use std::time::Duration;

use support::*;
use swan_common::{PolyTrajectory, Pose2, Time};
use swan_msgs::convert;
use swan_msgs::geometry_msgs::{PoseStamped, Twist};
use swan_msgs::nav_msgs::Odometry;
use swan_msgs::swan_msgs::EpisodeEvent;
use swan_ros::{Node, Publisher, Qos, Subscription};

const CASES: &[Case] = &[
    Case {
        name: "params_file_is_accepted_and_matches_the_defaults",
        run: params_file,
        needs_python: false,
    },
    Case {
        name: "follows_a_straight_trajectory_and_stops_before_the_wall",
        run: follows_and_stops_before_wall,
        needs_python: false,
    },
    Case {
        name: "stops_at_the_end_and_when_the_trajectory_goes_stale",
        run: stops_at_end_and_when_stale,
        needs_python: false,
    },
    Case {
        name: "drives_without_the_rear_lidar_but_does_not_back_out_stops_on_an_empty_trajectory_and_not_without_the_front",
        run: lidar_coverage_and_empty_trajectory,
        needs_python: false,
    },
    Case {
        name: "slows_to_the_people_limit_for_a_person_on_people_and_speeds_up_when_they_go",
        run: people_limit,
        needs_python: false,
    },
    Case {
        name: "nan_odometry_is_rejected_without_motion",
        run: nan_odometry,
        needs_python: false,
    },
];

fn main() -> ExitCode {
    harness(CASES)
}

/// Where the wall ahead of the start is (x, m).
const WALL_X_M: f64 = 10.0;
/// The footprint's front overhang (the core's default), m.
const FRONT_M: f64 = 0.85;
/// The simulator's `real_time_factor`: 1 (the watchdogs' timeouts are in sim time, and a
/// loaded test machine must not trip them), or `SWAN_TT_REAL_TIME_FACTOR` (stress runs).
fn rtf_arg() -> String {
    let f = std::env::var("SWAN_TT_REAL_TIME_FACTOR").unwrap_or_else(|_| "1.0".into());
    format!("real_time_factor:={f}")
}

fn scene_file() -> Result<PathBuf, String> {
    let dir = std::env::temp_dir().join(format!("swan_tt_{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let path = dir.join("hall.yaml");
    let text = format!(
        "name: tracker_hall\n\
         description: an empty hall, a wall {WALL_X_M} m ahead of the start\n\
         bounds: [-3, -6, 12, 6]\n\
         walls:\n  - points: [[-2, -5], [{WALL_X_M}, -5], [{WALL_X_M}, 5], [-2, 5]]\n    closed: true\n\
         robot:\n  starts: [[0, 0, 0]]\n  goals: [[0, 4]]\n  min_start_goal_distance_m: 1.0\n"
    );
    std::fs::write(&path, text).map_err(|e| e.to_string())?;
    Ok(path)
}

fn start_sim() -> Result<Proc, String> {
    let scene = format!("sim.scene_file:={}", scene_file()?.display());
    let rtf = rtf_arg();
    Proc::spawn(
        &bin("headless_sim"),
        &[
            "--ros-args",
            "-p",
            &rtf,
            "-p",
            "episodes:=1",
            "-p",
            "sim.episode.time_limit_s:=600.0",
            "-p",
            &scene,
            "-p",
            "wait_for_cmd_vel:=true",
        ],
    )
}

fn start_tracker(extra: &[&str]) -> Result<Proc, String> {
    let mut args = vec!["--ros-args", "-p", "use_sim_time:=true"];
    args.extend_from_slice(extra);
    Proc::spawn(&bin("traj_tracker"), &args)
}

/// One odometry sample: (stamp, pose, forward speed).
#[derive(Clone, Copy, Debug)]
struct OdomSample {
    stamp: Time,
    pose: Pose2,
    speed_mps: f64,
}

struct Probe {
    node: Node,
    odom: Subscription<Odometry>,
    cmd: Subscription<Twist>,
    reference: Subscription<PoseStamped>,
    events: Subscription<EpisodeEvent>,
    traj: Publisher<swan_msgs::swan_msgs::PolyTrajectory>,
    samples: Vec<OdomSample>,
    cmds: Vec<(Time, Twist)>,
    refs: Vec<(Time, Pose2)>,
    collisions: Vec<String>,
}

impl Probe {
    fn new(odom_topic: &str) -> Result<Self, String> {
        let node = swan_node("tracker_check")?;
        let e = |e: swan_ros::RosError| e.to_string();
        Ok(Self {
            odom: node
                .subscription::<Odometry>(odom_topic, Qos::reliable().with_depth(1000))
                .map_err(e)?,
            cmd: node
                .subscription::<Twist>("/cmd_vel", Qos::reliable().with_depth(1000))
                .map_err(e)?,
            reference: node
                .subscription::<PoseStamped>(
                    "/traj_tracker/reference",
                    Qos::reliable().with_depth(1000),
                )
                .map_err(e)?,
            events: node
                .subscription::<EpisodeEvent>("/sim/events", Qos::latched().with_depth(100))
                .map_err(e)?,
            traj: node
                .publisher::<swan_msgs::swan_msgs::PolyTrajectory>(
                    "/st_planner/trajectory",
                    Qos::reliable(),
                )
                .map_err(e)?,
            node,
            samples: Vec::new(),
            cmds: Vec::new(),
            refs: Vec::new(),
            collisions: Vec::new(),
        })
    }

    /// Takes in what arrived; `/cmd_vel` messages are stamped with the newest odometry time.
    fn pump(&mut self) -> Result<(), String> {
        while let Some(r) = self.odom.try_recv().map_err(|e| e.to_string())? {
            let o = convert::odometry_from_msg(&r.msg).map_err(|e| e.to_string())?;
            self.samples.push(OdomSample {
                stamp: o.stamp,
                pose: o.pose,
                speed_mps: o.velocity_mps.x,
            });
        }
        let now = self.now();
        while let Some(r) = self.cmd.try_recv().map_err(|e| e.to_string())? {
            if !(r.msg.linear.x.is_finite() && r.msg.angular.z.is_finite()) {
                return Err(format!("non-finite /cmd_vel {:?}", r.msg));
            }
            self.cmds.push((now, r.msg));
        }
        while let Some(r) = self.reference.try_recv().map_err(|e| e.to_string())? {
            let (t, _, pose) = convert::pose_stamped_from_msg(&r.msg).map_err(|e| e.to_string())?;
            self.refs.push((t, pose));
        }
        while let Some(r) = self.events.try_recv().map_err(|e| e.to_string())? {
            if r.msg.kind == EpisodeEvent::COLLISION {
                self.collisions
                    .push(format!("{} at {} m/s", r.msg.detail, r.msg.value));
            }
        }
        Ok(())
    }

    fn now(&self) -> Time {
        self.samples.last().map_or(Time::ZERO, |s| s.stamp)
    }

    fn last(&self) -> Option<OdomSample> {
        self.samples.last().copied()
    }

    async fn publish(&self, t: &PolyTrajectory) -> Result<(), String> {
        self.traj
            .publish(convert::trajectory_to_msg(self.now(), "odom", t))
            .await
            .map_err(|e| e.to_string())
    }

    /// The first odometry (the sim is waiting for the tracker's /cmd_vel, then starts).
    async fn first_pose(&mut self, procs: &mut [&mut Proc]) -> Result<OdomSample, String> {
        let deadline = tokio::time::Instant::now() + WAIT;
        loop {
            self.pump()?;
            if let Some(s) = self.last() {
                return Ok(s);
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!("no odometry\n{}", reports(procs)));
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Runs until `done` says so, republishing `traj` every 0.2 s of wall time (when given);
    /// `Err` after `limit` of wall time.
    async fn drive_until(
        &mut self,
        traj: Option<&PolyTrajectory>,
        limit: Duration,
        procs: &mut [&mut Proc],
        mut done: impl FnMut(&Self) -> bool,
        what: &str,
    ) -> Result<(), String> {
        let deadline = tokio::time::Instant::now() + limit;
        let mut next_pub = tokio::time::Instant::now();
        loop {
            self.pump()?;
            if done(self) {
                return Ok(());
            }
            if let Some(t) = traj
                && tokio::time::Instant::now() >= next_pub
            {
                self.publish(t).await?;
                next_pub += Duration::from_millis(200);
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!(
                    "{what}: not within {limit:?}; last odometry {:?}\n{}",
                    self.last(),
                    reports(procs)
                ));
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }

    /// Stopped: the last `span_s` of odometry all below 1 cm/s.
    fn stopped_for(&self, span_s: f64) -> bool {
        let now = self.now();
        let recent: Vec<_> = self
            .samples
            .iter()
            .filter(|s| now.secs_since(s.stamp) <= span_s)
            .collect();
        self.samples
            .first()
            .is_some_and(|f| now.secs_since(f.stamp) > span_s)
            && recent.iter().all(|s| s.speed_mps.abs() < 0.01)
    }
}

fn reports(procs: &mut [&mut Proc]) -> String {
    procs
        .iter_mut()
        .map(|p| p.report())
        .collect::<Vec<_>>()
        .join("\n")
}

/// A straight trajectory along `from`'s heading, starting `lead_s` after `now`.
fn straight(
    from: &OdomSample,
    speed_mps: f64,
    duration_s: f64,
    lead_s: f64,
) -> Result<PolyTrajectory, String> {
    let mut t = swan_traj_tracker::scenarios::straight(from.pose, speed_mps, 1.5, duration_s)
        .ok_or("cannot build the trajectory")?;
    t.start_time = Time::from_nanos(from.stamp.nanos + (lead_s * 1e9) as i64);
    Ok(t)
}

fn params_file() -> CaseResult {
    let file = repo_root().join("params/traj_tracker.yaml");
    let file = file.to_string_lossy();
    let run = |args: &[&str]| {
        Command::new(bin("traj_tracker"))
            .args(args)
            .output()
            .map_err(|e| format!("cannot run traj_tracker: {e}"))
    };
    let ok = run(&["--check-params", "--ros-args", "--params-file", &file])?;
    if !ok.status.success() {
        return Err(format!(
            "--check-params rejected {file}: {}",
            String::from_utf8_lossy(&ok.stderr)
        ));
    }
    // The file holds every key at its default: it is what --dump-params prints.
    let dump = run(&["--dump-params"])?;
    let text = std::fs::read_to_string(&*file).map_err(|e| e.to_string())?;
    let body = |s: &str| {
        s.lines()
            .map(|l| l.split(" #").next().unwrap_or("").trim_end().to_string())
            .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
            .collect::<Vec<_>>()
    };
    let dumped = String::from_utf8_lossy(&dump.stdout).to_string();
    if body(&dumped) != body(&text) {
        return Err(format!(
            "{file} differs from --dump-params:\n{dumped}\n--- file\n{text}"
        ));
    }
    for (arg, key) in [
        ("tracker.mpc.horizon_steps:=1", "tracker.mpc.horizon_steps"),
        ("lidar_timeout_s:=5.0", "lidar_timeout_s"),
        ("no_such_key:=1", "no_such_key"),
    ] {
        let bad = run(&["--check-params", "--ros-args", "-p", arg])?;
        let err = String::from_utf8_lossy(&bad.stderr).to_string()
            + &String::from_utf8_lossy(&bad.stdout);
        if bad.status.code() != Some(2) || !err.contains(key) {
            return Err(format!(
                "`-p {arg}`: exit {:?}, output {err}",
                bad.status.code()
            ));
        }
    }
    Ok(())
}

fn follows_and_stops_before_wall() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let mut probe = Probe::new("/odom")?;
        let mut sim = start_sim()?;
        let mut tracker = start_tracker(&[])?;
        let start = probe.first_pose(&mut [&mut sim, &mut tracker]).await?;
        // 0.8 m/s for 30 s: far into the wall, which the robot must not reach.
        let traj = straight(&start, 0.8, 30.0, 0.5)?;
        let mut max_err = 0.0f64;
        let mut max_lateral = 0.0f64;
        probe
            .drive_until(
                Some(&traj),
                Duration::from_secs(60),
                &mut [&mut sim, &mut tracker],
                |p| {
                    p.last()
                        .is_some_and(|s| s.pose.x_m > 3.0 && p.stopped_for(1.0))
                },
                "stop before the wall",
            )
            .await?;
        // Tracking: odometry against the reference the tracker published at the same time,
        // while the wall is still far (its stop zone reaches less than 2 m ahead).
        let mut compared = 0;
        for (t, r) in &probe.refs {
            if r.x_m > WALL_X_M - FRONT_M - 3.0 {
                continue;
            }
            let Some(s) = probe
                .samples
                .iter()
                .min_by_key(|s| (s.stamp.nanos - t.nanos).abs())
                .filter(|s| (s.stamp.nanos - t.nanos).abs() <= 10_000_000)
            else {
                continue;
            };
            compared += 1;
            max_err = max_err.max((s.pose.position() - r.position()).length());
            max_lateral = max_lateral.max(s.pose.y_m.abs());
        }
        if compared < 100 {
            return Err(format!("only {compared} reference points to compare\n{}", tracker.report()));
        }
        let last = probe.last().ok_or("no odometry")?;
        let gap = WALL_X_M - (last.pose.x_m + FRONT_M);
        let report = format!(
            "max position error {max_err:.3} m, lateral {max_lateral:.3} m; stopped {gap:.2} m before the wall"
        );
        println!("{report}");
        if max_err > 0.1 || max_lateral > 0.05 {
            return Err(format!("poor tracking: {report}\n{}", tracker.report()));
        }
        if !(0.0..1.5).contains(&gap) || !probe.collisions.is_empty() {
            return Err(format!(
                "wall stop: {report}; collisions {:?}\n{}",
                probe.collisions,
                tracker.report()
            ));
        }
        tracker.pump();
        if !tracker.err_seen.iter().any(|l| l.contains("Obstacle {")) {
            return Err(format!(
                "no obstacle intervention logged\n{}",
                tracker.report()
            ));
        }
        // /cmd_vel at rate_hz of sim time, over the whole drive.
        let (t0, t1) = (
            probe.cmds.first().map_or(Time::ZERO, |c| c.0),
            probe.now(),
        );
        let span = t1.secs_since(t0);
        let n = probe.cmds.iter().filter(|c| c.0 > t0).count();
        let hz = n as f64 / span;
        println!("/cmd_vel: {n} messages over {span:.2} s of sim time = {hz:.1} Hz");
        if !(42.0..=55.0).contains(&hz) {
            return Err(format!(
                "/cmd_vel at {hz:.1} Hz of sim time (want about 50)"
            ));
        }
        let s = tracker.interrupt()?;
        expect_success(&mut tracker, s)?;
        tracker.pump();
        // The node's own figures: cycle times, CPU load and memory (it reads /proc/self).
        match tracker.err_seen.iter().find(|l| l.contains("stopped after")) {
            Some(l) => println!("{l}"),
            None => return Err(format!("no summary at exit\n{}", tracker.report())),
        }
        let s = sim.interrupt()?;
        expect_success(&mut sim, s)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

/// A person on `/people` walking beside the robot, 0.2 m from its side: the speed falls to
/// the people limit; once `/people` is empty, the plan's speed comes back.
fn people_limit() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let mut probe = Probe::new("/odom")?;
        let people_pub = probe
            .node
            .publisher::<swan_msgs::people_msgs::People>("/people", Qos::reliable())
            .map_err(|e| e.to_string())?;
        let mut sim = start_sim()?;
        let mut tracker = start_tracker(&[])?;
        let start = probe.first_pose(&mut [&mut sim, &mut tracker]).await?;
        let traj = straight(&start, 0.8, 30.0, 0.5)?;
        probe
            .drive_until(
                Some(&traj),
                Duration::from_secs(30),
                &mut [&mut sim, &mut tracker],
                |p| p.last().is_some_and(|s| s.speed_mps > 0.75),
                "cruise at 0.8 m/s",
            )
            .await?;
        let limit = swan_traj_tracker::TrajTrackerParams::default()
            .safety
            .people_max_speed_mps;
        // Phases: 0 with the person beside (until slow for 1 s of sim time), 1 without.
        let mut phase = 0;
        let mut slow_since: Option<Time> = None;
        let mut people_from: Option<Time> = None;
        let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
        let mut next_pub = tokio::time::Instant::now();
        loop {
            probe.pump()?;
            let s = probe.last().ok_or("no odometry")?;
            if tokio::time::Instant::now() >= next_pub {
                probe.publish(&traj).await?;
                let people = if phase == 0 {
                    vec![swan_common::Person {
                        id: 1,
                        position_m: swan_common::DVec2::new(s.pose.x_m + 0.4, s.pose.y_m - 0.85),
                        velocity_mps: swan_common::DVec2::new(s.speed_mps, 0.0),
                        radius_m: 0.3,
                        reliability: 1.0,
                    }]
                } else {
                    Vec::new()
                };
                people_pub
                    .publish(convert::people_to_msg(s.stamp, "odom", &people))
                    .await
                    .map_err(|e| e.to_string())?;
                people_from.get_or_insert(s.stamp);
                next_pub += Duration::from_millis(50);
            }
            if phase == 0 {
                if s.speed_mps <= limit + 0.05 {
                    let since = *slow_since.get_or_insert(s.stamp);
                    if s.stamp.secs_since(since) >= 1.0 {
                        let from = people_from.ok_or("no people sent")?;
                        let took = since.secs_since(from);
                        println!(
                            "slowed from 0.8 to {:.2} m/s in {took:.2} s of sim time",
                            s.speed_mps
                        );
                        // 0.45 m/s at 2.5 m/s^2 is 0.18 s, plus the base's lag and the DDS hop.
                        if took > 1.0 {
                            return Err(format!(
                                "slowed only after {took:.2} s\n{}",
                                tracker.report()
                            ));
                        }
                        phase = 1;
                    }
                } else {
                    slow_since = None;
                }
            } else if s.speed_mps > 0.75 {
                break;
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!(
                    "phase {phase} not done; last odometry {s:?}\n{}",
                    tracker.report()
                ));
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        if !probe.collisions.is_empty() {
            return Err(format!("collisions {:?}", probe.collisions));
        }
        let s = tracker.interrupt()?;
        expect_success(&mut tracker, s)?;
        let s = sim.interrupt()?;
        expect_success(&mut sim, s)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

fn stops_at_end_and_when_stale() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let mut probe = Probe::new("/odom")?;
        let mut sim = start_sim()?;
        let mut tracker = start_tracker(&[])?;
        let start = probe.first_pose(&mut [&mut sim, &mut tracker]).await?;
        // A trajectory that ends (6 s, 2.7 m), published all along: the robot stops at its end.
        let short = straight(&start, 0.6, 6.0, 0.5)?;
        let end = short.eval_rel(short.duration_s()).position_m;
        let end_time = Time::from_nanos(short.start_time.nanos + (6.0e9) as i64);
        probe
            .drive_until(
                Some(&short),
                Duration::from_secs(30),
                &mut [&mut sim, &mut tracker],
                |p| p.now() > end_time && p.stopped_for(1.0),
                "stop at the trajectory's end",
            )
            .await?;
        let at = probe.last().ok_or("no odometry")?;
        let miss = (at.pose.position() - end).length();
        println!("stopped {miss:.3} m from the end point");
        if miss > 0.15 {
            return Err(format!(
                "stopped {miss:.3} m from the end point {end:?}: {at:?}"
            ));
        }
        // A long trajectory, then silence: the robot brakes to a stop well before its end.
        let long = straight(&at, 0.6, 30.0, 0.2)?;
        let go = Time::from_nanos(probe.now().nanos + 4_000_000_000);
        probe
            .drive_until(
                Some(&long),
                Duration::from_secs(20),
                &mut [&mut sim, &mut tracker],
                |p| p.now() > go,
                "drive for 4 s",
            )
            .await?;
        let silent_from = probe.now();
        let v = probe.last().map_or(0.0, |s| s.speed_mps);
        if v < 0.4 {
            return Err(format!(
                "only {v} m/s on the long trajectory\n{}",
                tracker.report()
            ));
        }
        probe
            .drive_until(
                None,
                Duration::from_secs(20),
                &mut [&mut sim, &mut tracker],
                |p| p.stopped_for(0.5),
                "stop after the trajectory went stale",
            )
            .await?;
        // Stopped since: trajectory_timeout_s (2 s) + braking (0.6 / 2 m/s^2) + the window.
        let stopped_at = probe
            .samples
            .iter()
            .rev()
            .find(|s| s.speed_mps.abs() >= 0.01)
            .map_or(silent_from, |s| s.stamp);
        let after = stopped_at.secs_since(silent_from);
        println!("stale trajectory: stopped {after:.2} s (sim) after the last one");
        if !(1.5..=4.0).contains(&after) {
            return Err(format!(
                "stopped {after:.2} s after the trajectory went silent (want 2 s timeout + braking)\n{}",
                tracker.report()
            ));
        }
        tracker.pump();
        if !tracker.err_seen.iter().any(|l| l.contains("TrajectoryStale")) {
            return Err(format!("no stale-trajectory intervention\n{}", tracker.report()));
        }
        if !probe.collisions.is_empty() {
            return Err(format!("collisions: {:?}", probe.collisions));
        }
        let s = tracker.interrupt()?;
        expect_success(&mut tracker, s)?;
        let s = sim.interrupt()?;
        expect_success(&mut sim, s)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

fn nan_odometry() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let mut probe = Probe::new("/odom")?;
        // The tracker reads a relay of the simulator's odometry, which the test corrupts.
        let relay = probe
            .node
            .publisher::<Odometry>("/relay_odom", Qos::reliable())
            .map_err(|e| e.to_string())?;
        let mut sim = start_sim()?;
        let mut tracker = start_tracker(&["-r", "odom:=/relay_odom"])?;
        let raw = probe
            .node
            .subscription::<Odometry>("/odom", Qos::reliable().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let start = probe.first_pose(&mut [&mut sim, &mut tracker]).await?;
        let traj = straight(&start, 0.6, 20.0, 0.2)?;
        let mut corrupt = true;
        let phase_end = Time::from_nanos(start.stamp.nanos + 4_000_000_000);
        let deadline = tokio::time::Instant::now() + Duration::from_secs(40);
        let mut next_pub = tokio::time::Instant::now();
        loop {
            while let Some(r) = raw.try_recv().map_err(|e| e.to_string())? {
                let mut m = r.msg;
                if corrupt {
                    m.pose.pose.position.x = f64::NAN;
                    m.twist.twist.linear.x = f64::NAN;
                }
                relay.publish(m).await.map_err(|e| e.to_string())?;
            }
            probe.pump()?;
            if tokio::time::Instant::now() >= next_pub {
                probe.publish(&traj).await?;
                next_pub += Duration::from_millis(200);
            }
            let now = probe.now();
            if corrupt && now > phase_end {
                // 4 s of NaN odometry with a trajectory to follow: no motion at all.
                if let Some(c) = probe.cmds.iter().find(|c| c.1.linear.x != 0.0) {
                    return Err(format!("moved on NaN odometry: {:?}", c.1));
                }
                let moved = probe
                    .samples
                    .iter()
                    .map(|s| s.speed_mps.abs())
                    .fold(0.0, f64::max);
                if moved > 1e-6 || probe.cmds.len() < 50 {
                    return Err(format!(
                        "{moved} m/s, {} commands during NaN odometry\n{}",
                        probe.cmds.len(),
                        tracker.report()
                    ));
                }
                tracker.pump();
                if !tracker
                    .err_seen
                    .iter()
                    .any(|l| l.contains("rejected odometry"))
                {
                    return Err(format!("no rejection logged\n{}", tracker.report()));
                }
                corrupt = false;
            }
            // Then valid odometry: it drives (the check above could fail).
            if !corrupt
                && probe
                    .last()
                    .is_some_and(|s| s.pose.x_m > start.pose.x_m + 0.3)
            {
                break;
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!(
                    "corrupt {corrupt}, last odometry {:?}\n{}",
                    probe.last(),
                    reports(&mut [&mut sim, &mut tracker])
                ));
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        let s = tracker.interrupt()?;
        expect_success(&mut tracker, s)?;
        let s = sim.interrupt()?;
        expect_success(&mut sim, s)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

fn lidar_coverage_and_empty_trajectory() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let mut probe = Probe::new("/odom")?;
        let mut sim = start_sim()?;
        // No rear lidar: the front one covers the zone ahead, so the robot drives.
        let mut tracker = start_tracker(&["-r", "scan_rear:=/no_rear_scan"])?;
        let start = probe.first_pose(&mut [&mut sim, &mut tracker]).await?;
        let traj = straight(&start, 0.6, 20.0, 0.2)?;
        probe
            .drive_until(
                Some(&traj),
                Duration::from_secs(30),
                &mut [&mut sim, &mut tracker],
                |p| p.last().is_some_and(|s| s.pose.x_m > start.pose.x_m + 1.0),
                "drive 1 m on the front lidar alone",
            )
            .await?;
        // An empty trajectory means stop.
        let empty = PolyTrajectory {
            start_time: probe.now(),
            pieces: Vec::new(),
        };
        let asked = probe.now();
        probe
            .drive_until(
                Some(&empty),
                Duration::from_secs(20),
                &mut [&mut sim, &mut tracker],
                |p| p.stopped_for(0.5),
                "stop on an empty trajectory",
            )
            .await?;
        let took = probe.now().secs_since(asked) - 0.5;
        println!("empty trajectory: stopped within {took:.2} s (sim)");
        if took > 1.5 {
            return Err(format!("took {took:.2} s to stop on an empty trajectory"));
        }

        // Still no rear lidar, now a back-out (the path runs against the heading): nothing
        // covers the zone behind, so the robot brakes and stays instead of reversing blind.
        let here = probe.last().ok_or("no odometry")?;
        let flipped = OdomSample {
            pose: Pose2::new(
                here.pose.x_m,
                here.pose.y_m,
                here.pose.yaw_rad + std::f64::consts::PI,
            ),
            ..here
        };
        let back = straight(&flipped, 0.3, 10.0, 0.2)?;
        probe.cmds.clear();
        let until = Time::from_nanos(here.stamp.nanos + 3_000_000_000);
        probe
            .drive_until(
                Some(&back),
                Duration::from_secs(30),
                &mut [&mut sim, &mut tracker],
                |p| p.now() > until,
                "3 s of a back-out without the rear lidar",
            )
            .await?;
        let moved =
            (probe.last().ok_or("no odometry")?.pose.position() - here.pose.position()).length();
        let slowest = probe.cmds.iter().map(|c| c.1.linear.x).fold(0.0, f64::min);
        if moved > 0.02 || slowest < 0.0 || probe.cmds.len() < 50 {
            return Err(format!(
                "back-out without the rear lidar: moved {moved:.3} m, slowest command {slowest:.4} m/s, {} commands\n{}",
                probe.cmds.len(),
                tracker.report()
            ));
        }
        tracker.pump();
        if !tracker
            .err_seen
            .iter()
            .any(|l| l.contains("no fresh lidar covers the zone behind"))
        {
            return Err(format!(
                "the blind back-out was not logged\n{}",
                tracker.report()
            ));
        }
        println!("back-out without the rear lidar: moved {moved:.3} m, slowest command {slowest:.4} m/s");
        let s = tracker.interrupt()?;
        expect_success(&mut tracker, s)?;

        // No front lidar: nothing fresh covers the zone ahead, the robot must not move.
        let mut blind = start_tracker(&["-r", "scan_front:=/no_front_scan"])?;
        let here = probe.last().ok_or("no odometry")?;
        let traj = straight(&here, 0.6, 20.0, 0.2)?;
        probe.cmds.clear();
        let until = Time::from_nanos(here.stamp.nanos + 4_000_000_000);
        probe
            .drive_until(
                Some(&traj),
                Duration::from_secs(30),
                &mut [&mut sim, &mut blind],
                |p| p.now() > until,
                "4 s without the front lidar",
            )
            .await?;
        let moved =
            (probe.last().ok_or("no odometry")?.pose.position() - here.pose.position()).length();
        if moved > 0.02 || probe.cmds.iter().any(|c| c.1.linear.x != 0.0) || probe.cmds.len() < 50 {
            return Err(format!(
                "without the front lidar: moved {moved:.3} m, {} commands\n{}",
                probe.cmds.len(),
                blind.report()
            ));
        }
        blind.pump();
        if !blind
            .err_seen
            .iter()
            .any(|l| l.contains("no fresh lidar covers"))
        {
            return Err(format!(
                "the missing coverage was not logged\n{}",
                blind.report()
            ));
        }
        let s = blind.interrupt()?;
        expect_success(&mut blind, s)?;
        let s = sim.interrupt()?;
        expect_success(&mut sim, s)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

//! The `headless_sim` node's behaviour, message-free: a run of episodes one after another on
//! one ROS timeline (each episode's sim time shifted by where the last one ended), the base
//! driven by the newest `/cmd_vel` and braked when it goes stale, the world running on for a
//! pause after an episode ends, and the events and metrics of each episode. The DDS binary and
//! the in-process stack drive this one object.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_positive, check_range, check_range_int};
use swan_common::{DVec2, PeopleStamped, Pose2, Scan, Throttle, Time};

use crate::robot::Twist;
use crate::sim::{
    ContactWith, EpisodeMetrics, EpisodeStatus, Event, Sim, SimError, SimParams, SimState,
    StepOutput,
};
use crate::world::World;

/// The `headless_sim` node's params: exactly its section of `params/headless_sim.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeadlessSimParams {
    /// Simulated seconds per wall-clock second (1: real time; the stack keeps up at 10 and more).
    pub real_time_factor: f64,
    /// Seed of the first episode; episode `k` uses `seed + k`, so runs are reproducible.
    pub seed: i64,
    /// Episodes to run before the node exits; 0 runs episodes until shut down.
    pub episodes: i64,
    /// A `/cmd_vel` older than this (simulated time) is stale and the base brakes, s.
    pub cmd_vel_timeout_s: f64,
    /// Simulated time between one episode's end and the next start (the robot waits), s.
    pub pause_between_episodes_s: f64,
    /// Hold the world at time zero until something publishes `/cmd_vel`, so a stack that is
    /// still starting does not lose the first seconds of an episode.
    pub wait_for_cmd_vel: bool,
    /// Longest wall-clock wait for a `/cmd_vel` publisher before starting anyway, s.
    pub wait_for_cmd_vel_timeout_s: f64,
    /// Fixed frame of the world (ground truth, goals).
    pub map_frame: String,
    /// Odometry frame.
    pub odom_frame: String,
    /// The robot's base frame.
    pub base_frame: String,
    /// Everything the simulator core itself takes (scene, robot, lidars, crowd, episode rules).
    pub sim: SimParams,
}

impl Default for HeadlessSimParams {
    fn default() -> Self {
        Self {
            real_time_factor: 1.0,
            seed: 0,
            episodes: 0,
            cmd_vel_timeout_s: 0.5,
            pause_between_episodes_s: 1.0,
            wait_for_cmd_vel: false,
            wait_for_cmd_vel_timeout_s: 30.0,
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
            sim: SimParams::default(),
        }
    }
}

impl NodeParams for HeadlessSimParams {
    fn validate(&self) -> Result<(), Violation> {
        check_range("real_time_factor", self.real_time_factor, 0.01, 10_000.0)?;
        check_range_int("seed", self.seed, 0, i64::MAX)?;
        check_range_int("episodes", self.episodes, 0, i64::from(u32::MAX))?;
        check_positive("cmd_vel_timeout_s", self.cmd_vel_timeout_s)?;
        check_range(
            "pause_between_episodes_s",
            self.pause_between_episodes_s,
            0.0,
            3600.0,
        )?;
        check_range(
            "wait_for_cmd_vel_timeout_s",
            self.wait_for_cmd_vel_timeout_s,
            0.0,
            3600.0,
        )?;
        for (key, frame) in [
            ("map_frame", &self.map_frame),
            ("odom_frame", &self.odom_frame),
            ("base_frame", &self.base_frame),
        ] {
            if frame.is_empty() {
                return Err(Violation::new(key, "\"\"", "a frame name"));
            }
        }
        self.sim.validate().map_err(|v| Violation {
            key: format!("sim.{}", v.key),
            ..v
        })
    }
}

/// Kinds of episode event (`/sim/events`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// The episode began; value: the start-to-goal distance, m.
    Start,
    /// The goal was reached; value: the time since the start, s.
    GoalReached,
    /// An active collision; value: the speed, m/s.
    Collision,
    /// The time limit passed; value: the limit, s.
    Timeout,
    /// The episode ended (after any of the above); value: the episode's time, s.
    End,
}

/// One episode event, with the episode's task and its metrics so far.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeEvent {
    /// ROS time of the event.
    pub stamp: Time,
    pub episode: u32,
    pub kind: EventKind,
    pub value: f64,
    /// For people: which pedestrian was hit, the seed and task of a start, the metrics.
    pub detail: String,
    pub seed: u64,
    pub start: Pose2,
    pub goal: DVec2,
    pub metrics: EpisodeMetrics,
}

/// One odometry sample for `/odom` and `/tf`, in ROS time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomOut {
    pub stamp: Time,
    /// `odom -> base_link`.
    pub pose: Pose2,
    pub speed_mps: f64,
    pub yaw_rate_radps: f64,
    /// `map -> odom`: ground-truth localisation, so `map -> base_link` is the true pose.
    pub map_to_odom: Pose2,
}

/// What one physics tick produced, in ROS time.
#[derive(Debug, Clone, Default)]
pub struct SimStep {
    /// ROS time after the tick.
    pub now: Time,
    pub odom: Vec<OdomOut>,
    /// `(lidar index, scan)`: 0 is `lidar_front`, 1 `lidar_rear`.
    pub scans: Vec<(usize, Scan)>,
    /// Ground-truth people in the odometry frame, on ticks with scans (`/sim/people`).
    pub people: Option<PeopleStamped>,
    /// Episode events of the tick; a new episode's START comes with `started`.
    pub events: Vec<EpisodeEvent>,
    /// The goal of an episode that began in this tick (`/goal_pose`, map frame).
    pub started: Option<DVec2>,
    /// The core's output for the tick, in the episode's own time (from 0).
    pub raw: StepOutput,
}

/// The node's state: the episode running and the commands it drives on.
#[derive(Debug)]
pub struct SimNode {
    p: HeadlessSimParams,
    sim: Arc<Sim>,
    state: SimState,
    episode: u32,
    /// ROS time of the current episode's sim time zero.
    offset: Time,
    last_cmd: Option<(Twist, Time)>,
    /// When the current episode ended (its sim time), if it did.
    end_at: Option<Time>,
    rejected_cmds: u64,
    throttle: Throttle,
    finished: bool,
}

impl SimNode {
    /// The node on `world`; episode 0 begins at ROS time 0 with seed `seed`.
    pub fn new(p: HeadlessSimParams, world: World) -> Result<Self, SimError> {
        let sim = Sim::new(p.sim.clone(), world)?;
        Ok(Self::on(p, Arc::new(sim)))
    }

    /// The node on a simulator already built (shared by the runs of an evaluation).
    pub fn on(p: HeadlessSimParams, sim: Arc<Sim>) -> Self {
        let seed = p.seed as u64;
        Self {
            state: sim.reset(seed),
            sim,
            episode: 0,
            offset: Time::ZERO,
            last_cmd: None,
            end_at: None,
            rejected_cmds: 0,
            throttle: Throttle::new(5.0),
            finished: false,
            p,
        }
    }

    pub fn params(&self) -> &HeadlessSimParams {
        &self.p
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    pub fn state(&self) -> &SimState {
        &self.state
    }

    /// ROS time now.
    pub fn now(&self) -> Time {
        Time::from_nanos(self.offset.nanos + self.state.time.nanos)
    }

    pub fn episode(&self) -> u32 {
        self.episode
    }

    fn seed_of(&self, episode: u32) -> u64 {
        (self.p.seed as u64).wrapping_add(u64::from(episode))
    }

    /// Whether the episodes asked for (`episodes`, 0 for endless) have all ended.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The seconds of a physics tick.
    pub fn tick_s(&self) -> f64 {
        1.0 / self.p.sim.physics_hz
    }

    /// `(lidar frame, base_link -> lidar)` of each lidar, for `/tf_static`.
    pub fn lidar_mounts(&self) -> Vec<(String, Pose2)> {
        self.sim.lidar_mounts()
    }

    /// The current episode's START event and its goal (map frame), for the first episode:
    /// later ones come with the step that begins them.
    pub fn begin(&self) -> (EpisodeEvent, DVec2) {
        (self.start_event(), self.state.episode.goal)
    }

    fn event(&self, stamp: Time, kind: EventKind, value: f64, detail: String) -> EpisodeEvent {
        let ep = &self.state.episode;
        EpisodeEvent {
            stamp,
            episode: self.episode,
            kind,
            value,
            detail,
            seed: self.seed_of(self.episode),
            start: ep.start,
            goal: ep.goal,
            metrics: ep.metrics.clone(),
        }
    }

    fn start_event(&self) -> EpisodeEvent {
        let ep = &self.state.episode;
        let seed = self.seed_of(self.episode);
        self.event(
            self.offset,
            EventKind::Start,
            (ep.goal - ep.start.position()).length(),
            format!(
                "seed {seed} start ({:.2}, {:.2}, {:.2}) goal ({:.2}, {:.2})",
                ep.start.x_m, ep.start.y_m, ep.start.yaw_rad, ep.goal.x, ep.goal.y
            ),
        )
    }

    /// A velocity command (`/cmd_vel`) at ROS time `now`; one holding NaN or infinity is
    /// refused and brakes the base (no command in force).
    pub fn on_cmd_vel(&mut self, now: Time, twist: Twist) {
        if twist.speed_mps.is_finite() && twist.yaw_rate_radps.is_finite() {
            self.last_cmd = Some((twist, now));
        } else {
            self.rejected_cmds += 1;
            let n = self.rejected_cmds;
            self.throttle.warn(now, "cmd_vel", || {
                format!("rejected a /cmd_vel holding NaN or infinity ({n} so far); braking")
            });
            self.last_cmd = None;
        }
    }

    /// A `/cmd_vel` sample that could not be read: counted and warned about; the command in
    /// force stays until it goes stale, as if the sample had been lost.
    pub fn on_unreadable_cmd_vel(&mut self, now: Time, error: &dyn std::fmt::Display) {
        self.rejected_cmds += 1;
        let n = self.rejected_cmds;
        self.throttle.warn(now, "cmd_vel_unreadable", || {
            format!("could not read a /cmd_vel sample ({n} refused so far): {error}")
        });
    }

    /// Commands refused since start.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_cmds
    }

    /// One physics tick under the newest command (stale after `cmd_vel_timeout_s`: brake). At
    /// the end of an episode (after the pause) the END event, then the next episode's START.
    pub fn step(&mut self) -> Result<SimStep, SimError> {
        let now = self.now();
        let command = match self.last_cmd {
            Some((t, at)) if now.secs_since(at) <= self.p.cmd_vel_timeout_s => t,
            _ => Twist::default(),
        };
        let tick_s = self.tick_s();
        let raw = self.sim.step(&mut self.state, command, tick_s)?;
        let now = self.now();
        let offset = self.offset;
        let shift = |t: Time| Time::from_nanos(offset.nanos + t.nanos);
        let mut out = SimStep {
            now,
            ..SimStep::default()
        };
        for sample in &raw.odom {
            out.odom.push(OdomOut {
                stamp: shift(sample.stamp),
                pose: sample.reading.pose,
                speed_mps: sample.reading.speed_mps,
                yaw_rate_radps: sample.reading.yaw_rate_radps,
                map_to_odom: sample.true_pose.compose(&sample.reading.pose.inverse()),
            });
        }
        for (index, labelled) in &raw.scans {
            let mut scan = labelled.scan.clone();
            scan.stamp = shift(scan.stamp);
            out.scans.push((*index, scan));
        }
        if !raw.scans.is_empty() {
            // Ground truth in `odom`, where the stack tracks people.
            let people = PeopleStamped {
                stamp: now,
                frame_id: self.p.map_frame.clone(),
                people: self.state.people(),
            };
            let odom_from_map = self.state.map_to_odom().inverse();
            out.people = Some(people.transformed(&self.p.odom_frame, &odom_from_map));
        }
        for event in &raw.events {
            let e = match event {
                Event::ContactStart {
                    stamp,
                    with,
                    speed_mps,
                    active: true,
                } => self.event(
                    shift(*stamp),
                    EventKind::Collision,
                    *speed_mps,
                    match with {
                        ContactWith::Person(id) => format!("person {id}"),
                        ContactWith::Static(id) => format!("static {id:?}"),
                    },
                ),
                Event::GoalReached { stamp } => self.event(
                    shift(*stamp),
                    EventKind::GoalReached,
                    stamp.as_secs_f64(),
                    String::new(),
                ),
                Event::TimeLimit { stamp } => self.event(
                    shift(*stamp),
                    EventKind::Timeout,
                    self.sim.params().episode.time_limit_s,
                    String::new(),
                ),
                _ => continue,
            };
            out.events.push(e);
        }
        out.raw = raw;
        if self.state.episode.status != EpisodeStatus::Running {
            let time = self.state.time;
            let end = *self.end_at.get_or_insert(time);
            if time.secs_since(end) >= self.p.pause_between_episodes_s {
                self.end_episode(&mut out);
            }
        }
        Ok(out)
    }

    fn end_episode(&mut self, out: &mut SimStep) {
        let m = &self.state.episode.metrics;
        let summary = metrics_line(m, self.episode, self.seed_of(self.episode));
        log::info!("episode {} ended: {summary}", self.episode);
        out.events
            .push(self.event(self.now(), EventKind::End, m.time_s, summary));
        self.episode += 1;
        if self.p.episodes > 0 && i64::from(self.episode) >= self.p.episodes {
            self.finished = true;
            return;
        }
        self.offset = self.now();
        self.state = self.sim.reset(self.seed_of(self.episode));
        self.end_at = None;
        let start = self.start_event();
        log::info!(
            "episode {} (seed {}): {:.1} m to the goal",
            self.episode,
            start.seed,
            start.value
        );
        out.started = Some(self.state.episode.goal);
        out.events.push(start);
    }
}

/// An episode's metrics as `key=value` words, for people (the END event's detail, the log).
pub fn metrics_line(m: &EpisodeMetrics, episode: u32, seed: u64) -> String {
    format!(
        "episode={episode} seed={seed} complete={} time_s={:.2} distance_m={:.2} collided={} active_collisions={} min_person_distance_m={:.3} intimate_intrusions={} personal_intrusions={}",
        m.complete,
        m.time_s,
        m.distance_m,
        m.collided,
        m.active_collisions,
        m.min_person_distance_m,
        m.intimate_intrusions,
        m.personal_intrusions
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(episodes: i64, pause_s: f64, time_limit_s: f64) -> SimNode {
        let mut p = HeadlessSimParams {
            episodes,
            seed: 7,
            pause_between_episodes_s: pause_s,
            ..HeadlessSimParams::default()
        };
        p.sim.episode.time_limit_s = time_limit_s;
        let world = crate::scenes::builtin("test2_crowd")
            .expect("built in")
            .expect("valid");
        SimNode::new(p, world).expect("valid scene")
    }

    #[test]
    fn episodes_follow_one_another_on_one_timeline() {
        let mut n = node(2, 0.5, 1.0);
        let (start, goal) = n.begin();
        assert_eq!(
            (start.kind, start.episode, start.seed),
            (EventKind::Start, 0, 7)
        );
        assert_eq!(start.goal, goal);
        let mut events = Vec::new();
        let mut last_now = Time::ZERO;
        let mut scans = 0;
        while !n.finished() {
            let s = n.step().expect("steps");
            assert!(s.now > last_now, "ROS time only goes forward");
            last_now = s.now;
            scans += s.scans.len();
            if !s.scans.is_empty() {
                let people = s.people.expect("ground truth with every scan");
                assert_eq!(people.frame_id, "odom");
            }
            events.extend(s.events.into_iter().map(|e| (e.kind, e.episode, e.stamp)));
        }
        let kinds: Vec<(EventKind, u32)> = events.iter().map(|e| (e.0, e.1)).collect();
        assert_eq!(
            kinds,
            [
                (EventKind::Timeout, 0),
                (EventKind::End, 0),
                (EventKind::Start, 1),
                (EventKind::Timeout, 1),
                (EventKind::End, 1),
            ]
        );
        // Each episode: 1 s to the limit, 0.5 s of pause; the second starts where the first ended.
        let secs = |t: Time| t.as_secs_f64();
        assert!((secs(events[1].2) - 1.5).abs() < 1e-9, "{events:?}");
        assert!((secs(events[2].2) - 1.5).abs() < 1e-9);
        assert!((secs(events[4].2) - 3.0).abs() < 1e-9);
        assert_eq!(scans, 2 * 2 * 15, "two lidars at 10 Hz over 3 s");
    }

    #[test]
    fn the_base_drives_on_fresh_commands_and_brakes_on_stale_or_bad_ones() {
        let mut n = node(1, 0.0, 60.0);
        let go = Twist {
            speed_mps: 0.5,
            yaw_rate_radps: 0.0,
        };
        n.on_cmd_vel(n.now(), go);
        for _ in 0..50 {
            n.step().expect("steps");
        }
        // The command was given once at t = 0: stale after 0.5 s, so the base braked.
        assert!(n.state().robot.speed_mps.abs() < 0.05, "braked");
        for _ in 0..50 {
            n.on_cmd_vel(n.now(), go);
            n.step().expect("steps");
        }
        assert!(n.state().robot.speed_mps > 0.3, "driving");
        n.on_cmd_vel(
            n.now(),
            Twist {
                speed_mps: f64::NAN,
                yaw_rate_radps: 0.0,
            },
        );
        assert_eq!(n.rejected_commands(), 1);
        for _ in 0..50 {
            n.step().expect("steps");
        }
        assert!(
            n.state().robot.speed_mps.abs() < 0.05,
            "a NaN command brakes"
        );
        // An unreadable sample is as if lost: counted, and the command in force goes on.
        for _ in 0..20 {
            n.on_cmd_vel(n.now(), go);
            n.step().expect("steps");
        }
        n.on_unreadable_cmd_vel(n.now(), &"truncated CDR");
        assert_eq!(n.rejected_commands(), 2);
        n.step().expect("steps");
        assert!(n.state().robot.speed_mps > 0.1, "still driving");
    }

    #[test]
    fn the_end_event_carries_the_metrics() {
        let mut n = node(1, 0.0, 1.0);
        let mut end = None;
        while !n.finished() {
            for e in n.step().expect("steps").events {
                if e.kind == EventKind::End {
                    end = Some(e);
                }
            }
        }
        let end = end.expect("an END");
        assert!(!end.metrics.complete);
        assert!((end.metrics.time_s - 1.0).abs() < 1e-9);
        assert!(end.detail.contains("complete=false"), "{}", end.detail);
    }
}

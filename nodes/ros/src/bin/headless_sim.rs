//! `headless_sim`: the simulated robot for every test, training run and evaluation.
//!
//! Runs a `swan_sim` scene (social-force crowd with legs, two lidars, the car-like base) and
//! speaks to the stack exactly as the real robot's drivers do: `/scan_front`, `/scan_rear`
//! (sensor_msgs/LaserScan), `/odom` (nav_msgs/Odometry), `/tf` (`map -> odom -> base_link`),
//! `/tf_static` (`base_link -> laser_*`), the episode's goal on `/goal_pose` (latched), ground
//! truth people on `/sim/people` (people_msgs/People, `odom` frame), episode events on
//! `/sim/events`, and it is the time base: `/clock`. It drives the base from `/cmd_vel`; a stale
//! or missing command brakes the robot to a stop, as a real base controller would.
//!
//! With no arguments it runs the training world at real time, one episode after another.
//! `headless_sim --ros-args -p sim.scene_file:=test3_indoor -p real_time_factor:=5.0 -p episodes:=3`

use anyhow::{Context as _, bail};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};
use swan_common::params::{NodeParams, Violation, check_positive, check_range, check_range_int};
use swan_common::{DVec2, Pose2, Time};
use swan_msgs::geometry_msgs::{PoseStamped, Twist as TwistMsg};
use swan_msgs::nav_msgs::Odometry;
use swan_msgs::people_msgs::People;
use swan_msgs::rosgraph_msgs::Clock;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::EpisodeEvent;
use swan_msgs::tf2_msgs::TFMessage;
use swan_ros::{Qos, convert};
use swan_sim::robot::Twist;
use swan_sim::sim::{ContactWith, EpisodeStatus, Event, Sim, SimParams, SimState};
use swan_sim::world::World;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct HeadlessSimParams {
    /// Simulated seconds per wall-clock second (1: real time; the stack keeps up at 10 and more).
    real_time_factor: f64,
    /// Seed of the first episode; episode `k` uses `seed + k`, so runs are reproducible.
    seed: i64,
    /// Episodes to run before the node exits; 0 runs episodes until shut down.
    episodes: i64,
    /// A `/cmd_vel` older than this (simulated time) is stale and the base brakes, s.
    cmd_vel_timeout_s: f64,
    /// Simulated time between one episode's end and the next start (the robot waits), s.
    pause_between_episodes_s: f64,
    /// Hold the world at time zero until something publishes `/cmd_vel`, so a stack that is
    /// still starting does not lose the first seconds of an episode.
    wait_for_cmd_vel: bool,
    /// Longest wall-clock wait for a `/cmd_vel` publisher before starting anyway, s.
    wait_for_cmd_vel_timeout_s: f64,
    /// Fixed frame of the world (ground truth, goals).
    map_frame: String,
    /// Odometry frame.
    odom_frame: String,
    /// The robot's base frame.
    base_frame: String,
    /// Everything the simulator core itself takes (scene, robot, lidars, crowd, episode rules).
    sim: SimParams,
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

/// The scene, logging where it came from (see [`swan_sim::scenes::find`]).
fn load_world(scene: &str) -> anyhow::Result<World> {
    let (world, source) = swan_sim::scenes::find(scene)?;
    if let swan_sim::scenes::SceneSource::Builtin(name) = source
        && name != scene
    {
        log::info!("scene file {scene} not found here: using the built-in scene `{name}`");
    }
    Ok(world)
}

fn event_msg(
    stamp: Time,
    frame: &str,
    episode: u32,
    kind: u8,
    value: f64,
    detail: String,
) -> EpisodeEvent {
    EpisodeEvent {
        header: convert::header(stamp, frame),
        episode,
        kind,
        value,
        detail,
    }
}

/// Everything the node publishes.
struct Outputs {
    clock: swan_ros::Publisher<Clock>,
    scans: [swan_ros::Publisher<LaserScan>; 2],
    odom: swan_ros::Publisher<Odometry>,
    tf: swan_ros::Publisher<TFMessage>,
    people: swan_ros::Publisher<People>,
    goal: swan_ros::Publisher<PoseStamped>,
    events: swan_ros::Publisher<EpisodeEvent>,
}

/// Publishes what one physics step produced, stamps shifted by the episode's start time.
async fn publish_step(
    out: &Outputs,
    p: &HeadlessSimParams,
    sim: &Sim,
    state: &SimState,
    episode: u32,
    offset: Time,
    step: &swan_sim::sim::StepOutput,
) -> anyhow::Result<()> {
    let now = Time::from_nanos(offset.nanos + state.time.nanos);
    for sample in &step.odom {
        let stamp = Time::from_nanos(offset.nanos + sample.stamp.nanos);
        let odom_pose = sample.reading.pose;
        out.odom
            .publish(convert::odometry_to_msg(
                stamp,
                &p.odom_frame,
                &p.base_frame,
                &odom_pose,
                sample.reading.speed_mps,
                sample.reading.yaw_rate_radps,
            ))
            .await?;
        // Ground-truth localisation: map -> odom makes map -> base_link the true pose.
        let map_to_odom = sample.true_pose.compose(&odom_pose.inverse());
        out.tf
            .publish(TFMessage {
                transforms: vec![
                    convert::transform_to_msg(stamp, &p.map_frame, &p.odom_frame, &map_to_odom),
                    convert::transform_to_msg(stamp, &p.odom_frame, &p.base_frame, &odom_pose),
                ],
            })
            .await?;
    }
    for (index, labelled) in &step.scans {
        let mut scan = labelled.scan.clone();
        scan.stamp = Time::from_nanos(offset.nanos + scan.stamp.nanos);
        if let Some(publisher) = out.scans.get(*index) {
            publisher.publish(convert::scan_to_msg(&scan)).await?;
        }
    }
    if !step.scans.is_empty() {
        // Ground truth in `odom`, where the stack tracks people.
        let odom_from_map = state.map_to_odom().inverse();
        let people: Vec<_> = state
            .people()
            .into_iter()
            .map(|mut person| {
                person.position_m = odom_from_map.transform_point(person.position_m);
                person.velocity_mps = rotate(person.velocity_mps, odom_from_map.yaw_rad);
                person
            })
            .collect();
        out.people
            .publish(convert::people_to_msg(now, &p.odom_frame, &people))
            .await?;
    }
    for event in &step.events {
        let msg = match event {
            Event::ContactStart {
                stamp,
                with,
                speed_mps,
                active: true,
            } => event_msg(
                Time::from_nanos(offset.nanos + stamp.nanos),
                &p.map_frame,
                episode,
                EpisodeEvent::COLLISION,
                *speed_mps,
                match with {
                    ContactWith::Person(id) => format!("person {id}"),
                    ContactWith::Static(id) => format!("static {id:?}"),
                },
            ),
            Event::GoalReached { stamp } => event_msg(
                Time::from_nanos(offset.nanos + stamp.nanos),
                &p.map_frame,
                episode,
                EpisodeEvent::GOAL_REACHED,
                stamp.as_secs_f64(),
                String::new(),
            ),
            Event::TimeLimit { stamp } => event_msg(
                Time::from_nanos(offset.nanos + stamp.nanos),
                &p.map_frame,
                episode,
                EpisodeEvent::TIMEOUT,
                sim.params().episode.time_limit_s,
                String::new(),
            ),
            _ => continue,
        };
        out.events.publish(msg).await?;
    }
    out.clock
        .publish(Clock {
            clock: convert::time_to_msg(now),
        })
        .await?;
    Ok(())
}

fn rotate(v: DVec2, angle_rad: f64) -> DVec2 {
    let (s, c) = angle_rad.sin_cos();
    DVec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

fn main() -> anyhow::Result<()> {
    let (mut ctx, p) = swan_ros::init::<HeadlessSimParams>("headless_sim")?;
    if let Some(extra) = ctx.program_args().first() {
        bail!("unexpected argument `{extra}` (settings are params: -p name:=value)");
    }
    // The simulator is the clock: it must not wait for a /clock of its own.
    ctx.use_sim_time = false;
    let world = load_world(&p.sim.scene_file)?;
    let sim = Sim::new(p.sim.clone(), world).context("cannot start the simulator")?;
    let tick_s = 1.0 / p.sim.physics_hz;

    ctx.run(|node| async move {
        let out = Outputs {
            clock: node.publisher::<Clock>("/clock", Qos::sensor_data())?,
            scans: [
                node.publisher::<LaserScan>("scan_front", Qos::sensor_data())?,
                node.publisher::<LaserScan>("scan_rear", Qos::sensor_data())?,
            ],
            odom: node.publisher::<Odometry>("odom", Qos::reliable())?,
            tf: node.publisher::<TFMessage>("/tf", Qos::reliable())?,
            people: node.publisher::<People>("sim/people", Qos::reliable())?,
            goal: node.publisher::<PoseStamped>("goal_pose", Qos::latched())?,
            // Transient local with history, so a late joiner (a supervisor, a recorder) gets the run so far.
            events: node.publisher::<EpisodeEvent>("sim/events", Qos::latched().with_depth(100))?,
        };
        let tf_static = node.publisher::<TFMessage>("/tf_static", Qos::latched())?;
        let cmd_vel = node.subscription::<TwistMsg>("cmd_vel", Qos::reliable())?;
        let shutdown = node.shutdown().clone();

        tf_static
            .publish(TFMessage {
                transforms: sim
                    .lidar_mounts()
                    .iter()
                    .map(|(frame, mount)| convert::transform_to_msg(Time::ZERO, &p.base_frame, frame, mount))
                    .collect(),
            })
            .await?;

        if p.wait_for_cmd_vel {
            log::info!("waiting for a /cmd_vel publisher");
            tokio::select! {
                _ = shutdown.wait() => return Ok(()),
                r = cmd_vel.wait_for_publishers(1, Duration::from_secs_f64(p.wait_for_cmd_vel_timeout_s)) => {
                    if let Err(e) = r { log::warn!("{e}; starting anyway"); }
                }
            }
        }

        let mut offset = Time::ZERO;
        let mut episode: u32 = 0;
        let mut last_cmd: Option<(Twist, Time)> = None;
        let mut rejected_cmds: u64 = 0;
        'episodes: while p.episodes == 0 || i64::from(episode) < p.episodes {
            let seed = (p.seed as u64).wrapping_add(u64::from(episode));
            let mut state = sim.reset(seed);
            let ep = state.episode.clone();
            let goal = Pose2::new(ep.goal.x, ep.goal.y, 0.0);
            out.goal
                .publish(convert::pose_stamped_to_msg(offset, &p.map_frame, &goal))
                .await?;
            out.events
                .publish(event_msg(
                    offset,
                    &p.map_frame,
                    episode,
                    EpisodeEvent::START,
                    (ep.goal - ep.start.position()).length(),
                    format!(
                        "seed {seed} start ({:.2}, {:.2}, {:.2}) goal ({:.2}, {:.2})",
                        ep.start.x_m, ep.start.y_m, ep.start.yaw_rad, ep.goal.x, ep.goal.y
                    ),
                ))
                .await?;
            log::info!("episode {episode} (seed {seed}): {:.1} m to the goal", (ep.goal - ep.start.position()).length());

            let wall_start = Instant::now();
            let mut end_at: Option<Time> = None;
            loop {
                // Pace simulated time against the wall clock.
                let due = wall_start + Duration::from_secs_f64(state.time.as_secs_f64() / p.real_time_factor);
                tokio::select! {
                    _ = shutdown.wait() => break 'episodes,
                    _ = tokio::time::sleep_until(due.into()) => {}
                }
                let now = Time::from_nanos(offset.nanos + state.time.nanos);
                while let Some(r) = cmd_vel.try_recv()? {
                    let t = Twist {
                        speed_mps: r.msg.linear.x,
                        yaw_rate_radps: r.msg.angular.z,
                    };
                    if t.speed_mps.is_finite() && t.yaw_rate_radps.is_finite() {
                        last_cmd = Some((t, now));
                    } else {
                        rejected_cmds += 1;
                        log::warn!("rejected a /cmd_vel holding NaN or infinity ({rejected_cmds} so far); braking");
                        last_cmd = None;
                    }
                }
                let command = match last_cmd {
                    Some((t, at)) if now.secs_since(at) <= p.cmd_vel_timeout_s => t,
                    _ => Twist::default(),
                };
                let step = sim.step(&mut state, command, tick_s)?;
                publish_step(&out, &p, &sim, &state, episode, offset, &step).await?;
                if state.episode.status != EpisodeStatus::Running {
                    let end = *end_at.get_or_insert(state.time);
                    if state.time.secs_since(end) >= p.pause_between_episodes_s {
                        break;
                    }
                }
            }
            let m = &state.episode.metrics;
            let summary = metrics_line(&state, episode, seed);
            out.events
                .publish(event_msg(
                    Time::from_nanos(offset.nanos + state.time.nanos),
                    &p.map_frame,
                    episode,
                    EpisodeEvent::END,
                    m.time_s,
                    summary.clone(),
                ))
                .await?;
            log::info!("episode {episode} ended: {summary}");
            offset = Time::from_nanos(offset.nanos + state.time.nanos);
            episode += 1;
        }
        // Let reliable subscribers take the last events before the writers go away.
        tokio::time::sleep(Duration::from_millis(200)).await;
        Ok(())
    })
}

/// The episode's metrics as one line of `key=value` pairs, for the END event and the log.
fn metrics_line(state: &SimState, episode: u32, seed: u64) -> String {
    let m = &state.episode.metrics;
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

//! `headless_sim`: the simulated robot for every test, training run and evaluation.
//!
//! A thin adapter around [`swan_sim::node::SimNode`] (episodes, the `/cmd_vel` timeout, events
//! and metrics live there). It speaks to the stack exactly as the real robot's drivers do:
//! `/scan_front`, `/scan_rear` (sensor_msgs/LaserScan), `/odom` (nav_msgs/Odometry), `/tf`
//! (`map -> odom -> base_link`), `/tf_static` (`base_link -> laser_*`), the episode's goal on
//! `/goal_pose` (latched), ground truth people on `/sim/people` (people_msgs/People, `odom`
//! frame), episode events with their metrics on `/sim/events`, and it is the time base:
//! `/clock`, paced at `real_time_factor` against the wall clock.
//!
//! `headless_sim --ros-args -p sim.scene_file:=test3_indoor -p real_time_factor:=5.0 -p episodes:=3`

use anyhow::Context as _;
use std::time::{Duration, Instant};
use swan_common::{DVec2, Pose2, Time};
use swan_msgs::convert;
use swan_msgs::geometry_msgs::{PoseStamped, Twist as TwistMsg};
use swan_msgs::nav_msgs::Odometry;
use swan_msgs::people_msgs::People;
use swan_msgs::rosgraph_msgs::Clock;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::EpisodeEvent;
use swan_msgs::tf2_msgs::TFMessage;
use swan_ros::Qos;
use swan_sim::node::{HeadlessSimParams, SimNode, SimStep};
use swan_sim::robot::Twist;

const ABOUT: &str = "the simulated robot (social-force crowd, two lidars, car-like base) and \
the time base: /cmd_vel in; /clock, /scan_front, /scan_rear, /odom, /tf, /tf_static, \
/sim/people, /goal_pose and /sim/events out (nodes/sim/README.md)";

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

impl Outputs {
    async fn goal(&self, stamp: Time, frame: &str, goal: DVec2) -> anyhow::Result<()> {
        let pose = Pose2::new(goal.x, goal.y, 0.0);
        Ok(self
            .goal
            .publish(convert::pose_stamped_to_msg(stamp, frame, &pose))
            .await?)
    }

    /// What one physics step produced.
    async fn step(&self, p: &HeadlessSimParams, step: &SimStep) -> anyhow::Result<()> {
        for o in &step.odom {
            self.odom
                .publish(convert::odometry_to_msg(
                    o.stamp,
                    &p.odom_frame,
                    &p.base_frame,
                    &o.pose,
                    o.speed_mps,
                    o.yaw_rate_radps,
                ))
                .await?;
            self.tf
                .publish(TFMessage {
                    transforms: vec![
                        convert::transform_to_msg(
                            o.stamp,
                            &p.map_frame,
                            &p.odom_frame,
                            &o.map_to_odom,
                        ),
                        convert::transform_to_msg(o.stamp, &p.odom_frame, &p.base_frame, &o.pose),
                    ],
                })
                .await?;
        }
        for (index, scan) in &step.scans {
            if let Some(publisher) = self.scans.get(*index) {
                publisher.publish(convert::scan_to_msg(scan)).await?;
            }
        }
        if let Some(people) = &step.people {
            self.people
                .publish(convert::people_to_msg(
                    people.stamp,
                    &people.frame_id,
                    &people.people,
                ))
                .await?;
        }
        if let Some(goal) = step.started {
            self.goal(step.now, &p.map_frame, goal).await?;
        }
        for e in &step.events {
            self.events
                .publish(swan::edge::event_to_msg(e, &p.map_frame))
                .await?;
        }
        self.clock
            .publish(Clock {
                clock: convert::time_to_msg(step.now),
            })
            .await?;
        Ok(())
    }
}

fn main() -> std::process::ExitCode {
    swan_ros::main("headless_sim", run)
}

fn run() -> anyhow::Result<()> {
    let (mut ctx, p) = swan_ros::init::<HeadlessSimParams>("headless_sim", ABOUT)?;
    ctx.no_program_args()?;
    // The simulator is the clock: it must not wait for a /clock of its own.
    ctx.use_sim_time = false;
    let (world, source) = swan_sim::scenes::find(&p.sim.scene_file)?;
    if let swan_sim::scenes::SceneSource::Builtin(name) = source
        && name != p.sim.scene_file
    {
        log::info!(
            "scene file {} not found here: using the built-in scene `{name}`",
            p.sim.scene_file
        );
    }
    let mut node = SimNode::new(p.clone(), world).context("cannot start the simulator")?;

    ctx.run(|ros| async move {
        let out = Outputs {
            clock: ros.publisher::<Clock>("/clock", Qos::sensor_data())?,
            scans: [
                ros.publisher::<LaserScan>("scan_front", Qos::sensor_data())?,
                ros.publisher::<LaserScan>("scan_rear", Qos::sensor_data())?,
            ],
            odom: ros.publisher::<Odometry>("odom", Qos::reliable())?,
            tf: ros.publisher::<TFMessage>("/tf", Qos::reliable())?,
            people: ros.publisher::<People>("sim/people", Qos::reliable())?,
            goal: ros.publisher::<PoseStamped>("goal_pose", Qos::latched())?,
            // Transient local with history, so a late joiner (a supervisor, a recorder) gets the run so far.
            events: ros.publisher::<EpisodeEvent>("sim/events", Qos::latched().with_depth(100))?,
        };
        let tf_static = ros.publisher::<TFMessage>("/tf_static", Qos::latched())?;
        let cmd_vel = ros.subscription::<TwistMsg>("cmd_vel", Qos::reliable())?;
        let shutdown = ros.shutdown().clone();
        tf_static
            .publish(TFMessage {
                transforms: node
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

        let (start, goal) = node.begin();
        out.goal(start.stamp, &p.map_frame, goal).await?;
        out.events.publish(swan::edge::event_to_msg(&start, &p.map_frame)).await?;
        log::info!("episode 0 (seed {}): {:.1} m to the goal", start.seed, start.value);
        // Sim time is paced against the wall clock from each episode's start.
        let mut wall_start = Instant::now();
        let mut episode_start = node.now();
        while !node.finished() {
            let due = wall_start
                + Duration::from_secs_f64(node.now().secs_since(episode_start) / p.real_time_factor);
            tokio::select! {
                _ = shutdown.wait() => break,
                _ = tokio::time::sleep_until(due.into()) => {}
            }
            cmd_vel.drain_into(
                &mut node,
                |n, m| {
                    let twist = Twist {
                        speed_mps: m.linear.x,
                        yaw_rate_radps: m.angular.z,
                    };
                    n.on_cmd_vel(n.now(), twist);
                },
                |n, e| n.on_unreadable_cmd_vel(n.now(), &e),
            );
            let step = node.step()?;
            out.step(&p, &step).await?;
            if step.started.is_some() {
                wall_start = Instant::now();
                episode_start = node.now();
            }
        }
        // Let reliable subscribers take the last events before the writers go away.
        tokio::time::sleep(Duration::from_millis(200)).await;
        Ok(())
    })
}

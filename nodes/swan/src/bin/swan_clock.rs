//! Publishes simulated time on `/clock` at a chosen speed, for running `use_sim_time` nodes
//! without a simulator or bag (and for the runtime's tests): the stand-in for
//! `ros2 bag play --clock`.
//!
//! `swan_clock --ros-args -p speed:=10.0 -p start_s:=1000 -p loop_after_s:=30`

use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};
use swan_common::Time;
use swan_common::params::{NodeParams, Violation, check_range};
use swan_msgs::convert;
use swan_msgs::rosgraph_msgs::Clock;
use swan_ros::Qos;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct ClockParams {
    /// Topic to publish on.
    topic: String,
    /// Simulated time of the first message, s.
    start_s: f64,
    /// Simulated seconds per wall-clock second (10 runs ten times faster than real time).
    speed: f64,
    /// Messages per wall-clock second, Hz.
    publish_rate_hz: f64,
    /// Jump back to `start_s` after this many simulated seconds, like a looping bag; 0 never, s.
    loop_after_s: f64,
}

impl Default for ClockParams {
    fn default() -> Self {
        Self {
            topic: "/clock".into(),
            start_s: 0.0,
            speed: 1.0,
            publish_rate_hz: 100.0,
            loop_after_s: 0.0,
        }
    }
}

impl NodeParams for ClockParams {
    fn validate(&self) -> Result<(), Violation> {
        check_range("start_s", self.start_s, 0.0, f64::from(i32::MAX) - 1e6)?;
        check_range("speed", self.speed, 1e-3, 1e4)?;
        check_range("publish_rate_hz", self.publish_rate_hz, 0.1, 10_000.0)?;
        check_range("loop_after_s", self.loop_after_s, 0.0, 1e9)
    }
}

/// Simulated time `wall_elapsed` after the start (or after the last loop).
fn sim_time(p: &ClockParams, wall_elapsed: Duration) -> (Time, bool) {
    let mut sim = wall_elapsed.as_secs_f64() * p.speed;
    let looped = p.loop_after_s > 0.0 && sim >= p.loop_after_s;
    if looped {
        sim = sim.rem_euclid(p.loop_after_s);
    }
    (Time::from_secs_f64(p.start_s + sim), looped)
}

const ABOUT: &str = "publishes /clock: simulated time at a chosen rate and speed (for tests \
and bags without one)";

fn main() -> std::process::ExitCode {
    swan_ros::main("swan_clock", run)
}

fn run() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<ClockParams>("swan_clock", ABOUT)?;
    ctx.no_program_args()?;
    ctx.run(|node| async move {
        // Best effort, newest only: what rclcpp's ClockQoS subscribers expect, matched by all.
        let publisher = node.publisher::<Clock>(&p.topic, Qos::sensor_data().with_depth(1))?;
        let shutdown = node.shutdown().clone();
        let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / p.publish_rate_hz));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        log::info!(
            "publishing {} from {} s at {}x real time",
            publisher.topic(),
            p.start_s,
            p.speed
        );
        let mut base = Instant::now();
        loop {
            tokio::select! {
                _ = shutdown.wait() => break,
                _ = tick.tick() => {}
            }
            let (t, looped) = sim_time(&p, base.elapsed());
            if looped {
                base = Instant::now();
                log::info!("looping back to {} s", p.start_s);
            }
            let msg = Clock {
                clock: convert::time_to_msg(t),
            };
            if let Err(e) = publisher.publish(msg).await {
                log::warn!("{e}");
            }
        }
        drop(publisher);
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_time_runs_at_speed_and_loops() {
        let p = ClockParams {
            start_s: 100.0,
            speed: 10.0,
            loop_after_s: 30.0,
            ..ClockParams::default()
        };
        assert_eq!(
            sim_time(&p, Duration::from_secs(2)),
            (Time::from_secs_f64(120.0), false)
        );
        let (t, looped) = sim_time(&p, Duration::from_millis(3500));
        assert!(looped);
        assert_eq!(t, Time::from_secs_f64(105.0));
    }
}

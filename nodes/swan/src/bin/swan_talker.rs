//! Publishes a synthetic 1080-beam `sensor_msgs/LaserScan` (a room with a person walking
//! across it) on `/scan` at 10 Hz of ROS time: something to see on the wire before the
//! simulator exists, and the peer of the DDS tests and benchmarks.
//!
//! `swan_talker --ros-args --params-file talker.yaml -p rate_hz:=20 -r scan:=/scan_front`
//!
//! With `message: weights` it publishes fixed `swan_msgs/PlannerWeights` instead (values and
//! `source` from `weights.*`), stamped with the tick's ROS time: a stand-in for the weight
//! policy in the two-computer test (the planner cannot tell it from the policy on the wire).
//!
//! `swan_talker --ros-args -p message:=weights -p topic:=/st_planner/weights -p rate_hz:=1.0
//!  -p qos:=reliable -p weights.w_time:=2.5 -p use_sim_time:=true`

use anyhow::Context as _;
use serde::{Deserialize, Serialize};
use swan::synthetic::RoomLidar;
use swan_common::params::{NodeParams, Violation, check_positive, check_range, check_range_int};
use swan_common::{PlannerWeights, WeightSource, WeightsCommand};
use swan_msgs::convert;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::PlannerWeights as WeightsMsg;
use swan_ros::rematch::{Rematch, renew};
use swan_ros::{Publisher, Qos};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct TalkerParams {
    /// What to publish: `scan` (sensor_msgs/LaserScan) or `weights` (swan_msgs/PlannerWeights).
    message: String,
    /// Topic to publish on (relative names resolve in the node's namespace; `-r` remaps apply).
    topic: String,
    /// `header.frame_id` of the scans.
    frame_id: String,
    /// Scans per second of ROS time (follows `/clock` with `use_sim_time`), Hz.
    rate_hz: f64,
    /// Beams per scan.
    beams: i64,
    /// Field of view, centred on the lidar's x axis, rad.
    fov_rad: f64,
    /// Shortest range the lidar reports, m.
    range_min_m: f64,
    /// Longest range; farther beams read +inf, m.
    range_max_m: f64,
    /// Room extent along the lidar's x axis (the lidar is at the centre), m.
    room_length_m: f64,
    /// Room extent along the lidar's y axis, m.
    room_width_m: f64,
    /// Walking speed of the person crossing the room, m/s.
    person_speed_mps: f64,
    /// QoS preset: `sensor_data`, `reliable` or `latched`.
    qos: String,
    /// Messages to publish before going quiet (the node stays up, e.g. for latched late
    /// joiners); 0 publishes until shut down.
    max_count: i64,
    /// Make the writer anew when its subscribers are discovered again after DDS had
    /// forgotten them, as the `weight_policy` node does (`swan_ros::rematch`).
    renew_after_rediscovery: bool,
    /// The weights published with `message: weights`.
    weights: WeightsParams,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct WeightsParams {
    w_time: f64,
    w_feasibility: f64,
    w_yaw_rate: f64,
    w_static: f64,
    w_dynamic: f64,
    /// `source` of the messages: `policy`, `fallback` or `fixed`.
    source: String,
}

impl Default for WeightsParams {
    fn default() -> Self {
        let w = PlannerWeights::default();
        Self {
            w_time: w.w_time,
            w_feasibility: w.w_feasibility,
            w_yaw_rate: w.w_yaw_rate,
            w_static: w.w_static,
            w_dynamic: w.w_dynamic,
            source: "policy".into(),
        }
    }
}

impl WeightsParams {
    fn weights(&self) -> PlannerWeights {
        PlannerWeights {
            w_time: self.w_time,
            w_feasibility: self.w_feasibility,
            w_yaw_rate: self.w_yaw_rate,
            w_static: self.w_static,
            w_dynamic: self.w_dynamic,
        }
    }

    fn source(&self) -> Option<WeightSource> {
        match self.source.as_str() {
            "policy" => Some(WeightSource::Policy),
            "fallback" => Some(WeightSource::Fallback),
            "fixed" => Some(WeightSource::Fixed),
            _ => None,
        }
    }
}

/// What the talker publishes.
/// The weights message of a source (a fallback carries none: the planner uses its own).
fn command(w: PlannerWeights, source: WeightSource) -> WeightsCommand {
    match source {
        WeightSource::Policy => WeightsCommand::Policy(w),
        WeightSource::Fixed => WeightsCommand::Fixed(w),
        WeightSource::Fallback => WeightsCommand::Fallback {
            reason: "swan_talker".into(),
        },
    }
}

enum Output {
    Scan(RoomLidar),
    Weights(PlannerWeights, WeightSource),
}

/// An output with its publisher.
enum Sender {
    Scan(RoomLidar, Publisher<LaserScan>),
    Weights(PlannerWeights, WeightSource, Publisher<WeightsMsg>),
}

impl Default for TalkerParams {
    fn default() -> Self {
        Self {
            topic: "scan".into(),
            frame_id: "laser_front".into(),
            rate_hz: 10.0,
            beams: 1080,
            fov_rad: 270f64.to_radians(),
            range_min_m: 0.05,
            range_max_m: 30.0,
            room_length_m: 10.0,
            room_width_m: 6.0,
            person_speed_mps: 0.8,
            qos: "sensor_data".into(),
            max_count: 0,
            renew_after_rediscovery: true,
            message: "scan".into(),
            weights: WeightsParams::default(),
        }
    }
}

impl NodeParams for TalkerParams {
    fn validate(&self) -> Result<(), Violation> {
        if self.topic.is_empty() {
            return Err(Violation::new("topic", "\"\"", "a topic name"));
        }
        check_range("rate_hz", self.rate_hz, 0.01, 1000.0)?;
        check_range_int("beams", self.beams, 1, 100_000)?;
        check_range("fov_rad", self.fov_rad, 0.0, std::f64::consts::TAU)?;
        check_range("range_min_m", self.range_min_m, 0.0, 1000.0)?;
        check_range("range_max_m", self.range_max_m, self.range_min_m, 1000.0)?;
        check_positive("room_length_m", self.room_length_m)?;
        check_positive("room_width_m", self.room_width_m)?;
        check_range("person_speed_mps", self.person_speed_mps, 0.0, 10.0)?;
        if Qos::from_name(&self.qos).is_none() {
            return Err(Violation::new("qos", &self.qos, Qos::NAMES));
        }
        if !matches!(self.message.as_str(), "scan" | "weights") {
            return Err(Violation::new("message", &self.message, "scan or weights"));
        }
        let w = &self.weights;
        // The planner's own check on the wire: not sending what it refuses.
        if let Err(e) = w.weights().validate() {
            return Err(Violation::new(
                format!("weights.{}", e.name),
                e.value,
                "a finite value >= 0",
            ));
        }
        if w.source().is_none() {
            return Err(Violation::new(
                "weights.source",
                &w.source,
                "policy, fallback or fixed",
            ));
        }
        check_range_int("max_count", self.max_count, 0, i64::MAX)
    }
}

const ABOUT: &str = "a test publisher: a synthetic lidar in a room with a walking person, or \
planner weights (-p message:=weights), at rate_hz";

fn main() -> std::process::ExitCode {
    swan_ros::main("swan_talker", run)
}

fn run() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<TalkerParams>("swan_talker", ABOUT)?;
    ctx.no_program_args()?;
    let qos = Qos::from_name(&p.qos).context("qos was validated")?;
    let output = if p.message == "weights" {
        let source = p.weights.source().context("source was validated")?;
        Output::Weights(p.weights.weights(), source)
    } else {
        Output::Scan(RoomLidar {
            frame_id: p.frame_id.clone(),
            beams: usize::try_from(p.beams).context("beams was validated")?,
            fov_rad: p.fov_rad,
            range_min_m: p.range_min_m,
            range_max_m: p.range_max_m,
            room_length_m: p.room_length_m,
            room_width_m: p.room_width_m,
            person_radius_m: 0.25,
            person_speed_mps: p.person_speed_mps,
            scan_time_s: 1.0 / p.rate_hz,
        })
    };
    ctx.run(|node| async move {
        let mut sender = match output {
            Output::Scan(lidar) => Sender::Scan(lidar, node.publisher(&p.topic, qos)?),
            Output::Weights(w, source) => {
                Sender::Weights(w, source, node.publisher(&p.topic, qos)?)
            }
        };
        let mut rate = node.clock().rate(p.rate_hz)?;
        let shutdown = node.shutdown().clone();
        let what = match &sender {
            Sender::Scan(lidar, _) => format!("{} beams", lidar.beams),
            Sender::Weights(w, source, _) => format!("weights {w:?} ({source:?})"),
        };
        log::info!(
            "publishing {what} on {} at {} Hz ({} time, {})",
            node.resolve_topic(&p.topic),
            p.rate_hz,
            if node.clock().is_simulated() {
                "simulated"
            } else {
                "system"
            },
            p.qos,
        );
        let mut count: i64 = 0;
        let mut rematch = Rematch::new(p.renew_after_rediscovery);
        let mut rematch_check = tokio::time::interval(std::time::Duration::from_secs(1));
        loop {
            let tick = tokio::select! {
                _ = shutdown.wait() => break,
                tick = rate.tick() => tick,
                // Wall time: with simulated time the clock stops with the link to the simulator.
                _ = rematch_check.tick() => {
                    match &mut sender {
                        // Two arms for the two publishers' types.
                        Sender::Scan(_, publisher) => {
                            renew(&mut rematch, "the writer", publisher, || {
                                node.publisher(&p.topic, qos)
                            });
                        }
                        Sender::Weights(_, _, publisher) => {
                            renew(&mut rematch, "the writer", publisher, || {
                                node.publisher(&p.topic, qos)
                            });
                        }
                    }
                    continue;
                }
            };
            if tick.jumped_back {
                log::info!("time jumped back to {:.3} s", tick.now.as_secs_f64());
            }
            let sent = match &sender {
                Sender::Scan(lidar, publisher) => {
                    publisher
                        .publish(convert::scan_to_msg(&lidar.scan(tick.now)))
                        .await
                }
                Sender::Weights(w, source, publisher) => {
                    // Stamped like the policy's: the (ROS) time the weights answer.
                    let msg = convert::weights_to_msg(tick.now, "", &command(*w, *source), "");
                    publisher.publish(msg).await
                }
            };
            if let Err(e) = sent {
                log::warn!("{e}");
                continue;
            }
            count += 1;
            log::debug!("published {} {count} stamp {}", p.message, tick.now.nanos);
            if p.max_count > 0 && count >= p.max_count {
                log::info!(
                    "published {count} messages, last stamp {}; staying up until shut down",
                    tick.now.nanos
                );
                shutdown.wait().await;
                break;
            }
        }
        drop(sender);
        Ok(())
    })
}

//! `weight_policy`: the learned weight policy over DDS.
//!
//! A thin adapter around [`swan_weight_policy::WeightPolicyNode`] (pairing, freshness and the
//! reasons it cannot speak live there): it converts `/weight_policy/static_map`,
//! `/weight_policy/people_map` (nav_msgs/OccupancyGrid, one local-maps cycle = equal stamps) and
//! `/odom` at the edge, and every `period_s` of ROS time (1 Hz, sim time aware) publishes
//! `/st_planner/weights`: the model's weights (source `policy`), or, when it cannot speak, a
//! `fallback` with the reason, on which the planner plans on its own default weights. A missing
//! or wrong model or runtime library at start is an error naming the file and exits non-zero,
//! unless `fallback_without_model` is true.
//!
//! `weight_policy --ros-args --params-file params/weight_policy.yaml -p use_sim_time:=true`

use anyhow::bail;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use swan_msgs::convert;
use swan_msgs::nav_msgs::{OccupancyGrid, Odometry};
use swan_msgs::swan_msgs::PlannerWeights as WeightsMsg;
use swan_ros::Qos;
use swan_ros::rematch::{Rematch, renew};
use swan_weight_policy::{Policy, PolicyOptions, WeightPolicyNode, WeightPolicyParams};

const ABOUT: &str = "the learned weight policy (ONNX Runtime) at 1 Hz: \
/weight_policy/static_map, /weight_policy/people_map and /odom in; /st_planner/weights out \
(docs/nodes/weight_policy.md)";

/// A relative path from the working directory, as every Swan node takes file paths.
fn resolve(path: &str) -> PathBuf {
    let p = Path::new(path);
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// A map message into the node (static or people), or counted as malformed.
fn on_map(node: &mut WeightPolicyNode, now: swan_common::Time, people: bool, m: &OccupancyGrid) {
    match convert::grid_from_msg(m) {
        Ok((stamp, g)) if people => node.on_people_map(stamp, g),
        Ok((stamp, g)) => node.on_static_map(stamp, g),
        Err(e) => node.reject(now, "maps_malformed", e),
    }
}

fn on_odom(node: &mut WeightPolicyNode, now: swan_common::Time, m: &Odometry) {
    match convert::odometry_from_msg(m) {
        Ok(o) => node.on_odom(&o),
        Err(e) => node.reject(now, "odom_malformed", e),
    }
}

fn load_policy(p: &WeightPolicyParams) -> anyhow::Result<Option<Policy>> {
    let model = resolve(&p.model_path);
    let lib = (!p.runtime_library.is_empty()).then(|| resolve(&p.runtime_library));
    let options = PolicyOptions {
        intra_threads: usize::try_from(p.intra_threads).unwrap_or(1),
        ..PolicyOptions::default()
    };
    match Policy::load_with(&model, lib.as_deref(), &options) {
        Ok(policy) => {
            log::info!(
                "policy {} ({} weights) on ONNX Runtime {}, {} intra-op thread(s), every {} s",
                model.display(),
                policy.controller(),
                policy.runtime_library().display(),
                p.intra_threads,
                p.period_s
            );
            Ok(Some(policy))
        }
        Err(e) if p.fallback_without_model => {
            log::warn!(
                "{e}; fallback_without_model is set: saying the policy cannot speak (the planner plans on its default weights)"
            );
            Ok(None)
        }
        Err(e) => bail!(
            "{e} (param model_path = {}; see docs/nodes/weight_policy.md)",
            p.model_path
        ),
    }
}

fn main() -> std::process::ExitCode {
    swan_ros::main("weight_policy", run)
}

fn run() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<WeightPolicyParams>("weight_policy", ABOUT)?;
    ctx.no_program_args()?;
    // A clean one-line error and status 1: the message names the file.
    let mut policy = load_policy(&p)?;
    ctx.run(|ros| async move {
        let map_qos = Qos::reliable().with_depth(4);
        let mut static_maps =
            ros.subscription::<OccupancyGrid>("weight_policy/static_map", map_qos)?;
        let mut people_maps =
            ros.subscription::<OccupancyGrid>("weight_policy/people_map", map_qos)?;
        // Best effort reads both best-effort and reliable odometry writers.
        let odom_qos = Qos::sensor_data().with_depth(10);
        let mut odom = ros.subscription::<Odometry>("odom", odom_qos)?;
        let weights_topic = "st_planner/weights";
        let mut weights_pub = ros.publisher::<WeightsMsg>(weights_topic, Qos::reliable())?;
        // Every endpoint here may cross the link to the NUC (swan_ros::rematch).
        let mut rematch = [(); 4].map(|_| Rematch::new(p.renew_after_rediscovery));
        let mut rematch_check = tokio::time::interval(Duration::from_secs(1));
        let clock = ros.clock().clone();
        let mut rate = clock.rate(1.0 / p.period_s)?;
        let shutdown = ros.shutdown().clone();
        let mut node = WeightPolicyNode::new(p);
        let (mut inference_s, mut inferences) = (0.0, 0u64);
        loop {
            tokio::select! {
                _ = shutdown.wait() => break,
                r = static_maps.recv() => match r {
                    Ok(r) => on_map(&mut node, clock.now(), false, &r.msg),
                    Err(e) => node.reject(clock.now(), "undecodable", e),
                },
                r = people_maps.recv() => match r {
                    Ok(r) => on_map(&mut node, clock.now(), true, &r.msg),
                    Err(e) => node.reject(clock.now(), "undecodable", e),
                },
                // Wall time: with simulated time the clock stops with the link to the simulator.
                _ = rematch_check.tick() => {
                    let [w, sm, pm, o] = &mut rematch;
                    renew(w, "the weights writer", &mut weights_pub, || {
                        ros.publisher::<WeightsMsg>(weights_topic, Qos::reliable())
                    });
                    renew(sm, "the static map subscription", &mut static_maps, || {
                        ros.subscription::<OccupancyGrid>("weight_policy/static_map", map_qos)
                    });
                    renew(pm, "the people map subscription", &mut people_maps, || {
                        ros.subscription::<OccupancyGrid>("weight_policy/people_map", map_qos)
                    });
                    renew(o, "the /odom subscription", &mut odom, || {
                        ros.subscription::<Odometry>("odom", odom_qos)
                    });
                }
                tick = rate.tick() => {
                    let now = tick.now;
                    if tick.jumped_back {
                        node.on_time_jump();
                    }
                    // Odometry comes at 50 Hz: only the newest matters, taken here.
                    odom.drain_into(&mut node, |n,m| on_odom(n, now, &m), |n, e| n.reject(now, "undecodable", e));
                    static_maps.drain_into(&mut node, |n,m| on_map(n, now, false, &m), |n, e| n.reject(now, "undecodable", e));
                    people_maps.drain_into(&mut node, |n,m| on_map(n, now, true, &m), |n, e| n.reject(now, "undecodable", e));
                    let t0 = Instant::now();
                    let decision = node.cycle(now, policy.as_mut());
                    inference_s += t0.elapsed().as_secs_f64();
                    inferences += 1;
                    let command = decision.planner_command();
                    weights_pub
                        .publish(convert::weights_to_msg(now, "", &command, ""))
                        .await?;
                }
            }
        }
        log::info!(
            "weight policy done: {} mean_inference_ms={:.3}",
            node.summary(),
            if inferences > 0 {
                1e3 * inference_s / inferences as f64
            } else {
                0.0
            }
        );
        Ok(())
    })
}

//! `weight_policy`: the learned weight policy over DDS.
//!
//! A thin adapter around `swan_weight_policy`: it pairs `/weight_policy/static_map` and
//! `/weight_policy/people_map` (nav_msgs/OccupancyGrid, one local-maps cycle = equal stamps),
//! keeps the newest `/odom`, and every `period_s` of ROS time (1 Hz, sim time aware) runs the
//! ONNX model and publishes `/st_planner/weights` (swan_msgs/PlannerWeights, source `policy`).
//!
//! Never silent, never a crash: when the maps or the odometry are missing or older than
//! `max_observation_age_s`, malformed, or the model fails or gives a NaN, the node publishes
//! `fallback_weights` marked `fallback` with the reason in the message, and warns (at most
//! once per `log_interval_s` per kind). A missing or wrong model or runtime library at start is
//! an error naming the file and exits non-zero, unless `fallback_without_model` is true: then
//! the node publishes the fallback weights, warning, for as long as it runs.
//!
//! `weight_policy --ros-args --params-file params/weight_policy.yaml -p use_sim_time:=true`

use anyhow::bail;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use swan_common::params::{NodeParams, Violation, check_range, check_range_int};
use swan_common::{PlannerWeights, Time, WeightSource};
use swan_msgs::nav_msgs::{OccupancyGrid, Odometry};
use swan_msgs::swan_msgs::PlannerWeights as WeightsMsg;
use swan_ros::convert;
use swan_ros::rematch::{Rematch, renew};
use swan_ros::{Qos, RecvError, Subscription};
use swan_weight_policy::{
    MapPairer, OdomInput, Policy, PolicyError, PolicyInput, PolicyOptions, build_input,
};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct WeightPolicyParams {
    /// The ONNX model (the contract: docs/nodes/weight_policy.md). A relative path is taken
    /// from the working directory (the launch files pass an absolute one).
    model_path: String,
    /// The ONNX Runtime library (`libonnxruntime.so.1.31.x`). Empty: `ORT_DYLIB_PATH`, else
    /// the cached test environment's (`tools/onnxruntime-lib.sh` prints it).
    runtime_library: String,
    /// Time between two inferences (ROS time), s. The paper: 1 Hz.
    period_s: f64,
    /// Maps or odometry older than this at an inference (ROS time since their stamp) are
    /// stale: the fallback weights go out instead, s.
    max_observation_age_s: f64,
    /// ONNX Runtime intra-op threads (1: inference on the node's own thread).
    intra_threads: i64,
    /// Frame the maps and the odometry must be in.
    frame_id: String,
    /// The weights published (marked fallback) when the policy cannot speak.
    fallback_weights: PlannerWeights,
    /// Start without a usable model (missing file, wrong contract, no runtime library) and
    /// publish the fallback weights, instead of exiting with an error.
    fallback_without_model: bool,
    /// Least time between two warnings of one kind (wall time), s.
    log_interval_s: f64,
    /// When the planner's weights reader is discovered again after DDS had forgotten it (a
    /// link lost for longer than the 50 s lease), make the weights writer anew, which rustdds
    /// otherwise does not match to it again (docs/performance.md, "Two computers").
    renew_after_rediscovery: bool,
}

impl Default for WeightPolicyParams {
    fn default() -> Self {
        Self {
            model_path: "train/models/weight_policy.onnx".into(),
            runtime_library: String::new(),
            period_s: 1.0,
            max_observation_age_s: 1.0,
            intra_threads: 1,
            frame_id: "odom".into(),
            fallback_weights: PlannerWeights::default(),
            fallback_without_model: false,
            log_interval_s: 5.0,
            renew_after_rediscovery: true,
        }
    }
}

impl NodeParams for WeightPolicyParams {
    fn validate(&self) -> Result<(), Violation> {
        if self.model_path.is_empty() {
            return Err(Violation::new("model_path", "\"\"", "an ONNX model file"));
        }
        check_range("period_s", self.period_s, 0.01, 60.0)?;
        check_range(
            "max_observation_age_s",
            self.max_observation_age_s,
            0.01,
            60.0,
        )?;
        check_range_int("intra_threads", self.intra_threads, 1, 64)?;
        if self.frame_id.is_empty() {
            return Err(Violation::new("frame_id", "\"\"", "a frame name"));
        }
        for (name, w) in PlannerWeights::NAMES
            .iter()
            .zip(self.fallback_weights.to_array())
        {
            check_range(&format!("fallback_weights.{name}"), w, 0.0, 1000.0)?;
        }
        check_range("log_interval_s", self.log_interval_s, 0.0, 3600.0)
    }
}

/// A relative path from the working directory, as every Swan node takes file paths.
fn resolve(path: &str) -> PathBuf {
    let p = Path::new(path);
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

// ---------------------------------------------------------------------------------------------
// Rate-limited warnings.

#[derive(Debug)]
struct Throttle {
    period: Duration,
    last: BTreeMap<&'static str, (Instant, u64)>,
}

impl Throttle {
    fn new(period_s: f64) -> Self {
        Self {
            period: Duration::from_secs_f64(period_s),
            last: BTreeMap::new(),
        }
    }

    fn warn(&mut self, key: &'static str, msg: impl FnOnce() -> String) {
        let now = Instant::now();
        match self.last.get_mut(key) {
            Some((at, held)) if now.duration_since(*at) < self.period => *held += 1,
            Some((at, held)) => {
                log::warn!("{} ({} more like it since the last)", msg(), held);
                *at = now;
                *held = 0;
            }
            None => {
                log::warn!("{}", msg());
                self.last.insert(key, (now, 0));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The node's state between cycles, free of DDS.

/// What a cycle publishes.
#[derive(Debug, Clone, PartialEq)]
struct CycleOutput {
    weights: PlannerWeights,
    source: WeightSource,
    /// Empty for policy weights; why, for fallback ones.
    reason: String,
}

#[derive(Debug)]
struct NodeState {
    p: WeightPolicyParams,
    pairer: MapPairer,
    /// Newest odometry: stamp, frame, motion.
    odom: Option<(Time, String, OdomInput)>,
    input: PolicyInput,
    throttle: Throttle,
    counts: BTreeMap<&'static str, u64>,
    /// Whether the last cycle published policy weights (for the "back to policy" line).
    last_was_policy: Option<bool>,
    inference_s: f64,
    inferences: u64,
}

impl NodeState {
    fn new(p: WeightPolicyParams) -> Self {
        Self {
            throttle: Throttle::new(p.log_interval_s),
            p,
            pairer: MapPairer::new(),
            odom: None,
            input: PolicyInput::default(),
            counts: BTreeMap::new(),
            last_was_policy: None,
            inference_s: 0.0,
            inferences: 0,
        }
    }

    fn bump(&mut self, key: &'static str) {
        *self.counts.entry(key).or_default() += 1;
    }

    fn on_map(&mut self, people: bool, m: &OccupancyGrid) {
        match convert::grid_from_msg(m) {
            Ok((stamp, g)) if people => self.pairer.push_people(stamp, g),
            Ok((stamp, g)) => self.pairer.push_static(stamp, g),
            Err(e) => {
                self.bump("maps_malformed");
                self.throttle
                    .warn("maps_malformed", || format!("ignored a malformed map: {e}"));
            }
        }
    }

    fn on_odom(&mut self, m: &Odometry) {
        match convert::odometry_from_msg(m) {
            Ok(o) => {
                self.odom = Some((
                    o.stamp,
                    o.frame_id,
                    OdomInput {
                        speed_mps: o.velocity_mps.x,
                        yaw_rate_radps: o.yaw_rate_radps,
                        yaw_rad: o.pose.yaw_rad,
                    },
                ))
            }
            Err(e) => {
                self.bump("odom_malformed");
                self.throttle
                    .warn("odom_malformed", || format!("ignored malformed /odom: {e}"));
            }
        }
    }

    fn on_time_jump(&mut self) {
        log::warn!("ROS time jumped back: forgetting the maps and odometry held");
        self.pairer.clear();
        self.odom = None;
    }

    fn fallback(&mut self, key: &'static str, reason: String) -> CycleOutput {
        self.bump(key);
        let w = self.p.fallback_weights;
        self.throttle.warn(key, || {
            format!("publishing fallback weights {:?}: {reason}", w.to_array())
        });
        self.last_was_policy = Some(false);
        CycleOutput {
            weights: w,
            source: WeightSource::Fallback,
            reason,
        }
    }

    /// One period: the policy's weights, or the fallback ones with the reason.
    fn cycle(&mut self, now: Time, policy: Option<&mut Policy>) -> CycleOutput {
        let max_age = self.p.max_observation_age_s;
        let Some(policy) = policy else {
            return self.fallback(
                "no_model",
                "no model loaded (fallback_without_model)".into(),
            );
        };
        let Some((stamp, static_map, people_map)) = self.pairer.latest() else {
            return self.fallback("maps_missing", "no observation maps received yet".into());
        };
        let maps_age = now.secs_since(stamp);
        if maps_age.abs() > max_age {
            return self.fallback(
                "maps_stale",
                format!(
                    "observation maps are {maps_age:.2} s old (max_observation_age_s {max_age})"
                ),
            );
        }
        let Some((odom_stamp, odom_frame, odom)) = &self.odom else {
            return self.fallback("odom_missing", "no odometry received yet".into());
        };
        let odom_age = now.secs_since(*odom_stamp);
        if odom_age.abs() > max_age {
            return self.fallback(
                "odom_stale",
                format!("odometry is {odom_age:.2} s old (max_observation_age_s {max_age})"),
            );
        }
        if let Err(e) = build_input(
            static_map,
            people_map,
            &self.p.frame_id,
            odom_frame,
            odom,
            &mut self.input,
        ) {
            return self.fallback("observation_invalid", format!("observation refused: {e}"));
        }
        let t0 = Instant::now();
        let out = policy.infer_input(&self.input);
        self.inference_s += t0.elapsed().as_secs_f64();
        self.inferences += 1;
        let weights = out.and_then(|o| o.planner_weights());
        match weights {
            Ok(w) => {
                if self.last_was_policy == Some(false) {
                    log::info!("policy weights again: {:?}", w.to_array());
                }
                self.last_was_policy = Some(true);
                self.bump("policy");
                CycleOutput {
                    weights: w,
                    source: WeightSource::Policy,
                    reason: String::new(),
                }
            }
            Err(e @ PolicyError::NonFiniteOutput { .. }) => {
                self.fallback("action_not_finite", e.to_string())
            }
            Err(e) => self.fallback("inference_failed", e.to_string()),
        }
    }

    fn summary(&self) -> String {
        let counts: Vec<String> = self
            .counts
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        format!(
            "weight policy done: {} mean_inference_ms={:.3}",
            counts.join(" "),
            if self.inferences > 0 {
                self.inference_s / self.inferences as f64 * 1e3
            } else {
                0.0
            }
        )
    }
}

/// Takes every sample queued on `sub` (bounded, so a flood cannot stall the loop).
fn drain<M: swan_msgs::RosMessage>(
    sub: &Subscription<M>,
    state: &mut NodeState,
    topic: &'static str,
    mut f: impl FnMut(&mut NodeState, M),
) {
    for _ in 0..1000 {
        match sub.try_recv() {
            Ok(Some(r)) => f(state, r.msg),
            Ok(None) => break,
            Err(e) => undecodable(state, topic, &e),
        }
    }
}

fn undecodable(state: &mut NodeState, topic: &'static str, e: &RecvError) {
    state.bump("undecodable");
    state
        .throttle
        .warn(topic, || format!("undecodable sample on {topic}: {e}"));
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
                "{e}; fallback_without_model is set: publishing fallback weights {:?} only",
                p.fallback_weights.to_array()
            );
            Ok(None)
        }
        Err(e) => bail!(
            "{e} (param model_path = {}; see docs/nodes/weight_policy.md)",
            p.model_path
        ),
    }
}

fn main() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<WeightPolicyParams>("weight_policy")?;
    if let Some(extra) = ctx.program_args().first() {
        bail!("unexpected argument `{extra}` (settings are params: -p name:=value)");
    }
    // A clean one-line error and status 1, not a backtrace: the message names the file.
    let mut policy = match load_policy(&p) {
        Ok(policy) => policy,
        Err(e) => {
            log::error!("{e:#}");
            std::process::exit(1);
        }
    };
    ctx.run(|node| async move {
        let map_qos = Qos::reliable().with_depth(4);
        let mut static_maps =
            node.subscription::<OccupancyGrid>("weight_policy/static_map", map_qos)?;
        let mut people_maps =
            node.subscription::<OccupancyGrid>("weight_policy/people_map", map_qos)?;
        // Best effort reads both best-effort and reliable odometry writers.
        let odom_qos = Qos::sensor_data().with_depth(10);
        let mut odom = node.subscription::<Odometry>("odom", odom_qos)?;
        let weights_topic = "st_planner/weights";
        let mut weights_pub = node.publisher::<WeightsMsg>(weights_topic, Qos::reliable())?;
        // Every endpoint here may cross the link to the NUC (swan_ros::rematch).
        let mut rematch = [(); 4].map(|_| Rematch::new(p.renew_after_rediscovery));
        let mut rematch_check = tokio::time::interval(Duration::from_secs(1));
        let mut rate = node.clock().rate(1.0 / p.period_s)?;
        let shutdown = node.shutdown().clone();
        let mut st = NodeState::new(p);
        loop {
            tokio::select! {
                _ = shutdown.wait() => break,
                r = static_maps.recv() => match r {
                    Ok(r) => st.on_map(false, &r.msg),
                    Err(e) => undecodable(&mut st, "/weight_policy/static_map", &e),
                },
                r = people_maps.recv() => match r {
                    Ok(r) => st.on_map(true, &r.msg),
                    Err(e) => undecodable(&mut st, "/weight_policy/people_map", &e),
                },
                // Wall time: with simulated time the clock stops with the link to the simulator.
                _ = rematch_check.tick() => {
                    let [w, sm, pm, o] = &mut rematch;
                    renew(w, "the weights writer", &mut weights_pub, || {
                        node.publisher::<WeightsMsg>(weights_topic, Qos::reliable())
                    });
                    renew(sm, "the static map subscription", &mut static_maps, || {
                        node.subscription::<OccupancyGrid>("weight_policy/static_map", map_qos)
                    });
                    renew(pm, "the people map subscription", &mut people_maps, || {
                        node.subscription::<OccupancyGrid>("weight_policy/people_map", map_qos)
                    });
                    renew(o, "the /odom subscription", &mut odom, || {
                        node.subscription::<Odometry>("odom", odom_qos)
                    });
                }
                tick = rate.tick() => {
                    if tick.jumped_back {
                        st.on_time_jump();
                    }
                    // Odometry comes at 50 Hz: only the newest matters, taken here.
                    drain(&odom, &mut st, "/odom", |s, m| s.on_odom(&m));
                    drain(&static_maps, &mut st, "/weight_policy/static_map", |s, m| {
                        s.on_map(false, &m)
                    });
                    drain(&people_maps, &mut st, "/weight_policy/people_map", |s, m| {
                        s.on_map(true, &m)
                    });
                    let out = st.cycle(tick.now, policy.as_mut());
                    weights_pub
                        .publish(convert::weights_to_msg(
                            &out.weights,
                            out.source,
                            tick.now,
                            "",
                            &out.reason,
                        ))
                        .await?;
                }
            }
        }
        log::info!("{}", st.summary());
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::{DVec2, Pose2};
    use swan_local_maps::ObservationMaps;

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    fn fixture_policy() -> Policy {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../weight_policy/tests/fixtures/planner_valid.onnx");
        Policy::load(&path, None).unwrap_or_else(|e| panic!("fixture: {e}"))
    }

    fn grid_msg(stamp: Time, origin: DVec2) -> OccupancyGrid {
        let mut g = ObservationMaps::new("odom").static_map;
        g.origin_m = origin;
        g.data[1234] = 50;
        convert::grid_to_msg(stamp, &g)
    }

    fn odom_msg(stamp: Time) -> Odometry {
        convert::odometry_to_msg(
            stamp,
            "odom",
            "base_link",
            &Pose2::new(1.0, 2.0, 0.5),
            0.8,
            0.1,
        )
    }

    #[test]
    fn policy_weights_with_fresh_maps_and_fallback_otherwise() {
        let mut policy = fixture_policy();
        let mut st = NodeState::new(WeightPolicyParams::default());
        let o = st.cycle(t(1.0), Some(&mut policy));
        assert_eq!(o.source, WeightSource::Fallback);
        assert!(o.reason.contains("no observation maps"), "{}", o.reason);
        let origin = DVec2::new(-1.5, -0.5);
        st.on_map(false, &grid_msg(t(1.0), origin));
        st.on_map(true, &grid_msg(t(1.0), origin));
        let o = st.cycle(t(1.2), Some(&mut policy));
        assert!(o.reason.contains("no odometry"), "{}", o.reason);
        st.on_odom(&odom_msg(t(1.1)));
        let o = st.cycle(t(1.2), Some(&mut policy));
        assert_eq!(o.source, WeightSource::Policy, "{}", o.reason);
        assert!(o.weights.is_valid() && o.weights != PlannerWeights::default());
        // The same observation gives the same weights as the library directly.
        let mut direct = PolicyInput::default();
        let (_, s) = convert::grid_from_msg(&grid_msg(t(1.0), origin)).expect("valid");
        let odom = convert::odometry_from_msg(&odom_msg(t(1.1))).expect("valid");
        build_input(
            &s,
            &s,
            "odom",
            "odom",
            &OdomInput {
                speed_mps: odom.velocity_mps.x,
                yaw_rate_radps: odom.yaw_rate_radps,
                yaw_rad: odom.pose.yaw_rad,
            },
            &mut direct,
        )
        .expect("valid");
        let want = policy
            .infer_input(&direct)
            .and_then(|o| o.planner_weights())
            .expect("finite");
        assert_eq!(o.weights, want);
        // Stale maps: fallback, marked, with the reason.
        let o = st.cycle(t(2.5), Some(&mut policy));
        assert_eq!(o.source, WeightSource::Fallback);
        assert_eq!(o.weights, PlannerWeights::default());
        assert!(o.reason.contains("maps are 1.50 s old"), "{}", o.reason);
        // Maps of another frame are refused.
        let mut other = grid_msg(t(3.0), origin);
        other.header.frame_id = "map".into();
        st.on_map(false, &other);
        st.on_map(true, &other);
        st.on_odom(&odom_msg(t(3.0)));
        let o = st.cycle(t(3.0), Some(&mut policy));
        assert!(o.reason.contains("frame `map`"), "{}", o.reason);
        // NaN odometry is refused at the edge and counted; the old one goes stale.
        let mut nan = odom_msg(t(3.5));
        nan.twist.twist.linear.x = f64::NAN;
        st.on_odom(&nan);
        assert_eq!(st.counts.get("odom_malformed"), Some(&1));
        // No model: fallback.
        let o = st.cycle(t(3.0), None);
        assert_eq!(o.source, WeightSource::Fallback);
        assert!(st.summary().contains("policy=1"), "{}", st.summary());
    }

    #[test]
    fn nan_model_falls_back() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../weight_policy/tests/fixtures/nan_output.onnx");
        let mut policy = Policy::load(&path, None).expect("loads");
        let mut st = NodeState::new(WeightPolicyParams::default());
        let origin = DVec2::new(0.0, 0.0);
        st.on_map(false, &grid_msg(t(1.0), origin));
        st.on_map(true, &grid_msg(t(1.0), origin));
        st.on_odom(&odom_msg(t(1.0)));
        let o = st.cycle(t(1.0), Some(&mut policy));
        assert_eq!(o.source, WeightSource::Fallback);
        assert!(o.reason.contains("not a finite number"), "{}", o.reason);
        assert_eq!(st.counts.get("action_not_finite"), Some(&1));
    }

    #[test]
    fn params_are_validated() {
        assert!(WeightPolicyParams::default().validate().is_ok());
        let bad = WeightPolicyParams {
            fallback_weights: PlannerWeights {
                w_static: -1.0,
                ..PlannerWeights::default()
            },
            ..Default::default()
        };
        assert_eq!(
            bad.validate().map_err(|v| v.key),
            Err("fallback_weights.w_static".to_string())
        );
        let bad = WeightPolicyParams {
            period_s: 0.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().map_err(|v| v.key), Err("period_s".into()));
    }
}

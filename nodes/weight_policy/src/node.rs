//! The `weight_policy` node's behaviour, message-free: it pairs the two observation maps of one
//! local-maps cycle, keeps the newest odometry, and every period runs the model, or says why it
//! cannot (no model, maps or odometry missing or older than `max_observation_age_s`, a refused
//! observation, a failed inference or a NaN action). The DDS binary and the in-process stack
//! drive this one object; each converts its inputs at its own edge.
//!
//! When the policy cannot speak, the node says so ([`WeightsCommand::Fallback`] with the
//! reason) and the planner plans on its own `default_weights`: one knob for the weights without
//! a policy, the planner's.

use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_range, check_range_int};
use swan_common::{Counters, GridMap, OdometryReading, Throttle, Time, WeightsCommand};

use crate::{MapPairer, OdomInput, Policy, PolicyError, PolicyInput, PolicyOutput, build_input};

/// The `weight_policy` node's params: exactly its section of `params/weight_policy.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WeightPolicyParams {
    /// The ONNX model (the contract: docs/nodes/weight_policy.md). A relative path is taken
    /// from the working directory (the launch files pass an absolute one).
    pub model_path: String,
    /// The ONNX Runtime library (`libonnxruntime.so.1.31.x`). Empty: `ORT_DYLIB_PATH`, else
    /// the cached test environment's (`tools/onnxruntime-lib.sh` prints it).
    pub runtime_library: String,
    /// Time between two inferences (ROS time), s. The paper: 1 Hz.
    pub period_s: f64,
    /// Maps or odometry older than this at an inference (ROS time since their stamp) are
    /// stale: the node says it cannot speak instead, s.
    pub max_observation_age_s: f64,
    /// ONNX Runtime intra-op threads (1: inference on the node's own thread).
    pub intra_threads: i64,
    /// Frame the maps and the odometry must be in.
    pub frame_id: String,
    /// Start without a usable model (missing file, wrong contract, no runtime library) and
    /// keep saying the policy cannot speak (the planner plans on its defaults), instead of
    /// exiting with an error.
    pub fallback_without_model: bool,
    /// Least time between two warnings of one kind, s.
    pub log_interval_s: f64,
    /// When the planner's weights reader is discovered again after DDS had forgotten it (a
    /// link lost for longer than the 50 s lease), make the weights writer anew, which rustdds
    /// otherwise does not match to it again (docs/performance.md, "Two computers").
    pub renew_after_rediscovery: bool,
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
        check_range("log_interval_s", self.log_interval_s, 0.0, 3600.0)
    }
}

/// Why the policy could not speak in a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Silence {
    NoModel,
    MapsMissing,
    MapsStale,
    OdomMissing,
    OdomStale,
    ObservationInvalid,
    ActionNotFinite,
    InferenceFailed,
}

impl Silence {
    pub fn as_str(self) -> &'static str {
        match self {
            Silence::NoModel => "no_model",
            Silence::MapsMissing => "maps_missing",
            Silence::MapsStale => "maps_stale",
            Silence::OdomMissing => "odom_missing",
            Silence::OdomStale => "odom_stale",
            Silence::ObservationInvalid => "observation_invalid",
            Silence::ActionNotFinite => "action_not_finite",
            Silence::InferenceFailed => "inference_failed",
        }
    }

    /// Whether the model itself failed (rather than its inputs being unavailable): an
    /// evaluation must not score such a run as the policy's.
    pub fn is_model_failure(self) -> bool {
        matches!(self, Silence::ActionNotFinite | Silence::InferenceFailed)
    }
}

/// What one period decided.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicyDecision {
    /// The model's action (finite).
    Act(PolicyOutput),
    /// The policy cannot speak this period.
    Silent { why: Silence, reason: String },
}

impl PolicyDecision {
    /// The planner's weights message for this decision: the policy's weights, or a fallback
    /// with the reason (the planner then plans on its defaults). A model for another
    /// controller has no planner weights: a fallback too.
    pub fn planner_command(&self) -> WeightsCommand {
        match self {
            PolicyDecision::Act(out) => match out.planner_weights() {
                Ok(w) => WeightsCommand::Policy(w),
                Err(e) => WeightsCommand::Fallback {
                    reason: e.to_string(),
                },
            },
            PolicyDecision::Silent { reason, .. } => WeightsCommand::Fallback {
                reason: reason.clone(),
            },
        }
    }
}

/// The node's state between periods.
#[derive(Debug)]
pub struct WeightPolicyNode {
    p: WeightPolicyParams,
    pairer: MapPairer,
    /// Newest odometry: stamp, frame, motion.
    odom: Option<(Time, String, OdomInput)>,
    input: PolicyInput,
    throttle: Throttle,
    counters: Counters,
    /// Whether the last period acted (for the "back to policy" line).
    last_acted: Option<bool>,
}

impl WeightPolicyNode {
    pub fn new(p: WeightPolicyParams) -> Self {
        Self {
            throttle: Throttle::new(p.log_interval_s),
            p,
            pairer: MapPairer::new(),
            odom: None,
            input: PolicyInput::default(),
            counters: Counters::default(),
            last_acted: None,
        }
    }

    pub fn params(&self) -> &WeightPolicyParams {
        &self.p
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// An input of `kind` refused at the edge: counted and logged, rate-limited.
    pub fn reject(&mut self, now: Time, kind: &'static str, why: impl std::fmt::Display) {
        self.counters.bump(kind);
        self.throttle
            .warn(now, kind, || format!("ignored an input ({kind}): {why}"));
    }

    /// `I_s` of the local-maps cycle stamped `stamp`.
    pub fn on_static_map(&mut self, stamp: Time, map: GridMap<i8>) {
        self.pairer.push_static(stamp, map);
    }

    /// `I_p` of the local-maps cycle stamped `stamp`.
    pub fn on_people_map(&mut self, stamp: Time, map: GridMap<i8>) {
        self.pairer.push_people(stamp, map);
    }

    pub fn on_odom(&mut self, o: &OdometryReading) {
        self.odom = Some((
            o.stamp,
            o.frame_id.clone(),
            OdomInput {
                speed_mps: o.velocity_mps.x,
                yaw_rate_radps: o.yaw_rate_radps,
                yaw_rad: o.pose.yaw_rad,
            },
        ));
    }

    /// ROS time jumped back: the maps and the odometry held belong to the old timeline.
    pub fn on_time_jump(&mut self) {
        log::warn!("ROS time jumped back: forgetting the maps and odometry held");
        self.pairer.clear();
        self.odom = None;
    }

    /// The observation the policy would see now (the newest paired maps and odometry, both
    /// fresh), or why there is none.
    pub fn observe(&mut self, now: Time) -> Result<&PolicyInput, (Silence, String)> {
        let max_age = self.p.max_observation_age_s;
        let Some((stamp, static_map, people_map)) = self.pairer.latest() else {
            return Err((
                Silence::MapsMissing,
                "no observation maps received yet".into(),
            ));
        };
        let maps_age = now.secs_since(stamp);
        if maps_age.abs() > max_age {
            return Err((
                Silence::MapsStale,
                format!(
                    "observation maps are {maps_age:.2} s old (max_observation_age_s {max_age})"
                ),
            ));
        }
        let Some((odom_stamp, odom_frame, odom)) = &self.odom else {
            return Err((Silence::OdomMissing, "no odometry received yet".into()));
        };
        let odom_age = now.secs_since(*odom_stamp);
        if odom_age.abs() > max_age {
            return Err((
                Silence::OdomStale,
                format!("odometry is {odom_age:.2} s old (max_observation_age_s {max_age})"),
            ));
        }
        build_input(
            static_map,
            people_map,
            &self.p.frame_id,
            odom_frame,
            odom,
            &mut self.input,
        )
        .map_err(|e| {
            (
                Silence::ObservationInvalid,
                format!("observation refused: {e}"),
            )
        })?;
        Ok(&self.input)
    }

    fn silent(&mut self, now: Time, why: Silence, reason: String) -> PolicyDecision {
        self.counters.bump(why.as_str());
        self.throttle.warn(now, why.as_str(), || {
            format!("the policy cannot speak, the planner plans on its default weights: {reason}")
        });
        self.last_acted = Some(false);
        PolicyDecision::Silent { why, reason }
    }

    /// One period: the model's action on the observation of `now`, or why there is none.
    pub fn cycle(&mut self, now: Time, policy: Option<&mut Policy>) -> PolicyDecision {
        let Some(policy) = policy else {
            return self.silent(
                now,
                Silence::NoModel,
                "no model loaded (fallback_without_model)".into(),
            );
        };
        let out = match self.observe(now) {
            Ok(input) => policy.infer_input(input),
            Err((why, reason)) => return self.silent(now, why, reason),
        };
        match out {
            Ok(action) => {
                if self.last_acted == Some(false) {
                    log::info!("policy weights again: {:?}", action.action());
                }
                self.last_acted = Some(true);
                self.counters.bump("policy");
                PolicyDecision::Act(action)
            }
            Err(e @ PolicyError::NonFiniteOutput { .. }) => {
                self.silent(now, Silence::ActionNotFinite, e.to_string())
            }
            Err(e) => self.silent(now, Silence::InferenceFailed, e.to_string()),
        }
    }

    /// The counts of every period's decision and refused input, as one line of `key=n`.
    pub fn summary(&self) -> String {
        self.counters.describe()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use swan_common::{DVec2, PlannerWeights, Pose2};
    use swan_local_maps::ObservationMaps;

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    fn fixture(name: &str) -> Policy {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures")
            .join(name);
        Policy::load(&path, None).unwrap_or_else(|e| panic!("fixture {name}: {e}"))
    }

    fn grid(origin: DVec2, frame: &str) -> GridMap<i8> {
        let mut g = ObservationMaps::new(frame).static_map;
        g.origin_m = origin;
        g.data[1234] = 50;
        g
    }

    fn odom(stamp: Time) -> OdometryReading {
        OdometryReading {
            stamp,
            frame_id: "odom".into(),
            child_frame_id: "base_link".into(),
            pose: Pose2::new(1.0, 2.0, 0.5),
            velocity_mps: DVec2::new(0.8, 0.0),
            yaw_rate_radps: 0.1,
        }
    }

    #[test]
    fn the_policy_speaks_on_fresh_maps_and_says_why_not_otherwise() {
        let mut policy = fixture("planner_valid.onnx");
        let mut n = WeightPolicyNode::new(WeightPolicyParams::default());
        let silent = |d: &PolicyDecision| match d {
            PolicyDecision::Silent { why, reason } => Some((*why, reason.clone())),
            PolicyDecision::Act(_) => None,
        };
        let d = n.cycle(t(1.0), Some(&mut policy));
        let (why, reason) = silent(&d).expect("no maps yet");
        assert_eq!(why, Silence::MapsMissing);
        assert!(reason.contains("no observation maps"), "{reason}");
        assert_eq!(
            d.planner_command(),
            WeightsCommand::Fallback { reason },
            "a fallback for the planner, with the reason"
        );
        let origin = DVec2::new(-1.5, -0.5);
        n.on_static_map(t(1.0), grid(origin, "odom"));
        n.on_people_map(t(1.0), grid(origin, "odom"));
        let d = n.cycle(t(1.2), Some(&mut policy));
        assert_eq!(silent(&d).map(|s| s.0), Some(Silence::OdomMissing));
        n.on_odom(&odom(t(1.1)));
        let d = n.cycle(t(1.2), Some(&mut policy));
        let WeightsCommand::Policy(w) = d.planner_command() else {
            panic!("policy weights: {d:?}");
        };
        assert!(w.is_valid() && w != PlannerWeights::default());
        // The same observation gives the same weights as the library directly.
        let mut direct = PolicyInput::default();
        build_input(
            &grid(origin, "odom"),
            &grid(origin, "odom"),
            "odom",
            "odom",
            &OdomInput {
                speed_mps: 0.8,
                yaw_rate_radps: 0.1,
                yaw_rad: 0.5,
            },
            &mut direct,
        )
        .expect("valid");
        let want = policy
            .infer_input(&direct)
            .and_then(|o| o.planner_weights())
            .expect("finite");
        assert_eq!(w, want);
        // Stale maps: silent, with the reason.
        let d = n.cycle(t(2.5), Some(&mut policy));
        let (why, reason) = silent(&d).expect("stale");
        assert_eq!(why, Silence::MapsStale);
        assert!(reason.contains("maps are 1.50 s old"), "{reason}");
        // Maps of another frame are refused.
        n.on_static_map(t(3.0), grid(origin, "map"));
        n.on_people_map(t(3.0), grid(origin, "map"));
        n.on_odom(&odom(t(3.0)));
        let (why, reason) = silent(&n.cycle(t(3.0), Some(&mut policy))).expect("refused");
        assert_eq!(why, Silence::ObservationInvalid);
        assert!(reason.contains("frame `map`"), "{reason}");
        // No model: silent.
        let d = n.cycle(t(3.0), None);
        assert_eq!(silent(&d).map(|s| s.0), Some(Silence::NoModel));
        assert!(n.summary().contains("policy=1"), "{}", n.summary());
        // A time jump forgets the maps.
        n.on_time_jump();
        assert!(matches!(n.observe(t(0.1)), Err((Silence::MapsMissing, _))));
    }

    #[test]
    fn a_nan_action_is_a_model_failure_not_weights() {
        let mut policy = fixture("nan_output.onnx");
        let mut n = WeightPolicyNode::new(WeightPolicyParams::default());
        let origin = DVec2::new(0.0, 0.0);
        n.on_static_map(t(1.0), grid(origin, "odom"));
        n.on_people_map(t(1.0), grid(origin, "odom"));
        n.on_odom(&odom(t(1.0)));
        let d = n.cycle(t(1.0), Some(&mut policy));
        let PolicyDecision::Silent { why, reason } = &d else {
            panic!("{d:?}");
        };
        assert_eq!(*why, Silence::ActionNotFinite);
        assert!(why.is_model_failure());
        assert!(reason.contains("not a finite number"), "{reason}");
        assert_eq!(n.counters().get("action_not_finite"), 1);
        assert!(matches!(
            d.planner_command(),
            WeightsCommand::Fallback { .. }
        ));
    }

    #[test]
    fn params_are_validated() {
        assert!(WeightPolicyParams::default().validate().is_ok());
        let bad = WeightPolicyParams {
            period_s: 0.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().map_err(|v| v.key), Err("period_s".into()));
        let bad = WeightPolicyParams {
            model_path: String::new(),
            ..Default::default()
        };
        assert_eq!(bad.validate().map_err(|v| v.key), Err("model_path".into()));
    }
}

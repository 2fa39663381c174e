//! The planner's weights as a node receives them: the policy's (or fixed ones) while they keep
//! arriving, `default_weights` before the first, when the policy says it cannot speak, and
//! after `weights_timeout_s` without any. One implementation for the `st_planner` node, the
//! in-process stack and the bag replay, so a replayed closed-loop bag plans on the weights the
//! robot planned on.

use swan_common::{InvalidWeight, PlannerWeights, Time, WeightsCommand};

/// Where the weights in force came from (`/st_planner/status`'s `weights_source`).
#[derive(Debug, Clone, PartialEq)]
pub enum WeightsOrigin {
    /// None received since start: `default_weights`.
    Defaults,
    /// The policy's, last received at `last_rx`.
    Policy { last_rx: Time },
    /// Fixed ones a user or an evaluation publishes, last received at `last_rx`.
    Fixed { last_rx: Time },
    /// The policy said it cannot speak (`reason`): `default_weights`.
    PolicyFallback { last_rx: Time, reason: String },
    /// None arrived for the timeout after `last_rx`: `default_weights`.
    Timeout { last_rx: Time },
}

impl WeightsOrigin {
    pub fn as_str(&self) -> &'static str {
        match self {
            WeightsOrigin::Defaults => "default",
            WeightsOrigin::Policy { .. } => "policy",
            WeightsOrigin::Fixed { .. } => "fixed",
            WeightsOrigin::PolicyFallback { .. } => "policy_fallback",
            WeightsOrigin::Timeout { .. } => "timeout",
        }
    }

    /// Whether the weights in force were received (the policy's or fixed ones), not the defaults.
    pub fn received(&self) -> bool {
        matches!(
            self,
            WeightsOrigin::Policy { .. } | WeightsOrigin::Fixed { .. }
        )
    }
}

/// The weights a node hands its planner core, by what arrived when (ROS time).
#[derive(Debug, Clone)]
pub struct WeightsTracker {
    timeout_s: f64,
    defaults: PlannerWeights,
    origin: WeightsOrigin,
    rejected: u64,
    /// Stamp of the last message used.
    last_stamp: Option<Time>,
    /// After resubscribing: messages stamped at or before this are replays (a new reader is
    /// handed what its participant already holds of the topic) and are not the policy
    /// speaking again.
    replay_floor: Option<Time>,
}

impl WeightsTracker {
    pub fn new(timeout_s: f64, defaults: PlannerWeights) -> Self {
        Self {
            timeout_s,
            defaults,
            origin: WeightsOrigin::Defaults,
            rejected: 0,
            last_stamp: None,
            replay_floor: None,
        }
    }

    pub fn origin(&self) -> &WeightsOrigin {
        &self.origin
    }

    /// A weights message stamped `stamp` arrived at `now`: the weights to hand the core, if
    /// valid (`None`: a replay of weights already used, see [`WeightsTracker::resubscribed`]).
    /// Invalid weights are counted and do not count as the policy speaking.
    pub fn on_message(
        &mut self,
        now: Time,
        stamp: Time,
        command: &WeightsCommand,
    ) -> Result<Option<PlannerWeights>, InvalidWeight> {
        command.validate().inspect_err(|_| self.rejected += 1)?;
        if let Some(floor) = self.replay_floor
            && stamp <= floor
        {
            log::debug!(
                "weights stamped {:.3} s again (a replay to the new subscription): ignored",
                stamp.as_secs_f64()
            );
            return Ok(None);
        }
        let (origin, weights) = match command {
            WeightsCommand::Policy(w) => (WeightsOrigin::Policy { last_rx: now }, *w),
            WeightsCommand::Fixed(w) => (WeightsOrigin::Fixed { last_rx: now }, *w),
            WeightsCommand::Fallback { reason } => (
                WeightsOrigin::PolicyFallback {
                    last_rx: now,
                    reason: reason.clone(),
                },
                self.defaults,
            ),
        };
        if std::mem::discriminant(&origin) != std::mem::discriminant(&self.origin) {
            match &origin {
                WeightsOrigin::PolicyFallback { reason, .. } => log::info!(
                    "the policy cannot speak ({reason}): planning on default_weights {:?}",
                    self.defaults.to_array()
                ),
                o => log::info!(
                    "weights received ({}): using them instead of default_weights",
                    o.as_str()
                ),
            }
        }
        self.origin = origin;
        self.replay_floor = None;
        self.last_stamp = Some(stamp);
        Ok(Some(weights))
    }

    /// ROS time jumped back (a bag looped, the simulation restarted): stamps start over, so
    /// none is a replay.
    pub fn time_jumped(&mut self) {
        self.replay_floor = None;
        self.last_stamp = None;
    }

    /// The node made its weights subscription anew (`swan_ros::rematch`): the new reader is
    /// handed the samples of the topic its participant still holds, so until newer weights
    /// arrive, weights stamped at or before the last ones used are replays
    /// ([`WeightsTracker::on_message`]; an unstamped publisher, stamp 0, cannot be told apart
    /// and is taken as it comes).
    pub fn resubscribed(&mut self) {
        self.replay_floor = self.last_stamp.filter(|t| *t > Time::ZERO);
    }

    fn last_rx(&self) -> Option<Time> {
        match self.origin {
            WeightsOrigin::Policy { last_rx }
            | WeightsOrigin::Fixed { last_rx }
            | WeightsOrigin::PolicyFallback { last_rx, .. } => Some(last_rx),
            WeightsOrigin::Defaults | WeightsOrigin::Timeout { .. } => None,
        }
    }

    /// When the weights in force go stale (ROS time), while messages arrive.
    pub fn deadline(&self) -> Option<Time> {
        self.last_rx().map(|t| t + self.timeout_s)
    }

    /// The defaults, on the cycle at which the messages stopped for the timeout.
    pub fn check_timeout(&mut self, now: Time) -> Option<PlannerWeights> {
        let last_rx = self.last_rx()?;
        let age = now.secs_since(last_rx);
        if age < 0.0 {
            // Time jumped back (a bag looped): the new timeline gets a full timeout.
            match &mut self.origin {
                WeightsOrigin::Policy { last_rx }
                | WeightsOrigin::Fixed { last_rx }
                | WeightsOrigin::PolicyFallback { last_rx, .. } => *last_rx = now,
                WeightsOrigin::Defaults | WeightsOrigin::Timeout { .. } => {}
            }
            return None;
        }
        if age < self.timeout_s {
            return None;
        }
        log::warn!(
            "no weights for {age:.2} s (weights_timeout_s {:.2}): falling back to default_weights {:?}",
            self.timeout_s,
            self.defaults.to_array()
        );
        self.origin = WeightsOrigin::Timeout { last_rx };
        Some(self.defaults)
    }

    /// Messages refused since start (invalid weights).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The status message's word on the weights.
    pub fn describe(&self, now: Time) -> String {
        match &self.origin {
            WeightsOrigin::Defaults => "weights=default(none_received)".into(),
            WeightsOrigin::Policy { .. } => "weights=policy".into(),
            WeightsOrigin::Fixed { .. } => "weights=fixed".into(),
            WeightsOrigin::PolicyFallback { reason, .. } => {
                format!(
                    "weights=default(policy_fallback:{})",
                    reason.replace(' ', "_")
                )
            }
            WeightsOrigin::Timeout { last_rx } => format!(
                "weights=default(timeout:none_for_{:.1}s)",
                now.secs_since(*last_rx)
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    #[test]
    fn weights_fall_back_after_the_timeout_and_come_back() {
        let d = PlannerWeights::uniform(1.0);
        let mut w = WeightsTracker::new(2.0, d);
        assert!(!w.origin().received());
        assert!(w.describe(t(0.0)).contains("none_received"));
        let pw = PlannerWeights::uniform(0.5);
        let policy = WeightsCommand::Policy(pw);
        assert_eq!(w.on_message(t(1.0), t(0.0), &policy), Ok(Some(pw)));
        assert_eq!(w.deadline(), Some(t(3.0)));
        assert_eq!(w.check_timeout(t(2.9)), None);
        assert_eq!(w.check_timeout(t(3.0)), Some(d));
        assert_eq!(w.origin().as_str(), "timeout");
        assert!(w.describe(t(3.0)).contains("timeout"));
        assert_eq!(w.check_timeout(t(5.0)), None, "falls back once");
        assert_eq!(w.deadline(), None);
        assert!(w.on_message(t(6.0), t(0.0), &policy).is_ok());
        assert!(w.origin().received());
        let bad = WeightsCommand::Fixed(PlannerWeights {
            w_static: -1.0,
            ..pw
        });
        let e = w.on_message(t(6.5), t(0.0), &bad).expect_err("negative");
        assert_eq!(e.name, "w_static");
        assert_eq!(w.rejected(), 1);
        assert_eq!(
            w.deadline(),
            Some(t(8.0)),
            "a rejected message does not refresh"
        );
    }

    #[test]
    fn a_policy_that_says_it_cannot_speak_gets_the_defaults_at_once() {
        let d = PlannerWeights::uniform(1.0);
        let mut w = WeightsTracker::new(2.0, d);
        let pw = PlannerWeights::uniform(3.0);
        assert_eq!(
            w.on_message(t(1.0), t(1.0), &WeightsCommand::Policy(pw)),
            Ok(Some(pw))
        );
        let fb = WeightsCommand::Fallback {
            reason: "maps stale".into(),
        };
        assert_eq!(w.on_message(t(2.0), t(2.0), &fb), Ok(Some(d)));
        assert_eq!(w.origin().as_str(), "policy_fallback");
        assert!(!w.origin().received());
        assert!(w.describe(t(2.0)).contains("policy_fallback:maps_stale"));
        // Still speaking: the timeout runs from the fallback message.
        assert_eq!(w.deadline(), Some(t(4.0)));
        assert_eq!(w.check_timeout(t(4.0)), Some(d));
        assert_eq!(w.origin().as_str(), "timeout");
    }

    #[test]
    fn after_resubscribing_the_last_weights_again_are_a_replay() {
        let d = PlannerWeights::uniform(1.0);
        let mut w = WeightsTracker::new(2.0, d);
        let pw = PlannerWeights::uniform(0.5);
        let p = WeightsCommand::Policy(pw);
        assert_eq!(w.on_message(t(1.0), t(1.0), &p), Ok(Some(pw)));
        assert_eq!(w.on_message(t(2.0), t(2.0), &p), Ok(Some(pw)));
        assert_eq!(w.check_timeout(t(4.0)), Some(d));
        w.resubscribed();
        assert_eq!(
            w.on_message(t(12.1), t(2.0), &p),
            Ok(None),
            "the cached sample"
        );
        assert_eq!(w.on_message(t(12.2), t(1.0), &p), Ok(None));
        assert!(!w.origin().received(), "still the fallback");
        assert_eq!(w.rejected(), 0, "a replay is not invalid weights");
        assert_eq!(
            w.on_message(t(30.0), t(29.0), &p),
            Ok(Some(pw)),
            "the policy back"
        );
        assert!(w.origin().received());
        assert_eq!(
            w.on_message(t(30.5), t(1.0), &p),
            Ok(Some(pw)),
            "no floor once back"
        );
        let mut unstamped = WeightsTracker::new(2.0, d);
        assert_eq!(unstamped.on_message(t(1.0), t(0.0), &p), Ok(Some(pw)));
        unstamped.resubscribed();
        assert_eq!(
            unstamped.on_message(t(9.0), t(0.0), &p),
            Ok(Some(pw)),
            "stamp 0: taken"
        );
        // A restarted simulation: stamps start over and are not replays.
        assert_eq!(w.check_timeout(t(40.0)), Some(d));
        w.resubscribed();
        w.time_jumped();
        assert_eq!(w.on_message(t(0.5), t(0.5), &p), Ok(Some(pw)));
    }
}

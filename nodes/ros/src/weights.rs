//! The planner's weights as a node receives them: the policy's while they keep arriving, the
//! params' defaults before the first and after `timeout_s` without any (fallback), each change
//! logged. One implementation for the `st_planner` node and the bag replay, so a replayed
//! closed-loop bag plans on the weights the robot planned on.

use crate::convert::ConvertError;
use swan_common::{PlannerWeights, Time, WeightSource};
use swan_st_planner::planner::secs_between;

/// Which weights are in force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WeightsMode {
    /// None received since start: the defaults.
    Defaults,
    Received {
        source: WeightSource,
        last_rx: Time,
    },
    /// They stopped arriving at `last_rx`: the defaults again.
    Fallback {
        last_rx: Time,
    },
}

/// The weights a node hands its planner core, by what arrived when (ROS time).
#[derive(Debug)]
pub struct WeightsTracker {
    timeout_s: f64,
    defaults: PlannerWeights,
    mode: WeightsMode,
    rejected: u64,
    /// Stamp of the last weights used.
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
            mode: WeightsMode::Defaults,
            rejected: 0,
            last_stamp: None,
            replay_floor: None,
        }
    }

    /// A weights message arrived at `now`: the weights to hand the core, if valid (`None`: a
    /// replay of weights already used, see [`WeightsTracker::resubscribed`]). Invalid weights
    /// are counted and do not count as the policy speaking.
    pub fn on_message(
        &mut self,
        now: Time,
        msg: Result<(PlannerWeights, WeightSource, Time), ConvertError>,
    ) -> Result<Option<PlannerWeights>, ConvertError> {
        let (w, source, stamp) = msg.inspect_err(|_| self.rejected += 1)?;
        if let Some(floor) = self.replay_floor
            && stamp <= floor
        {
            log::debug!(
                "weights stamped {:.3} s again (a replay to the new subscription): ignored",
                stamp.as_secs_f64()
            );
            return Ok(None);
        }
        match self.mode {
            WeightsMode::Defaults => log::info!(
                "weights received (source {source:?}): using them instead of default_weights"
            ),
            WeightsMode::Fallback { .. } => log::info!(
                "weights are back (source {source:?}): using them again instead of default_weights"
            ),
            WeightsMode::Received { .. } => {}
        }
        self.mode = WeightsMode::Received {
            source,
            last_rx: now,
        };
        self.replay_floor = None;
        self.last_stamp = Some(stamp);
        Ok(Some(w))
    }

    /// ROS time jumped back (a bag looped, the simulation restarted): stamps start over, so
    /// none is a replay.
    pub fn time_jumped(&mut self) {
        self.replay_floor = None;
        self.last_stamp = None;
    }

    /// The node made its weights subscription anew ([`crate::rematch`]): the new reader is
    /// handed the samples of the topic its participant still holds, so until newer weights
    /// arrive, weights stamped at or before the last ones used are replays
    /// ([`WeightsTracker::on_message`]; an unstamped publisher, stamp 0, cannot be told apart
    /// and is taken as it comes).
    pub fn resubscribed(&mut self) {
        self.replay_floor = self.last_stamp.filter(|t| *t > Time::ZERO);
    }

    /// When the current weights go stale (ROS time), if received ones are in use.
    pub fn deadline(&self) -> Option<Time> {
        match self.mode {
            WeightsMode::Received { last_rx, .. } => Some(last_rx + self.timeout_s),
            _ => None,
        }
    }

    /// The defaults, on the cycle at which the received weights went stale.
    pub fn check_timeout(&mut self, now: Time) -> Option<PlannerWeights> {
        let WeightsMode::Received { last_rx, .. } = self.mode else {
            return None;
        };
        let age = secs_between(now, last_rx);
        if age < 0.0 {
            // Time jumped back (a bag looped): the new timeline gets a full timeout.
            if let WeightsMode::Received { source, .. } = self.mode {
                self.mode = WeightsMode::Received {
                    source,
                    last_rx: now,
                };
            }
            return None;
        }
        if age < self.timeout_s {
            return None;
        }
        log::warn!(
            "no valid weights for {age:.2} s (weights_timeout_s {:.2}): falling back to default_weights {:?}",
            self.timeout_s,
            self.defaults.to_array()
        );
        self.mode = WeightsMode::Fallback { last_rx };
        Some(self.defaults)
    }

    /// Messages refused since start (not valid weights).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    pub fn using_received(&self) -> bool {
        matches!(self.mode, WeightsMode::Received { .. })
    }

    /// The status message's word on the weights.
    pub fn describe(&self, now: Time) -> String {
        match self.mode {
            WeightsMode::Defaults => "weights=default(none_received)".into(),
            WeightsMode::Received { source, .. } => format!(
                "weights={}",
                match source {
                    WeightSource::Policy => "policy",
                    WeightSource::Fallback => "policy_fallback",
                    WeightSource::Fixed => "fixed",
                }
            ),
            WeightsMode::Fallback { last_rx } => format!(
                "weights=default(fallback:none_for_{:.1}s)",
                secs_between(now, last_rx)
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
        assert!(!w.using_received());
        assert!(w.describe(t(0.0)).contains("none_received"));
        let pw = PlannerWeights::uniform(0.5);
        let ok = |w: PlannerWeights| Ok((w, WeightSource::Policy, t(0.0)));
        assert_eq!(w.on_message(t(1.0), ok(pw)).expect("test input"), Some(pw));
        assert_eq!(w.deadline(), Some(t(3.0)));
        assert_eq!(w.check_timeout(t(2.9)), None);
        assert_eq!(w.check_timeout(t(3.0)), Some(d));
        assert!(w.describe(t(3.0)).contains("fallback"));
        assert_eq!(w.check_timeout(t(5.0)), None, "falls back once");
        assert!(w.on_message(t(6.0), ok(pw)).is_ok());
        assert!(w.using_received());
        let bad = Err(ConvertError::UnknownSource { value: 9 });
        assert!(w.on_message(t(6.5), bad).is_err());
        assert_eq!(w.rejected(), 1);
        assert_eq!(
            w.deadline(),
            Some(t(8.0)),
            "a rejected message does not refresh"
        );
    }

    #[test]
    fn after_resubscribing_the_last_weights_again_are_a_replay() {
        let d = PlannerWeights::uniform(1.0);
        let mut w = WeightsTracker::new(2.0, d);
        let pw = PlannerWeights::uniform(0.5);
        let at = |stamp: f64| Ok((pw, WeightSource::Policy, t(stamp)));
        assert_eq!(w.on_message(t(1.0), at(1.0)), Ok(Some(pw)));
        assert_eq!(w.on_message(t(2.0), at(2.0)), Ok(Some(pw)));
        assert_eq!(w.check_timeout(t(4.0)), Some(d));
        w.resubscribed();
        assert_eq!(
            w.on_message(t(12.1), at(2.0)),
            Ok(None),
            "the cached sample"
        );
        assert_eq!(w.on_message(t(12.2), at(1.0)), Ok(None));
        assert!(!w.using_received(), "still the fallback");
        assert_eq!(w.rejected(), 0, "a replay is not invalid weights");
        assert_eq!(
            w.on_message(t(30.0), at(29.0)),
            Ok(Some(pw)),
            "the policy back"
        );
        assert!(w.using_received());
        assert_eq!(
            w.on_message(t(30.5), at(1.0)),
            Ok(Some(pw)),
            "no floor once back"
        );
        let mut unstamped = WeightsTracker::new(2.0, d);
        assert_eq!(unstamped.on_message(t(1.0), at(0.0)), Ok(Some(pw)));
        unstamped.resubscribed();
        assert_eq!(
            unstamped.on_message(t(9.0), at(0.0)),
            Ok(Some(pw)),
            "stamp 0: taken"
        );
        // A restarted simulation: stamps start over and are not replays.
        assert_eq!(w.check_timeout(t(40.0)), Some(d));
        w.resubscribed();
        w.time_jumped();
        assert_eq!(w.on_message(t(0.5), at(0.5)), Ok(Some(pw)));
    }
}

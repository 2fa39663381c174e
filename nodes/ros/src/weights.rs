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
}

impl WeightsTracker {
    pub fn new(timeout_s: f64, defaults: PlannerWeights) -> Self {
        Self {
            timeout_s,
            defaults,
            mode: WeightsMode::Defaults,
            rejected: 0,
        }
    }

    /// A weights message arrived at `now`: the weights to hand the core, if valid. Invalid
    /// weights are counted and do not count as the policy speaking.
    pub fn on_message(
        &mut self,
        now: Time,
        msg: Result<(PlannerWeights, WeightSource, Time), ConvertError>,
    ) -> Result<PlannerWeights, ConvertError> {
        let (w, source, _stamp) = msg.inspect_err(|_| self.rejected += 1)?;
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
        Ok(w)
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
        assert_eq!(w.on_message(t(1.0), ok(pw)).expect("test input"), pw);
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
}

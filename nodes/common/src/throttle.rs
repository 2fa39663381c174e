//! Rate-limited warnings for node objects, keyed by kind, on the time the node is given (ROS
//! time: wall clock on the robot, `/clock` in simulation), as rclcpp's `RCLCPP_WARN_THROTTLE`
//! does with the node's clock. Cores never read a clock, so the time comes in with the call.

use std::collections::BTreeMap;

use crate::Time;

/// At most one line per key and period; the next line says how many were held back.
#[derive(Debug, Clone)]
pub struct Throttle {
    period_s: f64,
    last: BTreeMap<&'static str, (Time, u64)>,
}

impl Throttle {
    pub fn new(period_s: f64) -> Self {
        Self {
            period_s,
            last: BTreeMap::new(),
        }
    }

    /// Logs `msg()` at warn level unless a line of the same `key` went out less than the period
    /// before `now`. A clock that went back (a bag looping, the simulation restarting) lets the
    /// next line through.
    pub fn warn(&mut self, now: Time, key: &'static str, msg: impl FnOnce() -> String) {
        if let Some(line) = self.admit(now, key, msg) {
            log::warn!("{line}");
        }
    }

    /// The line to log for `key` at `now`, if one is due (with the count held back since the
    /// last one); `None` while the key is throttled.
    pub fn admit(
        &mut self,
        now: Time,
        key: &'static str,
        msg: impl FnOnce() -> String,
    ) -> Option<String> {
        match self.last.get_mut(key) {
            Some((at, held)) => {
                let age = now.secs_since(*at);
                if (0.0..self.period_s).contains(&age) {
                    *held += 1;
                    return None;
                }
                let line = if *held > 0 {
                    format!("{} ({} more like it in the last {:.0} s)", msg(), held, age)
                } else {
                    msg()
                };
                *at = now;
                *held = 0;
                Some(line)
            }
            None => {
                self.last.insert(key, (now, 0));
                Some(msg())
            }
        }
    }
}

/// Counts by kind (inputs refused, fallbacks taken, ...), for a node's status and summary.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counters {
    counts: BTreeMap<&'static str, u64>,
}

impl Counters {
    pub fn bump(&mut self, key: &'static str) {
        self.add(key, 1);
    }

    pub fn add(&mut self, key: &'static str, n: u64) {
        if n > 0 {
            *self.counts.entry(key).or_default() += n;
        }
    }

    pub fn get(&self, key: &str) -> u64 {
        self.counts.get(key).copied().unwrap_or(0)
    }

    pub fn iter(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        self.counts.iter().map(|(k, v)| (*k, *v))
    }

    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }

    /// `key=n key=n ...` of the non-zero counts, in key order; empty when there are none.
    pub fn describe(&self) -> String {
        self.counts
            .iter()
            .map(|(k, n)| format!("{k}={n}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    #[test]
    fn one_line_per_period_and_key_with_the_count_held_back() {
        let mut th = Throttle::new(5.0);
        assert_eq!(th.admit(t(0.0), "a", || "x".into()), Some("x".into()));
        assert_eq!(th.admit(t(1.0), "a", || "x".into()), None);
        assert_eq!(th.admit(t(1.0), "b", || "y".into()), Some("y".into()));
        assert_eq!(th.admit(t(4.9), "a", || "x".into()), None);
        let line = th.admit(t(5.0), "a", || "x".into()).expect("due");
        assert!(line.starts_with("x (2 more like it"), "{line}");
        assert_eq!(th.admit(t(10.0), "a", || "x".into()), Some("x".into()));
        // Time went back: the next line is let through.
        assert_eq!(th.admit(t(2.0), "a", || "x".into()), Some("x".into()));
    }

    #[test]
    fn counters_describe_what_was_counted() {
        let mut c = Counters::default();
        assert_eq!(c.describe(), "");
        c.bump("odom");
        c.add("people", 3);
        c.add("never", 0);
        c.bump("odom");
        assert_eq!(c.get("odom"), 2);
        assert_eq!(c.get("never"), 0);
        assert_eq!(c.total(), 5);
        assert_eq!(c.describe(), "odom=2 people=3");
    }
}

//! Gathers the lidars' scans into update cycles: one [`crate::update`] per cycle with every
//! lidar's scan, as the robot's two lidars scan at the same rate. The `local_maps` node and the
//! bag replay both group scans with this, so a replay updates the maps exactly when the node
//! would.
//!
//! Scans pair when their stamps are within the pairing window of each other (the lidars need
//! not be synchronised: half their period pairs each scan with the nearest of the other's).
//! A cycle closes when it holds a paired scan of every lidar that is not missing (silent for
//! longer than the timeout behind the newest scan; a lidar never heard from counts as silent
//! since the first scan of any), or when a scan arrives that cannot pair with it (a lidar's
//! next scan before the others', or one beyond the window): that scan opens the next cycle. A cycle's stamp is its newest scan's and is always
//! later than the previous cycle's: scans no newer than the last update wait for the next one.

use swan_common::Time;

/// One closed cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle<T> {
    /// Lidar index and item of each scan, in arrival order.
    pub scans: Vec<(usize, T)>,
    /// The newest scan's stamp: the update's.
    pub stamp: Time,
    /// How many distinct lidars the cycle holds.
    pub lidars_seen: usize,
    /// Lidars without a scan in the cycle that are missing at its stamp (never seen, or
    /// silent for longer than the timeout).
    pub missing: Vec<usize>,
}

/// The scan grouping state of one set of lidars.
#[derive(Debug, Clone)]
pub struct ScanCycle<T> {
    timeout_s: f64,
    window_s: f64,
    /// Per lidar: the newest stamp seen.
    last_stamp: Vec<Option<Time>>,
    cycle: Vec<(usize, Time, T)>,
    last_update: Option<Time>,
    /// The first stamp of any lidar: how long a lidar never heard from has been silent.
    first_stamp: Option<Time>,
}

impl<T> ScanCycle<T> {
    /// `lidars` lidars whose scans pair within `pair_window_s`; one silent for more than
    /// `scan_timeout_s` (behind the newest scan of any lidar) no longer holds the others'
    /// cycles back.
    pub fn new(lidars: usize, scan_timeout_s: f64, pair_window_s: f64) -> Self {
        Self {
            timeout_s: scan_timeout_s,
            window_s: pair_window_s,
            last_stamp: vec![None; lidars],
            cycle: Vec::new(),
            last_update: None,
            first_stamp: None,
        }
    }

    pub fn lidars(&self) -> usize {
        self.last_stamp.len()
    }

    /// Adds lidar `lidar`'s scan stamped `stamp`; returns the cycles it closed (none, one, or
    /// two: the one before it and, with a single lidar, its own). An index beyond the lidars
    /// is ignored (the caller's lidar table is the source of indices).
    pub fn add(&mut self, lidar: usize, stamp: Time, item: T) -> Vec<Cycle<T>> {
        let mut done = Vec::new();
        if lidar >= self.last_stamp.len() {
            return done;
        }
        let pairs = |t: Time| (stamp.secs_since(t)).abs() <= self.window_s;
        let newest_open = self.cycle.iter().map(|(_, t, _)| *t).max();
        let unpaired = newest_open.is_some_and(|n| !pairs(n));
        let repeat = self.cycle.iter().any(|(l, t, _)| *l == lidar && pairs(*t));
        if (unpaired || repeat) && self.cycle_is_new() {
            done.extend(self.close());
        }
        if self.last_stamp[lidar].is_none_or(|t| stamp > t) {
            self.last_stamp[lidar] = Some(stamp);
        }
        if self.first_stamp.is_none_or(|t| stamp < t) {
            self.first_stamp = Some(stamp);
        }
        self.cycle.push((lidar, stamp, item));
        let newest = self
            .last_stamp
            .iter()
            .flatten()
            .copied()
            .max()
            .unwrap_or(stamp);
        // Older scans held in the cycle (no newer than the last update) go with it but do not
        // stand in for a lidar's scan of this stamp.
        let window = self.window_s;
        let complete = (0..self.last_stamp.len()).all(|l| {
            self.cycle
                .iter()
                .any(|(c, t, _)| *c == l && stamp.secs_since(*t).abs() <= window)
                || self.silent_at(l, newest)
        });
        if complete && self.cycle_is_new() {
            done.extend(self.close());
        }
        done
    }

    /// Whether lidar `l` has been silent for longer than the timeout at `at`.
    fn silent_at(&self, l: usize, at: Time) -> bool {
        match self.last_stamp[l].or(self.first_stamp) {
            Some(t) => at.secs_since(t) > self.timeout_s,
            None => true,
        }
    }

    /// Whether the cycle's newest scan is later than the last update.
    fn cycle_is_new(&self) -> bool {
        let newest = self.cycle.iter().map(|(_, t, _)| *t).max();
        match (newest, self.last_update) {
            (Some(n), Some(last)) => n > last,
            (Some(_), None) => true,
            (None, _) => false,
        }
    }

    fn close(&mut self) -> Option<Cycle<T>> {
        let cycle = std::mem::take(&mut self.cycle);
        let stamp = cycle.iter().map(|(_, t, _)| *t).max()?;
        self.last_update = Some(stamp);
        let mut seen: Vec<usize> = cycle.iter().map(|(l, _, _)| *l).collect();
        seen.sort_unstable();
        seen.dedup();
        let missing = (0..self.last_stamp.len())
            .filter(|l| seen.binary_search(l).is_err())
            .filter(|&l| self.silent_at(l, stamp))
            .collect();
        Some(Cycle {
            scans: cycle.into_iter().map(|(l, _, item)| (l, item)).collect(),
            stamp,
            lidars_seen: seen.len(),
            missing,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    fn lidars_of<T>(c: &Cycle<T>) -> Vec<usize> {
        c.scans.iter().map(|(l, _)| *l).collect()
    }

    #[test]
    fn pairs_two_lidars_at_the_same_rate() {
        // Either lidar first; scans of the same stamp pair from the very first.
        for (a, b) in [(0, 1), (1, 0)] {
            let mut c = ScanCycle::new(2, 0.5, 0.05);
            for k in 0..5 {
                let s = t(0.1 * k as f64);
                assert!(c.add(a, s, k).is_empty());
                let done = c.add(b, s, k);
                assert_eq!(done.len(), 1);
                assert_eq!(lidars_of(&done[0]), vec![a, b]);
                assert_eq!(done[0].stamp, s);
                assert_eq!(done[0].lidars_seen, 2);
                assert!(done[0].missing.is_empty());
            }
        }
    }

    #[test]
    fn a_second_scan_of_one_lidar_closes_the_cycle_before_it() {
        // A pair, then lidar 0 twice in a row (lidar 1 dropped a scan).
        let mut c2 = ScanCycle::new(2, 0.5, 0.05);
        assert!(c2.add(0, t(0.0), "f0").is_empty());
        assert_eq!(c2.add(1, t(0.0), "r0").len(), 1);
        assert!(c2.add(0, t(0.1), "f1").is_empty());
        let done = c2.add(0, t(0.2), "f2");
        assert_eq!(done.len(), 1);
        assert_eq!(done[0].scans, vec![(0, "f1")]);
        assert_eq!(done[0].lidars_seen, 1);
        // Lidar 1 was seen 0.1 s before: late, not missing.
        assert!(done[0].missing.is_empty());
    }

    #[test]
    fn a_silent_lidar_stops_holding_the_cycle_back() {
        let mut c = ScanCycle::new(2, 0.5, 0.05);
        assert!(c.add(0, t(0.0), 0).is_empty());
        assert_eq!(c.add(1, t(0.0), 0).len(), 1);
        // Lidar 1 goes silent: lidar 0 alone closes cycles through its own repeats, and once
        // lidar 1 is older than the timeout each scan closes its own cycle, naming it missing.
        let mut closed = Vec::new();
        for k in 1..=10 {
            closed.extend(c.add(0, t(0.1 * k as f64), k));
        }
        let last = closed.last().expect("cycles");
        assert_eq!(last.scans, vec![(0, 10)]);
        assert_eq!(last.missing, vec![1]);
        assert!(closed.iter().all(|c| c.lidars_seen == 1));
        // It comes back with a scan of a stamp already updated (lidar 0's came first and,
        // lidar 1 being missing, made its own cycle): that scan goes with the next cycle, which
        // waits for lidar 1's next scan, and from then on they pair again.
        assert_eq!(c.add(0, t(1.1), 11).len(), 1);
        assert!(c.add(1, t(1.1), 11).is_empty());
        assert!(c.add(0, t(1.2), 12).is_empty());
        let done = c.add(1, t(1.2), 12);
        assert_eq!(done.len(), 1);
        assert_eq!(done[0].scans, vec![(1, 11), (0, 12), (1, 12)]);
        assert_eq!(done[0].stamp, t(1.2));
        assert!(c.add(0, t(1.3), 13).is_empty());
        let done = c.add(1, t(1.3), 13);
        assert_eq!(done[0].scans, vec![(0, 13), (1, 13)]);
    }

    #[test]
    fn unsynchronised_lidars_pair_each_scan_with_the_nearest() {
        // Lidar 1 scans 70 ms after lidar 0: each pairs with lidar 0's next scan (30 ms).
        let mut c = ScanCycle::new(2, 0.5, 0.05);
        assert!(c.add(0, t(0.0), 0).is_empty());
        let first = c.add(1, t(0.07), 0);
        assert_eq!(
            first.len(),
            1,
            "beyond the window: lidar 0's first scan alone"
        );
        assert_eq!(first[0].scans, vec![(0, 0)]);
        for k in 1..5 {
            let done = c.add(0, t(0.1 * k as f64), k);
            assert_eq!(done.len(), 1);
            assert_eq!(done[0].scans, vec![(1, k - 1), (0, k)]);
            assert!(c.add(1, t(0.1 * k as f64 + 0.07), k).is_empty());
        }
    }

    #[test]
    fn a_lidar_never_heard_from_is_waited_for_only_up_to_the_timeout() {
        let mut c = ScanCycle::new(1, 0.5, 0.05);
        let done = c.add(0, t(0.0), ());
        assert_eq!(done.len(), 1, "one lidar: every scan is a cycle");
        let mut two = ScanCycle::new(2, 0.5, 0.05);
        assert!(
            two.add(0, t(0.0), 0).is_empty(),
            "lidar 1 may come with the same stamp"
        );
        // Repeats close the cycle before them (lidar 1 not yet missing) ...
        let mut closed = Vec::new();
        for k in 1..=7 {
            closed.extend(two.add(0, t(0.1 * k as f64), k));
        }
        assert!(closed[0].missing.is_empty() && closed[0].scans == vec![(0, 0)]);
        // ... until it has been silent for the timeout since the first scan: then each scan is
        // a cycle of its own, naming it missing.
        let last = closed.last().expect("cycles");
        assert_eq!(last.scans, vec![(0, 7)]);
        assert_eq!(last.missing, vec![1]);
    }

    #[test]
    fn old_scans_wait_for_a_newer_cycle_and_bad_indices_are_ignored() {
        let mut c = ScanCycle::new(2, 0.5, 0.05);
        c.add(0, t(1.0), 'a');
        assert_eq!(c.add(1, t(1.0), 'b').len(), 1);
        // Both no newer than the last update: held, not an update stepping back in time.
        assert!(c.add(0, t(0.5), 'c').is_empty());
        assert!(c.add(1, t(0.5), 'd').is_empty());
        // The held pair goes with the next cycle, which still needs lidar 1's scan of 1.1 s.
        assert!(c.add(0, t(1.1), 'e').is_empty());
        let done = c.add(1, t(1.1), 'f');
        assert_eq!(done.len(), 1);
        assert_eq!(done[0].stamp, t(1.1));
        assert_eq!(lidars_of(&done[0]), vec![0, 1, 0, 1]);
        assert!(c.add(7, t(2.0), 'x').is_empty());
        assert_eq!(c.lidars(), 2);
    }
}

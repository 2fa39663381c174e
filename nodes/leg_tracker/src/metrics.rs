//! Tracking quality against ground truth: CLEAR-MOT (Bernardin and Stiefelhagen 2008) with
//! precision, recall, identity switches and velocity error, split by distance from the robot.
//!
//! Per frame, ground truth and hypotheses are matched within `match_threshold_m`: a pair
//! matched in the previous frame is kept while it stays within the threshold (the CLEAR-MOT
//! rule, so that an identity switch is counted when it happens and not on every frame),
//! the rest by minimum total distance (Hungarian). Ground-truth people the sensors cannot
//! see (occluded, out of range) may be flagged `visible: false`: they are not counted as
//! misses, and a hypothesis on one is neither a match nor a false positive.
//!
//! A match and a miss belong to the region of the ground-truth person, a false positive to
//! the region of the hypothesis.

use crate::hungarian;
use serde::Serialize;
use std::collections::HashMap;
use swan_common::DVec2;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthPerson {
    pub id: u64,
    pub position_m: DVec2,
    pub velocity_mps: DVec2,
    pub visible: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hypothesis {
    pub id: u64,
    pub position_m: DVec2,
    pub velocity_mps: DVec2,
    /// Age of the track, seconds (velocity error is scored only for old enough tracks).
    pub age_s: f64,
}

/// One evaluation instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub time_s: f64,
    /// Robot position in the same frame as the people.
    pub robot_m: DVec2,
    pub truth: Vec<TruthPerson>,
    pub hypotheses: Vec<Hypothesis>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
struct Counts {
    truth: u64,
    matches: u64,
    misses: u64,
    false_positives: u64,
    id_switches: u64,
    distance_sum_m: f64,
    velocity_error_sum_mps: f64,
    velocity_samples: u64,
}

/// Metrics of one region.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RegionMetrics {
    /// `1 - (misses + false positives + identity switches) / ground truth`.
    pub mota: f64,
    /// Mean distance of matched pairs, metres.
    pub motp_m: f64,
    pub precision: f64,
    pub recall: f64,
    pub id_switches: u64,
    pub id_switches_per_min: f64,
    /// Mean velocity error of matches whose track is older than the minimum age, m/s.
    pub velocity_error_mps: f64,
    pub velocity_samples: u64,
    pub truth: u64,
    pub matches: u64,
    pub misses: u64,
    pub false_positives: u64,
}

/// Metrics within the near range, beyond it, and everywhere.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MotSummary {
    pub near: RegionMetrics,
    pub far: RegionMetrics,
    pub all: RegionMetrics,
    pub duration_s: f64,
    pub frames: u64,
}

/// Accumulates frames into CLEAR-MOT counts.
#[derive(Clone, Debug)]
pub struct MotAccumulator {
    pub match_threshold_m: f64,
    pub near_range_m: f64,
    pub min_velocity_age_s: f64,
    current: HashMap<u64, u64>,
    last_hyp_of_truth: HashMap<u64, u64>,
    near: Counts,
    far: Counts,
    first_time_s: Option<f64>,
    last_time_s: f64,
    frames: u64,
}

const FORBIDDEN: f64 = 1e9;

impl MotAccumulator {
    pub fn new(match_threshold_m: f64, near_range_m: f64, min_velocity_age_s: f64) -> Self {
        Self {
            match_threshold_m,
            near_range_m,
            min_velocity_age_s,
            current: HashMap::new(),
            last_hyp_of_truth: HashMap::new(),
            near: Counts::default(),
            far: Counts::default(),
            first_time_s: None,
            last_time_s: 0.0,
            frames: 0,
        }
    }

    /// The paper-style defaults: 0.5 m match, 5 m near range, velocity after 1 s.
    pub fn standard() -> Self {
        Self::new(0.5, 5.0, 1.0)
    }

    pub fn add_frame(&mut self, f: &Frame) {
        self.frames += 1;
        self.first_time_s.get_or_insert(f.time_s);
        self.last_time_s = f.time_s;
        let thr = self.match_threshold_m;
        let nt = f.truth.len();
        let nh = f.hypotheses.len();
        let mut truth_match: Vec<Option<usize>> = vec![None; nt];
        let mut hyp_taken = vec![false; nh];
        // Keep last frame's correspondences that are still valid.
        let hyp_index: HashMap<u64, usize> = f
            .hypotheses
            .iter()
            .enumerate()
            .map(|(j, h)| (h.id, j))
            .collect();
        for (i, t) in f.truth.iter().enumerate() {
            if let Some(j) = self.current.get(&t.id).and_then(|h| hyp_index.get(h))
                && !hyp_taken[*j]
                && t.position_m.distance(f.hypotheses[*j].position_m) <= thr
            {
                truth_match[i] = Some(*j);
                hyp_taken[*j] = true;
            }
        }
        let free_t: Vec<usize> = (0..nt).filter(|&i| truth_match[i].is_none()).collect();
        let free_h: Vec<usize> = (0..nh).filter(|&j| !hyp_taken[j]).collect();
        let mut cost = vec![FORBIDDEN; free_t.len() * free_h.len()];
        for (a, &i) in free_t.iter().enumerate() {
            for (b, &j) in free_h.iter().enumerate() {
                let d = f.truth[i].position_m.distance(f.hypotheses[j].position_m);
                if d <= thr {
                    cost[a * free_h.len() + b] = d;
                }
            }
        }
        let asg = hungarian::assign(&cost, free_t.len(), free_h.len(), FORBIDDEN);
        for (a, b) in asg.iter().enumerate() {
            if let Some(b) = *b
                && cost[a * free_h.len() + b] < FORBIDDEN
            {
                truth_match[free_t[a]] = Some(free_h[b]);
                hyp_taken[free_h[b]] = true;
            }
        }

        let mut next = HashMap::new();
        for (i, t) in f.truth.iter().enumerate() {
            let near = t.position_m.distance(f.robot_m) <= self.near_range_m;
            let c = if near { &mut self.near } else { &mut self.far };
            match truth_match[i] {
                Some(j) => {
                    let h = &f.hypotheses[j];
                    next.insert(t.id, h.id);
                    if !t.visible {
                        // Invisible people are "don't care": a track on one is tolerated.
                        continue;
                    }
                    c.truth += 1;
                    c.matches += 1;
                    c.distance_sum_m += t.position_m.distance(h.position_m);
                    if let Some(prev) = self.last_hyp_of_truth.insert(t.id, h.id)
                        && prev != h.id
                    {
                        c.id_switches += 1;
                    }
                    if h.age_s >= self.min_velocity_age_s {
                        c.velocity_error_sum_mps += (h.velocity_mps - t.velocity_mps).length();
                        c.velocity_samples += 1;
                    }
                }
                None => {
                    if t.visible {
                        c.truth += 1;
                        c.misses += 1;
                    }
                }
            }
        }
        for (j, h) in f.hypotheses.iter().enumerate() {
            if !hyp_taken[j] {
                let near = h.position_m.distance(f.robot_m) <= self.near_range_m;
                let c = if near { &mut self.near } else { &mut self.far };
                c.false_positives += 1;
            }
        }
        self.current = next;
    }

    pub fn summary(&self) -> MotSummary {
        let duration_s = self
            .first_time_s
            .map_or(0.0, |t0| (self.last_time_s - t0).max(0.0));
        let mut all = self.near.clone();
        let f = &self.far;
        all.truth += f.truth;
        all.matches += f.matches;
        all.misses += f.misses;
        all.false_positives += f.false_positives;
        all.id_switches += f.id_switches;
        all.distance_sum_m += f.distance_sum_m;
        all.velocity_error_sum_mps += f.velocity_error_sum_mps;
        all.velocity_samples += f.velocity_samples;
        MotSummary {
            near: region(&self.near, duration_s),
            far: region(&self.far, duration_s),
            all: region(&all, duration_s),
            duration_s,
            frames: self.frames,
        }
    }
}

fn region(c: &Counts, duration_s: f64) -> RegionMetrics {
    let ratio = |a: f64, b: u64| if b > 0 { a / b as f64 } else { 0.0 };
    RegionMetrics {
        mota: if c.truth > 0 {
            1.0 - (c.misses + c.false_positives + c.id_switches) as f64 / c.truth as f64
        } else {
            0.0
        },
        motp_m: ratio(c.distance_sum_m, c.matches),
        precision: ratio(c.matches as f64, c.matches + c.false_positives),
        recall: ratio(c.matches as f64, c.truth),
        id_switches: c.id_switches,
        id_switches_per_min: if duration_s > 0.0 {
            c.id_switches as f64 * 60.0 / duration_s
        } else {
            0.0
        },
        velocity_error_mps: ratio(c.velocity_error_sum_mps, c.velocity_samples),
        velocity_samples: c.velocity_samples,
        truth: c.truth,
        matches: c.matches,
        misses: c.misses,
        false_positives: c.false_positives,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gt(id: u64, x: f64, y: f64) -> TruthPerson {
        TruthPerson {
            id,
            position_m: DVec2::new(x, y),
            velocity_mps: DVec2::new(1.0, 0.0),
            visible: true,
        }
    }
    fn hyp(id: u64, x: f64, y: f64) -> Hypothesis {
        Hypothesis {
            id,
            position_m: DVec2::new(x, y),
            velocity_mps: DVec2::new(1.2, 0.0),
            age_s: 2.0,
        }
    }
    fn frame(t: f64, truth: Vec<TruthPerson>, hypotheses: Vec<Hypothesis>) -> Frame {
        Frame {
            time_s: t,
            robot_m: DVec2::ZERO,
            truth,
            hypotheses,
        }
    }

    #[test]
    fn perfect_tracking_scores_one() {
        let mut m = MotAccumulator::standard();
        for k in 0..10 {
            let x = 1.0 + 0.1 * k as f64;
            m.add_frame(&frame(
                k as f64 * 0.1,
                vec![gt(1, x, 0.0)],
                vec![hyp(7, x + 0.1, 0.0)],
            ));
        }
        let s = m.summary().near;
        assert_eq!(s.mota, 1.0);
        assert!((s.motp_m - 0.1).abs() < 1e-9);
        assert_eq!((s.precision, s.recall), (1.0, 1.0));
        assert!((s.velocity_error_mps - 0.2).abs() < 1e-9);
    }

    #[test]
    fn hand_counted_misses_false_positives_and_a_switch() {
        let mut m = MotAccumulator::standard();
        // Frame 0: GT 1 matched by hyp 10; GT 2 missed; hyp 11 is far from anyone.
        m.add_frame(&frame(
            0.0,
            vec![gt(1, 1.0, 0.0), gt(2, 3.0, 0.0)],
            vec![hyp(10, 1.1, 0.0), hyp(11, 2.0, 2.0)],
        ));
        // Frame 1: GT 1 now matched by hyp 12 only (switch); GT 2 matched by hyp 13.
        m.add_frame(&frame(
            60.0,
            vec![gt(1, 1.0, 0.0), gt(2, 3.0, 0.0)],
            vec![hyp(12, 1.0, 0.1), hyp(13, 3.0, 0.2)],
        ));
        // Frame 2: hyp 10 reappears closer to GT 1 but the kept match (12) wins: no switch.
        m.add_frame(&frame(
            120.0,
            vec![gt(1, 1.0, 0.0)],
            vec![hyp(12, 1.0, 0.3), hyp(10, 1.0, 0.0)],
        ));
        let s = m.summary().near;
        assert_eq!(s.truth, 5);
        assert_eq!(s.matches, 4);
        assert_eq!(s.misses, 1);
        assert_eq!(s.false_positives, 2);
        assert_eq!(s.id_switches, 1);
        assert!((s.mota - (1.0 - 4.0 / 5.0)).abs() < 1e-12);
        assert!((s.id_switches_per_min - 0.5).abs() < 1e-12);
        assert!((s.precision - 4.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn regions_and_invisible_people() {
        let mut m = MotAccumulator::standard();
        let mut hidden = gt(3, 2.0, 0.0);
        hidden.visible = false;
        m.add_frame(&frame(
            0.0,
            vec![gt(1, 8.0, 0.0), hidden],
            vec![hyp(1, 8.1, 0.0), hyp(2, 2.0, 0.1), hyp(5, 0.0, 1.0)],
        ));
        let s = m.summary();
        assert_eq!(s.far.matches, 1);
        assert_eq!(s.near.truth, 0, "invisible GT is not counted");
        assert_eq!(s.near.false_positives, 1, "only the unmatched hyp at 1 m");
        assert_eq!(s.all.false_positives, 1);
    }
}

//! The tracker against hand labels on recorded scans: what `swan perception eval` reports.
//!
//! The scans go through the node object the robot runs ([`LegTrackerNode`]), one at a time in
//! stamp order, as they would arrive. On each labelled scan the confirmed people are compared
//! with the labelled people (CLEAR-MOT, [`MotAccumulator`], 0.5 m by default) and the leg
//! clusters the classifier accepted with the labelled legs; unlabelled scans only advance the
//! tracker. Labels are in the lidar's frame, as annotation tools give them.
//!
//! Labels of legs (the `leg_tracker` package's format: the leg clusters of each person) become
//! people by pairing legs closer than a stride; labels without identities get them by chaining
//! people from one labelled scan to the next, so that identity switches are only meaningful
//! where the labels are tracks (people with ids).

use serde::Serialize;
use swan_common::{DVec2, OdometryReading, Pose2, Scan, TfError, Time, Transforms};

use crate::hungarian;
use crate::metrics::{Frame, Hypothesis, MotAccumulator, RegionMetrics, TruthPerson};
use crate::{LegTrackerNode, LegTrackerNodeParams, ModelError};

/// One labelled person, in the lidar frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LabelledPerson {
    /// Track identity where the labels have one.
    pub id: Option<u64>,
    pub position_m: DVec2,
}

/// What a person marked in one scan (lidar frame). An empty label is a scan in which nobody
/// is visible; it scores every reported person as false.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ScanLabels {
    /// Labelled leg positions, where the labels are legs (empty otherwise).
    pub legs_m: Vec<DVec2>,
    pub people: Vec<LabelledPerson>,
}

impl ScanLabels {
    /// Labels of legs: people are legs paired closer than `max_pair_m` (nearest pairs first),
    /// at the pair's midpoint; a leg left alone is a person whose other leg is hidden.
    pub fn from_legs(legs_m: Vec<DVec2>, max_pair_m: f64) -> Self {
        let people = people_from_legs(&legs_m, max_pair_m)
            .into_iter()
            .map(|position_m| LabelledPerson {
                id: None,
                position_m,
            })
            .collect();
        Self { legs_m, people }
    }
}

/// People from leg positions: greedy nearest pairs within `max_pair_m`.
pub fn people_from_legs(legs: &[DVec2], max_pair_m: f64) -> Vec<DVec2> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for i in 0..legs.len() {
        for j in i + 1..legs.len() {
            let d = legs[i].distance(legs[j]);
            if d <= max_pair_m {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut used = vec![false; legs.len()];
    let mut people = Vec::new();
    for (_, i, j) in pairs {
        if !used[i] && !used[j] {
            used[i] = true;
            used[j] = true;
            people.push((legs[i] + legs[j]) * 0.5);
        }
    }
    people.extend(
        legs.iter()
            .zip(&used)
            .filter(|(_, u)| !**u)
            .map(|(l, _)| *l),
    );
    people
}

/// How the evaluation scores.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PerceptionEvalParams {
    /// A reported person within this distance of a labelled one is a match, metres.
    pub match_threshold_m: f64,
    /// An accepted leg cluster within this distance of a labelled leg is a match, metres.
    pub leg_match_m: f64,
    /// Legs closer than this are one person's, metres.
    pub max_leg_pair_m: f64,
    /// Labels without ids: a person within this distance of one in the previous labelled scan
    /// is the same person, metres.
    pub id_gate_m: f64,
    /// Pose of the lidar in the robot's base frame (identity: the lidar is the base).
    pub mount: Pose2,
    /// Scans before this time since the first one advance the tracker but are not scored
    /// (tracks need a few scans to be confirmed), seconds.
    pub warmup_s: f64,
}

impl Default for PerceptionEvalParams {
    fn default() -> Self {
        Self {
            match_threshold_m: 0.5,
            leg_match_m: 0.25,
            max_leg_pair_m: 0.8,
            id_gate_m: 1.0,
            mount: Pose2::IDENTITY,
            warmup_s: 0.0,
        }
    }
}

/// Leg-level counts over the labelled scans: the classifier and static filter, before pairing
/// and tracking.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LegCounts {
    pub truth: u64,
    pub detected: u64,
    pub matched: u64,
    pub recall: f64,
    pub precision: f64,
    /// Accepted leg clusters that match no labelled leg, per scored scan.
    pub false_per_scan: f64,
}

/// Where each scored scan put its people, for pictures (odom frame).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Positions {
    pub truth_m: Vec<DVec2>,
    pub matched_m: Vec<DVec2>,
    pub false_m: Vec<DVec2>,
    pub missed_m: Vec<DVec2>,
}

/// What the evaluation found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PerceptionReport {
    /// Scans given to the tracker.
    pub scans: u64,
    /// Scans the tracker used (the others were refused: see the tracker's statistics).
    pub scans_used: u64,
    /// Labelled scans that were scored.
    pub scored_scans: u64,
    /// Labelled people over the scored scans.
    pub truth_people: u64,
    pub matched_people: u64,
    pub missed_people: u64,
    pub false_people: u64,
    pub recall: f64,
    pub precision: f64,
    pub false_people_per_scan: f64,
    /// CLEAR-MOT over the scored scans (identity switches only mean something where the
    /// labels carry ids).
    pub mot: RegionMetrics,
    pub labels_have_ids: bool,
    pub legs: LegCounts,
    /// The tracker core's counters at the end, one `key=n` line.
    pub tracker_stats: String,
    #[serde(skip)]
    pub positions: Positions,
}

/// A single fixed mount, for the node's tf lookup.
struct Mount {
    base: String,
    frame: String,
    pose: Pose2,
}

impl Transforms for Mount {
    fn lookup(&self, target: &str, source: &str, _t: Time) -> Result<Pose2, TfError> {
        if target == self.base && source == self.frame {
            Ok(self.pose)
        } else {
            Err(TfError::NoChain {
                from: source.into(),
                to: target.into(),
                known: format!("{}, {}", self.base, self.frame),
            })
        }
    }
}

/// Runs labelled scans through the tracker and scores them.
#[derive(Debug)]
pub struct PerceptionEval {
    p: PerceptionEvalParams,
    node: LegTrackerNode,
    acc: MotAccumulator,
    legs: LegCounts,
    positions: Positions,
    report: PerceptionReport,
    /// The caller gave odometry; without any, the robot is taken to stand still.
    has_odom: bool,
    stationary_until: Option<Time>,
    first_stamp: Option<Time>,
    previous_truth: Vec<(u64, DVec2)>,
    next_truth_id: u64,
}

impl PerceptionEval {
    pub fn new(node: LegTrackerNodeParams, p: PerceptionEvalParams) -> Result<Self, ModelError> {
        let acc = MotAccumulator::new(p.match_threshold_m, f64::INFINITY, 1.0);
        Ok(Self {
            p,
            node: LegTrackerNode::new(node)?,
            acc,
            legs: LegCounts::default(),
            positions: Positions::default(),
            report: PerceptionReport::default(),
            has_odom: false,
            stationary_until: None,
            first_stamp: None,
            previous_truth: Vec::new(),
            next_truth_id: 1_000_000,
        })
    }

    /// Recorded odometry (`odom <- base`); once any is given the robot is no longer assumed to
    /// stand still.
    pub fn on_odom(&mut self, o: &OdometryReading) {
        let base = self.node.params().base_frame.clone();
        let odom = self.node.params().tracker.odom_frame_id.clone();
        let reading = OdometryReading {
            frame_id: odom,
            child_frame_id: base,
            ..o.clone()
        };
        self.has_odom = true;
        self.node.on_odom(o.stamp, &reading);
    }

    /// The robot's pose at `t` from the odometry the tracker holds (identity standing still).
    fn robot_pose(&self, t: Time) -> Pose2 {
        let p = &self.node.params().tracker;
        self.node
            .state()
            .base_pose_at(t, p.input.max_odom_extrapolation_s)
            .unwrap_or(Pose2::IDENTITY)
    }

    /// Without recorded odometry: an identity pose covering the scan's beams.
    fn stand_still(&mut self, scan: &Scan) {
        if self.has_odom {
            return;
        }
        let base = self.node.params().base_frame.clone();
        let frame = self.node.params().tracker.odom_frame_id.clone();
        let still = |stamp| OdometryReading {
            stamp,
            frame_id: frame.clone(),
            child_frame_id: base.clone(),
            pose: Pose2::IDENTITY,
            velocity_mps: DVec2::ZERO,
            yaw_rate_radps: 0.0,
        };
        let duration_s = (scan.time_increment_s.max(0.0) * scan.ranges_m.len() as f64)
            .max(scan.scan_time_s.max(0.0))
            .min(1.0);
        let end = scan.stamp + (duration_s + 0.01);
        if self.stationary_until.is_none() {
            self.node.on_odom(scan.stamp, &still(scan.stamp + -1.0));
        }
        if self.stationary_until.is_none_or(|u| end > u) {
            self.node.on_odom(scan.stamp, &still(end));
            self.stationary_until = Some(end);
        }
    }

    /// One scan, with its labels if it has any.
    pub fn on_scan(&mut self, scan: &Scan, labels: Option<&ScanLabels>) {
        self.report.scans += 1;
        self.stand_still(scan);
        let mount = Mount {
            base: self.node.params().base_frame.clone(),
            frame: scan.frame_id.clone(),
            pose: self.p.mount,
        };
        let Some(out) = self.node.on_scan(scan.stamp, scan, &mount) else {
            return;
        };
        self.report.scans_used += 1;
        let t0 = *self.first_stamp.get_or_insert(scan.stamp);
        let Some(labels) = labels else { return };
        if scan.stamp.secs_since(t0) < self.p.warmup_s {
            return;
        }
        self.report.scored_scans += 1;
        let lidar_in_odom = self.robot_pose(scan.stamp).compose(&self.p.mount);
        let truth = self.truth_with_ids(labels, &lidar_in_odom);
        let hypotheses: Vec<Hypothesis> = out
            .people
            .iter()
            .map(|person| Hypothesis {
                id: person.id,
                position_m: person.position_m,
                velocity_mps: person.velocity_mps,
                age_s: out
                    .tracks
                    .iter()
                    .find(|t| t.id == person.id)
                    .map_or(0.0, |t| t.age_s),
            })
            .collect();
        self.score_people(&truth, &hypotheses);
        self.acc.add_frame(&Frame {
            time_s: scan.stamp.as_secs_f64(),
            robot_m: lidar_in_odom.position(),
            truth,
            hypotheses,
        });
        let legs_odom: Vec<DVec2> = labels
            .legs_m
            .iter()
            .map(|l| lidar_in_odom.transform_point(*l))
            .collect();
        let detected: Vec<DVec2> = out
            .legs
            .iter()
            .filter(|l| l.is_leg)
            .map(|l| l.position_m)
            .collect();
        if !labels.legs_m.is_empty() || labels.people.is_empty() {
            let matched = match_count(&legs_odom, &detected, self.p.leg_match_m);
            self.legs.truth += legs_odom.len() as u64;
            self.legs.detected += detected.len() as u64;
            self.legs.matched += matched;
        }
    }

    fn truth_with_ids(&mut self, labels: &ScanLabels, lidar_in_odom: &Pose2) -> Vec<TruthPerson> {
        let positions: Vec<DVec2> = labels
            .people
            .iter()
            .map(|p| lidar_in_odom.transform_point(p.position_m))
            .collect();
        let ids: Vec<u64> = if labels.people.iter().all(|p| p.id.is_some()) {
            self.report.labels_have_ids = !labels.people.is_empty() || self.report.labels_have_ids;
            labels.people.iter().filter_map(|p| p.id).collect()
        } else {
            let prev: Vec<DVec2> = self.previous_truth.iter().map(|(_, p)| *p).collect();
            let pairs = nearest_pairs(&positions, &prev, self.p.id_gate_m);
            pairs
                .iter()
                .map(|m| match m {
                    Some(j) => self.previous_truth[*j].0,
                    None => {
                        self.next_truth_id += 1;
                        self.next_truth_id
                    }
                })
                .collect()
        };
        self.previous_truth = ids.iter().copied().zip(positions.iter().copied()).collect();
        ids.iter()
            .zip(&positions)
            .map(|(&id, &position_m)| TruthPerson {
                id,
                position_m,
                velocity_mps: DVec2::ZERO,
                visible: true,
            })
            .collect()
    }

    /// Per-scan matching at the threshold, for counts and pictures (independent of the
    /// accumulator's identity bookkeeping, so a scan's figures are its own).
    fn score_people(&mut self, truth: &[TruthPerson], hyps: &[Hypothesis]) {
        let t: Vec<DVec2> = truth.iter().map(|p| p.position_m).collect();
        let h: Vec<DVec2> = hyps.iter().map(|p| p.position_m).collect();
        let of_truth = nearest_pairs(&t, &h, self.p.match_threshold_m);
        let mut taken = vec![false; h.len()];
        for (i, m) in of_truth.iter().enumerate() {
            self.positions.truth_m.push(t[i]);
            match m {
                Some(j) => {
                    taken[*j] = true;
                    self.report.matched_people += 1;
                    self.positions.matched_m.push(h[*j]);
                }
                None => {
                    self.report.missed_people += 1;
                    self.positions.missed_m.push(t[i]);
                }
            }
        }
        for (j, hj) in h.iter().enumerate() {
            if !taken[j] {
                self.report.false_people += 1;
                self.positions.false_m.push(*hj);
            }
        }
        self.report.truth_people += t.len() as u64;
    }

    /// The figures so far.
    pub fn report(&self) -> PerceptionReport {
        let mut r = self.report.clone();
        let ratio = |a: u64, b: u64| if b > 0 { a as f64 / b as f64 } else { f64::NAN };
        r.recall = ratio(r.matched_people, r.truth_people);
        r.precision = ratio(r.matched_people, r.matched_people + r.false_people);
        r.false_people_per_scan = ratio(r.false_people, r.scored_scans);
        r.mot = self.acc.summary().all;
        let mut legs = self.legs.clone();
        legs.recall = ratio(legs.matched, legs.truth);
        legs.precision = ratio(legs.matched, legs.detected);
        legs.false_per_scan = ratio(legs.detected - legs.matched, r.scored_scans);
        r.legs = legs;
        r.tracker_stats = self.node.stats_line();
        r.positions = self.positions.clone();
        r
    }
}

/// One-to-one matching of `a` to `b` within `gate_m` by least total distance.
fn nearest_pairs(a: &[DVec2], b: &[DVec2], gate_m: f64) -> Vec<Option<usize>> {
    const FORBIDDEN: f64 = 1e9;
    let cost: Vec<f64> = a
        .iter()
        .flat_map(|x| {
            b.iter().map(move |y| {
                let d = x.distance(*y);
                if d <= gate_m { d } else { FORBIDDEN }
            })
        })
        .collect();
    hungarian::assign(&cost, a.len(), b.len(), FORBIDDEN)
        .into_iter()
        .enumerate()
        .map(|(i, m)| m.filter(|&j| a[i].distance(b[j]) <= gate_m))
        .collect()
}

fn match_count(a: &[DVec2], b: &[DVec2], gate_m: f64) -> u64 {
    nearest_pairs(a, b, gate_m)
        .iter()
        .filter(|m| m.is_some())
        .count() as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth;

    #[test]
    fn legs_pair_into_people_nearest_first() {
        let legs = [
            DVec2::new(1.0, 0.0),
            DVec2::new(1.2, 0.0),
            DVec2::new(3.0, 0.0),
            DVec2::new(1.9, 0.0),
        ];
        let people = people_from_legs(&legs, 0.8);
        assert_eq!(people.len(), 3);
        assert!(people[0].distance(DVec2::new(1.1, 0.0)) < 1e-9);
        assert!(people.contains(&DVec2::new(1.9, 0.0)));
        assert!(people.contains(&DVec2::new(3.0, 0.0)));
        assert!(people_from_legs(&[], 0.8).is_empty());
    }

    #[test]
    fn matching_respects_the_gate_and_one_to_one() {
        let a = [DVec2::new(0.0, 0.0), DVec2::new(0.3, 0.0)];
        let b = [DVec2::new(0.1, 0.0)];
        let m = nearest_pairs(&a, &b, 0.5);
        assert_eq!(m.iter().filter(|x| x.is_some()).count(), 1);
        assert_eq!(
            nearest_pairs(&a, &[DVec2::new(5.0, 0.0)], 0.5),
            vec![None, None]
        );
    }

    fn walker_scan(t: f64, rng: &mut rand_chacha::ChaCha8Rng) -> (Scan, [DVec2; 2]) {
        let centre = DVec2::new(3.0, -1.5 + 0.5 * t);
        let legs = synth::legs(1, centre, DVec2::Y, 6.0 * t, 0.5, 0.06);
        let world = synth::World {
            walls: vec![(DVec2::new(6.0, -6.0), DVec2::new(6.0, 6.0))],
            circles: legs.to_vec(),
        };
        let (scan, _) = synth::cast(
            &world,
            Pose2::IDENTITY,
            Pose2::IDENTITY,
            "laser",
            Time::from_secs_f64(t),
            &synth::Lidar::default(),
            rng,
        );
        (scan, [legs[0].centre_m, legs[1].centre_m])
    }

    /// A standing lidar watching a person walk across: the person is found, and an empty label
    /// scores what is reported as false.
    #[test]
    fn a_walking_person_is_scored_as_found() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let node = LegTrackerNodeParams::default();
        let mut ev = PerceptionEval::new(node, PerceptionEvalParams::default()).expect("model");
        for k in 0..60 {
            let t = k as f64 * 0.1;
            let (scan, legs) = walker_scan(t, &mut rng);
            let labels = ScanLabels::from_legs(legs.to_vec(), 0.8);
            ev.on_scan(&scan, (k >= 20).then_some(&labels));
        }
        let r = ev.report();
        assert_eq!(r.scans, 60);
        assert_eq!(r.scans_used, 60, "{}", r.tracker_stats);
        assert_eq!(r.scored_scans, 40);
        assert!(r.recall >= 0.9, "{r:?}");
        assert!(r.precision >= 0.9, "{r:?}");
        assert!(r.legs.recall >= 0.8, "{:?}", r.legs);
        assert!(!r.labels_have_ids);
        assert_eq!(r.mot.id_switches, 0);

        // The same person labelled as absent: everything reported is false.
        let (scan, _) = walker_scan(6.0, &mut rng);
        ev.on_scan(&scan, Some(&ScanLabels::default()));
        let r2 = ev.report();
        assert_eq!(r2.scored_scans, 41);
        assert_eq!(r2.false_people, r.false_people + 1);
    }
}

//! Per-run records, their aggregation per scene and method, and Wilson intervals.

use serde::{Deserialize, Serialize};
use swan_sim::sim::EpisodeMetrics;

use swan_stack::ContactRecord;

/// One run's outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub scene: String,
    pub method: String,
    pub seed: u64,
    pub metrics: EpisodeMetrics,
    /// Controller cycles that failed (planner: a failed replan; DWA: no admissible sample).
    pub planner_failures: u64,
    pub control_cycles: u64,
    /// Wall time of every controller call, seconds.
    pub planning_times_s: Vec<f64>,
    /// Wall time of the whole run, seconds.
    pub wall_s: f64,
    /// Every contact of the run, in the order they began.
    pub contacts: Vec<ContactRecord>,
    /// Policy periods in which the policy could not speak (stale or missing observation): the
    /// planner's defaults held then, as on the robot.
    pub policy_silences: u64,
}

/// A rate with its 95 % Wilson score interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    pub count: u64,
    pub of: u64,
    pub lo: f64,
    pub hi: f64,
}

/// The Wilson score interval of `k` successes in `n` trials at `z` (1.96 for 95 %).
/// `n = 0` gives the uninformative [0, 1].
pub fn wilson(k: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let n_f = n as f64;
    let p = k.min(n) as f64 / n_f;
    let z2 = z * z;
    let denom = 1.0 + z2 / n_f;
    let centre = (p + z2 / (2.0 * n_f)) / denom;
    let half = z * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

impl Rate {
    pub fn new(count: u64, of: u64) -> Self {
        let (lo, hi) = wilson(count, of, 1.96);
        Self { count, of, lo, hi }
    }
}

/// A mean with its 95 % interval (normal approximation, `1.96 s / sqrt(n)`), over `n` values.
/// NaN mean for no values; the interval is the mean itself for one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanCi {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    pub n: u64,
}

impl MeanCi {
    /// Of the finite values (NaN and infinity are left out: a metric a run did not define).
    pub fn of(values: impl Iterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                lo: f64::NAN,
                hi: f64::NAN,
                n: 0,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let half = if n > 1 {
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            1.96 * (var / n as f64).sqrt()
        } else {
            0.0
        };
        Self {
            mean,
            lo: mean - half,
            hi: mean + half,
            n: n as u64,
        }
    }
}

impl MeanCi {
    /// The interval cut to the metric's range (a fraction's normal interval can leave [0, 1]).
    pub fn within(self, min: f64, max: f64) -> Self {
        Self {
            lo: self.lo.clamp(min, max),
            hi: self.hi.clamp(min, max),
            ..self
        }
    }
}

/// The standard social-navigation metrics of one scene and method (HuNavSim, SEAN, arena-bench
/// names), each over the runs that define it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SocialSummary {
    /// Straight line over path travelled, complete runs.
    pub path_efficiency: MeanCi,
    /// Turning beyond what the task needs per metre, rad/m, runs that moved.
    pub path_irregularity_radpm: MeanCi,
    /// Each run's smallest distance to people, metres, runs that saw someone.
    pub min_person_distance_m: MeanCi,
    /// Fraction of the run's time with someone within the intimate distance.
    pub intimate_time_fraction: MeanCi,
    /// Fraction of the run's time with someone within the personal distance.
    pub personal_time_fraction: MeanCi,
    /// Each run's smallest time to collision, seconds, runs in which someone approached.
    pub min_ttc_s: MeanCi,
    /// RMS jerk along the heading, m/s^3.
    pub rms_jerk_mps3: MeanCi,
    /// Time stopped, seconds.
    pub stopped_time_s: MeanCi,
    /// Runs with a freeze: stopped `freeze_after_s` or more with someone near.
    pub froze: Rate,
    /// Contacts with people that the robot drove into (its closing speed at the contact's start at
    /// least the person's) and that people walked into; contacts with walls and obstacles are
    /// the robot's and not counted here.
    pub robot_initiated_contacts: u64,
    pub person_initiated_contacts: u64,
}

/// One scene and method, aggregated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scene: String,
    pub method: String,
    pub runs: u64,
    pub complete: Rate,
    /// Mean time of complete runs, seconds (NaN if none).
    pub mean_time_s: f64,
    /// Mean path length of complete runs, metres (NaN if none).
    pub mean_distance_m: f64,
    pub collided: Rate,
    /// Total active collision count: contact samples at 50 Hz while faster than v_safe.
    pub tcc: u64,
    /// Smallest footprint-to-body distance to any person over all runs, metres.
    pub min_person_distance_m: f64,
    /// Mean over runs of each run's smallest distance to people, metres (runs that saw
    /// nobody left out).
    pub mean_min_person_distance_m: f64,
    pub personal_intrusions: u64,
    pub intimate_intrusions: u64,
    pub planner_failures: u64,
    pub control_cycles: u64,
    pub mean_planning_ms: f64,
    pub p99_planning_ms: f64,
    pub social: SocialSummary,
}

/// The social metrics of a group of runs.
pub fn social(runs: &[&RunRecord]) -> SocialSummary {
    let m = || runs.iter().map(|r| &r.metrics);
    let person_contacts = || {
        runs.iter()
            .flat_map(|r| r.contacts.iter())
            .filter_map(|c| c.person)
    };
    let frac = |t: f64, total: f64| if total > 0.0 { t / total } else { f64::NAN };
    SocialSummary {
        path_efficiency: MeanCi::of(m().filter(|x| x.complete).map(|x| x.path_efficiency()))
            .within(0.0, 1.0),
        path_irregularity_radpm: MeanCi::of(m().map(|x| x.path_irregularity_radpm()))
            .within(0.0, f64::INFINITY),
        min_person_distance_m: MeanCi::of(m().map(|x| x.min_person_distance_m)),
        intimate_time_fraction: MeanCi::of(m().map(|x| frac(x.intimate_time_s, x.time_s)))
            .within(0.0, 1.0),
        personal_time_fraction: MeanCi::of(m().map(|x| frac(x.personal_time_s, x.time_s)))
            .within(0.0, 1.0),
        min_ttc_s: MeanCi::of(m().map(|x| x.min_ttc_s)).within(0.0, f64::INFINITY),
        rms_jerk_mps3: MeanCi::of(m().map(|x| x.rms_jerk_mps3)).within(0.0, f64::INFINITY),
        stopped_time_s: MeanCi::of(m().map(|x| x.stopped_time_s)).within(0.0, f64::INFINITY),
        froze: Rate::new(m().filter(|x| x.froze).count() as u64, runs.len() as u64),
        robot_initiated_contacts: person_contacts()
            .filter(|p| p.robot_closing_mps >= p.person_closing_mps)
            .count() as u64,
        person_initiated_contacts: person_contacts()
            .filter(|p| p.robot_closing_mps < p.person_closing_mps)
            .count() as u64,
    }
}

/// The `q` quantile (0..1) by the nearest-rank method; NaN for no data.
pub fn quantile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let rank = (q.clamp(0.0, 1.0) * values.len() as f64).ceil() as usize;
    values[rank.clamp(1, values.len()) - 1]
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0u64), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Aggregates the runs of one scene and method (the caller groups them).
pub fn summarise(scene: &str, method: &str, runs: &[&RunRecord]) -> Summary {
    let n = runs.len() as u64;
    let complete: Vec<_> = runs.iter().filter(|r| r.metrics.complete).collect();
    let mut times: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.planning_times_s.iter().map(|t| t * 1e3))
        .collect();
    let mean_planning_ms = mean(times.iter().copied());
    Summary {
        scene: scene.to_string(),
        method: method.to_string(),
        runs: n,
        complete: Rate::new(complete.len() as u64, n),
        mean_time_s: mean(complete.iter().map(|r| r.metrics.time_s)),
        mean_distance_m: mean(complete.iter().map(|r| r.metrics.distance_m)),
        collided: Rate::new(runs.iter().filter(|r| r.metrics.collided).count() as u64, n),
        tcc: runs.iter().map(|r| r.metrics.active_collisions).sum(),
        min_person_distance_m: runs
            .iter()
            .map(|r| r.metrics.min_person_distance_m)
            .fold(f64::INFINITY, f64::min),
        mean_min_person_distance_m: mean(
            runs.iter()
                .map(|r| r.metrics.min_person_distance_m)
                .filter(|d| d.is_finite()),
        ),
        personal_intrusions: runs.iter().map(|r| r.metrics.personal_intrusions).sum(),
        intimate_intrusions: runs.iter().map(|r| r.metrics.intimate_intrusions).sum(),
        planner_failures: runs.iter().map(|r| r.planner_failures).sum(),
        control_cycles: runs.iter().map(|r| r.control_cycles).sum(),
        mean_planning_ms,
        p99_planning_ms: quantile(&mut times, 0.99),
        social: social(runs),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(complete: bool, time_s: f64, dist: f64, active: u64, min_d: f64) -> RunRecord {
        RunRecord {
            scene: "s".into(),
            method: "m".into(),
            seed: 0,
            metrics: EpisodeMetrics {
                complete,
                time_s,
                distance_m: dist,
                collided: active > 0,
                active_collisions: active,
                min_person_distance_m: min_d,
                personal_intrusions: 2,
                intimate_intrusions: 1,
                ..EpisodeMetrics::default()
            },
            planner_failures: 1,
            control_cycles: 10,
            planning_times_s: vec![0.001, 0.003],
            wall_s: 0.0,
            contacts: Vec::new(),
            policy_silences: 0,
        }
    }

    #[test]
    fn wilson_known_values() {
        // 0 of 10: [0, 0.2775]; 10 of 10: [0.7225, 1]; 5 of 10: [0.2366, 0.7634].
        let (lo, hi) = wilson(0, 10, 1.96);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 1e-3, "{lo} {hi}");
        let (lo, hi) = wilson(10, 10, 1.96);
        assert!((lo - 0.7225).abs() < 1e-3 && hi == 1.0, "{lo} {hi}");
        let (lo, hi) = wilson(5, 10, 1.96);
        assert!(
            (lo - 0.2366).abs() < 1e-3 && (hi - 0.7634).abs() < 1e-3,
            "{lo} {hi}"
        );
        // 93 of 100 (the paper's ST all=1 in scene 1): [0.8625, 0.9657].
        let (lo, hi) = wilson(93, 100, 1.96);
        assert!(
            (lo - 0.8625).abs() < 1e-3 && (hi - 0.9657).abs() < 1e-3,
            "{lo} {hi}"
        );
        assert_eq!(wilson(0, 0, 1.96), (0.0, 1.0));
    }

    #[test]
    fn aggregation_of_hand_made_runs() {
        let a = run(true, 20.0, 18.0, 0, 0.5);
        let b = run(true, 30.0, 22.0, 7, -0.1);
        let c = run(false, 60.0, 5.0, 3, f64::INFINITY);
        let s = summarise("s", "m", &[&a, &b, &c]);
        assert_eq!(s.runs, 3);
        assert_eq!((s.complete.count, s.complete.of), (2, 3));
        assert!((s.mean_time_s - 25.0).abs() < 1e-12);
        assert!((s.mean_distance_m - 20.0).abs() < 1e-12);
        assert_eq!(s.collided.count, 2);
        assert_eq!(s.tcc, 10);
        assert_eq!(s.min_person_distance_m, -0.1);
        assert!((s.mean_min_person_distance_m - 0.2).abs() < 1e-12);
        assert_eq!(s.personal_intrusions, 6);
        assert_eq!(s.intimate_intrusions, 3);
        assert_eq!(s.planner_failures, 3);
        assert!((s.mean_planning_ms - 2.0).abs() < 1e-9);
        assert!((s.p99_planning_ms - 3.0).abs() < 1e-9);
    }

    #[test]
    fn no_complete_runs_give_nan_means() {
        let c = run(false, 60.0, 5.0, 0, 1.0);
        let s = summarise("s", "m", &[&c]);
        assert!(s.mean_time_s.is_nan() && s.mean_distance_m.is_nan());
        assert_eq!(s.complete.count, 0);
    }

    #[test]
    fn mean_intervals_of_known_values() {
        // 1, 2, 3: mean 2, s = 1, half width 1.96 / sqrt 3.
        let m = MeanCi::of([1.0, 2.0, 3.0].into_iter());
        assert_eq!((m.mean, m.n), (2.0, 3));
        let half = 1.96 / 3f64.sqrt();
        assert!((m.lo - (2.0 - half)).abs() < 1e-12 && (m.hi - (2.0 + half)).abs() < 1e-12);
        // Undefined values are left out; one value has no spread; none has no mean.
        let m = MeanCi::of([f64::INFINITY, 4.0, f64::NAN].into_iter());
        assert_eq!((m.mean, m.lo, m.hi, m.n), (4.0, 4.0, 4.0, 1));
        let m = MeanCi::of(std::iter::empty());
        assert!(m.mean.is_nan() && m.n == 0);
        // A fraction's interval stays in [0, 1].
        let m = MeanCi::of([0.0, 0.0, 0.9].into_iter()).within(0.0, 1.0);
        assert!(
            m.lo == 0.0 && m.hi < 1.0 && (m.mean - 0.3).abs() < 1e-12,
            "{m:?}"
        );
    }

    #[test]
    fn social_metrics_of_hand_made_runs() {
        use swan_sim::sim::ContactWith;
        use swan_stack::PersonContact;
        let mut a = run(true, 20.0, 20.0, 0, 0.5);
        a.metrics.straight_line_m = 16.0;
        a.metrics.turning_rad = 3.0;
        a.metrics.min_turning_rad = 1.0;
        a.metrics.personal_time_s = 5.0;
        a.metrics.min_ttc_s = 1.5;
        a.metrics.stopped_time_s = 2.0;
        let mut b = run(false, 60.0, 0.0, 0, f64::INFINITY);
        b.metrics.stopped_time_s = 60.0;
        b.metrics.froze = true;
        let contact = |robot_closing_mps, person_closing_mps| ContactRecord {
            with: ContactWith::Person(1),
            start_s: 1.0,
            end_s: 1.2,
            speed_at_start_mps: 0.5,
            samples: 10,
            active_samples: 0,
            person: Some(PersonContact {
                person_speed_mps: 1.0,
                bearing_deg: 0.0,
                robot_closing_mps,
                person_closing_mps,
            }),
            people_limited: false,
        };
        a.contacts = vec![contact(0.8, 0.2), contact(0.0, 1.0), contact(0.1, 0.9)];
        let s = summarise("s", "m", &[&a, &b]).social;
        // Efficiency and irregularity of the one complete (and moving) run only.
        assert_eq!((s.path_efficiency.mean, s.path_efficiency.n), (0.8, 1));
        assert_eq!(s.path_irregularity_radpm.mean, 0.1);
        assert_eq!(s.min_person_distance_m.n, 1);
        assert_eq!(s.personal_time_fraction.mean, (0.25 + 0.0) / 2.0);
        assert_eq!((s.min_ttc_s.mean, s.min_ttc_s.n), (1.5, 1));
        assert_eq!(s.stopped_time_s.mean, 31.0);
        assert_eq!((s.froze.count, s.froze.of), (1, 2));
        assert_eq!(
            (s.robot_initiated_contacts, s.person_initiated_contacts),
            (1, 2)
        );
    }

    #[test]
    fn quantile_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&mut v, 0.99), 99.0);
        assert_eq!(quantile(&mut v, 1.0), 100.0);
        assert_eq!(quantile(&mut v, 0.0), 1.0);
        assert!(quantile(&mut [], 0.5).is_nan());
    }
}

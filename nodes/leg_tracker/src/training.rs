//! Turning labelled scans into classifier training samples with exactly the pipeline the
//! tracker runs (sanitise, segment, features), so that training sees what deployment sees.
//!
//! Any source that knows which beam hit a person can feed it: the simulator's lidar labels,
//! or hand-labelled recordings from a real robot.

use crate::classifier::Sample;
use crate::input::{self, CleanScan, InputStats, OdomBuffer};
use crate::params::LegTrackerParams;
use crate::segment::{self, Cluster, Features};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use swan_common::{DVec2, Pose2, Scan};

/// What one beam hit, as the labelling source knows it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BeamLabel {
    /// No return, or a return whose origin is unknown (e.g. a synthetic mixed pixel).
    Unknown,
    /// Walls, obstacles, anything not a person.
    Static,
    /// A person's legs or clothing; the id distinguishes people.
    Person(u64),
}

/// A labelled cluster with its features.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledCluster {
    pub features: Features,
    /// Fraction of the cluster's returns that hit a person.
    pub person_fraction: f64,
    pub points: usize,
}

/// Clusters of `scan` (seen from `mount` on a robot at `robot_pose`, held still for the scan)
/// with the fraction of person beams in each. Clusters the tracker would not classify (too
/// few points, too wide, beyond detection range) are skipped, as the tracker skips them.
pub fn labelled_clusters(
    params: &LegTrackerParams,
    scan: &Scan,
    labels: &[BeamLabel],
    mount: Pose2,
    robot_pose: Pose2,
) -> Vec<LabelledCluster> {
    let mut odom = OdomBuffer::default();
    // Stamps around the scan so that the pose is found whatever its duration.
    let span = scan.time_increment_s.max(0.0) * scan.ranges_m.len() as f64 + 1.0;
    let t0 = scan.stamp + -1.0;
    let t1 = scan.stamp + span;
    if odom.push(t0, robot_pose, 1e9).is_err() || odom.push(t1, robot_pose, 1e9).is_err() {
        return Vec::new();
    }
    let mut stats = InputStats::default();
    let mut clean = CleanScan::default();
    if input::sanitise(&params.input, scan, mount, &odom, &mut stats, &mut clean).is_err() {
        return Vec::new();
    }
    let mut clusters: Vec<Cluster> = Vec::new();
    let sp = &params.segmentation;
    segment::segment(sp, &clean, &mut clusters);
    let mut out = Vec::new();
    for c in clusters {
        let pts = &clean.returns[c.start..c.end];
        if c.len() < sp.min_points
            || !pts.iter().all(|r| r.detectable)
            || pts[0].lidar_m.distance(pts[c.len() - 1].lidar_m) > sp.max_leg_width_m
        {
            continue;
        }
        let person = pts
            .iter()
            .filter(|r| matches!(labels.get(r.beam), Some(BeamLabel::Person(_))))
            .count();
        let (features, _) = segment::features(&clean, c, params.input.mixed_pixel_jump_m);
        out.push(LabelledCluster {
            features,
            person_fraction: person as f64 / c.len() as f64,
            points: c.len(),
        });
    }
    out
}

/// Training samples from labelled clusters: mostly-person clusters are positives,
/// nearly-person-free ones negatives; mixed clusters (a leg touching a wall) are left out,
/// since either label would teach the classifier something false.
pub fn samples(clusters: &[LabelledCluster]) -> Vec<Sample> {
    clusters
        .iter()
        .filter_map(|c| {
            let is_leg = if c.person_fraction >= 0.7 {
                true
            } else if c.person_fraction <= 0.1 {
                false
            } else {
                return None;
            };
            Some(Sample {
                features: c.features,
                is_leg,
                weight: 1.0,
            })
        })
        .collect()
}

/// Augments a scan with mixed pixels: at each depth edge (neighbours more than 0.3 m apart)
/// with probability `probability`, the nearer beam's footprint spills onto the far surface
/// and it reads a range in between, as real lidars do at leg and wall edges. Such beams are
/// labelled `Unknown`.
pub fn add_mixed_pixels(
    scan: &mut Scan,
    labels: &mut [BeamLabel],
    probability: f64,
    rng: &mut ChaCha8Rng,
) {
    if probability.is_nan() || probability <= 0.0 {
        return;
    }
    let r = &mut scan.ranges_m;
    for i in 0..r.len().saturating_sub(1) {
        let (a, b) = (r[i], r[i + 1]);
        if a.is_finite()
            && b.is_finite()
            && (a - b).abs() > 0.3
            && rng.random_bool(probability.min(1.0))
        {
            let k = if a < b { i } else { i + 1 };
            let u: f32 = rng.random_range(0.1..0.9);
            r[k] = a.min(b) + u * (a - b).abs();
            if let Some(l) = labels.get_mut(k) {
                *l = BeamLabel::Unknown;
            }
        }
    }
}

/// Beam labels of a hand-labelled scan whose labels are leg positions (the lidar's frame, as
/// the `leg_tracker` package's annotation tool writes them): a return within `radius_m` of a
/// labelled leg hit that person's leg (`Person(k)`, k the leg's index), every other return is
/// not a person. Only for scans whose every visible person is labelled.
pub fn beam_labels_from_legs(scan: &Scan, legs_m: &[DVec2], radius_m: f64) -> Vec<BeamLabel> {
    let r2 = radius_m * radius_m;
    (0..scan.ranges_m.len())
        .map(|i| {
            if !scan.is_valid(i) {
                return BeamLabel::Unknown;
            }
            let (r, a) = (f64::from(scan.ranges_m[i]), scan.beam_angle_rad(i));
            let p = DVec2::new(r * a.cos(), r * a.sin());
            legs_m
                .iter()
                .position(|l| l.distance_squared(p) <= r2)
                .map_or(BeamLabel::Static, |k| BeamLabel::Person(k as u64))
        })
        .collect()
}

/// Sets weights so that both classes carry the same total weight.
pub fn balance(samples: &mut [Sample]) {
    let pos = samples.iter().filter(|s| s.is_leg).count().max(1) as f64;
    let neg = samples.iter().filter(|s| !s.is_leg).count().max(1) as f64;
    let n = samples.len() as f64;
    for s in samples {
        s.weight = if s.is_leg {
            0.5 * n / pos
        } else {
            0.5 * n / neg
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::{DVec2, Time};

    #[test]
    fn clusters_are_labelled_by_their_beams() {
        let params = LegTrackerParams::default();
        // A leg arc (beams 10..16) and a wall patch (beams 30..50), lidar at the origin.
        let inc = 0.005;
        let mut ranges = vec![f32::INFINITY; 60];
        let mut labels = vec![BeamLabel::Unknown; 60];
        for (i, r) in ranges.iter_mut().enumerate().take(16).skip(10) {
            *r = 2.0;
            labels[i] = BeamLabel::Person(3);
        }
        for (i, r) in ranges.iter_mut().enumerate().take(50).skip(30) {
            *r = 3.0;
            labels[i] = BeamLabel::Static;
        }
        let scan = Scan {
            stamp: Time::from_secs_f64(5.0),
            frame_id: "laser".into(),
            angle_min_rad: -0.15,
            angle_increment_rad: inc,
            time_increment_s: 0.0,
            scan_time_s: 0.1,
            range_min_m: 0.05,
            range_max_m: 20.0,
            ranges_m: ranges,
            intensities: vec![],
        };
        let mount = Pose2::new(2.0, 0.0, 0.0);
        let c = labelled_clusters(&params, &scan, &labels, mount, Pose2::new(1.0, 1.0, 0.5));
        assert_eq!(c.len(), 2, "{c:?}");
        assert_eq!(c[0].person_fraction, 1.0);
        assert_eq!(c[1].person_fraction, 0.0);
        let mut s = samples(&c);
        assert_eq!(s.iter().filter(|s| s.is_leg).count(), 1);
        balance(&mut s);
        assert_eq!(s[0].weight, s[1].weight);
        assert!(DVec2::new(s[0].weight, 0.0).is_finite());

        // The same scan labelled by leg position instead of per beam: the same clusters.
        let leg = DVec2::new(
            2.0 * (-0.15f64 + 13.0 * inc).cos(),
            2.0 * (-0.15f64 + 13.0 * inc).sin(),
        );
        let by_position = beam_labels_from_legs(&scan, &[leg], 0.2);
        assert_eq!(by_position[12], BeamLabel::Person(0));
        assert_eq!(by_position[40], BeamLabel::Static);
        assert_eq!(by_position[0], BeamLabel::Unknown);
        let c2 = labelled_clusters(
            &params,
            &scan,
            &by_position,
            Pose2::IDENTITY,
            Pose2::IDENTITY,
        );
        assert_eq!(c2.len(), 2);
        assert_eq!(c2[0].person_fraction, 1.0);
        assert_eq!(c2[1].person_fraction, 0.0);
    }
}

//! Segmentation of a sanitised scan into clusters, and the geometric features of each cluster
//! that the leg classifier reads.
//!
//! Features are computed in the lidar frame because several are about the viewpoint (a leg
//! bulges towards the sensor, a truncated cluster is occluded at an end). They are chosen to
//! survive a change of lidar: counts are paired with the beam spacing at the cluster's range,
//! so a classifier trained over 0.25-0.5 deg resolutions can tell "few points because far or
//! coarse" from "few points because small".

use crate::input::{CleanScan, Return};
use crate::params::SegmentationParams;
use serde::Serialize;
use swan_common::DVec2;

/// Number of features per cluster; the model file lists their names in this order.
pub const NUM_FEATURES: usize = 17;

/// Feature names, in the order of [`Features::values`]. A model file names the features it
/// was trained on and is refused if they differ.
pub const FEATURE_NAMES: [&str; NUM_FEATURES] = [
    "n_points",
    "width_m",
    "length_m",
    "linearity_m",
    "circularity_m",
    "radius_m",
    "mean_curvature_1pm",
    "boundary_regularity_m",
    "range_m",
    "occluded_before",
    "occluded_after",
    "spread_m",
    "aspect_ratio",
    "convexity_m",
    "iav_mean_rad",
    "iav_std_rad",
    "beam_spacing_m",
];

/// A cluster's feature vector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Features {
    pub values: [f64; NUM_FEATURES],
}

/// A run of neighbouring returns: indices into [`CleanScan::returns`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cluster {
    pub start: usize,
    pub end: usize,
}

impl Cluster {
    pub fn len(&self) -> usize {
        self.end - self.start
    }
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }
}

/// Splits the returns where consecutive points are farther apart than a range-adaptive jump
/// distance or where more than `max_beam_gap` beams are missing between them.
pub fn segment(p: &SegmentationParams, scan: &CleanScan, out: &mut Vec<Cluster>) {
    out.clear();
    let r = &scan.returns;
    if r.is_empty() {
        return;
    }
    let inc = scan.angle_increment_rad.abs();
    let mut start = 0;
    for i in 1..r.len() {
        let (a, b) = (&r[i - 1], &r[i]);
        let missing = b.beam - a.beam - 1;
        let spacing = a.range_m.min(b.range_m) * inc * (missing + 1) as f64;
        let jump = p.jump_base_m + p.jump_beam_spacings * spacing;
        if missing > p.max_beam_gap || a.lidar_m.distance_squared(b.lidar_m) > jump * jump {
            out.push(Cluster { start, end: i });
            start = i;
        }
    }
    out.push(Cluster {
        start,
        end: r.len(),
    });
}

/// Geometry of one cluster beside its features: where the leg is, for pairing and tracking.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterGeometry {
    /// Estimated leg centre in odom (the visible arc's centre pushed back by the radius).
    pub centre_odom_m: DVec2,
    /// Mean of the returns in odom.
    pub centroid_odom_m: DVec2,
    pub width_m: f64,
}

/// Features and leg-centre estimate of `c`. `occlusion_jump_m`: a neighbouring beam this much
/// closer than the cluster's end occludes it.
pub fn features(
    scan: &CleanScan,
    c: Cluster,
    occlusion_jump_m: f64,
) -> (Features, ClusterGeometry) {
    let pts = &scan.returns[c.start..c.end];
    let n = pts.len();
    let nf = n as f64;
    let mut centroid = DVec2::ZERO;
    let mut centroid_odom = DVec2::ZERO;
    let mut mean_range = 0.0;
    for p in pts {
        centroid += p.lidar_m;
        centroid_odom += p.odom_m;
        mean_range += p.range_m;
    }
    centroid /= nf;
    centroid_odom /= nf;
    mean_range /= nf;
    let first = pts[0].lidar_m;
    let last = pts[n - 1].lidar_m;
    let width = first.distance(last);

    // Second moments about the centroid: line fit residual and spread.
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let d = p.lidar_m - centroid;
        sxx += d.x * d.x;
        syy += d.y * d.y;
        sxy += d.x * d.y;
    }
    sxx /= nf;
    syy /= nf;
    sxy /= nf;
    let tr = sxx + syy;
    let disc = ((sxx - syy) * (sxx - syy) * 0.25 + sxy * sxy).sqrt();
    let l_max = (0.5 * tr + disc).max(0.0);
    let l_min = (0.5 * tr - disc).max(0.0);
    let linearity = l_min.sqrt();
    let spread = tr.max(0.0).sqrt();
    let aspect = if l_max > 1e-12 {
        (l_min / l_max).sqrt()
    } else {
        0.0
    };

    let mut length = 0.0;
    let mut step_sum = 0.0;
    let mut step_sq = 0.0;
    for w in pts.windows(2) {
        let d = w[0].lidar_m.distance(w[1].lidar_m);
        length += d;
        step_sum += d;
        step_sq += d * d;
    }
    let steps = (n - 1).max(1) as f64;
    let step_mean = step_sum / steps;
    let regularity = (step_sq / steps - step_mean * step_mean).max(0.0).sqrt();

    let (radius, circularity, circle_centre) = fit_circle(pts, centroid);

    // Menger curvature on triplets spaced a quarter of the cluster apart, so that range noise
    // on dense scans does not dominate.
    let k = (n / 4).max(1);
    let mut curv = 0.0;
    let mut ncurv = 0usize;
    if n >= 3 {
        for i in k..n.saturating_sub(k) {
            let (a, b, cc) = (pts[i - k].lidar_m, pts[i].lidar_m, pts[i + k].lidar_m);
            let area2 = (b - a).perp_dot(cc - a).abs();
            let denom = a.distance(b) * b.distance(cc) * cc.distance(a);
            if denom > 1e-12 {
                curv += 2.0 * area2 / denom;
                ncurv += 1;
            }
        }
    }
    let mean_curv = if ncurv > 0 { curv / ncurv as f64 } else { 0.0 };

    // Inscribed angle variance (Xavier et al. 2005): on a circular arc, every interior point
    // sees the two ends under the same angle.
    let (mut iav_sum, mut iav_sq, mut niav) = (0.0, 0.0, 0usize);
    for p in &pts[1..n.saturating_sub(1).max(1)] {
        let u = first - p.lidar_m;
        let v = last - p.lidar_m;
        let lu = u.length();
        let lv = v.length();
        if lu > 1e-9 && lv > 1e-9 {
            let a = (u.dot(v) / (lu * lv)).clamp(-1.0, 1.0).acos();
            iav_sum += a;
            iav_sq += a * a;
            niav += 1;
        }
    }
    let (iav_mean, iav_std) = if niav > 0 {
        let m = iav_sum / niav as f64;
        (m, (iav_sq / niav as f64 - m * m).max(0.0).sqrt())
    } else {
        (std::f64::consts::PI, 0.0)
    };

    // Bulge towards the sensor: the mean offset of the points from the chord, positive when
    // towards the lidar (a leg's visible arc), negative for a concave corner.
    let chord = last - first;
    let chord_len = chord.length();
    let convexity = if chord_len > 1e-9 && n >= 3 {
        let normal = chord.perp() / chord_len;
        // Orient the normal towards the sensor (the origin of the lidar frame).
        let sign = if normal.dot(-first) >= 0.0 { 1.0 } else { -1.0 };
        pts.iter()
            .map(|p| sign * normal.dot(p.lidar_m - first))
            .sum::<f64>()
            / nf
    } else {
        0.0
    };

    let before = pts[0].beam.checked_sub(1);
    let after = pts[n - 1].beam + 1;
    let occluded = |beam: Option<usize>, own: f64| -> f64 {
        match beam
            .and_then(|b| scan.raw_ranges_m.get(b))
            .copied()
            .flatten()
        {
            Some(r) if r < own - occlusion_jump_m => 1.0,
            _ => 0.0,
        }
    };
    let occ_before = occluded(before, pts[0].range_m);
    let occ_after = occluded(Some(after), pts[n - 1].range_m);
    let spacing = mean_range * scan.angle_increment_rad.abs();

    let values = [
        nf,
        width,
        length,
        linearity,
        circularity,
        radius,
        mean_curv,
        regularity,
        mean_range,
        occ_before,
        occ_after,
        spread,
        aspect,
        convexity,
        iav_mean,
        iav_std,
        spacing,
    ];

    // Leg centre: the fitted circle's centre when it is leg-sized and behind the arc, else
    // the centroid pushed back along the ray by a typical leg radius.
    let ray = if centroid.length() > 1e-9 {
        centroid / centroid.length()
    } else {
        DVec2::X
    };
    let offset = match circle_centre {
        Some(cc) if (0.03..=0.2).contains(&radius) && (cc - centroid).dot(ray) > 0.0 => {
            cc - centroid
        }
        _ => ray * 0.06,
    };
    let rot = scan.lidar_in_odom;
    let (s, co) = rot.yaw_rad.sin_cos();
    let offset_odom = DVec2::new(co * offset.x - s * offset.y, s * offset.x + co * offset.y);
    (
        Features { values },
        ClusterGeometry {
            centre_odom_m: centroid_odom + offset_odom,
            centroid_odom_m: centroid_odom,
            width_m: width,
        },
    )
}

/// Algebraic (Kasa) circle fit on centred coordinates. Returns radius (capped at 5 m for
/// nearly straight clusters), RMS radial residual, and the centre in the lidar frame.
fn fit_circle(pts: &[Return], centroid: DVec2) -> (f64, f64, Option<DVec2>) {
    const MAX_RADIUS: f64 = 5.0;
    let n = pts.len() as f64;
    // Solve [Suu Suv; Suv Svv] [a b] = 0.5 [Suuu + Suvv; Svvv + Svuu] about the centroid.
    let (mut suu, mut svv, mut suv) = (0.0, 0.0, 0.0);
    let (mut suuu, mut svvv, mut suvv, mut svuu) = (0.0, 0.0, 0.0, 0.0);
    for p in pts {
        let d = p.lidar_m - centroid;
        let (u, v) = (d.x, d.y);
        suu += u * u;
        svv += v * v;
        suv += u * v;
        suuu += u * u * u;
        svvv += v * v * v;
        suvv += u * v * v;
        svuu += v * u * u;
    }
    let det = suu * svv - suv * suv;
    let scale = (suu + svv).max(1e-12);
    if pts.len() < 3 || det.abs() < 1e-9 * scale * scale {
        return (MAX_RADIUS, line_rms(pts, centroid), None);
    }
    let r1 = 0.5 * (suuu + suvv);
    let r2 = 0.5 * (svvv + svuu);
    let a = (r1 * svv - r2 * suv) / det;
    let b = (suu * r2 - suv * r1) / det;
    let radius = (a * a + b * b + (suu + svv) / n).sqrt();
    if !radius.is_finite() || radius > MAX_RADIUS {
        return (MAX_RADIUS, line_rms(pts, centroid), None);
    }
    let centre = centroid + DVec2::new(a, b);
    let rms = (pts
        .iter()
        .map(|p| {
            let e = p.lidar_m.distance(centre) - radius;
            e * e
        })
        .sum::<f64>()
        / n)
        .sqrt();
    (radius, rms, Some(centre))
}

fn line_rms(pts: &[Return], centroid: DVec2) -> f64 {
    let n = pts.len() as f64;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let d = p.lidar_m - centroid;
        sxx += d.x * d.x;
        syy += d.y * d.y;
        sxy += d.x * d.y;
    }
    let tr = (sxx + syy) / n;
    let disc = (((sxx - syy) / n).powi(2) * 0.25 + (sxy / n).powi(2)).sqrt();
    (0.5 * tr - disc).max(0.0).sqrt()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use swan_common::Pose2;

    /// A clean scan of points given in the lidar frame (odom = lidar frame), beams consecutive.
    pub(crate) fn clean_from_points(pts: &[DVec2], inc: f64) -> CleanScan {
        let returns = pts
            .iter()
            .enumerate()
            .map(|(i, &p)| Return {
                beam: i + 1,
                range_m: p.length(),
                lidar_m: p,
                odom_m: p,
                detectable: true,
            })
            .collect::<Vec<_>>();
        let mut raw = vec![None];
        raw.extend(returns.iter().map(|r| Some(r.range_m)));
        raw.push(None);
        CleanScan {
            returns,
            angle_increment_rad: inc,
            raw_ranges_m: raw,
            lidar_in_odom: Pose2::IDENTITY,
            base_in_odom: Pose2::IDENTITY,
            stamp: swan_common::Time::ZERO,
        }
    }

    /// The visible half of a circle of radius `r` centred at `c`, sampled like a lidar at the
    /// origin with angular step `inc`.
    pub(crate) fn arc(c: DVec2, r: f64, inc: f64) -> Vec<DVec2> {
        let bearing = c.y.atan2(c.x);
        let half = (r / c.length()).asin();
        let mut out = Vec::new();
        let mut a = bearing - half + 1e-6;
        while a < bearing + half {
            let d = DVec2::new(a.cos(), a.sin());
            // Ray-circle intersection, near root.
            let b = d.dot(c);
            let disc = b * b - (c.length_squared() - r * r);
            if disc >= 0.0 {
                out.push(d * (b - disc.sqrt()));
            }
            a += inc;
        }
        out
    }

    fn feat(name: &str, f: &Features) -> f64 {
        let i = FEATURE_NAMES
            .iter()
            .position(|n| *n == name)
            .expect("known feature");
        f.values[i]
    }

    #[test]
    fn segmentation_splits_at_jumps_and_gaps() {
        let inc = 0.005;
        let mut pts = arc(DVec2::new(2.0, 0.0), 0.06, inc);
        let n1 = pts.len();
        pts.extend(arc(DVec2::new(2.0, 0.3), 0.06, inc));
        let s = clean_from_points(&pts, inc);
        let mut cl = Vec::new();
        segment(&SegmentationParams::default(), &s, &mut cl);
        assert_eq!(cl.len(), 2);
        assert_eq!(cl[0], Cluster { start: 0, end: n1 });
    }

    #[test]
    fn leg_arc_and_wall_have_telling_features() {
        let inc = 0.25f64.to_radians();
        let leg = clean_from_points(&arc(DVec2::new(2.0, 0.5), 0.06, inc), inc);
        let (fl, gl) = features(
            &leg,
            Cluster {
                start: 0,
                end: leg.returns.len(),
            },
            0.2,
        );
        assert!((feat("radius_m", &fl) - 0.06).abs() < 0.01, "{fl:?}");
        assert!(feat("circularity_m", &fl) < 0.002);
        assert!(feat("convexity_m", &fl) > 0.01);
        let centre = gl.centre_odom_m;
        assert!(centre.distance(DVec2::new(2.0, 0.5)) < 0.01, "{centre}");

        let wall: Vec<DVec2> = (0..20)
            .map(|i| DVec2::new(3.0, -0.2 + 0.02 * i as f64))
            .collect();
        let w = clean_from_points(&wall, inc);
        let (fw, _) = features(&w, Cluster { start: 0, end: 20 }, 0.2);
        assert!(feat("linearity_m", &fw) < 1e-9);
        assert!(feat("radius_m", &fw) >= 5.0 - 1e-9);
        assert!(feat("convexity_m", &fw).abs() < 1e-9);
        assert!((feat("iav_mean_rad", &fw) - std::f64::consts::PI).abs() < 1e-6);
        assert!(
            fw.values
                .iter()
                .chain(fl.values.iter())
                .all(|v| v.is_finite())
        );
    }

    #[test]
    fn occlusion_flags_see_closer_neighbours() {
        let inc = 0.01;
        let pts: Vec<DVec2> = (0..5)
            .map(|i| DVec2::from_angle(i as f64 * inc) * 3.0)
            .collect();
        let mut s = clean_from_points(&pts, inc);
        s.raw_ranges_m[0] = Some(1.0);
        let (f, _) = features(&s, Cluster { start: 0, end: 5 }, 0.2);
        assert_eq!(feat("occluded_before", &f), 1.0);
        assert_eq!(feat("occluded_after", &f), 0.0);
    }

    #[test]
    fn degenerate_clusters_give_finite_features() {
        let same = vec![DVec2::new(1.0, 1.0); 4];
        let s = clean_from_points(&same, 0.01);
        let (f, g) = features(&s, Cluster { start: 0, end: 4 }, 0.2);
        assert!(f.values.iter().all(|v| v.is_finite()), "{f:?}");
        assert!(g.centre_odom_m.is_finite());
        let two = clean_from_points(&[DVec2::new(1.0, 0.0), DVec2::new(1.0, 0.01)], 0.01);
        let (f, _) = features(&two, Cluster { start: 0, end: 2 }, 0.2);
        assert!(f.values.iter().all(|v| v.is_finite()), "{f:?}");
    }
}

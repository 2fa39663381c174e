//! Everything that comes from outside the process, made safe: odometry samples buffered and
//! interpolated at each beam's time, lidar mounts from `/tf_static`, and scans sanitised into
//! valid returns with every rejected beam counted.

use crate::params::InputParams;
use serde::Serialize;
use std::collections::VecDeque;
use swan_common::{DVec2, Pose2, Scan, Time, wrap_angle};

/// Counters of everything the tracker rejected or dropped, since start. The node publishes
/// them as diagnostics; a non-zero count is never an error by itself (real lidars give NaN).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct InputStats {
    pub scans_received: u64,
    /// Scans processed into detections.
    pub scans_used: u64,
    /// Scans from a frame with no known mount transform.
    pub scans_unknown_frame: u64,
    /// Scans whose header cannot describe beams (non-finite or zero angle increment, range
    /// limits inverted or non-finite, too many beams).
    pub scans_malformed: u64,
    /// Scans without a single beam.
    pub scans_empty: u64,
    /// Scans for whose stamp no odometry could be interpolated or briefly extrapolated.
    pub scans_without_odometry: u64,
    /// Scans older than the last processed scan of the same lidar (replayed or reordered).
    pub scans_out_of_order: u64,
    /// Scans whose intensity array is neither empty nor as long as the ranges (ignored).
    pub intensity_length_mismatch: u64,
    pub beams_total: u64,
    pub beams_valid: u64,
    pub beams_nan: u64,
    /// `+inf`: no return, the ROS convention, not a fault.
    pub beams_no_return: u64,
    /// `-inf`: "too close" in some drivers.
    pub beams_negative_inf: u64,
    /// Zero, negative, or below the lidar's or our minimum range.
    pub beams_too_close: u64,
    /// Beyond the lidar's maximum range.
    pub beams_too_far: u64,
    /// Inside the robot's own footprint.
    pub beams_self: u64,
    /// Edge-straddling returns between a foreground and a background surface.
    pub beams_mixed_pixel: u64,
    pub odom_rejected_non_finite: u64,
    pub odom_out_of_order: u64,
    pub mounts_rejected_non_finite: u64,
}

/// Odometry samples (`odom` <- `base_link`) over the last few seconds, in stamp order.
#[derive(Clone, Debug, Default)]
pub struct OdomBuffer {
    samples: VecDeque<(Time, Pose2)>,
}

impl OdomBuffer {
    /// Adds a sample; returns false (and stores nothing) for non-finite poses and stamps not
    /// after the newest sample, which the caller counts.
    pub fn push(&mut self, stamp: Time, pose: Pose2, keep_s: f64) -> Result<(), OdomReject> {
        if !pose.is_finite() {
            return Err(OdomReject::NonFinite);
        }
        if let Some(&(last, _)) = self.samples.back()
            && stamp <= last
        {
            return Err(OdomReject::OutOfOrder);
        }
        self.samples.push_back((stamp, pose));
        while let Some(&(first, _)) = self.samples.front() {
            if self.samples.len() > 2 && stamp.secs_since(first) > keep_s {
                self.samples.pop_front();
            } else {
                break;
            }
        }
        Ok(())
    }

    pub fn latest(&self) -> Option<(Time, Pose2)> {
        self.samples.back().copied()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The pose at `t`: interpolated between the samples around it, or extrapolated with the
    /// last (first) two samples' velocity up to `max_extrapolation_s` past the newest (before
    /// the oldest) sample. A single sample is held constant within the same window.
    pub fn pose_at(&self, t: Time, max_extrapolation_s: f64) -> Option<Pose2> {
        let n = self.samples.len();
        let (t_first, p_first) = *self.samples.front()?;
        let (t_last, p_last) = *self.samples.back()?;
        if t < t_first || t > t_last {
            let (edge_t, edge_p) = if t < t_first {
                (t_first, p_first)
            } else {
                (t_last, p_last)
            };
            if t.secs_since(edge_t).abs() > max_extrapolation_s {
                return None;
            }
            if n < 2 {
                return Some(edge_p);
            }
            let (a, b) = if t < t_first {
                (self.samples[0], self.samples[1])
            } else {
                (self.samples[n - 2], self.samples[n - 1])
            };
            return Some(lerp_pose(a, b, t));
        }
        // Binary search for the first sample at or after t.
        let idx = self.samples.partition_point(|&(s, _)| s < t);
        if idx == 0 {
            return Some(p_first);
        }
        Some(lerp_pose(self.samples[idx - 1], self.samples[idx], t))
    }
}

/// Linear interpolation (or extrapolation) of a pose between two stamped samples.
fn lerp_pose(a: (Time, Pose2), b: (Time, Pose2), t: Time) -> Pose2 {
    let span = b.0.secs_since(a.0);
    let u = if span > 0.0 {
        t.secs_since(a.0) / span
    } else {
        0.0
    };
    interpolate(&a.1, &b.1, u)
}

/// `a + u (b - a)` with the yaw difference taken the short way round.
pub fn interpolate(a: &Pose2, b: &Pose2, u: f64) -> Pose2 {
    let dyaw = wrap_angle(b.yaw_rad - a.yaw_rad);
    Pose2::new(
        a.x_m + u * (b.x_m - a.x_m),
        a.y_m + u * (b.y_m - a.y_m),
        wrap_angle(a.yaw_rad + u * dyaw),
    )
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OdomReject {
    NonFinite,
    OutOfOrder,
}

/// Why a whole scan was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum ScanReject {
    UnknownFrame,
    Malformed,
    Empty,
    NoOdometry,
    OutOfOrder,
}

/// One usable return of a sanitised scan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Return {
    /// Beam index in the scan.
    pub beam: usize,
    pub range_m: f64,
    /// In the lidar frame.
    pub lidar_m: DVec2,
    /// In the odom frame, placed with the robot pose at this beam's own time.
    pub odom_m: DVec2,
    /// Within the detection range (farther returns are obstacles only).
    pub detectable: bool,
}

/// A sanitised scan: usable returns in beam order plus what the scan needs for segmentation.
#[derive(Clone, Debug, Default)]
pub struct CleanScan {
    pub returns: Vec<Return>,
    pub angle_increment_rad: f64,
    /// Per beam: the range if the beam returned a finite, in-limit echo (self hits and mixed
    /// pixels included, since they still occlude what lies behind), else `None`.
    pub raw_ranges_m: Vec<Option<f64>>,
    /// The lidar pose in odom at the scan's middle beam, for viewpoint-dependent checks.
    pub lidar_in_odom: Pose2,
    /// Robot (`base_link`) pose in odom at the scan's middle beam.
    pub base_in_odom: Pose2,
    pub stamp: Time,
}

/// Validates a scan header, classifies every beam, drops self hits and mixed pixels, and
/// places the rest in odom with the robot pose interpolated at each beam's time.
pub fn sanitise(
    p: &InputParams,
    scan: &Scan,
    mount: Pose2,
    odom: &OdomBuffer,
    stats: &mut InputStats,
    out: &mut CleanScan,
) -> Result<(), ScanReject> {
    out.returns.clear();
    out.raw_ranges_m.clear();
    let n = scan.ranges_m.len();
    if n == 0 {
        stats.scans_empty += 1;
        return Err(ScanReject::Empty);
    }
    let header_ok = scan.angle_min_rad.is_finite()
        && scan.angle_increment_rad.is_finite()
        && scan.angle_increment_rad != 0.0
        && (scan.angle_increment_rad.abs() * n as f64) <= 2.0 * std::f64::consts::PI + 1e-3
        && scan.range_min_m.is_finite()
        && !scan.range_max_m.is_nan()
        && scan.range_min_m <= scan.range_max_m
        && n <= p.max_beams;
    if !header_ok {
        stats.scans_malformed += 1;
        return Err(ScanReject::Malformed);
    }
    if !scan.intensities.is_empty() && scan.intensities.len() != n {
        // Intensities are not used for detection; a mismatched array is only reported.
        stats.intensity_length_mismatch += 1;
    }
    let dt_beam = if scan.time_increment_s.is_finite() && scan.time_increment_s > 0.0 {
        scan.time_increment_s
    } else {
        0.0
    };
    let t0 = scan.stamp;
    let t1 = scan.stamp + dt_beam * (n - 1) as f64;
    let (Some(pose0), Some(pose1)) = (
        odom.pose_at(t0, p.max_odom_extrapolation_s),
        odom.pose_at(t1, p.max_odom_extrapolation_s),
    ) else {
        stats.scans_without_odometry += 1;
        return Err(ScanReject::NoOdometry);
    };

    stats.beams_total += n as u64;
    let min_r = scan.range_min_m.max(p.min_range_m);
    let max_r = scan.range_max_m;
    out.raw_ranges_m.reserve(n);
    for &r in &scan.ranges_m {
        let r = f64::from(r);
        let v = if r.is_nan() {
            stats.beams_nan += 1;
            None
        } else if r == f64::INFINITY {
            stats.beams_no_return += 1;
            None
        } else if r == f64::NEG_INFINITY {
            stats.beams_negative_inf += 1;
            None
        } else if r <= 0.0 || r < min_r {
            stats.beams_too_close += 1;
            None
        } else if r > max_r {
            stats.beams_too_far += 1;
            None
        } else {
            Some(r)
        };
        out.raw_ranges_m.push(v);
    }

    let fp = &p.self_footprint;
    let pad = p.self_filter_padding_m;
    let mid = (n - 1) as f64 * 0.5;
    let span = (n - 1).max(1) as f64;
    out.angle_increment_rad = scan.angle_increment_rad;
    out.stamp = t0 + dt_beam * mid;
    out.base_in_odom = crate::input::interpolate(&pose0, &pose1, 0.5);
    out.lidar_in_odom = out.base_in_odom.compose(&mount);
    let raw = &out.raw_ranges_m;
    for (i, r) in raw.iter().enumerate() {
        let Some(r) = *r else { continue };
        let a = scan.angle_min_rad + i as f64 * scan.angle_increment_rad;
        let lidar = DVec2::new(r * a.cos(), r * a.sin());
        let base = mount.transform_point(lidar);
        if fp.signed_distance(base) <= pad {
            stats.beams_self += 1;
            continue;
        }
        if is_mixed_pixel(raw, i, r, p.mixed_pixel_jump_m) {
            stats.beams_mixed_pixel += 1;
            continue;
        }
        let pose = if dt_beam > 0.0 {
            interpolate(&pose0, &pose1, i as f64 / span)
        } else {
            pose0
        };
        out.returns.push(Return {
            beam: i,
            range_m: r,
            lidar_m: lidar,
            odom_m: pose.transform_point(base),
            detectable: r <= p.max_detection_range_m,
        });
    }
    stats.beams_valid += out.returns.len() as u64;
    Ok(())
}

/// A return strictly between both neighbours in range, with a large jump to each: the beam
/// footprint straddled a foreground edge and the lidar averaged the two surfaces.
fn is_mixed_pixel(raw: &[Option<f64>], i: usize, r: f64, jump_m: f64) -> bool {
    let (Some(Some(a)), Some(Some(b))) =
        (i.checked_sub(1).and_then(|j| raw.get(j)), raw.get(i + 1))
    else {
        return false;
    };
    let (lo, hi) = if a < b { (*a, *b) } else { (*b, *a) };
    r - lo > jump_m && hi - r > jump_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn scan(ranges: Vec<f32>) -> Scan {
        Scan {
            stamp: Time::from_secs_f64(1.0),
            frame_id: "laser_front".into(),
            angle_min_rad: -0.5,
            angle_increment_rad: 0.01,
            time_increment_s: 0.0,
            scan_time_s: 0.1,
            range_min_m: 0.1,
            range_max_m: 20.0,
            ranges_m: ranges,
            intensities: vec![],
        }
    }

    fn odom_at_origin() -> OdomBuffer {
        let mut o = OdomBuffer::default();
        o.push(Time::from_secs_f64(0.9), Pose2::IDENTITY, 2.0)
            .expect("finite");
        o.push(Time::from_secs_f64(1.1), Pose2::IDENTITY, 2.0)
            .expect("finite");
        o
    }

    #[test]
    fn every_bad_beam_is_counted_once() {
        let p = InputParams::default();
        let ranges = vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -1.0,
            25.0,
            5.0,
            5.0,
            5.0,
        ];
        let mut st = InputStats::default();
        let mut out = CleanScan::default();
        sanitise(
            &p,
            &scan(ranges),
            Pose2::new(0.9, 0.0, 0.0),
            &odom_at_origin(),
            &mut st,
            &mut out,
        )
        .expect("usable");
        assert_eq!(st.beams_total, 9);
        assert_eq!(st.beams_nan, 1);
        assert_eq!(st.beams_no_return, 1);
        assert_eq!(st.beams_negative_inf, 1);
        assert_eq!(st.beams_too_close, 2);
        assert_eq!(st.beams_too_far, 1);
        assert_eq!(st.beams_valid, 3);
        assert_eq!(out.returns.len(), 3);
    }

    #[test]
    fn malformed_headers_and_empty_scans_are_rejected() {
        let p = InputParams::default();
        let o = odom_at_origin();
        let mut st = InputStats::default();
        let mut out = CleanScan::default();
        let mut s = scan(vec![1.0; 10]);
        s.angle_increment_rad = 0.0;
        assert_eq!(
            sanitise(&p, &s, Pose2::IDENTITY, &o, &mut st, &mut out),
            Err(ScanReject::Malformed)
        );
        s.angle_increment_rad = f64::NAN;
        assert!(sanitise(&p, &s, Pose2::IDENTITY, &o, &mut st, &mut out).is_err());
        let mut s = scan(vec![1.0; 10]);
        s.range_min_m = 30.0;
        assert!(sanitise(&p, &s, Pose2::IDENTITY, &o, &mut st, &mut out).is_err());
        assert_eq!(st.scans_malformed, 3);
        let s = scan(vec![]);
        assert_eq!(
            sanitise(&p, &s, Pose2::IDENTITY, &o, &mut st, &mut out),
            Err(ScanReject::Empty)
        );
        let mut s = scan(vec![3.0; 10]);
        s.intensities = vec![1.0; 3];
        assert!(sanitise(&p, &s, Pose2::new(2.0, 0.0, 0.0), &o, &mut st, &mut out).is_ok());
        assert_eq!(st.intensity_length_mismatch, 1);
    }

    #[test]
    fn self_hits_and_mixed_pixels_are_dropped() {
        let p = InputParams::default();
        let mut st = InputStats::default();
        let mut out = CleanScan::default();
        // Lidar at the front bumper facing backwards: 0.5 m returns land inside the body.
        let mount = Pose2::new(0.8, 0.0, std::f64::consts::PI);
        let s = scan(vec![0.5, 0.5, 4.0, 4.0, 2.5, 1.0, 1.0, 1.0]);
        sanitise(&p, &s, mount, &odom_at_origin(), &mut st, &mut out).expect("usable");
        assert_eq!(st.beams_self, 2);
        assert_eq!(
            st.beams_mixed_pixel, 1,
            "2.5 m between 4 m and 1 m is a mixed pixel"
        );
        assert_eq!(out.returns.len(), 5);
    }

    #[test]
    fn scans_need_odometry_near_their_stamp() {
        let p = InputParams::default();
        let mut st = InputStats::default();
        let mut out = CleanScan::default();
        let mut s = scan(vec![3.0; 5]);
        s.stamp = Time::from_secs_f64(5.0);
        assert_eq!(
            sanitise(
                &p,
                &s,
                Pose2::IDENTITY,
                &odom_at_origin(),
                &mut st,
                &mut out
            ),
            Err(ScanReject::NoOdometry)
        );
        assert_eq!(
            sanitise(
                &p,
                &s,
                Pose2::IDENTITY,
                &OdomBuffer::default(),
                &mut st,
                &mut out
            ),
            Err(ScanReject::NoOdometry)
        );
        assert_eq!(st.scans_without_odometry, 2);
    }

    #[test]
    fn odometry_rejects_non_finite_and_reordered_samples() {
        let mut o = OdomBuffer::default();
        assert_eq!(
            o.push(Time::ZERO, Pose2::new(f64::NAN, 0.0, 0.0), 1.0),
            Err(OdomReject::NonFinite)
        );
        o.push(Time::from_secs_f64(1.0), Pose2::IDENTITY, 1.0)
            .expect("finite");
        assert_eq!(
            o.push(Time::from_secs_f64(0.5), Pose2::IDENTITY, 1.0),
            Err(OdomReject::OutOfOrder)
        );
    }

    #[test]
    fn interpolation_takes_the_short_way_round() {
        let mut o = OdomBuffer::default();
        o.push(Time::from_secs_f64(0.0), Pose2::new(0.0, 0.0, 3.0), 10.0)
            .expect("finite");
        o.push(Time::from_secs_f64(1.0), Pose2::new(2.0, 0.0, -3.0), 10.0)
            .expect("finite");
        let m = o.pose_at(Time::from_secs_f64(0.5), 0.0).expect("inside");
        assert!((m.x_m - 1.0).abs() < 1e-12);
        assert!((m.yaw_rad.abs() - std::f64::consts::PI).abs() < 1e-9);
        // Extrapolated 0.1 s past the end with the last velocity (2 m/s).
        let e = o
            .pose_at(Time::from_secs_f64(1.1), 0.2)
            .expect("within window");
        assert!((e.x_m - 2.2).abs() < 1e-9);
        assert!(o.pose_at(Time::from_secs_f64(1.3), 0.2).is_none());
    }

    proptest! {
        /// Whatever the ranges (NaN, infinities, negatives, huge), sanitising never panics,
        /// every beam lands in exactly one counter, and every kept return is finite.
        #[test]
        fn beams_partition_into_counters(ranges in prop::collection::vec(
            prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY),
                        -5.0f32..40.0], 0..200)) {
            let p = InputParams::default();
            let mut st = InputStats::default();
            let mut out = CleanScan::default();
            let n = ranges.len() as u64;
            let r = sanitise(&p, &scan(ranges), Pose2::new(1.0, 0.2, 0.3), &odom_at_origin(),
                             &mut st, &mut out);
            if n == 0 {
                prop_assert_eq!(r, Err(ScanReject::Empty));
            } else {
                prop_assert!(r.is_ok());
                prop_assert_eq!(st.beams_total, n);
                prop_assert_eq!(st.beams_nan + st.beams_no_return + st.beams_negative_inf
                    + st.beams_too_close + st.beams_too_far + st.beams_self
                    + st.beams_mixed_pixel + st.beams_valid, n);
                prop_assert!(out.returns.iter().all(|r| r.odom_m.is_finite() && r.range_m > 0.0));
            }
        }
    }
}

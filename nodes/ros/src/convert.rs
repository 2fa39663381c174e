//! Wire messages <-> domain types, once, at the edge. Incoming messages are checked here, so a
//! core never sees a NaN stamp or a scan whose arrays disagree.

use swan_common::{PlannerWeights, Scan, Time, WeightSource};
use swan_msgs::builtin_interfaces::Time as TimeMsg;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::std_msgs::Header;
use swan_msgs::swan_msgs::PlannerWeights as WeightsMsg;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    #[error("{type_name}.{field} = {value} is not usable: allowed {allowed}")]
    BadField {
        type_name: &'static str,
        field: &'static str,
        value: String,
        allowed: &'static str,
    },
    #[error(
        "sensor_msgs/LaserScan: {intensities} intensities for {ranges} ranges (allowed: none or one per range)"
    )]
    IntensityCount { ranges: usize, intensities: usize },
    #[error(
        "swan_msgs/PlannerWeights.source = {value} is unknown (allowed 0 policy, 1 fallback, 2 fixed)"
    )]
    UnknownSource { value: u8 },
}

pub fn time_from_msg(t: &TimeMsg) -> Time {
    Time::from_nanos(t.to_nanos())
}

pub fn time_to_msg(t: Time) -> TimeMsg {
    TimeMsg::from_nanos(t.nanos)
}

pub fn header(stamp: Time, frame_id: &str) -> Header {
    Header {
        stamp: time_to_msg(stamp),
        frame_id: frame_id.to_string(),
    }
}

fn check_finite(type_name: &'static str, field: &'static str, v: f64) -> Result<f64, ConvertError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConvertError::BadField {
            type_name,
            field,
            value: v.to_string(),
            allowed: "a finite number",
        })
    }
}

const SCAN: &str = "sensor_msgs/LaserScan";

/// A scan from the wire. Ranges pass through untouched (`inf`/NaN are beams without a
/// return); the geometry fields must be finite, the range limits ordered, and intensities
/// either absent or one per range.
pub fn scan_from_msg(m: &LaserScan) -> Result<Scan, ConvertError> {
    let angle_min_rad = check_finite(SCAN, "angle_min", m.angle_min.into())?;
    let angle_increment_rad = check_finite(SCAN, "angle_increment", m.angle_increment.into())?;
    if angle_increment_rad == 0.0 && m.ranges.len() > 1 {
        return Err(ConvertError::BadField {
            type_name: SCAN,
            field: "angle_increment",
            value: "0".into(),
            allowed: "non-zero for a scan of more than one beam",
        });
    }
    let time_increment_s = check_finite(SCAN, "time_increment", m.time_increment.into())?;
    let scan_time_s = check_finite(SCAN, "scan_time", m.scan_time.into())?;
    let range_min_m = check_finite(SCAN, "range_min", m.range_min.into())?;
    let range_max_m = check_finite(SCAN, "range_max", m.range_max.into())?;
    if range_min_m < 0.0 || range_max_m < range_min_m {
        return Err(ConvertError::BadField {
            type_name: SCAN,
            field: "range_max",
            value: format!("{range_max_m} (range_min {range_min_m})"),
            allowed: "0 <= range_min <= range_max",
        });
    }
    if !m.intensities.is_empty() && m.intensities.len() != m.ranges.len() {
        return Err(ConvertError::IntensityCount {
            ranges: m.ranges.len(),
            intensities: m.intensities.len(),
        });
    }
    Ok(Scan {
        stamp: time_from_msg(&m.header.stamp),
        frame_id: m.header.frame_id.clone(),
        angle_min_rad,
        angle_increment_rad,
        time_increment_s,
        scan_time_s,
        range_min_m,
        range_max_m,
        ranges_m: m.ranges.clone(),
        intensities: m.intensities.clone(),
    })
}

/// A scan for the wire; `angle_max` is the angle of the last beam, as ROS drivers set it.
pub fn scan_to_msg(s: &Scan) -> LaserScan {
    let last = s.ranges_m.len().saturating_sub(1);
    LaserScan {
        header: header(s.stamp, &s.frame_id),
        angle_min: s.angle_min_rad as f32,
        angle_max: s.beam_angle_rad(last) as f32,
        angle_increment: s.angle_increment_rad as f32,
        time_increment: s.time_increment_s as f32,
        scan_time: s.scan_time_s as f32,
        range_min: s.range_min_m as f32,
        range_max: s.range_max_m as f32,
        ranges: s.ranges_m.clone(),
        intensities: s.intensities.clone(),
    }
}

const WEIGHTS: &str = "swan_msgs/PlannerWeights";

/// Weights from the wire, with their stamp and source. Each weight must be finite and >= 0:
/// a negative weight would reward what the planner should avoid.
pub fn weights_from_msg(
    m: &WeightsMsg,
) -> Result<(PlannerWeights, WeightSource, Time), ConvertError> {
    let fields = [
        ("w_time", m.w_time),
        ("w_feasibility", m.w_feasibility),
        ("w_yaw_rate", m.w_yaw_rate),
        ("w_static", m.w_static),
        ("w_dynamic", m.w_dynamic),
    ];
    for (field, v) in fields {
        if !(v.is_finite() && v >= 0.0) {
            return Err(ConvertError::BadField {
                type_name: WEIGHTS,
                field,
                value: v.to_string(),
                allowed: "a finite value >= 0",
            });
        }
    }
    let source = match m.source {
        WeightsMsg::POLICY => WeightSource::Policy,
        WeightsMsg::FALLBACK => WeightSource::Fallback,
        WeightsMsg::FIXED => WeightSource::Fixed,
        value => return Err(ConvertError::UnknownSource { value }),
    };
    Ok((
        PlannerWeights {
            w_time: m.w_time,
            w_feasibility: m.w_feasibility,
            w_yaw_rate: m.w_yaw_rate,
            w_static: m.w_static,
            w_dynamic: m.w_dynamic,
        },
        source,
        time_from_msg(&m.header.stamp),
    ))
}

pub fn weights_to_msg(
    w: &PlannerWeights,
    source: WeightSource,
    stamp: Time,
    frame_id: &str,
    reason: &str,
) -> WeightsMsg {
    WeightsMsg {
        header: header(stamp, frame_id),
        w_time: w.w_time,
        w_feasibility: w.w_feasibility,
        w_yaw_rate: w.w_yaw_rate,
        w_static: w.w_static,
        w_dynamic: w.w_dynamic,
        source: match source {
            WeightSource::Policy => WeightsMsg::POLICY,
            WeightSource::Fallback => WeightsMsg::FALLBACK,
            WeightSource::Fixed => WeightsMsg::FIXED,
        },
        reason: reason.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan(n: usize) -> Scan {
        Scan {
            stamp: Time::from_nanos(1_700_000_000_123_456_789),
            frame_id: "laser_front".into(),
            angle_min_rad: -1.5,
            angle_increment_rad: 3.0 / (n as f64 - 1.0),
            time_increment_s: 0.0,
            scan_time_s: 0.1,
            range_min_m: 0.05,
            range_max_m: 30.0,
            ranges_m: (0..n).map(|i| 1.0 + i as f32 * 0.01).collect(),
            intensities: vec![],
        }
    }

    #[test]
    fn scan_round_trips_through_the_wire_type() {
        let s = scan(1080);
        let m = scan_to_msg(&s);
        assert_eq!(m.ranges.len(), 1080);
        assert!((f64::from(m.angle_max) - 1.5).abs() < 1e-5);
        let back = scan_from_msg(&m).expect("valid");
        assert_eq!(back.stamp, s.stamp);
        assert_eq!(back.ranges_m, s.ranges_m);
        assert_eq!(back.frame_id, s.frame_id);
        assert!((back.angle_increment_rad - s.angle_increment_rad).abs() < 1e-7);
    }

    #[test]
    fn malformed_scans_are_errors_naming_the_field() {
        let good = scan_to_msg(&scan(10));
        let mut m = good.clone();
        m.angle_increment = f32::NAN;
        let e = scan_from_msg(&m).expect_err("nan");
        assert!(e.to_string().contains("angle_increment = NaN"), "{e}");
        let mut m = good.clone();
        m.range_max = 0.01;
        assert!(scan_from_msg(&m).is_err());
        let mut m = good.clone();
        m.intensities = vec![1.0; 3];
        assert_eq!(
            scan_from_msg(&m),
            Err(ConvertError::IntensityCount {
                ranges: 10,
                intensities: 3
            })
        );
        // Beams without a return are data, not errors.
        let mut m = good;
        m.ranges[2] = f32::INFINITY;
        m.ranges[3] = f32::NAN;
        assert!(scan_from_msg(&m).is_ok());
    }

    #[test]
    fn weights_round_trip_and_reject_bad_values() {
        let w = PlannerWeights {
            w_time: 1.0,
            w_feasibility: 2.0,
            w_yaw_rate: 3.0,
            w_static: 4.0,
            w_dynamic: 5.0,
        };
        let stamp = Time::from_nanos(42_000_000_001);
        let m = weights_to_msg(&w, WeightSource::Fallback, stamp, "base_link", "no policy");
        assert_eq!(m.source, WeightsMsg::FALLBACK);
        assert_eq!(weights_from_msg(&m), Ok((w, WeightSource::Fallback, stamp)));
        let mut bad = m.clone();
        bad.w_static = -1.0;
        let e = weights_from_msg(&bad).expect_err("negative");
        assert!(e.to_string().contains("w_static = -1"), "{e}");
        let mut bad = m.clone();
        bad.w_dynamic = f64::NAN;
        assert!(weights_from_msg(&bad).is_err());
        let mut bad = m;
        bad.source = 9;
        assert_eq!(
            weights_from_msg(&bad),
            Err(ConvertError::UnknownSource { value: 9 })
        );
    }

    #[test]
    fn time_survives_the_sec_nanosec_split() {
        for n in [0i64, 1, -1, 1_700_000_000_999_999_999, -5_000_000_001] {
            assert_eq!(time_from_msg(&time_to_msg(Time::from_nanos(n))).nanos, n);
        }
    }
}

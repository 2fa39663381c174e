//! Wire messages <-> domain types, once, at the edge. Incoming messages are checked here, so a
//! core never sees a NaN stamp or a scan whose arrays disagree.

use crate::builtin_interfaces::Time as TimeMsg;
use crate::geometry_msgs::{
    Point, Pose, PoseStamped, Quaternion, Transform, TransformStamped, Vector3,
};
use crate::nav_msgs::{MapMetaData, OccupancyGrid, Odometry};
use crate::people_msgs::{People, Person as PersonMsg};
use crate::sensor_msgs::LaserScan;
use crate::std_msgs::Header;
use crate::swan_msgs::{
    PlannerWeights as WeightsMsg, PolyPiece as PieceMsg, PolyTrajectory as TrajectoryMsg,
};
use swan_common::{
    DVec2, GridMap, OdometryReading, PeopleStamped, Person, PlannerWeights, PolyPiece,
    PolyTrajectory, Pose2, Scan, Time, WeightSource, WeightsCommand,
};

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
    #[error("nav_msgs/OccupancyGrid: {cells} cells for {width} x {height}")]
    GridSize {
        width: u32,
        height: u32,
        cells: usize,
    },
    #[error(
        "nav_msgs/OccupancyGrid: the origin is rotated by {yaw_rad} rad; only axis-aligned grids are supported"
    )]
    RotatedGrid { yaw_rad: f64 },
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

/// Weights from the wire, with their stamp. POLICY and FIXED weights must pass
/// [`PlannerWeights::validate`] (finite, >= 0: a negative weight would reward what the planner
/// should avoid); a FALLBACK message carries no weights (its fields are NaN by convention) and
/// tells the planner to use its own defaults.
pub fn weights_from_msg(m: &WeightsMsg) -> Result<(Time, WeightsCommand), ConvertError> {
    let weights = PlannerWeights {
        w_time: m.w_time,
        w_feasibility: m.w_feasibility,
        w_yaw_rate: m.w_yaw_rate,
        w_static: m.w_static,
        w_dynamic: m.w_dynamic,
    };
    let command = match m.source {
        WeightsMsg::POLICY => WeightsCommand::Policy(weights),
        WeightsMsg::FIXED => WeightsCommand::Fixed(weights),
        WeightsMsg::FALLBACK => WeightsCommand::Fallback {
            reason: m.reason.clone(),
        },
        value => return Err(ConvertError::UnknownSource { value }),
    };
    command.validate().map_err(|e| ConvertError::BadField {
        type_name: WEIGHTS,
        field: e.name,
        value: e.value.to_string(),
        allowed: "a finite value >= 0",
    })?;
    Ok((time_from_msg(&m.header.stamp), command))
}

/// A weights message; a fallback's weight fields are NaN (it carries none), its reason is the
/// command's. `reason` is said beside policy and fixed weights (empty for none).
pub fn weights_to_msg(
    stamp: Time,
    frame_id: &str,
    command: &WeightsCommand,
    reason: &str,
) -> WeightsMsg {
    let w = command
        .weights()
        .copied()
        .unwrap_or(PlannerWeights::uniform(f64::NAN));
    WeightsMsg {
        header: header(stamp, frame_id),
        w_time: w.w_time,
        w_feasibility: w.w_feasibility,
        w_yaw_rate: w.w_yaw_rate,
        w_static: w.w_static,
        w_dynamic: w.w_dynamic,
        source: match command.source() {
            WeightSource::Policy => WeightsMsg::POLICY,
            WeightSource::Fallback => WeightsMsg::FALLBACK,
            WeightSource::Fixed => WeightsMsg::FIXED,
        },
        reason: match command {
            WeightsCommand::Fallback { reason } => reason.clone(),
            _ => reason.to_string(),
        },
    }
}

/// The heading (rotation about z) of a quaternion; roll and pitch are ignored, as a planar
/// robot must. The quaternion need not be normalised, but must not be zero or non-finite.
pub fn yaw_from_quaternion(q: &Quaternion, type_name: &'static str) -> Result<f64, ConvertError> {
    let norm2 = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
    if !(norm2.is_finite() && norm2 > 1e-12) {
        return Err(ConvertError::BadField {
            type_name,
            field: "orientation",
            value: format!("({}, {}, {}, {})", q.x, q.y, q.z, q.w),
            allowed: "a finite, non-zero quaternion",
        });
    }
    Ok(q.yaw())
}

pub fn pose_to_msg(p: &Pose2) -> Pose {
    Pose {
        position: Point {
            x: p.x_m,
            y: p.y_m,
            z: 0.0,
        },
        orientation: Quaternion::from_yaw(p.yaw_rad),
    }
}

/// A planar pose from the wire: finite position and a usable orientation.
pub fn pose_from_msg(m: &Pose, type_name: &'static str) -> Result<Pose2, ConvertError> {
    let x = check_finite(type_name, "position.x", m.position.x)?;
    let y = check_finite(type_name, "position.y", m.position.y)?;
    Ok(Pose2::new(
        x,
        y,
        yaw_from_quaternion(&m.orientation, type_name)?,
    ))
}

pub fn pose_stamped_to_msg(stamp: Time, frame_id: &str, p: &Pose2) -> PoseStamped {
    PoseStamped {
        header: header(stamp, frame_id),
        pose: pose_to_msg(p),
    }
}

/// `(stamp, frame, pose)` of a goal or waypoint.
pub fn pose_stamped_from_msg(m: &PoseStamped) -> Result<(Time, String, Pose2), ConvertError> {
    let pose = pose_from_msg(&m.pose, "geometry_msgs/PoseStamped")?;
    Ok((
        time_from_msg(&m.header.stamp),
        m.header.frame_id.clone(),
        pose,
    ))
}

/// `child` placed at `p` in `parent`, as a tf transform.
pub fn transform_to_msg(stamp: Time, parent: &str, child: &str, p: &Pose2) -> TransformStamped {
    TransformStamped {
        header: header(stamp, parent),
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: Vector3 {
                x: p.x_m,
                y: p.y_m,
                z: 0.0,
            },
            rotation: Quaternion::from_yaw(p.yaw_rad),
        },
    }
}

/// `(parent, child, pose of child in parent)` of a tf transform.
pub fn transform_from_msg(m: &TransformStamped) -> Result<(String, String, Pose2), ConvertError> {
    const TF: &str = "geometry_msgs/TransformStamped";
    let x = check_finite(TF, "transform.translation.x", m.transform.translation.x)?;
    let y = check_finite(TF, "transform.translation.y", m.transform.translation.y)?;
    let yaw = yaw_from_quaternion(&m.transform.rotation, TF)?;
    Ok((
        m.header.frame_id.clone(),
        m.child_frame_id.clone(),
        Pose2::new(x, y, yaw),
    ))
}

/// Odometry of a planar base: pose in `frame_id`, forward speed and yaw rate in `child_frame_id`.
pub fn odometry_to_msg(
    stamp: Time,
    frame_id: &str,
    child_frame_id: &str,
    pose: &Pose2,
    speed_mps: f64,
    yaw_rate_radps: f64,
) -> Odometry {
    let mut m = Odometry {
        header: header(stamp, frame_id),
        child_frame_id: child_frame_id.to_string(),
        ..Odometry::default()
    };
    m.pose.pose = pose_to_msg(pose);
    m.twist.twist.linear.x = speed_mps;
    m.twist.twist.angular.z = yaw_rate_radps;
    m
}

pub fn odometry_from_msg(m: &Odometry) -> Result<OdometryReading, ConvertError> {
    const ODOM: &str = "nav_msgs/Odometry";
    let pose = pose_from_msg(&m.pose.pose, ODOM)?;
    let vx = check_finite(ODOM, "twist.twist.linear.x", m.twist.twist.linear.x)?;
    let vy = check_finite(ODOM, "twist.twist.linear.y", m.twist.twist.linear.y)?;
    let wz = check_finite(ODOM, "twist.twist.angular.z", m.twist.twist.angular.z)?;
    Ok(OdometryReading {
        stamp: time_from_msg(&m.header.stamp),
        frame_id: m.header.frame_id.clone(),
        child_frame_id: m.child_frame_id.clone(),
        pose,
        velocity_mps: DVec2::new(vx, vy),
        yaw_rate_radps: wz,
    })
}

/// People for the wire; each person's id is its `name`, and the body radius travels as the
/// tag `radius_m` (people_msgs has no field for it).
pub fn people_to_msg(stamp: Time, frame_id: &str, people: &[Person]) -> People {
    People {
        header: header(stamp, frame_id),
        people: people
            .iter()
            .map(|p| PersonMsg {
                name: p.id.to_string(),
                position: Point {
                    x: p.position_m.x,
                    y: p.position_m.y,
                    z: 0.0,
                },
                velocity: Point {
                    x: p.velocity_mps.x,
                    y: p.velocity_mps.y,
                    z: 0.0,
                },
                reliability: p.reliability,
                tagnames: vec!["radius_m".into()],
                tags: vec![format!("{}", p.radius_m)],
            })
            .collect(),
    }
}

/// People from the wire. A person whose position or velocity is not finite is dropped and
/// counted in the second value; names that are not numbers get ids from their position in the
/// list (offset past `u32::MAX`, so they cannot collide with numeric names), and a missing or
/// bad `radius_m` tag gives `default_radius_m`.
pub fn people_from_msg(m: &People, default_radius_m: f64) -> (PeopleStamped, usize) {
    let mut dropped = 0;
    let mut out = Vec::with_capacity(m.people.len());
    for (i, p) in m.people.iter().enumerate() {
        let pos = DVec2::new(p.position.x, p.position.y);
        let vel = DVec2::new(p.velocity.x, p.velocity.y);
        if !(pos.is_finite() && vel.is_finite()) {
            dropped += 1;
            continue;
        }
        let radius_m = p
            .tagnames
            .iter()
            .position(|t| t == "radius_m")
            .and_then(|k| p.tags.get(k))
            .and_then(|v| v.parse::<f64>().ok())
            .filter(|r| r.is_finite() && *r > 0.0 && *r < 5.0)
            .unwrap_or(default_radius_m);
        let reliability = if p.reliability.is_finite() {
            p.reliability.clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(Person {
            id: p
                .name
                .parse::<u64>()
                .unwrap_or(u64::from(u32::MAX) + i as u64),
            position_m: pos,
            velocity_mps: vel,
            radius_m,
            reliability,
        });
    }
    (
        PeopleStamped {
            stamp: time_from_msg(&m.header.stamp),
            frame_id: m.header.frame_id.clone(),
            people: out,
        },
        dropped,
    )
}

/// An occupancy grid for the wire (origin unrotated, z = 0).
pub fn grid_to_msg(stamp: Time, g: &GridMap<i8>) -> OccupancyGrid {
    OccupancyGrid {
        header: header(stamp, &g.frame_id),
        info: MapMetaData {
            map_load_time: time_to_msg(stamp),
            resolution: g.resolution_m as f32,
            width: g.width as u32,
            height: g.height as u32,
            origin: pose_to_msg(&Pose2::new(g.origin_m.x, g.origin_m.y, 0.0)),
        },
        data: g.data.clone(),
    }
}

/// An occupancy grid from the wire: the cell count must match the size, the resolution be
/// positive and the origin axis-aligned (rotated maps are not used by local planning).
pub fn grid_from_msg(m: &OccupancyGrid) -> Result<(Time, GridMap<i8>), ConvertError> {
    const GRID: &str = "nav_msgs/OccupancyGrid";
    let resolution = f64::from(m.info.resolution);
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(ConvertError::BadField {
            type_name: GRID,
            field: "info.resolution",
            value: resolution.to_string(),
            allowed: "a finite value > 0",
        });
    }
    let cells = (m.info.width as usize).checked_mul(m.info.height as usize);
    if cells != Some(m.data.len()) {
        return Err(ConvertError::GridSize {
            width: m.info.width,
            height: m.info.height,
            cells: m.data.len(),
        });
    }
    let origin = pose_from_msg(&m.info.origin, GRID)?;
    if origin.yaw_rad.abs() > 1e-6 {
        return Err(ConvertError::RotatedGrid {
            yaw_rad: origin.yaw_rad,
        });
    }
    Ok((
        time_from_msg(&m.header.stamp),
        GridMap {
            frame_id: m.header.frame_id.clone(),
            origin_m: origin.position(),
            resolution_m: resolution,
            width: m.info.width as usize,
            height: m.info.height as usize,
            data: m.data.clone(),
        },
    ))
}

/// A trajectory for the wire, positions in `frame_id`.
pub fn trajectory_to_msg(stamp: Time, frame_id: &str, t: &PolyTrajectory) -> TrajectoryMsg {
    TrajectoryMsg {
        header: header(stamp, frame_id),
        start_time: time_to_msg(t.start_time),
        pieces: t
            .pieces
            .iter()
            .map(|p| {
                let mut coefficients = [0.0; 12];
                coefficients[..6].copy_from_slice(&p.coeffs[0]);
                coefficients[6..].copy_from_slice(&p.coeffs[1]);
                PieceMsg {
                    duration: p.duration_s,
                    coefficients,
                }
            })
            .collect(),
    }
}

/// `(stamp, frame, trajectory)` from the wire. An empty trajectory is valid on the wire ("no
/// plan: stop") and comes back with no pieces; anything else must pass
/// [`PolyTrajectory::validate`] (positive durations, finite coefficients).
pub fn trajectory_from_msg(
    m: &TrajectoryMsg,
) -> Result<(Time, String, PolyTrajectory), ConvertError> {
    let t = PolyTrajectory {
        start_time: time_from_msg(&m.start_time),
        pieces: m
            .pieces
            .iter()
            .map(|p| {
                let mut coeffs = [[0.0; 6]; 2];
                coeffs[0].copy_from_slice(&p.coefficients[..6]);
                coeffs[1].copy_from_slice(&p.coefficients[6..]);
                PolyPiece {
                    duration_s: p.duration,
                    coeffs,
                }
            })
            .collect(),
    };
    if !t.pieces.is_empty()
        && let Err(e) = t.validate()
    {
        return Err(ConvertError::BadField {
            type_name: "swan_msgs/PolyTrajectory",
            field: "pieces",
            value: e.to_string(),
            allowed: "positive finite durations and finite coefficients",
        });
    }
    Ok((time_from_msg(&m.header.stamp), m.header.frame_id.clone(), t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_round_trip_and_malformed_grids_are_errors() {
        let mut g = GridMap::new("odom", DVec2::new(-6.0, -6.0), 0.1, 120, 100, 0i8);
        g.data[5] = 100;
        g.data[7] = -1;
        let m = grid_to_msg(Time::from_nanos(3), &g);
        let (t, back) = grid_from_msg(&m).expect("valid");
        assert_eq!(t, Time::from_nanos(3));
        assert_eq!(back.data, g.data);
        assert_eq!((back.width, back.height), (120, 100));
        assert!((back.origin_m - g.origin_m).length() < 1e-12);
        assert!((back.resolution_m - 0.1).abs() < 1e-7);
        let mut bad = m.clone();
        bad.data.pop();
        assert!(matches!(
            grid_from_msg(&bad),
            Err(ConvertError::GridSize { .. })
        ));
        let mut bad = m.clone();
        bad.info.resolution = 0.0;
        assert!(grid_from_msg(&bad).is_err());
        let mut bad = m;
        bad.info.origin.orientation = Quaternion::from_yaw(0.5);
        assert!(matches!(
            grid_from_msg(&bad),
            Err(ConvertError::RotatedGrid { .. })
        ));
    }

    #[test]
    fn trajectories_round_trip_and_bad_pieces_are_errors() {
        let t = PolyTrajectory {
            start_time: Time::from_nanos(42),
            pieces: vec![PolyPiece {
                duration_s: 1.5,
                coeffs: [
                    [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
                    [7.0, 8.0, 9.0, 10.0, 11.0, 12.0],
                ],
            }],
        };
        let m = trajectory_to_msg(Time::from_nanos(40), "odom", &t);
        assert_eq!(m.pieces[0].coefficients[6], 7.0);
        let (_, frame, back) = trajectory_from_msg(&m).expect("valid");
        assert_eq!((frame.as_str(), &back), ("odom", &t));
        let mut bad = m.clone();
        bad.pieces[0].duration = -1.0;
        assert!(trajectory_from_msg(&bad).is_err());
        let mut empty = m;
        empty.pieces.clear();
        assert!(
            trajectory_from_msg(&empty)
                .expect("stop")
                .2
                .pieces
                .is_empty()
        );
    }

    #[test]
    fn poses_transforms_and_odometry_round_trip() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let p = Pose2::new(1.5, -2.0, yaw);
            let back = pose_from_msg(&pose_to_msg(&p), "t").expect("valid");
            assert!((back.x_m - 1.5).abs() < 1e-12 && (back.yaw_rad - yaw).abs() < 1e-12);
            let (parent, child, q) =
                transform_from_msg(&transform_to_msg(Time::ZERO, "odom", "base_link", &p))
                    .expect("valid");
            assert_eq!((parent.as_str(), child.as_str()), ("odom", "base_link"));
            assert!((q.yaw_rad - yaw).abs() < 1e-12);
            let o = odometry_from_msg(&odometry_to_msg(
                Time::from_nanos(5),
                "odom",
                "base_link",
                &p,
                0.7,
                -0.2,
            ))
            .expect("valid");
            assert_eq!(o.stamp, Time::from_nanos(5));
            assert_eq!(o.velocity_mps, DVec2::new(0.7, 0.0));
            assert_eq!(o.yaw_rate_radps, -0.2);
        }
        let mut bad = pose_to_msg(&Pose2::IDENTITY);
        bad.orientation = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert!(pose_from_msg(&bad, "geometry_msgs/Pose").is_err());
        bad.orientation = Quaternion::IDENTITY;
        bad.position.x = f64::NAN;
        let e = pose_from_msg(&bad, "geometry_msgs/Pose").expect_err("nan");
        assert!(e.to_string().contains("position.x"), "{e}");
    }

    #[test]
    fn people_round_trip_and_bad_people_are_dropped() {
        let people = vec![Person {
            id: 7,
            position_m: DVec2::new(1.0, 2.0),
            velocity_mps: DVec2::new(-0.5, 0.25),
            radius_m: 0.3,
            reliability: 1.0,
        }];
        let mut m = people_to_msg(Time::from_nanos(9), "odom", &people);
        let (back, dropped) = people_from_msg(&m, 0.25);
        assert_eq!(
            (back.stamp, back.frame_id.as_str(), dropped),
            (Time::from_nanos(9), "odom", 0)
        );
        assert_eq!(back.people, people);
        m.people.push(PersonMsg {
            name: "legs_3".into(),
            position: Point {
                x: f64::NAN,
                y: 0.0,
                z: 0.0,
            },
            ..PersonMsg::default()
        });
        m.people.push(PersonMsg {
            name: "legs_4".into(),
            reliability: f64::NAN,
            ..PersonMsg::default()
        });
        let (back, dropped) = people_from_msg(&m, 0.25);
        let back = back.people;
        assert_eq!(dropped, 1);
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].radius_m, 0.25);
        assert_eq!(back[1].reliability, 0.0);
        assert!(back[1].id > u64::from(u32::MAX));
    }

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
        let m = weights_to_msg(stamp, "base_link", &WeightsCommand::Policy(w), "");
        assert_eq!(m.source, WeightsMsg::POLICY);
        assert_eq!(weights_from_msg(&m), Ok((stamp, WeightsCommand::Policy(w))));
        let fixed = weights_to_msg(stamp, "", &WeightsCommand::Fixed(w), "a user's");
        assert_eq!(
            (fixed.source, fixed.reason.as_str()),
            (WeightsMsg::FIXED, "a user's")
        );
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
        // A fallback carries no weights (NaN on the wire) and its reason.
        let fb = WeightsCommand::Fallback {
            reason: "maps stale".into(),
        };
        let m = weights_to_msg(stamp, "", &fb, "ignored");
        assert!(m.w_time.is_nan() && m.w_dynamic.is_nan());
        assert_eq!(
            (m.source, m.reason.as_str()),
            (WeightsMsg::FALLBACK, "maps stale")
        );
        assert_eq!(weights_from_msg(&m), Ok((stamp, fb)));
    }

    #[test]
    fn time_survives_the_sec_nanosec_split() {
        for n in [0i64, 1, -1, 1_700_000_000_999_999_999, -5_000_000_001] {
            assert_eq!(time_from_msg(&time_to_msg(Time::from_nanos(n))).nanos, n);
        }
    }
}

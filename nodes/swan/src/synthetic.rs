//! A synthetic lidar for `swan_talker`: a rectangular room with one person walking across it,
//! so a listener sees a plausible, moving scan before the simulator exists.

use swan_common::{DVec2, Scan, Time};

/// What the synthetic lidar sees and how it samples.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomLidar {
    pub frame_id: String,
    pub beams: usize,
    pub fov_rad: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// Room extent along x and y; the lidar sits at its centre, looking along +x.
    pub room_length_m: f64,
    pub room_width_m: f64,
    pub person_radius_m: f64,
    pub person_speed_mps: f64,
    pub scan_time_s: f64,
}

/// Distance along the unit ray `dir` from the origin to the inside wall of the box
/// `[-hx, hx] x [-hy, hy]` (the origin is inside).
fn ray_to_box(dir: DVec2, hx: f64, hy: f64) -> f64 {
    let tx = if dir.x.abs() > 1e-12 {
        hx / dir.x.abs()
    } else {
        f64::INFINITY
    };
    let ty = if dir.y.abs() > 1e-12 {
        hy / dir.y.abs()
    } else {
        f64::INFINITY
    };
    tx.min(ty)
}

/// Distance along the unit ray `dir` from the origin to the circle (`centre`, `r`), if hit in front.
fn ray_to_circle(dir: DVec2, centre: DVec2, r: f64) -> Option<f64> {
    let b = dir.dot(centre);
    let c = centre.length_squared() - r * r;
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let t = b - disc.sqrt();
    (t > 0.0).then_some(t)
}

impl RoomLidar {
    /// Where the person is at `t_s`: walking back and forth along the room, 1 m left of the lidar.
    pub fn person_at(&self, t_s: f64) -> DVec2 {
        let span = (self.room_length_m - 2.0 * self.person_radius_m - 1.0).max(0.0);
        let x = if span > 0.0 && self.person_speed_mps > 0.0 {
            let d = (self.person_speed_mps * t_s).rem_euclid(2.0 * span);
            let along = if d <= span { d } else { 2.0 * span - d };
            -span / 2.0 + along
        } else {
            0.0
        };
        DVec2::new(
            x,
            1.0_f64.min(self.room_width_m / 2.0 - self.person_radius_m),
        )
    }

    /// The scan at ROS time `stamp`; a beam with nothing within `range_max_m` reads `+inf`.
    pub fn scan(&self, stamp: Time) -> Scan {
        let n = self.beams.max(1);
        let inc = if n > 1 {
            self.fov_rad / (n - 1) as f64
        } else {
            0.0
        };
        let angle_min = -self.fov_rad / 2.0;
        let person = self.person_at(stamp.as_secs_f64());
        let (hx, hy) = (self.room_length_m / 2.0, self.room_width_m / 2.0);
        let ranges_m = (0..n)
            .map(|i| {
                let a = angle_min + i as f64 * inc;
                let dir = DVec2::new(a.cos(), a.sin());
                let wall = ray_to_box(dir, hx, hy);
                let r =
                    ray_to_circle(dir, person, self.person_radius_m).map_or(wall, |p| p.min(wall));
                if r > self.range_max_m {
                    f32::INFINITY
                } else {
                    r as f32
                }
            })
            .collect();
        Scan {
            stamp,
            frame_id: self.frame_id.clone(),
            angle_min_rad: angle_min,
            angle_increment_rad: inc,
            time_increment_s: if n > 1 {
                self.scan_time_s / n as f64
            } else {
                0.0
            },
            scan_time_s: self.scan_time_s,
            range_min_m: self.range_min_m,
            range_max_m: self.range_max_m,
            ranges_m,
            intensities: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lidar() -> RoomLidar {
        RoomLidar {
            frame_id: "laser_front".into(),
            beams: 1081,
            fov_rad: 1.5 * std::f64::consts::PI,
            range_min_m: 0.05,
            range_max_m: 30.0,
            room_length_m: 10.0,
            room_width_m: 6.0,
            person_radius_m: 0.25,
            person_speed_mps: 0.8,
            scan_time_s: 0.1,
        }
    }

    #[test]
    fn walls_are_where_the_room_says() {
        let l = lidar();
        let s = l.scan(Time::ZERO);
        assert_eq!(s.ranges_m.len(), 1081);
        // Beam 540 looks straight ahead (+x): the front wall is 5 m away.
        assert!((s.beam_angle_rad(540)).abs() < 1e-12);
        assert!((s.ranges_m[540] - 5.0).abs() < 1e-5, "{}", s.ranges_m[540]);
        // Straight right (-y, angle -pi/2) is the side wall at 3 m; the person walks on the left.
        let right = ((-std::f64::consts::FRAC_PI_2 - s.angle_min_rad) / s.angle_increment_rad)
            .round() as usize;
        assert!(
            (s.ranges_m[right] - 3.0).abs() < 1e-3,
            "{}",
            s.ranges_m[right]
        );
        assert!(
            s.points().count() == 1081,
            "every beam hits something in a closed room"
        );
    }

    #[test]
    fn the_person_moves_and_shadows_the_wall() {
        let l = lidar();
        let p0 = l.person_at(0.0);
        let p1 = l.person_at(1.0);
        assert!(
            (p1.x - p0.x - 0.8).abs() < 1e-9,
            "walks at 0.8 m/s: {p0} -> {p1}"
        );
        // The beam towards the person reads the person (closer than the side wall at 3 m).
        // At 8 s the person is ahead and to the left, inside the field of view.
        let t = Time::from_secs_f64(8.0);
        let p = l.person_at(8.0);
        assert!(p.x > 0.0, "{p}");
        let s = l.scan(t);
        let a = p.y.atan2(p.x);
        let i = ((a - s.angle_min_rad) / s.angle_increment_rad).round() as usize;
        let expected = p.length() - l.person_radius_m;
        assert!(
            (f64::from(s.ranges_m[i]) - expected).abs() < 0.02,
            "{} vs {expected}",
            s.ranges_m[i]
        );
        // It turns at the room's ends instead of walking through the wall.
        for k in 0..200 {
            let p = l.person_at(k as f64 * 0.37);
            assert!(p.x.abs() + l.person_radius_m < 5.0, "{p}");
        }
    }

    #[test]
    fn far_walls_read_infinity_beyond_range_max() {
        let mut l = lidar();
        l.range_max_m = 4.0;
        let s = l.scan(Time::ZERO);
        assert!(s.ranges_m[540].is_infinite());
    }
}

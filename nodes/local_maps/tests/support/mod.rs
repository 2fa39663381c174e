//! A tiny ray-cast world for tests and the benchmark: wall segments and circular legs.
#![allow(dead_code)]

use swan_common::{DVec2, Person, Pose2, Scan, Time};

pub struct World {
    pub walls: Vec<(DVec2, DVec2)>,
    /// Leg circles (centre, radius).
    pub legs: Vec<(DVec2, f64)>,
}

impl World {
    /// A `w` x `h` room centred on the origin, a pillar, and a person whose two legs stand
    /// either side of each of `people`.
    pub fn room(w: f64, h: f64, people: &[DVec2]) -> Self {
        let (x, y) = (w / 2.0, h / 2.0);
        let c = [
            DVec2::new(-x, -y),
            DVec2::new(x, -y),
            DVec2::new(x, y),
            DVec2::new(-x, y),
        ];
        let mut walls: Vec<(DVec2, DVec2)> = (0..4).map(|i| (c[i], c[(i + 1) % 4])).collect();
        // A 0.6 m square pillar.
        let p = [
            DVec2::new(1.5, 1.0),
            DVec2::new(2.1, 1.0),
            DVec2::new(2.1, 1.6),
            DVec2::new(1.5, 1.6),
        ];
        walls.extend((0..4).map(|i| (p[i], p[(i + 1) % 4])));
        let legs = people
            .iter()
            .flat_map(|&q| {
                [
                    (q + DVec2::new(0.0, 0.12), 0.06),
                    (q - DVec2::new(0.0, 0.12), 0.06),
                ]
            })
            .collect();
        Self { walls, legs }
    }

    /// First hit along the ray, if any.
    pub fn cast(&self, o: DVec2, d: DVec2) -> Option<f64> {
        let mut best: Option<f64> = None;
        let mut keep = |t: f64| {
            if t > 1e-9 && best.is_none_or(|b| t < b) {
                best = Some(t);
            }
        };
        for &(a, b) in &self.walls {
            let e = b - a;
            let den = d.perp_dot(e);
            if den.abs() < 1e-12 {
                continue;
            }
            let t = (a - o).perp_dot(e) / den;
            let s = (a - o).perp_dot(d) / den;
            if (0.0..=1.0).contains(&s) {
                keep(t);
            }
        }
        for &(c, r) in &self.legs {
            let f = o - c;
            let b = f.dot(d);
            let disc = b * b - (f.length_squared() - r * r);
            if disc >= 0.0 {
                keep(-b - disc.sqrt());
            }
        }
        best
    }

    /// A scan of `n` beams over `fov_rad`, centred on the lidar's x axis, from a lidar at
    /// `sensor` (in the world frame). Misses read `+inf`.
    pub fn scan(
        &self,
        sensor: Pose2,
        n: usize,
        fov_rad: f64,
        range_max_m: f64,
        stamp: Time,
    ) -> Scan {
        let inc = fov_rad / n as f64;
        let amin = -fov_rad / 2.0 + inc / 2.0;
        let ranges = (0..n)
            .map(|i| {
                let a = sensor.yaw_rad + amin + i as f64 * inc;
                match self.cast(sensor.position(), DVec2::new(a.cos(), a.sin())) {
                    Some(t) if t <= range_max_m => t as f32,
                    _ => f32::INFINITY,
                }
            })
            .collect();
        Scan {
            stamp,
            frame_id: "laser".into(),
            angle_min_rad: amin,
            angle_increment_rad: inc,
            time_increment_s: 0.0,
            scan_time_s: 0.1,
            range_min_m: 0.05,
            range_max_m,
            ranges_m: ranges,
            intensities: vec![],
        }
    }
}

pub fn person(id: u64, p: DVec2, v: DVec2) -> Person {
    Person {
        id,
        position_m: p,
        velocity_mps: v,
        radius_m: 0.3,
        reliability: 1.0,
    }
}

/// The delivery robot's two lidars in `base_link`: front facing forward, rear facing back.
pub const FRONT_MOUNT: Pose2 = Pose2::new(0.45, 0.0, 0.0);
pub const REAR_MOUNT: Pose2 = Pose2::new(-0.15, 0.0, std::f64::consts::PI);
/// 540 beams over 270 degrees, as the benchmark's lidars.
pub const BEAMS: usize = 540;
pub const FOV_RAD: f64 = 1.5 * std::f64::consts::PI;

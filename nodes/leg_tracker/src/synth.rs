//! A minimal labelled 2D lidar ray caster over walls and circles, for this crate's tests and
//! benchmark, where a scene must be written in a few lines and checked by hand. The
//! simulator (`swan-sim`) is the real scan source for training and evaluation.

use crate::training::BeamLabel;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use swan_common::{DVec2, Pose2, Scan, Time};

/// A circle in the world: a leg, a skirt, a post.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    pub centre_m: DVec2,
    pub radius_m: f64,
    pub label: BeamLabel,
}

/// Walls (segments, always static) and circles, in odom.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct World {
    pub walls: Vec<(DVec2, DVec2)>,
    pub circles: Vec<Circle>,
}

/// A lidar model: field of view centred on the lidar's x axis, beams, noise, edge effects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lidar {
    pub fov_rad: f64,
    pub increment_rad: f64,
    pub range_max_m: f64,
    pub rate_hz: f64,
    /// Gaussian range noise, metres.
    pub range_noise_std_m: f64,
    /// Probability that a beam at a depth edge returns a blend of both surfaces.
    pub mixed_pixel_probability: f64,
}

impl Default for Lidar {
    fn default() -> Self {
        Self {
            fov_rad: 270f64.to_radians(),
            increment_rad: 0.5f64.to_radians(),
            range_max_m: 20.0,
            rate_hz: 10.0,
            range_noise_std_m: 0.01,
            mixed_pixel_probability: 0.0,
        }
    }
}

fn ray_segment(o: DVec2, d: DVec2, a: DVec2, b: DVec2) -> Option<f64> {
    let e = b - a;
    let den = d.perp_dot(e);
    if den.abs() < 1e-12 {
        return None;
    }
    let t = (a - o).perp_dot(e) / den;
    let u = (a - o).perp_dot(d) / den;
    (t > 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
}

fn ray_circle(o: DVec2, d: DVec2, c: DVec2, r: f64) -> Option<f64> {
    let oc = o - c;
    let b = oc.dot(d);
    let disc = b * b - (oc.length_squared() - r * r);
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t > 0.0).then_some(t)
}

/// Casts one scan of `world` from `mount` on a robot at `robot` (held for the scan's
/// duration), returning the scan and what each beam hit.
pub fn cast(
    world: &World,
    robot: Pose2,
    mount: Pose2,
    frame_id: &str,
    stamp: Time,
    lidar: &Lidar,
    rng: &mut ChaCha8Rng,
) -> (Scan, Vec<BeamLabel>) {
    let pose = robot.compose(&mount);
    let n = (lidar.fov_rad / lidar.increment_rad).round().max(1.0) as usize;
    let amin = -0.5 * (n - 1) as f64 * lidar.increment_rad;
    let o = pose.position();
    let noise = Normal::new(0.0, lidar.range_noise_std_m.max(0.0)).ok();
    let mut ranges = Vec::with_capacity(n);
    let mut labels = Vec::with_capacity(n);
    for i in 0..n {
        let a = pose.yaw_rad + amin + i as f64 * lidar.increment_rad;
        let d = DVec2::new(a.cos(), a.sin());
        let mut best = (f64::INFINITY, BeamLabel::Unknown);
        for &(a, b) in &world.walls {
            if let Some(t) = ray_segment(o, d, a, b)
                && t < best.0
            {
                best = (t, BeamLabel::Static);
            }
        }
        for c in &world.circles {
            if let Some(t) = ray_circle(o, d, c.centre_m, c.radius_m)
                && t < best.0
            {
                best = (t, c.label);
            }
        }
        if best.0 <= lidar.range_max_m {
            let e = noise.map_or(0.0, |n| n.sample(rng));
            ranges.push((best.0 + e) as f32);
            labels.push(best.1);
        } else {
            ranges.push(f32::INFINITY);
            labels.push(BeamLabel::Unknown);
        }
    }
    let mut scan = Scan {
        stamp,
        frame_id: frame_id.into(),
        angle_min_rad: amin,
        angle_increment_rad: lidar.increment_rad,
        time_increment_s: 1.0 / lidar.rate_hz / (std::f64::consts::TAU / lidar.increment_rad),
        scan_time_s: 1.0 / lidar.rate_hz,
        range_min_m: 0.05,
        range_max_m: lidar.range_max_m,
        ranges_m: ranges,
        intensities: vec![],
    };
    crate::training::add_mixed_pixels(&mut scan, &mut labels, lidar.mixed_pixel_probability, rng);
    (scan, labels)
}

/// The two legs of person `id` standing at `centre` facing `heading`, at gait phase `phase`
/// (radians; the legs are together at 0 and pi/2 apart), with stride `stride_m`.
pub fn legs(
    id: u64,
    centre: DVec2,
    heading: DVec2,
    phase: f64,
    stride_m: f64,
    radius_m: f64,
) -> [Circle; 2] {
    let dir = heading.normalize_or(DVec2::X);
    let side = dir.perp() * 0.09;
    let swing = dir * 0.5 * stride_m * phase.sin();
    let label = BeamLabel::Person(id);
    [
        Circle {
            centre_m: centre + side + swing,
            radius_m,
            label,
        },
        Circle {
            centre_m: centre - side - swing,
            radius_m,
            label,
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn a_wall_at_known_distance() {
        let w = World {
            walls: vec![(DVec2::new(2.0, -5.0), DVec2::new(2.0, 5.0))],
            circles: vec![],
        };
        let l = Lidar {
            range_noise_std_m: 0.0,
            ..Lidar::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (s, lab) = cast(
            &w,
            Pose2::IDENTITY,
            Pose2::IDENTITY,
            "l",
            Time::ZERO,
            &l,
            &mut rng,
        );
        let mid = s.ranges_m.len() / 2;
        assert!((s.ranges_m[mid] - 2.0).abs() < 1e-3, "{}", s.ranges_m[mid]);
        assert_eq!(lab[mid], BeamLabel::Static);
        assert_eq!(s.ranges_m[0], f32::INFINITY, "looking backwards");
    }
}

//! 2D lidars: rays against walls, obstacle edges and people's legs (not their bodies: a
//! lidar mounted at shin height sees legs), with range limits and seeded Gaussian noise.
//!
//! Instead of marching each beam through a grid, every edge and leg is "rasterised" into the
//! beams its angular extent covers, and each covered beam gets one ray-line (or ray-circle)
//! intersection. The work per scan is the number of (beam, primitive) overlaps, a few times
//! the beam count in indoor scenes, so a 541-beam scan costs microseconds.
//!
//! The scan is taken at one instant (no motion distortion within the 0.1 s sweep); REP 117
//! conventions: `+inf` for no return (including returns beyond `range_max_m`), `-inf` for a
//! return closer than `range_min_m`.

use crate::crowd::Pedestrian;
use crate::world::{StaticId, World};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use swan_common::params::{Violation, check_positive, check_range, check_range_int};
use swan_common::{DVec2, Pose2, Scan, Time, wrap_angle};

/// One lidar: where it sits on the robot and what it measures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarParams {
    /// TF frame of the scan (`laser_front`, `laser_rear`).
    pub frame_id: String,
    /// Mount position in `base_link`, x forward, metres.
    pub mount_x_m: f64,
    /// Mount position in `base_link`, y left, metres.
    pub mount_y_m: f64,
    /// Mount heading in `base_link`, radians (CCW).
    pub mount_yaw_rad: f64,
    /// Field of view, centred on the lidar's x axis, radians.
    pub fov_rad: f64,
    /// Number of beams, spread evenly over the field of view (both edges included).
    pub beams: i64,
    /// Shortest measurable range, metres (closer returns read -inf).
    pub range_min_m: f64,
    /// Longest measurable range, metres (farther returns read +inf).
    pub range_max_m: f64,
    /// Standard deviation of the Gaussian range noise, metres.
    pub range_noise_std_m: f64,
    /// Scan rate, Hz (must divide the physics rate).
    pub rate_hz: f64,
    /// Probability that a beam which hit something returns nothing (dark or shiny surfaces,
    /// sunlight): it reads +inf. 0: none.
    pub dropout_probability: f64,
    /// Probability that a beam at a depth edge (a jump of more than `MIXED_PIXEL_JUMP_M` to a
    /// neighbour) reads a range between the near and the far surface, as a beam that straddles
    /// the edge does: the ghost points behind a leg or a door frame. 0: none.
    pub mixed_pixel_probability: f64,
}

/// A depth jump between neighbouring beams larger than this is an edge for mixed pixels, m.
pub const MIXED_PIXEL_JUMP_M: f64 = 0.3;

impl LidarParams {
    /// Front-left corner of the default footprint, looking 45 deg left of forward.
    pub fn default_front() -> Self {
        Self {
            frame_id: "laser_front".into(),
            mount_x_m: 0.8,
            mount_y_m: 0.3,
            mount_yaw_rad: std::f64::consts::FRAC_PI_4,
            ..Self::default()
        }
    }

    /// Rear-right corner of the default footprint, looking 135 deg right of forward.
    pub fn default_rear() -> Self {
        Self {
            frame_id: "laser_rear".into(),
            mount_x_m: -0.15,
            mount_y_m: -0.3,
            mount_yaw_rad: -3.0 * std::f64::consts::FRAC_PI_4,
            ..Self::default()
        }
    }

    /// `base_link -> frame_id`, for `/tf_static`.
    pub fn mount_pose(&self) -> Pose2 {
        Pose2::new(self.mount_x_m, self.mount_y_m, self.mount_yaw_rad)
    }

    pub fn angle_min_rad(&self) -> f64 {
        -0.5 * self.fov_rad
    }

    pub fn angle_increment_rad(&self) -> f64 {
        if self.beams > 1 {
            self.fov_rad / (self.beams - 1) as f64
        } else {
            0.0
        }
    }

    pub fn check(&self) -> Result<(), Violation> {
        if self.frame_id.is_empty() {
            return Err(Violation::new("frame_id", "\"\"", "a non-empty frame name"));
        }
        check_range("mount_x_m", self.mount_x_m, -10.0, 10.0)?;
        check_range("mount_y_m", self.mount_y_m, -10.0, 10.0)?;
        check_range("mount_yaw_rad", self.mount_yaw_rad, -TAU, TAU)?;
        check_range("fov_rad", self.fov_rad, 0.01, TAU * 0.9999)?;
        check_range_int("beams", self.beams, 2, 100_000)?;
        check_range("range_min_m", self.range_min_m, 0.0, 10.0)?;
        check_range(
            "range_max_m",
            self.range_max_m,
            self.range_min_m + 0.01,
            200.0,
        )?;
        check_range("range_noise_std_m", self.range_noise_std_m, 0.0, 1.0)?;
        check_range("dropout_probability", self.dropout_probability, 0.0, 1.0)?;
        check_range(
            "mixed_pixel_probability",
            self.mixed_pixel_probability,
            0.0,
            1.0,
        )?;
        check_positive("rate_hz", self.rate_hz)
    }
}

impl Default for LidarParams {
    fn default() -> Self {
        Self {
            frame_id: "laser".into(),
            mount_x_m: 0.0,
            mount_y_m: 0.0,
            mount_yaw_rad: 0.0,
            fov_rad: 270f64.to_radians(),
            beams: 541,
            range_min_m: 0.05,
            range_max_m: 25.0,
            range_noise_std_m: 0.01,
            rate_hz: 10.0,
            dropout_probability: 0.0,
            mixed_pixel_probability: 0.0,
        }
    }
}

/// What a beam hit, for the leg tracker's training data.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BeamLabel {
    NoReturn,
    Static(StaticId),
    /// `leg` 0 is the left leg, 1 the right.
    Leg {
        person_id: u64,
        leg: u8,
    },
}

/// A scan with the ground truth of every beam.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledScan {
    pub scan: Scan,
    pub labels: Vec<BeamLabel>,
}

/// A lidar with its beam directions precomputed.
#[derive(Clone, Debug)]
pub struct Lidar {
    pub params: LidarParams,
    dirs: Vec<DVec2>,
}

impl Lidar {
    pub fn new(params: LidarParams) -> Self {
        let n = params.beams.max(0) as usize;
        let (a0, inc) = (params.angle_min_rad(), params.angle_increment_rad());
        let dirs = (0..n)
            .map(|k| {
                let a = a0 + k as f64 * inc;
                DVec2::new(a.cos(), a.sin())
            })
            .collect();
        Self { params, dirs }
    }

    /// Beam indices whose angle lies in the CCW arc `[lo, lo + span]` (sensor frame).
    fn beams_in_arc(&self, lo: f64, span: f64, mut f: impl FnMut(usize)) {
        let inc = self.params.angle_increment_rad();
        let n = self.dirs.len();
        if n == 0 || inc <= 0.0 {
            return;
        }
        let u = (lo - self.params.angle_min_rad()).rem_euclid(TAU);
        let last = (n - 1) as f64;
        for shift in [0.0, -TAU] {
            let a = u + shift;
            let b = a + span;
            if b < 0.0 || a > last * inc {
                continue;
            }
            let k0 = (a / inc).ceil().max(0.0) as usize;
            let k1 = (b / inc).floor().min(last);
            if k1 < 0.0 {
                continue;
            }
            for k in k0..=(k1 as usize) {
                f(k);
            }
        }
    }

    /// Distances along every beam to the nearest edge or leg, without noise or range limits,
    /// from a lidar at world pose `sensor`.
    pub fn trace(
        &self,
        world: &World,
        people: &[Pedestrian],
        sensor: &Pose2,
        ranges: &mut Vec<f64>,
        labels: &mut Vec<BeamLabel>,
    ) {
        let n = self.dirs.len();
        ranges.clear();
        ranges.resize(n, f64::INFINITY);
        labels.clear();
        labels.resize(n, BeamLabel::NoReturn);
        let rmax = self.params.range_max_m;
        let origin = sensor.position();
        // One rotation for every point of the scan instead of a sin/cos per point.
        let inv_rot = DVec2::new(sensor.yaw_rad.cos(), -sensor.yaw_rad.sin());
        let to_sensor = |p: DVec2| inv_rot.rotate(p - origin);
        for (seg, id) in world.segments.iter().zip(&world.segment_owner) {
            if seg.distance(origin) > rmax {
                continue;
            }
            let p = to_sensor(seg.a);
            let q = to_sensor(seg.b);
            let e = q - p;
            let pe = p.perp_dot(e);
            if pe.abs() < 1e-12 {
                // The lidar lies on the edge's line: it sees the edge side-on, as a point.
                continue;
            }
            let ap = p.y.atan2(p.x);
            let aq = q.y.atan2(q.x);
            let d = wrap_angle(aq - ap);
            let (lo, span) = if d >= 0.0 { (ap, d) } else { (aq, -d) };
            let dirs = &self.dirs;
            self.beams_in_arc(lo, span, |k| {
                let dir = dirs[k];
                let den = dir.perp_dot(e);
                if den.abs() < 1e-15 {
                    return;
                }
                let t = pe / den;
                let s = p.perp_dot(dir) / den;
                if t > 0.0 && (-1e-9..=1.0 + 1e-9).contains(&s) && t < ranges[k] {
                    ranges[k] = t;
                    labels[k] = BeamLabel::Static(*id);
                }
            });
        }
        for person in people {
            if (person.position_m - origin).length() > rmax + 1.0 {
                continue;
            }
            for (leg, (&c_world, &r)) in person.legs_m.iter().zip(&person.leg_radius_m).enumerate()
            {
                let c = to_sensor(c_world);
                let dist2 = c.length_squared();
                if dist2 <= r * r {
                    continue;
                }
                let dist = dist2.sqrt();
                let half = (r / dist).asin();
                let ac = c.y.atan2(c.x);
                let dirs = &self.dirs;
                let label = BeamLabel::Leg {
                    person_id: person.id,
                    leg: leg as u8,
                };
                self.beams_in_arc(ac - half, 2.0 * half, |k| {
                    let b = dirs[k].dot(c);
                    let disc = b * b - (dist2 - r * r);
                    if disc < 0.0 {
                        return;
                    }
                    let t = b - disc.sqrt();
                    if t > 0.0 && t < ranges[k] {
                        ranges[k] = t;
                        labels[k] = label;
                    }
                });
            }
        }
    }

    /// A full scan from a robot at `robot_pose`, with noise from `rng` and range limits.
    pub fn scan(
        &self,
        world: &World,
        people: &[Pedestrian],
        robot_pose: &Pose2,
        rng: &mut ChaCha8Rng,
        stamp: Time,
    ) -> LabelledScan {
        let sensor = robot_pose.compose(&self.params.mount_pose());
        let mut ranges = Vec::new();
        let mut labels = Vec::new();
        self.trace(world, people, &sensor, &mut ranges, &mut labels);
        let p = &self.params;
        let mut out: Vec<f32> = ranges
            .iter()
            .zip(labels.iter_mut())
            .map(|(&t, label)| {
                if !t.is_finite() {
                    return f32::INFINITY;
                }
                let noise: f64 = if p.range_noise_std_m > 0.0 {
                    let z: f64 = StandardNormal.sample(rng);
                    z * p.range_noise_std_m
                } else {
                    0.0
                };
                let r = t + noise;
                if r > p.range_max_m {
                    *label = BeamLabel::NoReturn;
                    f32::INFINITY
                } else if r < p.range_min_m {
                    f32::NEG_INFINITY
                } else {
                    r as f32
                }
            })
            .collect();
        // Draws only when asked for, so the default scans keep their noise stream.
        if p.mixed_pixel_probability > 0.0 {
            mix_edge_pixels(&mut out, p.mixed_pixel_probability, p.range_max_m, rng);
        }
        if p.dropout_probability > 0.0 {
            for (r, label) in out.iter_mut().zip(labels.iter_mut()) {
                if r.is_finite() && rng.random::<f64>() < p.dropout_probability {
                    *r = f32::INFINITY;
                    *label = BeamLabel::NoReturn;
                }
            }
        }
        LabelledScan {
            scan: Scan {
                stamp,
                frame_id: p.frame_id.clone(),
                angle_min_rad: p.angle_min_rad(),
                angle_increment_rad: p.angle_increment_rad(),
                time_increment_s: 0.0,
                scan_time_s: 1.0 / p.rate_hz,
                range_min_m: p.range_min_m,
                range_max_m: p.range_max_m,
                ranges_m: out,
                intensities: Vec::new(),
            },
            labels,
        }
    }
}

/// Mixed pixels: each beam on the near side of a depth edge reads, with probability `p`, a range
/// drawn uniformly between the two surfaces (judged on the ranges before any is changed). Its
/// label stays the near object's: the beam's edge is on it.
fn mix_edge_pixels(ranges: &mut [f32], p: f64, range_max_m: f64, rng: &mut ChaCha8Rng) {
    let before = ranges.to_vec();
    for i in 0..before.len() {
        let r = before[i];
        if !r.is_finite() {
            continue;
        }
        // The far side: a neighbour much farther, or nothing behind (the range limit).
        let far = [i.checked_sub(1), (i + 1 < before.len()).then_some(i + 1)]
            .into_iter()
            .flatten()
            .map(|j| {
                let q = before[j];
                if q == f32::INFINITY {
                    range_max_m
                } else {
                    f64::from(q)
                }
            })
            .filter(|q| q - f64::from(r) > MIXED_PIXEL_JUMP_M)
            .fold(None, |acc: Option<f64>, q| {
                Some(acc.map_or(q, |a| a.min(q)))
            });
        if let Some(far) = far
            && rng.random::<f64>() < p
        {
            let u: f64 = rng.random();
            ranges[i] = (f64::from(r) + u * (far - f64::from(r))) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crowd::{CrowdParams, CrowdState};
    use rand::SeedableRng;
    use std::path::Path;

    fn box_world() -> World {
        let text = r#"
name: box
bounds: [-10, -10, 10, 10]
walls:
  - points: [[5, -8], [5, 8]]
robot:
  starts: [[0, 0, 0]]
  goals: [[3, 0]]
"#;
        World::from_yaml(text, Path::new("box.yaml")).expect("scene")
    }

    fn exact(beams: i64) -> Lidar {
        Lidar::new(LidarParams {
            range_noise_std_m: 0.0,
            beams,
            ..LidarParams::default()
        })
    }

    #[test]
    fn wall_at_known_distance() {
        let w = box_world();
        let l = exact(541);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let s = l.scan(&w, &[], &Pose2::IDENTITY, &mut rng, Time::ZERO);
        assert_eq!(s.scan.ranges_m.len(), 541);
        for i in 0..541 {
            let a = s.scan.beam_angle_rad(i);
            let r = s.scan.ranges_m[i] as f64;
            // The wall x = 5 spans y in [-8, 8]: seen at |angle| < atan(8/5).
            if a.abs() < (8.0f64 / 5.0).atan() - 1e-6 {
                assert!((r - 5.0 / a.cos()).abs() < 1e-5, "beam {i} angle {a}: {r}");
                assert_eq!(s.labels[i], BeamLabel::Static(StaticId::Wall(0)));
            } else if a.abs() > (8.0f64 / 5.0).atan() + 1e-6 {
                assert!(r.is_infinite() && r > 0.0, "beam {i} angle {a}: {r}");
                assert_eq!(s.labels[i], BeamLabel::NoReturn);
            }
        }
        // Mounted 45 deg left and shifted: the beam at -45 deg looks straight at the wall.
        let m = Lidar::new(LidarParams {
            mount_x_m: 1.0,
            mount_yaw_rad: std::f64::consts::FRAC_PI_4,
            range_noise_std_m: 0.0,
            ..LidarParams::default()
        });
        let s = m.scan(&w, &[], &Pose2::new(0.0, 0.0, 0.0), &mut rng, Time::ZERO);
        let k = 180; // -135 + 180 * 0.5 = -45 deg
        assert!((s.scan.beam_angle_rad(k) + std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!((s.scan.ranges_m[k] as f64 - 4.0).abs() < 1e-5);
    }

    #[test]
    fn range_limits_and_noise() {
        let w = box_world();
        let l = Lidar::new(LidarParams {
            range_max_m: 4.0,
            range_noise_std_m: 0.0,
            ..LidarParams::default()
        });
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let s = l.scan(&w, &[], &Pose2::IDENTITY, &mut rng, Time::ZERO);
        assert!(s.scan.ranges_m.iter().all(|r| *r == f32::INFINITY));
        let l = Lidar::new(LidarParams {
            range_min_m: 6.0,
            range_max_m: 20.0,
            range_noise_std_m: 0.0,
            ..LidarParams::default()
        });
        let s = l.scan(&w, &[], &Pose2::IDENTITY, &mut rng, Time::ZERO);
        assert_eq!(s.scan.ranges_m[270], f32::NEG_INFINITY);
        let noisy = Lidar::new(LidarParams::default());
        let s = noisy.scan(&w, &[], &Pose2::IDENTITY, &mut rng, Time::ZERO);
        let err: Vec<f64> = (200..341)
            .map(|i| s.scan.ranges_m[i] as f64 - 5.0 / s.scan.beam_angle_rad(i).cos())
            .collect();
        let mean = err.iter().sum::<f64>() / err.len() as f64;
        let sd = (err.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / err.len() as f64).sqrt();
        assert!(
            mean.abs() < 0.004 && (sd - 0.01).abs() < 0.003,
            "{mean} {sd}"
        );
    }

    /// A leg 2 m ahead (bearing 0) in front of a wall 5 m ahead, scanned with `params`.
    fn leg_before_wall(params: LidarParams, seed: u64) -> LabelledScan {
        let w = box_world();
        let text = "name: p\nbounds: [-10, -10, 10, 10]\npedestrians:\n  - route: [[2, 2], [2, 4]]\nrobot:\n  starts: [[0, 0, 0]]\n  goals: [[3, 0]]\n";
        let wp = World::from_yaml(text, Path::new("p.yaml")).expect("scene");
        let mut crowd = CrowdState::spawn(&CrowdParams::default(), &wp, 0, &[]);
        crowd.people[0].legs_m = [DVec2::new(2.0, 0.0), DVec2::new(-3.0, 0.5)];
        crowd.people[0].leg_radius_m = [0.08, 0.08];
        let l = Lidar::new(params);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        l.scan(&w, &crowd.people, &Pose2::IDENTITY, &mut rng, Time::ZERO)
    }

    #[test]
    fn mixed_pixels_put_ghost_returns_between_a_leg_and_the_wall_behind() {
        let exact = LidarParams {
            range_noise_std_m: 0.0,
            ..LidarParams::default()
        };
        let clean = leg_before_wall(exact.clone(), 1);
        let mixed = leg_before_wall(
            LidarParams {
                mixed_pixel_probability: 1.0,
                ..exact.clone()
            },
            1,
        );
        let changed: Vec<usize> = (0..clean.scan.ranges_m.len())
            .filter(|&i| clean.scan.ranges_m[i] != mixed.scan.ranges_m[i])
            .collect();
        // The two edge beams of the leg (ghosts towards the wall behind it) and the last beam at
        // each end of the wall (ghosts towards the range limit), nothing else.
        let on_leg: Vec<usize> = changed
            .iter()
            .copied()
            .filter(|&i| matches!(clean.labels[i], BeamLabel::Leg { .. }))
            .collect();
        assert_eq!((on_leg.len(), changed.len()), (2, 4), "{changed:?}");
        for &i in &on_leg {
            let (near, r) = (clean.scan.ranges_m[i], mixed.scan.ranges_m[i]);
            assert!(r >= near && r <= 5.0 + 1e-4, "beam {i}: {near} -> {r}");
            assert_eq!(mixed.labels[i], clean.labels[i]);
        }
        // Off by default: the same draws as without the knob.
        let default = leg_before_wall(LidarParams::default(), 3);
        let zero = leg_before_wall(
            LidarParams {
                mixed_pixel_probability: 0.0,
                dropout_probability: 0.0,
                ..LidarParams::default()
            },
            3,
        );
        assert_eq!(default, zero);
    }

    #[test]
    fn dropouts_lose_returns_at_their_rate() {
        let params = LidarParams {
            dropout_probability: 0.3,
            ..LidarParams::default()
        };
        let clean = leg_before_wall(LidarParams::default(), 2);
        let (mut seen, mut lost) = (0usize, 0usize);
        for seed in 0..20 {
            let s = leg_before_wall(params.clone(), seed);
            for (i, r) in s.scan.ranges_m.iter().enumerate() {
                if clean.scan.ranges_m[i].is_finite() {
                    seen += 1;
                    if r.is_infinite() {
                        lost += 1;
                        assert_eq!(s.labels[i], BeamLabel::NoReturn);
                    }
                }
            }
        }
        let rate = lost as f64 / seen as f64;
        assert!((rate - 0.3).abs() < 0.03, "{rate} of {seen}");
    }

    #[test]
    fn leg_at_known_bearing() {
        let w = box_world();
        // A hand-placed person whose left leg is at bearing 30 deg, 2 m away.
        let text = "name: p\nbounds: [-10, -10, 10, 10]\npedestrians:\n  - route: [[2, 2], [2, 4]]\nrobot:\n  starts: [[0, 0, 0]]\n  goals: [[3, 0]]\n";
        let wp = World::from_yaml(text, Path::new("p.yaml")).expect("scene");
        let mut crowd = CrowdState::spawn(&CrowdParams::default(), &wp, 0, &[]);
        let bearing = 30f64.to_radians();
        let c = DVec2::new(bearing.cos(), bearing.sin()) * 2.0;
        let r = 0.08;
        crowd.people[0].legs_m = [c, DVec2::new(-3.0, 0.5)];
        crowd.people[0].leg_radius_m = [r, r];
        let l = exact(541);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let s = l.scan(&w, &crowd.people, &Pose2::IDENTITY, &mut rng, Time::ZERO);
        let hits: Vec<usize> = (0..541)
            .filter(|&i| {
                matches!(
                    s.labels[i],
                    BeamLabel::Leg {
                        person_id: 0,
                        leg: 0
                    }
                )
            })
            .collect();
        // Angular half-width asin(0.08 / 2) = 2.29 deg: 9 beams at 0.5 deg.
        assert_eq!(hits.len(), 9, "{hits:?}");
        let mid = hits[4];
        assert!((s.scan.beam_angle_rad(mid) - bearing).abs() < 1e-9);
        assert!((s.scan.ranges_m[mid] as f64 - (2.0 - r)).abs() < 1e-6);
        // The right leg is behind the lidar, outside its 270 deg field of view.
        let right = (0..541)
            .filter(|&i| matches!(s.labels[i], BeamLabel::Leg { leg: 1, .. }))
            .count();
        assert_eq!(right, 0);
        // The body (radius 0.25 m around the route) is not an obstacle: beams between the
        // legs' bearings and the body's pass to the wall or to nothing.
        let body = crowd.people[0].position_m;
        let k = ((body.y.atan2(body.x) - s.scan.angle_min_rad) / s.scan.angle_increment_rad).round()
            as usize;
        assert!(
            !matches!(s.labels[k], BeamLabel::Leg { .. })
                || (s.scan.ranges_m[k] as f64) < body.length() - 0.2
        );
    }

    #[test]
    fn wrap_around_the_back() {
        // Rear lidar looks backwards: the wall at x = 5 is behind it.
        let w = box_world();
        let l = Lidar::new(LidarParams {
            mount_yaw_rad: std::f64::consts::PI,
            range_noise_std_m: 0.0,
            ..LidarParams::default()
        });
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let s = l.scan(&w, &[], &Pose2::IDENTITY, &mut rng, Time::ZERO);
        // Beams within 135 deg of backwards: the wall is seen at world angles within
        // +-atan(8/5) = 58 deg, i.e. sensor angles beyond +-122 deg: near both FOV edges.
        let first = s.scan.ranges_m[0] as f64; // sensor angle -135 -> world +45 deg
        assert!(
            (first - 5.0 / 45f64.to_radians().cos()).abs() < 1e-4,
            "{first}"
        );
        let last = s.scan.ranges_m[540] as f64;
        assert!((last - first).abs() < 1e-4);
        assert!(s.scan.ranges_m[270].is_infinite());
    }

    proptest::proptest! {
        /// From anywhere inside a rectangular room, facing anywhere, every beam reads the
        /// analytic distance from the sensor to the room's boundary along that beam.
        #[test]
        fn every_beam_matches_the_analytic_room(x in -4.5..4.5f64, y in -2.5..2.5f64, yaw in -3.2..3.2f64) {
            let text = "name: room\nbounds: [-6, -4, 6, 4]\nwalls:\n  - points: [[-5, -3], [5, -3], [5, 3], [-5, 3]]\n    closed: true\nrobot:\n  starts: [[0, 0, 0]]\n  goals: [[1, 0]]\n";
            let w = World::from_yaml(text, Path::new("room.yaml")).expect("scene");
            let l = exact(181);
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            let s = l.scan(&w, &[], &Pose2::new(x, y, yaw), &mut rng, Time::ZERO);
            for i in 0..181 {
                let a = yaw + s.scan.beam_angle_rad(i);
                let d = DVec2::new(a.cos(), a.sin());
                let tx = if d.x > 0.0 { (5.0 - x) / d.x } else if d.x < 0.0 { (-5.0 - x) / d.x } else { f64::INFINITY };
                let ty = if d.y > 0.0 { (3.0 - y) / d.y } else if d.y < 0.0 { (-3.0 - y) / d.y } else { f64::INFINITY };
                let expect = tx.min(ty);
                proptest::prop_assert!((s.scan.ranges_m[i] as f64 - expect).abs() < 1e-4 * expect.max(1.0),
                    "beam {} reads {} expected {}", i, s.scan.ranges_m[i], expect);
            }
        }
    }
}

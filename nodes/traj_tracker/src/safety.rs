//! Obstacle stop zone: the footprint swept along the commanded motion, plus the authors'
//! near-field cone. Geometry only; the latch and the braking live in the tracker.
//!
//! The zone is the set of points the (laterally inflated) footprint covers while `base_link`
//! travels `zone_length_m` along the arc of the command's curvature, forwards or backwards as
//! the command goes, where
//! `zone_length_m = zone_base_m + v (reaction_time_s + scan_age_s) + v^2 / (2 brake_decel)`:
//! the distance covered before the brake acts, while the obstacle points age, and while
//! braking. A diff-drive base turning on the spot sweeps its footprint through the angle it
//! turns in the same time instead. A point the footprint already overlaps counts only against
//! motions that do not draw the footprint away from it. [`clear_speed_mps`] gives the highest
//! speed whose zone is clear, for the tracker's approach after a stop.

use crate::params::SafetyParams;
use swan_common::{DVec2, Footprint, Person, Pose2};

/// Spacing of the poses along the swept path, m. Far below the footprint's length, so the
/// union of rectangles has no gaps an obstacle point could fall through.
const SWEEP_STEP_M: f64 = 0.05;
/// Angular spacing of the poses of an on-the-spot turn, rad.
const SWEEP_STEP_RAD: f64 = 0.05;
/// How much farther from a point inside it the first sweep step must take the footprint for
/// the motion to count as drawing away from it, m.
const ESCAPE_MIN_M: f64 = 1e-3;
/// Below this |speed| (m/s) a command counts as no translation.
const STANDSTILL_MPS: f64 = 1e-3;
/// Below this |yaw rate| (rad/s) an on-the-spot command counts as no rotation.
const NO_TURN_RADPS: f64 = 1e-3;

/// The motion to check: the command the tracker is about to send.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZoneMotion {
    /// Signed speed, m/s.
    pub speed_mps: f64,
    /// Signed curvature of the path, 1/m (for translation).
    pub curvature_1pm: f64,
    /// Yaw rate, rad/s (used only when not translating: on-the-spot turns).
    pub yaw_rate_radps: f64,
}

/// The nearest point that violates the zone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZoneHit {
    /// The point in `base_link`, m.
    pub point_m: DVec2,
    /// Its distance from the footprint (0 inside), m.
    pub distance_m: f64,
    /// Length of the zone that was checked, m.
    pub zone_length_m: f64,
    /// Whether the near-field cone (rather than the swept footprint) caught it.
    pub by_cone: bool,
}

/// Zone length for speed `speed_mps` and obstacle points `scan_age_s` old, m.
pub fn zone_length_m(params: &SafetyParams, speed_mps: f64, scan_age_s: f64) -> f64 {
    let v = speed_mps.abs();
    params.zone_base_m
        + v * (params.reaction_time_s + scan_age_s.max(0.0))
        + v * v / (2.0 * params.brake_decel_mps2)
}

/// Pose of `base_link` after travelling arc length `s` (signed) at curvature `kappa`.
fn arc_pose(s: f64, kappa: f64) -> Pose2 {
    let th = s * kappa;
    if th.abs() < 1e-9 {
        Pose2::new(s, 0.0, th)
    } else {
        Pose2::new(th.sin() / kappa, (1.0 - th.cos()) / kappa, th)
    }
}

/// Checks `points` (in `base_link`) against the zone of `motion`; returns the nearest hit.
pub fn check(
    params: &SafetyParams,
    motion: &ZoneMotion,
    scan_age_s: f64,
    points: &[DVec2],
) -> Option<ZoneHit> {
    let fp = params.footprint;
    let inflated = Footprint {
        front_m: fp.front_m,
        rear_m: fp.rear_m,
        width_m: fp.width_m + 2.0 * params.lateral_margin_m,
    };
    let translating = motion.speed_mps.abs() > STANDSTILL_MPS;
    let rotating = motion.yaw_rate_radps.abs() > NO_TURN_RADPS;
    if !translating && !rotating {
        return None;
    }
    let len = zone_length_m(params, motion.speed_mps, scan_age_s);

    // Poses of the sweep.
    let mut poses: Vec<Pose2> = Vec::new();
    if translating {
        let dir = motion.speed_mps.signum();
        let steps = (len / SWEEP_STEP_M).ceil().max(1.0) as usize;
        // Beyond half a circle the arc comes back on itself; the rest adds nothing useful.
        let kappa = motion.curvature_1pm;
        let max_s = if kappa.abs() > 1e-9 {
            len.min(std::f64::consts::PI / kappa.abs())
        } else {
            len
        };
        for i in 0..=steps {
            let s = (i as f64 / steps as f64) * max_s;
            poses.push(arc_pose(dir * s, kappa));
        }
    } else {
        // Turning on the spot: the angle turned before the base stops, with the zone's base
        // length converted to an angle at the footprint's farthest corner.
        let reach = fp
            .corners()
            .iter()
            .map(|c| c.length())
            .fold(0.0f64, f64::max)
            .max(1e-3);
        let w = motion.yaw_rate_radps;
        let angle = params.zone_base_m / reach
            + w.abs() * (params.reaction_time_s + scan_age_s.max(0.0))
            + w * w / (2.0 * params.brake_decel_mps2 / reach);
        let steps = (angle / SWEEP_STEP_RAD).ceil().max(1.0) as usize;
        for i in 0..=steps {
            poses.push(Pose2::new(
                0.0,
                0.0,
                w.signum() * angle * i as f64 / steps as f64,
            ));
        }
    }

    // Anything farther than this from base_link cannot be in the sweep.
    let reach = len + fp.front_m.max(fp.rear_m) + inflated.width_m;
    let mut best: Option<ZoneHit> = None;
    let mut consider = |hit: ZoneHit| {
        if best.is_none_or(|b| hit.distance_m < b.distance_m) {
            best = Some(hit);
        }
    };
    let cone_apex = if motion.speed_mps >= 0.0 {
        DVec2::new(fp.front_m, 0.0)
    } else {
        DVec2::new(-fp.rear_m, 0.0)
    };
    let cone_axis = if motion.speed_mps >= 0.0 {
        DVec2::X
    } else {
        -DVec2::X
    };
    for &p in points {
        // A point the footprint already overlaps (a person pressed against the bumper) stops
        // every motion but the ones that draw away from it: backing off from what touches
        // the front, turning the side away. Left standing, the robot could never end it.
        if poses.len() > 1 && inflated.contains(p) {
            let now_m = inflated.signed_distance(p);
            let next_m = inflated.signed_distance(poses[1].inverse_transform_point(p));
            if next_m > now_m + ESCAPE_MIN_M {
                continue;
            }
        }
        if translating && params.cone_range_m > 0.0 {
            let d = p - cone_apex;
            let r = d.length();
            if r <= params.cone_range_m && cone_axis.angle_to(d).abs() <= params.cone_half_angle_rad
            {
                consider(ZoneHit {
                    point_m: p,
                    distance_m: fp.signed_distance(p).max(0.0),
                    zone_length_m: len,
                    by_cone: true,
                });
                continue;
            }
        }
        if p.length() > reach {
            continue;
        }
        if poses
            .iter()
            .any(|pose| inflated.contains(pose.inverse_transform_point(p)))
        {
            consider(ZoneHit {
                point_m: p,
                distance_m: fp.signed_distance(p).max(0.0),
                zone_length_m: len,
                by_cone: false,
            });
        }
    }
    best
}

/// Resolution of [`clear_speed_mps`], m/s.
const CLEAR_SPEED_TOL_MPS: f64 = 5e-3;

/// The highest speed in `[0, max_speed_mps]` (in the direction and along the curvature of
/// `motion`) whose zone holds none of `points`: the speed the robot can still stop from
/// before what it sees. Bisection, valid because the zone only grows with speed (a prefix of
/// the same arc, the cone independent of it). 0 when even a crawl's zone is occupied.
pub fn clear_speed_mps(
    params: &SafetyParams,
    motion: &ZoneMotion,
    max_speed_mps: f64,
    scan_age_s: f64,
    points: &[DVec2],
) -> f64 {
    let dir = if motion.speed_mps < 0.0 { -1.0 } else { 1.0 };
    let at = |v: f64| ZoneMotion {
        speed_mps: dir * v,
        ..*motion
    };
    let hi = max_speed_mps.abs();
    if check(params, &at(hi), scan_age_s, points).is_none() {
        return hi;
    }
    let (mut lo, mut hi) = (0.0, hi);
    if check(params, &at(2.0 * STANDSTILL_MPS), scan_age_s, points).is_some() {
        return 0.0;
    }
    while hi - lo > CLEAR_SPEED_TOL_MPS {
        let mid = 0.5 * (lo + hi);
        if check(params, &at(mid), scan_age_s, points).is_some() {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

/// Samples per person along the people speed limit's horizon (its two ends included).
const PEOPLE_SAMPLES: usize = 6;

/// The person the people speed limit applies for, if any: the one whose body, walking on at
/// its tracked velocity over `people_horizon_s` while the robot goes on with `motion` from
/// `pose`, comes nearest the footprint while nearer than `people_slow_distance_m`; with that
/// smallest clearance, m.
///
/// Both sides move: a person walking into the robot's side is what the limit was made for,
/// and a robot driving at a person who steps in from the side, faster than the stop zone on
/// the scans can brake for, is the other half of the contacts it must slow for.
pub fn people_limit(
    params: &SafetyParams,
    pose: &Pose2,
    motion: &ZoneMotion,
    people: &[Person],
) -> Option<(u64, f64)> {
    if params.people_slow_distance_m <= 0.0 {
        return None;
    }
    let translating = motion.speed_mps.abs() > STANDSTILL_MPS;
    let mut nearest: Option<(u64, f64)> = None;
    for k in 0..PEOPLE_SAMPLES {
        let t = params.people_horizon_s * k as f64 / (PEOPLE_SAMPLES - 1) as f64;
        let moved = if translating {
            arc_pose(motion.speed_mps * t, motion.curvature_1pm)
        } else {
            Pose2::new(0.0, 0.0, motion.yaw_rate_radps * t)
        };
        let robot = pose.compose(&moved);
        for q in people {
            let at = robot.inverse_transform_point(q.predict(t));
            let clearance = params.footprint.signed_distance(at) - q.radius_m;
            if clearance < params.people_slow_distance_m
                && nearest.is_none_or(|(_, c)| clearance < c)
            {
                nearest = Some((q.id, clearance));
            }
        }
    }
    nearest
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn params() -> SafetyParams {
        SafetyParams {
            cone_range_m: 0.0,
            ..SafetyParams::default()
        }
    }

    fn forward(v: f64, kappa: f64) -> ZoneMotion {
        ZoneMotion {
            speed_mps: v,
            curvature_1pm: kappa,
            yaw_rate_radps: v * kappa,
        }
    }

    #[test]
    fn zone_grows_with_speed() {
        let p = params();
        let l0 = zone_length_m(&p, 0.0, 0.0);
        let l1 = zone_length_m(&p, 1.0, 0.0);
        assert!((l0 - p.zone_base_m).abs() < 1e-12);
        let expect = p.zone_base_m + p.reaction_time_s + 1.0 / (2.0 * p.brake_decel_mps2);
        assert!((l1 - expect).abs() < 1e-12);
        assert!(zone_length_m(&p, 1.0, 0.2) > l1);
    }

    #[test]
    fn straight_ahead_inside_and_outside() {
        let p = params();
        let len = zone_length_m(&p, 1.0, 0.0);
        let front = p.footprint.front_m;
        let ahead = DVec2::new(front + len - 0.05, 0.0);
        let beyond = DVec2::new(front + len + 0.1, 0.0);
        let beside = DVec2::new(
            front + 0.2,
            0.5 * p.footprint.width_m + p.lateral_margin_m + 0.05,
        );
        let behind = DVec2::new(-p.footprint.rear_m - 0.1, 0.0);
        let m = forward(1.0, 0.0);
        assert!(check(&p, &m, 0.0, &[ahead]).is_some());
        assert!(check(&p, &m, 0.0, &[beyond, beside, behind]).is_none());
        // Reversing checks behind instead.
        let back = forward(-0.3, 0.0);
        assert!(check(&p, &back, 0.0, &[behind]).is_some());
        assert!(check(&p, &back, 0.0, &[ahead]).is_none());
        // Standing still checks nothing.
        assert!(check(&p, &forward(0.0, 0.0), 0.0, &[ahead]).is_none());
    }

    #[test]
    fn turning_zone_follows_the_arc() {
        let p = params();
        let kappa = 1.0;
        // A point on the left arc 0.6 m past the bumper is hit; straight ahead at the same
        // distance, outside the arc's band, is not.
        let on_arc = arc_pose(p.footprint.front_m + 0.4, kappa).position();
        let straight = DVec2::new(p.footprint.front_m + 1.0, -0.6);
        let m = forward(1.0, kappa);
        assert!(check(&p, &m, 0.0, &[on_arc]).is_some());
        assert!(check(&p, &m, 0.0, &[straight]).is_none());
    }

    #[test]
    fn cone_catches_near_points_ahead() {
        let p = SafetyParams::default();
        let near = DVec2::new(p.footprint.front_m + 0.7, 0.1);
        // Lateral, outside the swept band but inside the cone? No: outside both.
        let wide = DVec2::new(p.footprint.front_m + 0.3, 0.8);
        let hit = check(&p, &forward(0.05, 0.0), 0.0, &[near, wide]).expect("cone hit");
        assert!(hit.by_cone);
        assert_eq!(hit.point_m, near);
    }

    #[test]
    fn on_the_spot_turn_sweeps_corners() {
        let p = params();
        // Just outside the front-left corner in the direction of a left turn.
        let c = p.footprint.corners()[0];
        let rotated = Pose2::new(0.0, 0.0, 0.15).transform_point(c);
        let m = ZoneMotion {
            speed_mps: 0.0,
            curvature_1pm: 0.0,
            yaw_rate_radps: 1.0,
        };
        assert!(check(&p, &m, 0.0, &[rotated]).is_some());
        assert!(check(&p, &m, 0.0, &[DVec2::new(3.0, 0.0)]).is_none());
    }

    #[test]
    fn clear_speed_stops_short_of_what_it_sees() {
        let p = params();
        let front = p.footprint.front_m;
        let m = forward(1.0, 0.0);
        // Nothing in the way: the asked speed.
        assert_eq!(clear_speed_mps(&p, &m, 1.2, 0.0, &[]), 1.2);
        // A point 0.5 m past the bumper: the zone of the speed found ends just short of it.
        let pt = [DVec2::new(front + 0.5, 0.0)];
        let v = clear_speed_mps(&p, &m, 1.2, 0.0, &pt);
        assert!(v > 0.1 && v < 1.2, "{v}");
        assert!(check(&p, &forward(v, 0.0), 0.0, &pt).is_none());
        assert!(check(&p, &forward(v + 0.02, 0.0), 0.0, &pt).is_some());
        assert!((zone_length_m(&p, v, 0.0) - 0.5).abs() < 0.01);
        // Inside the standstill zone: no speed at all.
        let near = [DVec2::new(front + 0.2, 0.0)];
        assert_eq!(clear_speed_mps(&p, &m, 1.2, 0.0, &near), 0.0);
        // Reversing looks behind: the point ahead does not limit it.
        assert_eq!(
            clear_speed_mps(&p, &forward(-0.3, 0.0), 0.5, 0.0, &near),
            0.5
        );
    }

    #[test]
    fn backing_off_from_a_point_at_the_bumper_is_allowed() {
        let p = params();
        let front = p.footprint.front_m;
        let touching = [DVec2::new(front - 0.03, 0.05)];
        // Forward into it: stop. Backward away from it: go.
        assert!(check(&p, &forward(0.3, 0.0), 0.0, &touching).is_some());
        assert!(check(&p, &forward(-0.3, 0.0), 0.0, &touching).is_none());
        assert!(check(&p, &forward(-0.3, 0.8), 0.0, &touching).is_none());
        // Sliding along a point at the side neither escapes nor is allowed.
        let side = [DVec2::new(0.3, 0.5 * p.footprint.width_m - 0.01)];
        assert!(check(&p, &forward(-0.3, 0.0), 0.0, &side).is_some());
        // Something behind still stops the back-off.
        let behind = DVec2::new(-p.footprint.rear_m - 0.1, 0.0);
        assert!(check(&p, &forward(-0.3, 0.0), 0.0, &[touching[0], behind]).is_some());
    }

    proptest! {
        /// Any point inside the current footprint stops a moving robot unless the motion draws
        /// the footprint away from it.
        #[test]
        fn footprint_points_hit_unless_left_behind(x in -0.19..0.84f64, y in -0.34..0.34f64,
                                        v in 0.01..1.5f64, kappa in -1.0..1.0f64, rev in any::<bool>()) {
            let p = params();
            let v = if rev { -v } else { v };
            let pt = DVec2::new(x, y);
            if check(&p, &forward(v, kappa), 0.0, &[pt]).is_none() {
                // The first step of the sweep takes the (inflated) footprint farther from it.
                let len = zone_length_m(&p, v, 0.0);
                let first = len.min(std::f64::consts::PI / kappa.abs().max(1e-9))
                    / (len / SWEEP_STEP_M).ceil();
                let step = arc_pose(v.signum() * first, kappa);
                let fp = Footprint {
                    width_m: p.footprint.width_m + 2.0 * p.lateral_margin_m,
                    ..p.footprint
                };
                prop_assert!(fp.signed_distance(step.inverse_transform_point(pt)) > fp.signed_distance(pt));
            }
        }

        /// The zone is monotone in speed: what stops a slow robot also stops a faster one.
        #[test]
        fn faster_never_checks_less(x in 0.8..3.0f64, y in -0.6..0.6f64, v in 0.0..1.4f64, dv in 0.0..0.5f64) {
            let p = params();
            let pt = [DVec2::new(x, y)];
            if check(&p, &forward(v + 1e-2, 0.0), 0.0, &pt).is_some() {
                prop_assert!(check(&p, &forward(v + 1e-2 + dv, 0.0), 0.0, &pt).is_some());
            }
        }
    }

    fn person(id: u64, x: f64, y: f64, vx: f64, vy: f64) -> Person {
        Person {
            id,
            position_m: DVec2::new(x, y),
            velocity_mps: DVec2::new(vx, vy),
            radius_m: 0.3,
            reliability: 1.0,
        }
    }

    const HELD: ZoneMotion = ZoneMotion {
        speed_mps: 0.0,
        curvature_1pm: 0.0,
        yaw_rate_radps: 0.0,
    };

    #[test]
    fn people_limit_takes_the_nearest_predicted_clearance_within_the_distance() {
        let p = SafetyParams::default();
        let pose = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        // In base_link: 0.4 m ahead, 1.0 m to the left (world -x of a robot facing +y).
        let beside = |vx: f64, vy: f64| person(3, 1.0 - 1.0, 2.4, vx, vy);
        // Standing: 1.0 - 0.35 - 0.3 = 0.35 m, outside 0.3 m.
        assert_eq!(people_limit(&p, &pose, &HELD, &[beside(0.0, 0.0)]), None);
        // Walking towards the robot's side at 0.5 m/s: 0.25 m closer at the horizon's end.
        let (id, c) = people_limit(&p, &pose, &HELD, &[beside(0.5, 0.0)]).expect("closing in");
        assert_eq!(id, 3);
        assert!((c - 0.1).abs() < 1e-9, "{c}");
        // Walking away.
        assert_eq!(people_limit(&p, &pose, &HELD, &[beside(-0.5, 0.0)]), None);
        // The nearer of two; one already touching counts with its overlap.
        let touching = person(9, 1.5, 2.4, 0.0, 0.0);
        let (id, c) =
            people_limit(&p, &pose, &HELD, &[beside(0.5, 0.0), touching.clone()]).expect("two");
        assert_eq!(id, 9);
        assert!((c - (0.5 - 0.35 - 0.3)).abs() < 1e-9, "{c}");
        let off = SafetyParams {
            people_slow_distance_m: 0.0,
            ..p
        };
        assert_eq!(people_limit(&off, &pose, &HELD, &[touching]), None);
    }

    #[test]
    fn people_limit_moves_the_robot_along_its_command_too() {
        let p = SafetyParams::default();
        let pose = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        // A person standing 1.5 m ahead of base_link: 1.5 - 0.85 - 0.3 = 0.35 m of clearance.
        let ahead = person(4, 1.0, 3.5, 0.0, 0.0);
        assert_eq!(
            people_limit(&p, &pose, &HELD, std::slice::from_ref(&ahead)),
            None
        );
        // Driving at them at 1 m/s: 0.5 m closer at the horizon's end.
        let at = |v: f64, kappa: f64| ZoneMotion {
            speed_mps: v,
            curvature_1pm: kappa,
            yaw_rate_radps: v * kappa,
        };
        let (id, c) = people_limit(&p, &pose, &at(1.0, 0.0), std::slice::from_ref(&ahead))
            .expect("driving at");
        assert_eq!(id, 4);
        assert!((c - (0.35 - 0.5)).abs() < 1e-9, "{c}");
        // Reversing away from them, or driving past someone standing beside: nothing.
        assert_eq!(people_limit(&p, &pose, &at(-1.0, 0.0), &[ahead]), None);
        let beside = person(7, 0.0, 2.4, 0.0, 0.0);
        assert_eq!(people_limit(&p, &pose, &at(1.0, 0.0), &[beside]), None);
        // Both closing: the robot at 0.4 m/s, the person at 0.4 m/s towards it.
        let coming = person(5, 1.0, 3.5, 0.0, -0.4);
        let (_, c) = people_limit(&p, &pose, &at(0.4, 0.0), &[coming]).expect("both");
        assert!((c - (0.35 - 0.4)).abs() < 1e-9, "{c}");
        // Turning on the spot swings the front corner: a person just off it counts.
        let corner = person(6, 1.0 - 1.0, 2.0 + 0.85, 0.0, 0.0);
        assert_eq!(
            people_limit(&p, &pose, &HELD, std::slice::from_ref(&corner)),
            None
        );
        let spin = ZoneMotion {
            speed_mps: 0.0,
            curvature_1pm: 0.0,
            yaw_rate_radps: 1.0,
        };
        assert!(people_limit(&p, &pose, &spin, &[corner]).is_some());
    }
}

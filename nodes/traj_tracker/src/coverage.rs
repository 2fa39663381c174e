//! Which way the lidars vouch for the stop zone, and when the zone behind must be covered.
//!
//! A lidar covers a direction when it sees every sample point of the full-speed stop zone
//! that way ([`zone_samples`], judged by [`covers`] from its mount and its scan's field of
//! view and range). The node hands the core an obstacle set only when a fresh lidar covers
//! the zone ahead, flagged with [`Coverage::behind`]; the core needs the zone behind only
//! while the robot is to reverse ([`needs_behind`], [`rear_gate`]), so a dead rear lidar does
//! not stop a robot that drives forward, and the robot never reverses on a set that cannot see
//! behind it (`Intervention::RearUncovered`), not even by a creep below the threshold.

use crate::params::TrajTrackerParams;
use crate::safety;
use swan_common::{DVec2, Pose2, Scan};

/// Below this speed (m/s, negative) the reference or the command counts as reversing; the
/// polynomial's noise around a standstill must not.
pub const REVERSING_MPS: f64 = -1e-3;

/// The directions a lidar (or the union of the fresh ones) covers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Coverage {
    /// The stop zone ahead of the front bumper.
    pub ahead: bool,
    /// The stop zone behind the rear bumper.
    pub behind: bool,
}

impl Coverage {
    /// The union: a direction is covered when any of the lidars covers it.
    pub fn union(items: impl IntoIterator<Item = Coverage>) -> Coverage {
        items
            .into_iter()
            .fold(Coverage::default(), |a, c| Coverage {
                ahead: a.ahead || c.ahead,
                behind: a.behind || c.behind,
            })
    }
}

/// Points of the stop zone a lidar must see for the robot to drive that way: the corners and
/// the middle of the zone's near and far edges at full speed that way (at least the cone's
/// range), in `base_link`.
pub fn zone_samples(p: &TrajTrackerParams, ahead: bool) -> Vec<DVec2> {
    let s = &p.safety;
    let half = 0.5 * s.footprint.width_m + s.lateral_margin_m;
    let speed = if ahead {
        p.limits.max_speed_mps
    } else {
        (-p.limits.min_speed_mps).max(0.0)
    };
    let reach = safety::zone_length_m(s, speed, 0.0).max(s.cone_range_m);
    let (near, sign) = if ahead {
        (s.footprint.front_m, 1.0)
    } else {
        (s.footprint.rear_m, -1.0)
    };
    let mut out = Vec::with_capacity(6);
    for d in [0.05, reach.max(0.05)] {
        for y in [-half, 0.0, half] {
            out.push(DVec2::new(sign * (near + d), y));
        }
    }
    out
}

/// Whether a lidar mounted at `mount` (in `base_link`) with the scan's field of view and range
/// sees every sample point. The robot's own body is not modelled as an occluder.
pub fn covers(scan: &Scan, mount: &Pose2, samples: &[DVec2]) -> bool {
    let n = scan.ranges_m.len();
    if n == 0 || !scan.angle_min_rad.is_finite() || !scan.angle_increment_rad.is_finite() {
        return false;
    }
    let a0 = scan.angle_min_rad;
    let a1 = scan.beam_angle_rad(n - 1);
    let (lo, hi) = if a0 <= a1 { (a0, a1) } else { (a1, a0) };
    let tau = std::f64::consts::TAU;
    samples.iter().all(|&q| {
        let local = mount.inverse_transform_point(q);
        let bearing = local.y.atan2(local.x);
        let in_fov = [bearing, bearing + tau, bearing - tau]
            .iter()
            .any(|b| (lo..=hi).contains(b));
        in_fov && local.length() <= scan.range_max_m
    })
}

/// Whether this cycle needs the zone behind covered: the reference point being tracked, or
/// the command about to be sent, reverses. A robot braking from a reverse command needs no
/// new coverage to stop; one asked to (keep) reversing does.
pub fn needs_behind(reference_speed_mps: Option<f64>, command_speed_mps: Option<f64>) -> bool {
    reference_speed_mps.is_some_and(|v| v < REVERSING_MPS)
        || command_speed_mps.is_some_and(|v| v < REVERSING_MPS)
}

/// What the coverage behind allows this cycle's command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RearGate {
    /// Send the command as it is.
    Pass,
    /// The command creeps backwards below [`REVERSING_MPS`] (the MPC easing off a standstill
    /// towards a reversing reference): send speed 0 instead, a step smaller than any rate
    /// limit. Without it, such creeps alternate with standstill and the robot inches back.
    HoldAtZero,
    /// Reversing is asked and nothing covers the zone behind: brake.
    Brake,
}

/// The rule of the zone behind for one cycle: with it covered anything goes; without it the
/// robot neither reverses ([`needs_behind`]: brake) nor creeps backwards (hold at 0).
pub fn rear_gate(
    covers_behind: bool,
    reference_speed_mps: Option<f64>,
    command_speed_mps: f64,
) -> RearGate {
    if covers_behind {
        RearGate::Pass
    } else if needs_behind(reference_speed_mps, Some(command_speed_mps)) {
        RearGate::Brake
    } else if command_speed_mps < 0.0 {
        RearGate::HoldAtZero
    } else {
        RearGate::Pass
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 270-degree lidar with 0.25-degree beams and `range_max_m`.
    fn scan(range_max_m: f64) -> Scan {
        let n = 1081;
        Scan {
            stamp: swan_common::Time::ZERO,
            frame_id: "laser".into(),
            angle_min_rad: -0.75 * std::f64::consts::PI,
            angle_increment_rad: 1.5 * std::f64::consts::PI / (n - 1) as f64,
            time_increment_s: 0.0,
            scan_time_s: 0.1,
            range_min_m: 0.05,
            range_max_m,
            ranges_m: vec![5.0; n],
            intensities: Vec::new(),
        }
    }

    #[test]
    fn corner_lidars_cover_their_own_end_only() {
        let p = TrajTrackerParams::default();
        let ahead = zone_samples(&p, true);
        let behind = zone_samples(&p, false);
        // The simulator's mounts (params/headless_sim.yaml): front-left corner looking 45
        // degrees left of ahead, rear-right corner 135 degrees right of ahead; 25 m range.
        let front = Pose2::new(0.8, 0.3, std::f64::consts::FRAC_PI_4);
        let rear = Pose2::new(-0.15, -0.3, -3.0 * std::f64::consts::FRAC_PI_4);
        let s = scan(25.0);
        assert!(covers(&s, &front, &ahead));
        assert!(!covers(&s, &front, &behind));
        assert!(covers(&s, &rear, &behind));
        assert!(!covers(&s, &rear, &ahead));
        // Too short a range sees the zone's near edge but not its far one.
        assert!(!covers(&scan(0.5), &front, &ahead));
        // An empty scan covers nothing.
        let mut empty = scan(25.0);
        empty.ranges_m.clear();
        assert!(!covers(&empty, &front, &ahead));
    }

    #[test]
    fn samples_reach_the_full_speed_zone_behind_and_ahead() {
        let p = TrajTrackerParams::default();
        let fp = p.safety.footprint;
        let ahead = zone_samples(&p, true);
        let behind = zone_samples(&p, false);
        assert_eq!((ahead.len(), behind.len()), (6, 6));
        assert!(ahead.iter().all(|q| q.x > fp.front_m));
        assert!(behind.iter().all(|q| q.x < -fp.rear_m));
        let far = |v: &[DVec2]| v.iter().map(|q| q.x.abs()).fold(0.0, f64::max);
        let reach_back = safety::zone_length_m(&p.safety, -p.limits.min_speed_mps, 0.0)
            .max(p.safety.cone_range_m);
        assert!((far(&behind) - (fp.rear_m + reach_back)).abs() < 1e-12);
        assert!(
            far(&ahead) > far(&behind),
            "ahead reaches for max_speed_mps"
        );
    }

    #[test]
    fn union_is_any_lidar() {
        let f = Coverage {
            ahead: true,
            behind: false,
        };
        let r = Coverage {
            ahead: false,
            behind: true,
        };
        assert_eq!(Coverage::union([f]), f);
        assert_eq!(
            Coverage::union([f, r]),
            Coverage {
                ahead: true,
                behind: true
            }
        );
        assert_eq!(Coverage::union([]), Coverage::default());
    }

    #[test]
    fn the_gate_brakes_reversing_and_holds_creeping_without_rear_coverage() {
        use RearGate::*;
        // Covered behind: whatever the reference and the command.
        assert_eq!(rear_gate(true, Some(-0.3), -0.3), Pass);
        // Not covered: forward driving passes, reversing brakes, a creep is held at 0.
        assert_eq!(rear_gate(false, Some(0.8), 0.6), Pass);
        assert_eq!(rear_gate(false, None, 0.0), Pass);
        assert_eq!(rear_gate(false, Some(-0.3), 0.0), Brake);
        assert_eq!(rear_gate(false, Some(0.0), -0.2), Brake);
        assert_eq!(rear_gate(false, Some(-1e-4), -9e-4), HoldAtZero);
        assert_eq!(rear_gate(false, None, -1e-12), HoldAtZero);
    }

    #[test]
    fn behind_is_needed_only_while_reversing() {
        // Forward driving, standing, noise around a standstill: the front suffices.
        assert!(!needs_behind(Some(0.8), Some(0.6)));
        assert!(!needs_behind(Some(0.0), Some(0.0)));
        assert!(!needs_behind(Some(-1e-4), Some(-1e-4)));
        assert!(!needs_behind(None, None));
        // A reversing reference, or a reversing command, needs the zone behind.
        assert!(needs_behind(Some(-0.3), Some(0.0)));
        assert!(needs_behind(Some(0.0), Some(-0.05)));
        assert!(needs_behind(None, Some(-0.3)));
    }
}

//! A dynamic window approach (DWA) local planner for the car-like robot: the paper's other
//! baseline family (DADWA when a policy sets its weights).
//!
//! Every control cycle, (speed, steering) pairs are sampled inside the window the robot can
//! reach in one cycle (speed within the acceleration and deceleration limits, steering within
//! the steering-rate limit, both within the robot's bounds). Each sample is held over the
//! horizon and rolled out with the kinematic bicycle model; the footprint is covered by discs
//! along its long axis, checked against the static distance field and the people moved at
//! constant velocity. Samples that come closer than `safety_margin_m` to anything are not
//! admissible; the rest are scored by
//! `w_heading * heading + w_clearance * static clearance + w_people * people clearance + w_speed * speed`,
//! each term in [0, 1]. When no sample is admissible the robot brakes as hard as it may,
//! keeping its steering.

use serde::{Deserialize, Serialize};
use swan_common::{DVec2, DistanceField, Footprint, Person, Pose2};
use swan_sim::robot::Command;

/// The DWA's objective weights: what a policy sets (DADWA).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DwaWeights {
    /// Heading toward the goal at the end of the rollout.
    pub w_heading: f64,
    /// Clearance to static obstacles.
    pub w_clearance: f64,
    /// Clearance to people.
    pub w_people: f64,
    /// Forward speed.
    pub w_speed: f64,
}

impl Default for DwaWeights {
    /// Hand-picked: heading first, then speed, people and obstacles.
    fn default() -> Self {
        Self {
            w_heading: 1.0,
            w_clearance: 0.3,
            w_people: 0.6,
            w_speed: 0.6,
        }
    }
}

impl DwaWeights {
    pub const NAMES: [&'static str; 4] = ["w_heading", "w_clearance", "w_people", "w_speed"];

    /// Every weight finite and >= 0 (the planner's rule), else the first that is not.
    pub fn validate(&self) -> Result<(), swan_common::InvalidWeight> {
        swan_common::weights::check_weights(&Self::NAMES, &self.to_array())
    }

    pub fn to_array(&self) -> [f64; 4] {
        [
            self.w_heading,
            self.w_clearance,
            self.w_people,
            self.w_speed,
        ]
    }

    pub fn from_array(a: [f64; 4]) -> Self {
        Self {
            w_heading: a[0],
            w_clearance: a[1],
            w_people: a[2],
            w_speed: a[3],
        }
    }

    /// The weights a (DADWA) policy action means: each default weight times
    /// `10^(ACTION_DECADES * clamp(a_i, -1, 1))`, the same mapping as the planner's weights,
    /// so a zero action is the hand-picked default.
    pub fn from_action(action: &[f32; 4]) -> Result<Self, swan_common::NonFiniteAction> {
        let base = Self::default().to_array();
        let mut w = [0.0; 4];
        for (i, a) in action.iter().enumerate() {
            w[i] = swan_common::weight_from_action(base[i], *a, i)?;
        }
        Ok(Self::from_array(w))
    }
}

/// The DWA's parameters (the robot's limits are the simulator's defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DwaParams {
    /// Control period: the window is what the robot reaches in this time, seconds.
    pub period_s: f64,
    /// Rollout length, seconds.
    pub horizon_s: f64,
    /// Rollout step, seconds.
    pub rollout_step_s: f64,
    pub speed_samples: usize,
    pub steer_samples: usize,
    pub wheelbase_m: f64,
    pub max_speed_mps: f64,
    pub max_accel_mps2: f64,
    pub max_decel_mps2: f64,
    pub max_steer_rad: f64,
    pub max_steer_rate_radps: f64,
    pub footprint: Footprint,
    /// A sample closer than this to an obstacle or person is not admissible, metres.
    pub safety_margin_m: f64,
    /// Clearances above this all score 1, metres.
    pub clearance_cap_m: f64,
}

impl Default for DwaParams {
    fn default() -> Self {
        Self::for_robot(&swan_sim::robot::RobotParams::default())
    }
}

impl DwaParams {
    /// The baseline's settings for the simulator's base `r` (its body, steering and limits).
    pub fn for_robot(r: &swan_sim::robot::RobotParams) -> Self {
        Self {
            period_s: 0.1,
            horizon_s: 2.0,
            rollout_step_s: 0.1,
            speed_samples: 7,
            steer_samples: 11,
            wheelbase_m: r.wheelbase_m,
            max_speed_mps: r.max_speed_mps.min(1.0),
            max_accel_mps2: r.max_accel_mps2,
            max_decel_mps2: r.max_decel_mps2,
            max_steer_rad: r.max_steer_rad,
            max_steer_rate_radps: r.max_steer_rate_radps,
            footprint: r.footprint,
            safety_margin_m: 0.05,
            clearance_cap_m: 2.0,
        }
    }
}

/// One cycle's input, in one fixed frame (`odom`).
#[derive(Clone, Copy)]
pub struct DwaInput<'a> {
    pub pose: Pose2,
    pub speed_mps: f64,
    /// The steering angle commanded last cycle, radians.
    pub steer_rad: f64,
    pub goal_m: DVec2,
    pub field: &'a dyn DistanceField,
    pub people: &'a [Person],
}

impl std::fmt::Debug for DwaInput<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DwaInput")
            .field("pose", &self.pose)
            .field("speed_mps", &self.speed_mps)
            .field("goal_m", &self.goal_m)
            .field("people", &self.people.len())
            .finish_non_exhaustive()
    }
}

/// One sample's rollout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub command: Command,
    /// Smallest clearance to static obstacles along the rollout, metres.
    pub static_clearance_m: f64,
    /// Smallest clearance to people along the rollout, metres.
    pub people_clearance_m: f64,
    pub end: Pose2,
}

impl Sample {
    pub fn admissible(&self, params: &DwaParams) -> bool {
        self.static_clearance_m.min(self.people_clearance_m) >= params.safety_margin_m
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DwaOutput {
    pub command: Command,
    /// No admissible sample: braking.
    pub braking: bool,
    pub admissible: usize,
    pub score: f64,
}

fn lerp_samples(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
    let n = n.max(1);
    (0..n).map(move |i| {
        if n == 1 {
            0.5 * (lo + hi)
        } else {
            lo + (hi - lo) * i as f64 / (n - 1) as f64
        }
    })
}

/// Centres (in `base_link`) and radius of the discs covering the footprint.
fn discs(fp: &Footprint) -> (Vec<f64>, f64) {
    let half_w = 0.5 * fp.width_m;
    let len = fp.front_m + fp.rear_m;
    let n = (len / fp.width_m).ceil().max(1.0) as usize;
    let seg = len / n as f64;
    let r = (half_w * half_w + 0.25 * seg * seg).sqrt();
    let xs = (0..n)
        .map(|i| -fp.rear_m + seg * (i as f64 + 0.5))
        .collect();
    (xs, r)
}

/// Rolls `command` out from `input` and measures its clearances.
pub fn rollout(params: &DwaParams, input: &DwaInput<'_>, command: Command) -> Sample {
    let (xs, r) = discs(&params.footprint);
    let steps = (params.horizon_s / params.rollout_step_s).ceil().max(1.0) as usize;
    let h = params.horizon_s / steps as f64;
    let mut pose = input.pose;
    let mut stat = f64::INFINITY;
    let mut ppl = f64::INFINITY;
    let yaw_rate = command.speed_mps * command.steer_rad.tan() / params.wheelbase_m;
    for k in 0..=steps {
        let t = k as f64 * h;
        for &x in &xs {
            let c = pose.transform_point(DVec2::new(x, 0.0));
            let (d, _) = input.field.distance_and_gradient(c);
            stat = stat.min(d - r);
            for q in input.people {
                let at = q.position_m + q.velocity_mps * t;
                ppl = ppl.min((c - at).length() - r - q.radius_m);
            }
        }
        if k < steps {
            let mid = pose.yaw_rad + 0.5 * yaw_rate * h;
            pose = Pose2::new(
                pose.x_m + command.speed_mps * h * mid.cos(),
                pose.y_m + command.speed_mps * h * mid.sin(),
                pose.yaw_rad + yaw_rate * h,
            );
        }
    }
    Sample {
        command,
        static_clearance_m: stat,
        people_clearance_m: ppl,
        end: pose,
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// The samples of the current window, each rolled out.
pub fn window(params: &DwaParams, input: &DwaInput<'_>) -> Vec<Sample> {
    let v = if input.speed_mps.is_finite() {
        input.speed_mps
    } else {
        0.0
    };
    let s = if input.steer_rad.is_finite() {
        input
            .steer_rad
            .clamp(-params.max_steer_rad, params.max_steer_rad)
    } else {
        0.0
    };
    let v_lo = (v - params.max_decel_mps2 * params.period_s).max(0.0);
    let v_hi = (v + params.max_accel_mps2 * params.period_s).clamp(0.0, params.max_speed_mps);
    let ds = params.max_steer_rate_radps * params.period_s;
    let s_lo = (s - ds).max(-params.max_steer_rad);
    let s_hi = (s + ds).min(params.max_steer_rad);
    let mut out = Vec::with_capacity(params.speed_samples * params.steer_samples);
    for speed_mps in lerp_samples(v_lo, v_hi.max(v_lo), params.speed_samples) {
        for steer_rad in lerp_samples(s_lo, s_hi, params.steer_samples) {
            out.push(rollout(
                params,
                input,
                Command {
                    speed_mps,
                    steer_rad,
                },
            ));
        }
    }
    out
}

/// The sample's score (higher is better).
pub fn score(params: &DwaParams, w: &DwaWeights, input: &DwaInput<'_>, s: &Sample) -> f64 {
    let to_goal = input.goal_m - s.end.position();
    let heading = if to_goal.length() < 1e-6 {
        1.0
    } else {
        1.0 - wrap(to_goal.y.atan2(to_goal.x) - s.end.yaw_rad).abs() / std::f64::consts::PI
    };
    let cap = params.clearance_cap_m;
    let clear = s.static_clearance_m.clamp(0.0, cap) / cap;
    let people = s.people_clearance_m.clamp(0.0, cap) / cap;
    let speed = (s.command.speed_mps / params.max_speed_mps).clamp(0.0, 1.0);
    w.w_heading * heading + w.w_clearance * clear + w.w_people * people + w.w_speed * speed
}

/// Chooses the best admissible sample, or brakes.
pub fn choose(params: &DwaParams, w: &DwaWeights, input: &DwaInput<'_>) -> DwaOutput {
    let samples = window(params, input);
    let mut best: Option<(f64, Command)> = None;
    let mut admissible = 0;
    for s in &samples {
        if !s.admissible(params) {
            continue;
        }
        admissible += 1;
        let sc = score(params, w, input, s);
        if sc.is_finite() && best.is_none_or(|(b, _)| sc > b) {
            best = Some((sc, s.command));
        }
    }
    match best {
        Some((score, command)) => DwaOutput {
            command,
            braking: false,
            admissible,
            score,
        },
        None => {
            let v = if input.speed_mps.is_finite() {
                input.speed_mps
            } else {
                0.0
            };
            DwaOutput {
                command: Command {
                    speed_mps: (v - params.max_decel_mps2 * params.period_s).max(0.0),
                    steer_rad: if input.steer_rad.is_finite() {
                        input.steer_rad
                    } else {
                        0.0
                    },
                },
                braking: true,
                admissible: 0,
                score: f64::NEG_INFINITY,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An open field with one wall at x = `wall_x` (obstacles where x >= wall_x).
    struct Wall {
        wall_x: f64,
    }
    impl DistanceField for Wall {
        fn distance_and_gradient(&self, p: DVec2) -> (f64, DVec2) {
            (self.wall_x - p.x, DVec2::new(-1.0, 0.0))
        }
    }
    struct Open;
    impl DistanceField for Open {
        fn distance_and_gradient(&self, _p: DVec2) -> (f64, DVec2) {
            (1e9, DVec2::ZERO)
        }
    }

    fn person(x: f64, y: f64, vx: f64, vy: f64) -> Person {
        Person {
            id: 1,
            position_m: DVec2::new(x, y),
            velocity_mps: DVec2::new(vx, vy),
            radius_m: 0.3,
            reliability: 1.0,
        }
    }

    #[test]
    fn open_field_drives_toward_the_goal_and_speeds_up() {
        let p = DwaParams::default();
        let input = DwaInput {
            pose: Pose2::new(0.0, 0.0, 0.0),
            speed_mps: 0.5,
            steer_rad: 0.0,
            goal_m: DVec2::new(10.0, 0.0),
            field: &Open,
            people: &[],
        };
        let out = choose(&p, &DwaWeights::default(), &input);
        assert!(!out.braking);
        assert!(out.command.speed_mps > 0.5, "{out:?}");
        assert!(out.command.steer_rad.abs() < 1e-9, "{out:?}");
    }

    #[test]
    fn never_chooses_a_colliding_sample_when_a_safe_one_exists() {
        let p = DwaParams::default();
        // A person walking into the robot's straight path; goal straight ahead, weights that
        // only care about heading and speed (so the straight sample would win on score).
        let people = [person(2.5, 0.0, -0.3, 0.0)];
        let w = DwaWeights {
            w_heading: 10.0,
            w_clearance: 0.0,
            w_people: 0.0,
            w_speed: 10.0,
        };
        for speed in [0.0, 0.3, 0.6, 1.0] {
            for steer in [-0.3, 0.0, 0.3] {
                let input = DwaInput {
                    pose: Pose2::new(0.0, 0.0, 0.0),
                    speed_mps: speed,
                    steer_rad: steer,
                    goal_m: DVec2::new(10.0, 0.0),
                    field: &Wall { wall_x: 30.0 },
                    people: &people,
                };
                let samples = window(&p, &input);
                let any_safe = samples.iter().any(|s| s.admissible(&p));
                let out = choose(&p, &w, &input);
                if any_safe {
                    assert!(!out.braking);
                    let chosen = rollout(&p, &input, out.command);
                    assert!(
                        chosen.admissible(&p),
                        "speed {speed} steer {steer}: chose {chosen:?}"
                    );
                } else {
                    assert!(out.braking);
                }
                // The straight, fast sample collides in its own prediction.
                let straight = rollout(
                    &p,
                    &input,
                    Command {
                        speed_mps: 1.0,
                        steer_rad: 0.0,
                    },
                );
                assert!(!straight.admissible(&p));
            }
        }
    }

    #[test]
    fn brakes_when_every_sample_hits_a_wall() {
        let p = DwaParams::default();
        let input = DwaInput {
            pose: Pose2::new(0.0, 0.0, 0.0),
            speed_mps: 1.0,
            steer_rad: 0.0,
            goal_m: DVec2::new(10.0, 0.0),
            field: &Wall { wall_x: 1.2 },
            people: &[],
        };
        let out = choose(&p, &DwaWeights::default(), &input);
        assert!(out.braking, "{out:?}");
        assert!(out.command.speed_mps < 1.0);
        assert_eq!(out.admissible, 0);
    }

    #[test]
    fn window_respects_the_limits() {
        let p = DwaParams::default();
        let input = DwaInput {
            pose: Pose2::new(0.0, 0.0, 0.0),
            speed_mps: 0.95,
            steer_rad: p.max_steer_rad,
            goal_m: DVec2::new(10.0, 0.0),
            field: &Open,
            people: &[],
        };
        for s in window(&p, &input) {
            assert!(s.command.speed_mps >= 0.0 && s.command.speed_mps <= p.max_speed_mps + 1e-12);
            assert!(s.command.steer_rad.abs() <= p.max_steer_rad + 1e-12);
            assert!(
                (s.command.steer_rad - p.max_steer_rad).abs()
                    <= p.max_steer_rate_radps * p.period_s + 1e-12
            );
        }
    }
}

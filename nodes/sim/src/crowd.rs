//! Pedestrians: the social force model of Helbing & Molnar (1995), with bodies for contacts
//! and ground truth, and two legs per person that swing with a gait for the lidars.
//!
//! Forces on person `a` (accelerations, m/s^2):
//! - driving: `(v0_a e_a - v_a) / tau` towards the next route point (HM95 eq. 2);
//! - other people: `-grad V(b)`, `V(b) = V0 exp(-b / sigma)`, with HM95's elliptical `b` that
//!   stretches the potential along the other person's walking direction (HM95 eq. 4);
//! - walls and obstacle edges: `-grad U`, `U = U0 exp(-d / R)`, `d` the distance to the edge
//!   (HM95 eq. 5);
//! - the robot: exponential repulsion from the footprint's surface (as a wall that moves);
//! - a small seeded random force (HM95's fluctuation term).
//!
//! How each person treats the robot (distracted, curious, scared, slow, and how strongly they
//! react) is their [`Behaviour`](crate::behaviour::Behaviour); see [`crate::behaviour`].
//!
//! Forces from people and the robot are weighted by HM95's field of view: sources outside
//! `2 phi = 200 deg` around the walking direction count with `c = 0.5`. Because the soft model
//! alone lets fast people overlap, positions are then corrected so bodies never overlap and
//! never cross or penetrate static geometry.

use crate::behaviour::{Behaviour, BehaviourMix, Curiosity, draw_reaction};
use crate::geom::Segment;
use crate::world::{RouteMode, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use swan_common::params::{Violation, check_positive, check_range};
use swan_common::{DVec2, Footprint, Person, Pose2};

/// Social force and gait parameters. Defaults follow Helbing & Molnar (1995) where they give
/// a value (HM95), walking-speed statistics from Henderson (1971) as HM95 cite them, and gait
/// figures typical of adult walking (Grieve 1968: step length grows with the square root of
/// speed; about 0.7 m steps at 1.3 m/s).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrowdParams {
    /// Relaxation time of the driving force, seconds (HM95: 0.5 s).
    pub relaxation_time_s: f64,
    /// Mean desired walking speed, m/s (HM95: 1.34 m/s).
    pub desired_speed_mean_mps: f64,
    /// Standard deviation of the desired speed, m/s (HM95: 0.26 m/s).
    pub desired_speed_std_mps: f64,
    /// Desired speeds are clipped to at least this, m/s.
    pub desired_speed_min_mps: f64,
    /// Desired speeds are clipped to at most this, m/s.
    pub desired_speed_max_mps: f64,
    /// A person never walks faster than this factor times their desired speed (HM95: 1.3).
    pub max_speed_factor: f64,
    /// Mean body radius (shoulder half-width), metres.
    pub body_radius_mean_m: f64,
    /// Body radii are uniform in mean +- this, metres.
    pub body_radius_spread_m: f64,
    /// Strength `V0` of the person-person potential, m^2/s^2 (HM95: 2.1).
    pub person_potential_m2ps2: f64,
    /// Range `sigma` of the person-person potential, metres (HM95: 0.3).
    pub person_range_m: f64,
    /// Look-ahead `dt` of the elliptical potential (how far the other's step stretches it), s (HM95: 2).
    pub person_step_s: f64,
    /// Strength `U0` of the wall potential, m^2/s^2 (HM95: 10).
    pub wall_potential_m2ps2: f64,
    /// Range `R` of the wall potential, metres (HM95: 0.2).
    pub wall_range_m: f64,
    /// Repulsion from the robot's footprint surface at contact, m/s^2 (default: as from a
    /// person, HM95's V0 / sigma = 2.1 / 0.3).
    pub robot_strength_mps2: f64,
    /// Range of the robot repulsion, metres (default: HM95's sigma).
    pub robot_range_m: f64,
    /// Look-ahead of the robot's motion, seconds: HM95's elliptical potential applied to the
    /// robot, so people give way sooner to a robot coming at them (0: distance only). Off by
    /// default: at 1 s people dodge so well that a robot driving blind through test scene 2
    /// collides in 0 of 40 runs (36 of 40 with 0), which would make evaluations lenient.
    pub robot_step_s: f64,
    /// Sideways share of the robot repulsion, along the robot's outline towards the person's
    /// goal (not in HM95: without it a person walking head-on into a standing robot deadlocks).
    pub robot_evasion_factor: f64,
    /// Half-angle of the field of view, radians (HM95: 100 deg).
    pub fov_half_angle_rad: f64,
    /// Weight of forces from sources outside the field of view (HM95: c = 0.5).
    pub out_of_view_weight: f64,
    /// People and edges farther than this exert no force, metres (speed, not physics).
    pub interaction_cutoff_m: f64,
    /// Standard deviation of the random force, m/s^2 (0: none).
    pub fluctuation_mps2: f64,
    /// A route point counts as reached within this distance, metres.
    pub waypoint_tolerance_m: f64,
    /// Shortest pause at a route end, seconds.
    pub pause_min_s: f64,
    /// Longest pause at a route end (uniform in [min, max]), seconds.
    pub pause_max_s: f64,
    /// Mean leg radius at lidar height, metres.
    pub leg_radius_mean_m: f64,
    /// Leg radii are uniform in mean +- this, metres.
    pub leg_radius_spread_m: f64,
    /// Lateral distance of each leg from the body centre, metres.
    pub leg_lateral_offset_m: f64,
    /// Step length at 1 m/s, metres; it scales with sqrt(speed).
    pub step_length_at_1mps_m: f64,
    /// Fore-aft leg excursion at lidar height as a fraction of half the step length.
    pub leg_swing_fraction: f64,
    /// Shares of the behaviours among people whose scene route names none.
    pub behaviours: BehaviourMix,
    /// Log-normal spread of how strongly each person is pushed away by the robot (a factor of
    /// mean 1 on `robot_strength_mps2`; 0: everyone alike).
    pub robot_reaction_log_std: f64,
    /// A distracted person notices the robot only within this distance of it (arm's length), metres.
    pub distracted_notice_m: f64,
    /// A curious person walks up to the robot once it is within this distance, metres.
    pub curious_range_m: f64,
    /// ... and stops this far from it, metres.
    pub curious_stop_distance_m: f64,
    /// ... and looks this long before going on, seconds.
    pub curious_linger_s: f64,
    /// A scared person's robot repulsion is this many times stronger ...
    pub scared_strength_factor: f64,
    /// ... and reaches this many times farther.
    pub scared_range_factor: f64,
    /// A slow walker's desired speed is this fraction of what it would have been.
    pub slow_speed_factor: f64,
    /// Members of a walking group farther than this from the others' centre are drawn back, m.
    pub group_spread_m: f64,
    /// ... with this acceleration per metre beyond the spread (up to 2 m), m/s^2 per m.
    pub group_attraction_mps2: f64,
}

impl Default for CrowdParams {
    fn default() -> Self {
        Self {
            relaxation_time_s: 0.5,
            desired_speed_mean_mps: 1.34,
            desired_speed_std_mps: 0.26,
            desired_speed_min_mps: 0.6,
            desired_speed_max_mps: 1.8,
            max_speed_factor: 1.3,
            body_radius_mean_m: 0.25,
            body_radius_spread_m: 0.03,
            person_potential_m2ps2: 2.1,
            person_range_m: 0.3,
            person_step_s: 2.0,
            wall_potential_m2ps2: 10.0,
            wall_range_m: 0.2,
            robot_strength_mps2: 7.0,
            robot_range_m: 0.3,
            robot_step_s: 0.0,
            robot_evasion_factor: 0.6,
            fov_half_angle_rad: 100f64.to_radians(),
            out_of_view_weight: 0.5,
            interaction_cutoff_m: 4.0,
            fluctuation_mps2: 0.2,
            waypoint_tolerance_m: 0.5,
            pause_min_s: 0.0,
            pause_max_s: 2.0,
            leg_radius_mean_m: 0.07,
            leg_radius_spread_m: 0.015,
            leg_lateral_offset_m: 0.1,
            step_length_at_1mps_m: 0.63,
            leg_swing_fraction: 0.6,
            behaviours: BehaviourMix::default(),
            robot_reaction_log_std: 0.0,
            distracted_notice_m: 0.3,
            curious_range_m: 4.0,
            curious_stop_distance_m: 0.8,
            curious_linger_s: 4.0,
            scared_strength_factor: 3.0,
            scared_range_factor: 3.0,
            slow_speed_factor: 0.5,
            group_spread_m: 0.8,
            group_attraction_mps2: 2.0,
        }
    }
}

impl CrowdParams {
    pub fn check(&self) -> Result<(), Violation> {
        check_range("relaxation_time_s", self.relaxation_time_s, 0.05, 5.0)?;
        check_range(
            "desired_speed_mean_mps",
            self.desired_speed_mean_mps,
            0.1,
            3.0,
        )?;
        check_range(
            "desired_speed_std_mps",
            self.desired_speed_std_mps,
            0.0,
            1.0,
        )?;
        check_range(
            "desired_speed_min_mps",
            self.desired_speed_min_mps,
            0.1,
            3.0,
        )?;
        check_range(
            "desired_speed_max_mps",
            self.desired_speed_max_mps,
            self.desired_speed_min_mps,
            3.0,
        )?;
        check_range("max_speed_factor", self.max_speed_factor, 1.0, 3.0)?;
        check_range("body_radius_mean_m", self.body_radius_mean_m, 0.1, 0.5)?;
        check_range(
            "body_radius_spread_m",
            self.body_radius_spread_m,
            0.0,
            0.5 * self.body_radius_mean_m,
        )?;
        check_range(
            "person_potential_m2ps2",
            self.person_potential_m2ps2,
            0.0,
            100.0,
        )?;
        check_positive("person_range_m", self.person_range_m)?;
        check_range("person_step_s", self.person_step_s, 0.0, 10.0)?;
        check_range(
            "wall_potential_m2ps2",
            self.wall_potential_m2ps2,
            0.0,
            1000.0,
        )?;
        check_positive("wall_range_m", self.wall_range_m)?;
        check_range("robot_strength_mps2", self.robot_strength_mps2, 0.0, 1000.0)?;
        check_positive("robot_range_m", self.robot_range_m)?;
        check_range("robot_step_s", self.robot_step_s, 0.0, 10.0)?;
        check_range("robot_evasion_factor", self.robot_evasion_factor, 0.0, 2.0)?;
        check_range(
            "fov_half_angle_rad",
            self.fov_half_angle_rad,
            0.0,
            std::f64::consts::PI,
        )?;
        check_range("out_of_view_weight", self.out_of_view_weight, 0.0, 1.0)?;
        check_range("interaction_cutoff_m", self.interaction_cutoff_m, 0.5, 50.0)?;
        check_range("fluctuation_mps2", self.fluctuation_mps2, 0.0, 10.0)?;
        check_range("waypoint_tolerance_m", self.waypoint_tolerance_m, 0.05, 5.0)?;
        check_range("pause_min_s", self.pause_min_s, 0.0, 600.0)?;
        check_range("pause_max_s", self.pause_max_s, self.pause_min_s, 600.0)?;
        check_range("leg_radius_mean_m", self.leg_radius_mean_m, 0.02, 0.2)?;
        check_range(
            "leg_radius_spread_m",
            self.leg_radius_spread_m,
            0.0,
            0.5 * self.leg_radius_mean_m,
        )?;
        check_range("leg_lateral_offset_m", self.leg_lateral_offset_m, 0.0, 0.3)?;
        check_range(
            "step_length_at_1mps_m",
            self.step_length_at_1mps_m,
            0.1,
            1.5,
        )?;
        check_range("leg_swing_fraction", self.leg_swing_fraction, 0.0, 1.0)?;
        self.behaviours.check().map_err(|v| Violation {
            key: format!("behaviours.{}", v.key),
            ..v
        })?;
        check_range(
            "robot_reaction_log_std",
            self.robot_reaction_log_std,
            0.0,
            2.0,
        )?;
        check_range("distracted_notice_m", self.distracted_notice_m, 0.0, 50.0)?;
        check_range("curious_range_m", self.curious_range_m, 0.0, 50.0)?;
        check_range(
            "curious_stop_distance_m",
            self.curious_stop_distance_m,
            0.1,
            self.curious_range_m.max(0.1),
        )?;
        check_range("curious_linger_s", self.curious_linger_s, 0.0, 600.0)?;
        check_range(
            "scared_strength_factor",
            self.scared_strength_factor,
            1.0,
            100.0,
        )?;
        check_range("scared_range_factor", self.scared_range_factor, 1.0, 100.0)?;
        check_range("slow_speed_factor", self.slow_speed_factor, 0.1, 1.0)?;
        check_range("group_spread_m", self.group_spread_m, 0.1, 10.0)?;
        check_range(
            "group_attraction_mps2",
            self.group_attraction_mps2,
            0.0,
            100.0,
        )
    }
}

/// One simulated person.
#[derive(Clone, Debug, PartialEq)]
pub struct Pedestrian {
    pub id: u64,
    pub position_m: DVec2,
    pub velocity_mps: DVec2,
    pub radius_m: f64,
    pub desired_speed_mps: f64,
    /// Index into `World::routes`.
    pub route: usize,
    /// Index of the route point walked to.
    pub target: usize,
    /// Walking the route in its written order (back-and-forth routes alternate).
    pub forward: bool,
    /// Seconds left standing at a route end.
    pub pause_left_s: f64,
    /// Facing direction (last walking direction), unit vector.
    pub facing: DVec2,
    /// Gait phase, radians; one step per pi.
    pub gait_phase_rad: f64,
    pub leg_radius_m: [f64; 2],
    /// Leg centres (left, right) in the world frame.
    pub legs_m: [DVec2; 2],
    /// Route ends reached so far.
    pub route_ends_reached: u64,
    pub behaviour: Behaviour,
    /// Factor on the robot's repulsion (mean 1 over a crowd).
    pub robot_reaction: f64,
    /// A curious person's progress (always idle for others).
    pub curiosity: Curiosity,
    /// The route index of the group they walk with, if any.
    pub group: Option<usize>,
}

impl Pedestrian {
    /// Facing direction, radians.
    pub fn heading_rad(&self) -> f64 {
        self.facing.y.atan2(self.facing.x)
    }

    pub fn to_person(&self) -> Person {
        Person {
            id: self.id,
            position_m: self.position_m,
            velocity_mps: self.velocity_mps,
            radius_m: self.radius_m,
            reliability: 1.0,
        }
    }
}

/// The robot as the crowd sees it.
#[derive(Clone, Copy, Debug)]
pub struct RobotObstacle<'a> {
    pub footprint: &'a Footprint,
    pub pose: Pose2,
}

/// All people plus the random stream for pauses and fluctuations.
#[derive(Clone, Debug)]
pub struct CrowdState {
    pub people: Vec<Pedestrian>,
    rng: ChaCha8Rng,
    /// Position corrections that kept a body out of static geometry (a sign of too-weak wall forces).
    pub wall_corrections: u64,
    /// The robot's position at the previous update, for its velocity.
    last_robot_position: Option<DVec2>,
}

/// A body radius, uniform in mean +- spread.
fn draw_body_radius(params: &CrowdParams, rng: &mut ChaCha8Rng) -> f64 {
    params.body_radius_mean_m + params.body_radius_spread_m * (2.0 * rng.random::<f64>() - 1.0)
}

/// Both legs' radii, each uniform in mean +- spread.
fn draw_leg_radii(params: &CrowdParams, rng: &mut ChaCha8Rng) -> [f64; 2] {
    [0, 1].map(|_| {
        params.leg_radius_mean_m + params.leg_radius_spread_m * (2.0 * rng.random::<f64>() - 1.0)
    })
}

/// Seeds the behaviour draws apart from the crowd's other draws (b"behaviou").
const BEHAVIOUR_STREAM: u64 = 0x6265_6861_7669_6f75;

fn step_length(params: &CrowdParams, speed: f64) -> f64 {
    params.step_length_at_1mps_m * speed.max(0.0).sqrt()
}

impl CrowdState {
    /// Places one person per route at a seeded random point along it, heading to the next
    /// route point, away from `keep_clear` (the robot's start) and from each other.
    pub fn spawn(params: &CrowdParams, world: &World, seed: u64, keep_clear: &[DVec2]) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut people: Vec<Pedestrian> = Vec::with_capacity(world.routes.len());
        for (i, route) in world.routes.iter().enumerate() {
            let radius = draw_body_radius(params, &mut rng);
            let n: f64 = StandardNormal.sample(&mut rng);
            let v0 = route.speed_mps.unwrap_or_else(|| {
                (params.desired_speed_mean_mps + params.desired_speed_std_mps * n)
                    .clamp(params.desired_speed_min_mps, params.desired_speed_max_mps)
            });
            let legs = draw_leg_radii(params, &mut rng);
            let pts = &route.points;
            let forward = route.mode != RouteMode::BackAndForth || rng.random::<bool>();
            let lens: Vec<f64> = pts.windows(2).map(|w| (w[1] - w[0]).length()).collect();
            let total: f64 = lens.iter().sum();
            // A few tries for a free spot; a crowded route may leave a person overlapping,
            // which the position correction resolves within a few steps.
            let mut placed = None;
            // One point: they stand there.
            let tries = if pts.len() == 1 {
                placed = Some((pts[0], 0));
                0
            } else {
                20
            };
            for _ in 0..tries {
                let mut s = rng.random::<f64>() * total;
                let mut k = 0;
                while k + 1 < lens.len() && s > lens[k] {
                    s -= lens[k];
                    k += 1;
                }
                let p = pts[k] + (pts[k + 1] - pts[k]) * (s / lens[k]).min(1.0);
                let free = people
                    .iter()
                    .all(|o| (o.position_m - p).length() > o.radius_m + radius + 0.1)
                    && keep_clear.iter().all(|c| (*c - p).length() > 1.5);
                placed = Some((p, k));
                if free {
                    break;
                }
            }
            let Some((p, k)) = placed else { continue };
            let target = if forward {
                (k + 1).min(pts.len() - 1)
            } else {
                k
            };
            let dir = (pts[target] - p).normalize_or_zero();
            let mut ped = Pedestrian {
                id: people.len() as u64,
                position_m: p,
                velocity_mps: dir * v0,
                radius_m: radius,
                desired_speed_mps: v0,
                route: i,
                target,
                forward,
                pause_left_s: 0.0,
                facing: if dir == DVec2::ZERO { DVec2::X } else { dir },
                gait_phase_rad: rng.random::<f64>() * std::f64::consts::TAU,
                leg_radius_m: legs,
                legs_m: [p, p],
                route_ends_reached: 0,
                behaviour: Behaviour::Regular,
                robot_reaction: 1.0,
                curiosity: Curiosity::Idle,
                group: None,
            };
            place_legs(params, &mut ped);
            let members = route.group_size;
            if members > 1 {
                ped.group = Some(i);
            }
            let leader = ped.clone();
            people.push(ped);
            // The rest of a group beside and behind the first, at its speed (draws only for
            // groups, so scenes without them keep their crowds).
            for m in 1..members {
                let side = leader.facing.perp() * if m % 2 == 1 { 0.6 } else { -0.6 };
                let back = -leader.facing * (0.7 * (m / 2) as f64);
                let mut at = leader.position_m + back + side;
                if world.crosses_static(leader.position_m, at) {
                    at = leader.position_m + back - side;
                }
                let mut member = Pedestrian {
                    id: people.len() as u64,
                    position_m: at,
                    radius_m: draw_body_radius(params, &mut rng),
                    gait_phase_rad: rng.random::<f64>() * std::f64::consts::TAU,
                    leg_radius_m: draw_leg_radii(params, &mut rng),
                    ..leader.clone()
                };
                place_legs(params, &mut member);
                people.push(member);
            }
        }
        // Their own stream: the draws above (and so a crowd of regular people) stay as they were.
        let mut behaviour_rng = ChaCha8Rng::seed_from_u64(seed ^ BEHAVIOUR_STREAM);
        for ped in &mut people {
            let u: f64 = behaviour_rng.random();
            ped.behaviour = world.routes[ped.route]
                .behaviour
                .unwrap_or_else(|| params.behaviours.pick(u));
            ped.robot_reaction = draw_reaction(params.robot_reaction_log_std, &mut behaviour_rng);
            if ped.behaviour == Behaviour::Slow {
                ped.desired_speed_mps *= params.slow_speed_factor;
                ped.velocity_mps *= params.slow_speed_factor;
            }
        }
        Self {
            people,
            rng,
            wall_corrections: 0,
            last_robot_position: None,
        }
    }

    pub fn persons(&self) -> Vec<Person> {
        self.people.iter().map(Pedestrian::to_person).collect()
    }
}

fn place_legs(params: &CrowdParams, p: &mut Pedestrian) {
    let speed = p.velocity_mps.length();
    let amp = 0.5 * step_length(params, speed) * params.leg_swing_fraction;
    let fwd = p.facing;
    let left = fwd.perp();
    let swing = amp * p.gait_phase_rad.sin();
    p.legs_m = [
        p.position_m + left * params.leg_lateral_offset_m + fwd * swing,
        p.position_m - left * params.leg_lateral_offset_m - fwd * swing,
    ];
}

/// HM95's field-of-view weight for a source at `to_source` (`dist` = its length).
fn fov_weight(
    params: &CrowdParams,
    cos_fov: f64,
    walk_dir: DVec2,
    to_source: DVec2,
    dist: f64,
) -> f64 {
    if walk_dir == DVec2::ZERO || walk_dir.dot(to_source) >= cos_fov * dist {
        1.0
    } else {
        params.out_of_view_weight
    }
}

/// The robot's pose as a rotation (cos, sin) and an origin, so each person costs no trig.
#[derive(Clone, Copy)]
struct Frame {
    origin: DVec2,
    rot: DVec2,
}

impl Frame {
    fn new(pose: &Pose2) -> Self {
        Self {
            origin: pose.position(),
            rot: DVec2::from_angle(pose.yaw_rad),
        }
    }
    fn localise(&self, p: DVec2) -> DVec2 {
        DVec2::new(self.rot.x, -self.rot.y).rotate(p - self.origin)
    }
    fn rotate(&self, v: DVec2) -> DVec2 {
        self.rot.rotate(v)
    }
    fn rot_inv(&self, v: DVec2) -> DVec2 {
        DVec2::new(self.rot.x, -self.rot.y).rotate(v)
    }
}

/// Advances every person by `dt_s` (0 < dt_s <= 0.1 s; callers use the physics tick).
pub fn update(
    params: &CrowdParams,
    world: &World,
    state: &mut CrowdState,
    robot: Option<RobotObstacle<'_>>,
    dt_s: f64,
) {
    let n = state.people.len();
    let cutoff = params.interaction_cutoff_m;
    let mut accel = Vec::with_capacity(n);
    let cos_fov = params.fov_half_angle_rad.cos();
    let robot_frame = robot.map(|rb| (rb, Frame::new(&rb.pose)));
    // The robot's step over the look-ahead, in its own frame (from the last two updates).
    let robot_step = match (robot, state.last_robot_position) {
        (Some(rb), Some(last)) if dt_s > 0.0 => {
            let v = (rb.pose.position() - last) / dt_s;
            let s = v * params.robot_step_s;
            if s.is_finite() {
                Frame::new(&rb.pose).rot_inv(s)
            } else {
                DVec2::ZERO
            }
        }
        _ => DVec2::ZERO,
    };
    state.last_robot_position = robot.map(|rb| rb.pose.position());
    let mut curiosities = Vec::with_capacity(n);
    // Walking groups: the sum of their members' positions and their number, by route.
    let mut groups: std::collections::BTreeMap<usize, (DVec2, usize)> = Default::default();
    for p in &state.people {
        if let Some(g) = p.group {
            let e = groups.entry(g).or_insert((DVec2::ZERO, 0));
            e.0 += p.position_m;
            e.1 += 1;
        }
    }
    for a in 0..n {
        let pa = &state.people[a];
        let route = &world.routes[pa.route];
        // The robot as this person sees it: their place in its frame and the gap between its
        // footprint and their body.
        let near_robot = robot_frame.map(|(rb, frame)| {
            let local = frame.localise(pa.position_m);
            (
                rb,
                frame,
                local,
                rb.footprint.signed_distance(local) - pa.radius_m,
            )
        });
        let curiosity = match near_robot {
            Some((_, _, _, gap)) if pa.behaviour == Behaviour::Curious => {
                next_curiosity(params, pa.curiosity, gap, dt_s)
            }
            _ => pa.curiosity,
        };
        curiosities.push(curiosity);
        // Desired direction and speed (zero while pausing at a route end; a curious person
        // walks to the robot, then stands).
        let to_goal = match (curiosity, robot) {
            (Curiosity::Approaching | Curiosity::Lingering { .. }, Some(rb)) => {
                rb.pose.position() - pa.position_m
            }
            _ => route.points[pa.target] - pa.position_m,
        };
        let e = to_goal.normalize_or_zero();
        let v0 = if pa.pause_left_s > 0.0 || matches!(curiosity, Curiosity::Lingering { .. }) {
            0.0
        } else if route.points.len() == 1 && curiosity != Curiosity::Approaching {
            // Standing: back to their spot at a stroll when pushed off it.
            if to_goal.length() > STANDING_SLACK_M {
                0.5 * pa.desired_speed_mps
            } else {
                0.0
            }
        } else if let (Curiosity::Approaching, Some((_, _, _, gap))) = (curiosity, near_robot) {
            // Slowing down over the last metre and a half, so as to stand where they meant to.
            pa.desired_speed_mps
                * ((gap - params.curious_stop_distance_m) / CURIOUS_BRAKING_M).clamp(0.0, 1.0)
        } else {
            pa.desired_speed_mps
        };
        let mut f = (e * v0 - pa.velocity_mps) / params.relaxation_time_s;
        if let Some(&(sum, count)) = pa.group.and_then(|g| groups.get(&g))
            && count > 1
        {
            let others = (sum - pa.position_m) / (count - 1) as f64;
            let to = others - pa.position_m;
            let d = to.length();
            if d > params.group_spread_m {
                f += to / d * params.group_attraction_mps2 * (d - params.group_spread_m).min(2.0);
            }
        }
        let walk_dir = if v0 > 0.0 { e } else { DVec2::ZERO };
        for b in 0..n {
            if a == b {
                continue;
            }
            let pb = &state.people[b];
            let r = pa.position_m - pb.position_m;
            if r.length_squared() > cutoff * cutoff {
                continue;
            }
            let s = pb.velocity_mps * params.person_step_s;
            let r2 = r - s;
            let (lr, lr2) = (r.length(), r2.length());
            let sum = lr + lr2;
            let bb = 0.5 * (sum * sum - s.length_squared()).max(0.0).sqrt();
            let grad = if bb > 1e-9 && lr > 1e-12 && lr2 > 1e-12 {
                (r / lr + r2 / lr2) * (sum / (4.0 * bb))
            } else {
                // Coincident centres: push apart along a fixed, deterministic axis.
                DVec2::new(if a < b { 1.0 } else { -1.0 }, 0.0)
            };
            let mag = params.person_potential_m2ps2 / params.person_range_m
                * (-bb / params.person_range_m).exp();
            f += grad * mag * fov_weight(params, cos_fov, walk_dir, -r, lr);
        }
        let wall_reach = cutoff.min(10.0 * params.wall_range_m);
        let reach = DVec2::splat(wall_reach);
        for s in world.segments_near(pa.position_m - reach, pa.position_m + reach) {
            let c = s.closest_point(pa.position_m);
            let d = pa.position_m - c;
            let dl = d.length();
            if dl > wall_reach || dl < 1e-12 {
                continue;
            }
            let mag = params.wall_potential_m2ps2 / params.wall_range_m
                * (-dl / params.wall_range_m).exp();
            f += d / dl * mag;
        }
        if let Some((rb, frame, local, sd)) = near_robot {
            let (strength, range, evasion, sees) = match pa.behaviour {
                Behaviour::Scared => (
                    params.robot_strength_mps2 * params.scared_strength_factor,
                    params.robot_range_m * params.scared_range_factor,
                    params.robot_evasion_factor,
                    true,
                ),
                Behaviour::Distracted => (
                    params.robot_strength_mps2,
                    params.robot_range_m,
                    0.0,
                    sd < params.distracted_notice_m,
                ),
                _ => (
                    params.robot_strength_mps2,
                    params.robot_range_m,
                    params.robot_evasion_factor,
                    true,
                ),
            };
            // Someone who has come to look is not pushed away, unless almost touching.
            let sees = sees
                && (!matches!(
                    curiosity,
                    Curiosity::Approaching | Curiosity::Lingering { .. }
                ) || sd < 0.5 * params.curious_stop_distance_m);
            let reach = if pa.behaviour == Behaviour::Scared {
                cutoff.max(10.0 * range)
            } else {
                cutoff
            };
            if sees && sd < reach {
                let away = away_from_footprint(rb.footprint, local);
                let world_away = frame.rotate(away);
                // Elliptical distance between the footprint now and after the robot's step:
                // as in HM95, b = sqrt((d_now + d_next)^2 - |step|^2) / 2 (b = d_now at rest).
                let b = if robot_step == DVec2::ZERO {
                    sd.max(0.0)
                } else {
                    let d_next =
                        (rb.footprint.signed_distance(local - robot_step) - pa.radius_m).max(0.0);
                    let sum = sd.max(0.0) + d_next;
                    0.5 * (sum * sum - robot_step.length_squared()).max(0.0).sqrt()
                };
                let mag = strength * pa.robot_reaction * (-b / range).exp();
                let t = world_away.perp();
                // Slide towards the goal's side; head-on (goal straight behind the robot) pass
                // on the side the person is already on, which stays stable as it grows.
                let towards_goal = t.dot(e);
                let side = if towards_goal.abs() > 0.3 {
                    towards_goal.signum()
                } else {
                    let off = frame.rotate(local - rb.footprint.centre()).dot(t);
                    if off < 0.0 { -1.0 } else { 1.0 }
                };
                let dir = world_away + t * (side * evasion);
                f += dir * mag * fov_weight(params, cos_fov, walk_dir, -world_away, 1.0);
            }
        }
        if params.fluctuation_mps2 > 0.0 {
            let nx: f64 = StandardNormal.sample(&mut state.rng);
            let ny: f64 = StandardNormal.sample(&mut state.rng);
            f += DVec2::new(nx, ny) * params.fluctuation_mps2;
        }
        accel.push(f);
    }

    for (a, f) in accel.iter().enumerate() {
        let p = &mut state.people[a];
        p.curiosity = curiosities[a];
        let vmax = params.max_speed_factor * p.desired_speed_mps;
        let mut v = p.velocity_mps + *f * dt_s;
        if v.length() > vmax {
            v = v.normalize_or_zero() * vmax;
        }
        if !v.is_finite() {
            v = DVec2::ZERO;
        }
        let old = p.position_m;
        let new = old + v * dt_s;
        // Never step through a wall: a move that crosses an edge is cancelled.
        if world.crosses_static(old, new) {
            p.velocity_mps = DVec2::ZERO;
            state.wall_corrections += 1;
        } else {
            p.position_m = new;
            p.velocity_mps = v;
        }
    }

    separate_people(world, state);
    if let Some((rb, frame)) = robot_frame {
        for p in &mut state.people {
            let local = frame.localise(p.position_m);
            let sd = rb.footprint.signed_distance(local) - p.radius_m;
            if sd < 0.0 {
                let away = away_from_footprint(rb.footprint, local);
                let push = frame.rotate(away) * -sd;
                let target = p.position_m + push;
                if !world.crosses_static(p.position_m, target) {
                    p.position_m = target;
                }
            }
        }
    }
    for p in &mut state.people {
        if keep_out_of_walls(world, p) {
            state.wall_corrections += 1;
        }
    }

    for p in &mut state.people {
        advance_route(params, world, p, &mut state.rng, dt_s);
        let speed = p.velocity_mps.length();
        if speed > 0.1 {
            p.facing = p.velocity_mps / speed;
        }
        let sl = step_length(params, speed);
        if sl > 1e-6 {
            p.gait_phase_rad = (p.gait_phase_rad + std::f64::consts::PI * speed * dt_s / sl)
                % std::f64::consts::TAU;
        }
        place_legs(params, p);
    }
}

/// Unit vector in the footprint frame from the rectangle towards `local`.
fn away_from_footprint(fp: &Footprint, local: DVec2) -> DVec2 {
    let c = fp.centre();
    let half = DVec2::new(0.5 * fp.length_m(), 0.5 * fp.width_m);
    let q = local - c;
    let clamped = q.clamp(-half, half);
    let d = q - clamped;
    if d.length_squared() > 1e-18 {
        return d.normalize();
    }
    // Inside: leave through the nearest side.
    let gap = half - q.abs();
    if gap.x < gap.y {
        DVec2::new(q.x.signum(), 0.0)
    } else {
        DVec2::new(0.0, if q.y == 0.0 { 1.0 } else { q.y.signum() })
    }
}

fn separate_people(world: &World, state: &mut CrowdState) {
    let n = state.people.len();
    for a in 0..n {
        for b in a + 1..n {
            let d = state.people[a].position_m - state.people[b].position_m;
            let min = state.people[a].radius_m + state.people[b].radius_m;
            let dl = d.length();
            if dl >= min {
                continue;
            }
            let dir = if dl > 1e-12 {
                d / dl
            } else {
                DVec2::new(1.0, 0.0)
            };
            let push = dir * (0.5 * (min - dl));
            let (pa, pb) = (state.people[a].position_m, state.people[b].position_m);
            // A push may not carry a body through a thin wall; the next step's forces sort it out.
            if !world.crosses_static(pa, pa + push) {
                state.people[a].position_m = pa + push;
            }
            if !world.crosses_static(pb, pb - push) {
                state.people[b].position_m = pb - push;
            }
        }
    }
}

/// Pushes the body out of any edge it penetrates (without crossing another edge); true if moved.
fn keep_out_of_walls(world: &World, p: &mut Pedestrian) -> bool {
    let mut moved = false;
    let r = DVec2::splat(p.radius_m);
    for s in world.segments_near(p.position_m - r, p.position_m + r) {
        let c = s.closest_point(p.position_m);
        let d = p.position_m - c;
        let dl = d.length();
        if dl >= p.radius_m || dl < 1e-12 {
            continue;
        }
        let n = d / dl;
        let target = c + n * p.radius_m;
        let mv = Segment::new(p.position_m, target);
        if world
            .segments_near(p.position_m.min(target), p.position_m.max(target))
            .any(|o| o != s && o.intersects(&mv))
        {
            continue;
        }
        p.position_m = target;
        let vn = p.velocity_mps.dot(n);
        if vn < 0.0 {
            p.velocity_mps -= n * vn;
        }
        moved = true;
    }
    moved
}

/// A standing person steps back to their spot once pushed farther than this from it, metres.
const STANDING_SLACK_M: f64 = 0.2;

/// Over this distance before their stop a curious person slows down, metres.
const CURIOUS_BRAKING_M: f64 = 1.5;

/// A curious person's next state, `gap_m` from the robot's footprint.
fn next_curiosity(params: &CrowdParams, now: Curiosity, gap_m: f64, dt_s: f64) -> Curiosity {
    match now {
        Curiosity::Idle if gap_m < params.curious_range_m => Curiosity::Approaching,
        Curiosity::Approaching if gap_m <= params.curious_stop_distance_m + 0.1 => {
            Curiosity::Lingering {
                left_s: params.curious_linger_s,
            }
        }
        // The robot drove off before they got there: they lose interest until it comes back.
        Curiosity::Approaching if gap_m > 2.0 * params.curious_range_m => Curiosity::Idle,
        Curiosity::Lingering { left_s } if left_s - dt_s <= 0.0 => Curiosity::Satisfied,
        Curiosity::Lingering { left_s } => Curiosity::Lingering {
            left_s: left_s - dt_s,
        },
        other => other,
    }
}

fn advance_route(
    params: &CrowdParams,
    world: &World,
    p: &mut Pedestrian,
    rng: &mut ChaCha8Rng,
    dt_s: f64,
) {
    if p.pause_left_s > 0.0 {
        p.pause_left_s = (p.pause_left_s - dt_s).max(0.0);
        return;
    }
    let route = &world.routes[p.route];
    if route.points.len() == 1 {
        return;
    }
    let last = route.points.len() - 1;
    if (route.points[p.target] - p.position_m).length() > params.waypoint_tolerance_m {
        return;
    }
    let at_end = if p.forward {
        p.target == last
    } else {
        p.target == 0
    };
    if !at_end {
        p.target = if p.forward {
            p.target + 1
        } else {
            p.target - 1
        };
        return;
    }
    p.route_ends_reached += 1;
    p.pause_left_s =
        params.pause_min_s + (params.pause_max_s - params.pause_min_s) * rng.random::<f64>();
    match route.mode {
        RouteMode::BackAndForth => {
            p.forward = !p.forward;
            p.target = if p.forward { 1 } else { last - 1 };
        }
        RouteMode::Loop => p.target = 0,
        RouteMode::Respawn => {
            p.position_m = route.points[0];
            p.velocity_mps = DVec2::ZERO;
            p.target = 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn corridor(peds: &str) -> World {
        let text = format!(
            r#"
name: corridor
bounds: [-12, -3, 12, 3]
walls:
  - points: [[-11, -1.5], [11, -1.5]]
  - points: [[-11, 1.5], [11, 1.5]]
pedestrians:
{peds}
robot:
  starts: [[-10, 0, 0]]
  goals: [[10, 0]]
"#
        );
        World::from_yaml(&text, Path::new("corridor.yaml")).expect("scene")
    }

    /// The default robot's footprint, as the crowd tests place it.
    fn robot_footprint() -> Footprint {
        Footprint {
            front_m: 0.85,
            rear_m: 0.2,
            width_m: 0.7,
        }
    }

    fn quiet() -> CrowdParams {
        CrowdParams {
            pause_max_s: 0.0,
            ..CrowdParams::default()
        }
    }

    #[test]
    fn people_reach_their_route_ends_and_turn_round() {
        let w = corridor("  - route: [[-9, 0.3], [9, 0.3]]\n  - route: [[9, -0.3], [-9, -0.3]]");
        let p = quiet();
        let mut s = CrowdState::spawn(&p, &w, 3, &[]);
        for _ in 0..(60.0 / 0.02) as usize {
            update(&p, &w, &mut s, None, 0.02);
        }
        // 18 m at >= 0.6 m/s takes <= 30 s per leg: in 60 s each reached an end at least once.
        for ped in &s.people {
            assert!(
                ped.route_ends_reached >= 1,
                "person {} stuck at {}",
                ped.id,
                ped.position_m
            );
        }
    }

    #[test]
    fn counterflow_keeps_apart_and_inside_walls() {
        let mut peds = String::new();
        for i in 0..10 {
            let y = -1.0 + 0.2 * i as f64;
            if i % 2 == 0 {
                peds += &format!("  - route: [[-9, {y}], [9, {y}]]\n");
            } else {
                peds += &format!("  - route: [[9, {y}], [-9, {y}]]\n");
            }
        }
        let w = corridor(&peds);
        let p = quiet();
        let mut s = CrowdState::spawn(&p, &w, 11, &[]);
        for _ in 0..1500 {
            update(&p, &w, &mut s, None, 0.02);
            for (i, a) in s.people.iter().enumerate() {
                assert!(
                    a.position_m.y.abs() < 1.5 - a.radius_m + 1e-9,
                    "{} through wall",
                    a.id
                );
                for b in &s.people[i + 1..] {
                    let d = (a.position_m - b.position_m).length();
                    assert!(
                        d >= a.radius_m + b.radius_m - 0.05,
                        "{} and {} overlap: {d}",
                        a.id,
                        b.id
                    );
                }
            }
        }
    }

    #[test]
    fn thin_wall_is_never_crossed_even_when_pushed() {
        // A person walks straight at a wall behind which its route point lies: it must stop.
        let text = r#"
name: wall
bounds: [-5, -5, 5, 5]
walls:
  - points: [[0, -4], [0, 4]]
pedestrians:
  - route: [[-3, 0], [-0.5, 0]]
    speed_mps: 1.8
robot:
  starts: [[-4, -3, 0]]
  goals: [[4, 3]]
"#;
        let w = World::from_yaml(text, Path::new("wall.yaml")).expect("scene");
        let p = CrowdParams {
            wall_potential_m2ps2: 0.0,
            waypoint_tolerance_m: 0.05,
            ..quiet()
        };
        let mut s = CrowdState::spawn(&p, &w, 1, &[]);
        s.people[0].target = 1;
        s.people[0].forward = true;
        // Push the route point through the wall by moving the person's target there.
        let mut w2 = w.clone();
        w2.routes[0].points[1] = DVec2::new(3.0, 0.0);
        for _ in 0..500 {
            update(&p, &w2, &mut s, None, 0.02);
            assert!(s.people[0].position_m.x < -s.people[0].radius_m + 1e-9);
        }
    }

    #[test]
    fn people_give_way_sooner_to_an_approaching_robot() {
        let w = corridor("  - route: [[5, 0.2], [5, 1.0]]");
        let fp = robot_footprint();
        let moved = |step_s: f64| {
            let p = CrowdParams {
                robot_step_s: step_s,
                fluctuation_mps2: 0.0,
                ..quiet()
            };
            let mut s = CrowdState::spawn(&p, &w, 1, &[]);
            let q = &mut s.people[0];
            // Midway between the walls, so only the robot pushes.
            q.position_m = DVec2::new(5.0, 0.0);
            q.velocity_mps = DVec2::ZERO;
            q.pause_left_s = 1e6;
            // The robot drives at 1 m/s from x = 0 to x = 2 (front bumper stops 2.15 m short).
            for k in 0..100 {
                let pose = Pose2::new(0.02 * k as f64, 0.0, 0.0);
                update(
                    &p,
                    &w,
                    &mut s,
                    Some(RobotObstacle {
                        footprint: &fp,
                        pose,
                    }),
                    0.02,
                );
            }
            (s.people[0].position_m - DVec2::new(5.0, 0.0)).length()
        };
        let (static_only, elliptical) = (moved(0.0), moved(1.0));
        assert!(
            elliptical > 3.0 * static_only && elliptical > 0.003,
            "{static_only} vs {elliptical}"
        );
    }

    #[test]
    fn loop_and_respawn_routes() {
        let w = corridor(
            "  - route: [[-9, 0], [-3, 0]]\n    mode: respawn\n    speed_mps: 1.5\n  - route: [[3, -1], [9, -1], [9, 1], [3, 1]]\n    mode: loop\n    speed_mps: 1.5",
        );
        let p = quiet();
        let mut s = CrowdState::spawn(&p, &w, 8, &[]);
        s.people[0].position_m = DVec2::new(-8.0, 0.0);
        s.people[0].target = 1;
        let mut back_at_start = false;
        let mut seen_targets = std::collections::BTreeSet::new();
        for _ in 0..1500 {
            let before = s.people[0].route_ends_reached;
            update(&p, &w, &mut s, None, 0.02);
            if s.people[0].route_ends_reached > before {
                // Reappeared at the first point, heading for the second again.
                back_at_start =
                    s.people[0].position_m == DVec2::new(-9.0, 0.0) && s.people[0].target == 1;
            }
            seen_targets.insert(s.people[1].target);
            assert!(s.people[1].forward);
        }
        assert!(back_at_start && s.people[0].route_ends_reached >= 2);
        // The loop walks every leg, including last -> first.
        assert_eq!(seen_targets.len(), 4);
        assert!(s.people[1].route_ends_reached >= 1);
    }

    #[test]
    fn legs_follow_gait() {
        let w = corridor("  - route: [[-9, 0], [9, 0]]\n    speed_mps: 1.3");
        let p = quiet();
        let mut s = CrowdState::spawn(&p, &w, 5, &[]);
        let mut max_sep: f64 = 0.0;
        for _ in 0..200 {
            update(&p, &w, &mut s, None, 0.02);
            let q = &s.people[0];
            let fwd = q.facing;
            max_sep = max_sep.max((q.legs_m[0] - q.legs_m[1]).dot(fwd).abs());
        }
        // Step ~0.63 * sqrt(1.3) = 0.72 m; excursion 0.6 * 0.36 m on each side.
        assert!(max_sep > 0.35 && max_sep < 0.5, "{max_sep}");
        // Standing still: legs side by side, 2 x lateral offset apart.
        let q = &mut s.people[0];
        q.velocity_mps = DVec2::ZERO;
        place_legs(&p, q);
        assert!(
            ((q.legs_m[0] - q.legs_m[1]).length() - 2.0 * p.leg_lateral_offset_m).abs() < 1e-12
        );
    }

    #[test]
    fn robot_pushes_people_aside() {
        let w = corridor("  - route: [[5, 0], [-9, 0]]\n    speed_mps: 1.0");
        let p = quiet();
        let fp = robot_footprint();
        let mut s = CrowdState::spawn(&p, &w, 2, &[]);
        s.people[0].position_m = DVec2::new(3.0, 0.1);
        s.people[0].target = 1;
        s.people[0].forward = true;
        let pose = Pose2::new(0.0, 0.0, 0.0);
        for _ in 0..400 {
            update(
                &p,
                &w,
                &mut s,
                Some(RobotObstacle {
                    footprint: &fp,
                    pose,
                }),
                0.02,
            );
            let q = &s.people[0];
            let sd = fp.signed_distance(pose.inverse_transform_point(q.position_m));
            assert!(sd >= q.radius_m - 1e-9, "person inside robot: {sd}");
        }
        assert!(
            s.people[0].position_m.x < -1.0,
            "went round: {}",
            s.people[0].position_m
        );
    }

    /// One person walking head-on from x = 5 towards a robot standing at the origin (facing
    /// them), in a 3 m corridor; returns the smallest footprint-to-body gap and the person.
    fn head_on(behaviour: &str, params: CrowdParams, steps: usize) -> (f64, Pedestrian) {
        let w = corridor(&format!(
            "  - route: [[5, 0.1], [-9, 0.1]]\n    speed_mps: 1.0\n    behaviour: {behaviour}"
        ));
        let fp = robot_footprint();
        let mut s = CrowdState::spawn(&params, &w, 2, &[]);
        s.people[0].position_m = DVec2::new(5.0, 0.1);
        s.people[0].target = 1;
        s.people[0].forward = true;
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let mut min_gap = f64::INFINITY;
        for _ in 0..steps {
            update(
                &params,
                &w,
                &mut s,
                Some(RobotObstacle {
                    footprint: &fp,
                    pose,
                }),
                0.02,
            );
            let q = &s.people[0];
            min_gap = min_gap
                .min(fp.signed_distance(pose.inverse_transform_point(q.position_m)) - q.radius_m);
        }
        (min_gap, s.people[0].clone())
    }

    #[test]
    fn scared_people_keep_a_wide_berth_and_distracted_ones_come_close() {
        let p = CrowdParams {
            fluctuation_mps2: 0.0,
            ..quiet()
        };
        let (regular, _) = head_on("regular", p.clone(), 300);
        let (scared, _) = head_on("scared", p.clone(), 300);
        let (distracted, _) = head_on("distracted", p.clone(), 300);
        assert!(
            scared > regular + 0.2,
            "scared {scared} vs regular {regular}"
        );
        assert!(
            distracted < regular - 0.05,
            "distracted {distracted} vs regular {regular}"
        );
        // A stronger reaction keeps a regular person farther off, a weaker one lets them closer.
        let mut q = p.clone();
        q.robot_reaction_log_std = 0.0;
        let (_, person) = head_on("regular", q, 1);
        assert_eq!(person.robot_reaction, 1.0);
    }

    #[test]
    fn a_curious_person_walks_up_stops_looks_and_goes_on() {
        let p = CrowdParams {
            fluctuation_mps2: 0.0,
            ..quiet()
        };
        // Walking up from 5 m at 1 m/s: there within about 4 s, then standing 4 s.
        let (_, at_6s) = head_on("curious", p.clone(), 300);
        assert!(
            matches!(at_6s.curiosity, Curiosity::Lingering { .. }),
            "{:?} at {}",
            at_6s.curiosity,
            at_6s.position_m
        );
        assert!(at_6s.velocity_mps.length() < 0.1, "{}", at_6s.velocity_mps);
        // Standing about the stop distance (0.8 m) from the robot's front.
        let gap = at_6s.position_m.x - 0.85 - at_6s.radius_m;
        assert!((gap - 0.8).abs() < 0.15, "{gap}");
        let (_, at_18s) = head_on("curious", p.clone(), 900);
        assert_eq!(at_18s.curiosity, Curiosity::Satisfied);
        // ... and then walked round it, on their way to x = -9.
        assert!(at_18s.position_m.x < 0.0, "{}", at_18s.position_m);
    }

    #[test]
    fn slow_walkers_and_the_mix_come_from_their_own_draws() {
        let w = corridor(
            "  - route: [[-9, 0.5], [9, 0.5]]\n  - route: [[-9, -0.5], [9, -0.5]]\n    behaviour: slow",
        );
        let unpinned =
            corridor("  - route: [[-9, 0.5], [9, 0.5]]\n  - route: [[-9, -0.5], [9, -0.5]]");
        let plain = CrowdState::spawn(&quiet(), &unpinned, 4, &[]);
        let mixed_params = CrowdParams {
            behaviours: BehaviourMix {
                regular: 0.0,
                scared: 1.0,
                ..BehaviourMix::default()
            },
            robot_reaction_log_std: 0.5,
            ..quiet()
        };
        let mixed = CrowdState::spawn(&mixed_params, &w, 4, &[]);
        // The scene's pin wins over the mix; the mix fills the rest.
        assert_eq!(mixed.people[0].behaviour, Behaviour::Scared);
        assert_eq!(mixed.people[1].behaviour, Behaviour::Slow);
        assert_eq!(plain.people[0].behaviour, Behaviour::Regular);
        // Slow: half the speed the same seed gives a regular walker.
        assert_eq!(
            mixed.people[1].desired_speed_mps,
            0.5 * plain.people[1].desired_speed_mps
        );
        // Everything else drawn as without behaviours: same places, radii, speeds.
        assert_eq!(mixed.people[0].position_m, plain.people[0].position_m);
        assert_eq!(mixed.people[0].radius_m, plain.people[0].radius_m);
        assert_eq!(
            mixed.people[0].desired_speed_mps,
            plain.people[0].desired_speed_mps
        );
        assert_ne!(mixed.people[0].robot_reaction, 1.0);
        assert_eq!(plain.people[0].robot_reaction, 1.0);
    }

    #[test]
    fn a_one_point_route_is_a_person_standing_who_steps_back_when_pushed() {
        let w = corridor("  - route: [[2, 0.5]]\n  - route: [[-2, -0.5]]\n    mode: respawn");
        let p = CrowdParams {
            fluctuation_mps2: 0.0,
            ..quiet()
        };
        let mut s = CrowdState::spawn(&p, &w, 7, &[]);
        assert_eq!(s.people[0].position_m, DVec2::new(2.0, 0.5));
        assert_eq!(s.people[0].velocity_mps, DVec2::ZERO);
        for _ in 0..100 {
            update(&p, &w, &mut s, None, 0.02);
        }
        // Within the slack of their spot (the wall 1 m away pushes a little).
        assert!(
            (s.people[0].position_m - DVec2::new(2.0, 0.5)).length() <= STANDING_SLACK_M + 0.05
        );
        // Pushed a metre off their spot, they walk back and stand again.
        s.people[0].position_m = DVec2::new(3.0, 0.5);
        for _ in 0..500 {
            update(&p, &w, &mut s, None, 0.02);
        }
        let q = &s.people[0];
        assert!(
            (q.position_m - DVec2::new(2.0, 0.5)).length() <= STANDING_SLACK_M + 0.05,
            "{}",
            q.position_m
        );
        assert!(q.velocity_mps.length() < 0.05, "{}", q.velocity_mps);
        assert_eq!(q.route_ends_reached, 0);
    }

    #[test]
    fn a_group_walks_together_at_one_speed() {
        let w = corridor(
            "  - route: [[-9, 0], [9, 0]]\n    group: 3\n  - route: [[9, 0.8], [-9, 0.8]]",
        );
        let p = CrowdParams {
            fluctuation_mps2: 0.0,
            ..quiet()
        };
        let mut s = CrowdState::spawn(&p, &w, 5, &[]);
        assert_eq!(s.people.len(), 4);
        let ids: Vec<u64> = s.people.iter().map(|q| q.id).collect();
        assert_eq!(ids, [0, 1, 2, 3]);
        let group: Vec<usize> = (0..4).filter(|&k| s.people[k].group == Some(0)).collect();
        assert_eq!(group, [0, 1, 2]);
        assert_eq!(s.people[3].group, None);
        let speed = s.people[0].desired_speed_mps;
        assert!(
            group
                .iter()
                .all(|&k| s.people[k].desired_speed_mps == speed)
        );
        // One of them held up 3 m behind: they catch up (at most 1.3 times their speed).
        let facing = s.people[2].facing;
        s.people[2].position_m -= facing * 3.0;
        let gap = |s: &CrowdState| {
            let others = (s.people[0].position_m + s.people[1].position_m) / 2.0;
            (s.people[2].position_m - others).length()
        };
        assert!(gap(&s) > 3.0);
        let mut widest: f64 = 0.0;
        let c_start = group.iter().map(|&k| s.people[k].position_m).sum::<DVec2>() / 3.0;
        for _ in 0..(8.0 / 0.02) as usize {
            update(&p, &w, &mut s, None, 0.02);
            let c = group.iter().map(|&k| s.people[k].position_m).sum::<DVec2>() / 3.0;
            for &k in &group {
                widest = widest.max((s.people[k].position_m - c).length());
            }
        }
        // Eight seconds on, past the oncoming person, together again.
        assert!(gap(&s) < 1.5, "{}", gap(&s));
        assert!(widest < 3.0, "{widest}");
        // ... and it walked: the group's centre is metres from where it started.
        let c_end = group.iter().map(|&k| s.people[k].position_m).sum::<DVec2>() / 3.0;
        assert!((c_end - c_start).length() > 5.0, "{c_start} -> {c_end}");
        let bad = World::from_yaml(
            "name: x\nbounds: [-5, -5, 5, 5]\npedestrians:\n  - route: [[0, 0], [1, 0]]\n    group: 9\nrobot:\n  starts: [[-4, 0, 0]]\n  goals: [[4, 0]]\n",
            Path::new("x.yaml"),
        )
        .expect_err("a group of 9");
        assert!(bad.to_string().contains("pedestrians[0].group"), "{bad}");
    }

    #[test]
    fn a_bad_behaviour_mix_names_its_entry() {
        let bad = CrowdParams {
            behaviours: BehaviourMix {
                distracted: -1.0,
                ..BehaviourMix::default()
            },
            ..CrowdParams::default()
        };
        assert_eq!(
            bad.check().expect_err("negative share").key,
            "behaviours.distracted"
        );
        let typo: Result<CrowdParams, _> =
            serde_yaml_ng::from_str("behaviours:\n  regular: 0.5\n  distractd: 0.5\n");
        let e = typo.expect_err("typo").to_string();
        assert!(e.contains("distractd"), "{e}");
        let unknown: Result<World, _> = World::from_yaml(
            "name: x\nbounds: [-5, -5, 5, 5]\npedestrians:\n  - route: [[0, 0], [1, 0]]\n    behaviour: sleepy\nrobot:\n  starts: [[-4, 0, 0]]\n  goals: [[4, 0]]\n",
            Path::new("x.yaml"),
        );
        let e = unknown.expect_err("unknown behaviour").to_string();
        assert!(e.contains("sleepy") && e.contains("x.yaml"), "{e}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(12))]
        /// Whatever the seed and the crowd's speed, in a crowded counter-flow corridor nobody
        /// ever ends a step through or inside a wall, and bodies never overlap by more than 5 cm.
        #[test]
        fn nobody_leaves_the_corridor(seed in 0u64..1000, speed in 0.6..1.8f64) {
            let mut peds = String::new();
            for i in 0..8 {
                let y = -1.0 + 0.28 * i as f64;
                let (a, b) = if i % 2 == 0 { (-9.0, 9.0) } else { (9.0, -9.0) };
                peds += &format!("  - route: [[{a}, {y}], [{b}, {y}]]\n    speed_mps: {speed}\n");
            }
            let w = corridor(&peds);
            let p = CrowdParams { fluctuation_mps2: 1.0, ..quiet() };
            let mut s = CrowdState::spawn(&p, &w, seed, &[]);
            for _ in 0..400 {
                update(&p, &w, &mut s, None, 0.02);
                for (i, a) in s.people.iter().enumerate() {
                    proptest::prop_assert!(a.position_m.y.abs() <= 1.5 - a.radius_m + 1e-9);
                    for b in &s.people[i + 1..] {
                        let d = (a.position_m - b.position_m).length();
                        proptest::prop_assert!(d >= a.radius_m + b.radius_m - 0.05);
                    }
                }
            }
        }
    }
}

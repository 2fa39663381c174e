//! The whole simulator as one step function: robot, crowd, lidars, odometry, contacts and
//! the episode's metrics, advanced on a fixed physics tick.
//!
//! ```
//! use swan_sim::sim::{Sim, SimParams};
//! use swan_sim::robot::Command;
//! use swan_sim::world::World;
//! let world = World::from_yaml(swan_sim::scenes::TRAINING, "training.yaml".as_ref()).unwrap();
//! let sim = Sim::new(SimParams::default(), world).unwrap();
//! let mut state = sim.reset(42);
//! let out = sim.step(&mut state, Command { speed_mps: 0.5, steer_rad: 0.0 }, 0.1).unwrap();
//! assert_eq!(out.scans.len(), 2); // both lidars, 10 Hz
//! assert_eq!(out.odom.len(), 5); // 50 Hz
//! ```
//!
//! Time is integer nanoseconds and every rate divides the physics rate, so a run is a pure
//! function of (params, scene, seed, commands): the same inputs give the same bits.

use crate::crowd::{self, CrowdParams, CrowdState, RobotObstacle};
use crate::lidar::{LabelledScan, Lidar, LidarParams};
use crate::robot::{
    self, Command, OdomParams, OdomReading, Odometry, RobotError, RobotParams, RobotState, Twist,
};
use crate::world::{SceneError, StaticId, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use swan_common::geometry::wrap_angle;
use swan_common::params::{NodeParams, Violation, check_range};
use swan_common::{DVec2, Person, Pose2, Time};

/// Episode rules and metric thresholds (paper, Sec. V-A).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeParams {
    /// A run that has not reached the goal after this long is incomplete, seconds (paper: 60).
    pub time_limit_s: f64,
    /// The goal is reached when `base_link` is this close to it, metres.
    pub goal_tolerance_m: f64,
    /// A contact while the robot is faster than this is an active collision, m/s (paper: 0.4).
    pub v_safe_mps: f64,
    /// Intimate-space radius: robot-to-body distances below this are intrusions, metres (0.45).
    pub intimate_distance_m: f64,
    /// Personal-space radius, metres (1.2).
    pub personal_distance_m: f64,
    /// The robot stops dead instead of driving into walls and obstacles (as a real bumper would).
    pub stop_on_static_contact: bool,
    /// Slower than this the robot counts as stopped (time stopped, freezing), m/s.
    pub stopped_speed_mps: f64,
    /// A stop at least this long with someone within `freeze_radius_m` is a freeze, seconds.
    pub freeze_after_s: f64,
    /// How near a person must be for a stop to count towards freezing, metres (footprint to body).
    pub freeze_radius_m: f64,
}

impl Default for EpisodeParams {
    fn default() -> Self {
        Self {
            time_limit_s: 60.0,
            goal_tolerance_m: 0.5,
            v_safe_mps: 0.4,
            intimate_distance_m: 0.45,
            personal_distance_m: 1.2,
            stop_on_static_contact: true,
            stopped_speed_mps: 0.05,
            freeze_after_s: 5.0,
            freeze_radius_m: 2.0,
        }
    }
}

/// Parameters of the simulator node (`headless_sim`), one struct for everything.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Scene file the node loads (the core takes a loaded [`World`]).
    pub scene_file: String,
    /// Physics tick rate (robot and crowd integration), Hz.
    pub physics_hz: f64,
    /// Contact sampling rate, Hz (paper: 50; must divide `physics_hz`).
    pub contact_hz: f64,
    /// Odometry rate, Hz (must divide `physics_hz`).
    pub odom_hz: f64,
    pub robot: RobotParams,
    pub odom: OdomParams,
    pub lidar_front: LidarParams,
    pub lidar_rear: LidarParams,
    pub crowd: CrowdParams,
    pub episode: EpisodeParams,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            scene_file: "params/scenes/training.yaml".into(),
            physics_hz: 50.0,
            contact_hz: 50.0,
            odom_hz: 50.0,
            robot: RobotParams::default(),
            odom: OdomParams::default(),
            lidar_front: LidarParams::default_front(),
            lidar_rear: LidarParams::default_rear(),
            crowd: CrowdParams::default(),
            episode: EpisodeParams::default(),
        }
    }
}

fn prefixed(prefix: &str, r: Result<(), Violation>) -> Result<(), Violation> {
    r.map_err(|v| Violation {
        key: format!("{prefix}.{}", v.key),
        ..v
    })
}

/// How many physics ticks one period of `rate_hz` is, if it divides the physics rate.
fn divider(key: &str, rate_hz: f64, physics_hz: f64) -> Result<u64, Violation> {
    check_range(key, rate_hz, 0.1, physics_hz)?;
    let k = (physics_hz / rate_hz).round();
    if ((physics_hz / k) - rate_hz).abs() > 1e-9 * rate_hz {
        return Err(Violation::new(
            key,
            rate_hz,
            format!("a divisor of physics_hz = {physics_hz} (physics_hz / n)"),
        ));
    }
    Ok(k as u64)
}

impl NodeParams for SimParams {
    fn validate(&self) -> Result<(), Violation> {
        check_range("physics_hz", self.physics_hz, 10.0, 2000.0)?;
        if (1e9 / self.physics_hz).fract() != 0.0 {
            return Err(Violation::new(
                "physics_hz",
                self.physics_hz,
                "a rate whose period is a whole number of nanoseconds",
            ));
        }
        divider("contact_hz", self.contact_hz, self.physics_hz)?;
        divider("odom_hz", self.odom_hz, self.physics_hz)?;
        prefixed("robot", self.robot.check())?;
        prefixed("odom", self.odom.check())?;
        prefixed("lidar_front", self.lidar_front.check())?;
        prefixed("lidar_rear", self.lidar_rear.check())?;
        for (key, l) in [
            ("lidar_front", &self.lidar_front),
            ("lidar_rear", &self.lidar_rear),
        ] {
            // A lidar far off the footprint is almost always a footprint edited without its
            // mounts (the defaults sit 5 cm inside the default footprint's corners).
            let d = self
                .robot
                .footprint
                .signed_distance(DVec2::new(l.mount_x_m, l.mount_y_m));
            if d > 0.2 {
                return Err(Violation::new(
                    format!("{key}.mount_x_m"),
                    format!("({}, {})", l.mount_x_m, l.mount_y_m),
                    "a mount within 0.2 m of robot.footprint",
                ));
            }
        }
        divider(
            "lidar_front.rate_hz",
            self.lidar_front.rate_hz,
            self.physics_hz,
        )?;
        divider(
            "lidar_rear.rate_hz",
            self.lidar_rear.rate_hz,
            self.physics_hz,
        )?;
        prefixed("crowd", self.crowd.check())?;
        let e = &self.episode;
        check_range("episode.time_limit_s", e.time_limit_s, 1.0, 1e6)?;
        check_range("episode.goal_tolerance_m", e.goal_tolerance_m, 0.01, 10.0)?;
        check_range("episode.v_safe_mps", e.v_safe_mps, 0.0, 10.0)?;
        check_range(
            "episode.intimate_distance_m",
            e.intimate_distance_m,
            0.0,
            10.0,
        )?;
        check_range(
            "episode.personal_distance_m",
            e.personal_distance_m,
            e.intimate_distance_m,
            10.0,
        )?;
        check_range("episode.stopped_speed_mps", e.stopped_speed_mps, 0.0, 1.0)?;
        check_range("episode.freeze_after_s", e.freeze_after_s, 0.1, 1e6)?;
        check_range("episode.freeze_radius_m", e.freeze_radius_m, 0.0, 100.0)
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("invalid simulator parameter `{}` = {}: allowed {}", .0.key, .0.value, .0.allowed)]
    Params(Violation),
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error("time step dt_s = {dt_s} must be finite and in [0, 10] s")]
    BadTimeStep { dt_s: f64 },
}

/// What the robot is told, in either form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RobotInput {
    Command(Command),
    Twist(Twist),
}

impl From<Command> for RobotInput {
    fn from(c: Command) -> Self {
        RobotInput::Command(c)
    }
}

impl From<Twist> for RobotInput {
    fn from(t: Twist) -> Self {
        RobotInput::Twist(t)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ContactWith {
    Person(u64),
    Static(StaticId),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum EpisodeStatus {
    Running,
    /// Goal reached within the time limit.
    Complete,
    TimedOut,
}

/// Something that happened during a step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Event {
    /// A contact began (sampled at `contact_hz`); `active` if the robot was faster than v_safe.
    ContactStart {
        stamp: Time,
        with: ContactWith,
        speed_mps: f64,
        active: bool,
    },
    /// The robot drove into static geometry and was stopped.
    Blocked {
        stamp: Time,
        by: StaticId,
    },
    GoalReached {
        stamp: Time,
    },
    TimeLimit {
        stamp: Time,
    },
}

/// Per-run metrics: the paper's, and the standard social ones (distances and space intrusions,
/// time to collision, stops and freezing, path efficiency and irregularity, jerk).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EpisodeMetrics {
    pub complete: bool,
    /// Time from start to goal (or to now / the limit), seconds.
    pub time_s: f64,
    /// Path length of `base_link`, metres.
    pub distance_m: f64,
    /// At least one active collision.
    pub collided: bool,
    /// Contact samples (at `contact_hz`) while faster than v_safe: the paper's TCC contribution.
    pub active_collisions: u64,
    /// All contact samples, slow ones included.
    pub contact_samples: u64,
    pub person_contact_samples: u64,
    pub static_contact_samples: u64,
    /// Smallest footprint-to-body distance to any person, metres (negative: overlap; inf: none seen).
    pub min_person_distance_m: f64,
    /// Times a person came closer than the intimate distance (per person, entering counts once).
    pub intimate_intrusions: u64,
    /// Times a person came closer than the personal distance.
    pub personal_intrusions: u64,
    /// Time with someone inside the intimate distance, seconds.
    pub intimate_time_s: f64,
    /// Time with someone inside the personal distance, seconds.
    pub personal_time_s: f64,
    /// Commands that held NaN or infinity.
    pub invalid_commands: u64,
    /// Straight-line distance from the start to the goal, metres (path efficiency's numerator).
    pub straight_line_m: f64,
    /// Time slower than `stopped_speed_mps`, seconds.
    pub stopped_time_s: f64,
    /// Longest stop with someone within `freeze_radius_m` throughout, seconds.
    pub longest_stop_near_people_s: f64,
    /// That stop lasted `freeze_after_s` or more.
    pub froze: bool,
    /// Smallest time to collision with a person at constant velocities, seconds (0: in contact;
    /// inf: nobody approached). The gap closes at the two bodies' speeds along the line between
    /// their centres.
    pub min_ttc_s: f64,
    /// Root mean square of the robot's jerk along its heading (second difference of its speed
    /// at the contact rate), m/s^3.
    pub rms_jerk_mps3: f64,
    /// Total turning, the integral of |yaw rate|, radians.
    pub turning_rad: f64,
    /// Turning the task needs at the least: from the start heading to the goal's bearing, radians.
    pub min_turning_rad: f64,
}

impl EpisodeMetrics {
    /// Straight line over path travelled (1: straight to the goal); NaN before the robot moved.
    pub fn path_efficiency(&self) -> f64 {
        path_efficiency(self.straight_line_m, self.distance_m)
    }

    /// Turning beyond what the task needs, per metre travelled, rad/m; NaN before the robot moved.
    pub fn path_irregularity_radpm(&self) -> f64 {
        if self.distance_m > 1e-9 {
            (self.turning_rad - self.min_turning_rad).max(0.0) / self.distance_m
        } else {
            f64::NAN
        }
    }

    /// Fraction of the episode's time spent stopped (NaN for an empty episode).
    pub fn stopped_fraction(&self) -> f64 {
        self.stopped_time_s / self.time_s
    }
}

impl Default for EpisodeMetrics {
    fn default() -> Self {
        Self {
            complete: false,
            time_s: 0.0,
            distance_m: 0.0,
            collided: false,
            active_collisions: 0,
            contact_samples: 0,
            person_contact_samples: 0,
            static_contact_samples: 0,
            min_person_distance_m: f64::INFINITY,
            intimate_intrusions: 0,
            personal_intrusions: 0,
            intimate_time_s: 0.0,
            personal_time_s: 0.0,
            invalid_commands: 0,
            straight_line_m: 0.0,
            stopped_time_s: 0.0,
            longest_stop_near_people_s: 0.0,
            froze: false,
            min_ttc_s: f64::INFINITY,
            rms_jerk_mps3: 0.0,
            turning_rad: 0.0,
            min_turning_rad: 0.0,
        }
    }
}

/// One episode's task and progress.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    pub seed: u64,
    pub start: Pose2,
    pub goal: DVec2,
    pub status: EpisodeStatus,
    pub metrics: EpisodeMetrics,
}

/// Odometry at one instant, with the truth beside it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdomSample {
    pub stamp: Time,
    pub reading: OdomReading,
    /// True pose of `base_link` in the world (`map`) frame.
    pub true_pose: Pose2,
}

/// Everything that became due during one [`Sim::step`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepOutput {
    /// `(lidar index, scan)`; index 0 is `lidar_front`, 1 `lidar_rear`.
    pub scans: Vec<(usize, LabelledScan)>,
    pub odom: Vec<OdomSample>,
    pub events: Vec<Event>,
    /// Physics ticks run.
    pub ticks: u64,
    /// Whether the last contact sample of the step found a contact, and if so whether active.
    pub contact: Option<bool>,
}

/// Mutable state of a run.
#[derive(Clone, Debug)]
pub struct SimState {
    /// Simulated time (ROS time for `/clock`).
    pub time: Time,
    pub tick: u64,
    /// Nanoseconds asked for by `step` but not yet a whole tick.
    pending_ns: i64,
    pub robot: RobotState,
    odom_robot: RobotState,
    pub odometry: Odometry,
    pub crowd: CrowdState,
    pub episode: Episode,
    lidar_rngs: [ChaCha8Rng; 2],
    in_contact: Vec<ContactWith>,
    /// A block since the last contact sample: the wall and the speed the robot hit it at.
    blocked: Option<(StaticId, f64)>,
    in_intimate: Vec<bool>,
    in_personal: Vec<bool>,
    /// The social metrics' running state, between contact samples.
    social: SocialSampler,
}

/// What the metrics that need a history keep between contact samples.
#[derive(Clone, Debug, Default)]
struct SocialSampler {
    stop_near_people_s: f64,
    /// Speed and acceleration at the last samples (jerk by second differences).
    last_speed_mps: Option<f64>,
    last_accel_mps2: Option<f64>,
    jerk_sq_sum: f64,
    jerk_samples: u64,
}

impl SimState {
    /// What the robot touched at the last contact sample (empty when free).
    pub fn contacts(&self) -> &[ContactWith] {
        &self.in_contact
    }

    /// Ground truth people.
    pub fn people(&self) -> Vec<Person> {
        self.crowd.persons()
    }

    /// `map -> odom` for `/tf`: the episode's start while odometry is exact, drifting with
    /// odometry noise (what a localiser would publish if it were perfect).
    pub fn map_to_odom(&self) -> Pose2 {
        self.robot
            .pose
            .compose(&self.odometry.reading().pose.inverse())
    }
}

/// A scene and the parameters it runs with; the per-run state is [`SimState`].
#[derive(Clone, Debug)]
pub struct Sim {
    params: SimParams,
    world: World,
    lidars: [Lidar; 2],
    tick_ns: i64,
    contact_div: u64,
    odom_div: u64,
    lidar_div: [u64; 2],
}

impl Sim {
    /// Checks the parameters and that the robot fits at every start of the scene.
    pub fn new(params: SimParams, world: World) -> Result<Sim, SimError> {
        params.validate().map_err(SimError::Params)?;
        // `World` fields are public, so a hand-built world may skip `from_spec`'s checks;
        // these are the ones the step function relies on.
        let bad = |entry: &str, message: &str| {
            SimError::Scene(SceneError::Invalid {
                path: world.name.clone().into(),
                entry: entry.into(),
                message: message.into(),
            })
        };
        if world.starts.is_empty() {
            return Err(bad("robot.starts", "needs at least one start"));
        }
        if world.goals.is_empty() {
            return Err(bad("robot.goals", "needs at least one goal"));
        }
        if let Some(i) = world.routes.iter().position(|r| r.points.is_empty()) {
            return Err(bad(
                &format!("pedestrians[{i}].route"),
                "needs at least 1 point",
            ));
        }
        if world.segments.len() != world.segment_owner.len() {
            return Err(bad("walls", "segments and their owners differ in number"));
        }
        world.check_footprint(&params.robot.footprint, Path::new(&world.name))?;
        let div = |k: &str, r: f64| divider(k, r, params.physics_hz).map_err(SimError::Params);
        let contact_div = div("contact_hz", params.contact_hz)?;
        let odom_div = div("odom_hz", params.odom_hz)?;
        let lidar_div = [
            div("lidar_front.rate_hz", params.lidar_front.rate_hz)?,
            div("lidar_rear.rate_hz", params.lidar_rear.rate_hz)?,
        ];
        Ok(Sim {
            lidars: [
                Lidar::new(params.lidar_front.clone()),
                Lidar::new(params.lidar_rear.clone()),
            ],
            tick_ns: (1e9 / params.physics_hz).round() as i64,
            contact_div,
            odom_div,
            lidar_div,
            params,
            world,
        })
    }

    pub fn params(&self) -> &SimParams {
        &self.params
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// `(frame_id, base_link -> frame)` of each lidar, for `/tf_static`.
    pub fn lidar_mounts(&self) -> Vec<(String, Pose2)> {
        self.lidars
            .iter()
            .map(|l| (l.params.frame_id.clone(), l.params.mount_pose()))
            .collect()
    }

    /// A new episode: start and goal drawn from the scene's sets with `seed`, people spawned.
    pub fn reset(&self, seed: u64) -> SimState {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let start = self.world.starts[rng.random_range(0..self.world.starts.len())];
        let d = self.world.min_start_goal_distance_m;
        let far: Vec<DVec2> = self
            .world
            .goals
            .iter()
            .copied()
            .filter(|g| (*g - start.position()).length() >= d)
            .collect();
        // World validation guarantees a far goal for every start; the fallback is unreachable.
        let goal = if far.is_empty() {
            self.world.goals[0]
        } else {
            far[rng.random_range(0..far.len())]
        };
        self.reset_with_task(rng.random(), start, goal)
    }

    /// A new episode with a given task; `seed` drives the crowd and the sensor noise.
    pub fn reset_with_task(&self, seed: u64, start: Pose2, goal: DVec2) -> SimState {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let crowd_seed: u64 = rng.random();
        let odom_seed: u64 = rng.random();
        let lidar_rngs = [
            ChaCha8Rng::seed_from_u64(rng.random()),
            ChaCha8Rng::seed_from_u64(rng.random()),
        ];
        let crowd = CrowdState::spawn(
            &self.params.crowd,
            &self.world,
            crowd_seed,
            &[start.position()],
        );
        let n = crowd.people.len();
        let robot = RobotState::at(start);
        SimState {
            time: Time::ZERO,
            tick: 0,
            pending_ns: 0,
            robot,
            odom_robot: robot,
            odometry: Odometry::new(odom_seed),
            crowd,
            episode: Episode {
                seed,
                start,
                goal,
                status: EpisodeStatus::Running,
                metrics: EpisodeMetrics {
                    straight_line_m: (goal - start.position()).length(),
                    min_turning_rad: {
                        let to_goal = goal - start.position();
                        if to_goal.length() > 1e-9 {
                            wrap_angle(to_goal.y.atan2(to_goal.x) - start.yaw_rad).abs()
                        } else {
                            0.0
                        }
                    },
                    ..EpisodeMetrics::default()
                },
            },
            lidar_rngs,
            in_contact: Vec::new(),
            blocked: None,
            in_intimate: vec![false; n],
            in_personal: vec![false; n],
            social: SocialSampler::default(),
        }
    }

    /// Advances the simulation by `dt_s` (rounded to nanoseconds; whole physics ticks run, the
    /// remainder carries over) under `input`, held for the whole step. After the episode ends
    /// the world keeps running and the robot is told to stop.
    pub fn step(
        &self,
        state: &mut SimState,
        input: impl Into<RobotInput>,
        dt_s: f64,
    ) -> Result<StepOutput, SimError> {
        if !(dt_s.is_finite() && (0.0..=10.0).contains(&dt_s)) {
            return Err(SimError::BadTimeStep { dt_s });
        }
        let input = input.into();
        state.pending_ns += Time::from_secs_f64(dt_s).nanos;
        let mut out = StepOutput::default();
        while state.pending_ns >= self.tick_ns {
            state.pending_ns -= self.tick_ns;
            self.tick(state, input, &mut out)?;
            out.ticks += 1;
        }
        Ok(out)
    }

    fn tick(
        &self,
        state: &mut SimState,
        input: RobotInput,
        out: &mut StepOutput,
    ) -> Result<(), SimError> {
        let p = &self.params;
        let h = self.tick_ns as f64 * 1e-9;
        let running = state.episode.status == EpisodeStatus::Running;
        let input = if running {
            input
        } else {
            RobotInput::Command(Command::STOP)
        };
        let before = state.robot;
        match input {
            RobotInput::Command(c) => robot::step(&p.robot, &mut state.robot, &c, h)?,
            RobotInput::Twist(t) => robot::step_twist(&p.robot, &mut state.robot, &t, h)?,
        }
        state.tick += 1;
        state.time = Time::from_nanos(state.tick as i64 * self.tick_ns);
        let now = state.time;
        if p.episode.stop_on_static_contact
            && let Some(id) = self
                .world
                .footprint_contact(&p.robot.footprint, &state.robot.pose)
            && self
                .world
                .footprint_contact(&p.robot.footprint, &before.pose)
                .is_none()
        {
            // Stop at the last free pose: the base does not tunnel through walls.
            state.robot = RobotState {
                pose: before.pose,
                speed_mps: 0.0,
                yaw_rate_radps: 0.0,
                accel_mps2: -before.speed_mps / h,
                ..state.robot
            };
            if !state.in_contact.contains(&ContactWith::Static(id)) {
                out.events.push(Event::Blocked { stamp: now, by: id });
            }
            state.blocked = Some((id, before.speed_mps.abs()));
        }
        // Contacts before the crowd reacts: the crowd update pushes bodies out of the robot.
        if state.tick.is_multiple_of(self.contact_div) {
            out.contact = self.sample_contacts(state, running, out);
        }
        crowd::update(
            &p.crowd,
            &self.world,
            &mut state.crowd,
            Some(RobotObstacle {
                footprint: &p.robot.footprint,
                pose: state.robot.pose,
            }),
            h,
        );
        if running {
            let m = &mut state.episode.metrics;
            m.distance_m += (state.robot.pose.position() - before.pose.position()).length();
            m.invalid_commands = state.robot.invalid_commands;
        }

        if state.tick.is_multiple_of(self.odom_div) {
            let span = self.odom_div as f64 * h;
            let reading = state
                .odometry
                .update(&p.odom, &state.odom_robot, &state.robot, span);
            state.odom_robot = state.robot;
            out.odom.push(OdomSample {
                stamp: now,
                reading,
                true_pose: state.robot.pose,
            });
        }
        for (i, lidar) in self.lidars.iter().enumerate() {
            if state.tick.is_multiple_of(self.lidar_div[i]) {
                let scan = lidar.scan(
                    &self.world,
                    &state.crowd.people,
                    &state.robot.pose,
                    &mut state.lidar_rngs[i],
                    now,
                );
                out.scans.push((i, scan));
            }
        }

        if running {
            let ep = &mut state.episode;
            // Division, not multiplication by 1e-9, so whole seconds come out exact.
            let t_s = now.nanos as f64 / 1e9;
            ep.metrics.time_s = t_s;
            if (state.robot.pose.position() - ep.goal).length() <= p.episode.goal_tolerance_m {
                ep.status = EpisodeStatus::Complete;
                ep.metrics.complete = true;
                out.events.push(Event::GoalReached { stamp: now });
            } else if t_s >= p.episode.time_limit_s {
                ep.status = EpisodeStatus::TimedOut;
                out.events.push(Event::TimeLimit { stamp: now });
            }
        }
        Ok(())
    }

    /// Contacts and distances at one sample; returns `Some(active)` if in contact.
    fn sample_contacts(
        &self,
        state: &mut SimState,
        running: bool,
        out: &mut StepOutput,
    ) -> Option<bool> {
        let p = &self.params;
        let fp = &p.robot.footprint;
        let pose = state.robot.pose;
        let mut speed = state.robot.speed_mps.abs();
        let dt = self.contact_div as f64 / p.physics_hz;
        let mut now_contacts = Vec::new();
        if let Some(id) = self.world.footprint_contact(fp, &pose) {
            now_contacts.push(ContactWith::Static(id));
        } else if let Some((id, hit_speed)) = state.blocked {
            // The robot was stopped at the wall: that was a contact, at the speed it came in.
            now_contacts.push(ContactWith::Static(id));
            speed = speed.max(hit_speed);
        }
        state.blocked = None;
        let active = speed > p.episode.v_safe_mps;
        let m = &mut state.episode.metrics;
        let (mut any_intimate, mut any_personal, mut person_contact) = (false, false, false);
        let mut anyone_near = false;
        let robot_velocity = state.robot.velocity_mps();
        for (k, person) in state.crowd.people.iter().enumerate() {
            let d = fp.signed_distance(pose.inverse_transform_point(person.position_m))
                - person.radius_m;
            if d < 0.0 {
                person_contact = true;
                now_contacts.push(ContactWith::Person(person.id));
            }
            if !running {
                continue;
            }
            m.min_person_distance_m = m.min_person_distance_m.min(d);
            anyone_near |= d < p.episode.freeze_radius_m;
            m.min_ttc_s = m.min_ttc_s.min(time_to_collision_s(
                d,
                person.position_m - pose.position(),
                person.velocity_mps - robot_velocity,
            ));
            let intimate = d < p.episode.intimate_distance_m;
            let personal = d < p.episode.personal_distance_m;
            if let Some(flag) = state.in_intimate.get_mut(k) {
                if intimate && !*flag {
                    m.intimate_intrusions += 1;
                }
                *flag = intimate;
            }
            if let Some(flag) = state.in_personal.get_mut(k) {
                if personal && !*flag {
                    m.personal_intrusions += 1;
                }
                *flag = personal;
            }
            any_intimate |= intimate;
            any_personal |= personal;
        }
        let in_contact = !now_contacts.is_empty();
        if running {
            let speed_now = state.robot.speed_mps;
            let so = &mut state.social;
            if speed_now.abs() < p.episode.stopped_speed_mps {
                m.stopped_time_s += dt;
                so.stop_near_people_s = if anyone_near {
                    so.stop_near_people_s + dt
                } else {
                    0.0
                };
            } else {
                so.stop_near_people_s = 0.0;
            }
            m.longest_stop_near_people_s = m.longest_stop_near_people_s.max(so.stop_near_people_s);
            // Within a sample's rounding of the threshold.
            m.froze |= m.longest_stop_near_people_s + 1e-9 >= p.episode.freeze_after_s;
            m.turning_rad += state.robot.yaw_rate_radps.abs() * dt;
            if let Some(v0) = so.last_speed_mps {
                let a = (speed_now - v0) / dt;
                if let Some(a0) = so.last_accel_mps2 {
                    let j = (a - a0) / dt;
                    so.jerk_sq_sum += j * j;
                    so.jerk_samples += 1;
                    m.rms_jerk_mps3 = (so.jerk_sq_sum / so.jerk_samples as f64).sqrt();
                }
                so.last_accel_mps2 = Some(a);
            }
            so.last_speed_mps = Some(speed_now);
            if any_intimate {
                m.intimate_time_s += dt;
            }
            if any_personal {
                m.personal_time_s += dt;
            }
            if in_contact {
                m.contact_samples += 1;
                if person_contact {
                    m.person_contact_samples += 1;
                }
                if now_contacts
                    .iter()
                    .any(|c| matches!(c, ContactWith::Static(_)))
                {
                    m.static_contact_samples += 1;
                }
                if active {
                    m.active_collisions += 1;
                    m.collided = true;
                }
            }
            for c in &now_contacts {
                if !state.in_contact.contains(c) {
                    out.events.push(Event::ContactStart {
                        stamp: state.time,
                        with: *c,
                        speed_mps: speed,
                        active,
                    });
                }
            }
        }
        state.in_contact = now_contacts;
        in_contact.then_some(active)
    }
}

/// Straight line over path travelled, capped at 1; NaN before the robot moved (also for the
/// wire message's fields).
pub fn path_efficiency(straight_line_m: f64, distance_m: f64) -> f64 {
    if distance_m > 1e-9 {
        (straight_line_m / distance_m).min(1.0)
    } else {
        f64::NAN
    }
}

/// Time until a gap of `gap_m` closes, with the other body at `offset_m` from the robot moving at
/// `relative_velocity_mps` relative to it (constant velocities, the gap shrinking at the closing
/// speed along the line between them): 0 when already touching, inf when not closing.
pub fn time_to_collision_s(gap_m: f64, offset_m: DVec2, relative_velocity_mps: DVec2) -> f64 {
    if gap_m <= 0.0 {
        return 0.0;
    }
    let dist = offset_m.length();
    if dist < 1e-9 {
        return 0.0;
    }
    let closing_mps = -relative_velocity_mps.dot(offset_m) / dist;
    if closing_mps > 1e-9 {
        gap_m / closing_mps
    } else {
        f64::INFINITY
    }
}

//! The in-process closed loop: the very cores the nodes run, wired as the DDS stack wires
//! them, on simulated time.
//!
//! Every physics tick (`sim.physics_hz`, 50 Hz by default) the simulator runs under the
//! command of the last tick; its odometry feeds the leg tracker and the tracker. When scans
//! arrive (10 Hz) the people are perceived (ground truth from the simulator, moved into
//! `odom`, or the leg tracker), the local maps update from the scans, the people and the last
//! plan, and the controller runs: the spatial-temporal planner (which replans on new weights,
//! on predicted collision, on tracking error and periodically, by its own rules) or the DWA
//! baseline. The trajectory tracker runs every tick and its raw command is what the simulator
//! executes. Everything downstream of the simulator lives in the `odom` frame, as on the robot.
//!
//! [`Episode::step_policy_period`] advances one policy period (1 s by default) under one
//! [`Action`] and returns the observation the policy sees next, so a training environment is
//! a thin wrapper around it. For a given seed and action sequence an episode is deterministic.

use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use swan_common::{DVec2, Person, PlannerWeights, PolyTrajectory, Pose2, Scan, Time};
use swan_leg_tracker::LegTrackerParams;
use swan_local_maps::{
    LocalMapsInput, LocalMapsParams, LocalMapsState, ObservationMaps, ScanInput,
};
use swan_sim::lidar::LabelledScan;
use swan_sim::render::EpisodeTrack;
use swan_sim::robot::Command;
use swan_sim::robot::Twist;
use swan_sim::sim::{
    ContactWith, EpisodeMetrics, EpisodeStatus, Event, RobotInput, Sim, SimParams, SimState,
};
use swan_st_planner::{Goal, PlanSource, Planner, PlannerInput, PlannerState, StPlannerParams};
use swan_traj_tracker::TrajTrackerParams;
use swan_traj_tracker::tracker::{
    self, ObstaclePoints, Odometry, PeopleInput, RawCommand, TrackerInput, TrackerState,
};

use crate::dwa::{self, DwaInput, DwaParams, DwaWeights};

/// Where the people the planner and the maps see come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Perception {
    /// The simulator's pedestrians, exact (as the paper trained).
    GroundTruth,
    /// The leg tracker on the two scans (as on the robot).
    LegTracker,
}

impl Perception {
    pub fn as_str(self) -> &'static str {
        match self {
            Perception::GroundTruth => "ground_truth",
            Perception::LegTracker => "leg_tracker",
        }
    }
}

/// What the policy (or a fixed method) sets for one period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// The spatial-temporal planner's five weights.
    Planner(PlannerWeights),
    /// The DWA baseline's weights.
    Dwa(DwaWeights),
}

impl Action {
    /// The weights as numbers, in the order of their `NAMES`.
    pub fn values(&self) -> Vec<f64> {
        match self {
            Action::Planner(w) => w.to_array().to_vec(),
            Action::Dwa(w) => w.to_array().to_vec(),
        }
    }
}

/// Everything that configures the loop (shared by every episode of a run).
#[derive(Clone, Debug)]
pub struct LoopParams {
    pub sim: SimParams,
    pub maps: LocalMapsParams,
    pub planner: StPlannerParams,
    pub tracker: TrajTrackerParams,
    pub legs: LegTrackerParams,
    pub dwa: DwaParams,
    pub perception: Perception,
    /// Length of one policy period, seconds (the paper: 1 Hz).
    pub policy_period_s: f64,
    /// Record the robot and the people every this many ticks for pictures (0: never).
    pub record_every_ticks: u32,
}

impl Default for LoopParams {
    fn default() -> Self {
        Self {
            sim: SimParams::default(),
            maps: LocalMapsParams::default(),
            planner: StPlannerParams::default(),
            tracker: TrajTrackerParams::default(),
            legs: LegTrackerParams::default(),
            dwa: DwaParams::default(),
            perception: Perception::GroundTruth,
            policy_period_s: 1.0,
            record_every_ticks: 0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error(transparent)]
    Sim(#[from] swan_sim::sim::SimError),
    #[error(transparent)]
    LegModel(#[from] swan_leg_tracker::ModelError),
    #[error(transparent)]
    Maps(#[from] swan_local_maps::MapsError),
    #[error("policy_period_s = {0} must be finite and in (0, 10] s")]
    BadPeriod(f64),
    #[error("weights {0:?} must be finite and non-negative")]
    BadWeights(Vec<f64>),
    #[error(transparent)]
    Source(SourceError),
    #[error("a {given} action cannot drive an episode built for the {expected} controller")]
    WrongController {
        given: &'static str,
        expected: &'static str,
    },
}

/// The robot's motion as the policy sees it (from odometry, as the policy node would).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KinematicState {
    pub speed_mps: f64,
    pub yaw_rate_radps: f64,
    /// Yaw in `odom`.
    pub yaw_rad: f64,
}

impl KinematicState {
    /// The policy's state vector, from the one definition in `swan-local-maps`.
    pub fn to_array(&self) -> [f32; swan_local_maps::STATE_LEN] {
        swan_local_maps::policy_state(self.speed_mps, self.yaw_rate_radps, self.yaw_rad)
    }
}

/// What a policy is given at the start of a period.
#[derive(Clone, Debug)]
pub struct Observation {
    /// `I_s` and `I_p` from the one encoder in `swan-local-maps`.
    pub maps: ObservationMaps,
    pub kinematics: KinematicState,
    /// Simulated time of the observation.
    pub stamp: Time,
}

/// What happened in one policy period.
#[derive(Clone, Debug)]
pub struct PeriodResult {
    pub observation: Observation,
    /// The simulator's events of the period (contacts, goal, time limit).
    pub events: Vec<Event>,
    /// Planner cycles of the period that failed (status carries a failure).
    pub planner_failures: u32,
    /// Consecutive failed planner cycles at the end of the period.
    pub consecutive_failures: u32,
    /// Speed at the start of every active or slow contact is in the events; this is the
    /// episode's status at the end of the period.
    pub status: EpisodeStatus,
    pub done: bool,
}

/// Counters of the controller, for the metrics beside the simulator's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopStats {
    /// Controller cycles run (planner updates or DWA choices).
    pub control_cycles: u64,
    /// Cycles whose replan failed.
    pub planner_failures: u64,
    /// Cycles that produced a fresh optimised plan.
    pub replans: u64,
    /// Cycles that fell back to a braking trajectory (DWA: no safe sample).
    pub braking: u64,
    /// Wall time of each controller call, seconds (measured here, outside the core).
    pub planning_times_s: Vec<f64>,
    /// Tracker safety interventions.
    pub tracker_interventions: u64,
    /// The action in force over time: (sim time s, values).
    pub actions: Vec<(f64, Vec<f64>)>,
    /// Every contact of the run, in the order they began.
    pub contacts: Vec<ContactRecord>,
}

/// One contact of the robot with a person or static geometry, from its first sample in
/// contact to its last (`swan-eval`'s `contacts.csv`). The run's metrics say how many contact
/// samples there were; this says what they were: who closed the gap, how fast, and whether the
/// tracker's people limit was already holding the robot back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactRecord {
    pub with: ContactWith,
    /// Sim time of the first and of the last sample in contact, s.
    pub start_s: f64,
    pub end_s: f64,
    /// Robot speed at the first sample (against a wall: the speed it came in at), m/s.
    pub speed_at_start_mps: f64,
    /// Samples in contact while the episode ran (at `contact_hz`), and those of them faster
    /// than v_safe (the run's active collisions, when this contact was the only one).
    pub samples: u64,
    pub active_samples: u64,
    /// A person contact's geometry at its first sample.
    pub person: Option<PersonContact>,
    /// The tracker limited the speed for a person in the cycle before the contact began
    /// (always false under DWA, which has no tracker).
    pub people_limited: bool,
}

/// Where a person was and how both sides moved when a contact with them began.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PersonContact {
    pub person_speed_mps: f64,
    /// Direction of the person's centre from `base_link`, degrees (0 ahead, + left).
    pub bearing_deg: f64,
    /// How fast the robot and the person were closing the gap along the line between them,
    /// m/s (+ towards the other): who walked or drove into whom.
    pub robot_closing_mps: f64,
    pub person_closing_mps: f64,
}

impl ContactRecord {
    fn begin(state: &SimState, with: ContactWith, speed_mps: f64, people_limited: bool) -> Self {
        let robot = &state.robot;
        let person = match with {
            ContactWith::Person(id) => state.crowd.people.iter().find(|q| q.id == id).map(|q| {
                let rel = q.position_m - robot.pose.position();
                let u = rel.normalize_or_zero();
                let local = robot.pose.inverse_transform_point(q.position_m);
                PersonContact {
                    person_speed_mps: q.velocity_mps.length(),
                    bearing_deg: local.y.atan2(local.x).to_degrees(),
                    robot_closing_mps: robot.pose.heading().dot(u) * robot.speed_mps,
                    person_closing_mps: -q.velocity_mps.dot(u),
                }
            }),
            ContactWith::Static(_) => None,
        };
        let t = state.time.as_secs_f64();
        Self {
            with,
            start_s: t,
            end_s: t,
            speed_at_start_mps: speed_mps,
            samples: 0,
            active_samples: 0,
            person,
            people_limited,
        }
    }
}

enum Control {
    Planner {
        state: Box<PlannerState>,
        tracker: Box<TrackerState>,
        goal_sent: bool,
        pending_weights: Option<PlannerWeights>,
        consecutive_failures: u32,
    },
    Dwa {
        weights: DwaWeights,
        command: Command,
        consecutive_braking: u32,
    },
}

/// One closed-loop episode.
pub struct Episode {
    sim: Arc<Sim>,
    params: Arc<LoopParams>,
    state: SimState,
    maps: LocalMapsState,
    legs: Option<Box<swan_leg_tracker::State>>,
    mounts: Vec<(String, Pose2)>,
    control: Control,
    odom: Odometry,
    goal_odom: DVec2,
    people: Vec<Person>,
    /// When `people` were perceived (the last scan cycle).
    people_stamp: Time,
    obstacles: ObstaclePoints,
    command: RobotInput,
    pending_trajectory: Option<PolyTrajectory>,
    events: Vec<Event>,
    stats: LoopStats,
    track: EpisodeTrack,
    ticks: u64,
    /// Indices into `stats.contacts` of the contacts still going on.
    open_contacts: Vec<usize>,
    /// The tracker's people limit held in its last cycle.
    people_limited: bool,
}

impl std::fmt::Debug for Episode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Episode")
            .field("seed", &self.state.episode.seed)
            .field("time", &self.state.time)
            .field("status", &self.state.episode.status)
            .finish_non_exhaustive()
    }
}

fn check_action(a: &Action) -> Result<(), LoopError> {
    let v = a.values();
    if v.iter().all(|w| w.is_finite() && *w >= 0.0) {
        Ok(())
    } else {
        Err(LoopError::BadWeights(v))
    }
}

/// Points of the scans' returns in `base_link` (what the tracker's safety stop uses).
pub fn scan_points_in_base(scan: &Scan, mount_in_base: &Pose2, out: &mut Vec<DVec2>) {
    for (i, r) in scan.ranges_m.iter().enumerate() {
        let r = f64::from(*r);
        if !(r.is_finite() && r >= scan.range_min_m && r < scan.range_max_m) {
            continue;
        }
        let a = scan.angle_min_rad + i as f64 * scan.angle_increment_rad;
        out.push(mount_in_base.transform_point(DVec2::from_angle(a) * r));
    }
}

impl Episode {
    /// Starts the episode of `seed`; `initial` says which controller drives it.
    pub fn new(
        sim: Arc<Sim>,
        params: Arc<LoopParams>,
        seed: u64,
        initial: Action,
    ) -> Result<Self, LoopError> {
        let period = params.policy_period_s;
        if !(period.is_finite() && period > 0.0 && period <= 10.0) {
            return Err(LoopError::BadPeriod(period));
        }
        check_action(&initial)?;
        let state = sim.reset(seed);
        let mounts = sim.lidar_mounts();
        let legs = match params.perception {
            Perception::GroundTruth => None,
            Perception::LegTracker => {
                let mut s = swan_leg_tracker::State::new(&params.legs)?;
                for (frame, pose) in &mounts {
                    s.set_lidar_mount(frame, *pose);
                }
                Some(Box::new(s))
            }
        };
        let odom_from_map = state.map_to_odom().inverse();
        let goal_odom = odom_from_map.transform_point(state.episode.goal);
        let reading = *state.odometry.reading();
        let control = match initial {
            Action::Planner(w) => Control::Planner {
                state: Box::new(PlannerState::new(w)),
                tracker: Box::new(TrackerState::new()),
                goal_sent: false,
                pending_weights: None,
                consecutive_failures: 0,
            },
            Action::Dwa(weights) => Control::Dwa {
                weights,
                command: Command::STOP,
                consecutive_braking: 0,
            },
        };
        let mut stats = LoopStats::default();
        stats.actions.push((0.0, initial.values()));
        Ok(Self {
            maps: LocalMapsState::new(&params.maps),
            legs,
            mounts,
            control,
            odom: Odometry {
                stamp: state.time,
                pose: reading.pose,
                speed_mps: reading.speed_mps,
                yaw_rate_radps: reading.yaw_rate_radps,
            },
            goal_odom,
            people: Vec::new(),
            people_stamp: state.time,
            obstacles: ObstaclePoints {
                stamp: state.time,
                points_m: Vec::new(),
                // Both simulated lidars always report, so the set covers the zone behind too.
                covers_behind: true,
            },
            command: RobotInput::Command(Command::STOP),
            pending_trajectory: None,
            events: Vec::new(),
            stats,
            track: EpisodeTrack::default(),
            ticks: 0,
            open_contacts: Vec::new(),
            people_limited: false,
            state,
            sim,
            params,
        })
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    pub fn sim_state(&self) -> &SimState {
        &self.state
    }

    pub fn metrics(&self) -> &EpisodeMetrics {
        &self.state.episode.metrics
    }

    pub fn stats(&self) -> &LoopStats {
        &self.stats
    }

    /// The robot's and people's tracks, if `record_every_ticks` is set.
    pub fn track(&self) -> &EpisodeTrack {
        &self.track
    }

    /// The people the controller saw in its last cycle (`odom`).
    pub fn people(&self) -> &[Person] {
        &self.people
    }

    pub fn done(&self) -> bool {
        self.state.episode.status != EpisodeStatus::Running
    }

    /// The observation as it stands now (the maps of the last scan cycle).
    pub fn observation(&self) -> Observation {
        Observation {
            maps: self.maps.observation().clone(),
            kinematics: KinematicState {
                speed_mps: self.odom.speed_mps,
                yaw_rate_radps: self.odom.yaw_rate_radps,
                yaw_rad: self.odom.pose.yaw_rad,
            },
            stamp: self.state.time,
        }
    }

    /// Runs one policy period under `action` (weights change at the next planner cycle; the
    /// planner replans on them if they differ from the ones in force).
    pub fn step_policy_period(&mut self, action: Action) -> Result<PeriodResult, LoopError> {
        check_action(&action)?;
        match (&mut self.control, action) {
            (
                Control::Planner {
                    pending_weights, ..
                },
                Action::Planner(w),
            ) => {
                *pending_weights = Some(w);
            }
            (Control::Dwa { weights, .. }, Action::Dwa(w)) => *weights = w,
            (Control::Planner { .. }, Action::Dwa(_)) => {
                return Err(LoopError::WrongController {
                    given: "dwa",
                    expected: "planner",
                });
            }
            (Control::Dwa { .. }, Action::Planner(_)) => {
                return Err(LoopError::WrongController {
                    given: "planner",
                    expected: "dwa",
                });
            }
        }
        let t = self.state.time.as_secs_f64();
        if self.stats.actions.last().map(|(_, v)| v) != Some(&action.values()) {
            self.stats.actions.push((t, action.values()));
        }
        let failures_before = self.stats.planner_failures;
        self.events.clear();
        let dt = 1.0 / self.params.sim.physics_hz;
        let ticks = (self.params.policy_period_s / dt).round().max(1.0) as u64;
        for _ in 0..ticks {
            if self.done() {
                break;
            }
            self.tick(dt)?;
        }
        let consecutive = match &self.control {
            Control::Planner {
                consecutive_failures,
                ..
            } => *consecutive_failures,
            Control::Dwa {
                consecutive_braking,
                ..
            } => *consecutive_braking,
        };
        Ok(PeriodResult {
            observation: self.observation(),
            events: std::mem::take(&mut self.events),
            planner_failures: (self.stats.planner_failures - failures_before) as u32,
            consecutive_failures: consecutive,
            status: self.state.episode.status,
            done: self.done(),
        })
    }

    fn tick(&mut self, dt: f64) -> Result<(), LoopError> {
        let p = Arc::clone(&self.params);
        let before = (
            self.state.episode.metrics.contact_samples,
            self.state.episode.metrics.active_collisions,
        );
        let out = self.sim.step(&mut self.state, self.command, dt)?;
        self.ticks += 1;
        self.log_contacts(&out.events, before);
        for o in &out.odom {
            self.odom = Odometry {
                stamp: o.stamp,
                pose: o.reading.pose,
                speed_mps: o.reading.speed_mps,
                yaw_rate_radps: o.reading.yaw_rate_radps,
            };
            if let Some(legs) = self.legs.as_mut() {
                legs.push_odometry(&p.legs, o.stamp, o.reading.pose);
            }
        }
        if p.record_every_ticks > 0 && self.ticks.is_multiple_of(u64::from(p.record_every_ticks)) {
            self.track.record(&self.state, &out.events);
        } else if p.record_every_ticks > 0 {
            // Contacts must not be lost between samples.
            let contacts: Vec<Event> = out
                .events
                .iter()
                .filter(|e| matches!(e, Event::ContactStart { .. }))
                .cloned()
                .collect();
            if !contacts.is_empty() {
                self.track.record(&self.state, &contacts);
            }
        }
        self.events.extend(out.events.iter().cloned());
        let now = self.state.time;
        let new_scans = !out.scans.is_empty();
        if new_scans {
            self.perceive_and_control(&p, &out.scans, now)?;
        }
        if let Control::Planner { tracker, .. } = &mut self.control {
            let input = TrackerInput {
                now,
                odom: Some(self.odom),
                trajectory: self.pending_trajectory.take(),
                obstacles: Some(&self.obstacles),
                people: Some(PeopleInput {
                    stamp: self.people_stamp,
                    people: &self.people,
                }),
            };
            let o = tracker::update(&p.tracker, tracker, input);
            self.stats.tracker_interventions += o.interventions.len() as u64;
            self.people_limited = o.debug.people_limit.is_some();
            self.command = match o.raw {
                RawCommand::CarLike {
                    speed_mps,
                    steer_rad,
                } => RobotInput::Command(Command {
                    speed_mps,
                    steer_rad,
                }),
                RawCommand::DiffDrive {
                    speed_mps,
                    yaw_rate_radps,
                } => RobotInput::Twist(Twist {
                    speed_mps,
                    yaw_rate_radps,
                }),
            };
        }
        Ok(())
    }

    /// Opens a record for each contact that began in the step and counts the step's contact
    /// sample (at most one: contacts are sampled at a divider of the physics rate) into those
    /// still going on. `before` is (contact samples, active collisions) before the step.
    fn log_contacts(&mut self, events: &[Event], before: (u64, u64)) {
        for e in events {
            if let Event::ContactStart {
                with, speed_mps, ..
            } = e
            {
                let r = ContactRecord::begin(&self.state, *with, *speed_mps, self.people_limited);
                self.open_contacts.push(self.stats.contacts.len());
                self.stats.contacts.push(r);
            }
        }
        let touching = self.state.contacts();
        let contacts = &mut self.stats.contacts;
        self.open_contacts
            .retain(|&i| touching.contains(&contacts[i].with));
        let m = &self.state.episode.metrics;
        let samples = m.contact_samples - before.0;
        let active = m.active_collisions - before.1;
        if samples > 0 {
            let t = self.state.time.as_secs_f64();
            for &i in &self.open_contacts {
                let r = &mut contacts[i];
                r.samples += samples;
                r.active_samples += active;
                r.end_s = t;
            }
        }
    }

    /// One scan cycle: perception, local maps, and the controller (planner or DWA).
    fn perceive_and_control(
        &mut self,
        p: &LoopParams,
        scans: &[(usize, LabelledScan)],
        now: Time,
    ) -> Result<(), LoopError> {
        let pose = self.odom.pose;
        // Obstacle points for the tracker's safety stop, in base_link.
        self.obstacles.stamp = now;
        self.obstacles.points_m.clear();
        for (i, ls) in scans {
            if let Some((_, mount)) = self.mounts.get(*i) {
                scan_points_in_base(&ls.scan, mount, &mut self.obstacles.points_m);
            }
        }
        // People in odom.
        match self.legs.as_mut() {
            None => {
                let odom_from_map = self.state.map_to_odom().inverse();
                self.people = self
                    .state
                    .people()
                    .into_iter()
                    .map(|mut q| {
                        q.position_m = odom_from_map.transform_point(q.position_m);
                        q.velocity_mps =
                            DVec2::from_angle(odom_from_map.yaw_rad).rotate(q.velocity_mps);
                        q
                    })
                    .collect();
            }
            Some(legs) => {
                let raw: Vec<Scan> = scans.iter().map(|(_, ls)| ls.scan.clone()).collect();
                self.people = swan_leg_tracker::update(&p.legs, legs, &raw).people;
            }
        }
        self.people_stamp = now;
        let inputs: Vec<ScanInput<'_>> = scans
            .iter()
            .filter_map(|(i, ls)| {
                self.mounts.get(*i).map(|(_, mount)| ScanInput {
                    scan: &ls.scan,
                    mount_in_base: *mount,
                    robot_pose: pose,
                })
            })
            .collect();
        let previous = match &self.control {
            Control::Planner { state, .. } => state.trajectory().cloned(),
            Control::Dwa { .. } => None,
        };
        swan_local_maps::update(
            &p.maps,
            &mut self.maps,
            &LocalMapsInput {
                stamp: now,
                robot_pose: pose,
                scans: &inputs,
                people: &self.people,
                previous_trajectory: previous.as_ref(),
            },
        )?;
        self.stats.control_cycles += 1;
        let heading = pose.heading();
        match &mut self.control {
            Control::Planner {
                state,
                goal_sent,
                pending_weights,
                consecutive_failures,
                ..
            } => {
                let input = PlannerInput {
                    now,
                    robot: swan_st_planner::RobotState {
                        pose,
                        velocity_mps: heading * self.odom.speed_mps,
                        acceleration_mps2: DVec2::ZERO,
                    },
                    goal: (!*goal_sent).then(|| Goal::stop_at(self.goal_odom)),
                    people: &self.people,
                    people_stamp: now,
                    field: self.maps.distance_field(),
                    costmap: Some(self.maps.costmap()),
                    weights: pending_weights.take(),
                };
                *goal_sent = true;
                let t0 = Instant::now();
                let out = Planner::update(&p.planner, state, input);
                self.stats.planning_times_s.push(t0.elapsed().as_secs_f64());
                if out.status.failure.is_some() {
                    self.stats.planner_failures += 1;
                    *consecutive_failures += 1;
                } else {
                    *consecutive_failures = 0;
                }
                match out.status.source {
                    PlanSource::Optimised => {
                        self.stats.replans += 1;
                        self.pending_trajectory = out.trajectory;
                    }
                    PlanSource::Braking => {
                        self.stats.braking += 1;
                        self.pending_trajectory = out.trajectory;
                    }
                    PlanSource::None | PlanSource::Unchanged | PlanSource::KeptPrevious => {}
                }
            }
            Control::Dwa {
                weights,
                command,
                consecutive_braking,
            } => {
                let input = DwaInput {
                    pose,
                    speed_mps: self.odom.speed_mps,
                    steer_rad: command.steer_rad,
                    goal_m: self.goal_odom,
                    field: self.maps.distance_field(),
                    people: &self.people,
                };
                let t0 = Instant::now();
                let out = dwa::choose(&p.dwa, weights, &input);
                self.stats.planning_times_s.push(t0.elapsed().as_secs_f64());
                if out.braking {
                    self.stats.braking += 1;
                    self.stats.planner_failures += 1;
                    *consecutive_braking += 1;
                } else {
                    *consecutive_braking = 0;
                }
                *command = out.command;
                self.command = RobotInput::Command(out.command);
            }
        }
        Ok(())
    }

    /// Runs the episode to its end, asking `source` for the action at every period.
    pub fn run_to_end(&mut self, source: &mut dyn WeightSource) -> Result<(), LoopError> {
        let mut obs = self.observation();
        while !self.done() {
            let action = source.action(&obs).map_err(LoopError::Source)?;
            obs = self.step_policy_period(action)?.observation;
        }
        Ok(())
    }
}

/// Something that chooses the action for each policy period from the observation: a fixed
/// weight set, or (issue 11) the learned ONNX policy. Implementations must be deterministic
/// for the harness's paired comparison to hold.
pub trait WeightSource: Send {
    /// A short name for tables and file names.
    fn name(&self) -> &str;
    /// The action for the period starting at `observation.stamp`.
    fn action(&mut self, observation: &Observation) -> Result<Action, SourceError>;
}

/// A weight source's failure (e.g. a model that gives NaN), carried as text from its own
/// error type.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("weight source `{source_name}`: {message}")]
pub struct SourceError {
    pub source_name: String,
    pub message: String,
}

/// The same action every period.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedWeights {
    pub name: String,
    pub action: Action,
}

impl WeightSource for FixedWeights {
    fn name(&self) -> &str {
        &self.name
    }
    fn action(&mut self, _observation: &Observation) -> Result<Action, SourceError> {
        Ok(self.action)
    }
}

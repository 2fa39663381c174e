//! The stack in one process: the node objects wired on simulated time exactly as the DDS graph
//! wires them, each driven by its inputs and its own timer as its binary drives it.
//!
//! Every physics tick (`sim.physics_hz`, 50 Hz) the simulator node steps under the newest
//! `/cmd_vel`; its outputs go where the topics go: odometry and `/tf` to a transform tree (what
//! every node's tf listener would hold), to the leg tracker, the planner, the tracker and the
//! policy; scans to the leg tracker, the local maps and the tracker; people (ground truth, or
//! the leg tracker's) to the maps, the planner and the tracker; the maps' costmap to the
//! planner and their observation maps to the policy. Then the timers: the route planner's
//! (`update_rate_hz`), the policy's (`period_s`: the weights go to the planner, which replans at
//! once on new ones), the planner's (`rate_hz`), the tracker's (`tracker.rate_hz`), whose twist
//! is the simulator's command from the next tick. Data flows downstream within a tick, in the
//! order above, with no transport delay. For a given seed, params and weights, a run is
//! deterministic.
//!
//! The policy can be the node with an ONNX model, fixed weights published every period, none
//! (the planner's defaults), or the caller's ([`Weights::External`], the training
//! environment): then [`Stack::run_period`] stops at each policy tick with the observation the
//! node would see, and takes the weights the caller chose.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use swan_common::{GridMap, PlannerWeights, Pose2, Time, WeightsCommand};
use swan_local_maps::{STATE_LEN, TENSOR_LEN, policy_state};
use swan_sim::node::{SimNode, SimStep};
use swan_sim::render::EpisodeTrack;
use swan_sim::sim::{ContactWith, EpisodeMetrics, EpisodeStatus, Event, Sim, SimState};
use swan_st_planner::StPlannerNode;
use swan_weight_policy::{Policy, PolicyDecision, PolicyInput, PolicyOutput, Silence};

use crate::dwa::DwaWeights;
use crate::graph::{Graph, GraphConfig};
use crate::params::StackParams;

/// Where the people the planner, the maps and the tracker see come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Perception {
    /// The simulator's pedestrians, exact (`/sim/people`; as the paper trained).
    GroundTruth,
    /// The leg tracker on the two scans (`/people`; as on the robot).
    LegTracker,
}

impl Perception {
    pub fn as_str(self) -> &'static str {
        match self {
            Perception::GroundTruth => "ground_truth",
            Perception::LegTracker => "leg_tracker",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "ground_truth" => Some(Perception::GroundTruth),
            "leg_tracker" => Some(Perception::LegTracker),
            _ => None,
        }
    }
}

/// How the planner gets its goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Navigation {
    /// The route planner on the scene's prior map publishes `/plan`; the planner takes its
    /// local goal along it (what `swan sim` runs).
    Route,
    /// The episode's goal (`/goal_pose`) straight to the planner, which stops there (the
    /// paper's protocol).
    Goal,
}

impl Navigation {
    pub fn as_str(self) -> &'static str {
        match self {
            Navigation::Route => "route",
            Navigation::Goal => "goal",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "route" => Some(Navigation::Route),
            "goal" => Some(Navigation::Goal),
            _ => None,
        }
    }
}

pub use swan_weight_policy::Controller;

/// The weights a policy (or a fixed method) sets for one period.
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

    pub fn controller(&self) -> Controller {
        match self {
            Action::Planner(_) => Controller::Planner,
            Action::Dwa(_) => Controller::Dwa,
        }
    }

    fn validate(&self) -> Result<(), StackError> {
        match self {
            Action::Planner(w) => w.validate(),
            Action::Dwa(w) => w.validate(),
        }
        .map_err(StackError::BadWeights)
    }
}

/// Where the weights come from.
#[derive(Debug)]
pub enum Weights {
    /// No policy node: the planner's `default_weights` (DWA: its defaults).
    Defaults,
    /// Weights published every policy period (source `fixed`).
    Fixed(Action),
    /// The `weight_policy` node with this model (a planner or a DADWA model).
    Policy(Box<Policy>),
    /// The caller's, one action per [`Stack::run_period`] (the training environment); a
    /// period without one is a policy that cannot speak.
    External,
}

/// How one run is put together (the params are the files'; this is what a runner chooses).
#[derive(Debug)]
pub struct StackConfig {
    pub perception: Perception,
    pub navigation: Navigation,
    pub controller: Controller,
    pub weights: Weights,
    /// Record the robot and the people every this many ticks for pictures (0: never).
    pub record_every_ticks: u32,
    /// A model failure (a NaN action, a failed inference) ends the run with an error instead
    /// of the node's fallback: an evaluation must not score the fallback as the policy.
    pub model_failure_is_error: bool,
}

impl StackConfig {
    /// The planner on its default weights, ground truth, goal navigation.
    pub fn new(controller: Controller, weights: Weights) -> Self {
        Self {
            perception: Perception::GroundTruth,
            navigation: Navigation::Goal,
            controller,
            weights,
            record_every_ticks: 0,
            model_failure_is_error: false,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum StackError {
    #[error(transparent)]
    Sim(#[from] swan_sim::sim::SimError),
    #[error(transparent)]
    LegModel(#[from] swan_leg_tracker::ModelError),
    #[error(transparent)]
    BadWeights(swan_common::InvalidWeight),
    #[error("a {given} action cannot drive a stack built for the {expected} controller")]
    WrongController {
        given: &'static str,
        expected: &'static str,
    },
    #[error("a {model} model cannot set the weights of the {controller} controller")]
    WrongModel {
        model: &'static str,
        controller: &'static str,
    },
    #[error("the policy failed at {at_s:.1} s: {reason}")]
    ModelFailure { at_s: f64, reason: String },
    #[error("route navigation needs a prior map")]
    NoPriorMap,
    #[error("an action was given to a stack whose weights are not external")]
    UnexpectedAction,
    #[error(
        "an external-weights stack runs one period at a time (run_period with the caller's action)"
    )]
    MissingAction,
}

/// What the policy sees at a policy tick: the tensor and state the `weight_policy` node builds
/// (the one encoder), or, before the first maps (or while they are stale), zero maps and the
/// state from the newest odometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// `I_s` then `I_p`, row-major 50 x 50 each, values in [0, 1].
    pub maps: Vec<f32>,
    pub state: [f32; STATE_LEN],
    pub stamp: Time,
    /// `None` when the node had an observation; otherwise why it had none (the maps are zeros).
    pub missing: Option<String>,
}

/// Counters of the controller, for the metrics beside the simulator's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopStats {
    /// Controller cycles in which the core ran (planner updates or DWA choices).
    pub control_cycles: u64,
    /// Cycles whose replan failed.
    pub planner_failures: u64,
    /// Cycles that produced a fresh optimised plan.
    pub replans: u64,
    /// Cycles that fell back to a braking trajectory (DWA: no safe sample).
    pub braking: u64,
    /// Planner cycles that held the robot for stale or missing inputs.
    pub holds: u64,
    /// Wall time of each controller call, seconds (measured here, outside the cores).
    pub planning_times_s: Vec<f64>,
    /// Tracker safety interventions.
    pub tracker_interventions: u64,
    /// The weights in force over time: (sim time s, values), a row when they change.
    pub actions: Vec<(f64, Vec<f64>)>,
    /// Policy periods in which the policy could not speak (the planner's defaults held).
    pub policy_silences: u64,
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

/// What happened in one policy period.
#[derive(Clone, Debug)]
pub struct PeriodResult {
    /// What the policy sees at the start of the next period.
    pub observation: Observation,
    /// The simulator's events of the period (contacts, goal, time limit).
    pub events: Vec<Event>,
    /// Controller cycles of the period that failed.
    pub planner_failures: u32,
    /// Failed controller cycles in a row at the end of the period.
    pub consecutive_failures: u32,
    pub status: EpisodeStatus,
    pub done: bool,
}

/// One episode of the whole stack in process: the simulator node and the graph of the stack's
/// nodes, stepped on the physics tick.
pub struct Stack {
    sim: SimNode,
    graph: Graph,
    weights: Weights,
    record_every_ticks: u32,
    model_failure_is_error: bool,
    /// A policy tick is due and its decision has not been made yet (the tick stopped there).
    decision_pending: bool,
    /// Indices into `stats.contacts` of the contacts still going on.
    open_contacts: Vec<usize>,
    contacts: Vec<ContactRecord>,
    policy_silences: u64,
    track: EpisodeTrack,
    ticks: u64,
    events: Vec<Event>,
}

impl std::fmt::Debug for Stack {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self.sim.state();
        f.debug_struct("Stack")
            .field("seed", &s.episode.seed)
            .field("time", &s.time)
            .field("status", &s.episode.status)
            .finish_non_exhaustive()
    }
}

impl Stack {
    /// The episode of `seed` on `sim`: every node made from `params`, the route planner (route
    /// navigation) on `prior_map` (the scene's, in `map`).
    pub fn new(
        params: Arc<StackParams>,
        sim: Arc<Sim>,
        seed: u64,
        config: StackConfig,
        prior_map: Option<GridMap<i8>>,
    ) -> Result<Self, StackError> {
        let mut sim_p = params.headless_sim.clone();
        sim_p.seed = i64::try_from(seed).unwrap_or(i64::MAX);
        sim_p.episodes = 1;
        sim_p.pause_between_episodes_s = 0.0;
        let sim = SimNode::on(sim_p, sim);
        match &config.weights {
            Weights::Fixed(a) => {
                a.validate()?;
                if a.controller() != config.controller {
                    return Err(StackError::WrongController {
                        given: a.controller().as_str(),
                        expected: config.controller.as_str(),
                    });
                }
            }
            Weights::Policy(m) => {
                let model = m.controller();
                if model != config.controller {
                    return Err(StackError::WrongModel {
                        model: model.as_str(),
                        controller: config.controller.as_str(),
                    });
                }
            }
            Weights::Defaults | Weights::External => {}
        }
        let graph_config = GraphConfig {
            perception: config.perception,
            navigation: config.navigation,
            controller: config.controller,
            tracker: true,
            record_published: false,
        };
        let mut graph = Graph::new(Arc::clone(&params), &graph_config, prior_map)?;
        let hp = &params.headless_sim;
        for (frame, mount) in sim.lidar_mounts() {
            // Finite by the simulator's own validation.
            let _ = graph.on_transform(&hp.base_frame, &frame, Time::ZERO, mount, true);
        }
        // The episode's goal, latched on /goal_pose.
        let (_, goal) = sim.begin();
        graph.on_goal(Time::ZERO, &hp.map_frame, Pose2::new(goal.x, goal.y, 0.0));
        let mut stack = Self {
            sim,
            graph,
            weights: config.weights,
            record_every_ticks: config.record_every_ticks,
            model_failure_is_error: config.model_failure_is_error,
            decision_pending: false,
            open_contacts: Vec::new(),
            contacts: Vec::new(),
            policy_silences: 0,
            track: EpisodeTrack::default(),
            ticks: 0,
            events: Vec::new(),
        };
        // The stack stands at t = 0, before its first tick, with the policy's first tick due.
        stack.decision_pending = stack.graph.begin_timers(Time::ZERO);
        Ok(stack)
    }

    pub fn params(&self) -> &StackParams {
        self.graph.params()
    }

    pub fn sim(&self) -> &Sim {
        self.sim.sim()
    }

    pub fn sim_state(&self) -> &SimState {
        self.sim.state()
    }

    pub fn metrics(&self) -> &EpisodeMetrics {
        &self.sim.state().episode.metrics
    }

    /// The controller's counters, the weights over time and the contacts of the run.
    pub fn stats(&self) -> LoopStats {
        let mut s = self.graph.stats().clone();
        s.policy_silences = self.policy_silences;
        s.contacts.clone_from(&self.contacts);
        s
    }

    /// The robot's and people's tracks, if `record_every_ticks` is set.
    pub fn track(&self) -> &EpisodeTrack {
        &self.track
    }

    /// The people the controller saw in its last cycle (`odom`).
    pub fn people(&self) -> &[swan_common::Person] {
        self.graph.people()
    }

    pub fn done(&self) -> bool {
        self.sim.state().episode.status != EpisodeStatus::Running
    }

    /// The planner node, when the planner drives.
    pub fn planner(&self) -> Option<&StPlannerNode> {
        self.graph.planner()
    }

    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// What the policy sees now.
    pub fn observation(&mut self) -> Observation {
        let now = self.sim.now();
        let odom = self.graph.odom().cloned();
        match self.graph.policy().observe(now) {
            Ok(input) => Observation {
                maps: input.maps.clone(),
                state: input.state,
                stamp: now,
                missing: None,
            },
            Err((_, reason)) => {
                let state = match odom {
                    Some(o) => policy_state(o.velocity_mps.x, o.yaw_rate_radps, o.pose.yaw_rad),
                    None => {
                        let r = self.sim.state().odometry.reading();
                        policy_state(r.speed_mps, r.yaw_rate_radps, r.pose.yaw_rad)
                    }
                };
                Observation {
                    maps: vec![0.0; TENSOR_LEN],
                    state,
                    stamp: now,
                    missing: Some(reason),
                }
            }
        }
    }

    /// The policy input the node would build now, if it can (for checks against training).
    pub fn policy_input(&mut self) -> Option<PolicyInput> {
        let now = self.sim.now();
        self.graph.policy().observe(now).ok().cloned()
    }

    /// Runs one policy period: `action` (external weights only) is what the caller's policy
    /// chose on the last observation (`None`: it cannot speak, the planner's defaults hold);
    /// then ticks until the next policy tick or the episode's end.
    pub fn run_period(&mut self, action: Option<Action>) -> Result<PeriodResult, StackError> {
        if let Some(a) = &action {
            if !matches!(self.weights, Weights::External) {
                return Err(StackError::UnexpectedAction);
            }
            a.validate()?;
            let expected = if self.graph.planner().is_some() {
                Controller::Planner
            } else {
                Controller::Dwa
            };
            if a.controller() != expected {
                return Err(StackError::WrongController {
                    given: a.controller().as_str(),
                    expected: expected.as_str(),
                });
            }
        }
        let failures_before = self.graph.stats().planner_failures;
        self.events.clear();
        let mut action = action;
        loop {
            if self.decision_pending {
                self.decide(action.take())?;
                self.end_tick();
            }
            if self.done() {
                break;
            }
            self.tick()?;
            if self.decision_pending && matches!(self.weights, Weights::External) {
                // Stopped at the next policy tick: its decision is the caller's.
                break;
            }
        }
        Ok(PeriodResult {
            observation: self.observation(),
            events: std::mem::take(&mut self.events),
            planner_failures: (self.graph.stats().planner_failures - failures_before) as u32,
            consecutive_failures: self.graph.consecutive_failures(),
            status: self.sim.state().episode.status,
            done: self.done(),
        })
    }

    /// Runs the episode to its end (not for external weights, which need an action a period).
    pub fn run_to_end(&mut self) -> Result<(), StackError> {
        if matches!(self.weights, Weights::External) {
            return Err(StackError::MissingAction);
        }
        while !self.done() {
            self.run_period(None)?;
        }
        Ok(())
    }

    /// One physics tick. With external weights it stops where a policy tick's decision is
    /// pending (the caller decides and [`Self::run_period`] finishes the tick).
    fn tick(&mut self) -> Result<(), StackError> {
        let before = {
            let m = &self.sim.state().episode.metrics;
            (m.contact_samples, m.active_collisions)
        };
        let step = self.sim.step()?;
        self.ticks += 1;
        self.log_contacts(&step.raw.events, before);
        self.record(&step);
        self.events.extend(step.raw.events.iter().cloned());
        if self.done() {
            // The episode ended in this step: nothing the nodes do now changes its metrics.
            return Ok(());
        }
        self.deliver(&step);
        self.decision_pending = self.graph.begin_timers(step.now);
        if self.decision_pending {
            if matches!(self.weights, Weights::External) {
                return Ok(());
            }
            self.decide(None)?;
        }
        self.end_tick();
        Ok(())
    }

    /// The simulator's outputs where their topics go: `/odom` and `/tf`, the scans, `/sim/people`.
    fn deliver(&mut self, step: &SimStep) {
        let hp = &self.graph.params().headless_sim;
        let (map, odom, base) = (
            hp.map_frame.clone(),
            hp.odom_frame.clone(),
            hp.base_frame.clone(),
        );
        let now = step.now;
        for o in &step.odom {
            // Finite: the simulator's own state.
            let _ = self
                .graph
                .on_transform(&map, &odom, o.stamp, o.map_to_odom, false);
            let _ = self
                .graph
                .on_transform(&odom, &base, o.stamp, o.pose, false);
            let reading = swan_common::OdometryReading {
                stamp: o.stamp,
                frame_id: odom.clone(),
                child_frame_id: base.clone(),
                pose: o.pose,
                velocity_mps: swan_common::DVec2::new(o.speed_mps, 0.0),
                yaw_rate_radps: o.yaw_rate_radps,
            };
            self.graph.on_odom(now, &reading);
        }
        for (lidar, scan) in &step.scans {
            self.graph.on_scan(now, *lidar, scan);
        }
        if let Some(people) = &step.people {
            self.graph.on_ground_truth(now, people);
        }
        self.graph.settle(now);
    }

    /// The timers after the policy's; the tracker's twist (or DWA's) drives the simulator from
    /// the next tick.
    fn end_tick(&mut self) {
        let now = self.sim.now();
        if let Some(twist) = self
            .graph
            .end_timers(now)
            .or_else(|| self.graph.dwa_twist())
        {
            self.sim.on_cmd_vel(now, twist);
        }
    }

    /// Opens a record for each contact that began in the step and counts the step's contact
    /// sample (at most one: contacts are sampled at a divider of the physics rate) into those
    /// still going on. `before` is (contact samples, active collisions) before the step.
    fn log_contacts(&mut self, events: &[Event], before: (u64, u64)) {
        let state = self.sim.state();
        let people_limited = self.graph.people_limited();
        for e in events {
            if let Event::ContactStart {
                with, speed_mps, ..
            } = e
            {
                let r = ContactRecord::begin(state, *with, *speed_mps, people_limited);
                self.open_contacts.push(self.contacts.len());
                self.contacts.push(r);
            }
        }
        let touching = state.contacts();
        let contacts = &mut self.contacts;
        self.open_contacts
            .retain(|&i| touching.contains(&contacts[i].with));
        let m = &state.episode.metrics;
        let samples = m.contact_samples - before.0;
        let active = m.active_collisions - before.1;
        if samples > 0 {
            let t = state.time.as_secs_f64();
            for &i in &self.open_contacts {
                let r = &mut contacts[i];
                r.samples += samples;
                r.active_samples += active;
                r.end_s = t;
            }
        }
    }

    fn record(&mut self, step: &SimStep) {
        let every = u64::from(self.record_every_ticks);
        if every == 0 {
            return;
        }
        if self.ticks.is_multiple_of(every) {
            self.track.record(self.sim.state(), &step.raw.events);
        } else {
            // Contacts must not be lost between samples.
            let contacts: Vec<Event> = step
                .raw
                .events
                .iter()
                .filter(|e| matches!(e, Event::ContactStart { .. }))
                .cloned()
                .collect();
            if !contacts.is_empty() {
                self.track.record(self.sim.state(), &contacts);
            }
        }
    }

    /// The policy tick's decision: the weights for the controller.
    fn decide(&mut self, external: Option<Action>) -> Result<(), StackError> {
        self.decision_pending = false;
        let now = self.sim.now();
        let decision = match &mut self.weights {
            Weights::Defaults => return Ok(()),
            Weights::Fixed(a) => Decision::Fixed(*a),
            // No action: the caller's policy cannot speak this period (the node's fallback).
            Weights::External => match external {
                Some(a) => Decision::Policy(a),
                None => Decision::Silent(
                    Silence::MapsMissing,
                    "the caller's policy gave no action".into(),
                ),
            },
            Weights::Policy(model) => match self.graph.policy().cycle(now, Some(model)) {
                PolicyDecision::Act(PolicyOutput::Planner(a)) => {
                    match PlannerWeights::from_action(&a) {
                        Ok(w) => Decision::Policy(Action::Planner(w)),
                        Err(e) => Decision::Silent(Silence::ActionNotFinite, e.to_string()),
                    }
                }
                PolicyDecision::Act(PolicyOutput::Dwa(a)) => match DwaWeights::from_action(&a) {
                    Ok(w) => Decision::Policy(Action::Dwa(w)),
                    Err(e) => Decision::Silent(Silence::ActionNotFinite, e.to_string()),
                },
                PolicyDecision::Silent { why, reason } => Decision::Silent(why, reason),
            },
        };
        if let Decision::Silent(why, reason) = &decision {
            self.policy_silences += 1;
            if self.model_failure_is_error && why.is_model_failure() {
                return Err(StackError::ModelFailure {
                    at_s: now.as_secs_f64(),
                    reason: reason.clone(),
                });
            }
        }
        let planner = self.graph.planner().is_some();
        match decision {
            Decision::Policy(Action::Planner(w)) if planner => {
                self.graph.on_weights(now, now, &WeightsCommand::Policy(w));
            }
            Decision::Fixed(Action::Planner(w)) if planner => {
                self.graph.on_weights(now, now, &WeightsCommand::Fixed(w));
            }
            Decision::Silent(_, reason) if planner => {
                self.graph
                    .on_weights(now, now, &WeightsCommand::Fallback { reason });
            }
            Decision::Policy(Action::Dwa(w)) | Decision::Fixed(Action::Dwa(w)) if !planner => {
                self.graph.set_dwa_weights(now, Some(w));
            }
            Decision::Silent(..) => self.graph.set_dwa_weights(now, None),
            // Refused at construction and in run_period.
            Decision::Policy(a) | Decision::Fixed(a) => {
                return Err(StackError::WrongController {
                    given: a.controller().as_str(),
                    expected: if planner { "planner" } else { "dwa" },
                });
            }
        }
        Ok(())
    }
}

/// A policy tick's decision, before it is sent.
enum Decision {
    Policy(Action),
    Fixed(Action),
    Silent(Silence, String),
}

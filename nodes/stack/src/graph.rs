//! The DDS graph of the stack's nodes in one process: every node object, a transform tree for
//! `/tf` and `/tf_static` (what each node's tf listener would hold), and the topics between
//! them as calls. A driver hands it what comes from outside the stack (the simulator's outputs
//! in [`crate::Stack`], a bag's messages in `swan bag replay`) and runs its timers; data flows
//! downstream within a call, in the order the topics connect the nodes, with no transport delay.

use std::time::Instant;

use swan_common::{
    DVec2, GridMap, OdometryReading, PeopleStamped, Person, PlannerWeights, Pose2, Scan, TfTree,
    Time, WeightsCommand,
};
use swan_leg_tracker::LegTrackerNode;
use swan_local_maps::{LocalMapsNode, MapsOutput};
use swan_route_planner::{RoutePlannerNode, Update};
use swan_sim::robot::{Command, Twist};
use swan_st_planner::node::StatusReport;
use swan_st_planner::{PlanSource, PlannerStatus, StPlannerNode};
use swan_traj_tracker::TrajTrackerNode;
use swan_weight_policy::WeightPolicyNode;

use crate::StackParams;
use crate::dwa::{self, DwaInput, DwaParams, DwaWeights};
use crate::stack::{Controller, LoopStats, Navigation, Perception, StackError};

/// A timer at a fixed rate of ROS time, ticking at multiples of its period from 0.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Timer {
    period_ns: i64,
    next: Time,
}

impl Timer {
    pub(crate) fn new(period_s: f64) -> Self {
        Self {
            period_ns: Time::from_secs_f64(period_s).nanos.max(1),
            next: Time::ZERO,
        }
    }

    /// Schedules the next tick at the first multiple of the period at or after `now`.
    pub(crate) fn align(&mut self, now: Time) {
        let k = now.nanos.div_euclid(self.period_ns);
        let at = k * self.period_ns;
        self.next = Time::from_nanos(if at == now.nanos {
            at
        } else {
            at + self.period_ns
        });
    }

    pub(crate) fn next(&self) -> Time {
        self.next
    }

    /// Whether it is due at `now`; if so, the next tick is scheduled (a clock that went back
    /// restarts the schedule).
    pub(crate) fn due(&mut self, now: Time) -> bool {
        if now < self.next && self.next.secs_since(now) <= self.period_ns as f64 * 1e-9 {
            return false;
        }
        let k = now.nanos.div_euclid(self.period_ns) + 1;
        self.next = Time::from_nanos(k * self.period_ns);
        true
    }
}

/// Which nodes the graph holds and how they are connected.
#[derive(Debug, Clone)]
pub struct GraphConfig {
    pub perception: Perception,
    pub navigation: Navigation,
    pub controller: Controller,
    /// Whether the trajectory tracker runs (a replay of a recorded run has no base to drive).
    pub tracker: bool,
    /// Keep what the nodes publish for the driver ([`Graph::take_published`]).
    pub record_published: bool,
}

/// A message a node of the graph published (kept with [`GraphConfig::record_published`]).
#[derive(Debug, Clone)]
pub enum Published {
    /// `/people` from the leg tracker.
    People(PeopleStamped),
    /// `/local_costmap`, `/weight_policy/static_map`, `/weight_policy/people_map`.
    Maps(MapsOutput),
    /// `/st_planner/trajectory` (in the planning frame; empty: stop).
    Trajectory(swan_common::PolyTrajectory),
    /// `/st_planner/status`.
    Status(StatusReport),
}

enum Control {
    Planner {
        planner: Box<StPlannerNode>,
        tracker: Option<Box<TrajTrackerNode>>,
        timer: Timer,
        tracker_timer: Timer,
        consecutive_failures: u32,
    },
    Dwa {
        params: DwaParams,
        weights: DwaWeights,
        command: Command,
        consecutive_braking: u32,
        /// The episode's goal in `map`.
        goal: Option<DVec2>,
    },
}

/// The nodes and their connections.
pub struct Graph {
    params: std::sync::Arc<StackParams>,
    perception: Perception,
    tf: TfTree,
    legs: Option<LegTrackerNode>,
    maps: LocalMapsNode,
    route: Option<(RoutePlannerNode, Timer)>,
    policy: WeightPolicyNode,
    policy_timer: Timer,
    control: Control,
    /// The people of the last scan cycle (odom), as the controller saw them.
    people: Vec<Person>,
    /// The newest odometry (as `/odom` carries it).
    odom: Option<OdometryReading>,
    /// New weights arrived: the planner cycles even if its timer is not due.
    replan_now: bool,
    /// The tracker's people limit held in its last cycle.
    people_limited: bool,
    published: Option<Vec<Published>>,
    pub(crate) stats: LoopStats,
}

impl std::fmt::Debug for Graph {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Graph")
            .field("perception", &self.perception)
            .field("people", &self.people.len())
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// How long transforms are kept: the longest any node of the stack asks for, s.
const TF_HISTORY_S: f64 = 10.0;

impl Graph {
    /// The graph of `config` on `params`; the route planner (route navigation) on `prior_map`
    /// (in `map`).
    pub fn new(
        params: std::sync::Arc<StackParams>,
        config: &GraphConfig,
        prior_map: Option<GridMap<i8>>,
    ) -> Result<Self, StackError> {
        let p = &params;
        let mut legs = match config.perception {
            Perception::GroundTruth => None,
            Perception::LegTracker => Some(LegTrackerNode::new(p.leg_tracker.clone())?),
        };
        let route = match config.navigation {
            Navigation::Goal => None,
            Navigation::Route => {
                let map = prior_map.ok_or(StackError::NoPriorMap)?;
                // The route planner's /map reaches the leg tracker too, as over DDS.
                if let Some(l) = legs.as_mut() {
                    l.on_map(map.clone());
                }
                let rp = &p.route_planner;
                Some((
                    RoutePlannerNode::new(rp.clone(), map),
                    Timer::new(1.0 / rp.update_rate_hz),
                ))
            }
        };
        let control = match config.controller {
            Controller::Planner => Control::Planner {
                planner: Box::new(StPlannerNode::new(p.st_planner.clone())),
                tracker: config
                    .tracker
                    .then(|| Box::new(TrajTrackerNode::new(p.traj_tracker.clone()))),
                timer: Timer::new(1.0 / p.st_planner.rate_hz),
                tracker_timer: Timer::new(1.0 / p.traj_tracker.tracker.rate_hz),
                consecutive_failures: 0,
            },
            Controller::Dwa => Control::Dwa {
                params: DwaParams::for_robot(&p.headless_sim.sim.robot),
                weights: DwaWeights::default(),
                command: Command::STOP,
                consecutive_braking: 0,
                goal: None,
            },
        };
        Ok(Self {
            perception: config.perception,
            tf: TfTree::new(TF_HISTORY_S, 0.1),
            legs,
            maps: LocalMapsNode::new(p.local_maps.clone()),
            route,
            policy: WeightPolicyNode::new(p.weight_policy.clone()),
            policy_timer: Timer::new(p.weight_policy.period_s),
            control,
            people: Vec::new(),
            odom: None,
            replan_now: false,
            people_limited: false,
            published: config.record_published.then(Vec::new),
            stats: LoopStats::default(),
            params,
        })
    }

    pub fn params(&self) -> &StackParams {
        &self.params
    }

    pub fn tf(&self) -> &TfTree {
        &self.tf
    }

    /// The people the controller saw in its last cycle (`odom`).
    pub fn people(&self) -> &[Person] {
        &self.people
    }

    pub fn odom(&self) -> Option<&OdometryReading> {
        self.odom.as_ref()
    }

    pub fn stats(&self) -> &LoopStats {
        &self.stats
    }

    /// The planner node, when the planner drives.
    pub fn planner(&self) -> Option<&StPlannerNode> {
        match &self.control {
            Control::Planner { planner, .. } => Some(planner),
            Control::Dwa { .. } => None,
        }
    }

    pub fn leg_tracker(&self) -> Option<&LegTrackerNode> {
        self.legs.as_ref()
    }

    pub fn local_maps(&self) -> &LocalMapsNode {
        &self.maps
    }

    pub fn policy(&mut self) -> &mut WeightPolicyNode {
        &mut self.policy
    }

    /// The tracker's people limit held in its last cycle.
    pub fn people_limited(&self) -> bool {
        self.people_limited
    }

    /// Failed controller cycles in a row.
    pub fn consecutive_failures(&self) -> u32 {
        match &self.control {
            Control::Planner {
                consecutive_failures,
                ..
            } => *consecutive_failures,
            Control::Dwa {
                consecutive_braking,
                ..
            } => *consecutive_braking,
        }
    }

    /// What the nodes published since the last call (with `record_published`).
    pub fn take_published(&mut self) -> Vec<Published> {
        self.published
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn publish(published: &mut Option<Vec<Published>>, p: impl FnOnce() -> Published) {
        if let Some(v) = published {
            v.push(p());
        }
    }

    /// `/tf` or `/tf_static`: one transform. A lidar mount (`base_frame -> laser`) is given to
    /// every node that needs it through the tree.
    pub fn on_transform(
        &mut self,
        parent: &str,
        child: &str,
        stamp: Time,
        pose: Pose2,
        is_static: bool,
    ) -> Result<(), swan_common::TfError> {
        self.tf.insert(parent, child, stamp, pose, is_static)
    }

    /// `/odom` at ROS time `now`.
    pub fn on_odom(&mut self, now: Time, o: &OdometryReading) {
        if let Some(legs) = &mut self.legs {
            legs.on_odom(now, o);
        }
        if let Control::Planner {
            planner, tracker, ..
        } = &mut self.control
        {
            planner.on_odom(now, o);
            if let Some(t) = tracker {
                t.on_odom(now, o);
            }
        }
        self.policy.on_odom(o);
        self.odom = Some(o.clone());
    }

    /// A scan of lidar `lidar` (0 `/scan_front`, 1 `/scan_rear`): to the tracker's safety stop,
    /// the leg tracker (whose people go out at once) and the local maps.
    pub fn on_scan(&mut self, now: Time, lidar: usize, scan: &Scan) {
        if let Control::Planner {
            tracker: Some(tracker),
            ..
        } = &mut self.control
        {
            tracker.on_scan(now, lidar, scan, &self.tf);
        }
        if let Some(legs) = &mut self.legs
            && let Some(out) = legs.on_scan(now, scan, &self.tf)
        {
            let people = legs.people_of(&out);
            self.deliver_people(now, &people);
            Self::publish(&mut self.published, || Published::People(people));
        }
        self.maps
            .on_scan(now, now.as_secs_f64(), lidar, scan.clone());
    }

    /// `/sim/people` (ground truth): the people of the stack when perception is ground truth.
    pub fn on_ground_truth(&mut self, now: Time, people: &PeopleStamped) {
        if self.perception == Perception::GroundTruth {
            self.deliver_people(now, people);
        }
    }

    fn deliver_people(&mut self, now: Time, people: &PeopleStamped) {
        self.maps.on_people(now, people, 0, &self.tf);
        if let Control::Planner {
            planner, tracker, ..
        } = &mut self.control
        {
            planner.on_people(now, people, 0, &self.tf);
            if let Some(t) = tracker {
                t.on_people(now, people, 0);
            }
        }
        self.people.clone_from(&people.people);
    }

    /// `/goal_pose`: to the route planner and the planner (a `/plan` later replaces it there).
    pub fn on_goal(&mut self, now: Time, frame_id: &str, pose: Pose2) {
        if let Some((route, _)) = &mut self.route {
            route.on_goal(now, frame_id, pose, &self.tf);
        }
        match &mut self.control {
            Control::Planner { planner, .. } => planner.on_goal(now, frame_id, pose),
            Control::Dwa { goal, .. } => *goal = Some(pose.position()),
        }
    }

    /// `/plan` (a global path in `frame_id`; empty: cancel).
    pub fn on_plan(&mut self, now: Time, frame_id: &str, points: Vec<DVec2>) {
        if let Control::Planner { planner, .. } = &mut self.control {
            planner.on_plan(now, frame_id, points);
        }
    }

    /// `/st_planner/weights` stamped `stamp`; new weights replan at once (in this call's
    /// [`Self::end_timers`]).
    pub fn on_weights(&mut self, now: Time, stamp: Time, command: &WeightsCommand) {
        if let Control::Planner { planner, .. } = &mut self.control {
            self.replan_now |= planner.on_weights(now, stamp, command);
        }
        self.record_weights(now.as_secs_f64());
    }

    /// The DWA baseline's weights (a DADWA policy's, or fixed ones); `None`: its defaults.
    pub fn set_dwa_weights(&mut self, now: Time, w: Option<DwaWeights>) {
        if let Control::Dwa { weights, .. } = &mut self.control {
            *weights = w.unwrap_or_default();
        }
        self.record_weights(now.as_secs_f64());
    }

    /// The timers, for a driver that runs them at their own times ([`Self::next_deadline`]).
    fn timers(&mut self) -> Vec<&mut Timer> {
        let mut t = vec![&mut self.policy_timer];
        if let Some((_, timer)) = &mut self.route {
            t.push(timer);
        }
        if let Control::Planner {
            timer,
            tracker_timer,
            tracker,
            ..
        } = &mut self.control
        {
            t.push(timer);
            if tracker.is_some() {
                t.push(tracker_timer);
            }
        }
        t
    }

    /// Starts every timer's schedule at `now` (a driver whose time does not start at 0: a bag).
    pub fn align_timers(&mut self, now: Time) {
        for t in self.timers() {
            t.align(now);
        }
    }

    /// When the next timer is due: a driver that jumps from input to input (a bag) runs the
    /// timers at their own times in between, as they would run on the bag's `/clock`.
    pub fn next_deadline(&mut self) -> Option<Time> {
        self.timers().into_iter().map(|t| t.next()).min()
    }

    /// ROS time jumped back (a bag looped): the nodes drop what belongs to the old timeline.
    pub fn on_time_jump(&mut self, now: Time) {
        self.align_timers(now);
        if let Control::Planner {
            planner, tracker, ..
        } = &mut self.control
        {
            planner.on_time_jump(now);
            if let Some(t) = tracker {
                t.on_time_jump();
            }
        }
        self.policy.on_time_jump();
    }

    /// After the inputs of an instant: the local maps update from the scans whose transforms
    /// are there, and their maps go to the planner and the policy (DWA decides on them).
    pub fn settle(&mut self, now: Time) {
        if !self.maps.has_pending() {
            return;
        }
        for out in self.maps.resolve(now, now.as_secs_f64(), &self.tf) {
            if let Control::Planner { planner, .. } = &mut self.control {
                planner.on_costmap(now, out.costmap.clone());
            }
            self.policy.on_static_map(out.stamp, out.static_map.clone());
            self.policy.on_people_map(out.stamp, out.people_map.clone());
            Self::publish(&mut self.published, || Published::Maps(out));
            self.dwa_cycle(now);
        }
    }

    /// The timers that run before the policy's (the route planner's); returns whether the
    /// policy's is due (its decision is the driver's: [`Self::on_weights`]).
    pub fn begin_timers(&mut self, now: Time) -> bool {
        if let Some((route, timer)) = &mut self.route
            && timer.due(now)
        {
            let update = route.cycle(now, &self.tf);
            let map_frame = &self.params.route_planner.map_frame;
            if let Control::Planner { planner, .. } = &mut self.control {
                match update {
                    Update::Keep => {}
                    Update::Planned { route, .. } => planner.on_plan(now, map_frame, route),
                    Update::Failed { .. } => planner.on_plan(now, map_frame, Vec::new()),
                }
            }
        }
        self.policy_timer.due(now)
    }

    /// The timers after the policy's: the planner's (or new weights) and the tracker's. Returns
    /// the tracker's twist (`/cmd_vel`) when it cycled, or DWA's newest command.
    pub fn end_timers(&mut self, now: Time) -> Option<Twist> {
        let due = match &mut self.control {
            Control::Planner { timer, .. } => timer.due(now),
            Control::Dwa { .. } => false,
        };
        if due || std::mem::take(&mut self.replan_now) {
            self.planner_cycle(now);
        }
        let Control::Planner {
            tracker: Some(tracker),
            tracker_timer,
            ..
        } = &mut self.control
        else {
            return None;
        };
        if !tracker_timer.due(now) {
            return None;
        }
        let c = tracker.cycle(now);
        self.stats.tracker_interventions += c.output.interventions.len() as u64;
        self.people_limited = c.output.debug.people_limit.is_some();
        Some(Twist {
            speed_mps: c.output.cmd_vel.linear_x_mps,
            yaw_rate_radps: c.output.cmd_vel.angular_z_radps,
        })
    }

    fn planner_cycle(&mut self, now: Time) {
        let Control::Planner {
            planner,
            tracker,
            consecutive_failures,
            ..
        } = &mut self.control
        else {
            return;
        };
        let t0 = Instant::now();
        let out = planner.cycle(now, &self.tf);
        self.stats.planning_times_s.push(t0.elapsed().as_secs_f64());
        match &out.planned {
            Some(s) => {
                self.stats.control_cycles += 1;
                count(&mut self.stats, consecutive_failures, s);
            }
            None => self.stats.holds += 1,
        }
        if let Some(t) = out.trajectory {
            let frame = &self.params.st_planner.odom_frame;
            self.maps.on_trajectory(now, now, frame, t.clone());
            if let Some(tr) = tracker {
                tr.on_trajectory(now, frame, t.clone());
            }
            Self::publish(&mut self.published, || Published::Trajectory(t));
        }
        if let Some(s) = out.status {
            Self::publish(&mut self.published, || Published::Status(s));
        }
        let w = planner.weights_in_force().to_array().to_vec();
        if self.stats.actions.last().map(|(_, v)| v) != Some(&w) {
            self.stats.actions.push((now.as_secs_f64(), w));
        }
    }

    /// DWA's cycle on a fresh maps update (it has no timer of its own: the scan rate); its
    /// command goes out at once as the twist a DWA node would publish.
    fn dwa_cycle(&mut self, now: Time) {
        let Control::Dwa {
            params,
            weights,
            command,
            consecutive_braking,
            goal,
        } = &mut self.control
        else {
            return;
        };
        let (Some(odom), Some(goal)) = (&self.odom, goal) else {
            return;
        };
        let map_frame = &self.params.headless_sim.map_frame;
        let Ok(to_odom) = self.tf.lookup(&odom.frame_id, map_frame, now) else {
            return;
        };
        let input = DwaInput {
            pose: odom.pose,
            speed_mps: odom.velocity_mps.x,
            steer_rad: command.steer_rad,
            goal_m: to_odom.transform_point(*goal),
            field: self.maps.distance_field(),
            people: &self.people,
        };
        let t0 = Instant::now();
        let out = dwa::choose(params, weights, &input);
        self.stats.planning_times_s.push(t0.elapsed().as_secs_f64());
        self.stats.control_cycles += 1;
        if out.braking {
            self.stats.braking += 1;
            self.stats.planner_failures += 1;
            *consecutive_braking += 1;
        } else {
            *consecutive_braking = 0;
        }
        *command = out.command;
    }

    /// The twist of DWA's newest command, for the base (`None` without DWA).
    pub fn dwa_twist(&self) -> Option<Twist> {
        let Control::Dwa { command, .. } = &self.control else {
            return None;
        };
        let robot = &self.params.headless_sim.sim.robot;
        Some(Twist {
            speed_mps: command.speed_mps,
            yaw_rate_radps: robot.yaw_rate_for(command.speed_mps, command.steer_rad),
        })
    }

    /// A row of the weights in force over time, when they changed.
    fn record_weights(&mut self, t_s: f64) {
        let w = match &self.control {
            Control::Planner { planner, .. } => planner.weights_in_force().to_array().to_vec(),
            Control::Dwa { weights, .. } => weights.to_array().to_vec(),
        };
        if self.stats.actions.last().map(|(_, v)| v) != Some(&w) {
            self.stats.actions.push((t_s, w));
        }
    }

    /// The weights in force (planner's, or DWA's as its four values).
    pub fn weights_in_force(&self) -> Vec<f64> {
        match &self.control {
            Control::Planner { planner, .. } => planner.weights_in_force().to_array().to_vec(),
            Control::Dwa { weights, .. } => weights.to_array().to_vec(),
        }
    }

    /// The planner's weights in force, when the planner drives.
    pub fn planner_weights(&self) -> Option<PlannerWeights> {
        self.planner().map(StPlannerNode::weights_in_force)
    }
}

fn count(stats: &mut LoopStats, consecutive: &mut u32, s: &PlannerStatus) {
    if s.failure.is_some() {
        stats.planner_failures += 1;
        *consecutive += 1;
    } else {
        *consecutive = 0;
    }
    match s.source {
        PlanSource::Optimised => stats.replans += 1,
        PlanSource::Braking => stats.braking += 1,
        PlanSource::None | PlanSource::Unchanged | PlanSource::KeptPrevious => {}
    }
}

//! `swan-bag replay`: a bag's sensor inputs through the leg tracker, local maps and planner
//! cores in process, outputs written to a new bag. No DDS, no clock: time is the bag's.
//!
//! The work runs in three stages, on three threads by default ([`Mode::Pipelined`]), handing
//! items on in order through bounded channels:
//!
//! 1. **sense** (the calling thread): reads and decodes the bag, keeps the transform tree and
//!    odometry, runs the leg tracker and the local maps' costmap and distance field, encodes
//!    `/people` and `/local_costmap`;
//! 2. **plan**: `Planner::update` after each maps update (a cycle of both lidars' scans,
//!    grouped as the `local_maps` node groups them), encodes its status and trajectory;
//! 3. **write**: the observation maps (`I_s` draws the planner's latest trajectory, so they
//!    wait for the planner's previous cycle), the digest, and the output bag.
//!
//! Every stage sees its items in the order of the single-threaded loop, and the only value
//! flowing back (the planner's trajectory, for `I_s`) flows forward instead: the write stage
//! gets it in the stream right after the cycle that made it, before the next scan's maps. So
//! the output bytes do not depend on the mode or on scheduling; [`Mode::Sequential`] runs the
//! same stages on one thread and the tests compare the two.

use crate::convert;
use crate::weights::WeightsTracker;
use anyhow::Context as _;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use swan_bag::{
    BagReader, BagWriter, Filter, Message, QosProfile, TopicId, TopicSpec, WriterOptions,
};
use swan_common::{
    DVec2, GridMap, Person, PlannerWeights, PolyTrajectory, Pose2, Scan, Time, WeightSource,
};
use swan_leg_tracker::LegTrackerParams;
use swan_local_maps::{
    Cycle, LocalMapsInput, LocalMapsParams, LocalMapsState, ObservationMaps, ScanCycle, ScanInput,
    SignedDistanceField,
};
use swan_msgs::RosMessage;
use swan_st_planner::{
    Goal, PlanSource, Planner, PlannerInput, PlannerState, RobotState, StPlannerParams,
};

/// Bag topics the replay reads.
pub const INPUTS: &[&str] = &[
    "/scan_front",
    "/scan_rear",
    "/odom",
    "/tf",
    "/tf_static",
    "/goal_pose",
    "/st_planner/weights",
];

/// Topics the replay writes, besides the inputs.
pub const OUTPUTS: &[&str] = &[
    "/people",
    "/local_costmap",
    "/weight_policy/static_map",
    "/weight_policy/people_map",
    "/st_planner/trajectory",
    "/st_planner/status",
];

/// A lidar silent this long no longer holds the other's cycles back, s: the `local_maps`
/// node's default `scan_timeout_s`.
const SCAN_TIMEOUT_S: f64 = 0.5;
/// Scans this close pair into one maps update, s: the `local_maps` node's default
/// `pair_window_s`.
const PAIR_WINDOW_S: f64 = 0.05;

/// Without weights for this long the planner falls back to its defaults, s: the
/// `st_planner` node's default `weights_timeout_s`.
const WEIGHTS_TIMEOUT_S: f64 = 2.0;

/// Items a stage may run ahead of the next one. A scan cycle is about 17 items (the inputs
/// pass through every stage), so this is about 15 cycles: enough for the sense stage to run on
/// through the planner's slow (cold, detour) cycles instead of waiting, which on a closed-loop
/// bag lifted the replay from 50x to 64x real time on two cores (64 items: 4 cycles); small
/// enough to keep memory bounded (a costmap and a distance field per cycle: 23 MB resident).
const QUEUE: usize = 256;

/// The cores' params.
#[derive(Debug, Clone, Default)]
pub struct Params {
    pub leg: LegTrackerParams,
    pub maps: LocalMapsParams,
    pub planner: StPlannerParams,
}

/// Params from files in the ROS 2 layout (sections `leg_tracker`, `local_maps`, `st_planner`,
/// `/**`); defaults otherwise. Unknown params are refused, naming them.
pub fn load_params(files: &[PathBuf]) -> anyhow::Result<Params> {
    let leg = swan_common::params::load::<LegTrackerParams>("leg_tracker", "/", files, &[])?;
    let maps = swan_common::params::load::<LocalMapsParams>("local_maps", "/", files, &[])?;
    let planner = swan_common::params::load::<StPlannerParams>("st_planner", "/", files, &[])?;
    Ok(Params {
        leg: leg.params,
        maps: maps.params,
        planner: planner.params,
    })
}

/// How the stages run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// All three on the calling thread.
    Sequential,
    /// Each on its own thread (same output).
    Pipelined,
}

/// What a replay read and wrote.
#[derive(Default, Debug, Clone, PartialEq)]
pub struct Counts {
    pub inputs: BTreeMap<String, u64>,
    pub outputs: BTreeMap<String, u64>,
    pub rejected: BTreeMap<String, u64>,
    /// FNV-1a 64 over every output message (topic, log time, CDR bytes) in order.
    pub digest: u64,
}

/// One unit of work handed from stage to stage.
enum Item {
    /// An input message, copied to the output bag as read.
    Input(Message),
    /// An encoded output message.
    Output {
        topic: &'static str,
        /// The type's name and definition, asked only for a topic's first message.
        spec: fn() -> (String, String),
        t: Time,
        cdr: Vec<u8>,
    },
    /// The observation maps of one scan (encoded by the write stage, which knows the
    /// planner's trajectory as of this scan).
    Observation {
        t: Time,
        stamp: Time,
        pose: Pose2,
        costmap: Arc<GridMap<i8>>,
        people: Arc<Vec<Person>>,
    },
    /// Valid weights as the planner node would have received them (at log time `t`).
    Weights {
        t: Time,
        weights: PlannerWeights,
        source: WeightSource,
        stamp: Time,
    },
    /// One planner cycle's inputs.
    Plan(Box<PlanInput>),
    /// The planner's trajectory after a cycle (what the next scans' `I_s` draws).
    Trajectory(Option<Box<PolyTrajectory>>),
}

struct PlanInput {
    t: Time,
    stamp: Time,
    robot: RobotState,
    goal: Option<Goal>,
    people: Arc<Vec<Person>>,
    people_stamp: Time,
    field: SignedDistanceField,
    costmap: Arc<GridMap<i8>>,
}

/// Encodes `msg` as an [`Item::Output`].
fn output<M: RosMessage>(topic: &'static str, t: Time, msg: &M) -> anyhow::Result<Item> {
    Ok(Item::Output {
        topic,
        spec: spec_of::<M>,
        t,
        cdr: swan_msgs::try_encode(msg)?,
    })
}

fn spec_of<M: RosMessage>() -> (String, String) {
    (M::type_name(), M::definition())
}

fn fnv(mut h: u64, bytes: &[u8]) -> u64 {
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Odometry history for poses at scan stamps (linear interpolation, held at the ends).
#[derive(Default)]
struct OdomHistory {
    samples: VecDeque<(Time, Pose2, DVec2)>,
}

impl OdomHistory {
    fn push(&mut self, t: Time, pose: Pose2, vel_odom: DVec2) {
        if self.samples.back().is_some_and(|(b, _, _)| t < *b) {
            self.samples.clear(); // time went back: bag looped
        }
        self.samples.push_back((t, pose, vel_odom));
        while self.samples.len() > 500 {
            self.samples.pop_front();
        }
    }

    fn at(&self, t: Time) -> Option<Pose2> {
        let i = self.samples.partition_point(|(s, _, _)| *s <= t);
        match (
            i.checked_sub(1).and_then(|j| self.samples.get(j)),
            self.samples.get(i),
        ) {
            (Some(a), Some(b)) => {
                let span = b.0.secs_since(a.0);
                let f = if span > 0.0 {
                    t.secs_since(a.0) / span
                } else {
                    0.0
                };
                let dyaw = swan_common::wrap_angle(b.1.yaw_rad - a.1.yaw_rad);
                Some(Pose2::new(
                    a.1.x_m + f * (b.1.x_m - a.1.x_m),
                    a.1.y_m + f * (b.1.y_m - a.1.y_m),
                    swan_common::wrap_angle(a.1.yaw_rad + f * dyaw),
                ))
            }
            (Some(a), None) => Some(a.1),
            (None, Some(b)) => Some(b.1),
            (None, None) => None,
        }
    }

    fn robot_state(&self) -> Option<RobotState> {
        let n = self.samples.len();
        let last = self.samples.back()?;
        let acc = match n.checked_sub(2).and_then(|i| self.samples.get(i)) {
            Some(prev) if last.0.secs_since(prev.0) > 1e-6 => {
                (last.2 - prev.2) / last.0.secs_since(prev.0)
            }
            _ => DVec2::ZERO,
        };
        Some(RobotState {
            pose: last.1,
            velocity_mps: last.2,
            acceleration_mps2: acc,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 1: sense

struct Sense<'p> {
    p: &'p Params,
    leg: swan_leg_tracker::State,
    maps: LocalMapsState,
    tf: swan_common::TfTree,
    mounts: HashMap<String, Pose2>,
    odom: OdomHistory,
    pending_goal: Option<(Time, String, Pose2)>,
    rejected: BTreeMap<String, u64>,
    /// Scans with their mount and the robot pose at their stamp, grouped into update cycles.
    cycles: ScanCycle<(Scan, Pose2, Pose2)>,
    /// The leg tracker's latest people and their stamp.
    people: (Arc<Vec<Person>>, Time),
}

impl<'p> Sense<'p> {
    fn new(p: &'p Params) -> anyhow::Result<Self> {
        Ok(Self {
            p,
            leg: swan_leg_tracker::State::new(&p.leg)?,
            maps: LocalMapsState::new(&p.maps),
            tf: swan_common::TfTree::new(10.0, 0.5),
            mounts: HashMap::new(),
            odom: OdomHistory::default(),
            pending_goal: None,
            rejected: BTreeMap::new(),
            cycles: ScanCycle::new(2, SCAN_TIMEOUT_S, PAIR_WINDOW_S),
            people: (Arc::new(Vec::new()), Time::ZERO),
        })
    }

    fn reject(&mut self, topic: &str, why: impl std::fmt::Display) {
        let n = self.rejected.entry(topic.to_owned()).or_default();
        *n += 1;
        if *n <= 5 {
            log::warn!("{topic}: {why} (left out)");
        }
    }

    /// The maps update of one scan cycle (both lidars, as the `local_maps` node pairs them),
    /// then the planner's cycle on its distance field.
    fn update_cycle(
        &mut self,
        t: Time,
        cycle: Cycle<(Scan, Pose2, Pose2)>,
        emit: &mut dyn FnMut(Item) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let p = self.p;
        let odom_frame = &p.leg.odom_frame_id;
        let stamp = cycle.stamp;
        let Some(pose) = cycle
            .scans
            .iter()
            .max_by_key(|(_, (scan, _, _))| scan.stamp)
            .map(|(_, (_, _, pose))| *pose)
        else {
            return Ok(());
        };
        let scans: Vec<ScanInput<'_>> = cycle
            .scans
            .iter()
            .map(|(_, (scan, mount, pose))| ScanInput {
                scan,
                mount_in_base: *mount,
                robot_pose: *pose,
            })
            .collect();
        let (people, people_stamp) = self.people.clone();
        // The costmap and distance field do not depend on the previous trajectory (only `I_s`
        // does, and the write stage redraws it with the right one).
        let maps_out = match swan_local_maps::update(
            &p.maps,
            &mut self.maps,
            &LocalMapsInput {
                stamp,
                robot_pose: pose,
                scans: &scans,
                people: &people,
                previous_trajectory: None,
            },
        ) {
            Ok(o) => o,
            Err(e) => {
                self.reject("/local_costmap", e);
                return Ok(());
            }
        };
        let costmap = Arc::new(maps_out.costmap.clone());
        let field = maps_out.distance_field.clone();
        emit(output(
            "/local_costmap",
            t,
            &convert::grid_to_msg(stamp, &costmap),
        )?)?;
        emit(Item::Observation {
            t,
            stamp,
            pose,
            costmap: costmap.clone(),
            people: people.clone(),
        })?;
        let goal = match &self.pending_goal {
            Some((_, frame, gpose)) => {
                let in_odom = if frame == odom_frame {
                    Ok(*gpose)
                } else {
                    self.tf
                        .lookup(odom_frame, frame, stamp)
                        .map(|tr| tr.compose(gpose))
                };
                match in_odom {
                    Ok(g) => {
                        self.pending_goal = None;
                        Some(Goal::stop_at(g.position()))
                    }
                    Err(_) => None, // map->odom not known yet: retried next cycle
                }
            }
            None => None,
        };
        let Some(robot) = self.odom.robot_state() else {
            return Ok(());
        };
        emit(Item::Plan(Box::new(PlanInput {
            t,
            stamp,
            robot,
            goal,
            people,
            people_stamp,
            field,
            costmap,
        })))
    }

    fn step(
        &mut self,
        m: Message,
        emit: &mut dyn FnMut(Item) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let p = self.p;
        let odom_frame = &p.leg.odom_frame_id;
        let topic = m.topic().to_owned();
        match topic.as_str() {
            "/tf_static" | "/tf" => {
                let is_static = topic == "/tf_static";
                match m.decode::<swan_msgs::tf2_msgs::TFMessage>() {
                    Ok(msg) => {
                        for t in &msg.transforms {
                            match convert::transform_from_msg(t) {
                                Ok((parent, child, pose)) => {
                                    let stamp = convert::time_from_msg(&t.header.stamp);
                                    if is_static {
                                        self.leg.set_lidar_mount(&child, pose);
                                        self.mounts.insert(child.clone(), pose);
                                    }
                                    if let Err(e) =
                                        self.tf.insert(&parent, &child, stamp, pose, is_static)
                                    {
                                        self.reject(&topic, e);
                                    }
                                }
                                Err(e) => self.reject(&topic, e),
                            }
                        }
                    }
                    Err(e) => self.reject(&topic, e),
                }
                emit(Item::Input(m))
            }
            "/odom" => {
                match m
                    .decode::<swan_msgs::nav_msgs::Odometry>()
                    .map_err(anyhow::Error::from)
                    .and_then(|msg| Ok(convert::odometry_from_msg(&msg)?))
                {
                    Ok(r) => {
                        self.leg.push_odometry(&p.leg, r.stamp, r.pose);
                        let (s, c) = r.pose.yaw_rad.sin_cos();
                        let v = DVec2::new(
                            c * r.velocity_mps.x - s * r.velocity_mps.y,
                            s * r.velocity_mps.x + c * r.velocity_mps.y,
                        );
                        self.odom.push(r.stamp, r.pose, v);
                    }
                    Err(e) => self.reject("/odom", e),
                }
                emit(Item::Input(m))
            }
            "/st_planner/weights" => {
                let t = m.log_time;
                let weights = m
                    .decode::<swan_msgs::swan_msgs::PlannerWeights>()
                    .map_err(anyhow::Error::from)
                    .and_then(|w| Ok(convert::weights_from_msg(&w)?));
                emit(Item::Input(m))?;
                match weights {
                    Ok((weights, source, stamp)) => emit(Item::Weights {
                        t,
                        weights,
                        source,
                        stamp,
                    }),
                    Err(e) => {
                        self.reject("/st_planner/weights", e);
                        Ok(())
                    }
                }
            }
            "/goal_pose" => {
                match m
                    .decode::<swan_msgs::geometry_msgs::PoseStamped>()
                    .map_err(anyhow::Error::from)
                    .and_then(|g| Ok(convert::pose_stamped_from_msg(&g)?))
                {
                    Ok(g) => self.pending_goal = Some(g),
                    Err(e) => self.reject("/goal_pose", e),
                }
                emit(Item::Input(m))
            }
            "/scan_front" | "/scan_rear" => {
                let scan = m
                    .decode::<swan_msgs::sensor_msgs::LaserScan>()
                    .map_err(anyhow::Error::from)
                    .and_then(|s| Ok(convert::scan_from_msg(&s)?));
                let t = m.log_time;
                emit(Item::Input(m))?;
                let scan = match scan {
                    Ok(s) => s,
                    Err(e) => {
                        self.reject(&topic, e);
                        return Ok(());
                    }
                };
                let stamp = scan.stamp;
                let tracked =
                    swan_leg_tracker::update(&p.leg, &mut self.leg, std::slice::from_ref(&scan));
                let people = Arc::new(tracked.people);
                emit(output(
                    "/people",
                    t,
                    &convert::people_to_msg(tracked.stamp, odom_frame, &people),
                )?)?;
                self.people = (people, tracked.stamp);
                let (Some(mount), Some(pose)) = (
                    self.mounts.get(&scan.frame_id).copied(),
                    self.odom.at(stamp),
                ) else {
                    self.reject(
                        &topic,
                        format!("no mount for {} or no odometry yet", scan.frame_id),
                    );
                    return Ok(());
                };
                let lidar = usize::from(topic == "/scan_rear");
                for cycle in self.cycles.add(lidar, stamp, (scan, mount, pose)) {
                    self.update_cycle(t, cycle, emit)?;
                }
                Ok(())
            }
            _ => emit(Item::Input(m)),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 2: plan

struct Plan<'p> {
    p: &'p Params,
    planner: PlannerState,
    weights: WeightsTracker,
    /// Weights to hand the core on its next cycle (new ones, or the fallback).
    pending_weights: Option<PlannerWeights>,
}

impl Plan<'_> {
    fn step(
        &mut self,
        item: Item,
        emit: &mut dyn FnMut(Item) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let c = match item {
            Item::Plan(c) => c,
            Item::Weights {
                t,
                weights,
                source,
                stamp,
            } => {
                if let Ok(Some(w)) = self.weights.on_message(t, Ok((weights, source, stamp))) {
                    self.pending_weights = Some(w);
                }
                return Ok(());
            }
            other => return emit(other),
        };
        if let Some(w) = self.weights.check_timeout(c.stamp) {
            self.pending_weights = Some(w);
        }
        let odom_frame = &self.p.leg.odom_frame_id;
        let planned = Planner::update(
            &self.p.planner,
            &mut self.planner,
            PlannerInput {
                now: c.stamp,
                robot: c.robot,
                goal: c.goal,
                people: &c.people,
                people_stamp: c.people_stamp,
                field: &c.field,
                costmap: Some(&c.costmap),
                weights: self.pending_weights.take(),
            },
        );
        let s = &planned.status;
        if matches!(s.source, PlanSource::Optimised | PlanSource::Braking)
            && let Some(traj) = &planned.trajectory
        {
            emit(output(
                "/st_planner/trajectory",
                c.t,
                &convert::trajectory_to_msg(c.stamp, odom_frame, traj),
            )?)?;
        }
        let message = match &s.failure {
            Some(f) => format!("{}: {f}", s.source.as_str()),
            None => s.source.as_str().to_owned(),
        };
        let status = swan_msgs::swan_msgs::PlannerStatus {
            header: convert::header(c.stamp, odom_frame),
            success: s.success,
            replan_reason: convert::replan_reason_code(s.replan_reason),
            message,
            iterations: u32::try_from(s.iterations).unwrap_or(u32::MAX),
            // Wall time would make the output depend on the machine.
            solve_time_s: 0.0,
            j_control: s.terms.jerk,
            j_time: s.terms.time_s,
            j_feasibility: s.terms.feasibility,
            j_yaw_rate: s.terms.yaw_rate,
            j_static: s.terms.static_obstacle,
            j_dynamic: s.terms.dynamic_obstacle,
            total: s.cost,
        };
        emit(output("/st_planner/status", c.t, &status)?)?;
        emit(Item::Trajectory(
            self.planner.trajectory().cloned().map(Box::new),
        ))
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 3: write

struct Write<'p> {
    p: &'p Params,
    writer: BagWriter,
    ids: HashMap<String, TopicId>,
    counts: Counts,
    trajectory: Option<Box<PolyTrajectory>>,
    observation: ObservationMaps,
}

impl Write<'_> {
    fn put(
        &mut self,
        topic: &str,
        spec: fn() -> (String, String),
        t: Time,
        cdr: &[u8],
    ) -> anyhow::Result<()> {
        let id = match self.ids.get(topic) {
            Some(id) => *id,
            None => {
                let (type_name, definition) = spec();
                let id = self.writer.add_topic(TopicSpec {
                    name: topic.to_owned(),
                    type_name,
                    definition,
                    qos: vec![QosProfile::reliable()],
                    type_description_hash: String::new(),
                })?;
                self.ids.insert(topic.to_owned(), id);
                id
            }
        };
        self.writer.write_raw(id, t, t, cdr)?;
        *self.counts.outputs.entry(topic.to_owned()).or_default() += 1;
        let mut h = fnv(self.counts.digest, topic.as_bytes());
        h = fnv(h, &t.nanos.to_le_bytes());
        self.counts.digest = fnv(h, cdr);
        Ok(())
    }

    fn put_msg<M: RosMessage>(&mut self, topic: &str, t: Time, msg: &M) -> anyhow::Result<()> {
        let cdr = swan_msgs::try_encode(msg)?;
        self.put(topic, spec_of::<M>, t, &cdr)
    }

    fn step(&mut self, item: Item) -> anyhow::Result<()> {
        match item {
            Item::Input(m) => {
                let id = match self.ids.get(m.topic()) {
                    Some(id) => *id,
                    None => {
                        let c = &m.connection;
                        let id = self.writer.add_topic(TopicSpec {
                            name: c.topic.clone(),
                            type_name: c.type_name.clone(),
                            definition: c.definition.clone(),
                            qos: c.qos(),
                            type_description_hash: c.type_description_hash.clone(),
                        })?;
                        self.ids.insert(c.topic.clone(), id);
                        id
                    }
                };
                self.writer
                    .write_raw(id, m.log_time, m.publish_time, m.data())?;
                *self.counts.inputs.entry(m.topic().to_owned()).or_default() += 1;
            }
            Item::Output {
                topic,
                spec,
                t,
                cdr,
            } => self.put(topic, spec, t, &cdr)?,
            Item::Observation {
                t,
                stamp,
                pose,
                costmap,
                people,
            } => {
                // Cannot fail here: the only error is a non-finite pose, which the local maps
                // already refused (the scan was rejected before this item was made).
                swan_local_maps::encode_observation_into(
                    &self.p.maps.observation,
                    stamp,
                    pose,
                    &costmap,
                    &people,
                    self.trajectory.as_deref(),
                    &mut self.observation,
                )
                .context("observation maps")?;
                let s = convert::grid_to_msg(stamp, &self.observation.static_map);
                self.put_msg("/weight_policy/static_map", t, &s)?;
                let pm = convert::grid_to_msg(stamp, &self.observation.people_map);
                self.put_msg("/weight_policy/people_map", t, &pm)?;
            }
            Item::Trajectory(tr) => self.trajectory = tr,
            Item::Plan(_) | Item::Weights { .. } => {
                anyhow::bail!("internal: a planner input reached the writer")
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Driver

/// A stage's channel closed because a later stage stopped (its error is the one to report).
#[derive(Debug, thiserror::Error)]
#[error("a later replay stage stopped")]
struct Downstream;

fn sender(tx: &SyncSender<Item>) -> impl FnMut(Item) -> anyhow::Result<()> + '_ {
    move |i| tx.send(i).map_err(|_| anyhow::Error::new(Downstream))
}

fn drain(rx: Receiver<Item>, mut f: impl FnMut(Item) -> anyhow::Result<()>) -> anyhow::Result<()> {
    for i in rx {
        f(i)?;
    }
    Ok(())
}

/// Feeds the bag through the cores, writes inputs and outputs to `out_dir` (which must not
/// exist). Same bag + same params = same output bytes, in either mode.
pub fn run(bag: &Path, out_dir: &Path, p: &Params, mode: Mode) -> anyhow::Result<Counts> {
    let mut reader = BagReader::open(bag).with_context(|| format!("opening {}", bag.display()))?;
    let report = reader.report();
    if !report.is_clean() {
        eprintln!("{}: {report}", bag.display());
    }
    let writer = BagWriter::create(
        out_dir,
        WriterOptions {
            sync_chunks: false,
            ..WriterOptions::default()
        },
    )
    .with_context(|| format!("creating {}", out_dir.display()))?;
    let mut sense = Sense::new(p)?;
    let mut plan = Plan {
        p,
        planner: PlannerState::from_params(&p.planner),
        weights: WeightsTracker::new(WEIGHTS_TIMEOUT_S, p.planner.default_weights),
        pending_weights: None,
    };
    let mut write = Write {
        p,
        writer,
        ids: HashMap::new(),
        counts: Counts::default(),
        trajectory: None,
        observation: ObservationMaps::new(&p.maps.frame_id),
    };
    let filter = Filter::all().topics(INPUTS.iter().copied());
    let mut msgs = reader.messages(&filter);
    match mode {
        Mode::Sequential => {
            let mut to_write = |i: Item| write.step(i);
            let mut to_plan = |i: Item| plan.step(i, &mut to_write);
            for m in msgs.by_ref() {
                sense.step(m, &mut to_plan)?;
            }
        }
        Mode::Pipelined => {
            let (plan_tx, plan_rx) = sync_channel::<Item>(QUEUE);
            let (write_tx, write_rx) = sync_channel::<Item>(QUEUE);
            let (sensed, planned, written) = std::thread::scope(|s| {
                let plan = &mut plan;
                let write = &mut write;
                let planner = std::thread::Builder::new()
                    .name("replay-plan".into())
                    .spawn_scoped(s, move || {
                        let mut out = sender(&write_tx);
                        drain(plan_rx, |i| plan.step(i, &mut out))
                    });
                let writer = std::thread::Builder::new()
                    .name("replay-write".into())
                    .spawn_scoped(s, move || drain(write_rx, |i| write.step(i)));
                let sensed = (|| {
                    let mut out = sender(&plan_tx);
                    for m in msgs.by_ref() {
                        sense.step(m, &mut out)?;
                    }
                    Ok(())
                })();
                drop(plan_tx); // end of input: the stages finish and return
                let join = |h: std::io::Result<std::thread::ScopedJoinHandle<'_, _>>| {
                    h.context("starting a replay thread")?
                        .join()
                        .map_err(|_| anyhow::anyhow!("a replay thread panicked"))?
                };
                (sensed, join(planner), join(writer))
            });
            // The first stage (in stream order) that failed for its own reason.
            for r in [written, planned, sensed] {
                if let Err(e) = r
                    && !e.is::<Downstream>()
                {
                    return Err(e);
                }
            }
        }
    }
    let report = msgs.report();
    if !report.is_clean() {
        eprintln!("while reading: {report}");
    }
    drop(msgs);
    write.writer.close()?;
    let mut counts = write.counts;
    counts.rejected = sense.rejected;
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_msgs::swan_msgs::{PlannerStatus, PlannerWeights as WeightsMsg};

    fn sample() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bags/test3_indoor")
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("swan-replay-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("scratch dir");
        d
    }

    /// The sample bag with `/st_planner/weights` added at 1 Hz from the first message's log
    /// time until `until_s` after it, as a policy would have published them.
    fn with_weights(dir: &Path, w: PlannerWeights, until_s: f64) -> PathBuf {
        let out = dir.join("input");
        let mut r = BagReader::open(sample()).expect("sample bag");
        let msgs: Vec<Message> = r.messages(&Filter::all()).collect();
        let t0 = msgs[0].log_time;
        let mut wr = BagWriter::create(&out, WriterOptions::default()).expect("writer");
        let mut ids = HashMap::new();
        let mut next_s = 0.0;
        for m in &msgs {
            while next_s <= until_s && t0 + next_s <= m.log_time {
                let t = t0 + next_s;
                let msg = convert::weights_to_msg(&w, WeightSource::Policy, t, "", "test");
                wr.write::<WeightsMsg>("/st_planner/weights", &[], t, &msg)
                    .expect("write weights");
                next_s += 1.0;
            }
            let c = &m.connection;
            let id = *ids.entry(c.topic.clone()).or_insert_with(|| {
                wr.add_topic(TopicSpec {
                    name: c.topic.clone(),
                    type_name: c.type_name.clone(),
                    definition: c.definition.clone(),
                    qos: c.qos(),
                    type_description_hash: c.type_description_hash.clone(),
                })
                .expect("topic")
            });
            wr.write_raw(id, m.log_time, m.publish_time, m.data())
                .expect("write");
        }
        wr.close().expect("close");
        out
    }

    /// The replay's trajectories (CDR) and its status messages' (stamp, replan reason), with
    /// the time of the bag's first message.
    fn replay(bag: &Path, out: &Path) -> (Vec<Vec<u8>>, Vec<(f64, u8)>) {
        let counts = run(bag, out, &Params::default(), Mode::Sequential).expect("replay");
        assert!(counts.rejected.is_empty(), "{:?}", counts.rejected);
        let mut r = BagReader::open(out).expect("output");
        let msgs: Vec<Message> = r.messages(&Filter::all()).collect();
        let t0 = msgs[0].log_time;
        let trajectories = msgs
            .iter()
            .filter(|m| m.topic() == "/st_planner/trajectory")
            .map(|m| m.data().to_vec())
            .collect();
        let statuses = msgs
            .iter()
            .filter(|m| m.topic() == "/st_planner/status")
            .map(|m| {
                let s: PlannerStatus = m.decode().expect("status");
                (
                    convert::time_from_msg(&s.header.stamp).secs_since(t0),
                    s.replan_reason,
                )
            })
            .collect();
        (trajectories, statuses)
    }

    #[test]
    fn a_replay_plans_on_the_recorded_weights_and_falls_back_when_they_stop() {
        let dir = scratch("weights");
        let (plain, _) = replay(&sample(), &dir.join("plain"));
        assert!(!plain.is_empty());

        // The defaults, received: the same plans as with none.
        let defaults = Params::default().planner.default_weights;
        let bag = with_weights(&dir.join("d"), defaults, 100.0);
        let (same, statuses) = replay(&bag, &dir.join("same"));
        assert_eq!(
            same, plain,
            "the default weights received changed the plans"
        );
        assert!(
            !statuses
                .iter()
                .any(|(_, r)| *r == PlannerStatus::NEW_WEIGHTS)
        );

        // Other weights for the first 4 s: a replan on them, plans that differ, and the
        // fallback to the defaults 2 s after the last (at 4 s), which replans again.
        let other = PlannerWeights {
            w_time: 8.0,
            w_dynamic: 0.2,
            ..defaults
        };
        let bag = with_weights(&dir.join("o"), other, 4.0);
        let (changed, statuses) = replay(&bag, &dir.join("other"));
        assert_ne!(changed, plain, "the recorded weights were not planned on");
        let new_weights: Vec<f64> = statuses
            .iter()
            .filter(|(_, r)| *r == PlannerStatus::NEW_WEIGHTS)
            .map(|(t, _)| *t)
            .collect();
        // The first weights come before the goal, so the first plan is made on them; the
        // only new-weights replan is the fallback, 2 s after the last weights (at 4 s).
        assert!(
            matches!(new_weights.as_slice(), [t] if (5.95..6.3).contains(t)),
            "expected one fallback replan 2 s after the last weights: {new_weights:?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

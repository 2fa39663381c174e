//! `swan bag replay`: a bag's inputs through the stack's nodes in process, their outputs written
//! to a new bag beside the inputs. No DDS, no clock: time is the bag's log time.
//!
//! The nodes are the in-process graph of `swan_stack::graph` (the very node objects the DDS
//! binaries run: leg tracker, local maps, planner; no tracker, since the robot's motion is
//! recorded), fed in log-time order with what the bag recorded: scans, odometry, `/tf` and
//! `/tf_static`, the goal and the global path, and the weights the robot's policy published.
//! Each node's timer runs on log time (the planner at its `rate_hz`, and at once on new
//! weights), as it would under `use_sim_time` with the bag's `/clock`.
//!
//! Reading and the nodes run on the calling thread; encoding and writing the output bag on a
//! second one ([`Mode::Pipelined`], the default). Items reach the writer in the order the
//! nodes made them, so the output bytes do not depend on the mode; [`Mode::Sequential`] does
//! everything on one thread and the tests compare the two.

use anyhow::Context as _;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use swan_bag::{
    BagReader, BagWriter, Filter, Message, QosProfile, TopicId, TopicSpec, WriterOptions,
};
use swan_common::{DVec2, Time};
use swan_msgs::RosMessage;
use swan_msgs::convert;
use swan_stack::graph::{Graph, GraphConfig, Published};
use swan_stack::{Controller, Navigation, Perception, StackParams};

/// Bag topics the replay reads.
pub const INPUTS: &[&str] = &[
    "/scan_front",
    "/scan_rear",
    "/odom",
    "/tf",
    "/tf_static",
    "/goal_pose",
    "/plan",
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

/// Items the nodes may run ahead of the writer: about 15 scan cycles (each about a dozen
/// items), enough to ride out the planner's slow cycles, little enough to bound memory.
const QUEUE: usize = 256;

/// How the replay runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// All on the calling thread.
    Sequential,
    /// Encoding and writing on a thread of their own (same output).
    Pipelined,
}

/// What a replay read and wrote.
#[derive(Default, Debug, Clone, PartialEq)]
pub struct Counts {
    pub inputs: BTreeMap<String, u64>,
    pub outputs: BTreeMap<String, u64>,
    /// Input messages that could not be decoded or converted, by topic.
    pub rejected: BTreeMap<String, u64>,
    /// FNV-1a 64 over every output message (topic, log time, CDR bytes) in order.
    pub digest: u64,
}

/// The params of the nodes for a replay: `files` in the ROS 2 layout, each node's section
/// (what the nodes read on the robot), every other key at its default.
pub fn load_params(files: &[PathBuf]) -> anyhow::Result<StackParams> {
    Ok(StackParams::load(files)?)
}

/// One unit of work for the writer.
enum Item {
    /// An input message, copied to the output bag as read.
    Input(Message),
    /// A node's output at log time `t`.
    Output { t: Time, published: Box<Published> },
}

fn fnv(mut h: u64, bytes: &[u8]) -> u64 {
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

// ---------------------------------------------------------------------------------------------
// The nodes

struct Nodes {
    graph: Graph,
    rejected: BTreeMap<String, u64>,
    last_t: Option<Time>,
}

impl Nodes {
    fn reject(&mut self, topic: &str, why: impl std::fmt::Display) {
        let n = self.rejected.entry(topic.to_owned()).or_default();
        *n += 1;
        if *n <= 5 {
            log::warn!("{topic}: {why} (left out)");
        }
    }

    /// The nodes' timers at their own times up to `t` (the policy's timer is the recorded
    /// policy's: its weights are in the bag).
    fn timers_until(&mut self, t: Time, published: &mut Vec<(Time, Published)>) {
        while let Some(d) = self.graph.next_deadline()
            && d <= t
        {
            self.timers_at(d, published);
        }
    }

    fn timers_at(&mut self, t: Time, published: &mut Vec<(Time, Published)>) {
        self.graph.settle(t);
        let _ = self.graph.begin_timers(t);
        let _ = self.graph.end_timers(t);
        published.extend(self.graph.take_published().into_iter().map(|p| (t, p)));
    }

    /// One input message at its log time, after the timers due before it; what the nodes
    /// published meanwhile, at their times.
    fn step(&mut self, m: &Message) -> Vec<(Time, Published)> {
        let t = m.log_time;
        let mut published = Vec::new();
        match self.last_t {
            None => self.graph.align_timers(t),
            Some(last) if t < last => self.graph.on_time_jump(t),
            Some(_) => self.timers_until(t, &mut published),
        }
        self.last_t = Some(t);
        self.deliver(m);
        // What the message made (a maps update, people) and the timers due at its very time.
        self.timers_until(t, &mut published);
        self.graph.settle(t);
        published.extend(self.graph.take_published().into_iter().map(|p| (t, p)));
        published
    }

    fn deliver(&mut self, m: &Message) {
        let t = m.log_time;
        let topic = m.topic().to_owned();
        match topic.as_str() {
            "/tf_static" | "/tf" => match m.decode::<swan_msgs::tf2_msgs::TFMessage>() {
                Ok(msg) => {
                    for tr in &msg.transforms {
                        match convert::transform_from_msg(tr) {
                            Ok((parent, child, pose)) => {
                                let stamp = convert::time_from_msg(&tr.header.stamp);
                                let is_static = topic == "/tf_static";
                                if let Err(e) = self
                                    .graph
                                    .on_transform(&parent, &child, stamp, pose, is_static)
                                {
                                    self.reject(&topic, e);
                                }
                            }
                            Err(e) => self.reject(&topic, e),
                        }
                    }
                }
                Err(e) => self.reject(&topic, e),
            },
            "/odom" => match m
                .decode::<swan_msgs::nav_msgs::Odometry>()
                .map_err(anyhow::Error::from)
                .and_then(|msg| Ok(convert::odometry_from_msg(&msg)?))
            {
                Ok(o) => self.graph.on_odom(t, &o),
                Err(e) => self.reject(&topic, e),
            },
            "/scan_front" | "/scan_rear" => match m
                .decode::<swan_msgs::sensor_msgs::LaserScan>()
                .map_err(anyhow::Error::from)
                .and_then(|s| Ok(convert::scan_from_msg(&s)?))
            {
                Ok(scan) => self
                    .graph
                    .on_scan(t, usize::from(topic == "/scan_rear"), &scan),
                Err(e) => self.reject(&topic, e),
            },
            "/goal_pose" => match m
                .decode::<swan_msgs::geometry_msgs::PoseStamped>()
                .map_err(anyhow::Error::from)
                .and_then(|g| Ok(convert::pose_stamped_from_msg(&g)?))
            {
                Ok((_, frame, pose)) => self.graph.on_goal(t, &frame, pose),
                Err(e) => self.reject(&topic, e),
            },
            "/plan" => match m.decode::<swan_msgs::nav_msgs::Path>() {
                Ok(path) => {
                    let frame = if path.header.frame_id.is_empty() {
                        path.poses
                            .first()
                            .map(|p| p.header.frame_id.clone())
                            .unwrap_or_default()
                    } else {
                        path.header.frame_id.clone()
                    };
                    let points = path
                        .poses
                        .iter()
                        .map(|p| DVec2::new(p.pose.position.x, p.pose.position.y))
                        .collect();
                    self.graph.on_plan(t, &frame, points);
                }
                Err(e) => self.reject(&topic, e),
            },
            "/st_planner/weights" => match m
                .decode::<swan_msgs::swan_msgs::PlannerWeights>()
                .map_err(anyhow::Error::from)
                .and_then(|w| Ok(convert::weights_from_msg(&w)?))
            {
                Ok((stamp, command)) => self.graph.on_weights(t, stamp, &command),
                Err(e) => self.reject(&topic, e),
            },
            _ => {}
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The writer

struct Write {
    writer: BagWriter,
    ids: HashMap<String, TopicId>,
    counts: Counts,
    odom_frame: String,
}

impl Write {
    fn put<M: RosMessage>(&mut self, topic: &str, t: Time, msg: &M) -> anyhow::Result<()> {
        let cdr = swan_msgs::try_encode(msg)?;
        let id = match self.ids.get(topic) {
            Some(id) => *id,
            None => {
                let id = self.writer.add_topic(TopicSpec {
                    name: topic.to_owned(),
                    type_name: M::type_name(),
                    definition: M::definition(),
                    qos: vec![QosProfile::reliable()],
                    type_description_hash: String::new(),
                })?;
                self.ids.insert(topic.to_owned(), id);
                id
            }
        };
        self.writer.write_raw(id, t, t, &cdr)?;
        *self.counts.outputs.entry(topic.to_owned()).or_default() += 1;
        let mut h = fnv(self.counts.digest, topic.as_bytes());
        h = fnv(h, &t.nanos.to_le_bytes());
        self.counts.digest = fnv(h, &cdr);
        Ok(())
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
            Item::Output { t, published } => match *published {
                Published::People(p) => self.put(
                    "/people",
                    t,
                    &convert::people_to_msg(p.stamp, &p.frame_id, &p.people),
                )?,
                Published::Maps(m) => {
                    self.put(
                        "/local_costmap",
                        t,
                        &convert::grid_to_msg(m.stamp, &m.costmap),
                    )?;
                    self.put(
                        "/weight_policy/static_map",
                        t,
                        &convert::grid_to_msg(m.stamp, &m.static_map),
                    )?;
                    self.put(
                        "/weight_policy/people_map",
                        t,
                        &convert::grid_to_msg(m.stamp, &m.people_map),
                    )?;
                }
                Published::Trajectory(tr) => {
                    let msg = convert::trajectory_to_msg(t, &self.odom_frame, &tr);
                    self.put("/st_planner/trajectory", t, &msg)?;
                }
                Published::Status(s) => {
                    let msg = crate::edge::status_to_msg(&s, &self.odom_frame);
                    self.put("/st_planner/status", t, &msg)?;
                }
            },
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Driver

/// The writer stopped (its error is the one to report).
#[derive(Debug, thiserror::Error)]
#[error("the replay's writer stopped")]
struct Downstream;

/// Feeds the bag through the nodes, writes inputs and outputs to `out_dir` (which must not
/// exist). Same bag + same params = same output bytes, in either mode.
pub fn run(bag: &Path, out_dir: &Path, p: &StackParams, mode: Mode) -> anyhow::Result<Counts> {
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
    let config = GraphConfig {
        perception: Perception::LegTracker,
        navigation: Navigation::Goal,
        controller: Controller::Planner,
        tracker: false,
        record_published: true,
    };
    let graph = Graph::new(Arc::new(p.clone()), &config, None)?;
    let mut nodes = Nodes {
        graph,
        rejected: BTreeMap::new(),
        last_t: None,
    };
    let mut write = Write {
        writer,
        ids: HashMap::new(),
        counts: Counts::default(),
        odom_frame: p.st_planner.odom_frame.clone(),
    };
    let filter = Filter::all().topics(INPUTS.iter().copied());
    let mut msgs = reader.messages(&filter);
    // In log-time order: what the timers made before the message, the message, what it made.
    let mut feed = |m: Message, out: &mut dyn FnMut(Item) -> anyhow::Result<()>| {
        let published = nodes.step(&m);
        let t_in = m.log_time;
        let (before, after): (Vec<_>, Vec<_>) = published.into_iter().partition(|(t, _)| *t < t_in);
        let output = |(t, p): (Time, Published)| Item::Output {
            t,
            published: Box::new(p),
        };
        for item in before.into_iter().map(output) {
            out(item)?;
        }
        out(Item::Input(m))?;
        for item in after.into_iter().map(output) {
            out(item)?;
        }
        anyhow::Ok(())
    };
    match mode {
        Mode::Sequential => {
            let mut out = |i: Item| write.step(i);
            for m in msgs.by_ref() {
                feed(m, &mut out)?;
            }
        }
        Mode::Pipelined => {
            let (tx, rx): (SyncSender<Item>, Receiver<Item>) = sync_channel(QUEUE);
            let (fed, written) = std::thread::scope(|s| {
                let write = &mut write;
                let writer = std::thread::Builder::new()
                    .name("replay-write".into())
                    .spawn_scoped(s, move || {
                        for i in rx {
                            write.step(i)?;
                        }
                        anyhow::Ok(())
                    });
                let fed = (|| {
                    let mut out = |i: Item| tx.send(i).map_err(|_| anyhow::Error::new(Downstream));
                    for m in msgs.by_ref() {
                        feed(m, &mut out)?;
                    }
                    anyhow::Ok(())
                })();
                drop(tx); // end of input: the writer finishes
                let written = writer
                    .context("starting the replay's writer thread")
                    .and_then(|h| {
                        h.join()
                            .map_err(|_| anyhow::anyhow!("the replay's writer thread panicked"))?
                    });
                (fed, written)
            });
            written?;
            if let Err(e) = fed
                && !e.is::<Downstream>()
            {
                return Err(e);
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
    counts.rejected = nodes.rejected;
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::{PlannerWeights, WeightsCommand};
    use swan_msgs::swan_msgs::{PlannerStatus, PlannerWeights as WeightsMsg};

    fn sample() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bags/test3_indoor")
    }

    fn params() -> StackParams {
        let dir = swan_stack::params::find_params_dir(None).expect("params");
        load_params(&StackParams::sim_files(&dir, &[])).expect("the shipped params")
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
                let msg = convert::weights_to_msg(t, "", &WeightsCommand::Policy(w), "");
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

    /// A status message's stamp (s since the bag's first message), replan reason and weights
    /// source.
    type Status = (f64, u8, u8);

    /// The replay's trajectories (CDR) and its status messages.
    fn replay(bag: &Path, out: &Path) -> (Vec<Vec<u8>>, Vec<Status>) {
        let counts = run(bag, out, &params(), Mode::Sequential).expect("replay");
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
                    s.weights_source,
                )
            })
            .collect();
        (trajectories, statuses)
    }

    #[test]
    fn a_replay_plans_on_the_recorded_weights_and_falls_back_when_they_stop() {
        let dir = scratch("weights");
        let (plain, statuses) = replay(&sample(), &dir.join("plain"));
        assert!(!plain.is_empty());
        assert!(
            statuses
                .iter()
                .all(|(_, _, w)| *w == PlannerStatus::WEIGHTS_DEFAULT),
            "no weights in the sample bag: the defaults throughout"
        );

        // The defaults, received: the same plans as with none.
        let defaults = params().st_planner.planner.default_weights;
        let bag = with_weights(&dir.join("d"), defaults, 100.0);
        let (same, statuses) = replay(&bag, &dir.join("same"));
        assert_eq!(
            same, plain,
            "the default weights received changed the plans"
        );
        assert!(
            !statuses
                .iter()
                .any(|(_, r, _)| *r == PlannerStatus::NEW_WEIGHTS)
        );

        // Other weights for the first 4 s: plans that differ, the policy's weights in force,
        // and the timeout back to the defaults 2 s after the last (at 4 s), which replans.
        let other = PlannerWeights {
            w_time: 8.0,
            w_dynamic: 0.2,
            ..defaults
        };
        let bag = with_weights(&dir.join("o"), other, 4.0);
        let (changed, statuses) = replay(&bag, &dir.join("other"));
        assert_ne!(changed, plain, "the recorded weights were not planned on");
        assert!(
            statuses
                .iter()
                .any(|(t, _, w)| *t < 4.0 && *w == PlannerStatus::WEIGHTS_POLICY),
            "{statuses:?}"
        );
        let back: Vec<f64> = statuses
            .iter()
            .filter(|(_, r, w)| {
                *r == PlannerStatus::NEW_WEIGHTS && *w == PlannerStatus::WEIGHTS_TIMEOUT
            })
            .map(|(t, _, _)| *t)
            .collect();
        assert!(
            matches!(back.as_slice(), [t] if (5.95..6.3).contains(t)),
            "expected one timeout replan 2 s after the last weights: {back:?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn both_modes_write_the_same_bytes() {
        let dir = scratch("modes");
        let p = params();
        let a = run(&sample(), &dir.join("seq"), &p, Mode::Sequential).expect("sequential");
        let b = run(&sample(), &dir.join("pipe"), &p, Mode::Pipelined).expect("pipelined");
        assert_eq!(a, b);
        assert!(a.outputs.get("/st_planner/status").is_some_and(|n| *n > 0));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

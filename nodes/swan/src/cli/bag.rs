//! `swan bag` (also `swan-bag`): rosbag2 (MCAP) bags over DDS, and the in-process replay
//! through the stack's nodes. It takes what `ros2 bag` users type (`record -o DIR /topic ...`,
//! `-a`, `play BAG -r 2 -l`, `info BAG`) besides its own flags.
//!
//! ```text
//! swan bag record [-o DIR] [TOPIC[:TYPE]...|--topics T[:TYPE]...|-a] [--max-bag-size BYTES]
//!                 [--max-bag-duration S] [--compression zstd|none] [-s mcap]
//! swan bag play BAG [-r RATE] [--start-offset S] [--duration S] [--topics T...]
//!               [--remap FROM:=TO ...] [-l] [--clock] [--fast]
//! swan bag info BAG
//! swan bag replay BAG -o OUT [--params FILE...] [--params-dir DIR] [--sequential]
//! ```
//! ROS arguments go after `--ros-args` as for every node (`-p use_sim_time:=true`). See
//! `docs/nodes/bag.md`.

use crate::replay as bag_replay;
use anyhow::{Context as _, bail};
use futures::future::BoxFuture;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use swan_bag::qos::{Durability, Reliability};
use swan_bag::{
    BagReader, BagWriter, ChunkCompression, Filter, QosProfile, TopicId, TopicSpec, WriterOptions,
};
use swan_common::Time;
use swan_common::params::{NodeParams, Violation};
use swan_msgs::RosMessage;
use swan_msgs::convert;
use swan_ros::{Node, Qos};

/// How long `play --wait-for-subscribers` waits for every played topic to be subscribed.
const WAIT_FOR_SUBSCRIBERS: Duration = Duration::from_secs(60);

const USAGE: &str = "usage:
  swan bag record [-o DIR] [TOPIC[:TYPE]... | --topics T[:TYPE]... | -a] [--max-bag-size BYTES] [--max-bag-duration S] [--compression zstd|none] [-s mcap]
  swan bag play BAG [-r RATE] [--start-offset S] [--duration S] [--topics T...] [--remap FROM:=TO ...] [-l] [--clock] [--fast] [--delay S] [--wait-for-subscribers]
  swan bag info BAG
  swan bag replay BAG -o OUT [--params FILE...] [--params-dir DIR] [--sequential]

  record   subscribes the topics (the stack's by default, -a/--all) and writes a rosbag2 MCAP
           bag; a topic that is not the stack's needs its type (TOPIC:pkg/msg/Type)
  play     publishes a bag's messages at their pace (-r RATE, --fast), with /clock (--clock)
  info     what a bag holds (topics, types, counts, span)
  replay   the bag's inputs through the stack's nodes in process (leg tracker, local maps,
           planner on the recorded weights), outputs beside the inputs in a new bag; params
           from the params folder's files as `swan sim` runs (--params on top)";

const ABOUT: &str = "rosbag2 (MCAP) bags: record, play, info, and replay through the stack's \
nodes (run `swan bag --help` for the commands)";

/// The node's own params (the commands take options on the command line).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct BagParams {}

impl NodeParams for BagParams {
    fn validate(&self) -> Result<(), Violation> {
        Ok(())
    }
}

/// QoS a recorder subscribes with, matching what the topic's publisher offers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Best effort, volatile: scans, `/clock`.
    Sensor,
    /// Reliable, volatile (also matches transient-local publishers).
    Reliable,
    /// Reliable, transient local, with the publisher's depth: late joiners get the history.
    Latched(usize),
}

impl Kind {
    /// The subscription QoS: deep queues so that bursts are not dropped before the writer.
    fn reader(self) -> Qos {
        match self {
            Kind::Sensor => Qos::sensor_data().with_depth(1000),
            Kind::Reliable => Qos::reliable().with_depth(1000),
            Kind::Latched(d) => Qos::latched().with_depth(d.max(1)),
        }
    }

    /// What the bag records as the publisher's offered profile.
    fn offered(self) -> QosProfile {
        match self {
            Kind::Sensor => QosProfile::sensor_data(),
            Kind::Reliable => QosProfile::reliable(),
            Kind::Latched(d) => {
                QosProfile::keep_last(d as u64, Reliability::Reliable, Durability::TransientLocal)
            }
        }
    }

    /// The publisher QoS for a bag topic's first offered profile.
    fn from_offered(q: Option<&QosProfile>) -> Kind {
        match q {
            Some(q) if q.durability == Durability::TransientLocal => {
                Kind::Latched(q.depth.clamp(1, 1000) as usize)
            }
            Some(q) if q.reliability == Reliability::BestEffort => Kind::Sensor,
            _ => Kind::Reliable,
        }
    }

    fn writer(self) -> Qos {
        match self {
            Kind::Sensor => Qos::sensor_data(),
            Kind::Reliable => Qos::reliable().with_depth(100),
            Kind::Latched(d) => Qos::latched().with_depth(d),
        }
    }
}

/// The stack's topics: name, type, QoS of their publishers.
const STACK_TOPICS: &[(&str, &str, Kind)] = &[
    ("/clock", "rosgraph_msgs/Clock", Kind::Sensor),
    ("/scan_front", "sensor_msgs/LaserScan", Kind::Sensor),
    ("/scan_rear", "sensor_msgs/LaserScan", Kind::Sensor),
    ("/odom", "nav_msgs/Odometry", Kind::Reliable),
    ("/tf", "tf2_msgs/TFMessage", Kind::Reliable),
    ("/tf_static", "tf2_msgs/TFMessage", Kind::Latched(1)),
    ("/sim/people", "people_msgs/People", Kind::Reliable),
    ("/people", "people_msgs/People", Kind::Reliable),
    ("/goal_pose", "geometry_msgs/PoseStamped", Kind::Latched(1)),
    ("/plan", "nav_msgs/Path", Kind::Reliable),
    ("/sim/events", "swan_msgs/EpisodeEvent", Kind::Latched(100)),
    ("/local_costmap", "nav_msgs/OccupancyGrid", Kind::Reliable),
    (
        "/weight_policy/static_map",
        "nav_msgs/OccupancyGrid",
        Kind::Reliable,
    ),
    (
        "/weight_policy/people_map",
        "nav_msgs/OccupancyGrid",
        Kind::Reliable,
    ),
    (
        "/st_planner/weights",
        "swan_msgs/PlannerWeights",
        Kind::Reliable,
    ),
    (
        "/st_planner/trajectory",
        "swan_msgs/PolyTrajectory",
        Kind::Reliable,
    ),
    (
        "/st_planner/status",
        "swan_msgs/PlannerStatus",
        Kind::Reliable,
    ),
    ("/cmd_vel", "geometry_msgs/Twist", Kind::Reliable),
];

/// `pkg/msg/Type` or `pkg/Type` to `pkg/Type`.
fn short_type(name: &str) -> String {
    name.replace("/msg/", "/")
}

// ---------------------------------------------------------------------------------------------
// Type dispatch

/// One received message for the writer thread.
struct Sample {
    topic: usize,
    log_time: Time,
    publish_time: Time,
    cdr: Vec<u8>,
}

/// A publisher of one bag topic, fed CDR bytes (decoded here, then published typed).
trait RawPublisher: Send + Sync {
    fn publish<'a>(&'a self, cdr: &'a [u8]) -> BoxFuture<'a, anyhow::Result<()>>;
    fn subscription_count(&self) -> usize;
}

struct TypedPublisher<M: RosMessage>(swan_ros::Publisher<M>);

impl<M: RosMessage + Send + Sync + 'static> RawPublisher for TypedPublisher<M> {
    fn publish<'a>(&'a self, cdr: &'a [u8]) -> BoxFuture<'a, anyhow::Result<()>> {
        Box::pin(async move {
            let msg: M = swan_msgs::decode(cdr)
                .map_err(|e| anyhow::anyhow!("undecodable {}: {e}", M::type_name()))?;
            self.0.publish(msg).await?;
            Ok(())
        })
    }

    fn subscription_count(&self) -> usize {
        self.0.subscription_count()
    }
}

macro_rules! known_types {
    ($($ty:ty => $name:literal,)*) => {
        const KNOWN: &[&str] = &[$($name),*];

        /// `ros2msg` definition of a known type (`pkg/Type`).
        fn definition_of(name: &str) -> Option<(String, String)> {
            match name {
                $($name => Some((<$ty>::type_name(), <$ty>::definition())),)*
                _ => None,
            }
        }

        fn spawn_recorder(
            name: &str, node: &Node, topic: &str, kind: Kind, index: usize,
            tx: mpsc::Sender<Sample>,
        ) -> anyhow::Result<tokio::task::JoinHandle<u64>> {
            match name {
                $($name => record_topic::<$ty>(node, topic, kind, index, tx),)*
                other => bail!("unknown type `{other}`; known: {}", KNOWN.join(", ")),
            }
        }

        fn make_publisher(
            name: &str, node: &Node, topic: &str, kind: Kind,
        ) -> anyhow::Result<Option<Box<dyn RawPublisher>>> {
            Ok(match name {
                $($name => Some(Box::new(TypedPublisher(node.publisher::<$ty>(topic, kind.writer())?))),)*
                _ => None,
            })
        }
    };
}

// The one list of types known by name, shared with the other tools.
swan_ros::for_known_types!(known_types);

// ---------------------------------------------------------------------------------------------
// Small option parsing helpers

fn number(opt: &str, v: &str, min: f64) -> anyhow::Result<f64> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x >= min)
        .with_context(|| format!("{opt} `{v}`: allowed a number >= {min}"))
}

/// Takes the values after a multi-valued option, up to the next `-...`.
fn values<'a>(it: &mut std::iter::Peekable<std::slice::Iter<'a, String>>) -> Vec<&'a String> {
    let mut out = Vec::new();
    while let Some(v) = it.peek() {
        if v.starts_with('-') {
            break;
        }
        out.push(*v);
        it.next();
    }
    out
}

// ---------------------------------------------------------------------------------------------
// record

struct RecordOptions {
    dir: PathBuf,
    topics: Vec<(String, String, Kind)>,
    writer: WriterOptions,
}

fn parse_record(args: &[String]) -> anyhow::Result<RecordOptions> {
    let mut dir = None;
    let mut topics: Option<Vec<(String, String, Kind)>> = None;
    let mut writer = WriterOptions::default();
    let mut it = args.iter().peekable();
    while let Some(a) = it.next() {
        let mut value = || {
            it.next()
                .with_context(|| format!("`{a}` needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "-o" | "--output" => dir = Some(PathBuf::from(value()?)),
            "--all" | "-a" => topics = None,
            // The only storage there is (rosbag2's default since Iron).
            "-s" | "--storage" => {
                let v = value()?;
                if v != "mcap" {
                    bail!("-s `{v}`: the storage is mcap (sqlite3 bags are read, not written)");
                }
            }
            "--topics" => {
                let mut chosen = Vec::new();
                for t in values(&mut it) {
                    chosen.push(topic_spec(t)?);
                }
                if chosen.is_empty() {
                    bail!("--topics needs at least one topic\n{USAGE}");
                }
                topics = Some(chosen);
            }
            "--max-bag-size" => {
                let v = value()?;
                let n: u64 = v.parse().ok().filter(|n| *n >= 4096).with_context(|| {
                    format!("--max-bag-size `{v}`: allowed an integer >= 4096 (bytes)")
                })?;
                writer.split_size_bytes = Some(n);
            }
            "--max-bag-duration" => {
                let s = number(a, value()?, 0.001)?;
                writer.split_duration_ns = Some((s * 1e9) as u64);
            }
            "--compression" => {
                writer.compression = match value()?.as_str() {
                    "zstd" => ChunkCompression::Zstd { level: 0 },
                    "none" => ChunkCompression::None,
                    v => bail!("--compression `{v}`: allowed zstd, none"),
                }
            }
            s if s.starts_with('-') => bail!("unknown option `{s}` for record\n{USAGE}"),
            // A topic, as `ros2 bag record /scan /odom` takes them.
            t => topics.get_or_insert_with(Vec::new).push(topic_spec(t)?),
        }
    }
    let dir = dir.unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PathBuf::from(format!("swan_bag_{secs}"))
    });
    let topics = topics.unwrap_or_else(|| {
        STACK_TOPICS
            .iter()
            .map(|(n, t, k)| ((*n).to_owned(), (*t).to_owned(), *k))
            .collect()
    });
    Ok(RecordOptions {
        dir,
        topics,
        writer,
    })
}

/// `T` (a stack topic) or `T:TYPE` (`TYPE` known, reliable volatile QoS).
fn topic_spec(t: &str) -> anyhow::Result<(String, String, Kind)> {
    let (name, ty) = match t.split_once(':') {
        Some((n, ty)) => (n, Some(short_type(ty))),
        None => (t, None),
    };
    let name = if name.starts_with('/') {
        name.to_owned()
    } else {
        format!("/{name}")
    };
    let stack = STACK_TOPICS.iter().find(|(n, _, _)| *n == name);
    match (ty, stack) {
        (Some(ty), _) if !KNOWN.contains(&ty.as_str()) => {
            bail!(
                "topic {name}: unknown type `{ty}`; known: {}",
                KNOWN.join(", ")
            )
        }
        (Some(ty), Some((_, sty, k))) if ty == *sty => Ok((name, ty, *k)),
        (Some(ty), _) => Ok((name, ty, Kind::Reliable)),
        (None, Some((_, ty, k))) => Ok((name, (*ty).to_owned(), *k)),
        (None, None) => {
            bail!("topic {name} is not one of the stack's; give its type as {name}:pkg/msg/Type")
        }
    }
}

fn record_topic<M: RosMessage + Send + Sync + 'static>(
    node: &Node,
    topic: &str,
    kind: Kind,
    index: usize,
    tx: mpsc::Sender<Sample>,
) -> anyhow::Result<tokio::task::JoinHandle<u64>> {
    let sub = node.subscription::<M>(topic, kind.reader())?;
    let clock = node.clock().clone();
    let shutdown = node.shutdown().clone();
    Ok(tokio::spawn(async move {
        let mut count = 0u64;
        let mut errors = 0u64;
        let mut take = |r: Result<swan_ros::Received<M>, swan_ros::RecvError>, count: &mut u64| {
            let now = clock.now();
            match r {
                Ok(r) => match swan_msgs::try_encode(&r.msg) {
                    Ok(cdr) => {
                        *count += 1;
                        let _ = tx.send(Sample {
                            topic: index,
                            log_time: now,
                            publish_time: r.source_time.unwrap_or(now),
                            cdr,
                        });
                    }
                    Err(e) => {
                        errors += 1;
                        log::warn!(
                            "{}: not re-encodable, dropped ({errors} so far): {e}",
                            sub.topic()
                        );
                    }
                },
                Err(e) => {
                    errors += 1;
                    log::warn!("{e} ({errors} so far)");
                }
            }
        };
        loop {
            tokio::select! {
                biased;
                r = sub.recv() => take(r, &mut count),
                _ = shutdown.wait() => {
                    // What DDS already delivered is written too.
                    loop {
                        match sub.try_recv() {
                            Ok(Some(r)) => take(Ok(r), &mut count),
                            Ok(None) => break,
                            Err(e) => take(Err(e), &mut count),
                        }
                    }
                    break;
                }
            }
        }
        count
    }))
}

fn record(ctx: swan_ros::NodeContext, args: &[String]) -> anyhow::Result<()> {
    let o = parse_record(args)?;
    if o.dir.exists() {
        bail!("{}: already exists; choose another -o", o.dir.display());
    }
    let mut writer = BagWriter::create(&o.dir, o.writer.clone())
        .with_context(|| format!("creating {}", o.dir.display()))?;
    let mut ids: Vec<TopicId> = Vec::new();
    for (name, ty, kind) in &o.topics {
        let (type_name, definition) = definition_of(ty).context("known type")?;
        ids.push(writer.add_topic(TopicSpec {
            name: name.clone(),
            type_name,
            definition,
            qos: vec![kind.offered()],
            type_description_hash: String::new(),
        })?);
    }
    let (tx, rx) = mpsc::channel::<Sample>();
    let names: Vec<String> = o.topics.iter().map(|t| t.0.clone()).collect();
    let writer_thread = std::thread::spawn(
        move || -> anyhow::Result<(swan_bag::BagMetadata, Vec<u64>)> {
            let mut counts = vec![0u64; ids.len()];
            let mut last_flush = Instant::now();
            loop {
                match rx.recv_timeout(Duration::from_millis(200)) {
                    Ok(s) => {
                        writer.write_raw(ids[s.topic], s.log_time, s.publish_time, &s.cdr)?;
                        counts[s.topic] += 1;
                    }
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    Err(mpsc::RecvTimeoutError::Disconnected) => break,
                }
                if last_flush.elapsed() >= Duration::from_millis(500) {
                    writer.flush()?;
                    last_flush = Instant::now();
                }
            }
            Ok((writer.close()?, counts))
        },
    );
    let dir = o.dir.clone();
    let topics = o.topics.clone();
    let result = ctx.run(move |node| async move {
        let mut tasks = Vec::new();
        for (i, (name, ty, kind)) in topics.iter().enumerate() {
            tasks.push(spawn_recorder(ty, &node, name, *kind, i, tx.clone())?);
        }
        drop(tx);
        log::info!("recording {} topics to {}", tasks.len(), dir.display());
        node.shutdown().wait().await;
        for t in tasks {
            let _ = t.await;
        }
        Ok(())
    });
    let (meta, counts) = writer_thread
        .join()
        .map_err(|_| anyhow::anyhow!("bag writer thread panicked"))??;
    for (n, c) in names.iter().zip(&counts) {
        log::info!("{n}: {c} messages");
    }
    log::info!(
        "closed {}: {} messages in {} file(s)",
        o.dir.display(),
        meta.message_count,
        meta.relative_file_paths.len()
    );
    result
}

// ---------------------------------------------------------------------------------------------
// play

struct PlayOptions {
    bag: PathBuf,
    rate: f64,
    start_offset_s: f64,
    duration_s: Option<f64>,
    topics: Option<Vec<String>>,
    remaps: Vec<(String, String)>,
    looping: bool,
    clock: bool,
    fast: bool,
    delay_s: f64,
    wait_for_subscribers: bool,
}

fn parse_play(args: &[String]) -> anyhow::Result<PlayOptions> {
    let mut o = PlayOptions {
        bag: PathBuf::new(),
        rate: 1.0,
        start_offset_s: 0.0,
        duration_s: None,
        topics: None,
        remaps: Vec::new(),
        looping: false,
        clock: false,
        fast: false,
        delay_s: 0.3,
        wait_for_subscribers: false,
    };
    let mut bag = None;
    let mut it = args.iter().peekable();
    while let Some(a) = it.next() {
        let mut value = || {
            it.next()
                .with_context(|| format!("`{a}` needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "--rate" | "-r" => {
                o.rate = number(a, value()?, 0.0)?;
                if o.rate <= 0.0 {
                    bail!("--rate must be > 0 (use --fast for as fast as possible)");
                }
            }
            "--start-offset" => o.start_offset_s = number(a, value()?, 0.0)?,
            "--duration" => o.duration_s = Some(number(a, value()?, 0.0)?),
            "--topics" => {
                o.topics = Some(values(&mut it).into_iter().cloned().collect());
            }
            "--remap" | "-m" => {
                for r in values(&mut it) {
                    let (from, to) = r
                        .split_once(":=")
                        .with_context(|| format!("--remap `{r}`: expected FROM:=TO"))?;
                    o.remaps.push((from.to_owned(), to.to_owned()));
                }
            }
            "--loop" | "-l" => o.looping = true,
            "--clock" => o.clock = true,
            "--fast" => o.fast = true,
            "--delay" | "-d" => o.delay_s = number(a, value()?, 0.0)?,
            "--wait-for-subscribers" => o.wait_for_subscribers = true,
            s if s.starts_with('-') => bail!("unknown option `{s}` for play\n{USAGE}"),
            _ if bag.is_none() => bag = Some(PathBuf::from(a)),
            _ => bail!("one bag only, got `{a}` too\n{USAGE}"),
        }
    }
    o.bag = bag.with_context(|| format!("play needs a BAG\n{USAGE}"))?;
    Ok(o)
}

fn print_report(what: &str, report: &swan_bag::ReadReport) {
    if !report.is_clean() {
        eprintln!("{what}: {report}");
    }
}

fn play(ctx: swan_ros::NodeContext, args: &[String]) -> anyhow::Result<()> {
    let o = parse_play(args)?;
    let mut reader =
        BagReader::open(&o.bag).with_context(|| format!("opening {}", o.bag.display()))?;
    print_report(&format!("{}", o.bag.display()), reader.report());
    let info = reader.info();
    let Some(bag_start) = info.start else {
        bail!("{}: no messages to play", o.bag.display());
    };
    let start = Time::from_nanos(bag_start.nanos + (o.start_offset_s * 1e9) as i64);
    let end = o
        .duration_s
        .map(|d| Time::from_nanos(start.nanos + (d * 1e9) as i64));
    let mut filter = Filter::all().window(Some(start), end);
    if let Some(t) = &o.topics {
        filter = filter.topics(t.iter().cloned());
    }
    ctx.run(move |node| async move {
        // One publisher per connection topic; unknown types are skipped and counted.
        let mut pubs: HashMap<String, Option<Box<dyn RawPublisher>>> = HashMap::new();
        for c in reader.connections() {
            if pubs.contains_key(&c.topic) || (o.clock && c.topic == "/clock") {
                continue;
            }
            if o.topics.as_ref().is_some_and(|t| !t.contains(&c.topic)) {
                continue;
            }
            let to = o
                .remaps
                .iter()
                .find(|(f, _)| *f == c.topic)
                .map_or(c.topic.clone(), |(_, t)| t.clone());
            let kind = Kind::from_offered(c.qos().first());
            let p = make_publisher(&short_type(&c.type_name), &node, &to, kind)?;
            if p.is_none() {
                log::warn!("{}: type {} unknown here, not played", c.topic, c.type_name);
            }
            pubs.insert(c.topic.clone(), p);
        }
        let clock = if o.clock {
            Some(node.publisher::<swan_msgs::rosgraph_msgs::Clock>("/clock", Qos::sensor_data())?)
        } else {
            None
        };
        let shutdown = node.shutdown().clone();
        if o.wait_for_subscribers {
            let deadline = Instant::now() + WAIT_FOR_SUBSCRIBERS;
            loop {
                let waiting: Vec<&String> = pubs
                    .iter()
                    .filter(|(_, p)| p.as_ref().is_some_and(|p| p.subscription_count() == 0))
                    .map(|(t, _)| t)
                    .collect();
                if waiting.is_empty() {
                    break;
                }
                if Instant::now() >= deadline {
                    bail!("no subscriber after {WAIT_FOR_SUBSCRIBERS:?} on {waiting:?}");
                }
                tokio::select! {
                    _ = shutdown.wait() => return Ok(()),
                    _ = tokio::time::sleep(Duration::from_millis(20)) => {}
                }
            }
        }
        // Give subscribers a moment to match, as `ros2 bag play --delay` does.
        tokio::time::sleep(Duration::from_secs_f64(o.delay_s)).await;
        let mut played = 0u64;
        let mut skipped = 0u64;
        let mut failed = 0u64;
        let publish_clock = |t: Time| {
            if let Some(c) = &clock {
                let _ = c.publish_blocking(swan_msgs::rosgraph_msgs::Clock {
                    clock: convert::time_to_msg(t),
                });
            }
        };
        'outer: loop {
            let wall0 = Instant::now();
            let mut msgs = reader.messages(&filter);
            for m in msgs.by_ref() {
                if shutdown.is_triggered() {
                    break 'outer;
                }
                let Some(Some(p)) = pubs.get(m.topic()) else {
                    skipped += 1;
                    continue;
                };
                if !o.fast {
                    let due = wall0
                        + Duration::from_secs_f64(m.log_time.secs_since(start).max(0.0) / o.rate);
                    // Sleep in steps so that /clock advances between sparse messages.
                    loop {
                        let now = Instant::now();
                        if now >= due {
                            break;
                        }
                        let step = (due - now).min(Duration::from_millis(10));
                        tokio::select! {
                            _ = shutdown.wait() => break 'outer,
                            _ = tokio::time::sleep(step) => {}
                        }
                        let bag_now = start.nanos
                            + (wall0.elapsed().as_secs_f64() * o.rate * 1e9) as i64;
                        publish_clock(Time::from_nanos(bag_now.min(m.log_time.nanos)));
                    }
                }
                publish_clock(m.log_time);
                match p.publish(m.data()).await {
                    Ok(()) => played += 1,
                    Err(e) => {
                        failed += 1;
                        log::warn!("{}: {e} ({failed} failed so far)", m.topic());
                    }
                }
            }
            print_report("while reading", msgs.report());
            if !o.looping {
                break;
            }
        }
        log::info!("played {played} messages ({skipped} of unknown or filtered types skipped, {failed} failed)");
        // Let reliable readers fetch the last samples before the publishers go.
        tokio::time::sleep(Duration::from_millis(500)).await;
        Ok(())
    })
}

// ---------------------------------------------------------------------------------------------
// replay (in-process, no DDS)

fn replay(args: &[String]) -> anyhow::Result<()> {
    let mut bag = None;
    let mut out = None;
    let mut params = Vec::new();
    let mut params_dir = None;
    let mut mode = bag_replay::Mode::Pipelined;
    let mut it = args.iter().peekable();
    while let Some(a) = it.next() {
        match a.as_str() {
            "-o" | "--output" => {
                out = Some(PathBuf::from(
                    it.next()
                        .with_context(|| format!("-o needs a value\n{USAGE}"))?,
                ))
            }
            "--sequential" => mode = bag_replay::Mode::Sequential,
            "--params-dir" => {
                params_dir =
                    Some(PathBuf::from(it.next().with_context(|| {
                        format!("--params-dir needs a value\n{USAGE}")
                    })?))
            }
            "--params" => {
                let v = values(&mut it);
                if v.is_empty() {
                    bail!("--params needs a file\n{USAGE}");
                }
                params.extend(v.into_iter().map(PathBuf::from));
            }
            s if s.starts_with('-') => bail!("unknown option `{s}` for replay\n{USAGE}"),
            _ if bag.is_none() => bag = Some(PathBuf::from(a)),
            _ => bail!("one bag only, got `{a}` too\n{USAGE}"),
        }
    }
    let bag = bag.with_context(|| format!("replay needs a BAG\n{USAGE}"))?;
    let out = out.with_context(|| format!("replay needs -o OUT\n{USAGE}"))?;
    if out.exists() {
        bail!("{}: already exists; choose another -o", out.display());
    }
    // The files the nodes run on in simulation (where the sample bags come from), then the
    // user's: a bag from the robot wants `--params params/robot.yaml`.
    let dir = swan_stack::params::find_params_dir(params_dir.as_deref())?;
    let files = swan_stack::StackParams::sim_files(&dir, &params);
    let p = bag_replay::load_params(&files)?;
    let wall = Instant::now();
    let counts = bag_replay::run(&bag, &out, &p, mode)?;
    let elapsed = wall.elapsed().as_secs_f64();
    // The effective params of every node, beside the bag's files (rosbag2 readers go by
    // metadata.yaml and ignore other files).
    let effective = out.join("params.yaml");
    std::fs::write(&effective, p.dump()?)
        .with_context(|| format!("cannot write {}", effective.display()))?;
    let span = BagReader::open(&bag)?.info().duration_s();
    for (t, n) in &counts.inputs {
        println!("input  {t} {n}");
    }
    for t in bag_replay::OUTPUTS {
        println!(
            "output {t} {}",
            counts.outputs.get(*t).copied().unwrap_or(0)
        );
    }
    for (t, n) in &counts.rejected {
        println!("rejected {t} {n}");
    }
    println!("digest {:016x}", counts.digest);
    eprintln!(
        "replayed {span:.1} s of bag in {elapsed:.2} s ({:.0}x real time) to {}",
        span / elapsed.max(1e-9),
        out.display()
    );
    Ok(())
}

fn info(args: &[String]) -> anyhow::Result<()> {
    let [bag] = args else {
        bail!("info takes one BAG\n{USAGE}");
    };
    let reader = BagReader::open(bag).with_context(|| format!("opening {bag}"))?;
    let info = reader.info();
    println!("{info}");
    Ok(())
}

/// `swan bag ARGS...`: the exit status.
pub fn main(args: Vec<String>) -> std::process::ExitCode {
    if args
        .iter()
        .take_while(|a| *a != "--ros-args")
        .any(|a| a == "-h" || a == "--help")
        || args.first().is_some_and(|a| a == "help")
    {
        println!("{USAGE}\n\nknown types: {}", KNOWN.join(", "));
        return std::process::ExitCode::SUCCESS;
    }
    swan_ros::main("swan bag", || run(args))
}

fn run(args: Vec<String>) -> anyhow::Result<()> {
    let (ctx, _p) = swan_ros::init_args::<BagParams>("swan_bag", ABOUT, args)?;
    let args = ctx.program_args().to_vec();
    let Some((cmd, rest)) = args.split_first() else {
        bail!("a command is needed\n{USAGE}");
    };
    match cmd.as_str() {
        "record" => record(ctx, rest),
        "play" => play(ctx, rest),
        "info" => info(rest),
        "replay" => replay(rest),
        other => bail!("unknown command `{other}`\n{USAGE}"),
    }
}

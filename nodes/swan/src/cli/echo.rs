//! `swan echo` (also `swan_echo`): prints a one-line summary of each message on a topic, like
//! `ros2 topic echo` for the types Swan knows.
//!
//! `swan echo TOPIC TYPE [--count N] [--timeout-s S] [--qos sensor_data|reliable|latched]`
//! e.g. `swan echo /scan sensor_msgs/msg/LaserScan --count 5`. Exits 0 after N messages, 1
//! if `--timeout-s` passes first. The default QoS (best effort, volatile) matches every
//! volatile publisher; use `--qos latched` to get what a latched publisher kept.

use anyhow::{Context as _, bail};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::time::Duration;
use swan_common::params::{NodeParams, Violation, check_range_int};
use swan_msgs::RosMessage;
use swan_ros::{Node, Qos};

#[derive(Debug)]
struct Options {
    topic: String,
    type_name: String,
    count: Option<u64>,
    timeout: Option<Duration>,
    qos: Qos,
    summary_max_chars: usize,
}

const USAGE: &str =
    "usage: swan echo TOPIC TYPE [--count N] [--timeout-s S] [--qos sensor_data|reliable|latched]";

const ABOUT: &str = "prints a one-line summary of each message on a topic, like `ros2 topic echo`. \
TOPIC TYPE [--count N] [--timeout-s S] [--qos sensor_data|reliable|latched]; exits 0 after N \
messages, 1 if --timeout-s passes first";

fn parse(args: &[String], summary_max_chars: usize) -> anyhow::Result<Options> {
    let mut positional = Vec::new();
    let mut count = None;
    let mut timeout = None;
    let mut qos = Qos::sensor_data();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || {
            it.next()
                .with_context(|| format!("`{a}` needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "--count" => {
                let v = value()?;
                let n: u64 = v
                    .parse()
                    .ok()
                    .filter(|n| *n > 0)
                    .with_context(|| format!("--count `{v}`: allowed an integer >= 1"))?;
                count = Some(n);
            }
            "--timeout-s" => {
                let v = value()?;
                let s: f64 = v
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite() && *s > 0.0)
                    .with_context(|| format!("--timeout-s `{v}`: allowed a number > 0"))?;
                timeout = Some(Duration::from_secs_f64(s));
            }
            "--qos" => {
                let v = value()?;
                qos = Qos::from_name(v)
                    .with_context(|| format!("--qos `{v}`: allowed {}", Qos::NAMES))?;
            }
            "-h" | "--help" => bail!("{USAGE}\nknown types: {}", KNOWN.join(", ")),
            s if s.starts_with('-') => bail!("unknown option `{s}`\n{USAGE}"),
            _ => positional.push(a.clone()),
        }
    }
    let [topic, type_name] = <[String; 2]>::try_from(positional)
        .map_err(|p| anyhow::anyhow!("expected TOPIC and TYPE, got {p:?}\n{USAGE}"))?;
    Ok(Options {
        topic,
        type_name: type_name.replace("/msg/", "/"),
        count,
        timeout,
        qos,
        summary_max_chars,
    })
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct EchoParams {
    /// Longest summary line for types printed from their fields (no dedicated summary), chars.
    summary_max_chars: i64,
}

impl Default for EchoParams {
    fn default() -> Self {
        Self {
            summary_max_chars: 240,
        }
    }
}

impl NodeParams for EchoParams {
    fn validate(&self) -> Result<(), Violation> {
        check_range_int("summary_max_chars", self.summary_max_chars, 20, 1_000_000)
    }
}

/// A short, single-line description of a message; by default its fields, cut to `max_chars`.
trait Summary: std::fmt::Debug {
    fn summary(&self, max_chars: usize) -> String {
        let mut s = format!("{self:?}");
        if let Some((cut, _)) = s.char_indices().nth(max_chars) {
            s.truncate(cut);
            s.push_str("...");
        }
        s
    }
}

fn stamp(t: &swan_msgs::builtin_interfaces::Time) -> String {
    format!("{}.{:09}", t.sec, t.nanosec)
}

impl Summary for swan_msgs::sensor_msgs::LaserScan {
    fn summary(&self, _: usize) -> String {
        let valid: Vec<f32> = self
            .ranges
            .iter()
            .copied()
            .filter(|r| r.is_finite() && *r >= self.range_min && *r <= self.range_max)
            .collect();
        let mut s = format!(
            "stamp={} frame={} beams={} valid={}",
            stamp(&self.header.stamp),
            self.header.frame_id,
            self.ranges.len(),
            valid.len()
        );
        if let (Some(min), Some(max)) = (
            valid.iter().copied().reduce(f32::min),
            valid.iter().copied().reduce(f32::max),
        ) {
            let _ = write!(s, " min={min:.3}m max={max:.3}m");
        }
        s
    }
}

impl Summary for swan_msgs::swan_msgs::PlannerWeights {
    fn summary(&self, _: usize) -> String {
        format!(
            "stamp={} w_time={} w_feasibility={} w_yaw_rate={} w_static={} w_dynamic={} source={} reason={:?}",
            stamp(&self.header.stamp),
            self.w_time,
            self.w_feasibility,
            self.w_yaw_rate,
            self.w_static,
            self.w_dynamic,
            self.source,
            self.reason
        )
    }
}

impl Summary for swan_msgs::rosgraph_msgs::Clock {
    fn summary(&self, _: usize) -> String {
        format!("clock={}", stamp(&self.clock))
    }
}

impl Summary for swan_msgs::nav_msgs::OccupancyGrid {
    fn summary(&self, _: usize) -> String {
        let occupied = self.data.iter().filter(|&&c| c >= 50).count();
        let unknown = self.data.iter().filter(|&&c| c < 0).count();
        format!(
            "stamp={} frame={} {}x{} cells of {} m, occupied={occupied} unknown={unknown}",
            stamp(&self.header.stamp),
            self.header.frame_id,
            self.info.width,
            self.info.height,
            self.info.resolution,
        )
    }
}

impl Summary for swan_msgs::nav_msgs::Path {
    fn summary(&self, _: usize) -> String {
        format!(
            "stamp={} frame={} poses={}",
            stamp(&self.header.stamp),
            self.header.frame_id,
            self.poses.len()
        )
    }
}

impl Summary for swan_msgs::swan_msgs::PolyTrajectory {
    fn summary(&self, _: usize) -> String {
        let duration: f64 = self.pieces.iter().map(|p| p.duration).sum();
        format!(
            "stamp={} frame={} start={} pieces={} duration={duration:.3}s",
            stamp(&self.header.stamp),
            self.header.frame_id,
            stamp(&self.start_time),
            self.pieces.len()
        )
    }
}

impl Summary for swan_msgs::geometry_msgs::Twist {}
impl Summary for swan_msgs::geometry_msgs::TwistStamped {}
impl Summary for swan_msgs::geometry_msgs::PoseStamped {}
impl Summary for swan_msgs::nav_msgs::Odometry {}
impl Summary for swan_msgs::tf2_msgs::TFMessage {}
impl Summary for swan_msgs::people_msgs::People {}
impl Summary for swan_msgs::visualization_msgs::MarkerArray {}
impl Summary for swan_msgs::swan_msgs::PlannerStatus {}
impl Summary for swan_msgs::swan_msgs::EpisodeEvent {}

/// Calls `$f::<T>($args)` for the message type named `$name`; the list is also `KNOWN`.
macro_rules! known_types {
    ($($ty:ty => $name:literal,)*) => {
        const KNOWN: &[&str] = &[$($name),*];

        async fn echo_by_name(name: &str, node: &Node, o: &Options) -> anyhow::Result<()> {
            match name {
                $($name => echo::<$ty>(node, o).await,)*
                other => bail!("unknown type `{other}`; known: {}", KNOWN.join(", ")),
            }
        }
    };
}

// The one list of types known by name, shared with the other tools.
swan_ros::for_known_types!(known_types);

async fn echo<M: RosMessage + Summary>(node: &Node, o: &Options) -> anyhow::Result<()> {
    let sub = node.subscription::<M>(&o.topic, o.qos)?;
    let shutdown = node.shutdown().clone();
    let deadline = o.timeout.map(|t| tokio::time::Instant::now() + t);
    let mut seen: u64 = 0;
    loop {
        let timeout = async {
            match deadline {
                Some(d) => tokio::time::sleep_until(d).await,
                None => std::future::pending().await,
            }
        };
        let r = tokio::select! {
            _ = shutdown.wait() => return Ok(()),
            _ = timeout => bail!(
                "timeout: {seen} of {} messages on {} after {:?}",
                o.count.map_or("?".into(), |c| c.to_string()),
                sub.topic(),
                o.timeout.unwrap_or_default()
            ),
            r = sub.recv() => r,
        };
        match r {
            Ok(r) => {
                seen += 1;
                println!(
                    "[{seen}] {} {}",
                    M::type_name(),
                    r.msg.summary(o.summary_max_chars)
                );
                if o.count.is_some_and(|c| seen >= c) {
                    return Ok(());
                }
            }
            Err(e) => {
                log::warn!("{e}");
                // A reader that keeps failing must not become a busy loop.
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        }
    }
}

/// `swan echo ARGS...`: the exit status.
pub fn main(args: Vec<String>) -> std::process::ExitCode {
    swan_ros::main("swan echo", || run(args))
}

fn run(args: Vec<String>) -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init_args::<EchoParams>("swan_echo", ABOUT, args)?;
    let max_chars = usize::try_from(p.summary_max_chars).context("validated")?;
    let o = parse(ctx.program_args(), max_chars)?;
    if !KNOWN.contains(&o.type_name.as_str()) {
        bail!(
            "unknown type `{}`; known: {}",
            o.type_name,
            KNOWN.join(", ")
        );
    }
    ctx.run(|node| async move { echo_by_name(&o.type_name.clone(), &node, &o).await })
}

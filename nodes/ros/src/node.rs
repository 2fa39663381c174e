//! A ROS 2 node over DDS: participant, typed publishers and subscriptions, `/clock`, shutdown.

use crate::clock::{Clock, SimTimeFeed};
use crate::config::DdsConfig;
use crate::qos::Qos;
use crate::shutdown::Shutdown;
use futures::{Stream, StreamExt};
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions};
use rustdds::DomainParticipantBuilder;
use std::fmt;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;
use swan_common::Time;
use swan_common::ros_args::RosArgs;
use swan_msgs::RosMessage;

#[derive(Debug, thiserror::Error)]
pub enum RosError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("cannot create the DDS participant on domain {domain_id}: {message}")]
    Participant { domain_id: u16, message: String },
    #[error("cannot create node `{name}` in namespace `{namespace}`: {message}")]
    Node {
        name: String,
        namespace: String,
        message: String,
    },
    #[error("`{topic}` is not a valid topic name: {message}")]
    TopicName { topic: String, message: String },
    #[error("cannot create a {what} on `{topic}` ({type_name}): {message}")]
    Create {
        what: &'static str,
        topic: String,
        type_name: String,
        message: String,
    },
    #[error("cannot install the SIGINT/SIGTERM handlers: {0}")]
    Signals(#[source] std::io::Error),
    #[error("a node must be created inside a tokio runtime (its DDS background tasks run there)")]
    NoRuntime,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot publish on `{topic}`: {message}")]
pub struct PublishError {
    pub topic: String,
    pub message: String,
}

/// Most samples [`Subscription::drain_into`] takes in one call.
pub const DRAIN_LIMIT: usize = 1000;

/// A sample that could not be read (malformed payload, reader failure). The subscription
/// stays usable: the next call reads the next sample.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad sample on `{topic}`: {message}")]
pub struct RecvError {
    pub topic: String,
    pub message: String,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{topic}`: {have} matched {what} after {waited_s} s, wanted {wanted}")]
pub struct MatchTimeout {
    pub topic: String,
    pub what: &'static str,
    pub have: usize,
    pub wanted: usize,
    pub waited_s: f64,
}

struct Shared {
    ros: Mutex<ros2_client::Node>,
    context: ros2_client::Context,
    name: String,
    namespace: String,
    args: RosArgs,
    domain_id: u16,
}

impl Shared {
    fn ros(&self) -> MutexGuard<'_, ros2_client::Node> {
        // Poisoning only records a panic elsewhere; the node itself is still consistent.
        self.ros.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// How a node is made. Most binaries use [`crate::init`], which fills this from the command line
/// and the environment.
#[derive(Debug, Clone)]
pub struct NodeBuilder {
    name: String,
    args: RosArgs,
    dds: Option<DdsConfig>,
    use_sim_time: bool,
    handle_signals: bool,
}

impl NodeBuilder {
    /// The namespace, `/` for none (overrides `__ns` from the arguments).
    pub fn namespace(mut self, ns: &str) -> Self {
        self.args.namespace = Some(ns.to_string());
        self
    }

    /// ROS arguments: remaps apply to every topic this node names.
    pub fn args(mut self, args: RosArgs) -> Self {
        let ns = self.args.namespace.take();
        self.args = args;
        if self.args.namespace.is_none() {
            self.args.namespace = ns;
        }
        self
    }

    /// Domain and interfaces; without it, read from the environment at [`NodeBuilder::build`].
    pub fn dds(mut self, dds: DdsConfig) -> Self {
        self.dds = Some(dds);
        self
    }

    /// Follow `/clock` instead of the system clock.
    pub fn use_sim_time(mut self, on: bool) -> Self {
        self.use_sim_time = on;
        self
    }

    /// Trip the node's [`Shutdown`] on SIGINT/SIGTERM.
    pub fn handle_signals(mut self, on: bool) -> Self {
        self.handle_signals = on;
        self
    }

    /// Joins the DDS domain. Must run inside a tokio runtime.
    pub fn build(self) -> Result<Node, RosError> {
        if tokio::runtime::Handle::try_current().is_err() {
            return Err(RosError::NoRuntime);
        }
        let dds = match self.dds {
            Some(d) => d,
            None => DdsConfig::from_env()?,
        };
        let namespace = self.args.namespace.clone().unwrap_or_else(|| "/".into());
        let node_err = |message: String| RosError::Node {
            name: self.name.clone(),
            namespace: namespace.clone(),
            message,
        };
        // Checked before any socket opens.
        let node_name =
            NodeName::new(&namespace, &self.name).map_err(|e| node_err(e.to_string()))?;
        let mut b = DomainParticipantBuilder::new(dds.domain_id);
        if let Some(addrs) = &dds.interfaces {
            b = b.with_only_networks(addrs.iter().copied());
        }
        let participant = b.build().map_err(|e| RosError::Participant {
            domain_id: dds.domain_id,
            message: e.to_string(),
        })?;
        let context = ros2_client::Context::from_domain_participant(participant).map_err(|e| {
            RosError::Participant {
                domain_id: dds.domain_id,
                message: e.to_string(),
            }
        })?;
        // Swan's params are loaded once at start and validated as a struct; ROS parameter
        // services would let values change behind the node's back, so they stay off.
        let options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false);
        let ros = context
            .new_node(node_name, options)
            .map_err(|e| node_err(e.to_string()))?;
        // No ros2-client Spinner: what it adds (parameter services, a `/clock` reader typed
        // `builtin_interfaces/Time`, which RustDDS then reports as a type clash with every real
        // `rosgraph_msgs/Clock` endpoint) Swan does not use; matching is counted from discovery.
        let shutdown = Shutdown::new();
        if self.handle_signals {
            shutdown.listen_for_signals().map_err(RosError::Signals)?;
        }
        let use_sim_time = self.use_sim_time;
        let mut node = Node {
            shared: Arc::new(Shared {
                ros: Mutex::new(ros),
                context,
                name: self.name,
                namespace,
                args: self.args,
                domain_id: dds.domain_id,
            }),
            clock: Clock::system(),
            shutdown,
            tasks: Vec::new(),
        };
        if use_sim_time {
            let (clock, feed) = Clock::simulated();
            let task = node.follow_clock(feed)?;
            node.clock = clock;
            node.tasks.push(task);
        }
        log::debug!(
            "node {} on domain {} (interfaces: {}), {} time",
            node.fully_qualified_name(),
            dds.domain_id,
            dds.interfaces
                .as_ref()
                .map(|a| a
                    .iter()
                    .map(|a| a.to_string())
                    .collect::<Vec<_>>()
                    .join(", "))
                .unwrap_or_else(|| "all".into()),
            if use_sim_time { "simulated" } else { "system" },
        );
        Ok(node)
    }
}

/// A node on the DDS network. Dropping it leaves the network; drop its publishers and
/// subscriptions first (they keep the participant alive).
pub struct Node {
    shared: Arc<Shared>,
    clock: Clock,
    shutdown: Shutdown,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl fmt::Debug for Node {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Node")
            .field("name", &self.fully_qualified_name())
            .field("domain_id", &self.shared.domain_id)
            .field("simulated_time", &self.clock.is_simulated())
            .finish()
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        crate::logger::quiet_dds_teardown();
        // The spinner is not among these: ros2-client stops it when its node drops.
        for t in &self.tasks {
            t.abort();
        }
    }
}

impl Node {
    /// A builder for node `name` (a ROS base name: letters, digits, underscores).
    pub fn builder(name: &str) -> NodeBuilder {
        NodeBuilder {
            name: name.to_string(),
            args: RosArgs::default(),
            dds: None,
            use_sim_time: false,
            handle_signals: false,
        }
    }

    pub fn name(&self) -> &str {
        &self.shared.name
    }

    pub fn namespace(&self) -> &str {
        &self.shared.namespace
    }

    pub fn fully_qualified_name(&self) -> String {
        swan_common::ros_args::absolutise(&self.shared.namespace, &self.shared.name)
    }

    pub fn domain_id(&self) -> u16 {
        self.shared.domain_id
    }

    /// The node's ROS time (system, or `/clock` with `use_sim_time`).
    pub fn clock(&self) -> &Clock {
        &self.clock
    }

    pub fn now(&self) -> Time {
        self.clock.now()
    }

    pub fn shutdown(&self) -> &Shutdown {
        &self.shutdown
    }

    /// The absolute name `topic` resolves to after the namespace and the `-r` remaps.
    pub fn resolve_topic(&self, topic: &str) -> String {
        self.shared.args.resolve_topic(&self.shared.name, topic)
    }

    fn topic<M: RosMessage>(
        &self,
        what: &'static str,
        topic: &str,
        qos: Qos,
    ) -> Result<(String, rustdds::Topic), RosError> {
        let resolved = self.resolve_topic(topic);
        let name = Name::parse(&resolved).map_err(|e| RosError::TopicName {
            topic: resolved.clone(),
            message: e.to_string(),
        })?;
        let t = self
            .shared
            .ros()
            .create_topic(
                &name,
                MessageTypeName::new(M::PACKAGE, M::NAME),
                &qos.to_profile(),
            )
            .map_err(|e| RosError::Create {
                what,
                topic: resolved.clone(),
                type_name: M::type_name(),
                message: e.to_string(),
            })?;
        Ok((resolved, t))
    }

    /// A publisher of `M` on `topic` (resolved through the namespace and remaps).
    pub fn publisher<M: RosMessage>(
        &self,
        topic: &str,
        qos: Qos,
    ) -> Result<Publisher<M>, RosError> {
        let (resolved, t) = self.topic::<M>("publisher", topic, qos)?;
        let inner = self
            .shared
            .ros()
            .create_publisher::<M>(&t, None)
            .map_err(|e| RosError::Create {
                what: "publisher",
                topic: resolved.clone(),
                type_name: M::type_name(),
                message: e.to_string(),
            })?;
        log::debug!("publishing {} on {resolved} ({qos:?})", M::type_name());
        Ok(Publisher {
            inner,
            endpoint: Endpoint::new::<M>(resolved, qos, &self.shared),
        })
    }

    /// A subscription to `M` on `topic` (resolved through the namespace and remaps).
    pub fn subscription<M: RosMessage>(
        &self,
        topic: &str,
        qos: Qos,
    ) -> Result<Subscription<M>, RosError> {
        let (resolved, t) = self.topic::<M>("subscription", topic, qos)?;
        subscribe(&self.shared, resolved, &t, qos)
    }

    fn follow_clock(&self, feed: SimTimeFeed) -> Result<tokio::task::JoinHandle<()>, RosError> {
        use swan_msgs::rosgraph_msgs::Clock as ClockMsg;
        // As rclcpp's ClockQoS: best effort matches every clock publisher; only the newest matters.
        let qos = Qos::sensor_data().with_depth(1);
        let (resolved, topic) = self.topic::<ClockMsg>("subscription", "/clock", qos)?;
        let shared = Arc::clone(&self.shared);
        let make = move || subscribe::<ClockMsg>(&shared, resolved.clone(), &topic, qos);
        let mut sub = make()?;
        Ok(tokio::spawn(async move {
            // Simulated time stops with the link to the simulator, so this watch runs on wall
            // time (crate::rematch: a clock lost for longer than the DDS lease).
            let mut rematch = crate::rematch::Rematch::new(true);
            let mut check = tokio::time::interval(Duration::from_secs(1));
            loop {
                tokio::select! {
                    r = sub.recv() => match r {
                        Ok(r) => {
                            let t = swan_msgs::convert::time_from_msg(&r.msg.clock);
                            if feed.set(t) {
                                log::info!("/clock jumped back to {:.3} s", t.as_secs_f64());
                            }
                        }
                        Err(e) => {
                            log::warn!("{e}");
                            // A reader that keeps failing must not turn this task into a busy loop.
                            tokio::time::sleep(Duration::from_millis(10)).await;
                        }
                    },
                    _ = check.tick() => {
                        let what = "the /clock subscription";
                        crate::rematch::renew(&mut rematch, what, &mut sub, &make);
                    }
                }
            }
        }))
    }
}

/// A subscription to `M` on the already resolved `topic` (`resolved` is its name).
fn subscribe<M: RosMessage>(
    shared: &Arc<Shared>,
    resolved: String,
    topic: &rustdds::Topic,
    qos: Qos,
) -> Result<Subscription<M>, RosError> {
    let inner = shared
        .ros()
        .create_subscription::<M>(topic, None)
        .map_err(|e| RosError::Create {
            what: "subscription",
            topic: resolved.clone(),
            type_name: M::type_name(),
            message: e.to_string(),
        })?;
    log::debug!("subscribed to {} on {resolved} ({qos:?})", M::type_name());
    Ok(Subscription {
        inner,
        endpoint: Endpoint::new::<M>(resolved, qos, shared),
    })
}

/// What a publisher or subscription needs to find its matches in discovery data.
struct Endpoint {
    topic: String,
    depth: usize,
    dds_topic: String,
    dds_type: String,
    qos: rustdds::QosPolicies,
    shared: Arc<Shared>,
}

impl Endpoint {
    fn new<M: RosMessage>(topic: String, qos: Qos, shared: &Arc<Shared>) -> Self {
        Self {
            depth: qos.depth,
            dds_topic: format!("rt{topic}"),
            topic,
            dds_type: M::dds_type_name(),
            qos: rustdds::QosPolicies::from(&qos.to_profile()),
            shared: Arc::clone(shared),
        }
    }

    /// Remote readers of this topic and type whose requested QoS this writer satisfies.
    fn matched_readers(&self) -> usize {
        self.shared
            .context
            .domain_participant()
            .discovered_readers()
            .iter()
            .filter(|r| {
                let t = &r.subscription_topic_data;
                *t.topic_name() == self.dds_topic
                    && *t.type_name() == self.dds_type
                    && self.qos.compliance_failure_wrt(&t.qos()).is_none()
            })
            .count()
    }

    /// Remote writers of this topic and type whose offered QoS satisfies this reader.
    fn matched_writers(&self) -> usize {
        self.shared
            .context
            .domain_participant()
            .discovered_writers()
            .iter()
            .filter(|w| {
                let t = &w.publication_topic_data;
                t.topic_name == self.dds_topic
                    && t.type_name == self.dds_type
                    && t.qos().compliance_failure_wrt(&self.qos).is_none()
            })
            .count()
    }

    /// Waits until `count()` reaches `wanted`, re-checking every few milliseconds (discovery
    /// has no per-topic wake-up; this runs at start-up, not in a node's loop).
    async fn wait(
        &self,
        what: &'static str,
        wanted: usize,
        timeout: Duration,
        count: impl Fn(&Self) -> usize,
    ) -> Result<(), MatchTimeout> {
        let start = std::time::Instant::now();
        loop {
            let have = count(self);
            if have >= wanted {
                return Ok(());
            }
            if start.elapsed() >= timeout {
                return Err(MatchTimeout {
                    topic: self.topic.clone(),
                    what,
                    have,
                    wanted,
                    waited_s: timeout.as_secs_f64(),
                });
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    }
}

/// A typed publisher.
pub struct Publisher<M: RosMessage> {
    inner: ros2_client::Publisher<M>,
    endpoint: Endpoint,
}

impl<M: RosMessage> fmt::Debug for Publisher<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.endpoint.topic)
            .field("type", &M::type_name())
            .finish()
    }
}

fn write_err<D>(topic: &str, e: ros2_client::WriteError<D>) -> PublishError {
    PublishError {
        topic: topic.to_string(),
        message: e.to_string(),
    }
}

impl<M: RosMessage> Publisher<M> {
    /// Publishes `msg`. On a reliable topic whose send window is full this waits up to 100 ms
    /// for readers to acknowledge, then fails.
    pub async fn publish(&self, msg: M) -> Result<(), PublishError> {
        self.inner
            .async_publish(msg)
            .await
            .map_err(|e| write_err(&self.endpoint.topic, e))
    }

    /// Publishes from synchronous code (may block the thread as [`Publisher::publish`] waits).
    pub fn publish_blocking(&self, msg: M) -> Result<(), PublishError> {
        self.inner
            .publish(msg)
            .map_err(|e| write_err(&self.endpoint.topic, e))
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.endpoint.topic
    }

    /// Subscriptions in other participants that match this publisher (topic, type and QoS).
    pub fn subscription_count(&self) -> usize {
        self.endpoint.matched_readers()
    }

    /// Waits until at least `wanted` subscriptions match, so that the first samples of a
    /// volatile topic are not lost to discovery.
    pub async fn wait_for_subscriptions(
        &self,
        wanted: usize,
        timeout: Duration,
    ) -> Result<(), MatchTimeout> {
        self.endpoint
            .wait("subscriptions", wanted, timeout, Endpoint::matched_readers)
            .await
    }
}

/// A received message and what DDS says about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Received<M> {
    pub msg: M,
    /// When the publisher wrote it (its system clock), if it said.
    pub source_time: Option<Time>,
    /// Per-publisher sequence number.
    pub sequence_number: i64,
}

fn received<M>((msg, info): (M, ros2_client::MessageInfo)) -> Received<M> {
    Received {
        msg,
        source_time: info
            .source_timestamp()
            .map(|t| Time::from_nanos(t.to_nanos())),
        sequence_number: info.sequence_number(),
    }
}

/// A typed subscription.
pub struct Subscription<M: RosMessage> {
    inner: ros2_client::Subscription<M>,
    endpoint: Endpoint,
}

impl<M: RosMessage> fmt::Debug for Subscription<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Subscription")
            .field("topic", &self.endpoint.topic)
            .field("type", &M::type_name())
            .finish()
    }
}

impl<M: RosMessage> Subscription<M> {
    fn read_err(&self, e: ros2_client::ReadError) -> RecvError {
        RecvError {
            topic: self.endpoint.topic.clone(),
            message: e.to_string(),
        }
    }

    /// Waits for the next message. Cancel-safe. With a history depth of 1 (latched topics,
    /// `/clock`) this is the newest message already received: older ones queued behind it are
    /// skipped, as keep-last-1 promises. (RustDDS writers may hand a late joiner a few older
    /// retained samples before the newest; this keeps a node from acting on them one by one.)
    pub async fn recv(&self) -> Result<Received<M>, RecvError> {
        let first = self
            .inner
            .async_take()
            .await
            .map(received)
            .map_err(|e| self.read_err(e))?;
        if self.endpoint.depth != 1 {
            return Ok(first);
        }
        let mut newest = first;
        loop {
            match self.inner.take() {
                Ok(Some(next)) => newest = received(next),
                Ok(None) => return Ok(newest),
                Err(e) => {
                    log::warn!("{}", self.read_err(e));
                    return Ok(newest);
                }
            }
        }
    }

    /// The next message if one is waiting.
    pub fn try_recv(&self) -> Result<Option<Received<M>>, RecvError> {
        self.inner
            .take()
            .map(|o| o.map(received))
            .map_err(|e| self.read_err(e))
    }

    /// Takes what is already queued, without waiting, into `state` (a node object): `on_msg`
    /// gets each message, `on_err` the error of each sample that could not be read (the node
    /// counts it and goes on). At most [`DRAIN_LIMIT`] per call, so a flooding publisher cannot
    /// keep a cycle from ending; the rest waits for the next call. Returns the samples taken.
    pub fn drain_into<S: ?Sized>(
        &self,
        state: &mut S,
        mut on_msg: impl FnMut(&mut S, M),
        mut on_err: impl FnMut(&mut S, RecvError),
    ) -> usize {
        for taken in 0..DRAIN_LIMIT {
            match self.try_recv() {
                Ok(Some(r)) => on_msg(state, r.msg),
                Ok(None) => return taken,
                Err(e) => on_err(state, e),
            }
        }
        DRAIN_LIMIT
    }

    /// Every message as a stream (cheaper than repeated [`Subscription::recv`] in a hot loop).
    pub fn stream(&self) -> impl Stream<Item = Result<Received<M>, RecvError>> + '_ {
        self.inner
            .async_stream()
            .map(|r| r.map(received).map_err(|e| self.read_err(e)))
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.endpoint.topic
    }

    /// Publishers in other participants that match this subscription (topic, type and QoS).
    pub fn publisher_count(&self) -> usize {
        self.endpoint.matched_writers()
    }

    /// Waits until at least `wanted` publishers match.
    pub async fn wait_for_publishers(
        &self,
        wanted: usize,
        timeout: Duration,
    ) -> Result<(), MatchTimeout> {
        self.endpoint
            .wait("publishers", wanted, timeout, Endpoint::matched_writers)
            .await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_msgs::sensor_msgs::LaserScan;

    /// Nodes hand publishers and subscriptions to spawned tasks; that needs both.
    #[test]
    fn handles_can_move_between_tasks() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<Node>();
        send_sync::<Publisher<LaserScan>>();
        send_sync::<Subscription<LaserScan>>();
        send_sync::<Clock>();
        send_sync::<Shutdown>();
    }

    #[test]
    fn a_node_outside_a_runtime_is_an_error_not_a_panic() {
        let r = Node::builder("n").dds(DdsConfig::loopback(0)).build();
        assert!(matches!(r, Err(RosError::NoRuntime)), "{r:?}");
    }

    #[test]
    fn bad_node_names_are_errors() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        // The name is checked before the participant exists: no traffic.
        let r = rt.block_on(async {
            Node::builder("9 bad name")
                .dds(DdsConfig::loopback(231))
                .build()
        });
        let e = r.expect_err("invalid name");
        assert!(e.to_string().contains("9 bad name"), "{e}");
    }
}

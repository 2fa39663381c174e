//! The robot's two computers over DDS, with the link between them cut and restored.
//!
//! Two network namespaces joined by a veth pair stand in for the NUC and the Orin NX (as on the
//! robot: one Ethernet link, `SWAN_DDS_INTERFACES` keeping DDS on it). In "nuc": `headless_sim`
//! (an open hall with people walking beside the robot's way, 2x real time), `leg_tracker`, `local_maps`, `st_planner`, `traj_tracker`,
//! each with `params/<node>.yaml` then `params/stack_sim.yaml` as `swan sim` starts them. In
//! "orin": a weights publisher (`swan_talker` with `message: weights`, standing in for the
//! weight policy) sending distinct weights with `source = POLICY` at 1 Hz of sim time, or, in
//! the last case, the `weight_policy` node itself with the shipped model, on the maps and
//! odometry that come over the link.
//!
//! Each case checks that the planner plans with the Orin's weights while the link is up; that
//! when the Orin's end of the link goes down (a pulled cable, as the NUC sees it) the planner
//! falls back to its default weights 2 s of sim time after the last weights it got, while the
//! robot keeps driving towards its goal without an active collision; and that the Orin's
//! weights are used again once the link is back (DDS finds the other side again). The cut is
//! 3 s, or (long) outlasts the DDS participant lease, so both sides forget each other and must
//! rediscover (swan_ros::rematch).
//!
//! `cargo test -p swan --test two_computers` (root: network namespaces). With
//! `SWAN_TWO_COMPUTERS_REPORT=FILE` a passing run appends what it measured to FILE (one line).
//!
//! The case runs in the harness's own namespace (tests/support); inside it this binary
//! re-runs itself inside "nuc" (`SWAN_TWO_COMPUTERS_ROLE=nuc`), where it starts the stack,
//! observes it over DDS, and cuts and restores the link with `ip -n <orin> link set ...`.

mod support;

use std::io::Write as _;
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use support::*;
use swan_common::{DVec2, Pose2};
use swan_msgs::convert;
use swan_msgs::geometry_msgs::PoseStamped;
use swan_msgs::rosgraph_msgs::Clock as ClockMsg;
use swan_msgs::swan_msgs::{EpisodeEvent, PlannerStatus, PlannerWeights};
use swan_msgs::tf2_msgs::TFMessage;
use swan_ros::{Qos, Subscription};

const CASES: &[Case] = &[
    Case {
        name: "planner_uses_the_orins_weights_falls_back_when_the_link_drops_and_recovers",
        run: short_cut,
        needs_python: false,
    },
    Case {
        name: "after_a_cut_longer_than_the_dds_lease_the_orin_is_rediscovered",
        run: long_cut,
        needs_python: false,
    },
    Case {
        name: "the_weight_policy_on_the_orin_speaks_again_after_a_cut_longer_than_the_lease",
        run: long_cut_with_the_policy,
        needs_python: false,
    },
];

/// The Orin's weights: each unlike the default 1, so the status shows whose are in force.
const ORIN_WEIGHTS: [(&str, f64); 5] = [
    ("w_time", 2.5),
    ("w_feasibility", 0.5),
    ("w_yaw_rate", 1.5),
    ("w_static", 2.0),
    ("w_dynamic", 3.0),
];
/// `params/st_planner.yaml`'s `weights_timeout_s`.
const WEIGHTS_TIMEOUT_S: f64 = 2.0;
/// Sim seconds the fallback may come later than `WEIGHTS_TIMEOUT_S` after the last weights:
/// the planner's ROS time is the newest /clock it got (50 Hz steps: 0.02 s), and on a loaded
/// 2-core machine /clock and the weights reach the planner and this observer up to ~100 ms of
/// wall time apart (0.2 s of sim time at 2x). 0.5 s covers both with room; a fallback that
/// waited for the next 1 Hz weights period or a 10 Hz planning tick beyond would still show.
const FALLBACK_SLACK_S: f64 = 0.5;
/// Sim seconds of planning with the Orin's weights before the cut, and of the link down.
const POLICY_BEFORE_CUT_S: f64 = 3.0;
const LINK_DOWN_S: f64 = 6.0;
/// The robot must get at least this much closer to its goal while the link is down (it drives
/// at up to 1 m/s; people in the corridors may slow it, not stop it for 6 s).
const PROGRESS_WHILE_DOWN_M: f64 = 0.5;
const REAL_TIME_FACTOR: f64 = 2.0;
/// An open hall with room to drive (24 m start to goal) and people walking lanes beside the
/// robot's way, seen by the leg tracker and in the planner's people term but not in its path:
/// the case is about the link, and the stack still collides in dense crowds at times
/// (docs/closed_loop.md), which would make it fail for reasons of its own.
const SCENE: &str = "\
name: two_computers
description: open hall, four people walking lanes 3 to 5 m beside the robot's way
bounds: [-15, -7, 15, 7]
pedestrians:
  - route: [[-13, 3.0], [13, 3.0]]
  - route: [[13, -3.0], [-13, -3.0]]
  - route: [[-13, -5.0], [13, -5.0]]
  - route: [[13, 5.0], [-13, 5.0]]
robot:
  starts: [[-12, 0, 0]]
  goals: [[12, 0]]
  min_start_goal_distance_m: 10.0
";
/// The long cut outlasts the participant lease DDS announces (rustdds: 5 x its 10 s SPDP
/// period = 50 s, checked every 2 s), so the NUC's participants forget the Orin and must
/// discover it anew (SPDP announcements every 10 s) once the link is back.
const LEASE_WAIT: Duration = Duration::from_secs(60);
/// Hard limit per case: the long cut alone is a minute.
const TC_LIMIT: Duration = Duration::from_secs(150);
/// Two of rustdds's participant lease checks (every 2 s).
const LEASE_CHECKS: Duration = Duration::from_secs(5);

fn main() -> ExitCode {
    if std::env::var("SWAN_TWO_COMPUTERS_ROLE").as_deref() == Ok("nuc") {
        return match nuc_side() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("{e}");
                ExitCode::FAILURE
            }
        };
    }
    harness_limited(CASES, TC_LIMIT)
}

// ---------------------------------------------------------------------------------------------
// The two hosts (in the harness's namespace)

fn short_cut() -> CaseResult {
    two_computers("short", "talker")
}

fn long_cut() -> CaseResult {
    two_computers("long", "talker")
}

/// The real `weight_policy` node on the Orin (the shipped model on the maps and odometry that
/// cross the link), so its own endpoints' renewal after DDS rediscovery is exercised too.
fn long_cut_with_the_policy() -> CaseResult {
    two_computers("long", "policy")
}

/// `orin_node`: `talker` (known weights at 1 Hz) or `policy` (the `weight_policy` node).
fn two_computers(cut: &str, orin_node: &str) -> CaseResult {
    // Unique on the machine: /run/netns is shared with every other sandbox (dds.rs too).
    let tag = format!(
        "{}-{}",
        std::env::var("ROS_DOMAIN_ID").unwrap_or_default(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos())
    );
    let hosts = Hosts {
        names: [format!("swan-tc-nuc-{tag}"), format!("swan-tc-orin-{tag}")],
    };
    let [nuc, orin] = &hosts.names;
    for n in [nuc, orin] {
        ip(&["netns", "add", n])?;
    }
    ip(&[
        "link",
        "add",
        "veth-nuc",
        "netns",
        nuc,
        "type",
        "veth",
        "peer",
        "name",
        "veth-orin",
        "netns",
        orin,
    ])?;
    for (n, dev, addr) in [
        (nuc, "veth-nuc", "10.78.0.1/24"),
        (orin, "veth-orin", "10.78.0.2/24"),
    ] {
        ip(&["-n", n, "addr", "add", addr, "dev", dev])?;
        ip(&["-n", n, "link", "set", dev, "up"])?;
        ip(&["-n", n, "link", "set", "lo", "up"])?;
    }
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let orin_env = format!("SWAN_TWO_COMPUTERS_ORIN={orin}");
    let cut_env = format!("SWAN_TWO_COMPUTERS_CUT={cut}");
    let node_env = format!("SWAN_TWO_COMPUTERS_ORIN_NODE={orin_node}");
    let mut side = Proc::spawn(
        Path::new("ip"),
        &[
            "netns",
            "exec",
            nuc,
            "env",
            "SWAN_TWO_COMPUTERS_ROLE=nuc",
            "SWAN_DDS_INTERFACES=veth-nuc",
            &orin_env,
            &cut_env,
            &node_env,
            &exe.to_string_lossy(),
        ],
    )?;
    let status = side.wait(TC_LIMIT - Duration::from_secs(5))?;
    expect_success(&mut side, status)?;
    let measured: Vec<&String> = side
        .out_seen
        .iter()
        .filter(|l| l.starts_with("measured:"))
        .collect();
    if let (Ok(path), Some(line)) = (std::env::var("SWAN_TWO_COMPUTERS_REPORT"), measured.last()) {
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| format!("{path}: {e}"))?;
        writeln!(f, "{cut} ({orin_node}): {line}").map_err(|e| format!("{path}: {e}"))?;
    }
    drop(hosts);
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The NUC side (inside "nuc")

/// Which weights a status says are in force.
#[derive(Debug, Clone, Copy, PartialEq)]
enum InForce {
    Orins,
    Fallback,
    Other,
}

/// Everything observed, in sim time (s).
#[derive(Default)]
struct Seen {
    sim_time_s: f64,
    /// (stamp, in force, message) of every status.
    statuses: Vec<(f64, InForce, String)>,
    /// Sim time at which each of the Orin's weights arrived here.
    weights_rx_s: Vec<f64>,
    /// (stamp, kind, detail) of /sim/events.
    events: Vec<(f64, u8, String)>,
    goal: Option<DVec2>,
    map_to_odom: Option<Pose2>,
    /// (sim time, distance to the goal, m).
    distance: Vec<(f64, f64)>,
}

impl Seen {
    fn last_distance(&self) -> Option<f64> {
        self.distance.last().map(|&(_, d)| d)
    }

    fn first_status_since(&self, t: f64, want: InForce) -> Option<f64> {
        self.statuses
            .iter()
            .find(|(s, f, _)| *s >= t && *f == want)
            .map(|(s, ..)| *s)
    }
}

/// What the planner's status shows while the Orin's weights are in force: the talker's exact
/// weights, or any the policy sends as its own (`None`).
struct Orins(Option<[f64; 5]>);

impl std::fmt::Display for Orins {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(w) => write!(f, "{w:?} from the policy"),
            None => write!(f, "any weights from the policy"),
        }
    }
}

/// The weights in force, from the status's typed fields (the message text is for people).
fn classify(m: &PlannerStatus, orins: &Orins) -> InForce {
    let w = [
        m.w_time,
        m.w_feasibility,
        m.w_yaw_rate,
        m.w_static,
        m.w_dynamic,
    ];
    let close = |want: [f64; 5]| w.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9);
    match m.weights_source {
        PlannerStatus::WEIGHTS_POLICY if orins.0.is_none_or(close) => InForce::Orins,
        PlannerStatus::WEIGHTS_TIMEOUT | PlannerStatus::WEIGHTS_POLICY_FALLBACK
            if close([1.0; 5]) =>
        {
            InForce::Fallback
        }
        _ => InForce::Other,
    }
}

struct Subs {
    clock: Subscription<ClockMsg>,
    status: Subscription<PlannerStatus>,
    weights: Subscription<PlannerWeights>,
    events: Subscription<EpisodeEvent>,
    goal: Subscription<PoseStamped>,
    tf: Subscription<TFMessage>,
}

impl Subs {
    /// Takes one message (or waits 50 ms) into `seen`.
    async fn pump(&self, seen: &mut Seen, orins: &Orins) {
        tokio::select! {
            r = self.clock.recv() => if let Ok(r) = r {
                seen.sim_time_s = seen.sim_time_s.max(convert::time_from_msg(&r.msg.clock).as_secs_f64());
            },
            r = self.status.recv() => if let Ok(r) = r {
                let t = convert::time_from_msg(&r.msg.header.stamp).as_secs_f64();
                let in_force = classify(&r.msg, orins);
                seen.statuses.push((t, in_force, r.msg.message));
            },
            r = self.weights.recv() => if r.is_ok() {
                seen.weights_rx_s.push(seen.sim_time_s);
            },
            r = self.events.recv() => if let Ok(r) = r {
                let t = convert::time_from_msg(&r.msg.header.stamp).as_secs_f64();
                seen.events.push((t, r.msg.kind, r.msg.detail));
            },
            r = self.goal.recv() => if let Ok(r) = r
                && let Ok((_, _, g)) = convert::pose_stamped_from_msg(&r.msg) {
                seen.goal = Some(g.position());
            },
            r = self.tf.recv() => if let Ok(r) = r {
                for t in &r.msg.transforms {
                    let Ok((parent, child, pose)) = convert::transform_from_msg(t) else { continue };
                    match (parent.as_str(), child.as_str()) {
                        ("map", "odom") => seen.map_to_odom = Some(pose),
                        ("odom", "base_link") => if let (Some(m), Some(g)) = (seen.map_to_odom, seen.goal) {
                            let robot = m.compose(&pose).position();
                            let stamp = convert::time_from_msg(&t.header.stamp).as_secs_f64();
                            seen.distance.push((stamp, (g - robot).length()));
                        },
                        _ => {}
                    }
                }
            },
            _ = tokio::time::sleep(Duration::from_millis(50)) => {}
        }
    }

    /// Pumps until `done` holds; `Err` naming `what` after `limit` of wall time.
    async fn until(
        &self,
        seen: &mut Seen,
        orins: &Orins,
        limit: Duration,
        what: &str,
        done: impl Fn(&Seen) -> bool,
    ) -> Result<(), String> {
        let deadline = Instant::now() + limit;
        while !done(seen) {
            if Instant::now() > deadline {
                return Err(format!(
                    "{what}: not within {limit:?} (sim time {:.2} s; the Orin's weights writer listed \
                     {} time(s) in discovery here, its last weights arrived at {} s)",
                    seen.sim_time_s,
                    self.weights.publisher_count(),
                    seen.weights_rx_s
                        .last()
                        .map_or("-".to_string(), |t| format!("{t:.2}")),
                ));
            }
            self.pump(seen, orins).await;
        }
        Ok(())
    }
}

/// The last `n` stderr lines of a process, for failure reports.
fn tail(p: &mut Proc, n: usize) -> String {
    p.pump();
    let lines = &p.err_seen[p.err_seen.len().saturating_sub(n)..];
    format!(
        "--- {} (last {n} stderr lines)\n{}",
        p.name,
        lines.join("\n")
    )
}

fn nuc_side() -> CaseResult {
    let orin = std::env::var("SWAN_TWO_COMPUTERS_ORIN").map_err(|_| "SWAN_TWO_COMPUTERS_ORIN")?;
    let long = std::env::var("SWAN_TWO_COMPUTERS_CUT").as_deref() == Ok("long");
    let policy = std::env::var("SWAN_TWO_COMPUTERS_ORIN_NODE").as_deref() == Ok("policy");
    let rt = runtime()?;
    let mut procs: Vec<Proc> = Vec::new();
    let scene = std::env::temp_dir().join(format!(
        "swan-two-computers-{}-{}.yaml",
        std::env::var("ROS_DOMAIN_ID").unwrap_or_default(),
        std::process::id()
    ));
    let result = rt.block_on(observe(&orin, long, policy, &scene, &mut procs));
    let _ = std::fs::remove_file(&scene);
    result.map_err(|e| {
        let logs: Vec<String> = procs.iter_mut().map(|p| tail(p, 25)).collect();
        format!("{e}\n{}", logs.join("\n"))
    })
}

fn stack_args(node: &str, extra: &[String]) -> Vec<String> {
    let params = repo_root().join("params");
    let mut args = vec!["--ros-args".to_string()];
    for f in [format!("{node}.yaml"), "stack_sim.yaml".into()] {
        args.extend(["--params-file".into(), params.join(f).display().to_string()]);
    }
    for kv in extra {
        args.extend(["-p".into(), kv.clone()]);
    }
    args
}

async fn observe(
    orin: &str,
    long: bool,
    policy: bool,
    scene: &Path,
    procs: &mut Vec<Proc>,
) -> CaseResult {
    let node = swan_node("two_computers_observer")?;
    let e = |e: swan_ros::RosError| e.to_string();
    let subs = Subs {
        clock: node.subscription("/clock", Qos::sensor_data()).map_err(e)?,
        status: node
            .subscription("/st_planner/status", Qos::reliable().with_depth(100))
            .map_err(e)?,
        weights: node
            .subscription("/st_planner/weights", Qos::reliable().with_depth(10))
            .map_err(e)?,
        events: node
            .subscription("/sim/events", Qos::latched().with_depth(100))
            .map_err(e)?,
        goal: node.subscription("/goal_pose", Qos::latched()).map_err(e)?,
        tf: node
            .subscription("/tf", Qos::reliable().with_depth(100))
            .map_err(e)?,
    };
    let orins = Orins((!policy).then(|| ORIN_WEIGHTS.map(|(_, w)| w)));
    let mut seen = Seen::default();

    // The Orin first, so its weights are there once the world starts moving.
    let mut orin_args: Vec<String> = [
        "netns",
        "exec",
        orin,
        "env",
        "SWAN_DDS_INTERFACES=veth-orin",
    ]
    .map(String::from)
    .to_vec();
    if policy {
        let model = repo_root().join("train/models/weight_policy.onnx");
        orin_args.push(bin("weight_policy").display().to_string());
        orin_args.extend(stack_args(
            "weight_policy",
            &[format!("model_path:={}", model.display())],
        ));
    } else {
        orin_args.push(bin("swan_talker").display().to_string());
        orin_args.extend(weights_talker_args());
        for (k, v) in ORIN_WEIGHTS {
            orin_args.extend(["-p".into(), format!("weights.{k}:={v}")]);
        }
    }
    let orin_args: Vec<&str> = orin_args.iter().map(String::as_str).collect();
    procs.push(Proc::spawn(Path::new("ip"), &orin_args)?);

    for n in ["leg_tracker", "local_maps", "st_planner", "traj_tracker"] {
        let args = stack_args(n, &[]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        procs.push(Proc::spawn(&bin(n), &args)?);
    }
    std::fs::write(scene, SCENE).map_err(|e| format!("{}: {e}", scene.display()))?;
    let sim_args = stack_args(
        "headless_sim",
        &[
            format!("sim.scene_file:={}", scene.display()),
            format!("real_time_factor:={REAL_TIME_FACTOR}"),
            // Episodes go on (a new one after the goal), so /clock never stops mid-case.
            "episodes:=0".into(),
            "seed:=0".into(),
            "wait_for_cmd_vel:=true".into(),
        ],
    );
    let sim_args: Vec<&str> = sim_args.iter().map(String::as_str).collect();
    procs.push(Proc::spawn(&bin("headless_sim"), &sim_args)?);

    // 1. The Orin's weights in force, steadily, for a while.
    let wall_start = Instant::now();
    subs.until(
        &mut seen,
        &orins,
        WAIT * 2,
        "the Orin's weights in force",
        |s| s.statuses.iter().any(|(_, f, _)| *f == InForce::Orins),
    )
    .await?;
    let t_policy = seen.first_status_since(0.0, InForce::Orins).unwrap_or(0.0);
    let policy_wall_s = wall_start.elapsed().as_secs_f64();
    subs.until(&mut seen, &orins, WAIT, "sim time before the cut", |s| {
        s.sim_time_s >= t_policy + POLICY_BEFORE_CUT_S && s.last_distance().is_some()
    })
    .await?;
    let t_cut = seen.sim_time_s;
    let d_cut = seen.last_distance().unwrap_or(f64::NAN);
    // In arrival order from the first status with the Orin's weights: a status stamped at the
    // same sim time but made before those weights were read may arrive just before it.
    let first_orins = seen
        .statuses
        .iter()
        .position(|(_, f, _)| *f == InForce::Orins)
        .unwrap_or(0);
    let since_policy: Vec<&(f64, InForce, String)> =
        seen.statuses.iter().skip(first_orins).collect();
    if let Some((s, _, m)) = since_policy.iter().find(|(_, f, _)| *f != InForce::Orins) {
        return Err(format!(
            "with the link up, a status at {s:.2} s did not show the Orin's weights {orins}: {m}"
        ));
    }

    // 2. The Orin's end of the link goes down: the NUC's end loses its carrier.
    ip(&["-n", orin, "link", "set", "veth-orin", "down"])?;
    let cut_wall = Instant::now();
    // Sim time right after the cut: the cut happened no later than this.
    let t_cut = t_cut.max(seen.sim_time_s);
    subs.until(
        &mut seen,
        &orins,
        WAIT,
        "the fallback to default weights",
        |s| s.first_status_since(t_cut, InForce::Fallback).is_some(),
    )
    .await?;
    let t_fallback = seen
        .first_status_since(t_cut, InForce::Fallback)
        .unwrap_or(f64::NAN);
    let last_rx = seen
        .weights_rx_s
        .iter()
        .copied()
        .filter(|t| *t <= t_fallback)
        .fold(f64::NAN, f64::max);
    let after_last = t_fallback - last_rx;
    if !(WEIGHTS_TIMEOUT_S - 0.1..=WEIGHTS_TIMEOUT_S + FALLBACK_SLACK_S).contains(&after_last) {
        return Err(format!(
            "fallback at {t_fallback:.2} s, {after_last:.2} s after the last weights arrived \
             (expected {WEIGHTS_TIMEOUT_S} s + up to {FALLBACK_SLACK_S} s; cut at {t_cut:.2} s)"
        ));
    }
    if t_fallback - t_cut > WEIGHTS_TIMEOUT_S + FALLBACK_SLACK_S {
        return Err(format!(
            "fallback {:.2} s after the cut (limit {WEIGHTS_TIMEOUT_S} s + {FALLBACK_SLACK_S} s)",
            t_fallback - t_cut
        ));
    }
    // Between the cut and the fallback the Orin's last weights stay in force.
    if let Some((s, f, m)) = seen
        .statuses
        .iter()
        .find(|(s, f, _)| *s >= t_cut && *s < t_fallback && *f != InForce::Orins)
    {
        return Err(format!(
            "before the fallback, a status at {s:.2} s said {f:?}: {m}"
        ));
    }
    subs.until(
        &mut seen,
        &orins,
        WAIT,
        "sim time with the link down",
        |s| s.sim_time_s >= t_cut + LINK_DOWN_S,
    )
    .await?;
    let t_progress = seen.sim_time_s;
    let d_progress = seen.last_distance().unwrap_or(f64::NAN);
    let reached = seen
        .events
        .iter()
        .any(|(t, k, _)| *k == EpisodeEvent::GOAL_REACHED && *t >= t_cut && *t <= t_progress);
    // NaN (no pose seen) fails too.
    let progressed = d_progress <= d_cut - PROGRESS_WHILE_DOWN_M;
    if !reached && !progressed {
        return Err(format!(
            "with the link down the robot did not get {PROGRESS_WHILE_DOWN_M} m closer to its \
             goal: {d_cut:.2} m at {t_cut:.2} s, {d_progress:.2} m at {t_progress:.2} s"
        ));
    }
    // The short cut keeps the Orin's writer matched (DDS retries); the long one must outlast
    // the lease, so the weights' writer is gone for the NUC's participants too.
    if long {
        subs.until(
            &mut seen,
            &orins,
            LEASE_WAIT,
            "DDS forgetting the Orin (lease)",
            |_| subs.weights.publisher_count() == 0,
        )
        .await?;
        // This observer's lease ran out first; the planner's participant, checking on its own
        // 2 s period, may still hold the Orin for a moment, and a link back in that moment
        // tests no rediscovery at all.
        let forgotten = Instant::now();
        subs.until(
            &mut seen,
            &orins,
            WAIT,
            "every NUC participant's lease check",
            |_| forgotten.elapsed() >= LEASE_CHECKS,
        )
        .await?;
    } else if subs.weights.publisher_count() == 0 {
        return Err("after a short cut the Orin's writer was no longer matched".into());
    }
    let t_restore = seen.sim_time_s;
    if let Some((s, f, m)) = seen
        .statuses
        .iter()
        .find(|(s, f, _)| *s >= t_fallback && *s <= t_restore && *f != InForce::Fallback)
    {
        return Err(format!(
            "with the link down, a status at {s:.2} s said {f:?}: {m}"
        ));
    }
    let down_wall_s = cut_wall.elapsed().as_secs_f64();

    // 3. The link back: DDS finds the Orin again and its weights are used again.
    ip(&["-n", orin, "link", "set", "veth-orin", "up"])?;
    let restore_wall = Instant::now();
    subs.until(
        &mut seen,
        &orins,
        WAIT,
        "the Orin's weights in force again after the link came back",
        |s| s.first_status_since(t_restore, InForce::Orins).is_some(),
    )
    .await?;
    let back_wall_s = restore_wall.elapsed().as_secs_f64();
    let t_back = seen
        .first_status_since(t_restore, InForce::Orins)
        .unwrap_or(f64::NAN);

    // Safety over the whole run: no active collision.
    let collisions: Vec<String> = seen
        .events
        .iter()
        .filter(|(_, k, _)| *k == EpisodeEvent::COLLISION)
        .map(|(t, _, d)| format!("{t:.2} s: {d}"))
        .collect();
    if !collisions.is_empty() {
        return Err(format!("active collisions: {}", collisions.join("; ")));
    }
    for p in procs.iter_mut() {
        if let Ok(Some(s)) = p.child.try_wait() {
            return Err(format!("{} exited early with {s}", p.name));
        }
    }
    println!(
        "measured: orin weights in force at {t_policy:.2} s sim ({policy_wall_s:.1} s wall after start); \
         cut at {t_cut:.2} s; fallback at {t_fallback:.2} s ({after_last:.2} s after the last weights, \
         {:.2} s after the cut); distance to goal {d_cut:.2} -> {d_progress:.2} m in {LINK_DOWN_S} s down, link down \
         ({down_wall_s:.1} s wall); restored at {t_restore:.2} s; orin weights again at {t_back:.2} s \
         ({:.2} s sim, {back_wall_s:.2} s wall after the restore); statuses {}, collisions 0",
        t_fallback - t_cut,
        t_back - t_restore,
        seen.statuses.len()
    );
    for p in procs.iter_mut() {
        let _ = p.interrupt();
    }
    Ok(())
}

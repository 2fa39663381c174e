//! System tests over real DDS. Every case runs in its own network and PID namespace
//! (`tools/netns-run.sh`: loopback only, a random `ROS_DOMAIN_ID`), so cases cannot hear each
//! other or the network, and whatever a case leaves running dies with its namespace.
//!
//! This binary is its own harness: without `SWAN_DDS_CASE` it re-runs itself once per case
//! inside a fresh namespace (with a hard time limit) and reports like libtest; with
//! `SWAN_DDS_CASE=name` it is that case, inside the namespace.
//!
//! Needs root (namespaces) and, for the Cyclone DDS interop cases, the test Python
//! environment: `export SWAN_PYTHON=$(tools/python-env.sh)`. Missing either is a failure.
//!
//! The harness (namespaces, child processes) is in `support/`.

mod support;

use std::path::Path;
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

use support::*;
use swan_msgs::RosMessage;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::PlannerWeights;
use swan_ros::Qos;

const CASES: &[Case] = &[
    Case {
        name: "talker_to_echo_over_dds_and_clean_sigint_exit",
        run: talker_to_echo,
        needs_python: false,
    },
    Case {
        name: "latched_topic_reaches_a_late_joiner",
        run: latched_late_joiner,
        needs_python: false,
    },
    Case {
        name: "use_sim_time_rate_loop_follows_a_fast_clock",
        run: sim_time_follows_fast_clock,
        needs_python: false,
    },
    Case {
        name: "use_sim_time_rate_loop_restarts_when_clock_loops",
        run: sim_time_clock_loop,
        needs_python: false,
    },
    Case {
        name: "remap_and_namespace_move_the_topic",
        run: remap_and_namespace,
        needs_python: false,
    },
    Case {
        name: "two_hosts_over_veth_with_interface_selection",
        run: two_hosts,
        needs_python: false,
    },
    Case {
        name: "ros_domain_id_separates_nodes",
        run: domains_are_separate,
        needs_python: false,
    },
    Case {
        name: "bad_domain_id_is_a_clear_error",
        run: bad_domain_id,
        needs_python: false,
    },
    Case {
        name: "headless_sim_scans_at_10hz_of_sim_time_and_drives_on_cmd_vel",
        run: headless_sim_scans_and_drives,
        needs_python: false,
    },
    Case {
        name: "tf_listener_follows_the_simulators_frames",
        run: tf_listener_follows_sim,
        needs_python: false,
    },
    Case {
        name: "headless_sim_brakes_when_cmd_vel_goes_stale",
        run: headless_sim_brakes_on_stale_cmd_vel,
        needs_python: false,
    },
    Case {
        name: "interop_laserscan_swan_to_cyclone",
        run: || swan_to_cyclone::<LaserScan>("laserscan", "/scan", swan_scan),
        needs_python: true,
    },
    Case {
        name: "interop_laserscan_cyclone_to_swan",
        run: || cyclone_to_swan::<LaserScan>("laserscan", "/scan"),
        needs_python: true,
    },
    Case {
        name: "malformed_samples_from_cyclone_are_errors_not_crashes",
        run: malformed_from_cyclone,
        needs_python: true,
    },
    Case {
        name: "drain_counts_malformed_samples_and_reads_the_rest",
        run: drain_from_cyclone,
        needs_python: true,
    },
    Case {
        name: "interop_planner_weights_swan_to_cyclone",
        run: || swan_to_cyclone::<PlannerWeights>("weights", "/st_planner/weights", swan_weights),
        needs_python: true,
    },
    Case {
        name: "interop_planner_weights_cyclone_to_swan",
        run: || cyclone_to_swan::<PlannerWeights>("weights", "/st_planner/weights"),
        needs_python: true,
    },
];

fn main() -> ExitCode {
    harness(CASES)
}

// ---------------------------------------------------------------------------------------------
// Cases: Swan processes only

fn talker_to_echo() -> CaseResult {
    let mut talker = Proc::spawn(&bin("swan_talker"), &[])?;
    let mut echo = Proc::spawn(
        &bin("swan_echo"),
        &[
            "/scan",
            "sensor_msgs/msg/LaserScan",
            "--count",
            "5",
            "--timeout-s",
            &timeout_arg(),
        ],
    )?;
    let s = echo.wait(WAIT + Duration::from_secs(10))?;
    expect_success(&mut echo, s)?;
    let lines: Vec<String> = echo
        .out_seen
        .iter()
        .filter(|l| l.contains("LaserScan"))
        .cloned()
        .collect();
    if lines.len() != 5
        || !lines
            .iter()
            .all(|l| l.contains("beams=1080") && l.contains("frame=laser_front"))
    {
        return Err(format!("expected 5 scans of 1080 beams\n{}", echo.report()));
    }
    let st = stamps(&lines);
    if st.windows(2).any(|w| w[1] <= w[0]) {
        return Err(format!("stamps not increasing: {st:?}"));
    }
    let s = talker.interrupt()?;
    expect_success(&mut talker, s)
}

fn latched_late_joiner() -> CaseResult {
    let mut talker = Proc::spawn(
        &bin("swan_talker"),
        &[
            "--ros-args",
            "-p",
            "qos:=latched",
            "-p",
            "max_count:=3",
            "-p",
            "rate_hz:=20",
            "-r",
            "scan:=/map_like",
        ],
    )?;
    let line = talker.wait_for_stderr("staying up", WAIT)?;
    let last: i64 = line
        .split("last stamp ")
        .nth(1)
        .and_then(|r| r.split(';').next())
        .and_then(|n| n.trim().parse().ok())
        .ok_or_else(|| format!("no stamp in `{line}`"))?;
    // Joins after the last sample was published: only durability can bring it. RustDDS may
    // also deliver older retained samples first; the newest must arrive, and arrive last.
    let mut echo = Proc::spawn(
        &bin("swan_echo"),
        &[
            "/map_like",
            "sensor_msgs/LaserScan",
            "--qos",
            "latched",
            "--count",
            "3",
            "--timeout-s",
            "4",
        ],
    )?;
    let _ = echo.wait(Duration::from_secs(15))?;
    let got = stamps(&echo.out_seen);
    let want = last as f64 * 1e-9;
    if got.is_empty() || (got[got.len() - 1] - want).abs() > 1e-6 || got.len() > 3 {
        return Err(format!(
            "late joiner got stamps {got:?}, want the last one {want} last\n{}",
            echo.report()
        ));
    }
    // What a launch system or systemd sends: the node must leave cleanly and exit 0.
    let s = talker.signal("-TERM")?;
    expect_success(&mut talker, s)
}

fn sim_time_follows_fast_clock() -> CaseResult {
    // 5x real time, a /clock message every 2 ms of wall time (10 ms of sim time).
    let mut clock = Proc::spawn(
        &bin("swan_clock"),
        &[
            "--ros-args",
            "-p",
            "speed:=5.0",
            "-p",
            "start_s:=5000",
            "-p",
            "publish_rate_hz:=500",
        ],
    )?;
    let mut talker = Proc::spawn(
        &bin("swan_talker"),
        &[
            "--ros-args",
            "-p",
            "use_sim_time:=true",
            "-p",
            "qos:=reliable",
        ],
    )?;
    let mut echo = Proc::spawn(
        &bin("swan_echo"),
        &[
            "/scan",
            "sensor_msgs/LaserScan",
            "--qos",
            "reliable",
            "--count",
            "30",
            "--timeout-s",
            &timeout_arg(),
        ],
    )?;
    let s = echo.wait(WAIT + Duration::from_secs(10))?;
    expect_success(&mut echo, s)?;
    let st = stamps(&echo.out_seen);
    if st.len() != 30 || st.iter().any(|&t| !(5000.0..6000.0).contains(&t)) {
        return Err(format!("stamps must be sim time from 5000 s: {st:?}"));
    }
    // 10 Hz of *sim* time: 0.1 s apart. A wall-clock loop would give 0.5 s of sim time.
    let gaps: Vec<f64> = st.windows(2).map(|w| w[1] - w[0]).collect();
    let mean = (st[29] - st[0]) / 29.0;
    // Ticks sit on a 0.1 s grid and never come early; each may be late (the /clock spacing,
    // plus the wall-clock scheduling of a loaded machine, times the speed-up), so a late tick
    // followed by one on time gives a short gap: gaps are only bounded against repeated or
    // skipped ticks.
    let early = (0..30).any(|k| st[k] - st[0] < k as f64 * 0.1 - 0.03);
    if !(0.095..0.12).contains(&mean) || early || gaps.iter().any(|&g| !(0.005..0.35).contains(&g))
    {
        return Err(format!(
            "expected ticks 0.1 s of sim time apart, mean {mean}: {gaps:?}"
        ));
    }
    for p in [&mut talker, &mut clock] {
        let s = p.interrupt()?;
        expect_success(p, s)?;
    }
    Ok(())
}

fn sim_time_clock_loop() -> CaseResult {
    // The clock loops every 2 s of sim time (a looping bag); the loop must restart, not hang.
    let mut clock = Proc::spawn(
        &bin("swan_clock"),
        &[
            "--ros-args",
            "-p",
            "speed:=4.0",
            "-p",
            "start_s:=100",
            "-p",
            "loop_after_s:=2.0",
            "-p",
            "publish_rate_hz:=400",
        ],
    )?;
    let mut talker = Proc::spawn(
        &bin("swan_talker"),
        &[
            "--ros-args",
            "-p",
            "use_sim_time:=true",
            "-p",
            "qos:=reliable",
        ],
    )?;
    let mut echo = Proc::spawn(
        &bin("swan_echo"),
        &[
            "/scan",
            "sensor_msgs/LaserScan",
            "--qos",
            "reliable",
            "--count",
            "45",
            "--timeout-s",
            &timeout_arg(),
        ],
    )?;
    let s = echo.wait(WAIT + Duration::from_secs(10))?;
    expect_success(&mut echo, s)?;
    let st = stamps(&echo.out_seen);
    let jumps: Vec<usize> = (1..st.len()).filter(|&i| st[i] < st[i - 1]).collect();
    let Some(&first_jump) = jumps.first() else {
        return Err(format!(
            "45 ticks over more than 4 s of sim time, but no jump back: {st:?}"
        ));
    };
    if st.len() - first_jump < 5 || st.iter().any(|&t| !(100.0..=102.1).contains(&t)) {
        return Err(format!(
            "ticks must continue in [100, 102] after a loop: {st:?}"
        ));
    }
    talker.wait_for_stderr("time jumped back", Duration::from_secs(5))?;
    for p in [&mut talker, &mut clock] {
        let s = p.interrupt()?;
        expect_success(p, s)?;
    }
    Ok(())
}

fn remap_and_namespace() -> CaseResult {
    let mut talker = Proc::spawn(
        &bin("swan_talker"),
        &[
            "--ros-args",
            "-r",
            "__ns:=/robot1",
            "-r",
            "scan:=scan_front",
            "-p",
            "frame_id:=laser_x",
        ],
    )?;
    let mut echo = Proc::spawn(
        &bin("swan_echo"),
        &[
            "/robot1/scan_front",
            "sensor_msgs/LaserScan",
            "--count",
            "2",
            "--timeout-s",
            &timeout_arg(),
        ],
    )?;
    let s = echo.wait(WAIT + Duration::from_secs(10))?;
    expect_success(&mut echo, s)?;
    if !echo.out_seen.iter().all(|l| l.contains("frame=laser_x")) || echo.out_seen.len() < 2 {
        return Err(format!(
            "expected scans from the remapped talker\n{}",
            echo.report()
        ));
    }
    let s = talker.interrupt()?;
    expect_success(&mut talker, s)
}

fn two_hosts() -> CaseResult {
    let tag = std::process::id();
    let hosts = Hosts {
        names: [format!("swan-nuc-{tag}"), format!("swan-orin-{tag}")],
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
        (nuc, "veth-nuc", "10.77.0.1/24"),
        (orin, "veth-orin", "10.77.0.2/24"),
    ] {
        ip(&["-n", n, "addr", "add", addr, "dev", dev])?;
        ip(&["-n", n, "link", "set", dev, "up"])?;
        ip(&["-n", n, "link", "set", "lo", "up"])?;
    }
    // The talker names its interface, the echo gives its address: both forms of the setting.
    let talker_bin = bin("swan_talker").to_string_lossy().into_owned();
    let echo_bin = bin("swan_echo").to_string_lossy().into_owned();
    let mut talker = Proc::spawn(
        Path::new("ip"),
        &[
            "netns",
            "exec",
            nuc,
            "env",
            "SWAN_DDS_INTERFACES=veth-nuc",
            &talker_bin,
        ],
    )?;
    let mut echo = Proc::spawn(
        Path::new("ip"),
        &[
            "netns",
            "exec",
            orin,
            "env",
            "SWAN_DDS_INTERFACES=10.77.0.2",
            &echo_bin,
            "/scan",
            "sensor_msgs/LaserScan",
            "--count",
            "3",
            "--timeout-s",
            &timeout_arg(),
        ],
    )?;
    let s = echo.wait(WAIT + Duration::from_secs(10))?;
    expect_success(&mut echo, s)?;
    if stamps(&echo.out_seen).len() != 3 {
        return Err(format!(
            "expected 3 scans across the veth link\n{}",
            echo.report()
        ));
    }
    let s = talker.interrupt()?;
    expect_success(&mut talker, s)?;
    // The setting also fences: a talker kept to its loopback is not heard across the link.
    let mut talker = Proc::spawn(
        Path::new("ip"),
        &[
            "netns",
            "exec",
            nuc,
            "env",
            "SWAN_DDS_INTERFACES=lo",
            &talker_bin,
        ],
    )?;
    let mut echo = Proc::spawn(
        Path::new("ip"),
        &[
            "netns",
            "exec",
            orin,
            "env",
            "SWAN_DDS_INTERFACES=veth-orin",
            &echo_bin,
            "/scan",
            "sensor_msgs/LaserScan",
            "--count",
            "1",
            "--timeout-s",
            "4",
        ],
    )?;
    let s = echo.wait(Duration::from_secs(15))?;
    if s.success() || !stamps(&echo.out_seen).is_empty() {
        return Err(format!(
            "a loopback-only talker was heard on another host\n{}",
            echo.report()
        ));
    }
    let s = talker.interrupt()?;
    expect_success(&mut talker, s)?;
    drop(hosts);
    Ok(())
}

fn domains_are_separate() -> CaseResult {
    let mine = std::env::var("ROS_DOMAIN_ID").map_err(|_| "netns-run.sh sets ROS_DOMAIN_ID")?;
    let mine: u16 = mine.parse().map_err(|e| format!("ROS_DOMAIN_ID: {e}"))?;
    let other = (mine + 1).to_string();
    let talker_bin = bin("swan_talker");
    let mut talker = Proc::spawn(
        Path::new("env"),
        &[
            &format!("ROS_DOMAIN_ID={other}"),
            &talker_bin.to_string_lossy(),
        ],
    )?;
    let echo_bin = bin("swan_echo").to_string_lossy().into_owned();
    let echo_args = [
        "/scan",
        "sensor_msgs/LaserScan",
        "--count",
        "1",
        "--timeout-s",
    ];
    // Same machine, same topic, another domain: nothing arrives.
    let mut deaf = Proc::spawn(Path::new(&echo_bin), &[&echo_args[..], &["4"]].concat())?;
    let s = deaf.wait(Duration::from_secs(15))?;
    if s.success() || !stamps(&deaf.out_seen).is_empty() {
        return Err(format!(
            "heard domain {other} from domain {mine}\n{}",
            deaf.report()
        ));
    }
    // The talker's own domain hears it.
    let t = timeout_arg();
    let mut echo = Proc::spawn(
        Path::new("env"),
        &[
            &[format!("ROS_DOMAIN_ID={other}").as_str(), echo_bin.as_str()][..],
            &echo_args[..],
            &[t.as_str()],
        ]
        .concat(),
    )?;
    let s = echo.wait(WAIT + Duration::from_secs(10))?;
    expect_success(&mut echo, s)?;
    let s = talker.interrupt()?;
    expect_success(&mut talker, s)
}

fn bad_domain_id() -> CaseResult {
    let out = Command::new(bin("swan_talker"))
        .env("ROS_DOMAIN_ID", "999")
        .output()
        .map_err(|e| e.to_string())?;
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.success() || !err.contains("ROS_DOMAIN_ID=`999`") || !err.contains("[0, 232]") {
        return Err(format!(
            "want a failure naming the value and range, got {}: {err}",
            out.status
        ));
    }
    let out = Command::new(bin("swan_talker"))
        .env("SWAN_DDS_INTERFACES", "eth9")
        .output()
        .map_err(|e| e.to_string())?;
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.success() || !err.contains("eth9") || !err.contains("lo") {
        return Err(format!(
            "want a failure naming the interface and the ones there are, got {}: {err}",
            out.status
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Cases: interop with Cyclone DDS (an independent implementation)

fn peer(role: &str, ty: &str, topic: &str, count: usize) -> Result<Proc, String> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/cyclone_peer.py");
    let script = script.to_string_lossy().into_owned();
    Proc::spawn(
        &python(),
        &[
            &script,
            role,
            ty,
            "--topic",
            topic,
            "--count",
            &count.to_string(),
            "--timeout-s",
            &timeout_arg(),
        ],
    )
}

fn swan_scan(i: usize) -> LaserScan {
    let n = 1080;
    LaserScan {
        header: swan_msgs::convert::header(
            swan_common::Time::from_nanos(1_000_000_000_000 + i as i64 * 100_000_000),
            "swan_laser",
        ),
        angle_min: -2.0,
        angle_max: 2.0,
        angle_increment: 4.0 / (n as f32 - 1.0),
        time_increment: 1e-5,
        scan_time: 0.1,
        range_min: 0.1,
        range_max: 25.0,
        ranges: (0..n)
            .map(|j| {
                if j == 3 {
                    f32::INFINITY
                } else {
                    0.5 + (j % 97) as f32 * 0.1 + i as f32
                }
            })
            .collect(),
        intensities: (0..n).map(|j| (j % 5) as f32).collect(),
    }
}

fn swan_weights(i: usize) -> PlannerWeights {
    PlannerWeights {
        header: swan_msgs::convert::header(
            swan_common::Time::from_nanos(7_000_000_123 + i as i64),
            "base_link",
        ),
        w_time: 1.0,
        w_feasibility: 2.0 + i as f64,
        w_yaw_rate: 0.2,
        w_static: 5.0,
        w_dynamic: 0.01 * i as f64,
        source: (i % 3) as u8,
        reason: format!("swan sample {i} ünïcode"),
    }
}

fn decode_hex<M: RosMessage>(line: &str, prefix: &str) -> Result<M, String> {
    let hex = line
        .strip_prefix(prefix)
        .ok_or_else(|| format!("unexpected line `{line}`"))?;
    if hex.len() % 2 != 0 {
        return Err(format!("odd hex length in `{line}`"));
    }
    let bytes: Result<Vec<u8>, _> = (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16))
        .collect();
    let bytes = bytes.map_err(|e| format!("bad hex: {e}"))?;
    swan_msgs::decode::<M>(&bytes)
        .map_err(|e| format!("cannot decode Cyclone's bytes as {}: {e}", M::type_name()))
}

const COUNT: usize = 5;

/// More than one heartbeat period of an idle RustDDS writer (1 s).
const HEARTBEAT_WAIT: Duration = Duration::from_millis(1500);

fn swan_to_cyclone<M: RosMessage + PartialEq>(
    ty: &str,
    topic: &str,
    make: fn(usize) -> M,
) -> CaseResult {
    let mut sub = peer("sub", ty, topic, COUNT)?;
    let sent: Vec<M> = (0..COUNT).map(make).collect();
    let rt = runtime()?;
    let publish = rt.block_on(async {
        let node = swan_node("interop_pub")?;
        let publisher = node
            .publisher::<M>(topic, Qos::reliable())
            .map_err(|e| e.to_string())?;
        publisher
            .wait_for_subscriptions(1, WAIT)
            .await
            .map_err(|e| e.to_string())?;
        // Our side has matched Cyclone's reader; its side must have matched us too, or the
        // first samples are not for it (volatile durability).
        sub.wait_for_stderr("matched", WAIT)?;
        // And it should have heard a heartbeat from our writer: that is when a reliable reader
        // syncs with a writer, and a volatile one may take whatever came before as history it
        // need not repair (sample 0 went missing now and then, never a later one). An idle
        // RustDDS writer heartbeats once a second (`HEARTBEAT_PERIOD_SLOW`); neither side has
        // an API to see that happen.
        tokio::time::sleep(HEARTBEAT_WAIT).await;
        for m in &sent {
            publisher
                .publish(m.clone())
                .await
                .map_err(|e| e.to_string())?;
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        // Stay until the reader is done (reliable: repairs may still be in flight).
        let deadline = Instant::now() + WAIT;
        while sub.child.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        drop(publisher);
        Ok::<(), String>(())
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    publish.map_err(|e| format!("{e}\n{}", sub.report()))?;
    let s = sub.wait(Duration::from_secs(10))?;
    expect_success(&mut sub, s)?;
    let got: Vec<M> = sub
        .out_seen
        .iter()
        .filter(|l| l.starts_with("sample "))
        .map(|l| decode_hex::<M>(l, "sample "))
        .collect::<Result<_, _>>()?;
    if got != sent {
        // Which ones, in order of sending: a lost first sample (discovery still settling on
        // Cyclone's side) and a garbled one call for different fixes.
        let missing: Vec<usize> = (0..sent.len())
            .filter(|i| !got.contains(&sent[*i]))
            .collect();
        let foreign = got.iter().filter(|m| !sent.contains(m)).count();
        return Err(format!(
            "Cyclone received {} of the {} samples sent: missing (by index) {missing:?}, {foreign} \
             received that were never sent\n{}",
            got.len(),
            sent.len(),
            sub.report()
        ));
    }
    Ok(())
}

fn cyclone_to_swan<M: RosMessage + PartialEq>(ty: &str, topic: &str) -> CaseResult {
    cyclone_to_swan_with::<M>("pub", ty, topic, Read::Recv).map(|_| ())
}

/// Samples that claim to be LaserScans but end where a 4e9-element `ranges` should start:
/// each must be a `RecvError` (no panic, no 16 GB allocation), and the valid scans after
/// them must still arrive intact.
fn malformed_from_cyclone() -> CaseResult {
    let errors =
        cyclone_to_swan_with::<LaserScan>("pub-malformed-first", "laserscan", "/scan", Read::Recv)?;
    if errors.is_empty()
        || !errors
            .iter()
            .all(|e| e.contains("/scan") && e.contains("deserializ"))
    {
        return Err(format!(
            "want the malformed samples reported as decode errors on /scan: {errors:?}"
        ));
    }
    Ok(())
}

/// `Subscription::drain_into`, as the node binaries read their inputs each cycle: the
/// malformed samples come to the error side, every good one to the message side, in order.
fn drain_from_cyclone() -> CaseResult {
    let errors = cyclone_to_swan_with::<LaserScan>(
        "pub-malformed-first",
        "laserscan",
        "/scan",
        Read::Drain,
    )?;
    if errors.is_empty() || !errors.iter().all(|e| e.contains("/scan")) {
        return Err(format!(
            "want the malformed samples as errors on /scan: {errors:?}"
        ));
    }
    Ok(())
}

/// How a case reads its subscription.
#[derive(Clone, Copy, PartialEq)]
enum Read {
    /// `recv().await`, one sample at a time.
    Recv,
    /// `drain_into` every 20 ms, as a node's cycle does.
    Drain,
}

/// Receives `COUNT` samples from the Cyclone peer in `role`; returns the errors reported on
/// the way (bad samples).
fn cyclone_to_swan_with<M: RosMessage + PartialEq>(
    role: &str,
    ty: &str,
    topic: &str,
    read: Read,
) -> Result<Vec<String>, String> {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let node = swan_node("interop_sub")?;
        let sub = node
            .subscription::<M>(topic, Qos::reliable())
            .map_err(|e| e.to_string())?;
        let mut publisher = peer(role, ty, topic, COUNT)?;
        let mut got = Vec::new();
        let mut errors = Vec::new();
        let deadline = tokio::time::Instant::now() + WAIT;
        while read == Read::Drain && got.len() < COUNT {
            if tokio::time::Instant::now() > deadline {
                return Err(format!(
                    "drained {} of {COUNT}\n{}",
                    got.len(),
                    publisher.report()
                ));
            }
            let mut sink = (&mut got, &mut errors);
            sub.drain_into(
                &mut sink,
                |(g, _), m| g.push(m),
                |(_, e), err| e.push(err.to_string()),
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        while got.len() < COUNT {
            match tokio::time::timeout_at(deadline, sub.recv()).await {
                Ok(Ok(r)) => got.push(r.msg),
                Ok(Err(e)) if role == "pub" => return Err(format!("{e}\n{}", publisher.report())),
                Ok(Err(e)) => errors.push(e.to_string()),
                Err(_) => {
                    return Err(format!(
                        "received {} of {COUNT}\n{}",
                        got.len(),
                        publisher.report()
                    ));
                }
            }
        }
        let s = publisher.wait(Duration::from_secs(15))?;
        expect_success(&mut publisher, s)?;
        let sent: Vec<M> = publisher
            .out_seen
            .iter()
            .filter(|l| l.starts_with("sent "))
            .map(|l| decode_hex::<M>(l, "sent "))
            .collect::<Result<_, _>>()?;
        if got != sent {
            return Err(format!(
                "Swan received samples that differ from what Cyclone sent:\n{got:?}\nvs\n{sent:?}"
            ));
        }
        Ok(errors)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

// ---------------------------------------------------------------------------------------------
// Cases: the simulator node

/// Starts `headless_sim` on the training world, 4x faster than real time, one long episode.
fn start_sim(extra: &[&str]) -> Result<Proc, String> {
    let mut args = vec![
        "--ros-args",
        "-p",
        "real_time_factor:=4.0",
        "-p",
        "episodes:=1",
        "-p",
        "sim.episode.time_limit_s:=600.0",
        "-p",
        "sim.scene_file:=training",
    ];
    args.extend_from_slice(extra);
    Proc::spawn(&bin("headless_sim"), &args)
}

/// The odometry received so far, as (stamp s, x m, forward speed m/s).
fn odom_samples(
    sub: &swan_ros::Subscription<swan_msgs::nav_msgs::Odometry>,
) -> Result<Vec<(f64, f64, f64)>, String> {
    let mut out = Vec::new();
    while let Some(r) = sub.try_recv().map_err(|e| e.to_string())? {
        let o = swan_msgs::convert::odometry_from_msg(&r.msg).map_err(|e| e.to_string())?;
        out.push((o.stamp.as_secs_f64(), o.pose.x_m, o.velocity_mps.x));
    }
    Ok(out)
}

fn headless_sim_scans_and_drives() -> CaseResult {
    use swan_msgs::geometry_msgs::Twist;
    use swan_msgs::nav_msgs::Odometry;
    let rt = runtime()?;
    let result = rt.block_on(async {
        let node = swan_node("sim_check")?;
        let scans = node
            .subscription::<LaserScan>("/scan_front", Qos::sensor_data().with_depth(100))
            .map_err(|e| e.to_string())?;
        let odom = node
            .subscription::<Odometry>("/odom", Qos::reliable().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let cmd = node
            .publisher::<Twist>("/cmd_vel", Qos::reliable())
            .map_err(|e| e.to_string())?;
        let mut sim = start_sim(&[])?;
        scans
            .wait_for_publishers(1, WAIT)
            .await
            .map_err(|e| format!("{e}\n{}", sim.report()))?;
        // 20 consecutive scans: stamps 0.1 s apart in simulated time.
        let mut st = Vec::new();
        while st.len() < 20 {
            match tokio::time::timeout(WAIT, scans.recv()).await {
                Ok(Ok(r)) => {
                    if r.msg.header.frame_id != "laser_front" || r.msg.ranges.len() < 100 {
                        return Err(format!("unexpected scan {:?}", r.msg.header));
                    }
                    st.push(swan_msgs::convert::time_from_msg(&r.msg.header.stamp).as_secs_f64());
                }
                Ok(Err(e)) => return Err(e.to_string()),
                Err(_) => return Err(format!("only {} scans\n{}", st.len(), sim.report())),
            }
        }
        for w in st.windows(2) {
            if ((w[1] - w[0]) - 0.1).abs() > 1e-6 {
                return Err(format!("scan stamps not 0.1 s apart in sim time: {st:?}"));
            }
        }
        // At rest without commands.
        let before = odom_samples(&odom)?;
        if before.iter().any(|s| s.2.abs() > 1e-6) {
            return Err(format!("moved without a command: {before:?}"));
        }
        // Drive forward for 2 s of sim time.
        let mut drive = Twist::default();
        drive.linear.x = 0.5;
        let mut samples = Vec::new();
        let deadline = tokio::time::Instant::now() + WAIT;
        loop {
            cmd.publish(drive).await.map_err(|e| e.to_string())?;
            tokio::time::sleep(Duration::from_millis(20)).await;
            samples.extend(odom_samples(&odom)?);
            let moved = samples.iter().map(|s| s.1).fold(0.0_f64, f64::max);
            if moved > 0.5 {
                break;
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!(
                    "the robot did not move on /cmd_vel: {:?}\n{}",
                    samples.last(),
                    sim.report()
                ));
            }
        }
        let top = samples.iter().map(|s| s.2).fold(0.0_f64, f64::max);
        if !(0.3..=0.55).contains(&top) {
            return Err(format!("forward speed {top} m/s for a 0.5 m/s command"));
        }
        let s = sim.interrupt()?;
        expect_success(&mut sim, s)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

fn headless_sim_brakes_on_stale_cmd_vel() -> CaseResult {
    use swan_msgs::geometry_msgs::Twist;
    use swan_msgs::nav_msgs::Odometry;
    let rt = runtime()?;
    let result = rt.block_on(async {
        let node = swan_node("sim_check")?;
        let odom = node
            .subscription::<Odometry>("/odom", Qos::reliable().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let cmd = node
            .publisher::<Twist>("/cmd_vel", Qos::reliable())
            .map_err(|e| e.to_string())?;
        let mut sim = start_sim(&["-p", "cmd_vel_timeout_s:=0.3"])?;
        odom.wait_for_publishers(1, WAIT)
            .await
            .map_err(|e| format!("{e}\n{}", sim.report()))?;
        cmd.wait_for_subscriptions(1, WAIT)
            .await
            .map_err(|e| e.to_string())?;
        let mut drive = Twist::default();
        drive.linear.x = 0.6;
        let mut samples = Vec::new();
        let deadline = tokio::time::Instant::now() + WAIT;
        while samples
            .iter()
            .map(|s: &(f64, f64, f64)| s.2)
            .fold(0.0, f64::max)
            < 0.4
        {
            cmd.publish(drive).await.map_err(|e| e.to_string())?;
            tokio::time::sleep(Duration::from_millis(20)).await;
            samples.extend(odom_samples(&odom)?);
            if tokio::time::Instant::now() > deadline {
                return Err(format!("never got up to speed\n{}", sim.report()));
            }
        }
        // Silence: the base must brake to a stop on its own.
        let last_cmd = samples.last().map_or(0.0, |s| s.0);
        let deadline = tokio::time::Instant::now() + WAIT;
        loop {
            tokio::time::sleep(Duration::from_millis(50)).await;
            samples.extend(odom_samples(&odom)?);
            if let Some(&(t, _, v)) = samples.last()
                && t > last_cmd + 3.0
            {
                if v.abs() > 1e-3 {
                    return Err(format!(
                        "still moving at {v} m/s 3 s after the last command"
                    ));
                }
                break;
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!(
                    "no odometry after the commands stopped\n{}",
                    sim.report()
                ));
            }
        }
        let s = sim.interrupt()?;
        expect_success(&mut sim, s)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

fn tf_listener_follows_sim() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let node = swan_node("tf_check")?;
        let tf = swan_ros::TfListener::new(&node, 10.0).map_err(|e| e.to_string())?;
        let mut sim = start_sim(&[])?;
        let deadline = tokio::time::Instant::now() + WAIT;
        // The lidar mounts (static) and the robot in map and odom (dynamic, at 50 Hz).
        loop {
            let mount = tf.lookup("base_link", "laser_front", swan_common::Time::ZERO);
            let odom = tf.lookup("odom", "base_link", swan_common::Time::from_secs_f64(1.0));
            let map = tf.lookup("map", "laser_rear", swan_common::Time::from_secs_f64(1.0));
            if let (Ok(m), Ok(_), Ok(r)) = (&mount, &odom, &map) {
                if !((m.x_m - 0.8).abs() < 1e-9 && (m.y_m - 0.3).abs() < 1e-9) {
                    return Err(format!("laser_front mount {m:?}"));
                }
                // Training world: the robot starts somewhere inside the two 24 m corridors.
                if !(r.x_m.abs() < 13.0 && r.y_m.abs() < 13.0) {
                    return Err(format!("laser_rear in map at {r:?}"));
                }
                break;
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!(
                    "no frames: {mount:?} {odom:?} {map:?}\n{}",
                    sim.report()
                ));
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let s = sim.interrupt()?;
        expect_success(&mut sim, s)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

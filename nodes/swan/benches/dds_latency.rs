//! DDS publish-to-receive latency of a 1080-beam `sensor_msgs/LaserScan` between two
//! processes on loopback, through the Swan runtime (ros2-client/RustDDS), sensor-data QoS.
//!
//! `cargo bench -p swan --bench dds_latency` (env `SWAN_BENCH_SAMPLES`, default 2000;
//! `SWAN_BENCH_RATE_HZ`, default 200). Runs inside its own network namespace when it can
//! (`tools/netns-run.sh`), else on the host's loopback with a random domain.
//!
//! Latency is receive time minus the stamp the publisher wrote just before `publish`, both
//! from the same host clock, so it covers serialisation, the UDP hop, the receiving event
//! loop, deserialisation and the wake-up of the receiving task.

use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use futures::StreamExt;
use swan::synthetic::RoomLidar;
use swan_common::Time;
use swan_msgs::convert;
use swan_msgs::sensor_msgs::LaserScan;
use swan_ros::{Clock, DdsConfig, Node, Qos};

#[path = "../tests/support/mod.rs"]
mod support;

const TOPIC: &str = "/bench/scan";
const WARM_UP: usize = 100;

fn env_usize(key: &str, default: usize) -> usize {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(default)
}

fn main() -> ExitCode {
    let result = match std::env::var("SWAN_BENCH_ROLE").as_deref() {
        Ok("publisher") => publisher(),
        Ok("receiver") => receiver(),
        _ => outer(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dds_latency: {e}");
            ExitCode::FAILURE
        }
    }
}

fn outer() -> Result<(), String> {
    support::rerun_bench_isolated("receiver", "dds_latency")
}

fn runtime() -> Result<tokio::runtime::Runtime, String> {
    // As in every node (`NodeContext::run`): two workers.
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| e.to_string())
}

fn node(name: &str) -> Result<Node, String> {
    let dds = DdsConfig::from_env().map_err(|e| e.to_string())?;
    Node::builder(name)
        .dds(dds)
        .build()
        .map_err(|e| e.to_string())
}

fn scan() -> LaserScan {
    let lidar = RoomLidar {
        frame_id: "laser_front".into(),
        beams: 1080,
        fov_rad: 270f64.to_radians(),
        range_min_m: 0.05,
        range_max_m: 30.0,
        room_length_m: 10.0,
        room_width_m: 6.0,
        person_radius_m: 0.25,
        person_speed_mps: 0.8,
        scan_time_s: 0.1,
    };
    convert::scan_to_msg(&lidar.scan(Time::from_secs_f64(8.0)))
}

fn publisher() -> Result<(), String> {
    let total = WARM_UP + env_usize("SWAN_BENCH_SAMPLES", 2000);
    let rate_hz = env_usize("SWAN_BENCH_RATE_HZ", 200);
    let rt = runtime()?;
    let r = rt.block_on(async {
        let node = node("bench_publisher")?;
        let publisher = node
            .publisher::<LaserScan>(TOPIC, Qos::sensor_data())
            .map_err(|e| e.to_string())?;
        publisher
            .wait_for_subscriptions(1, Duration::from_secs(30))
            .await
            .map_err(|e| e.to_string())?;
        // Matching is seen here first; give the reader's side a moment to match back.
        tokio::time::sleep(Duration::from_millis(300)).await;
        let clock = Clock::system();
        let mut msg = scan();
        let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / rate_hz as f64));
        for _ in 0..total {
            tick.tick().await;
            msg.header.stamp = convert::time_to_msg(clock.now());
            publisher
                .publish(msg.clone())
                .await
                .map_err(|e| e.to_string())?;
        }
        // Let the last samples leave before the participant goes.
        tokio::time::sleep(Duration::from_millis(200)).await;
        Ok(())
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    r
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn receiver() -> Result<(), String> {
    let samples = env_usize("SWAN_BENCH_SAMPLES", 2000);
    let total = WARM_UP + samples;
    let rt = runtime()?;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let latencies = rt.block_on(async {
        let node = node("bench_receiver")?;
        let sub = node
            .subscription::<LaserScan>(TOPIC, Qos::sensor_data())
            .map_err(|e| e.to_string())?;
        let mut child = Command::new(&exe)
            .env("SWAN_BENCH_ROLE", "publisher")
            .stdin(Stdio::null())
            .spawn()
            .map_err(|e| format!("cannot start the publisher: {e}"))?;
        let clock = Clock::system();
        let mut latencies = Vec::with_capacity(total);
        let mut beams_ok = true;
        let mut stream = std::pin::pin!(sub.stream());
        let mut idle_since = Instant::now();
        while latencies.len() < total {
            match tokio::time::timeout(Duration::from_millis(500), stream.next()).await {
                Ok(Some(Ok(r))) => {
                    let now = clock.now();
                    let sent = convert::time_from_msg(&r.msg.header.stamp);
                    beams_ok &= r.msg.ranges.len() == 1080;
                    latencies.push(now - sent);
                    idle_since = Instant::now();
                }
                Ok(Some(Err(e))) => eprintln!("{e}"),
                Ok(None) => break,
                Err(_) => {
                    // Best effort may lose samples: stop once the publisher is done and quiet.
                    let done = child.try_wait().ok().flatten().is_some();
                    if done || idle_since.elapsed() > Duration::from_secs(40) {
                        break;
                    }
                }
            }
        }
        let _ = child.kill();
        let _ = child.wait();
        if !beams_ok {
            return Err("received scans without 1080 beams".to_string());
        }
        Ok::<_, String>(latencies)
    })?;
    rt.shutdown_timeout(Duration::from_secs(2));
    if latencies.len() <= WARM_UP {
        return Err(format!("only {} samples arrived", latencies.len()));
    }
    let mut measured: Vec<f64> = latencies[WARM_UP..].iter().map(|s| s * 1e6).collect();
    measured.sort_by(f64::total_cmp);
    let n = measured.len();
    let mean = measured.iter().sum::<f64>() / n as f64;
    println!(
        "dds_latency: LaserScan 1080 beams ({} bytes CDR), sensor-data QoS, 2 processes, loopback",
        swan_msgs::encode(&scan()).len()
    );
    println!(
        "  samples {n} of {samples} (lost {}), mean {mean:.1} us",
        samples.saturating_sub(n)
    );
    println!(
        "  p50 {:.1} us   p90 {:.1} us   p99 {:.1} us   max {:.1} us",
        percentile(&measured, 0.50),
        percentile(&measured, 0.90),
        percentile(&measured, 0.99),
        measured[n - 1]
    );
    let p99 = percentile(&measured, 0.99);
    println!(
        "  goal p99 < 1000 us: {}",
        if p99 < 1000.0 { "met" } else { "NOT met" }
    );
    Ok(())
}

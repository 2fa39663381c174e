//! Scan-to-`/people` latency of the `leg_tracker` node over DDS, against `headless_sim` at
//! real time (training world, two lidars at 10 Hz, 17 people), three processes on loopback.
//!
//! `cargo bench -p swan --bench leg_tracker_latency` (env `SWAN_BENCH_SECONDS`, default
//! 30 wall seconds). Runs inside its own network namespace when it can
//! (`tools/netns-run.sh`), else on the host's loopback with a random domain.
//!
//! Latency of a `/people` message = its receipt time here minus the DDS source timestamp
//! (the simulator's system clock when it wrote it) of the earliest scan it can come from:
//! stamped at most one scan period before the people's stamp (the tracker stamps people with
//! the scan's middle-beam time). Both clocks are this host's, so it covers the scan's
//! serialisation and hop to the tracker, odometry intake, the core update, the people's
//! serialisation and hop back here. With both lidars written back to back, the rear scan's
//! figure also carries the front scan's processing time, as it does on the robot.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use swan_common::Time;
use swan_msgs::convert;
use swan_msgs::people_msgs::People;
use swan_msgs::sensor_msgs::LaserScan;
use swan_ros::{Clock, DdsConfig, Node, Qos};

#[path = "../tests/support/mod.rs"]
mod support;

/// People messages before this much sim time are not measured (start-up, discovery).
const WARM_UP_S: f64 = 3.0;

fn main() -> ExitCode {
    let result = match std::env::var("SWAN_BENCH_ROLE").as_deref() {
        Ok("inner") => inner(),
        _ => outer(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("leg_tracker_latency: {e}");
            ExitCode::FAILURE
        }
    }
}

fn outer() -> Result<(), String> {
    support::rerun_bench_isolated("inner", "leg_tracker_latency")
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn inner() -> Result<(), String> {
    let seconds = std::env::var("SWAN_BENCH_SECONDS")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|s| *s > WARM_UP_S)
        .unwrap_or(30.0);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?;
    let (latencies, without_source, unmatched) = rt.block_on(async {
        let dds = DdsConfig::from_env().map_err(|e| e.to_string())?;
        let node = Node::builder("leg_tracker_latency")
            .dds(dds)
            .build()
            .map_err(|e| e.to_string())?;
        let subs = [
            node.subscription::<LaserScan>("/scan_front", Qos::sensor_data().with_depth(100))
                .map_err(|e| e.to_string())?,
            node.subscription::<LaserScan>("/scan_rear", Qos::sensor_data().with_depth(100))
                .map_err(|e| e.to_string())?,
        ];
        let people = node
            .subscription::<People>("/people", Qos::reliable().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let mut tracker = support::Proc::spawn(
            &support::bin("leg_tracker"),
            &["--ros-args", "-p", "use_sim_time:=true", "-p", "publish_markers:=false"],
        )?;
        people
            .wait_for_publishers(1, support::WAIT)
            .await
            .map_err(|e| format!("{e}\n{}", tracker.report()))?;
        let mut sim = support::Proc::spawn(
            &support::bin("headless_sim"),
            &[
                "--ros-args",
                "-p",
                "real_time_factor:=1.0",
                "-p",
                "episodes:=1",
                "-p",
                "sim.episode.time_limit_s:=600.0",
                "-p",
                "sim.scene_file:=training",
            ],
        )?;
        let clock = Clock::system();
        // (scan stamp, source time), newest last.
        let mut scans: Vec<(Time, Time)> = Vec::new();
        let mut latencies = Vec::new();
        let (mut without_source, mut unmatched) = (0usize, 0usize);
        let end = Instant::now() + Duration::from_secs_f64(seconds) + support::WAIT;
        let mut first_people: Option<Instant> = None;
        loop {
            tokio::select! {
                r = subs[0].recv() => if let Ok(r) = r { note_scan(&mut scans, &r, clock.now(), &mut without_source) },
                r = subs[1].recv() => if let Ok(r) = r { note_scan(&mut scans, &r, clock.now(), &mut without_source) },
                r = people.recv() => {
                    let now = clock.now();
                    let Ok(r) = r else { continue };
                    let p = convert::time_from_msg(&r.msg.header.stamp);
                    if p.as_secs_f64() < WARM_UP_S {
                        continue;
                    }
                    let first = *first_people.get_or_insert_with(Instant::now);
                    let source = scans
                        .iter()
                        .filter(|(s, _)| *s <= p && p.secs_since(*s) < 0.099)
                        .map(|&(_, src)| src)
                        .min();
                    match source {
                        Some(src) => latencies.push(now.secs_since(src)),
                        None => unmatched += 1,
                    }
                    if first.elapsed().as_secs_f64() > seconds - WARM_UP_S {
                        break;
                    }
                }
                _ = tokio::time::sleep_until(end.into()) => {
                    return Err(format!("timed out\n{}\n{}", tracker.report(), sim.report()));
                }
            }
            if scans.len() > 200 {
                scans.drain(..100);
            }
        }
        let _ = tracker.interrupt();
        let _ = sim.interrupt();
        Ok::<_, String>((latencies, without_source, unmatched))
    })?;
    rt.shutdown_timeout(Duration::from_secs(2));
    if latencies.is_empty() {
        return Err("no /people message could be matched to its scan".into());
    }
    let mut ms: Vec<f64> = latencies.iter().map(|s| s * 1e3).collect();
    ms.sort_by(f64::total_cmp);
    let n = ms.len();
    println!(
        "leg_tracker_latency: scan write (headless_sim, real time, training world, 2 lidars x 541 beams) \
         -> /people receipt, 3 processes, loopback"
    );
    println!(
        "  samples {n} (unmatched {unmatched}, scans without a source timestamp {without_source}), mean {:.2} ms",
        ms.iter().sum::<f64>() / n as f64
    );
    println!(
        "  p50 {:.2} ms   p90 {:.2} ms   p99 {:.2} ms   max {:.2} ms",
        percentile(&ms, 0.5),
        percentile(&ms, 0.9),
        percentile(&ms, 0.99),
        ms[n - 1]
    );
    let p99 = percentile(&ms, 0.99);
    println!(
        "  goal p99 < 5 ms: {}",
        if p99 < 5.0 { "met" } else { "NOT met" }
    );
    Ok(())
}

/// Remembers a scan's stamp and when it was written (its DDS source timestamp; the receipt
/// time here if the writer gave none, counted).
fn note_scan(
    scans: &mut Vec<(Time, Time)>,
    r: &swan_ros::Received<LaserScan>,
    now: Time,
    without_source: &mut usize,
) {
    let src = r.source_time.unwrap_or_else(|| {
        *without_source += 1;
        now
    });
    scans.push((convert::time_from_msg(&r.msg.header.stamp), src));
}

//! Scan-to-`/cmd_vel` latency through the NUC stack, hop by hop, and each node's CPU and
//! memory, at the paper's rates: `headless_sim` at real time (training world, two lidars at
//! 10 Hz, odometry at 50 Hz), `leg_tracker`, `local_maps`, `st_planner`, `traj_tracker` (each
//! with `params/<node>.yaml` then `params/stack_sim.yaml`, as `swan sim` starts them) and a
//! weights publisher at 1 Hz standing in for the policy (`swan_talker`, `source = POLICY`).
//!
//! `cargo build --release -p swan --bins && cargo bench -p swan --bench stack_latency`
//! (env `SWAN_BENCH_SECONDS`, default 60 wall seconds measured after a 5 s warm-up). Runs in
//! its own network namespace when it can (`tools/netns-run.sh`), else on the host's loopback
//! with a domain of its own. Method and figures: docs/performance.md.
//!
//! Every time is a DDS source timestamp: the writer's system clock when it wrote the sample
//! (one host, one clock). For each trajectory `st_planner` published:
//! - maps -> plan: from the write of the newest `/local_costmap` written before the planning
//!   cycle began (cycle begin = trajectory write - the cycle's `solve_time_s` from its status;
//!   the planner takes every costmap that arrived by then) to the trajectory's write;
//! - scan -> maps: from the write of the scan that closed that costmap's cycle (the later of the
//!   scans with the costmap's stamp) to the costmap's write;
//! - plan -> cmd_vel: from the trajectory's write to the first `/cmd_vel` written after it
//!   (the tracker's next 50 Hz cycle, which tracks the new trajectory);
//! - end to end: scan write -> that `/cmd_vel`: a scan's effect on the command through a new
//!   plan. Scans that do not lead to a replan act through the tracker's own scan check.
//!
//! Also scan -> maps for every costmap (not only those that led to a plan).

use std::collections::HashMap;
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use swan_common::Time;
use swan_msgs::convert;
use swan_msgs::geometry_msgs::Twist;
use swan_msgs::nav_msgs::OccupancyGrid;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::{PlannerStatus, PolyTrajectory};
use swan_ros::{Clock, Qos, Received, Subscription};

#[path = "../tests/support/mod.rs"]
mod support;

const WARM_UP: Duration = Duration::from_secs(5);
const NUC_NODES: [&str; 4] = ["leg_tracker", "local_maps", "st_planner", "traj_tracker"];

fn main() -> ExitCode {
    let result = match std::env::var("SWAN_BENCH_ROLE").as_deref() {
        Ok("inner") => inner(),
        _ => support::rerun_bench_isolated("inner", "stack_latency"),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stack_latency: {e}");
            ExitCode::FAILURE
        }
    }
}

/// (header stamp, write time) of a sample; the receipt time when the writer gave none.
fn stamped(
    source: Option<Time>,
    now: Time,
    stamp: &swan_msgs::builtin_interfaces::Time,
) -> (i64, Time) {
    (convert::time_from_msg(stamp).nanos, source.unwrap_or(now))
}

#[derive(Default)]
struct Record {
    scans: Vec<(i64, Time)>,
    costmaps: Vec<(i64, Time)>,
    trajectories: Vec<(i64, Time)>,
    /// Cycle stamp -> solve time of the statuses of replans.
    solve_s: HashMap<i64, f64>,
    cmds: Vec<Time>,
}

/// CPU ticks and memory of one process, from /proc.
#[derive(Clone, Copy, Default)]
struct Usage {
    ticks: u64,
    rss_kb: u64,
    hwm_kb: u64,
}

fn usage(pid: u32) -> Option<Usage> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces): state is field 3, utime 14, stime 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let kb = |key: &str| {
        status
            .lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
    };
    Some(Usage {
        ticks,
        rss_kb: kb("VmRSS:"),
        hwm_kb: kb("VmHWM:"),
    })
}

/// The /proc id of a child: inside netns-run's PID namespace `child.id()` is that namespace's
/// number, while /proc is still the host's; `NSpid` (host id first, ours last) and the PID
/// namespace (other sandboxes reuse the same small numbers) find it.
fn proc_id(pid_here: u32) -> Option<u32> {
    let own_ns = std::fs::read_link("/proc/self/ns/pid").ok()?;
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Some(host) = entry
            .file_name()
            .to_str()
            .and_then(|n| n.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(status) = std::fs::read_to_string(format!("/proc/{host}/status")) else {
            continue;
        };
        let last = status
            .lines()
            .find(|l| l.starts_with("NSpid:"))
            .and_then(|l| l.split_whitespace().last())
            .and_then(|v| v.parse::<u32>().ok());
        if last == Some(pid_here)
            && std::fs::read_link(format!("/proc/{host}/ns/pid"))
                .ok()
                .as_ref()
                == Some(&own_ns)
        {
            return Some(host);
        }
    }
    None
}

fn clock_ticks_per_s() -> f64 {
    std::process::Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse::<f64>().ok())
        .unwrap_or(100.0)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn line(name: &str, mut ms: Vec<f64>) -> String {
    if ms.is_empty() {
        return format!("  {name:<34} no samples");
    }
    ms.sort_by(f64::total_cmp);
    format!(
        "  {name:<34} n {:>4}   p50 {:>7.2} ms   p99 {:>7.2} ms   max {:>7.2} ms",
        ms.len(),
        percentile(&ms, 0.5),
        percentile(&ms, 0.99),
        ms[ms.len() - 1]
    )
}

fn stack_args(node: &str, extra: &[String]) -> Vec<String> {
    let params = support::repo_root().join("params");
    let mut args = vec!["--ros-args".to_string()];
    for f in [format!("{node}.yaml"), "stack_sim.yaml".into()] {
        args.extend(["--params-file".into(), params.join(f).display().to_string()]);
    }
    for kv in extra {
        args.extend(["-p".into(), kv.clone()]);
    }
    args
}

fn spawn(program: &Path, args: &[String]) -> Result<support::Proc, String> {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    support::Proc::spawn(program, &args)
}

fn inner() -> Result<(), String> {
    let seconds = std::env::var("SWAN_BENCH_SECONDS")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|s| *s > 1.0)
        .unwrap_or(60.0);
    let rt = support::runtime()?;
    let (rec, usage_rows, wall_s) = rt.block_on(async {
        let node = support::swan_node("stack_latency")?;
        let e = |e: swan_ros::RosError| e.to_string();
        let scans: [Subscription<LaserScan>; 2] = [
            node.subscription("/scan_front", Qos::sensor_data().with_depth(100))
                .map_err(e)?,
            node.subscription("/scan_rear", Qos::sensor_data().with_depth(100))
                .map_err(e)?,
        ];
        let costmap: Subscription<OccupancyGrid> = node
            .subscription("/local_costmap", Qos::reliable().with_depth(100))
            .map_err(e)?;
        let traj: Subscription<PolyTrajectory> = node
            .subscription("/st_planner/trajectory", Qos::reliable().with_depth(100))
            .map_err(e)?;
        let status: Subscription<PlannerStatus> = node
            .subscription("/st_planner/status", Qos::reliable().with_depth(100))
            .map_err(e)?;
        let cmd: Subscription<Twist> = node
            .subscription("/cmd_vel", Qos::reliable().with_depth(1000))
            .map_err(e)?;

        let mut procs: Vec<(String, support::Proc)> = Vec::new();
        let talker_args = support::weights_talker_args();
        procs.push((
            "weights (policy stand-in)".into(),
            spawn(&support::bin("swan_talker"), &talker_args)?,
        ));
        for n in NUC_NODES {
            procs.push((n.into(), spawn(&support::bin(n), &stack_args(n, &[]))?));
        }
        let sim_args = stack_args(
            "headless_sim",
            &[
                "sim.scene_file:=training".into(),
                "real_time_factor:=1.0".into(),
                "episodes:=0".into(),
                "seed:=0".into(),
                "wait_for_cmd_vel:=true".into(),
            ],
        );
        procs.push((
            "headless_sim".into(),
            spawn(&support::bin("headless_sim"), &sim_args)?,
        ));
        cmd.wait_for_publishers(1, support::WAIT)
            .await
            .map_err(|e| e.to_string())?;
        let clock = Clock::system();
        let mut rec = Record::default();
        let started = Instant::now();
        let end = started + WARM_UP + Duration::from_secs_f64(seconds);
        let mut first: Vec<Option<Usage>> = vec![None; procs.len()];
        let mut last: Vec<Option<Usage>> = vec![None; procs.len()];
        let mut peak_rss: Vec<u64> = vec![0; procs.len()];
        let mut measure_start: Option<Instant> = None;
        let mut sample = tokio::time::interval(Duration::from_secs(1));
        let host_ids: Vec<Option<u32>> = procs.iter().map(|(_, p)| proc_id(p.child.id())).collect();
        let warm = |r: &Instant| r.elapsed() >= WARM_UP;
        loop {
            tokio::select! {
                r = scans[0].recv() => if let Ok(r) = r && warm(&started) {
                    rec.scans.push(stamped(r.source_time, clock.now(), &r.msg.header.stamp));
                },
                r = scans[1].recv() => if let Ok(r) = r && warm(&started) {
                    rec.scans.push(stamped(r.source_time, clock.now(), &r.msg.header.stamp));
                },
                r = costmap.recv() => if let Ok(r) = r && warm(&started) {
                    rec.costmaps.push(stamped(r.source_time, clock.now(), &r.msg.header.stamp));
                },
                r = traj.recv() => if let Ok(r) = r && warm(&started) {
                    rec.trajectories.push(stamped(r.source_time, clock.now(), &r.msg.header.stamp));
                },
                r = status.recv() => if let Ok(r) = r {
                    let r: Received<PlannerStatus> = r;
                    rec.solve_s.insert(convert::time_from_msg(&r.msg.header.stamp).nanos, r.msg.solve_time_s);
                },
                r = cmd.recv() => if let Ok(r) = r && warm(&started) {
                    rec.cmds.push(r.source_time.unwrap_or_else(|| clock.now()));
                },
                _ = sample.tick() => {
                    if warm(&started) {
                        measure_start.get_or_insert_with(Instant::now);
                        for (i, id) in host_ids.iter().enumerate() {
                            if let Some(u) = id.and_then(usage) {
                                first[i].get_or_insert(u);
                                last[i] = Some(u);
                                peak_rss[i] = peak_rss[i].max(u.rss_kb);
                            }
                        }
                    }
                    if Instant::now() >= end {
                        break;
                    }
                    for (name, p) in procs.iter_mut() {
                        if let Ok(Some(s)) = p.child.try_wait() {
                            return Err(format!("{name} exited with {s}\n{}", p.report()));
                        }
                    }
                }
            }
        }
        let wall_s = measure_start.map_or(0.0, |s| s.elapsed().as_secs_f64());
        let ticks = clock_ticks_per_s();
        let rows: Vec<(String, f64, f64, f64)> = procs
            .iter()
            .enumerate()
            .filter_map(|(i, (name, _))| {
                let (a, b) = (first[i]?, last[i]?);
                let cpu = (b.ticks - a.ticks) as f64 / ticks / wall_s.max(1e-9) * 100.0;
                Some((
                    name.clone(),
                    cpu,
                    peak_rss[i] as f64 / 1024.0,
                    b.hwm_kb as f64 / 1024.0,
                ))
            })
            .collect();
        for (_, p) in procs.iter_mut() {
            let _ = p.interrupt();
        }
        Ok::<_, String>((rec, rows, wall_s))
    })?;
    rt.shutdown_timeout(Duration::from_secs(2));
    report(&rec, &usage_rows, wall_s)
}

fn report(rec: &Record, rows: &[(String, f64, f64, f64)], wall_s: f64) -> Result<(), String> {
    // The scan that closed a costmap's cycle: the later-written scan with its stamp.
    let closing = |stamp: i64| {
        rec.scans
            .iter()
            .filter(|(s, _)| *s == stamp)
            .map(|&(_, w)| w)
            .max()
    };
    let mut scan_maps_all = Vec::new();
    for &(stamp, w) in &rec.costmaps {
        if let Some(s) = closing(stamp) {
            scan_maps_all.push(w.secs_since(s) * 1e3);
        }
    }
    let (mut scan_maps, mut maps_plan, mut plan_cmd, mut e2e) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut unmatched = 0usize;
    for &(stamp, tw) in &rec.trajectories {
        let Some(&solve) = rec.solve_s.get(&stamp) else {
            unmatched += 1;
            continue;
        };
        let begin = Time::from_nanos(tw.nanos - (solve * 1e9) as i64);
        let map = rec
            .costmaps
            .iter()
            .filter(|(_, w)| *w <= begin)
            .max_by_key(|(_, w)| *w);
        let cmd = rec.cmds.iter().filter(|c| **c > tw).min();
        let (Some(&(map_stamp, mw)), Some(&cw)) = (map, cmd) else {
            unmatched += 1;
            continue;
        };
        maps_plan.push(tw.secs_since(mw) * 1e3);
        plan_cmd.push(cw.secs_since(tw) * 1e3);
        if let Some(sw) = closing(map_stamp) {
            scan_maps.push(mw.secs_since(sw) * 1e3);
            e2e.push(cw.secs_since(sw) * 1e3);
        }
    }
    if e2e.is_empty() {
        return Err(format!(
            "no trajectory could be traced back to its scan ({} trajectories, {} costmaps, {} scans, {} cmd_vel)",
            rec.trajectories.len(),
            rec.costmaps.len(),
            rec.scans.len(),
            rec.cmds.len()
        ));
    }
    println!(
        "stack_latency: headless_sim at real time (training world, 2 lidars x 541 beams at 10 Hz, odom 50 Hz), \
         leg_tracker, local_maps, st_planner, traj_tracker, weights at 1 Hz; one network namespace; {wall_s:.0} s measured"
    );
    println!(
        "  {} scans, {} costmaps, {} trajectories ({unmatched} not traced), {} cmd_vel",
        rec.scans.len(),
        rec.costmaps.len(),
        rec.trajectories.len(),
        rec.cmds.len()
    );
    println!("{}", line("scan -> maps (every costmap)", scan_maps_all));
    println!("{}", line("scan -> maps (planned on)", scan_maps));
    println!("{}", line("maps -> plan", maps_plan));
    println!("{}", line("plan -> cmd_vel", plan_cmd));
    println!("{}", line("end to end scan -> cmd_vel", e2e));
    println!("  per process: CPU % of one core over the window, peak RSS sampled 1 Hz, VmHWM");
    let mut nuc_cpu = 0.0;
    for (name, cpu, rss, hwm) in rows {
        println!("  {name:<28} CPU {cpu:>6.1} %   RSS peak {rss:>6.1} MB   VmHWM {hwm:>6.1} MB");
        if NUC_NODES.contains(&name.as_str()) {
            nuc_cpu += cpu;
        }
    }
    println!(
        "  NUC side ({}): CPU {nuc_cpu:.1} % of one core",
        NUC_NODES.join(", ")
    );
    Ok(())
}

//! Replay speed: a bag through the stack's nodes (leg tracker, local maps, planner), sequential
//! and pipelined, printing the replay factor (bag seconds per wall second, and per CPU second)
//! and checking that both modes wrote the same outputs.
//!
//! ```text
//! cargo bench -p swan --bench bag_replay [-- BAG...]
//! ```
//! Default: the sample bags in `bags/`. The issue's figure is for a 10-minute robot bag (see
//! `docs/nodes/bag.md` for how to record one). The figures depend on the machine's load:
//! report it with them.

use std::path::{Path, PathBuf};
use std::time::Instant;
use swan::replay::{self as bag_replay, Mode};
use swan_stack::StackParams;

/// CPU seconds this process has used so far (user + system).
fn cpu_s() -> f64 {
    swan_ros::usage::process_usage().map_or(0.0, |u| u.cpu_s)
}

fn one(bag: &Path, mode: Mode, p: &StackParams) -> anyhow::Result<u64> {
    let dir = tempfile_dir()?;
    let out = dir.join("out");
    let span_s = swan_bag::BagReader::open(bag)?.info().duration_s();
    let (c0, w0) = (cpu_s(), Instant::now());
    let counts = bag_replay::run(bag, &out, p, mode)?;
    let (cpu, wall) = (cpu_s() - c0, w0.elapsed().as_secs_f64());
    let cycles = counts
        .outputs
        .get("/st_planner/status")
        .copied()
        .unwrap_or(0);
    let plans = counts
        .outputs
        .get("/st_planner/trajectory")
        .copied()
        .unwrap_or(0);
    println!(
        "{:<40} {:<10} {span_s:7.1} s of bag: {wall:6.2} s wall ({:5.1}x real time), {cpu:6.2} s CPU ({:5.1}x per CPU second), {plans} plans in {cycles} cycles, digest {:016x}",
        bag.display().to_string(),
        format!("{mode:?}"),
        span_s / wall.max(1e-9),
        span_s / cpu.max(1e-9),
        counts.digest
    );
    std::fs::remove_dir_all(&dir)?;
    Ok(counts.digest)
}

fn tempfile_dir() -> anyhow::Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("swan_bag_replay_bench_{}", std::process::id()));
    if d.exists() {
        std::fs::remove_dir_all(&d)?;
    }
    std::fs::create_dir_all(&d)?;
    Ok(d)
}

fn main() -> anyhow::Result<()> {
    // `cargo bench` passes `--bench`; everything else not starting with '-' is a bag.
    let mut bags: Vec<PathBuf> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .map(PathBuf::from)
        .collect();
    if bags.is_empty() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bags");
        bags = vec![root.join("test3_indoor"), root.join("training")];
    }
    // The files the nodes run on in simulation, where the sample bags come from.
    let dir = swan_stack::params::find_params_dir(None)?;
    let p = bag_replay::load_params(&StackParams::sim_files(&dir, &[]))?;
    println!(
        "machine: {} CPUs available",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    for bag in &bags {
        let seq = one(bag, Mode::Sequential, &p)?;
        let pipe = one(bag, Mode::Pipelined, &p)?;
        anyhow::ensure!(
            seq == pipe,
            "{}: the modes wrote different outputs ({seq:016x} vs {pipe:016x})",
            bag.display()
        );
    }
    Ok(())
}

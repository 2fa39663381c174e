//! The whole stack closed-loop over DDS, every node its own process, through `swan-sim` (the
//! supervisor `swan sim` runs), each case in its own network namespace (tests/support).
//!
//! `cargo test -p swan --test closed_loop` (root: network namespaces).

mod support;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;
use support::*;

const CASES: &[Case] = &[
    Case {
        name: "scene3_reaches_the_goal_without_an_active_collision",
        run: scene3_reaches_the_goal,
        needs_python: false,
    },
    Case {
        name: "a_node_that_dies_fails_the_run_with_its_stderr",
        run: a_node_that_dies_fails_the_run,
        needs_python: false,
    },
];

fn main() -> ExitCode {
    // The scene-3 case may run its episode three times (80 s each at most).
    harness_limited(CASES, Duration::from_secs(300))
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swan-closed-loop-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The rows of `metrics.csv`, as column -> value.
fn metrics(out: &Path) -> Result<Vec<BTreeMap<String, String>>, String> {
    let text = std::fs::read_to_string(out.join("metrics.csv"))
        .map_err(|e| format!("no metrics.csv in {}: {e}", out.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or("empty metrics.csv")?
        .split(',')
        .collect();
    Ok(lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        })
        .collect())
}

/// The episode the scene-3 case runs: 7 pedestrians, two of them crossing the doorway while
/// the robot goes through (it passes people at 0.05-0.6 m). Over DDS each run of it differs
/// (message timing), so it is a sample, not a replay: 29 of 30 runs in the debug build reached
/// the goal, none collided (docs/closed_loop.md).
const SCENE3_SEED: &str = "9";
/// Runs of the episode, each a fresh stack, until one reaches the goal. Every run must be free
/// of active collisions; only reaching the goal within the minute may take another run, as
/// about one run in ten of any scene-3 episode over DDS ends stuck in the doorway.
const SCENE3_ATTEMPTS: usize = 3;

/// Scene 3 (indoor, 7 pedestrians, a 1.5 m doorway) at 3x real time: the robot reaches the
/// goal within the episode's 60 s, and no run has an active collision (contact above 0.4 m/s).
fn scene3_reaches_the_goal() -> CaseResult {
    let mut missed = Vec::new();
    for attempt in 1..=SCENE3_ATTEMPTS {
        match scene3_run(attempt)? {
            None => return Ok(()),
            Some(why) => {
                eprintln!("scene 3, run {attempt} of {SCENE3_ATTEMPTS}: {why}");
                missed.push(why);
            }
        }
    }
    Err(format!(
        "no run of {SCENE3_ATTEMPTS} reached the goal:\n{}",
        missed.join("\n")
    ))
}

/// One run of the scene-3 episode: `Ok(None)` when it reached the goal, `Ok(Some(why))` when
/// it did not (within the minute), `Err` for anything else (an active collision, a run that
/// failed, no picture).
fn scene3_run(attempt: usize) -> Result<Option<String>, String> {
    let out = out_dir(&format!("scene3-{attempt}"));
    let params = repo_root().join("params");
    let out_s = out.display().to_string();
    let params_s = params.display().to_string();
    let mut sim = Proc::spawn(
        &bin("swan-sim"),
        &[
            "--scene",
            "test3_indoor",
            "--runs",
            "1",
            "--real-time-factor",
            "3",
            "--seed",
            SCENE3_SEED,
            "--out",
            &out_s,
            "--params-dir",
            &params_s,
            "--no-bag",
            "--timeout-s",
            "70",
        ],
    )?;
    let status = sim.wait(Duration::from_secs(80))?;
    expect_success(&mut sim, status)?;
    let rows = metrics(&out)?;
    let [row] = rows.as_slice() else {
        return Err(format!(
            "expected one episode, got {rows:?}\n{}",
            sim.report()
        ));
    };
    if row.get("active_collisions").map(String::as_str) != Some("0") {
        return Err(format!("active collisions: {row:?} (run_0.png in {out_s})"));
    }
    if !out.join("run_0.png").is_file() {
        return Err(format!("no picture of the run in {out_s}"));
    }
    if row.get("complete").map(String::as_str) != Some("true") {
        // Kept for a look: the picture and every node's log.
        return Ok(Some(format!(
            "the robot did not reach the goal: {row:?} (logs and run_0.png in {out_s})"
        )));
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(None)
}

/// A node whose params are wrong exits at once: the run fails (exit 1), naming the node and
/// showing its stderr, and everything else is stopped.
/// `swan sim` checks every node's params before it starts anything (tests/cli.rs), so the node
/// here dies of what only it reads: the route planner's prior map, a PGM cut short.
fn a_node_that_dies_fails_the_run() -> CaseResult {
    let out = out_dir("dies");
    let params = out.join("params");
    std::fs::create_dir_all(params.join("maps")).map_err(|e| e.to_string())?;
    let src = repo_root().join("params");
    for entry in std::fs::read_dir(&src).map_err(|e| e.to_string())? {
        let p = entry.map_err(|e| e.to_string())?.path();
        if p.is_file() {
            let dest = params.join(p.file_name().unwrap_or_default());
            std::fs::copy(&p, dest).map_err(|e| e.to_string())?;
        }
    }
    std::fs::copy(
        src.join("maps/test3_indoor.yaml"),
        params.join("maps/test3_indoor.yaml"),
    )
    .map_err(|e| e.to_string())?;
    let pgm = std::fs::read(src.join("maps/test3_indoor.pgm")).map_err(|e| e.to_string())?;
    std::fs::write(params.join("maps/test3_indoor.pgm"), &pgm[..pgm.len() / 2])
        .map_err(|e| e.to_string())?;
    let (out_s, params_s) = (out.display().to_string(), params.display().to_string());
    let mut sim = Proc::spawn(
        &bin("swan-sim"),
        &[
            "--runs",
            "1",
            "--out",
            &out_s,
            "--params-dir",
            &params_s,
            "--no-bag",
            "--timeout-s",
            "40",
        ],
    )?;
    let status = sim.wait(Duration::from_secs(50))?;
    let err = sim.err_seen.join("\n");
    if status.code() != Some(1) {
        return Err(format!("expected exit 1, got {status}\n{}", sim.report()));
    }
    if !(err.contains("FAILED: route_planner exited") && err.contains("test3_indoor.pgm")) {
        return Err(format!(
            "the failure does not name the node and its error\n{}",
            sim.report()
        ));
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}

//! The `swan` front door: lists its commands, refuses unknown ones, runs its own commands in
//! process and hands any other `swan <name>` (arguments, output, exit status) to `swan-<name>`
//! on `PATH`.

use std::os::unix::fs::PermissionsExt as _;
use std::path::PathBuf;
use std::process::Command;

fn swan() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swan"))
}

#[test]
fn help_lists_the_commands() {
    let out = swan().arg("help").output().expect("runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for cmd in ["sim", "bag", "eval", "echo"] {
        assert!(text.contains(&format!("  {cmd} ")), "{text}");
    }
}

#[test]
fn no_or_unknown_command_is_a_usage_error() {
    let out = swan().output().expect("runs");
    assert_eq!(out.status.code(), Some(64));
    let out = swan().arg("frobnicate").output().expect("runs");
    assert_eq!(out.status.code(), Some(64));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no command `frobnicate`"));
    let out = swan().arg("../etc").output().expect("runs");
    assert_eq!(out.status.code(), Some(64));
}

#[test]
fn dispatches_to_swan_dash_command_on_path_with_args_and_status() {
    let dir = std::env::temp_dir().join(format!("swan-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    let script: PathBuf = dir.join("swan-probe");
    std::fs::write(&script, "#!/bin/sh\necho \"probe got: $*\"\nexit 7\n").expect("write");
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    let path = format!(
        "{}:{}",
        dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = swan()
        .args(["probe", "--runs", "3", "a b"])
        .env("PATH", path)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(7));
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "probe got: --runs 3 a b"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------------
// `swan sim` and the weight policy: short runs of the whole stack, each in its own network and
// PID namespace (`swan sim --isolated`, as tools/netns-run.sh: loopback only, every process
// dies with the namespace; root), one at a time (the machine has few cores).

mod support;

use std::path::Path;
use std::process::ExitStatus;
use std::sync::Mutex;
use std::time::Duration;
use support::{Proc, repo_root};

static SIM_RUNS: Mutex<()> = Mutex::new(());

/// Sim time of the test episodes, s: a dozen policy periods, a few seconds of wall time.
const EPISODE_S: f64 = 12.0;

fn fixture(name: &str) -> String {
    repo_root()
        .join("nodes/weight_policy/tests/fixtures")
        .join(name)
        .display()
        .to_string()
}

/// A copy of params/ whose episodes end after `EPISODE_S` of sim time.
fn short_params(dir: &Path) -> PathBuf {
    let params = dir.join("params");
    std::fs::create_dir_all(params.join("maps")).expect("mkdir");
    let src = repo_root().join("params");
    for entry in std::fs::read_dir(&src).expect("params/") {
        let p = entry.expect("entry").path();
        if p.is_file() {
            std::fs::copy(&p, params.join(p.file_name().expect("name"))).expect("copy");
        }
    }
    for m in ["test3_indoor.yaml", "test3_indoor.pgm"] {
        std::fs::copy(src.join("maps").join(m), params.join("maps").join(m)).expect("copy map");
    }
    let path = params.join("stack_sim.yaml");
    let mut doc: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&std::fs::read_to_string(&path).expect("read")).expect("yaml");
    let mut episode = serde_yaml_ng::Mapping::new();
    episode.insert("time_limit_s".into(), EPISODE_S.into());
    doc["headless_sim"]["ros__parameters"]["sim"]["episode"] = episode.into();
    std::fs::write(&path, serde_yaml_ng::to_string(&doc).expect("yaml")).expect("write");
    params
}

/// The ONNX Runtime library the policy node will load (tools/test.sh exports ORT_DYLIB_PATH).
fn require_onnx_runtime() {
    if let Err(e) = swan_weight_policy::resolve_runtime_library(None) {
        panic!(
            "the weight policy needs ONNX Runtime: {e}\n\
             export ORT_DYLIB_PATH=$(tools/onnxruntime-lib.sh) (tools/test.sh does) and test again"
        );
    }
}

/// Runs `swan sim --isolated` on scene 3 for one short episode; the exit status, the process
/// (its output) and the out dir.
fn short_sim(tag: &str, extra: &[&str]) -> (ExitStatus, Proc, PathBuf) {
    let _one_at_a_time = SIM_RUNS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = std::env::temp_dir().join(format!("swan-cli-sim-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let params = short_params(&dir);
    let out = dir.join("out");
    let (out_s, params_s) = (out.display().to_string(), params.display().to_string());
    let mut args = vec![
        "sim",
        "--isolated",
        "--scene",
        "test3_indoor",
        "--runs",
        "1",
        "--real-time-factor",
        "2",
        "--out",
        &out_s,
        "--params-dir",
        &params_s,
        "--no-bag",
        "--timeout-s",
        "60",
    ];
    args.extend_from_slice(extra);
    let mut sim = Proc::spawn(Path::new(env!("CARGO_BIN_EXE_swan")), &args).expect("starts");
    let status = sim
        .wait(Duration::from_secs(80))
        .unwrap_or_else(|e| panic!("{e}"));
    (status, sim, out)
}

/// `metrics.csv`'s one row, as column -> value.
fn metrics_row(out: &Path) -> std::collections::BTreeMap<String, String> {
    let text = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 1, "one episode: {text}");
    header
        .iter()
        .zip(rows[0].split(','))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// `weights.csv`'s rows: the five weights and the source.
fn weight_rows(out: &Path) -> Vec<([f64; 5], String)> {
    let text = std::fs::read_to_string(out.join("weights.csv")).expect("weights.csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("episode,t_s,w_time,w_feasibility,w_yaw_rate,w_static,w_dynamic,source,reason")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let w = |i: usize| f[i].parse::<f64>().expect("a weight");
            ([w(2), w(3), w(4), w(5), w(6)], f[7].to_string())
        })
        .collect()
}

#[test]
fn sim_with_a_policy_model_runs_on_its_weights() {
    require_onnx_runtime();
    let model = fixture("planner_valid.onnx");
    let (status, mut sim, out) = short_sim("policy", &["--policy", &model]);
    let report = sim.report();
    assert!(status.success(), "{status}\n{report}");
    assert!(
        sim.err_seen
            .iter()
            .any(|l| l.contains("weight policy") && l.contains("planner_valid.onnx")),
        "the start-up output names the model\n{report}"
    );
    let row = metrics_row(&out);
    let policy: u32 = row["policy_periods"].parse().expect("a count");
    // The episode's 12 s at 1 Hz: most periods on the policy (the first ones may wait for maps).
    assert!(policy >= 4, "policy periods: {row:?}\n{report}");
    let on_policy: f64 = row["planner_on_policy"].parse().expect("a fraction");
    assert!(
        on_policy > 0.0,
        "the planner never planned on policy weights: {row:?}\n{report}"
    );
    // A row each time the weights the planner plans on change: at most one per policy period.
    let rows = weight_rows(&out);
    let from_policy: Vec<_> = rows.iter().filter(|(_, s)| s == "policy").collect();
    assert!(
        !from_policy.is_empty() && from_policy.len() <= policy as usize,
        "{policy} policy periods: {rows:?}"
    );
    // The fixture's weights, not the fallback's all-ones.
    assert!(
        from_policy
            .iter()
            .any(|(w, _)| w.iter().any(|v| (v - 1.0).abs() > 1e-3)),
        "{rows:?}"
    );
    assert!(out.join("weights_0.png").is_file(), "no weights plot");
    assert!(out.join("logs/weight_policy.log").is_file());
    let summary = std::fs::read_to_string(out.join("summary.txt")).expect("summary.txt");
    assert!(
        summary.contains("planner_valid.onnx") && summary.contains("policy period(s)"),
        "{summary}"
    );
    let _ = std::fs::remove_dir_all(out.parent().expect("dir"));
}

#[test]
fn sim_without_the_policy_plans_on_the_default_weights() {
    let (status, mut sim, out) = short_sim("no-policy", &["--no-policy"]);
    let report = sim.report();
    assert!(status.success(), "{status}\n{report}");
    assert!(
        sim.err_seen.iter().any(|l| l.contains("--no-policy")),
        "the start-up output says there is no policy\n{report}"
    );
    let row = metrics_row(&out);
    assert_eq!(row["policy_periods"], "0", "{row:?}");
    assert_eq!(row["planner_on_policy"], "0.00", "{row:?}");
    // The planner's defaults throughout: one row, never changed.
    let rows = weight_rows(&out);
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0], ([1.0; 5], "default".to_string()), "{rows:?}");
    assert!(!out.join("logs/weight_policy.log").exists());
    let _ = std::fs::remove_dir_all(out.parent().expect("dir"));
}

#[test]
fn sim_fails_clearly_when_the_policy_node_dies() {
    require_onnx_runtime();
    let model = fixture("corrupt.onnx");
    let (status, mut sim, out) = short_sim("dead-policy", &["--policy", &model]);
    let report = sim.report();
    assert_eq!(status.code(), Some(1), "{report}");
    let err = sim.err_seen.join("\n");
    assert!(
        err.contains("FAILED: weight_policy exited") && err.contains("corrupt.onnx"),
        "the failure names the node and its reason\n{report}"
    );
    assert!(err.contains("--no-policy"), "{report}");
    let _ = std::fs::remove_dir_all(out.parent().expect("dir"));
}

#[test]
fn sim_refuses_a_policy_model_that_is_not_there() {
    let out = swan()
        .args([
            "sim",
            "--policy",
            "/nonexistent/model.onnx",
            "--nodes",
            "none",
        ])
        // The params folder must be found however the test is run (CI keeps the target
        // directory outside the checkout, so swan-sim cannot find it beside its binary).
        .arg("--params-dir")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../params"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("/nonexistent/model.onnx: no such model file"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

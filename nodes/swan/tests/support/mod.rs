//! The harness of the DDS system tests, shared by every test binary of this crate that sends
//! DDS traffic. Every case runs in its own network and PID namespace (`tools/netns-run.sh`:
//! loopback only, a random `ROS_DOMAIN_ID`), so cases cannot hear each other or the network,
//! and whatever a case leaves running dies with its namespace.
//!
//! A test binary using it is its own harness (`harness = false`): without `SWAN_DDS_CASE` it
//! re-runs itself once per case inside a fresh namespace (with a hard time limit) and reports
//! like libtest; with `SWAN_DDS_CASE=name` it is that case, inside the namespace.
#![allow(dead_code)] // each test binary uses a different part

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use swan_ros::{DdsConfig, Node};

pub type CaseResult = Result<(), String>;

#[derive(Clone, Copy)]
pub struct Case {
    pub name: &'static str,
    pub run: fn() -> CaseResult,
    pub needs_python: bool,
}
/// Hard limit for one case, namespace set-up included.
pub const CASE_LIMIT: Duration = Duration::from_secs(90);
/// Generous waits inside a case: discovery on a loaded 2-core machine can take seconds.
pub const WAIT: Duration = Duration::from_secs(30);

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A binary of this crate: cargo builds them all, next to `deps/` where the test runs from.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    match exe.parent().and_then(Path::parent) {
        Some(dir) if dir.join(name).exists() => dir.join(name),
        _ => PathBuf::from(name),
    }
}

// ---------------------------------------------------------------------------------------------
// Outer harness

pub fn harness(cases: &'static [Case]) -> ExitCode {
    harness_limited(cases, CASE_LIMIT)
}

/// [`harness`] with another hard limit per case than [`CASE_LIMIT`] (cases that run several
/// simulated episodes).
pub fn harness_limited(cases: &'static [Case], limit: Duration) -> ExitCode {
    if let Ok(name) = std::env::var("SWAN_DDS_CASE") {
        return run_inner(cases, &name);
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let exact = args.iter().any(|a| a == "--exact");
    let filters: Vec<&String> = args.iter().filter(|a| !a.starts_with('-')).collect();
    let selected: Vec<&Case> = cases
        .iter()
        .filter(|c| {
            filters.is_empty()
                || filters.iter().any(|f| {
                    if exact {
                        c.name == f.as_str()
                    } else {
                        c.name.contains(f.as_str())
                    }
                })
        })
        .collect();
    if args.iter().any(|a| a == "--list") {
        for c in &selected {
            println!("{}: test", c.name);
        }
        return ExitCode::SUCCESS;
    }
    println!(
        "\nrunning {} tests (each in its own network namespace)",
        selected.len()
    );
    let python = python_problem();
    let mut failed = Vec::new();
    let start = Instant::now();
    for c in &selected {
        let outcome = if c.needs_python
            && let Some(problem) = &python
        {
            Err(problem.clone())
        } else {
            run_outer(c.name, limit)
        };
        match outcome {
            Ok(()) => println!("test {} ... ok", c.name),
            Err(e) => {
                println!("test {} ... FAILED", c.name);
                failed.push((c.name, e));
            }
        }
    }
    for (name, e) in &failed {
        println!("\n---- {name} ----\n{e}");
    }
    println!(
        "\ntest result: {}. {} passed; {} failed; finished in {:.2}s\n",
        if failed.is_empty() { "ok" } else { "FAILED" },
        selected.len() - failed.len(),
        failed.len(),
        start.elapsed().as_secs_f64()
    );
    if failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

/// Where the test Python lives: `SWAN_PYTHON`, else the cached environment's python.
pub fn python() -> PathBuf {
    if let Ok(p) = std::env::var("SWAN_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = std::env::var("SWAN_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(std::env::var("HOME").unwrap_or_else(|_| "/root".into()))
                .join(".cache/swan/venv")
        });
    venv.join("bin/python")
}

pub fn python_problem() -> Option<String> {
    let py = python();
    let ok = Command::new(&py)
        .args(["-c", "import cyclonedds.domain"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    (!ok).then(|| {
        format!(
            "the interop tests need Cyclone DDS for Python, and `{}` cannot import it.\n\
             Run `export SWAN_PYTHON=$(tools/python-env.sh)` (creates the cached test \
             environment) and test again.",
            py.display()
        )
    })
}

pub fn run_outer(name: &str, limit: Duration) -> CaseResult {
    let exe = std::env::current_exe().map_err(|e| format!("cannot find the test binary: {e}"))?;
    let script = repo_root().join("tools/netns-run.sh");
    let mut child = Command::new(&script)
        .arg(&exe)
        .env("SWAN_DDS_CASE", name)
        .env("SWAN_PYTHON", python())
        .env_remove("ROS_DOMAIN_ID")
        .env_remove("SWAN_DDS_INTERFACES")
        .env_remove("ROS_LOCALHOST_ONLY")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run {}: {e}", script.display()))?;
    let out = drain(child.stdout.take());
    let err = drain(child.stderr.take());
    let status = wait_until(&mut child, Instant::now() + limit);
    let (out, err) = (collect(out), collect(err));
    match status {
        Some(s) if s.success() => Ok(()),
        Some(s) => Err(format!(
            "exit status {s}{}\n--- stdout\n{out}\n--- stderr\n{err}",
            match s.code() {
                Some(125) => " (network namespaces unavailable: run the tests as root)",
                Some(127) => " (unshare or ip missing: apt-get install util-linux iproute2)",
                _ => "",
            }
        )),
        None => Err(format!(
            "no result within {limit:?}: killed\n--- stdout\n{out}\n--- stderr\n{err}"
        )),
    }
}

fn run_inner(cases: &[Case], name: &str) -> ExitCode {
    let Some(case) = cases.iter().find(|c| c.name == name) else {
        eprintln!("unknown case `{name}`");
        return ExitCode::FAILURE;
    };
    if std::env::var("SWAN_DDS_INTERFACES").as_deref() != Ok("lo") {
        eprintln!("case `{name}` must run inside tools/netns-run.sh (it sends DDS traffic)");
        return ExitCode::FAILURE;
    }
    match (case.run)() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Child processes

/// Reads a pipe line by line on a thread, so a full pipe never blocks the child.
pub fn drain<R: Read + Send + 'static>(pipe: Option<R>) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    if let Some(p) = pipe {
        std::thread::spawn(move || {
            for line in BufReader::new(p).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
    }
    rx
}

pub fn collect(rx: mpsc::Receiver<String>) -> String {
    // The reader thread ends when the child's pipe closes; take what is there.
    let mut lines = Vec::new();
    while let Ok(l) = rx.recv_timeout(Duration::from_millis(200)) {
        lines.push(l);
    }
    lines.join("\n")
}

/// Waits for `child` until `deadline`; kills it if it is still running then.
pub fn wait_until(child: &mut Child, deadline: Instant) -> Option<ExitStatus> {
    loop {
        match child.try_wait() {
            Ok(Some(s)) => return Some(s),
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
        }
    }
}

/// A child process of a case: killed if the case ends early, with its output collected.
pub struct Proc {
    pub name: String,
    pub child: Child,
    out: mpsc::Receiver<String>,
    err: mpsc::Receiver<String>,
    pub out_seen: Vec<String>,
    pub err_seen: Vec<String>,
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Proc {
    pub fn spawn(program: &Path, args: &[&str]) -> Result<Self, String> {
        let mut child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", program.display()))?;
        Ok(Self {
            name: format!(
                "{} {}",
                program
                    .file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into()),
                args.join(" ")
            ),
            out: drain(child.stdout.take()),
            err: drain(child.stderr.take()),
            child,
            out_seen: Vec::new(),
            err_seen: Vec::new(),
        })
    }

    pub fn pump(&mut self) {
        self.out_seen.extend(self.out.try_iter());
        self.err_seen.extend(self.err.try_iter());
    }

    /// Waits for the process to exit; `Err` (with its output) if it does not in time.
    pub fn wait(&mut self, limit: Duration) -> Result<ExitStatus, String> {
        let deadline = Instant::now() + limit;
        loop {
            self.pump();
            match self.child.try_wait() {
                Ok(Some(s)) => {
                    // Let the reader threads hand over the last lines.
                    std::thread::sleep(Duration::from_millis(50));
                    self.pump();
                    return Ok(s);
                }
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                Ok(None) => {
                    return Err(format!("still running after {limit:?}\n{}", self.report()));
                }
                Err(e) => return Err(format!("`{}`: {e}", self.name)),
            }
        }
    }

    /// Waits until a stderr line contains `needle`; returns that line.
    pub fn wait_for_stderr(&mut self, needle: &str, limit: Duration) -> Result<String, String> {
        let deadline = Instant::now() + limit;
        loop {
            self.pump();
            if let Some(l) = self.err_seen.iter().find(|l| l.contains(needle)) {
                return Ok(l.clone());
            }
            if Instant::now() >= deadline || self.child.try_wait().ok().flatten().is_some() {
                return Err(format!("never logged `{needle}`\n{}", self.report()));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// SIGINT, then the exit status (a clean node exits 0 within a few seconds).
    pub fn interrupt(&mut self) -> Result<ExitStatus, String> {
        self.signal("-INT")
    }

    pub fn signal(&mut self, sig: &str) -> Result<ExitStatus, String> {
        let pid = self.child.id().to_string();
        Command::new("kill")
            .args([sig, &pid])
            .status()
            .map_err(|e| format!("cannot run kill: {e}"))?;
        self.wait(Duration::from_secs(10))
    }

    pub fn report(&mut self) -> String {
        self.pump();
        format!(
            "--- {} stdout\n{}\n--- stderr\n{}",
            self.name,
            self.out_seen.join("\n"),
            self.err_seen.join("\n")
        )
    }
}

pub fn expect_success(p: &mut Proc, s: ExitStatus) -> CaseResult {
    if s.success() {
        Ok(())
    } else {
        Err(format!("exited with {s}\n{}", p.report()))
    }
}

/// `stamp=SEC.NSEC` fields of echo lines, in seconds.
pub fn stamps(lines: &[String]) -> Vec<f64> {
    lines
        .iter()
        .filter_map(|l| l.split_whitespace().find_map(|w| w.strip_prefix("stamp=")))
        .filter_map(|s| s.parse::<f64>().ok())
        .collect()
}

pub fn timeout_arg() -> String {
    WAIT.as_secs().to_string()
}

pub fn runtime() -> Result<tokio::runtime::Runtime, String> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| format!("tokio: {e}"))
}

pub fn swan_node(name: &str) -> Result<Node, String> {
    let dds = DdsConfig::from_env().map_err(|e| e.to_string())?;
    Node::builder(name)
        .dds(dds)
        .build()
        .map_err(|e| e.to_string())
}

/// For benchmarks: re-runs this executable with `SWAN_BENCH_ROLE=role` inside a fresh network
/// namespace (`tools/netns-run.sh`), or, where namespaces are unavailable (netns-run.sh exits
/// 125/127, or a copied binary has no script beside it), on the host's loopback with a domain
/// of its own. `tag` names the benchmark in messages.
pub fn rerun_bench_isolated(role: &str, tag: &str) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let script = repo_root().join("tools/netns-run.sh");
    let status = Command::new(&script)
        .arg(&exe)
        .env("SWAN_BENCH_ROLE", role)
        .env_remove("ROS_DOMAIN_ID")
        .env_remove("SWAN_DDS_INTERFACES")
        .status();
    match status.as_ref().map(|s| s.code()) {
        Ok(Some(0)) => Ok(()),
        Ok(Some(125 | 127)) | Err(_) => {
            eprintln!("{tag}: no network namespace here; measuring on the host's loopback");
            let domain = 100 + std::process::id() % 100;
            let status = Command::new(&exe)
                .env("SWAN_BENCH_ROLE", role)
                .env("ROS_DOMAIN_ID", domain.to_string())
                .env("SWAN_DDS_INTERFACES", "lo")
                .status()
                .map_err(|e| e.to_string())?;
            if status.success() {
                Ok(())
            } else {
                Err(format!("{tag} {role} failed: {status}"))
            }
        }
        Ok(_) => Err(format!("{tag} {role} failed: {status:?}")),
    }
}

/// Two named network namespaces joined by a veth pair, standing in for the NUC and the Orin
/// NX; removed when the case ends, however it ends (the veth pair goes with them).
pub struct Hosts {
    pub names: [String; 2],
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = Command::new("ip").args(["netns", "delete", n]).status();
        }
    }
}

/// Runs `ip ARGS`; its stderr is the error when it fails.
pub fn ip(args: &[&str]) -> CaseResult {
    let o = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip: {e}"))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr)
        ))
    }
}

/// `NODE --check-params` on `params/NODE.yaml`; the node's output is the error if it refuses.
pub fn check_params_file(node: &str) -> CaseResult {
    let file = repo_root().join(format!("params/{node}.yaml"));
    let file = file.to_string_lossy();
    let check = Command::new(bin(node))
        .args(["--check-params", "--ros-args", "--params-file", &file])
        .output()
        .map_err(|e| format!("{node}: {e}"))?;
    if check.status.success() {
        Ok(())
    } else {
        Err(format!(
            "--check-params refused {file}: {}\n{}{}",
            check.status,
            String::from_utf8_lossy(&check.stdout),
            String::from_utf8_lossy(&check.stderr)
        ))
    }
}

/// `swan_talker` arguments for a policy stand-in: weights on `/st_planner/weights`, reliable,
/// at 1 Hz of sim time (its default weights unless `-p weights.*:=` follow).
pub fn weights_talker_args() -> Vec<String> {
    [
        "--ros-args",
        "-p",
        "message:=weights",
        "-p",
        "topic:=/st_planner/weights",
        "-p",
        "rate_hz:=1.0",
        "-p",
        "qos:=reliable",
        "-p",
        "use_sim_time:=true",
    ]
    .map(String::from)
    .to_vec()
}

//! Fidelity of the in-process stack: the same scene and seeds through the DDS stack (`swan sim
//! --isolated`: every node its own process, the leg tracker, the route planner) and through
//! the in-process composition (`swan_stack::Stack`, what `swan eval`, training and replay run)
//! with the same params files, side by side: per seed and in total, completeness, mean time and
//! distance of the complete runs, collided runs.
//!
//! ```text
//! cargo build --release -p swan --bins
//! cargo bench -p swan --bench fidelity -- [--scene test3_indoor] [--runs 10] [--seed 1]
//!     [--real-time-factor 1] [--policy MODEL.onnx | --no-policy] [--params FILE]... [--out DIR]
//! ```
//!
//! Root (network namespaces) and ONNX Runtime (`ORT_DYLIB_PATH`, `tools/onnxruntime-lib.sh`)
//! with a policy. Three in-process columns: the DDS stack's own perception and navigation
//! (`legs+route`), ground-truth people on the same route (`gt+route`), and `swan eval`'s
//! default (`gt+goal`, the goal sent once). The table goes to stdout and to
//! `OUT/fidelity.md` (default `target/fidelity/<scene>`), with the DDS run's own output in
//! `OUT/dds`. Figures and what they mean: docs/closed_loop.md, "Fidelity".

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::sync::Arc;

use swan_eval::protocol::{self, Method, Setup};
use swan_stack::{Navigation, Perception, StackParams};

#[derive(Debug)]
struct Options {
    scene: String,
    runs: u64,
    seed: u64,
    real_time_factor: f64,
    policy: Option<PathBuf>,
    params: Vec<PathBuf>,
    out: Option<PathBuf>,
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn parse(args: &[String]) -> Result<Options, String> {
    let mut o = Options {
        scene: "test3_indoor".into(),
        runs: 10,
        seed: 1,
        real_time_factor: 1.0,
        policy: Some(repo().join("train/models/weight_policy.onnx")),
        params: Vec::new(),
        out: None,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().cloned().ok_or(format!("{a} needs a value"));
        let number = |v: String| v.parse::<f64>().map_err(|e| format!("{a} {v}: {e}"));
        match a.as_str() {
            // What `cargo bench` adds for every bench binary.
            "--bench" => {}
            "--scene" => o.scene = value()?,
            "--runs" => o.runs = number(value()?)? as u64,
            "--seed" => o.seed = number(value()?)? as u64,
            "--real-time-factor" => o.real_time_factor = number(value()?)?,
            "--policy" => o.policy = Some(PathBuf::from(value()?)),
            "--no-policy" => o.policy = None,
            "--params" => o.params.push(PathBuf::from(value()?)),
            "--out" => o.out = Some(PathBuf::from(value()?)),
            other => return Err(format!("unknown argument {other} (see the file's header)")),
        }
    }
    if o.runs == 0 || o.real_time_factor.is_nan() || o.real_time_factor <= 0.0 {
        return Err("--runs and --real-time-factor must be positive".into());
    }
    Ok(o)
}

/// One run's outcome, as both sides report it.
#[derive(Clone, Copy, Debug)]
struct Outcome {
    complete: bool,
    time_s: f64,
    distance_m: f64,
    collided: bool,
}

/// `metrics.csv` of a `swan sim` run: seed -> outcome.
fn read_metrics_csv(path: &Path) -> Result<BTreeMap<u64, Outcome>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or("empty metrics.csv")?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or(format!("metrics.csv has no column {name}"))
    };
    let (seed, complete, time, dist, collided) = (
        col("seed")?,
        col("complete")?,
        col("time_s")?,
        col("distance_m")?,
        col("collided")?,
    );
    let mut out = BTreeMap::new();
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let get = |i: usize| f.get(i).copied().unwrap_or("");
        let num = |i: usize| get(i).parse::<f64>().unwrap_or(f64::NAN);
        out.insert(
            get(seed)
                .parse()
                .map_err(|e| format!("seed {}: {e}", get(seed)))?,
            Outcome {
                complete: get(complete) == "true",
                time_s: num(time),
                distance_m: num(dist),
                collided: get(collided) == "true",
            },
        );
    }
    Ok(out)
}

/// The DDS stack on the seeds, through `swan-sim --isolated`.
fn run_dds(o: &Options, out: &Path) -> Result<BTreeMap<u64, Outcome>, String> {
    let _ = std::fs::remove_dir_all(out);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_swan-sim"));
    cmd.args(["--isolated", "--no-bag", "--scene", &o.scene])
        .args(["--runs", &o.runs.to_string(), "--seed", &o.seed.to_string()])
        .args(["--real-time-factor", &o.real_time_factor.to_string()])
        .arg("--out")
        .arg(out);
    match &o.policy {
        Some(p) => cmd.arg("--policy").arg(p),
        None => cmd.arg("--no-policy"),
    };
    for p in &o.params {
        cmd.arg("--params").arg(p);
    }
    eprintln!("fidelity: {cmd:?}");
    let status = cmd
        .status()
        .map_err(|e| format!("cannot run swan-sim: {e}"))?;
    // Exit 1 with metrics is a run that did not finish every episode: the rows it has count.
    let got = read_metrics_csv(&out.join("metrics.csv"))
        .map_err(|e| format!("swan-sim exited {status}: {e}"))?;
    if !status.success() {
        eprintln!(
            "fidelity: swan-sim exited {status}; {} episode(s) reported",
            got.len()
        );
    }
    Ok(got)
}

/// The in-process stack on the seeds.
fn run_in_process(
    o: &Options,
    setup: &Setup,
    method: &Method,
    perception: Perception,
    navigation: Navigation,
) -> Result<BTreeMap<u64, Outcome>, String> {
    let scene = protocol::scene(&o.scene, setup, navigation).map_err(|e| e.to_string())?;
    let mut out = BTreeMap::new();
    for seed in o.seed..o.seed + o.runs {
        let (rec, _) = protocol::run_one(setup, &scene, method, seed, perception, navigation, 0)
            .map_err(|e| format!("seed {seed}: {e}"))?;
        let m = &rec.metrics;
        out.insert(
            seed,
            Outcome {
                complete: m.complete,
                time_s: m.time_s,
                distance_m: m.distance_m,
                collided: m.collided,
            },
        );
    }
    Ok(out)
}

fn cell(o: Option<&Outcome>) -> String {
    match o {
        None => "(no run)".into(),
        Some(o) if o.complete => format!(
            "{:.1} s {:.1} m{}",
            o.time_s,
            o.distance_m,
            if o.collided { " C" } else { "" }
        ),
        Some(o) => format!("incomplete{}", if o.collided { " C" } else { "" }),
    }
}

fn summary(runs: &BTreeMap<u64, Outcome>, n: u64) -> String {
    let done: Vec<&Outcome> = runs.values().filter(|o| o.complete).collect();
    let mean = |f: fn(&Outcome) -> f64| {
        if done.is_empty() {
            "-".to_string()
        } else {
            format!(
                "{:.1}",
                done.iter().map(|o| f(o)).sum::<f64>() / done.len() as f64
            )
        }
    };
    format!(
        "{}/{n}, {} s, {} m, {} collided",
        done.len(),
        mean(|o| o.time_s),
        mean(|o| o.distance_m),
        runs.values().filter(|o| o.collided).count()
    )
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let o = parse(&args)?;
    let out = o
        .out
        .clone()
        .unwrap_or_else(|| repo().join("target/fidelity").join(&o.scene));
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let params_dir = repo().join("params");
    let setup = Setup {
        params: Arc::new(StackParams::load_sim(&params_dir, &o.params).map_err(|e| e.to_string())?),
        params_dir: Some(params_dir),
    };
    let method = match &o.policy {
        Some(p) => protocol::onnx_method(p).map_err(|e| e.to_string())?,
        None => protocol::paper_fixed_methods().swap_remove(0),
    };

    let t0 = std::time::Instant::now();
    let dds = run_dds(&o, &out.join("dds"))?;
    let dds_wall = t0.elapsed().as_secs_f64();
    let mut columns = vec![("DDS legs+route".to_string(), dds, dds_wall)];
    for (name, perception, navigation) in [
        (
            "stack legs+route",
            Perception::LegTracker,
            Navigation::Route,
        ),
        ("stack gt+route", Perception::GroundTruth, Navigation::Route),
        ("stack gt+goal", Perception::GroundTruth, Navigation::Goal),
    ] {
        let t = std::time::Instant::now();
        let runs = run_in_process(&o, &setup, &method, perception, navigation)?;
        columns.push((name.to_string(), runs, t.elapsed().as_secs_f64()));
    }

    let mut md = format!(
        "# Fidelity: {} seeds {}..{} of {}, {} ({})\n\n",
        o.runs,
        o.seed,
        o.seed + o.runs - 1,
        o.scene,
        method.name,
        if o.params.is_empty() {
            "params/ as shipped".to_string()
        } else {
            format!("params/ + {:?}", o.params)
        }
    );
    md.push_str(&format!(
        "DDS at real-time factor {}; a cell is time and distance of a complete run (C: collided).\n\n",
        o.real_time_factor
    ));
    md.push_str("| seed |");
    for (name, ..) in &columns {
        md.push_str(&format!(" {name} |"));
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(columns.len()));
    md.push('\n');
    for seed in o.seed..o.seed + o.runs {
        md.push_str(&format!("| {seed} |"));
        for (_, runs, _) in &columns {
            md.push_str(&format!(" {} |", cell(runs.get(&seed))));
        }
        md.push('\n');
    }
    md.push_str("| **all** |");
    for (_, runs, _) in &columns {
        md.push_str(&format!(" {} |", summary(runs, o.runs)));
    }
    md.push_str("\n| wall |");
    for (_, _, wall) in &columns {
        md.push_str(&format!(" {wall:.0} s |"));
    }
    md.push('\n');
    println!("{md}");
    let path = out.join("fidelity.md");
    std::fs::write(&path, &md).map_err(|e| format!("{}: {e}", path.display()))?;
    eprintln!("fidelity: {}", path.display());
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fidelity: {e}");
            ExitCode::FAILURE
        }
    }
}

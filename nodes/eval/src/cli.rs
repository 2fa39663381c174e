//! The `swan-eval` command (also `swan eval`): arguments, the protocol run and the results
//! directory. In the library so that tests go through the very code path of the binary.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, bail};

use swan_stack::params::find_params_dir;
use swan_stack::{Navigation, Perception, StackParams};

use crate::metrics::{RunRecord, Summary, summarise};
use crate::protocol::{self, Protocol, Setup};
use crate::report;

pub const USAGE: &str = "\
swan eval: the paper's evaluation protocol on the whole stack in process (the node objects the
robot runs: simulator, perception, local maps, weight policy, planner and tracker, or DWA), on
the params the nodes read

usage: swan eval [OPTIONS]
  --scenes LIST      comma-separated scenes: built-in (test1_obstacles,test2_crowd,test3_indoor,
                     the default; training), a scene file, or a generated world procgen:FAMILY:SEED
  --suite DIR        every scene file (*.yaml) in DIR instead of --scenes, e.g. params/scenarios
                     (the scenario suite; results name each by its `name`)
  --runs N           runs per scene and method (default 100); seeds are SEED..SEED+N for every method
  --seed SEED        first seed (default 1)
  --methods LIST     all (the paper's six fixed sets + DWA), paper, dwa, a name such as ST(all=1)
                     or ST(w_dynamic=5), or file:PATH.yaml (a weights file), or onnx:PATH.onnx (a policy
                     model, named policy(<stem>)); default all
  --perception MODE  ground_truth (default: /sim/people, as the paper) or leg_tracker (as the robot)
  --navigation MODE  goal (default: the goal straight to the planner, the paper's protocol) or
                     route (the route planner on the scene's prior map, as `swan sim` runs)
  --params FILE      a ROS 2 params file on top of the stack's (repeatable, later ones win)
  --params-dir DIR   where <node>.yaml, stack_sim.yaml and maps/ are (default ./params, else the
                     repository's)
  --threads N        worker threads (default: all cores)
  --out DIR          results directory (default results/)
  --no-progress      no progress bar on stderr
  --no-plots         no PNG plots or sample runs
  --time-limit-s T   episode time limit (default: the params', 60 s: the paper's completeness limit)
  -h, --help         this text

The results directory gets table.md, overview.md (a row per scene), scenes/<scene>.md, table.csv,
runs.csv, contacts.csv, command.txt (the command, the seeds, perception, navigation) and
params.yaml (the effective params of every node).
";

/// Parsed arguments.
#[derive(Clone, Debug)]
pub struct Args {
    pub protocol: Protocol,
    pub out: PathBuf,
    pub plots: bool,
    /// `None`: the params' own.
    pub time_limit_s: Option<f64>,
    /// `--params FILE...`, on top of the params folder's files.
    pub params: Vec<PathBuf>,
    pub params_dir: Option<PathBuf>,
}

fn value<'a>(it: &mut impl Iterator<Item = &'a String>, flag: &str) -> anyhow::Result<&'a str> {
    it.next()
        .map(String::as_str)
        .with_context(|| format!("{flag} needs a value\n\n{USAGE}"))
}

/// The scene files of a suite folder (`*.yaml`, by file name), for `--suite DIR`.
pub fn suite_scenes(dir: &Path) -> anyhow::Result<Vec<String>> {
    let files: Vec<String> = swan_sim::scenes::scene_files(dir)
        .with_context(|| format!("--suite {}: not a folder", dir.display()))?
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    if files.is_empty() {
        bail!("--suite {}: no scene files (*.yaml) in it", dir.display());
    }
    Ok(files)
}

/// Parses the arguments after the program name; `Ok(None)` for `--help`.
pub fn parse(args: &[String]) -> anyhow::Result<Option<Args>> {
    let mut scenes = "test1_obstacles,test2_crowd,test3_indoor".to_string();
    let mut runs = 100usize;
    let mut seed = 1u64;
    let mut methods = "all".to_string();
    let mut perception = Perception::GroundTruth;
    let mut navigation = Navigation::Goal;
    let mut params = Vec::new();
    let mut params_dir = None;
    let mut threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut out = PathBuf::from("results");
    let mut progress = true;
    let mut plots = true;
    let mut time_limit_s: Option<f64> = None;
    let mut suite: Option<PathBuf> = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "-h" | "--help" => return Ok(None),
            "--scenes" => scenes = value(&mut it, a)?.to_string(),
            "--suite" => suite = Some(PathBuf::from(value(&mut it, a)?)),
            "--runs" => {
                runs = value(&mut it, a)?
                    .parse()
                    .context("--runs must be a positive integer")?;
                if runs == 0 {
                    bail!("--runs must be at least 1");
                }
            }
            "--seed" => {
                seed = value(&mut it, a)?
                    .parse()
                    .context("--seed must be an integer")?
            }
            "--methods" => methods = value(&mut it, a)?.to_string(),
            "--perception" => {
                let v = value(&mut it, a)?;
                perception = Perception::parse(v).with_context(|| {
                    format!("--perception {v}: expected ground_truth or leg_tracker")
                })?;
            }
            "--navigation" => {
                let v = value(&mut it, a)?;
                navigation = Navigation::parse(v)
                    .with_context(|| format!("--navigation {v}: expected goal or route"))?;
            }
            "--params" => params.push(PathBuf::from(value(&mut it, a)?)),
            "--params-dir" => params_dir = Some(PathBuf::from(value(&mut it, a)?)),
            "--threads" => {
                threads = value(&mut it, a)?
                    .parse()
                    .context("--threads must be a positive integer")?;
                if threads == 0 {
                    bail!("--threads must be at least 1");
                }
            }
            "--out" => out = PathBuf::from(value(&mut it, a)?),
            "--no-progress" => progress = false,
            "--no-plots" => plots = false,
            "--time-limit-s" => {
                let t: f64 = value(&mut it, a)?
                    .parse()
                    .context("--time-limit-s must be a number")?;
                if !(t.is_finite() && (1.0..=3600.0).contains(&t)) {
                    bail!("--time-limit-s {t}: allowed [1, 3600]");
                }
                time_limit_s = Some(t);
            }
            other => bail!("unknown argument `{other}`\n\n{USAGE}"),
        }
    }
    let mut scenes: Vec<String> = scenes
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    if let Some(dir) = &suite {
        scenes = suite_scenes(dir)?;
    }
    if scenes.is_empty() {
        bail!("--scenes is empty");
    }
    let methods = protocol::parse_methods(&methods)?;
    if methods.is_empty() {
        bail!("--methods is empty");
    }
    Ok(Some(Args {
        protocol: Protocol {
            scenes,
            methods,
            runs,
            first_seed: seed,
            threads,
            perception,
            navigation,
            progress,
        },
        out,
        plots,
        time_limit_s,
        params,
        params_dir,
    }))
}

/// File-name-safe form of a method name.
pub fn slug(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect::<String>()
        .trim_matches('_')
        .to_string()
}

fn write(path: &Path, bytes: impl AsRef<[u8]>) -> anyhow::Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// What a finished run reports.
#[derive(Debug)]
pub struct Outcome {
    pub records: Vec<RunRecord>,
    pub summaries: Vec<Summary>,
    pub wall_s: f64,
}

/// The stack's params for a run of `args`: the params folder's simulation files, then
/// `--params`, then `--time-limit-s`; checked for one robot.
pub fn setup(args: &Args) -> anyhow::Result<Setup> {
    let dir = find_params_dir(args.params_dir.as_deref())?;
    let mut params = StackParams::load_sim(&dir, &args.params)?;
    if let Some(t) = args.time_limit_s {
        params.headless_sim.sim.episode.time_limit_s = t;
    }
    Ok(Setup {
        params: Arc::new(params),
        params_dir: Some(dir),
    })
}

/// Runs the protocol and writes the results directory. `command_line` is recorded as given.
pub fn run(args: &Args, command_line: &str) -> anyhow::Result<Outcome> {
    let setup = setup(args)?;
    let time_limit_s = setup.params.headless_sim.sim.episode.time_limit_s;
    let p = &args.protocol;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    write(&args.out.join("params.yaml"), setup.params.dump()?)?;
    // Results name scenes as the runs do: a file's scene by its `name` (two of one name are
    // refused here, before any run).
    let scene_names = protocol::scene_labels(&p.scenes)?;
    let t0 = Instant::now();
    let records = protocol::run(p, &setup)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let method_names: Vec<String> = p.methods.iter().map(|m| m.name.clone()).collect();
    let mut summaries = Vec::new();
    for s in &scene_names {
        for m in &method_names {
            let rs: Vec<&RunRecord> = records
                .iter()
                .filter(|r| &r.scene == s && &r.method == m)
                .collect();
            summaries.push(summarise(s, m, &rs));
        }
    }
    let mut md = format!(
        "# Evaluation results\n\n{} runs per scene and method, time limit {} s, perception {}, navigation {}, {} threads, {:.1} s wall.\n\n",
        p.runs,
        time_limit_s,
        p.perception.as_str(),
        p.navigation.as_str(),
        p.threads,
        wall_s
    );
    md.push_str(&report::markdown(&summaries, &scene_names, &method_names));
    md.push_str("\n## Plot legend\n\nBars and lines in this order of colours: ");
    for (i, m) in method_names.iter().enumerate() {
        let c = report::PALETTE[i % report::PALETTE.len()];
        let _ = write!(md, "{m} = rgb({},{},{}); ", c[0], c[1], c[2]);
    }
    md.push_str("\nGroups left to right: ");
    md.push_str(&scene_names.join(", "));
    md.push('\n');
    write(&args.out.join("table.md"), &md)?;
    // A suite's table is too wide to read: an overview, and each scene's own tables.
    write(
        &args.out.join("overview.md"),
        format!(
            "# Overview\n\n{} runs per scene and method (seeds {}..{}), perception {}, navigation {}.\n\n{}",
            p.runs,
            p.first_seed,
            p.first_seed + p.runs as u64 - 1,
            p.perception.as_str(),
            p.navigation.as_str(),
            report::overview_markdown(&summaries, &scene_names, &method_names)
        ),
    )?;
    let scene_dir = args.out.join("scenes");
    std::fs::create_dir_all(&scene_dir)
        .with_context(|| format!("creating {}", scene_dir.display()))?;
    for s in &scene_names {
        write(
            &scene_dir.join(format!("{}.md", slug(s))),
            format!(
                "# {s}\n\n{} runs per method.\n\n{}",
                p.runs,
                report::markdown(&summaries, std::slice::from_ref(s), &method_names)
            ),
        )?;
    }
    write(
        &args.out.join("table.csv"),
        report::csv(&summaries, &scene_names, &method_names),
    )?;
    let mut runs_csv = String::from(
        "scene,method,seed,complete,time_s,distance_m,collided,active_collisions,contact_samples,min_person_distance_m,personal_intrusions,intimate_intrusions,planner_failures,control_cycles,policy_silences,wall_s,path_efficiency,path_irregularity_radpm,intimate_time_s,personal_time_s,min_ttc_s,rms_jerk_mps3,stopped_time_s,longest_stop_near_people_s,froze\n",
    );
    for r in &records {
        let m = &r.metrics;
        let _ = writeln!(
            runs_csv,
            "{},\"{}\",{},{},{:.3},{:.3},{},{},{},{:.3},{},{},{},{},{},{:.3},{:.4},{:.4},{:.2},{:.2},{:.3},{:.3},{:.2},{:.2},{}",
            r.scene,
            r.method,
            r.seed,
            m.complete,
            m.time_s,
            m.distance_m,
            m.collided,
            m.active_collisions,
            m.contact_samples,
            m.min_person_distance_m,
            m.personal_intrusions,
            m.intimate_intrusions,
            r.planner_failures,
            r.control_cycles,
            r.policy_silences,
            r.wall_s,
            m.path_efficiency(),
            m.path_irregularity_radpm(),
            m.intimate_time_s,
            m.personal_time_s,
            m.min_ttc_s,
            m.rms_jerk_mps3,
            m.stopped_time_s,
            m.longest_stop_near_people_s,
            m.froze
        );
    }
    write(&args.out.join("runs.csv"), runs_csv)?;
    write(
        &args.out.join("contacts.csv"),
        report::contacts_csv(&records),
    )?;
    let seeds: Vec<String> = p.seeds().iter().map(u64::to_string).collect();
    write(
        &args.out.join("command.txt"),
        format!(
            "{command_line}\n\ntime limit: {} s\nscenes: {}\nmethods: {}\nperception: {}\nnavigation: {}\nparams: {} (effective values in params.yaml)\nseeds (every method): {}\nwall: {wall_s:.1} s on {} threads\ngit: {}\n",
            time_limit_s,
            p.scenes.join(","),
            method_names.join(","),
            p.perception.as_str(),
            p.navigation.as_str(),
            setup
                .params
                .files
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            seeds.join(","),
            p.threads,
            git_describe()
        ),
    )?;
    if args.plots {
        plots(args, &setup, &summaries, &scene_names, &method_names)?;
    }
    Ok(Outcome {
        records,
        summaries,
        wall_s,
    })
}

fn git_describe() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map_or_else(
            || "unknown".into(),
            |o| String::from_utf8_lossy(&o.stdout).trim().to_string(),
        )
}

fn plots(
    args: &Args,
    setup: &Setup,
    summaries: &[Summary],
    scene_names: &[String],
    methods: &[String],
) -> anyhow::Result<()> {
    let p = &args.protocol;
    let dir = args.out.join("plots");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    type Metric = (&'static str, fn(&Summary) -> f64);
    let metrics: [Metric; 6] = [
        ("complete", |s| s.complete.count as f64),
        ("mean_time_s", |s| s.mean_time_s),
        ("mean_distance_m", |s| s.mean_distance_m),
        ("collided_runs", |s| s.collided.count as f64),
        ("tcc", |s| s.tcc as f64),
        ("personal_intrusions", |s| s.personal_intrusions as f64),
    ];
    for (name, f) in metrics {
        let values: Vec<Vec<f64>> = scene_names
            .iter()
            .map(|s| {
                methods
                    .iter()
                    .map(|m| {
                        summaries
                            .iter()
                            .find(|x| &x.scene == s && &x.method == m)
                            .map_or(f64::NAN, f)
                    })
                    .collect()
            })
            .collect();
        let png = report::bar_chart(&values).rasterise(20.0)?.to_png()?;
        write(&dir.join(format!("bars_{name}.png")), png)?;
    }
    // A sample run per scene and method (the first seed), with the weights over time.
    let seed = p.first_seed;
    let mut jobs = Vec::new();
    for s in &p.scenes {
        let scene = Arc::new(protocol::scene(s, setup, p.navigation)?);
        for m in &p.methods {
            jobs.push((Arc::clone(&scene), m.clone()));
        }
    }
    // Spread over the worker threads like the protocol; files are written by each worker.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let errors: std::sync::Mutex<Vec<anyhow::Error>> = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..p.threads.max(1).min(jobs.len().max(1)) {
            scope.spawn(|| {
                while let Some((scene, m)) =
                    jobs.get(next.fetch_add(1, std::sync::atomic::Ordering::SeqCst))
                {
                    if let Err(e) = sample_run(&dir, setup, p, scene, m, seed)
                        && let Ok(mut errs) = errors.lock()
                    {
                        errs.push(e);
                    }
                }
            });
        }
    });
    let errors = errors.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = errors.into_iter().next() {
        return Err(e);
    }
    Ok(())
}

/// One sample run's pictures: the episode and the weights over time.
fn sample_run(
    dir: &Path,
    setup: &Setup,
    p: &Protocol,
    scene: &protocol::Scene,
    m: &protocol::Method,
    seed: u64,
) -> anyhow::Result<()> {
    let (_, st) = protocol::run_one(setup, scene, m, seed, p.perception, p.navigation, 5)
        .with_context(|| format!("sample run {} / {} / seed {seed}", scene.name, m.name))?;
    let pic = st.track().picture(
        st.sim().world(),
        &st.sim().params().robot.footprint,
        Some(st.sim_state()),
        10,
    );
    let base = format!("{}_{}", slug(&scene.name), slug(&m.name));
    write(
        &dir.join(format!("sample_{base}.png")),
        pic.rasterise(20.0)?.to_png()?,
    )?;
    let w = report::weights_plot(&st.stats().actions, st.metrics().time_s);
    write(
        &dir.join(format!("weights_{base}.png")),
        w.rasterise(10.0)?.to_png()?,
    )?;
    Ok(())
}

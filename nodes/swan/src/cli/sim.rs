//! `swan sim` (also `swan-sim`): the whole stack against the headless simulator, each node its
//! own process over DDS, supervised.
//!
//! ```text
//! swan sim [--scene NAME|FILE] [--runs N] [--real-time-factor R] [--seed S] [--out DIR]
//!          [--isolated] [--nodes a,b,...] [--no-bag] [--params-dir DIR] [--params FILE...]
//!          [--timeout-s S] [--policy MODEL.onnx | --no-policy]
//! swan sim --write-map SCENE DIR [--resolution-m R]
//! ```
//!
//! Starts `headless_sim` and every stack node (`leg_tracker`, `local_maps`, `route_planner`,
//! `st_planner`, `traj_tracker`) with `params/<node>.yaml` then `params/stack_sim.yaml`
//! (`use_sim_time`, the simulator's settings) then the user's `--params` files, the same files
//! `swan eval` reads (`swan_stack::StackParams`, checked for one robot before anything starts,
//! and written to the out dir as `params.yaml`), plus `swan-bag record` for a bag of the run and
//! `weight_policy` (the learned weights, 1 Hz) when a model is there: the shipped
//! `train/models/weight_policy.onnx` of the repository, or `--policy PATH`; without one (or
//! with `--no-policy`) the planner plans on its default weights, and the start-up line says so. A
//! node that exits before the runs are done fails the run, with its last stderr lines; Ctrl-C
//! (or SIGTERM) stops everything. It follows `/sim/events`, `/tf`, `/sim/people` and
//! `/goal_pose` to show progress and, at the end, prints the episode metrics (the END events)
//! and writes into the out dir `metrics.csv`, a picture of each run (`run_K.png`: scene,
//! crowd tracks, robot path, footprint at collisions), the weights the planner received
//! (`weights.csv`, `weights_K.png`), a `summary.txt`, the bag and each node's log.
//! `--isolated` runs it all in a fresh network namespace (loopback only), like
//! `tools/netns-run.sh`. `--write-map` rasterises a scene into a map_server prior map.
//!
//! Exit status: 0 when every run ended, 1 when a node failed or the runs did not finish, 2 on
//! bad arguments, 130 when interrupted.

use anyhow::{Context as _, bail};
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::{BufRead as _, BufReader, IsTerminal as _, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use swan_common::{DVec2, Footprint, PlannerWeights, Pose2, Time, WeightsCommand};
use swan_msgs::convert;
use swan_msgs::geometry_msgs::PoseStamped;
use swan_msgs::people_msgs::People;
use swan_msgs::swan_msgs::{
    EpisodeEvent, EpisodeMetrics, PlannerStatus as StatusMsg, PlannerWeights as WeightsMsg,
};
use swan_msgs::tf2_msgs::TFMessage;
use swan_ros::{Node, Qos};
use swan_route_planner::map::{to_map_server, write_pgm};
use swan_sim::render::EpisodeTrack;
use swan_sim::world::World;
use swan_stack::StackParams;

const USAGE: &str = "usage:
  swan sim [--scene NAME|FILE] [--runs N] [--real-time-factor R] [--seed S] [--out DIR]
           [--isolated] [--nodes a,b,...] [--no-bag] [--params-dir DIR] [--params FILE...]
           [--timeout-s S] [--policy MODEL.onnx | --no-policy]
  swan sim --write-map SCENE DIR [--resolution-m R]

  --scene             a built-in scene (training, test1_obstacles, test2_crowd, test3_indoor)
                      or a scene file (default test3_indoor)
  --runs              episodes to run (default 1)
  --real-time-factor  simulated seconds per wall second (default 3)
  --seed              seed of the first episode; episode k uses seed + k (default 0)
  --out               output folder (default runs/<scene>-<unix time>)
  --isolated          run everything in a fresh network namespace (root; loopback only)
  --nodes             the stack nodes to start (default: all of them; `none` for the
                      simulator alone)
  --no-bag            do not record a bag
  --params-dir        where <node>.yaml, stack_sim.yaml and maps/ are (default ./params,
                      else the repository's params/ beside the binaries)
  --params            a ROS 2 params file every node gets after its own (repeatable; later
                      files win): the files `swan eval --params` takes
  --timeout-s         wall-clock limit for the whole run (default from runs and speed)
  --policy            the weight policy's ONNX model (default: the repository's
                      train/models/weight_policy.onnx when it exists)
  --no-policy         no weight policy: the planner plans on its default weights";

/// The stack nodes, in start order.
const STACK: &[&str] = &[
    "route_planner",
    "leg_tracker",
    "local_maps",
    "st_planner",
    "traj_tracker",
];
/// The shipped weight policy, relative to the repository (the folder above `params/`).
const SHIPPED_MODEL: &str = "train/models/weight_policy.onnx";
/// The weight policy's node (not in `STACK`: `--policy` / `--no-policy` choose it).
const POLICY_NODE: &str = "weight_policy";
/// Lines of stderr kept per process for the failure report: the first and the last ones.
const HEAD_LINES: usize = 6;
const TAIL_LINES: usize = 20;

#[derive(Debug, Clone)]
struct Options {
    scene: String,
    runs: u32,
    real_time_factor: f64,
    seed: u64,
    out: Option<PathBuf>,
    isolated: bool,
    nodes: Vec<String>,
    bag: bool,
    params_dir: Option<PathBuf>,
    params: Vec<PathBuf>,
    timeout_s: Option<f64>,
    policy: PolicyChoice,
}

/// Where the planner's weights come from, as asked on the command line.
#[derive(Debug, Clone, PartialEq)]
enum PolicyChoice {
    /// The repository's shipped model if it exists, else none (said at start-up).
    Shipped,
    /// `--policy PATH`: this model, which must exist.
    Model(PathBuf),
    /// `--no-policy`.
    Off,
}

/// What the run does about weights, decided before anything starts.
#[derive(Debug, Clone, PartialEq)]
enum WeightPlan {
    /// Start `weight_policy` with this model (absolute path).
    Policy(PathBuf),
    /// No policy node; why (shown at start-up and in the summary).
    Defaults(String),
}

enum Mode {
    Run(Options),
    WriteMap {
        scene: String,
        dir: PathBuf,
        resolution_m: f64,
    },
    Help,
}

fn parse_args(args: &[String]) -> anyhow::Result<Mode> {
    let mut o = Options {
        scene: "test3_indoor".into(),
        runs: 1,
        real_time_factor: 3.0,
        seed: 0,
        out: None,
        isolated: false,
        nodes: STACK.iter().map(|s| s.to_string()).collect(),
        bag: true,
        params_dir: None,
        params: Vec::new(),
        timeout_s: None,
        policy: PolicyChoice::Shipped,
    };
    let mut policy_flags = 0;
    let mut write_map: Option<(String, PathBuf)> = None;
    let mut resolution_m = 0.05;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| {
            it.next()
                .cloned()
                .with_context(|| format!("{name} needs a value"))
        };
        match a.as_str() {
            "-h" | "--help" => return Ok(Mode::Help),
            "--scene" => o.scene = value("--scene")?,
            "--runs" => {
                let v = value("--runs")?;
                o.runs = v
                    .parse()
                    .ok()
                    .filter(|n| *n >= 1)
                    .with_context(|| format!("--runs `{v}`: a whole number >= 1"))?;
            }
            "--real-time-factor" => {
                let v = value("--real-time-factor")?;
                o.real_time_factor = v
                    .parse()
                    .ok()
                    .filter(|r: &f64| r.is_finite() && (0.01..=100.0).contains(r))
                    .with_context(|| {
                        format!("--real-time-factor `{v}`: a number in [0.01, 100]")
                    })?;
            }
            "--seed" => {
                let v = value("--seed")?;
                o.seed = v
                    .parse()
                    .ok()
                    .filter(|s| *s <= i64::MAX as u64)
                    .with_context(|| format!("--seed `{v}`: a whole number >= 0"))?;
            }
            "--out" => o.out = Some(value("--out")?.into()),
            "--isolated" => o.isolated = true,
            "--no-bag" => o.bag = false,
            "--nodes" => {
                let v = value("--nodes")?;
                o.nodes = if v == "none" {
                    Vec::new()
                } else {
                    v.split(',')
                        .map(str::trim)
                        .filter(|s| !s.is_empty())
                        .map(String::from)
                        .collect()
                };
                if let Some(bad) = o.nodes.iter().find(|n| !STACK.contains(&n.as_str())) {
                    bail!(
                        "--nodes: `{bad}` is not a stack node ({})",
                        STACK.join(", ")
                    );
                }
            }
            "--params-dir" => o.params_dir = Some(value("--params-dir")?.into()),
            "--params" => {
                let f = PathBuf::from(value("--params")?);
                // Absolute: the nodes run in the same working directory, but say which file.
                o.params.push(std::path::absolute(&f).unwrap_or(f));
            }
            "--policy" => {
                o.policy = PolicyChoice::Model(value("--policy")?.into());
                policy_flags += 1;
            }
            "--no-policy" => {
                o.policy = PolicyChoice::Off;
                policy_flags += 1;
            }
            "--timeout-s" => {
                let v = value("--timeout-s")?;
                o.timeout_s = Some(
                    v.parse()
                        .ok()
                        .filter(|t: &f64| t.is_finite() && *t > 0.0)
                        .with_context(|| format!("--timeout-s `{v}`: a number > 0"))?,
                );
            }
            "--write-map" => {
                let scene = value("--write-map")?;
                let dir = value("--write-map")?;
                write_map = Some((scene, dir.into()));
            }
            "--resolution-m" => {
                let v = value("--resolution-m")?;
                resolution_m = v
                    .parse()
                    .ok()
                    .filter(|r: &f64| r.is_finite() && *r >= 0.01 && *r <= 1.0)
                    .with_context(|| format!("--resolution-m `{v}`: a number in [0.01, 1]"))?;
            }
            other => bail!("unknown argument `{other}`"),
        }
    }
    if policy_flags > 1 {
        bail!("--policy and --no-policy: give one of them, once");
    }
    Ok(match write_map {
        Some((scene, dir)) => Mode::WriteMap {
            scene,
            dir,
            resolution_m,
        },
        None => Mode::Run(o),
    })
}

/// `swan sim ARGS...`: the exit status.
pub fn main(args: Vec<String>) -> ExitCode {
    let mode = match parse_args(&args) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("swan sim: {e:#}\n\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let result = match mode {
        Mode::Help => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Mode::WriteMap {
            scene,
            dir,
            resolution_m,
        } => write_map(&scene, &dir, resolution_m).map(|()| ExitCode::SUCCESS),
        Mode::Run(o) if o.isolated && std::env::var_os("SWAN_SIM_ISOLATED").is_none() => {
            isolate(&args)
        }
        Mode::Run(o) => run(o),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("swan sim: {e:#}");
            ExitCode::from(1)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Scenes and prior maps

/// The scene: a file if the path exists, else a built-in scene by name.
fn load_world(scene: &str) -> anyhow::Result<World> {
    Ok(swan_sim::scenes::find(scene)?.0)
}

/// Writes `DIR/<name>.yaml` and `.pgm`; returns the YAML's path.
fn write_map_files(
    world: &World,
    name: &str,
    dir: &Path,
    resolution_m: f64,
) -> anyhow::Result<PathBuf> {
    let grid = swan_sim::prior_map::rasterise(world, resolution_m);
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let (image, yaml) = to_map_server(&grid, &format!("{name}.pgm"));
    let header = format!(
        "# Prior map of the simulator scene `{name}` ({} x {} cells at {resolution_m} m), made by\n# swan sim --write-map {name} DIR --resolution-m {resolution_m}\n",
        grid.width, grid.height
    );
    let pgm = dir.join(format!("{name}.pgm"));
    std::fs::write(&pgm, write_pgm(&image))
        .with_context(|| format!("cannot write {}", pgm.display()))?;
    let yaml_path = dir.join(format!("{name}.yaml"));
    std::fs::write(&yaml_path, header + &yaml)
        .with_context(|| format!("cannot write {}", yaml_path.display()))?;
    Ok(yaml_path)
}

fn write_map(scene: &str, dir: &Path, resolution_m: f64) -> anyhow::Result<()> {
    let world = load_world(scene)?;
    let name = scene_name(scene);
    let path = write_map_files(&world, &name, dir, resolution_m)?;
    println!("wrote {} (and .pgm)", path.display());
    Ok(())
}

fn scene_name(scene: &str) -> String {
    swan_sim::scenes::scene_name(scene)
}

// ---------------------------------------------------------------------------------------------
// Isolation

/// Re-runs this command inside a fresh network and PID namespace with loopback up.
fn isolate(args: &[String]) -> anyhow::Result<ExitCode> {
    let exe = std::env::current_exe().context("cannot find this program's path")?;
    // `swan-sim ARGS` or `swan sim ARGS`, whichever this process is.
    let command: &[&str] = match exe.file_name().and_then(|n| n.to_str()) {
        Some("swan-sim") => &[],
        _ => &["sim"],
    };
    let domain = std::env::var("ROS_DOMAIN_ID").unwrap_or_else(|_| {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        (1 + nanos % 200).to_string()
    });
    let status = Command::new("unshare")
        .args(["--net", "--pid", "--fork", "--kill-child", "--", "bash", "-c"])
        .arg(r#"ip link set lo up || { echo "swan sim: cannot bring up loopback in the namespace" >&2; exit 125; }; exec "$@""#)
        .arg("swan-sim")
        .arg(&exe)
        .args(command)
        .args(args)
        .env("SWAN_SIM_ISOLATED", "1")
        .env("ROS_DOMAIN_ID", &domain)
        .env("SWAN_DDS_INTERFACES", "lo")
        .status()
        .context("cannot run `unshare` for --isolated (util-linux; needs root)")?;
    Ok(match status.code() {
        Some(0) => ExitCode::SUCCESS,
        Some(125) | None => {
            eprintln!("swan sim: --isolated needs network namespaces (root and `unshare`, `ip`)");
            ExitCode::from(1)
        }
        Some(c) => ExitCode::from(u8::try_from(c).unwrap_or(1)),
    })
}

// ---------------------------------------------------------------------------------------------
// Processes

/// A supervised child: its log file gets stdout and stderr; the last stderr lines are kept.
struct Supervised {
    name: String,
    child: Child,
    tail: Arc<Mutex<VecDeque<String>>>,
    log: PathBuf,
    readers: Vec<std::thread::JoinHandle<()>>,
}

impl Supervised {
    fn spawn(name: &str, program: &Path, args: &[String], logs: &Path) -> anyhow::Result<Self> {
        let log = logs.join(format!("{name}.log"));
        let file = std::fs::File::create(&log)
            .with_context(|| format!("cannot create {}", log.display()))?;
        let file = Arc::new(Mutex::new(file));
        let mut child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot start {name} ({})", program.display()))?;
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        let mut readers = Vec::new();
        let pipes: [(Option<Box<dyn std::io::Read + Send>>, bool); 2] = [
            (child.stdout.take().map(|p| Box::new(p) as _), false),
            (child.stderr.take().map(|p| Box::new(p) as _), true),
        ];
        for (pipe, keep) in pipes {
            let Some(pipe) = pipe else { continue };
            let (file, tail) = (file.clone(), tail.clone());
            readers.push(std::thread::spawn(move || {
                for line in BufReader::new(pipe).lines() {
                    let Ok(line) = line else { break };
                    if let Ok(mut f) = file.lock() {
                        let _ = writeln!(f, "{line}");
                    }
                    if keep && let Ok(mut t) = tail.lock() {
                        // The first lines (the error of a node that fails at start-up) and the
                        // last ones (what it did before it died), with a gap marker between.
                        if t.len() == HEAD_LINES + TAIL_LINES {
                            t.remove(HEAD_LINES);
                            if t.get(HEAD_LINES).is_none_or(|l| l != "...") {
                                t[HEAD_LINES] = "...".into();
                            }
                        }
                        t.push_back(line);
                    }
                }
            }));
        }
        Ok(Self {
            name: name.to_string(),
            child,
            tail,
            log,
            readers,
        })
    }

    /// The last stderr lines; after the process exited, all of them (the readers are joined).
    fn tail(&mut self) -> String {
        if matches!(self.child.try_wait(), Ok(Some(_))) {
            for r in self.readers.drain(..) {
                let _ = r.join();
            }
        }
        self.tail
            .lock()
            .map(|t| t.iter().map(|l| format!("    | {l}\n")).collect())
            .unwrap_or_default()
    }

    /// SIGINT (the nodes' clean shutdown), then SIGKILL after `grace`.
    fn stop(&mut self, grace: Duration) {
        if matches!(self.child.try_wait(), Ok(Some(_))) {
            return;
        }
        let _ = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline {
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        log::warn!("{} did not stop within {:?}: killing it", self.name, grace);
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Where `name` is: beside this binary.
fn binary(name: &str) -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let p = exe.parent()?.join(name);
    p.is_file().then_some(p)
}

fn find_params_dir(given: Option<&Path>) -> anyhow::Result<PathBuf> {
    Ok(swan_stack::params::find_params_dir(given)?)
}

/// Where the shipped model may be: the repository of the params folder (its parent), then the
/// repository beside the binaries (target/<profile>/swan-sim), as `find_params_dir` looks.
fn shipped_model_candidates(params_dir: &Path) -> Vec<PathBuf> {
    let mut c = Vec::new();
    let params_abs = std::path::absolute(params_dir).unwrap_or_else(|_| params_dir.to_owned());
    if let Some(repo) = params_abs.parent() {
        c.push(repo.join(SHIPPED_MODEL));
    }
    if let Ok(exe) = std::env::current_exe() {
        for up in exe.ancestors().skip(1).take(4) {
            let m = up.join(SHIPPED_MODEL);
            if !c.contains(&m) {
                c.push(m);
            }
        }
    }
    c
}

/// The weights of this run: the policy node with a model, or the planner's defaults and why.
/// A `--policy` model that is not a file is an error; a missing shipped model is not (the run
/// goes on without the policy and says so).
fn plan_weights(
    choice: &PolicyChoice,
    nodes: &[String],
    shipped: &[PathBuf],
) -> anyhow::Result<WeightPlan> {
    let absolute = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_owned());
    if let PolicyChoice::Model(p) = choice
        && !p.is_file()
    {
        bail!("--policy {}: no such model file", p.display());
    }
    if !nodes.iter().any(|n| n == "st_planner") {
        return Ok(WeightPlan::Defaults(
            "no weight policy: st_planner is not among --nodes".into(),
        ));
    }
    Ok(match choice {
        PolicyChoice::Off => WeightPlan::Defaults(
            "no weight policy (--no-policy): the planner plans on its default weights".into(),
        ),
        PolicyChoice::Model(p) => WeightPlan::Policy(absolute(p)),
        PolicyChoice::Shipped => match shipped.iter().find(|p| p.is_file()) {
            Some(p) => WeightPlan::Policy(absolute(p)),
            None => WeightPlan::Defaults(format!(
                "NO WEIGHT POLICY: no model at {} (train one: train/README.md, or give --policy \
                 MODEL.onnx; --no-policy to run without one on purpose): the planner plans on \
                 its default weights",
                shipped
                    .first()
                    .map_or_else(|| SHIPPED_MODEL.into(), |p| p.display().to_string())
            )),
        },
    })
}

// ---------------------------------------------------------------------------------------------
// The run

/// One episode as seen over DDS.
#[derive(Default)]
struct EpisodeRecord {
    track: EpisodeTrack,
    /// Person id -> index in `track.people`.
    person_index: HashMap<u64, usize>,
    collision_poses: Vec<Pose2>,
    last_robot_sample: Option<Time>,
    start: Option<Time>,
    seed: u64,
    /// The END event's metrics.
    metrics: Option<EpisodeMetrics>,
    /// `/st_planner/weights` messages during the episode, by source.
    weights_messages: BTreeMap<&'static str, u64>,
    /// The weights the planner had in force, from its status: a sample when they changed.
    weights: Vec<WeightSample>,
    /// The planner's status messages by where its weights came from (`weights_source`).
    planner_weights: BTreeMap<&'static str, u64>,
}

/// The planner's weights in force from one status: sim time since the episode's start, the
/// five weights, where they came from (and the policy's reason when it could not speak).
#[derive(Debug, Clone, PartialEq)]
struct WeightSample {
    t_s: f64,
    weights: [f64; 5],
    source: &'static str,
    reason: String,
}

impl EpisodeRecord {
    fn messages(&self, source: &str) -> u64 {
        self.weights_messages.get(source).copied().unwrap_or(0)
    }

    /// The share of the planner's status messages planned on the policy's own weights.
    fn planner_policy_fraction(&self) -> Option<f64> {
        let total: u64 = self.planner_weights.values().sum();
        (total > 0)
            .then(|| self.planner_weights.get("policy").copied().unwrap_or(0) as f64 / total as f64)
    }
}

/// The name of a `PlannerStatus.weights_source` value.
fn weights_source_name(code: u8) -> &'static str {
    match code {
        StatusMsg::WEIGHTS_DEFAULT => "default",
        StatusMsg::WEIGHTS_POLICY => "policy",
        StatusMsg::WEIGHTS_FIXED => "fixed",
        StatusMsg::WEIGHTS_POLICY_FALLBACK => "policy_fallback",
        StatusMsg::WEIGHTS_TIMEOUT => "timeout",
        _ => "unknown",
    }
}

#[derive(Default)]
struct Observer {
    map_to_odom: Pose2,
    odom_to_base: Option<Pose2>,
    robot: Option<(Time, Pose2)>,
    goal: Option<DVec2>,
    episodes: BTreeMap<u32, EpisodeRecord>,
    current: Option<u32>,
    ended: u32,
    /// Where the planner's newest weights came from, the policy's newest reason for not
    /// speaking, and weights messages refused as malformed.
    last_weights_source: Option<&'static str>,
    last_fallback_reason: String,
    weights_malformed: u64,
}

impl Observer {
    fn on_tf(&mut self, msg: &TFMessage) {
        let mut stamp = None;
        for t in &msg.transforms {
            let Ok((parent, child, pose)) = convert::transform_from_msg(t) else {
                continue;
            };
            match (
                parent.trim_start_matches('/'),
                child.trim_start_matches('/'),
            ) {
                ("map", "odom") => self.map_to_odom = pose,
                ("odom", "base_link") => {
                    self.odom_to_base = Some(pose);
                    stamp = Some(convert::time_from_msg(&t.header.stamp));
                }
                _ => {}
            }
        }
        let (Some(stamp), Some(base)) = (stamp, self.odom_to_base) else {
            return;
        };
        let pose = self.map_to_odom.compose(&base);
        self.robot = Some((stamp, pose));
        if let Some(ep) = self.current_episode()
            && ep
                .last_robot_sample
                .is_none_or(|t| stamp.secs_since(t) >= 0.1)
        {
            ep.track.robot.push(pose);
            ep.last_robot_sample = Some(stamp);
        }
    }

    /// The episode running (started and not ended), if any.
    fn current_episode(&mut self) -> Option<&mut EpisodeRecord> {
        self.current
            .and_then(|k| self.episodes.get_mut(&k))
            .filter(|ep| ep.start.is_some() && ep.metrics.is_none())
    }

    fn on_weights(&mut self, msg: &WeightsMsg) {
        let Ok((_, command)) = convert::weights_from_msg(msg) else {
            self.weights_malformed += 1;
            return;
        };
        if let WeightsCommand::Fallback { reason } = &command {
            self.last_fallback_reason.clone_from(reason);
        }
        if let Some(ep) = self.current_episode() {
            *ep.weights_messages
                .entry(command.source().as_str())
                .or_default() += 1;
        }
    }

    fn on_status(&mut self, msg: &StatusMsg) {
        let source = weights_source_name(msg.weights_source);
        self.last_weights_source = Some(source);
        let reason = if msg.weights_source == StatusMsg::WEIGHTS_POLICY_FALLBACK {
            self.last_fallback_reason.clone()
        } else {
            String::new()
        };
        let stamp = convert::time_from_msg(&msg.header.stamp);
        let Some(ep) = self.current_episode() else {
            return;
        };
        *ep.planner_weights.entry(source).or_default() += 1;
        let Some(start) = ep.start else { return };
        let t_s = stamp.secs_since(start);
        let weights = [
            msg.w_time,
            msg.w_feasibility,
            msg.w_yaw_rate,
            msg.w_static,
            msg.w_dynamic,
        ];
        // Stamps before the start belong to the previous episode's world.
        let changed = ep
            .weights
            .last()
            .is_none_or(|w| w.weights != weights || w.source != source);
        if t_s >= 0.0 && changed {
            ep.weights.push(WeightSample {
                t_s,
                weights,
                source,
                reason,
            });
        }
    }

    fn on_people(&mut self, msg: &People) {
        let (people, _) = convert::people_from_msg(msg, 0.25);
        let to_map = if people.frame_id.trim_start_matches('/') == "map" {
            Pose2::IDENTITY
        } else {
            self.map_to_odom
        };
        let Some(ep) = self.current_episode() else {
            return;
        };
        for p in people.people {
            let at = to_map.transform_point(p.position_m);
            // A person who jumped (respawned at a route's end) starts a new track line.
            let jumped = ep
                .person_index
                .get(&p.id)
                .and_then(|&i| ep.track.people.get(i))
                .and_then(|t| t.last())
                .is_some_and(|last| (*last - at).length() > 1.0);
            if jumped || !ep.person_index.contains_key(&p.id) {
                ep.person_index.insert(p.id, ep.track.people.len());
                ep.track.people.push(Vec::new());
            }
            if let Some(t) = ep
                .person_index
                .get(&p.id)
                .and_then(|&i| ep.track.people.get_mut(i))
            {
                t.push(at);
            }
        }
    }

    fn on_event(&mut self, e: &EpisodeEvent) {
        let stamp = convert::time_from_msg(&e.header.stamp);
        let ep = self.episodes.entry(e.episode).or_default();
        match e.kind {
            EpisodeEvent::START => {
                ep.start = Some(stamp);
                ep.seed = e.seed;
                ep.track.goal = Some(DVec2::new(e.goal.x, e.goal.y));
                self.current = Some(e.episode);
            }
            EpisodeEvent::COLLISION => {
                if let Some((_, pose)) = self.robot {
                    ep.track.contacts.push((pose.position(), true));
                    ep.collision_poses.push(pose);
                }
            }
            EpisodeEvent::END => {
                if ep.metrics.is_none() {
                    self.ended += 1;
                }
                ep.seed = e.seed;
                ep.metrics = Some(e.metrics.clone());
            }
            _ => {}
        }
    }
}

const COLUMNS: &[&str] = &[
    "episode",
    "seed",
    "complete",
    "time_s",
    "distance_m",
    "collided",
    "active_collisions",
    "min_person_distance_m",
    "intimate_intrusions",
    "personal_intrusions",
    "stopped_time_s",
    "froze",
    "min_ttc_s",
    "path_efficiency",
    // The weights, seen by swan sim itself: `/st_planner/weights` messages of the episode by
    // source, and the share of the planner's status messages planned on the policy's weights.
    "policy_periods",
    "fallback_periods",
    "planner_on_policy",
];

/// One row of the metrics table, by column.
fn row(k: u32, ep: &EpisodeRecord, m: &EpisodeMetrics) -> Vec<String> {
    vec![
        k.to_string(),
        ep.seed.to_string(),
        m.complete.to_string(),
        format!("{:.2}", m.time_s),
        format!("{:.2}", m.distance_m),
        m.collided.to_string(),
        m.active_collisions.to_string(),
        format!("{:.3}", m.min_person_distance_m),
        m.intimate_intrusions.to_string(),
        m.personal_intrusions.to_string(),
        format!("{:.1}", m.stopped_time_s),
        m.froze.to_string(),
        format!("{:.2}", m.min_ttc_s),
        match swan_sim::sim::path_efficiency(m.straight_line_m, m.distance_m) {
            e if e.is_nan() => "-".into(),
            e => format!("{e:.3}"),
        },
        ep.messages("policy").to_string(),
        ep.messages("fallback").to_string(),
        ep.planner_policy_fraction()
            .map_or("-".into(), |f| format!("{f:.2}")),
    ]
}

fn metrics_table(episodes: &BTreeMap<u32, EpisodeRecord>) -> (String, String) {
    let mut table = String::new();
    let widths: Vec<usize> = COLUMNS.iter().map(|c| c.len().max(6)).collect();
    for (c, w) in COLUMNS.iter().zip(&widths) {
        table.push_str(&format!("{c:>w$} "));
    }
    table.push('\n');
    let mut csv = COLUMNS.join(",") + "\n";
    let (mut complete, mut n, mut times, mut dists, mut collided, mut active) =
        (0, 0, Vec::new(), Vec::new(), 0, 0u64);
    let (mut policy, mut fallback, mut planner_policy, mut planner_all) = (0, 0, 0u64, 0u64);
    for (k, ep) in episodes {
        let Some(m) = ep.metrics.as_ref() else {
            continue;
        };
        n += 1;
        policy += ep.messages("policy");
        fallback += ep.messages("fallback");
        planner_policy += ep.planner_weights.get("policy").copied().unwrap_or(0);
        planner_all += ep.planner_weights.values().sum::<u64>();
        let cells = row(*k, ep, m);
        for (c, w) in cells.iter().zip(&widths) {
            table.push_str(&format!("{c:>w$} "));
        }
        table.push('\n');
        csv.push_str(&cells.join(","));
        csv.push('\n');
        if m.complete {
            complete += 1;
            times.push(m.time_s);
            dists.push(m.distance_m);
        }
        if m.collided {
            collided += 1;
        }
        active += m.active_collisions;
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            "-".to_string()
        } else {
            format!("{:.2}", v.iter().sum::<f64>() / v.len() as f64)
        }
    };
    table.push_str(&format!(
        "\ncomplete {complete}/{n}, mean time of complete runs {} s, mean distance {} m, collided runs {collided}, active collisions {active}\n",
        mean(&times),
        mean(&dists)
    ));
    table.push_str(&format!(
        "weights: {policy} policy period(s), {fallback} fallback; the planner planned on policy weights in {}\n",
        if planner_all > 0 {
            format!(
                "{planner_policy} of {planner_all} status messages ({:.0} %)",
                100.0 * planner_policy as f64 / planner_all as f64
            )
        } else {
            "- (no planner status seen)".into()
        }
    ));
    (table, csv)
}

/// `weights.csv`: the weights the planner had in force in every episode, a row when they
/// changed (time since the episode's start), with where they came from.
fn weights_csv(episodes: &BTreeMap<u32, EpisodeRecord>) -> String {
    let mut csv = format!(
        "episode,t_s,{},source,reason\n",
        PlannerWeights::NAMES.join(",")
    );
    for (k, ep) in episodes {
        for w in &ep.weights {
            let weights: Vec<String> = w.weights.iter().map(|v| format!("{v:.6}")).collect();
            csv.push_str(&format!(
                "{k},{:.3},{},{},\"{}\"\n",
                w.t_s,
                weights.join(","),
                w.source,
                w.reason.replace('"', "\"\"")
            ));
        }
    }
    csv
}

/// `weights_K.png`: the weights over the episode (the paper's Figure 6), one step line per
/// weight in swan-eval's palette order (w_time, w_feasibility, w_yaw_rate, w_static, w_dynamic).
fn write_weight_plots(out: &Path, episodes: &BTreeMap<u32, EpisodeRecord>) -> Vec<String> {
    let mut problems = Vec::new();
    for (k, ep) in episodes.iter().filter(|(_, e)| !e.weights.is_empty()) {
        let series: Vec<(f64, Vec<f64>)> = ep
            .weights
            .iter()
            .map(|w| (w.t_s, w.weights.to_vec()))
            .collect();
        let end_s = ep.metrics.as_ref().map_or(0.0, |m| m.time_s);
        let path = out.join(format!("weights_{k}.png"));
        let png = swan_eval::report::weights_plot(&series, end_s)
            .rasterise(20.0)
            .and_then(|img| img.to_png())
            .map_err(|e| e.to_string())
            .and_then(|bytes| std::fs::write(&path, bytes).map_err(|e| e.to_string()));
        if let Err(e) = png {
            problems.push(format!("{}: {e}", path.display()));
        }
    }
    problems
}

fn write_pictures(
    out: &Path,
    world: &World,
    footprint: &Footprint,
    episodes: &BTreeMap<u32, EpisodeRecord>,
) -> Vec<String> {
    let mut problems = Vec::new();
    for (k, ep) in episodes {
        let mut pic = ep.track.picture(world, footprint, None, 25);
        for pose in &ep.collision_poses {
            pic.footprint(footprint, pose, 0.06, swan_sim::render::COLLISION);
        }
        let path = out.join(format!("run_{k}.png"));
        let png = pic
            .rasterise(40.0)
            .and_then(|img| img.to_png())
            .map_err(|e| e.to_string())
            .and_then(|bytes| std::fs::write(&path, bytes).map_err(|e| e.to_string()));
        if let Err(e) = png {
            problems.push(format!("{}: {e}", path.display()));
        }
    }
    problems
}

fn run(o: Options) -> anyhow::Result<ExitCode> {
    let world = load_world(&o.scene)?;
    let name = scene_name(&o.scene);
    let params_dir = find_params_dir(o.params_dir.as_deref())?;
    // The files every node gets, loaded the way each node loads them, and checked: one robot.
    let files = StackParams::sim_files(&params_dir, &o.params);
    let stack = StackParams::load(&files)?;
    stack.check_robot()?;
    let footprint = stack.headless_sim.sim.robot.footprint;
    let time_limit_s = stack.headless_sim.sim.episode.time_limit_s;
    let weight_plan = plan_weights(&o.policy, &o.nodes, &shipped_model_candidates(&params_dir))?;
    let out = o.out.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        PathBuf::from(format!("runs/{name}-{secs}"))
    });
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let effective = out.join("params.yaml");
    std::fs::write(&effective, stack.dump()?)
        .with_context(|| format!("cannot write {}", effective.display()))?;

    // The prior map: params/maps/<scene>.yaml, else rasterised from the scene into the out dir
    // (the rule the in-process stack follows: swan_stack::prior).
    let map_file = match swan_stack::prior::map_file(&params_dir, &name) {
        p if p.is_file() => p,
        _ => write_map_files(
            &world,
            &name,
            &out.join("map"),
            swan_stack::prior::RESOLUTION_M,
        )?,
    };

    // Every program and params file first, so nothing starts when something is missing.
    let mut plan: Vec<(String, PathBuf, Vec<String>)> = Vec::new();
    let mut missing = Vec::new();
    let mut add = |node: &str, extra: Vec<String>| {
        let Some(program) = binary(node) else {
            missing.push(format!("binary {node} (cargo build -p swan --bin {node})"));
            return;
        };
        let own = params_dir.join(format!("{node}.yaml"));
        if !own.is_file() {
            missing.push(format!("params file {}", own.display()));
        }
        // Its own file, the simulation's overlay, the user's: its part of `files`.
        let mut args = vec!["--ros-args".to_string()];
        let overlay = params_dir.join(swan_stack::params::SIM_OVERLAY);
        for f in std::iter::once(&own)
            .chain(std::iter::once(&overlay))
            .chain(o.params.iter())
        {
            args.extend(["--params-file".into(), f.display().to_string()]);
        }
        for kv in extra {
            args.extend(["-p".into(), kv]);
        }
        plan.push((node.to_string(), program, args));
    };
    let scene_arg = if Path::new(&o.scene).is_file() {
        std::fs::canonicalize(&o.scene)
            .map(|p| p.display().to_string())
            .unwrap_or(o.scene.clone())
    } else {
        name.clone()
    };
    add(
        "headless_sim",
        vec![
            format!("sim.scene_file:={scene_arg}"),
            format!("real_time_factor:={}", o.real_time_factor),
            format!("episodes:={}", o.runs),
            format!("seed:={}", o.seed),
            format!(
                "wait_for_cmd_vel:={}",
                o.nodes.iter().any(|n| n == "traj_tracker")
            ),
        ],
    );
    for node in &o.nodes {
        let extra = if node == "route_planner" {
            vec![format!("map_file:={}", map_file.display())]
        } else {
            Vec::new()
        };
        add(node, extra);
    }
    if let WeightPlan::Policy(model) = &weight_plan {
        add(
            POLICY_NODE,
            vec![format!("model_path:={}", model.display())],
        );
    }
    if !missing.is_empty() {
        bail!(
            "cannot start the stack, missing:\n  {}",
            missing.join("\n  ")
        );
    }
    // The recorder is one more supervised process when it is built.
    let bag_dir = out.join("bag");
    if o.bag {
        match binary("swan-bag") {
            Some(program) => plan.push((
                "swan-bag".into(),
                program,
                vec![
                    "record".into(),
                    "-o".into(),
                    bag_dir.display().to_string(),
                    "--all".into(),
                    "--ros-args".into(),
                    "-p".into(),
                    "use_sim_time:=true".into(),
                ],
            )),
            None => {
                eprintln!("swan sim: no swan-bag binary beside swan-sim: running without a bag")
            }
        }
    }

    let wall_limit = Duration::from_secs_f64(
        o.timeout_s
            .unwrap_or(60.0 + 2.0 * f64::from(o.runs) * (time_limit_s + 2.0) / o.real_time_factor),
    );
    eprintln!(
        "swan sim: scene {name}, {} run(s) at {}x real time, seed {}, out {} (domain {})",
        o.runs,
        o.real_time_factor,
        o.seed,
        out.display(),
        std::env::var("ROS_DOMAIN_ID").unwrap_or_else(|_| "0".into())
    );
    let weights_line = match &weight_plan {
        WeightPlan::Policy(model) => format!(
            "weight policy {} (weight_policy node, ONNX Runtime from {})",
            model.display(),
            std::env::var("ORT_DYLIB_PATH")
                .ok()
                .filter(|v| !v.is_empty())
                .unwrap_or_else(|| "the cached environment (ORT_DYLIB_PATH unset)".into())
        ),
        WeightPlan::Defaults(why) => why.clone(),
    };
    eprintln!("swan sim: {weights_line}");

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    let mut procs: Vec<Supervised> = Vec::new();
    let outcome = runtime.block_on(async {
        let node = Node::builder("swan_sim")
            .handle_signals(true)
            .build()
            .context("cannot join DDS")?;
        let events = node.subscription::<EpisodeEvent>("/sim/events", Qos::latched().with_depth(100))?;
        let tf = node.subscription::<TFMessage>("/tf", Qos::reliable().with_depth(100))?;
        let people = node.subscription::<People>("/sim/people", Qos::reliable().with_depth(20))?;
        let goals = node.subscription::<PoseStamped>("/goal_pose", Qos::latched())?;
        let weights = node.subscription::<WeightsMsg>("/st_planner/weights", Qos::reliable().with_depth(20))?;
        let status = node.subscription::<StatusMsg>("/st_planner/status", Qos::reliable().with_depth(50))?;
        let shutdown = node.shutdown().clone();
        // The recorder and the stack first, the simulator (which waits for /cmd_vel) last.
        let mut order: Vec<_> = plan.iter().collect();
        order.rotate_left(1);
        for (name, program, args) in order {
            procs.push(Supervised::spawn(name, program, args, &logs)?);
        }
        let mut obs = Observer::default();
        let started = Instant::now();
        let mut tick = tokio::time::interval(Duration::from_millis(250));
        let mut last_progress = Instant::now();
        let tty = std::io::stderr().is_terminal();
        let outcome = loop {
            tokio::select! {
                _ = shutdown.wait() => break Outcome::Interrupted,
                r = events.recv() => if let Ok(r) = r { obs.on_event(&r.msg) },
                r = tf.recv() => if let Ok(r) = r { obs.on_tf(&r.msg) },
                r = people.recv() => if let Ok(r) = r { obs.on_people(&r.msg) },
                r = weights.recv() => if let Ok(r) = r { obs.on_weights(&r.msg) },
                r = status.recv() => if let Ok(r) = r { obs.on_status(&r.msg) },
                r = goals.recv() => if let Ok(r) = r
                    && let Ok((_, _, pose)) = convert::pose_stamped_from_msg(&r.msg) {
                    obs.goal = Some(pose.position());
                },
                _ = tick.tick() => {
                    if obs.ended >= o.runs {
                        break Outcome::Done;
                    }
                    if let Some(failed) = procs.iter_mut().find_map(|p| match p.child.try_wait() {
                        Ok(Some(status)) => Some((p.name.clone(), status.to_string(), p.tail(), p.log.clone())),
                        _ => None,
                    }) {
                        // The simulator ends itself after the last episode: give its END a moment.
                        if failed.0 == "headless_sim" && failed.1.contains("exit status: 0") {
                            tokio::time::sleep(Duration::from_millis(500)).await;
                            while let Ok(Some(r)) = events.try_recv() { obs.on_event(&r.msg); }
                            if obs.ended >= o.runs { break Outcome::Done; }
                        }
                        break Outcome::Died { name: failed.0, status: failed.1, tail: failed.2, log: failed.3 };
                    }
                    if started.elapsed() > wall_limit {
                        break Outcome::TimedOut(wall_limit);
                    }
                    if last_progress.elapsed() >= Duration::from_secs(if tty { 0 } else { 2 }) {
                        last_progress = Instant::now();
                        let line = progress_line(&obs, o.runs);
                        if tty { eprint!("\r{line}\x1b[K"); } else { eprintln!("{line}"); }
                    }
                }
            }
        };
        if tty {
            eprintln!();
        }
        anyhow::Ok((outcome, obs))
    });
    // Stop in reverse start order (the simulator first), each with a grace period.
    for p in procs.iter_mut().rev() {
        p.stop(Duration::from_secs(5));
    }
    let (outcome, obs) = outcome?;
    let (table, csv) = metrics_table(&obs.episodes);
    println!("\n{weights_line}\n{table}");
    let summary = format!(
        "swan sim: scene {name}, {} run(s) at {}x real time, seed {}\n{weights_line}\n\n{table}",
        o.runs, o.real_time_factor, o.seed
    );
    for (file, text) in [
        ("metrics.csv", csv),
        ("weights.csv", weights_csv(&obs.episodes)),
        ("summary.txt", summary),
    ] {
        let path = out.join(file);
        if let Err(e) = std::fs::write(&path, text) {
            eprintln!("swan sim: cannot write {}: {e}", path.display());
        }
    }
    if obs.weights_malformed > 0 {
        eprintln!(
            "swan sim: {} weights message(s) refused as malformed",
            obs.weights_malformed
        );
    }
    for problem in write_pictures(&out, &world, &footprint, &obs.episodes)
        .into_iter()
        .chain(write_weight_plots(&out, &obs.episodes))
    {
        eprintln!("swan sim: picture not written: {problem}");
    }
    eprintln!(
        "swan sim: pictures, metrics.csv, weights.csv, summary.txt{} and logs in {}",
        if bag_dir.exists() { ", the bag" } else { "" },
        out.display()
    );
    Ok(match outcome {
        Outcome::Done => ExitCode::SUCCESS,
        Outcome::Interrupted => {
            eprintln!("swan sim: interrupted; everything stopped");
            ExitCode::from(130)
        }
        Outcome::Died {
            name,
            status,
            tail,
            log,
        } => {
            eprintln!(
                "swan sim: FAILED: {name} exited ({status}) before the runs were done; its last stderr lines (all in {}):\n{tail}",
                log.display()
            );
            if name == POLICY_NODE {
                eprintln!(
                    "swan sim: the weight policy failed: --policy MODEL.onnx for another model, --no-policy to plan on the default weights (ONNX Runtime: export ORT_DYLIB_PATH=$(tools/onnxruntime-lib.sh))"
                );
            }
            ExitCode::from(1)
        }
        Outcome::TimedOut(limit) => {
            eprintln!(
                "swan sim: FAILED: {} of {} run(s) ended within the wall-clock limit of {:.0} s",
                obs.ended,
                o.runs,
                limit.as_secs_f64()
            );
            ExitCode::from(1)
        }
    })
}

enum Outcome {
    Done,
    Interrupted,
    Died {
        name: String,
        status: String,
        tail: String,
        log: PathBuf,
    },
    TimedOut(Duration),
}

fn progress_line(obs: &Observer, runs: u32) -> String {
    let k = obs.current.map_or(0, |c| c + 1);
    let (sim_t, dist) = match (obs.robot, obs.current.and_then(|c| obs.episodes.get(&c))) {
        (Some((t, pose)), Some(ep)) => {
            let since = ep.start.map_or(0.0, |s| t.secs_since(s));
            let goal = obs.goal.or(ep.track.goal);
            (
                format!("{since:6.1} s"),
                goal.map_or("-".into(), |g| {
                    format!("{:5.1} m", (g - pose.position()).length())
                }),
            )
        }
        _ => ("     - s".into(), "-".into()),
    };
    let weights = match (
        obs.last_weights_source,
        obs.current.and_then(|c| obs.episodes.get(&c)),
    ) {
        (Some(src), Some(ep)) => format!(
            "weights {src} (policy {}/{})",
            ep.messages("policy"),
            ep.weights_messages.values().sum::<u64>()
        ),
        _ => "weights default".into(),
    };
    format!(
        "episode {k}/{runs}  sim time {sim_t}  distance to goal {dist}  {weights}  ({} ended)",
        obs.ended
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arguments() {
        let a = |s: &str| s.split_whitespace().map(String::from).collect::<Vec<_>>();
        let Ok(Mode::Run(o)) = parse_args(&a("--scene test2_crowd --runs 3 --seed 7 --nodes none"))
        else {
            panic!("should parse");
        };
        assert_eq!(
            (o.scene.as_str(), o.runs, o.seed, o.nodes.len()),
            ("test2_crowd", 3, 7, 0)
        );
        assert!(parse_args(&a("--runs 0")).is_err());
        assert!(parse_args(&a("--nodes planner")).is_err());
        assert!(parse_args(&a("--bogus")).is_err());
        assert!(parse_args(&a("--real-time-factor")).is_err());
        let policy = |s: &str| match parse_args(&a(s)) {
            Ok(Mode::Run(o)) => Some(o.policy),
            _ => None,
        };
        assert_eq!(policy(""), Some(PolicyChoice::Shipped));
        assert_eq!(policy("--no-policy"), Some(PolicyChoice::Off));
        assert_eq!(
            policy("--policy m.onnx"),
            Some(PolicyChoice::Model("m.onnx".into()))
        );
        assert_eq!(policy("--policy m.onnx --no-policy"), None);
        assert_eq!(policy("--policy"), None);
    }

    #[test]
    fn weights_plan_follows_the_model_files_and_the_flags() {
        let dir = std::env::temp_dir().join(format!("swan-sim-plan-{}", std::process::id()));
        let model = dir.join(SHIPPED_MODEL);
        std::fs::create_dir_all(model.parent().expect("has a parent")).expect("mkdir");
        let stack: Vec<String> = STACK.iter().map(|s| s.to_string()).collect();
        let absent = [dir.join("nowhere.onnx")];
        // No shipped model: the defaults, said loudly, naming where it looked.
        let Ok(WeightPlan::Defaults(why)) = plan_weights(&PolicyChoice::Shipped, &stack, &absent)
        else {
            panic!("no model: defaults");
        };
        assert!(
            why.contains("NO WEIGHT POLICY") && why.contains("nowhere.onnx"),
            "{why}"
        );
        std::fs::write(&model, b"onnx").expect("write");
        let found = [absent[0].clone(), model.clone()];
        let want = std::fs::canonicalize(&model).expect("exists");
        assert_eq!(
            plan_weights(&PolicyChoice::Shipped, &stack, &found).ok(),
            Some(WeightPlan::Policy(want.clone()))
        );
        assert_eq!(
            plan_weights(&PolicyChoice::Model(model.clone()), &stack, &absent).ok(),
            Some(WeightPlan::Policy(want))
        );
        assert!(matches!(
            plan_weights(&PolicyChoice::Off, &stack, &found),
            Ok(WeightPlan::Defaults(w)) if w.contains("--no-policy")
        ));
        // A model asked for that is not there is an error, not a quiet fallback.
        let e = plan_weights(&PolicyChoice::Model(absent[0].clone()), &stack, &found)
            .expect_err("missing --policy model");
        assert!(e.to_string().contains("nowhere.onnx"), "{e}");
        // Without the planner there is nothing to weigh.
        assert!(matches!(
            plan_weights(&PolicyChoice::Shipped, &[], &found),
            Ok(WeightPlan::Defaults(w)) if w.contains("st_planner")
        ));
        assert_eq!(
            shipped_model_candidates(&dir.join("params")).first(),
            Some(&model)
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn weights_are_recorded_per_episode_and_summarised() {
        let mut obs = Observer::default();
        let start = EpisodeEvent {
            header: convert::header(Time::from_secs_f64(10.0), "map"),
            episode: 0,
            kind: EpisodeEvent::START,
            seed: 7,
            goal: swan_msgs::geometry_msgs::Point {
                x: 1.0,
                y: 2.0,
                z: 0.0,
            },
            ..Default::default()
        };
        obs.on_event(&start);
        assert_eq!(obs.episodes[&0].track.goal, Some(DVec2::new(1.0, 2.0)));
        let w = PlannerWeights {
            w_static: 3.5,
            ..PlannerWeights::default()
        };
        let at = |t: f64, command: WeightsCommand| {
            convert::weights_to_msg(Time::from_secs_f64(t), "", &command, "")
        };
        obs.on_weights(&at(11.0, WeightsCommand::Policy(w)));
        let fallback = WeightsCommand::Fallback {
            reason: "maps are \"old\", 2 s".into(),
        };
        obs.on_weights(&at(12.0, fallback));
        let mut bad = at(13.0, WeightsCommand::Policy(w));
        bad.w_time = f64::NAN;
        obs.on_weights(&bad);
        assert_eq!(obs.weights_malformed, 1);
        let status = |t: f64, source: u8, w: PlannerWeights| StatusMsg {
            header: convert::header(Time::from_secs_f64(t), "odom"),
            weights_source: source,
            w_time: w.w_time,
            w_feasibility: w.w_feasibility,
            w_yaw_rate: w.w_yaw_rate,
            w_static: w.w_static,
            w_dynamic: w.w_dynamic,
            ..Default::default()
        };
        let d = PlannerWeights::default();
        for s in [
            status(11.0, StatusMsg::WEIGHTS_POLICY, w),
            status(11.5, StatusMsg::WEIGHTS_POLICY, w),
            status(12.0, StatusMsg::WEIGHTS_POLICY_FALLBACK, d),
            status(13.0, StatusMsg::WEIGHTS_POLICY, w),
        ] {
            obs.on_status(&s);
        }
        assert_eq!(obs.last_weights_source, Some("policy"));
        let end = EpisodeEvent {
            kind: EpisodeEvent::END,
            metrics: EpisodeMetrics {
                complete: true,
                time_s: 4.0,
                ..Default::default()
            },
            ..start.clone()
        };
        obs.on_event(&end);
        obs.on_weights(&at(14.5, WeightsCommand::Policy(w))); // after the end: ignored
        obs.on_status(&status(14.5, StatusMsg::WEIGHTS_TIMEOUT, d));
        let ep = &obs.episodes[&0];
        assert_eq!((ep.messages("policy"), ep.messages("fallback")), (1, 1));
        assert_eq!(ep.planner_policy_fraction(), Some(0.75));
        let (table, csv) = metrics_table(&obs.episodes);
        assert!(table.contains("1 policy period(s), 1 fallback"), "{table}");
        assert!(table.contains("3 of 4 status messages (75 %)"), "{table}");
        let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
        let row: Vec<&str> = csv.lines().nth(1).expect("row").split(',').collect();
        let col = |c: &str| header.iter().position(|h| *h == c).map(|i| row[i]);
        assert_eq!(col("seed"), Some("7"));
        assert_eq!(col("policy_periods"), Some("1"));
        assert_eq!(col("fallback_periods"), Some("1"));
        assert_eq!(col("planner_on_policy"), Some("0.75"));
        assert_eq!(col("complete"), Some("true"));
        assert_eq!(col("time_s"), Some("4.00"));
        let wcsv = weights_csv(&obs.episodes);
        let lines: Vec<&str> = wcsv.lines().collect();
        assert_eq!(
            lines,
            [
                "episode,t_s,w_time,w_feasibility,w_yaw_rate,w_static,w_dynamic,source,reason",
                "0,1.000,1.000000,1.000000,1.000000,3.500000,1.000000,policy,\"\"",
                "0,2.000,1.000000,1.000000,1.000000,1.000000,1.000000,policy_fallback,\"maps are \"\"old\"\", 2 s\"",
                "0,3.000,1.000000,1.000000,1.000000,3.500000,1.000000,policy,\"\"",
            ]
        );
        let dir = std::env::temp_dir().join(format!("swan-sim-wplot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("mkdir");
        assert!(write_weight_plots(&dir, &obs.episodes).is_empty());
        let png = std::fs::read(dir.join("weights_0.png")).expect("written");
        assert_eq!(&png[1..4], b"PNG");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

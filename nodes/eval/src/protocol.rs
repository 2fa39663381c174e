//! The evaluation protocol: scenes x methods x seeds, paired (every method runs the same
//! seeds), spread over threads, with progress on stderr. Every run is the in-process stack
//! (`swan_stack::Stack`) on the params the nodes read, with the method's weights.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::Deserialize;
use swan_common::{GridMap, PlannerWeights};
use swan_sim::sim::Sim;
use swan_sim::world::World;
use swan_stack::dwa::DwaWeights;
use swan_stack::{
    Action, Controller, Navigation, Perception, Stack, StackConfig, StackError, StackParams,
    Weights,
};
use swan_weight_policy::{Policy, PolicyError, PolicyOptions};

use crate::metrics::RunRecord;

/// Where a method's weights come from.
#[derive(Clone, Debug, PartialEq)]
pub enum MethodKind {
    /// The same weights every policy period (a fixed-weight baseline, DWA's defaults).
    Fixed(Action),
    /// The `weight_policy` node with this ONNX model (a planner or a DADWA model).
    Policy {
        path: PathBuf,
        controller: Controller,
    },
}

/// One method of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct Method {
    pub name: String,
    pub kind: MethodKind,
}

impl Method {
    fn fixed(name: impl Into<String>, action: Action) -> Self {
        Self {
            name: name.into(),
            kind: MethodKind::Fixed(action),
        }
    }

    pub fn controller(&self) -> Controller {
        match &self.kind {
            MethodKind::Fixed(a) => a.controller(),
            MethodKind::Policy { controller, .. } => *controller,
        }
    }

    /// The weights of one run (a policy's own session, loaded on one intra-op thread).
    pub fn weights(&self) -> Result<Weights, PolicyError> {
        Ok(match &self.kind {
            MethodKind::Fixed(a) => Weights::Fixed(*a),
            MethodKind::Policy { path, .. } => Weights::Policy(Box::new(load_policy(path)?)),
        })
    }
}

fn load_policy(path: &Path) -> Result<Policy, PolicyError> {
    let options = PolicyOptions {
        intra_threads: 1,
        expect_controller: None,
    };
    Policy::load_with(path, None, &options)
}

/// The paper's six fixed-weight sets: all = 1, then each weight = 5 in turn (others 1).
pub fn paper_fixed_methods() -> Vec<Method> {
    let mut out = vec![Method::fixed(
        "ST(all=1)",
        Action::Planner(PlannerWeights::uniform(1.0)),
    )];
    for (i, n) in PlannerWeights::NAMES.iter().enumerate() {
        let mut a = [1.0; 5];
        a[i] = 5.0;
        out.push(Method::fixed(
            format!("ST({n}=5)"),
            Action::Planner(PlannerWeights::from_array(a)),
        ));
    }
    out
}

/// The DWA baseline with its default weights.
pub fn dwa_method() -> Method {
    Method::fixed("DWA", Action::Dwa(DwaWeights::default()))
}

/// The paper's six plus DWA.
pub fn all_methods() -> Vec<Method> {
    let mut m = paper_fixed_methods();
    m.push(dwa_method());
    m
}

#[derive(Debug, thiserror::Error)]
pub enum ProtocolError {
    #[error(
        "unknown scene `{0}` (built-in: training, test1_obstacles, test2_crowd, test3_indoor; a scene file; procgen:FAMILY:SEED)"
    )]
    UnknownScene(String),
    #[error("scene `{scene}`: {message}")]
    Scene { scene: String, message: String },
    #[error("scene `{scene}`: {source}")]
    Sim {
        scene: String,
        source: swan_sim::sim::SimError,
    },
    #[error("scene `{scene}`: its prior map: {source}")]
    PriorMap {
        scene: String,
        source: swan_route_planner::MapError,
    },
    #[error("{scene} / {method} / seed {seed}: {source}")]
    Run {
        scene: String,
        method: String,
        seed: u64,
        source: Box<RunError>,
    },
    #[error(
        "unknown method `{0}` (all, paper, dwa, ST(all=1), ST(w_time=5), ..., file:PATH.yaml or onnx:PATH.onnx)"
    )]
    UnknownMethod(String),
    #[error("weights file {path}: {message}")]
    WeightsFile { path: String, message: String },
    #[error("policy model {path}: {message}")]
    PolicyModel { path: String, message: String },
}

/// Why one run could not be made or finished.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Stack(#[from] StackError),
    #[error("policy model: {0}")]
    Policy(#[from] PolicyError),
}

/// A user's weights file: `name` (optional) and either the planner's five weights or DWA's.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WeightsFile {
    name: Option<String>,
    planner: Option<PlannerWeights>,
    dwa: Option<DwaWeights>,
}

/// Loads a weights file (YAML):
/// ```yaml
/// name: my-weights          # optional; the file stem otherwise
/// planner: {w_time: 2.0, w_feasibility: 1.0, w_yaw_rate: 1.0, w_static: 1.0, w_dynamic: 3.0}
/// # or: dwa: {w_heading: 1.0, w_clearance: 0.3, w_people: 0.6, w_speed: 0.6}
/// ```
pub fn load_weights_file(path: &Path) -> Result<Method, ProtocolError> {
    let err = |message: String| ProtocolError::WeightsFile {
        path: path.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let f: WeightsFile = serde_yaml_ng::from_str(&text).map_err(|e| err(e.to_string()))?;
    let action = match (f.planner, f.dwa) {
        (Some(w), None) => {
            w.validate().map_err(|e| err(e.to_string()))?;
            Action::Planner(w)
        }
        (None, Some(w)) => {
            if !w.to_array().iter().all(|v| v.is_finite() && *v >= 0.0) {
                return Err(err(format!(
                    "weights {:?} must be finite and non-negative",
                    w.to_array()
                )));
            }
            Action::Dwa(w)
        }
        _ => return Err(err("give exactly one of `planner` and `dwa`".into())),
    };
    let name = f.name.unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "file".into())
    });
    Ok(Method::fixed(name, action))
}

/// `policy(<file stem>)`, a policy method's name in tables.
pub fn policy_name(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map_or_else(|| "onnx".into(), |s| s.to_string_lossy().into_owned());
    format!("policy({stem})")
}

/// An ONNX policy method (`onnx:PATH`), named `policy(<file stem>)`. The model is loaded once
/// here to refuse a bad one before any run (each run loads its own session).
pub fn onnx_method(path: &Path) -> Result<Method, ProtocolError> {
    let p = load_policy(path).map_err(|e| ProtocolError::PolicyModel {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let controller = p.controller();
    Ok(Method {
        name: policy_name(path),
        kind: MethodKind::Policy {
            path: path.to_path_buf(),
            controller,
        },
    })
}

/// Parses a comma-separated method list.
pub fn parse_methods(spec: &str) -> Result<Vec<Method>, ProtocolError> {
    let mut out: Vec<Method> = Vec::new();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        match item {
            "all" => out.extend(all_methods()),
            "paper" => out.extend(paper_fixed_methods()),
            "dwa" | "DWA" => out.push(dwa_method()),
            _ => {
                if let Some(path) = item.strip_prefix("file:") {
                    out.push(load_weights_file(Path::new(path))?);
                } else if let Some(path) = item.strip_prefix("onnx:") {
                    out.push(onnx_method(Path::new(path))?);
                } else if let Some(m) = all_methods().into_iter().find(|m| m.name == item) {
                    out.push(m);
                } else {
                    return Err(ProtocolError::UnknownMethod(item.to_string()));
                }
            }
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    out.retain(|m| seen.insert(m.name.clone()));
    Ok(out)
}

/// What to run.
#[derive(Clone, Debug)]
pub struct Protocol {
    pub scenes: Vec<String>,
    pub methods: Vec<Method>,
    pub runs: usize,
    /// Seeds are `first_seed .. first_seed + runs`, the same for every method.
    pub first_seed: u64,
    pub threads: usize,
    pub perception: Perception,
    pub navigation: Navigation,
    pub progress: bool,
}

impl Protocol {
    pub fn seeds(&self) -> Vec<u64> {
        (0..self.runs as u64).map(|i| self.first_seed + i).collect()
    }
}

/// What every run of a protocol shares: the stack's params, and where the params came from (the
/// scenes' prior maps are looked up beside them).
#[derive(Clone, Debug)]
pub struct Setup {
    pub params: Arc<StackParams>,
    pub params_dir: Option<PathBuf>,
}

/// A scene as the harness knows it: its world, and its prior map for route navigation.
#[derive(Debug)]
pub struct Scene {
    /// What results call it: a scene file's `name`, else the built-in or generated name asked for.
    pub name: String,
    pub sim: Arc<Sim>,
    pub prior_map: Option<GridMap<i8>>,
}

/// The world of `scene`: a scene file, a built-in scene's name, or a generated one
/// (`procgen:SEED`, `procgen:FAMILY:SEED`).
pub fn scene_world(scene: &str) -> Result<World, ProtocolError> {
    labelled_world(scene).map(|(w, _)| w)
}

/// The world of `scene` and how results name it: a scene file by its `name`, a built-in or
/// generated scene by what was asked.
fn labelled_world(scene: &str) -> Result<(World, String), ProtocolError> {
    swan_sim::scenes::find(scene)
        .map(|(w, source)| {
            let label = match source {
                swan_sim::scenes::SceneSource::File(_) => w.name.clone(),
                _ => scene.to_string(),
            };
            (w, label)
        })
        .map_err(|e| match e {
            swan_sim::world::SceneError::Unknown { .. } => {
                ProtocolError::UnknownScene(scene.to_string())
            }
            e => ProtocolError::Scene {
                scene: scene.into(),
                message: e.to_string(),
            },
        })
}

/// How the results of `scenes` name them, in order (see [`Scene::name`]); two scenes of one
/// name are an error, since their rows could not be told apart.
pub fn scene_labels(scenes: &[String]) -> Result<Vec<String>, ProtocolError> {
    let labels = scenes
        .iter()
        .map(|s| labelled_world(s).map(|(_, label)| label))
        .collect::<Result<Vec<_>, _>>()?;
    unique_labels(scenes, labels)
}

/// `labels` (one per scene of `scenes`, in order) if no two are the same.
fn unique_labels(scenes: &[String], labels: Vec<String>) -> Result<Vec<String>, ProtocolError> {
    for (i, label) in labels.iter().enumerate() {
        if let Some(j) = labels[..i].iter().position(|l| l == label) {
            return Err(ProtocolError::Scene {
                scene: scenes[i].clone(),
                message: format!(
                    "named `{label}` like `{}`: results are by name, so give one of them another `name:`",
                    scenes[j]
                ),
            });
        }
    }
    Ok(labels)
}

/// The simulator of `scene` on the stack's simulator params, and the scene's prior map when
/// the runs navigate by route.
pub fn scene(scene: &str, setup: &Setup, navigation: Navigation) -> Result<Scene, ProtocolError> {
    let (world, label) = labelled_world(scene)?;
    let hp = &setup.params.headless_sim;
    let prior_map = match navigation {
        Navigation::Goal => None,
        Navigation::Route => Some(
            swan_stack::prior::prior_map(
                setup.params_dir.as_deref(),
                &swan_sim::scenes::scene_name(scene),
                &world,
                &hp.map_frame,
            )
            .map_err(|source| ProtocolError::PriorMap {
                scene: scene.to_string(),
                source,
            })?,
        ),
    };
    let mut sp = hp.sim.clone();
    sp.scene_file = scene.to_string();
    let sim = Sim::new(sp, world).map_err(|source| ProtocolError::Sim {
        scene: scene.to_string(),
        source,
    })?;
    Ok(Scene {
        name: label,
        sim: Arc::new(sim),
        prior_map,
    })
}

/// The stack of one run: the method's weights and controller, the protocol's perception and
/// navigation, on the scene.
#[allow(clippy::too_many_arguments)]
pub fn stack(
    setup: &Setup,
    scene: &Scene,
    method: &Method,
    seed: u64,
    perception: Perception,
    navigation: Navigation,
    record_every_ticks: u32,
) -> Result<Stack, RunError> {
    let config = StackConfig {
        perception,
        // DWA has no route follower: it steers for the goal itself.
        navigation: match method.controller() {
            Controller::Planner => navigation,
            Controller::Dwa => Navigation::Goal,
        },
        controller: method.controller(),
        weights: method.weights()?,
        record_every_ticks,
        model_failure_is_error: true,
    };
    let prior = match config.navigation {
        Navigation::Route => scene.prior_map.clone(),
        Navigation::Goal => None,
    };
    Ok(Stack::new(
        Arc::clone(&setup.params),
        Arc::clone(&scene.sim),
        seed,
        config,
        prior,
    )?)
}

/// Runs one episode to its end; returns the record and the stack (for pictures).
pub fn run_one(
    setup: &Setup,
    scene: &Scene,
    method: &Method,
    seed: u64,
    perception: Perception,
    navigation: Navigation,
    record_every_ticks: u32,
) -> Result<(RunRecord, Stack), RunError> {
    let t0 = Instant::now();
    let mut st = stack(
        setup,
        scene,
        method,
        seed,
        perception,
        navigation,
        record_every_ticks,
    )?;
    st.run_to_end()?;
    let stats = st.stats();
    let rec = RunRecord {
        scene: scene.name.clone(),
        method: method.name.clone(),
        seed,
        metrics: st.metrics().clone(),
        planner_failures: stats.planner_failures,
        control_cycles: stats.control_cycles,
        planning_times_s: stats.planning_times_s.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
        contacts: stats.contacts.clone(),
        policy_silences: stats.policy_silences,
    };
    Ok((rec, st))
}

fn fmt_secs(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

/// Runs the protocol; records come back in (scene, method, seed) order.
pub fn run(protocol: &Protocol, setup: &Setup) -> Result<Vec<RunRecord>, ProtocolError> {
    let mut scenes = BTreeMap::new();
    for s in &protocol.scenes {
        scenes.insert(s.clone(), scene(s, setup, protocol.navigation)?);
    }
    // Named by the scenes just built, rather than loading every world again.
    let labels = unique_labels(
        &protocol.scenes,
        protocol
            .scenes
            .iter()
            .map(|s| scenes[s].name.clone())
            .collect(),
    )?;
    // Jobs ordered seed-major so early progress samples every scene and method.
    let mut jobs = Vec::new();
    for seed in protocol.seeds() {
        for s in &protocol.scenes {
            for m in &protocol.methods {
                jobs.push((s.clone(), m.clone(), seed));
            }
        }
    }
    let total = jobs.len();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<RunRecord, ProtocolError>>>> =
        Mutex::new((0..total).map(|_| None).collect());
    let t0 = Instant::now();
    let threads = protocol.threads.max(1).min(total.max(1));
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some((scene, method, seed)) = jobs.get(i) else {
                        break;
                    };
                    let r = run_one(
                        setup,
                        &scenes[scene],
                        method,
                        *seed,
                        protocol.perception,
                        protocol.navigation,
                        0,
                    )
                    .map(|(rec, _)| rec)
                    .map_err(|source| ProtocolError::Run {
                        scene: scene.clone(),
                        method: method.name.clone(),
                        seed: *seed,
                        source: Box::new(source),
                    });
                    if let Ok(mut res) = results.lock() {
                        res[i] = Some(r);
                    }
                    let d = done.fetch_add(1, Ordering::SeqCst) + 1;
                    if protocol.progress {
                        progress(d, total, t0.elapsed().as_secs_f64());
                    }
                }
            });
        }
    });
    if protocol.progress {
        eprintln!();
    }
    let results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    let mut out = Vec::with_capacity(total);
    for r in results.into_iter().flatten() {
        out.push(r?);
    }
    out.sort_by(|a, b| {
        let ka = (
            labels.iter().position(|s| *s == a.scene),
            protocol.methods.iter().position(|m| m.name == a.method),
            a.seed,
        );
        let kb = (
            labels.iter().position(|s| *s == b.scene),
            protocol.methods.iter().position(|m| m.name == b.method),
            b.seed,
        );
        ka.cmp(&kb)
    });
    Ok(out)
}

fn progress(done: usize, total: usize, elapsed_s: f64) {
    let width = 30;
    let filled = done * width / total.max(1);
    let eta = if done > 0 {
        elapsed_s / done as f64 * (total - done) as f64
    } else {
        f64::NAN
    };
    let bar: String = (0..width)
        .map(|i| if i < filled { '#' } else { '.' })
        .collect();
    let mut err = std::io::stderr().lock();
    let _ = write!(
        err,
        "\r[{bar}] {done}/{total} runs, {} elapsed, {} left ",
        fmt_secs(elapsed_s),
        if eta.is_finite() {
            fmt_secs(eta)
        } else {
            "?".into()
        }
    );
    let _ = err.flush();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_methods() {
        let m = all_methods();
        assert_eq!(m.len(), 7);
        assert_eq!(
            m[0].kind,
            MethodKind::Fixed(Action::Planner(PlannerWeights::uniform(1.0)))
        );
        assert_eq!(
            m[2].kind,
            MethodKind::Fixed(Action::Planner(PlannerWeights::from_array([
                1.0, 5.0, 1.0, 1.0, 1.0
            ])))
        );
        assert_eq!(m[6].controller(), Controller::Dwa);
        assert_eq!(m[6].name, "DWA");
        let parsed = parse_methods("ST(all=1),dwa,all").expect("methods");
        assert_eq!(parsed.len(), 7, "duplicates are dropped");
        assert!(matches!(
            parse_methods("bogus"),
            Err(ProtocolError::UnknownMethod(_))
        ));
    }

    #[test]
    fn weights_files() {
        let dir = std::env::temp_dir().join(format!("swan-eval-w-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let good = dir.join("mine.yaml");
        std::fs::write(
            &good,
            "planner: {w_time: 2.0, w_feasibility: 1.0, w_yaw_rate: 1.0, w_static: 1.0, w_dynamic: 3.0}\n",
        )
        .expect("write");
        let m = load_weights_file(&good).expect("loads");
        assert_eq!(m.name, "mine");
        let MethodKind::Fixed(a) = m.kind else {
            panic!("fixed weights");
        };
        assert_eq!(a.values(), vec![2.0, 1.0, 1.0, 1.0, 3.0]);
        let bad = dir.join("bad.yaml");
        std::fs::write(
            &bad,
            "dwa: {w_heading: -1.0, w_clearance: 0.3, w_people: 0.6, w_speed: 0.6}\n",
        )
        .expect("write");
        assert!(load_weights_file(&bad).is_err());
        let typo = dir.join("typo.yaml");
        std::fs::write(&typo, "planner: {w_tme: 2.0}\n").expect("write");
        assert!(load_weights_file(&typo).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}

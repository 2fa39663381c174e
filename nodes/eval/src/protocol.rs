//! The evaluation protocol: scenes x methods x seeds, paired (every method runs the same
//! seeds), spread over threads, with progress on stderr.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::Deserialize;
use swan_common::PlannerWeights;
use swan_sim::sim::Sim;

use crate::closed_loop::{
    Action, Episode, FixedWeights, LoopError, LoopParams, Perception, SourceError, WeightSource,
};
use crate::dwa::DwaWeights;
use crate::metrics::RunRecord;
use crate::onnx_source::OnnxPolicy;

/// One method of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct Method {
    pub name: String,
    pub action: Action,
    /// An ONNX policy that sets the weights every period (`onnx:PATH`); `action` is then the
    /// weights before its first period. `None`: `action` throughout.
    pub policy: Option<PathBuf>,
}

impl Method {
    pub fn source(&self) -> FixedWeights {
        FixedWeights {
            name: self.name.clone(),
            action: self.action,
        }
    }
}

/// The paper's six fixed-weight sets: all = 1, then each weight = 5 in turn (others 1).
pub fn paper_fixed_methods() -> Vec<Method> {
    let mut out = vec![Method {
        name: "ST(all=1)".into(),
        action: Action::Planner(PlannerWeights::uniform(1.0)),
        policy: None,
    }];
    for (i, n) in PlannerWeights::NAMES.iter().enumerate() {
        let mut a = [1.0; 5];
        a[i] = 5.0;
        out.push(Method {
            name: format!("ST({n}=5)"),
            action: Action::Planner(PlannerWeights::from_array(a)),
            policy: None,
        });
    }
    out
}

/// The DWA baseline with its default weights.
pub fn dwa_method() -> Method {
    Method {
        name: "DWA".into(),
        action: Action::Dwa(DwaWeights::default()),
        policy: None,
    }
}

/// The paper's six plus DWA.
pub fn all_methods() -> Vec<Method> {
    let mut m = paper_fixed_methods();
    m.push(dwa_method());
    m
}

#[derive(Debug, thiserror::Error)]
pub enum ProtocolError {
    #[error("unknown scene `{0}` (built-in: training, test1_obstacles, test2_crowd, test3_indoor)")]
    UnknownScene(String),
    #[error("scene `{scene}`: {source}")]
    Scene {
        scene: String,
        source: swan_sim::world::SceneError,
    },
    #[error("scene `{scene}`: {source}")]
    Sim {
        scene: String,
        source: swan_sim::sim::SimError,
    },
    #[error("{scene} / {method} / seed {seed}: {source}")]
    Run {
        scene: String,
        method: String,
        seed: u64,
        source: Box<LoopError>,
    },
    #[error(
        "unknown method `{0}` (all, paper, dwa, ST(all=1), ST(w_time=5), ..., file:PATH.yaml or onnx:PATH.onnx)"
    )]
    UnknownMethod(String),
    #[error("weights file {path}: {message}")]
    WeightsFile { path: String, message: String },
    #[error("{message}")]
    PolicyModel { path: String, message: String },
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
        (Some(w), None) => Action::Planner(w),
        (None, Some(w)) => Action::Dwa(w),
        _ => return Err(err("give exactly one of `planner` and `dwa`".into())),
    };
    if !action.values().iter().all(|w| w.is_finite() && *w >= 0.0) {
        return Err(err(format!(
            "weights {:?} must be finite and non-negative",
            action.values()
        )));
    }
    let name = f.name.unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "file".into())
    });
    Ok(Method {
        name,
        action,
        policy: None,
    })
}

/// An ONNX policy method (`onnx:PATH`), named `policy(<file stem>)`. The model is loaded once
/// here to refuse a bad one before any run (each run loads its own session).
pub fn onnx_method(path: &Path) -> Result<Method, ProtocolError> {
    let p = OnnxPolicy::load(path).map_err(|e| ProtocolError::PolicyModel {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(Method {
        name: OnnxPolicy::name_for(path),
        action: p.initial_action(),
        policy: Some(path.to_path_buf()),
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
    pub progress: bool,
}

impl Protocol {
    pub fn seeds(&self) -> Vec<u64> {
        (0..self.runs as u64).map(|i| self.first_seed + i).collect()
    }
}

/// Builds the simulator of a built-in scene.
pub fn scene_sim(scene: &str, params: &LoopParams) -> Result<Sim, ProtocolError> {
    let world = swan_sim::scenes::builtin(scene)
        .ok_or_else(|| ProtocolError::UnknownScene(scene.to_string()))?
        .map_err(|source| ProtocolError::Scene {
            scene: scene.to_string(),
            source,
        })?;
    let mut sp = params.sim.clone();
    sp.scene_file = format!("builtin:{scene}");
    Sim::new(sp, world).map_err(|source| ProtocolError::Sim {
        scene: scene.to_string(),
        source,
    })
}

/// Runs one episode to its end; returns the record and the episode (for pictures).
pub fn run_one(
    sim: Arc<Sim>,
    params: Arc<LoopParams>,
    scene: &str,
    method: &Method,
    seed: u64,
) -> Result<(RunRecord, Episode), LoopError> {
    let t0 = Instant::now();
    let mut ep = Episode::new(sim, params, seed, method.action)?;
    let mut source: Box<dyn WeightSource> = match &method.policy {
        Some(path) => Box::new(OnnxPolicy::load(path).map_err(|e| {
            LoopError::Source(SourceError {
                source_name: method.name.clone(),
                message: e.to_string(),
            })
        })?),
        None => Box::new(method.source()),
    };
    ep.run_to_end(source.as_mut())?;
    let stats = ep.stats();
    let rec = RunRecord {
        scene: scene.to_string(),
        method: method.name.clone(),
        seed,
        metrics: ep.metrics().clone(),
        planner_failures: stats.planner_failures,
        control_cycles: stats.control_cycles,
        planning_times_s: stats.planning_times_s.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
        contacts: stats.contacts.clone(),
    };
    Ok((rec, ep))
}

fn fmt_secs(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

/// Runs the protocol; records come back in (scene, method, seed) order.
pub fn run(protocol: &Protocol, params: &LoopParams) -> Result<Vec<RunRecord>, ProtocolError> {
    let mut params = params.clone();
    params.perception = protocol.perception;
    let params = Arc::new(params);
    let mut sims = BTreeMap::new();
    for s in &protocol.scenes {
        sims.insert(s.clone(), Arc::new(scene_sim(s, &params)?));
    }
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
                    let sim = Arc::clone(&sims[scene]);
                    let r = run_one(sim, Arc::clone(&params), scene, method, *seed)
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
            protocol.scenes.iter().position(|s| *s == a.scene),
            protocol.methods.iter().position(|m| m.name == a.method),
            a.seed,
        );
        let kb = (
            protocol.scenes.iter().position(|s| *s == b.scene),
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
        assert_eq!(m[0].action, Action::Planner(PlannerWeights::uniform(1.0)));
        assert_eq!(
            m[2].action,
            Action::Planner(PlannerWeights::from_array([1.0, 5.0, 1.0, 1.0, 1.0]))
        );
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
        assert_eq!(m.action.values(), vec![2.0, 1.0, 1.0, 1.0, 3.0]);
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

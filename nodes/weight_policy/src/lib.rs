//! The learned weight policy (paper, section III): an ONNX model that maps the two observation
//! maps `I_s`, `I_p` and the robot's kinematic state to the planner's five objective weights,
//! run with ONNX Runtime through `ort`. No middleware: the node object [`WeightPolicyNode`]
//! (freshness, fallbacks) is what the `weight_policy` binary and the in-process stack both run.
//!
//! **The model contract** (shared with `train/export.py`, checked by [`Policy::load`]):
//! - input `maps`: float32 `[N, 2, 50, 50]`, channel 0 `I_s`, channel 1 `I_p`, exactly
//!   [`swan_local_maps::ObservationMaps::write_tensor`] (OccupancyGrid value / 100, row-major,
//!   row 0 the lowest y);
//! - input `state`: float32 `[N, 5]`, [`swan_local_maps::policy_state`] of the odometry;
//! - output `action`: float32 `[N, 5]` (`[N, 4]` for a DADWA model), the raw actor mean;
//!   weights are [`swan_common::PlannerWeights::from_action`] of it;
//! - metadata `swan.contract` = `"1"`, `swan.controller` = `"planner"` or `"dwa"`.
//!
//! `N` may be dynamic (`-1`) or 1; every other dimension must be fixed and equal.
//!
//! The runtime library is the `libonnxruntime.so.1.31.x` of the PyPI `onnxruntime` wheel,
//! loaded at run time ([`resolve_runtime_library`]): nothing is downloaded at build time.

pub mod node;
mod observation;
mod runtime;

pub use node::{PolicyDecision, Silence, WeightPolicyNode, WeightPolicyParams};
pub use observation::{InputError, MapPairer, OdomInput, PolicyInput, build_input};
pub use runtime::{RUNTIME_ENV, loaded_runtime_library, resolve_runtime_library};

use std::path::{Path, PathBuf};

use ort::session::Session;
use ort::value::{TensorElementType, TensorRef, ValueType};
use swan_common::PlannerWeights;
use swan_local_maps::{OBS_CELLS, STATE_LEN, TENSOR_LEN};

/// The contract version this crate implements (metadata `swan.contract`).
pub const CONTRACT_VERSION: &str = "1";
pub const META_CONTRACT: &str = "swan.contract";
pub const META_CONTROLLER: &str = "swan.controller";
pub const MAPS_INPUT: &str = "maps";
pub const STATE_INPUT: &str = "state";
pub const ACTION_OUTPUT: &str = "action";

/// Which controller a policy's action drives: what a model sets the weights of (metadata
/// `swan.controller`), what a stack is built around, what a training environment trains for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Controller {
    /// The spatial-temporal planner and the trajectory tracker (the paper's method): five
    /// weights.
    Planner,
    /// The DWA baseline, straight to `/cmd_vel` (DADWA when a policy sets its weights): four
    /// weights.
    Dwa,
}

impl Controller {
    pub fn as_str(self) -> &'static str {
        match self {
            Controller::Planner => "planner",
            Controller::Dwa => "dwa",
        }
    }

    /// Width of the model's `action` output.
    pub const fn action_len(self) -> usize {
        match self {
            Controller::Planner => 5,
            Controller::Dwa => 4,
        }
    }

    /// `planner` or `dwa` (as [`Controller::as_str`] writes them).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "planner" => Some(Controller::Planner),
            "dwa" => Some(Controller::Dwa),
            _ => None,
        }
    }
}

impl std::fmt::Display for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolicyError {
    #[error("policy model {path}: no such file")]
    ModelNotFound { path: PathBuf },
    #[error("policy model {path}: cannot read it: {message}")]
    ModelUnreadable { path: PathBuf, message: String },
    #[error("policy model {path} is not an ONNX model ONNX Runtime can load: {message}")]
    NotOnnx { path: PathBuf, message: String },
    #[error(
        "no ONNX Runtime library found (tried {tried}); install it with `tools/python-env.sh` \
         (PyPI onnxruntime==1.31.x) and pass its path (`tools/onnxruntime-lib.sh` prints it) \
         as runtime_library or ORT_DYLIB_PATH"
    )]
    RuntimeLibraryNotFound { tried: String },
    #[error("ONNX Runtime library {path} cannot be used: {message}")]
    RuntimeLibrary { path: PathBuf, message: String },
    #[error("ONNX Runtime session for {path}: {message}")]
    Session { path: PathBuf, message: String },
    #[error("policy model {path}: it has no {kind} `{name}` (it has {found:?})")]
    MissingTensor {
        path: PathBuf,
        kind: &'static str,
        name: &'static str,
        found: Vec<String>,
    },
    #[error("policy model {path}: {kind}s {found:?}, the contract has exactly {expected:?}")]
    ExtraTensors {
        path: PathBuf,
        kind: &'static str,
        found: Vec<String>,
        expected: Vec<&'static str>,
    },
    #[error("policy model {path}: `{name}` is {found}, the contract needs a float32 tensor")]
    WrongType {
        path: PathBuf,
        name: &'static str,
        found: String,
    },
    #[error("policy model {path}: `{name}` has shape {found:?}, the contract needs {expected}")]
    WrongShape {
        path: PathBuf,
        name: &'static str,
        found: Vec<i64>,
        expected: String,
    },
    #[error(
        "policy model {path}: metadata `{key}` is {found:?}, the contract needs {expected} \
         (export with train/export.py)"
    )]
    Metadata {
        path: PathBuf,
        key: &'static str,
        found: Option<String>,
        expected: String,
    },
    #[error("policy model {path} sets the {found} weights; this user needs a {expected} model")]
    WrongController {
        path: PathBuf,
        found: Controller,
        expected: Controller,
    },
    #[error("intra_threads = {0}: must be 1..=64")]
    BadThreads(usize),
    #[error("policy input `{name}` holds {got} floats, the contract needs {expected}")]
    InputSize {
        name: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("policy input `{name}`[{index}] = {value} is not finite")]
    NonFiniteInput {
        name: &'static str,
        index: usize,
        value: f32,
    },
    #[error("inference failed: {message}")]
    Inference { message: String },
    #[error("the model's `action` came out with shape {found:?}, want [1, {expected}]")]
    OutputShape { found: Vec<i64>, expected: usize },
    #[error("the model's action component {index} is {value}, not a finite number")]
    NonFiniteOutput { index: usize, value: f32 },
    #[error("a {found} action has no planner weights")]
    NotPlanner { found: Controller },
}

/// How to load a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PolicyOptions {
    /// ONNX Runtime's intra-op threads (1: inference stays on the calling thread, as the
    /// node wants on a computer shared with the planner).
    pub intra_threads: usize,
    /// Refuse a model for another controller (`None`: accept either).
    pub expect_controller: Option<Controller>,
}

impl Default for PolicyOptions {
    fn default() -> Self {
        Self {
            intra_threads: 1,
            expect_controller: Some(Controller::Planner),
        }
    }
}

/// One inference's result: the raw actor mean, checked finite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PolicyOutput {
    Planner([f32; 5]),
    Dwa([f32; 4]),
}

impl PolicyOutput {
    pub fn controller(&self) -> Controller {
        match self {
            PolicyOutput::Planner(_) => Controller::Planner,
            PolicyOutput::Dwa(_) => Controller::Dwa,
        }
    }

    pub fn action(&self) -> &[f32] {
        match self {
            PolicyOutput::Planner(a) => a,
            PolicyOutput::Dwa(a) => a,
        }
    }

    /// The planner weights of a planner model's action (the one mapping in swan-common).
    pub fn planner_weights(&self) -> Result<PlannerWeights, PolicyError> {
        match self {
            PolicyOutput::Planner(a) => {
                PlannerWeights::from_action(a).map_err(|e| PolicyError::NonFiniteOutput {
                    index: e.index,
                    value: e.value,
                })
            }
            PolicyOutput::Dwa(_) => Err(PolicyError::NotPlanner {
                found: Controller::Dwa,
            }),
        }
    }
}

/// A loaded, checked policy model.
#[derive(Debug)]
pub struct Policy {
    session: Session,
    controller: Controller,
    model_path: PathBuf,
    runtime_library: PathBuf,
}

impl Policy {
    /// Loads a planner model with one intra-op thread ([`PolicyOptions::default`]).
    /// `runtime_library`: the ONNX Runtime library, or `None` to resolve it
    /// ([`resolve_runtime_library`]).
    pub fn load(model_path: &Path, runtime_library: Option<&Path>) -> Result<Self, PolicyError> {
        Self::load_with(model_path, runtime_library, &PolicyOptions::default())
    }

    pub fn load_with(
        model_path: &Path,
        runtime_library: Option<&Path>,
        options: &PolicyOptions,
    ) -> Result<Self, PolicyError> {
        if !(1..=64).contains(&options.intra_threads) {
            return Err(PolicyError::BadThreads(options.intra_threads));
        }
        let path = model_path.to_path_buf();
        // Read the file first: a missing file is the user's most likely mistake and deserves
        // its own message, before the runtime library is even looked for.
        let bytes = std::fs::read(model_path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => PolicyError::ModelNotFound { path: path.clone() },
            _ => PolicyError::ModelUnreadable {
                path: path.clone(),
                message: e.to_string(),
            },
        })?;
        let lib = resolve_runtime_library(runtime_library)?;
        let (env, lib) = runtime::environment(&lib)?;
        let session_err = |e: ort::Error| PolicyError::Session {
            path: path.clone(),
            message: e.to_string(),
        };
        let builder = Session::builder(&env)
            .map_err(session_err)?
            .with_intra_threads(options.intra_threads)
            .map_err(|e| session_err(ort::Error::<()>::from(e)))?
            .with_inter_threads(1)
            .map_err(|e| session_err(ort::Error::<()>::from(e)))?;
        let mut builder = builder;
        let session = builder.commit_from_memory(&bytes).map_err(|e| {
            use ort::ErrorCode as C;
            match e.code() {
                C::InvalidProtobuf | C::InvalidGraph | C::NoModel => PolicyError::NotOnnx {
                    path: path.clone(),
                    message: e.message().to_string(),
                },
                _ => session_err(e),
            }
        })?;
        let controller = check_contract(&session, &path)?;
        if let Some(expected) = options.expect_controller
            && expected != controller
        {
            return Err(PolicyError::WrongController {
                path,
                found: controller,
                expected,
            });
        }
        Ok(Self {
            session,
            controller,
            model_path: path,
            runtime_library: lib,
        })
    }

    pub fn controller(&self) -> Controller {
        self.controller
    }

    pub fn model_path(&self) -> &Path {
        &self.model_path
    }

    /// The ONNX Runtime library this process runs (the first one loaded serves all models).
    pub fn runtime_library(&self) -> &Path {
        &self.runtime_library
    }

    /// One inference: `maps` as [`swan_local_maps::ObservationMaps::write_tensor`] writes it
    /// (`TENSOR_LEN` floats), `state` as [`swan_local_maps::policy_state`]. Inputs must be
    /// finite; a NaN or infinite action is an error, never a weight.
    pub fn infer(
        &mut self,
        maps: &[f32],
        state: &[f32; STATE_LEN],
    ) -> Result<PolicyOutput, PolicyError> {
        if maps.len() != TENSOR_LEN {
            return Err(PolicyError::InputSize {
                name: MAPS_INPUT,
                expected: TENSOR_LEN,
                got: maps.len(),
            });
        }
        check_finite(MAPS_INPUT, maps)?;
        check_finite(STATE_INPUT, state)?;
        let infer_err = |e: ort::Error| PolicyError::Inference {
            message: e.to_string(),
        };
        let maps_t = TensorRef::from_array_view(([1usize, 2, OBS_CELLS, OBS_CELLS], maps))
            .map_err(infer_err)?;
        let state_t =
            TensorRef::from_array_view(([1usize, STATE_LEN], &state[..])).map_err(infer_err)?;
        let outputs = self
            .session
            .run(ort::inputs![MAPS_INPUT => maps_t, STATE_INPUT => state_t])
            .map_err(infer_err)?;
        let value = outputs
            .get(ACTION_OUTPUT)
            .ok_or_else(|| PolicyError::Inference {
                message: format!("no `{ACTION_OUTPUT}` in the outputs"),
            })?;
        let (shape, data) = value.try_extract_tensor::<f32>().map_err(infer_err)?;
        let n = self.controller.action_len();
        if shape[..] != [1, n as i64] || data.len() != n {
            return Err(PolicyError::OutputShape {
                found: shape.to_vec(),
                expected: n,
            });
        }
        if let Some((index, &value)) = data.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PolicyError::NonFiniteOutput { index, value });
        }
        Ok(match self.controller {
            Controller::Planner => {
                let mut a = [0.0; 5];
                a.copy_from_slice(data);
                PolicyOutput::Planner(a)
            }
            Controller::Dwa => {
                let mut a = [0.0; 4];
                a.copy_from_slice(data);
                PolicyOutput::Dwa(a)
            }
        })
    }

    /// [`Self::infer`] on a [`PolicyInput`].
    pub fn infer_input(&mut self, input: &PolicyInput) -> Result<PolicyOutput, PolicyError> {
        self.infer(&input.maps, &input.state)
    }
}

fn check_finite(name: &'static str, v: &[f32]) -> Result<(), PolicyError> {
    match v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        Some((index, &value)) => Err(PolicyError::NonFiniteInput { name, index, value }),
        None => Ok(()),
    }
}

/// Checks names, types, shapes and metadata against the contract; returns the controller.
fn check_contract(session: &Session, path: &Path) -> Result<Controller, PolicyError> {
    let meta = session.metadata().map_err(|e| PolicyError::Session {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let contract = meta.custom(META_CONTRACT);
    if contract.as_deref() != Some(CONTRACT_VERSION) {
        return Err(PolicyError::Metadata {
            path: path.to_path_buf(),
            key: META_CONTRACT,
            found: contract,
            expected: format!("\"{CONTRACT_VERSION}\""),
        });
    }
    let controller_s = meta.custom(META_CONTROLLER);
    let Some(controller) = controller_s.as_deref().and_then(Controller::parse) else {
        return Err(PolicyError::Metadata {
            path: path.to_path_buf(),
            key: META_CONTROLLER,
            found: controller_s,
            expected: "\"planner\" or \"dwa\"".into(),
        });
    };
    let n = controller.action_len() as i64;
    let cells = OBS_CELLS as i64;
    let inputs: Vec<(String, ValueType)> = session
        .inputs()
        .iter()
        .map(|o| (o.name().to_string(), o.dtype().clone()))
        .collect();
    let outputs: Vec<(String, ValueType)> = session
        .outputs()
        .iter()
        .map(|o| (o.name().to_string(), o.dtype().clone()))
        .collect();
    check_set(path, "input", &inputs, &[MAPS_INPUT, STATE_INPUT])?;
    check_set(path, "output", &outputs, &[ACTION_OUTPUT])?;
    let find = |list: &[(String, ValueType)], name: &str| {
        list.iter().find(|(n, _)| n == name).map(|(_, t)| t.clone())
    };
    let specs: [(&'static str, Option<ValueType>, Vec<i64>); 3] = [
        (MAPS_INPUT, find(&inputs, MAPS_INPUT), vec![2, cells, cells]),
        (
            STATE_INPUT,
            find(&inputs, STATE_INPUT),
            vec![STATE_LEN as i64],
        ),
        (ACTION_OUTPUT, find(&outputs, ACTION_OUTPUT), vec![n]),
    ];
    for (name, ty, rest) in specs {
        let Some(ty) = ty else { continue };
        let ValueType::Tensor {
            ty: elem, shape, ..
        } = &ty
        else {
            return Err(PolicyError::WrongType {
                path: path.to_path_buf(),
                name,
                found: format!("{ty:?}"),
            });
        };
        if *elem != TensorElementType::Float32 {
            return Err(PolicyError::WrongType {
                path: path.to_path_buf(),
                name,
                found: format!("a {elem:?} tensor"),
            });
        }
        let dims: Vec<i64> = shape.to_vec();
        let batch_ok = dims.first().is_some_and(|&b| b == -1 || b == 1);
        if !(batch_ok && dims.len() == rest.len() + 1 && dims[1..] == rest[..]) {
            let rest_s: Vec<String> = rest.iter().map(i64::to_string).collect();
            return Err(PolicyError::WrongShape {
                path: path.to_path_buf(),
                name,
                found: dims,
                expected: format!("[N, {}] (N dynamic or 1)", rest_s.join(", ")),
            });
        }
    }
    Ok(controller)
}

fn check_set(
    path: &Path,
    kind: &'static str,
    have: &[(String, ValueType)],
    want: &[&'static str],
) -> Result<(), PolicyError> {
    let names: Vec<String> = have.iter().map(|(n, _)| n.clone()).collect();
    for w in want {
        if !names.iter().any(|n| n == w) {
            return Err(PolicyError::MissingTensor {
                path: path.to_path_buf(),
                kind,
                name: w,
                found: names,
            });
        }
    }
    if names.len() != want.len() {
        return Err(PolicyError::ExtraTensors {
            path: path.to_path_buf(),
            kind,
            found: names,
            expected: want.to_vec(),
        });
    }
    Ok(())
}

//! The learned policy as a [`WeightSource`]: the ONNX model (`swan-weight-policy`, the same
//! loader and contract checks as the `weight_policy` node) on the episode's observation,
//! written by the same `write_tensor` and `policy_state` as training.
//!
//! Unlike the node, which publishes fallback weights when the model gives a NaN, here a NaN
//! action ends the run with an error: an evaluation must not score the fallback as the policy.

use std::path::Path;

use swan_common::PlannerWeights;
use swan_local_maps::TENSOR_LEN;
use swan_weight_policy::{Controller, Policy, PolicyError, PolicyOptions, PolicyOutput};

use crate::closed_loop::{Action, Observation, SourceError, WeightSource};
use crate::dwa::DwaWeights;

/// An ONNX weight policy (planner or DADWA model), one inference per policy period.
#[derive(Debug)]
pub struct OnnxPolicy {
    name: String,
    policy: Policy,
    maps: Vec<f32>,
}

impl OnnxPolicy {
    /// Loads `path` (either controller) on one intra-op thread; the ONNX Runtime library is
    /// found as [`swan_weight_policy::resolve_runtime_library`] says (`ORT_DYLIB_PATH`, else
    /// the cached test environment). Named `policy(<file stem>)`.
    pub fn load(path: &Path) -> Result<Self, PolicyError> {
        let options = PolicyOptions {
            intra_threads: 1,
            expect_controller: None,
        };
        let policy = Policy::load_with(path, None, &options)?;
        Ok(Self {
            name: Self::name_for(path),
            policy,
            maps: vec![0.0; TENSOR_LEN],
        })
    }

    /// `policy(<file stem>)`, the method's name in tables.
    pub fn name_for(path: &Path) -> String {
        let stem = path
            .file_stem()
            .map_or_else(|| "onnx".into(), |s| s.to_string_lossy().into_owned());
        format!("policy({stem})")
    }

    pub fn controller(&self) -> Controller {
        self.policy.controller()
    }

    /// The weights in force before the first period (an episode starts with them; the
    /// policy is asked at once): the balanced defaults of the model's controller.
    pub fn initial_action(&self) -> Action {
        match self.controller() {
            Controller::Planner => Action::Planner(PlannerWeights::default()),
            Controller::Dwa => Action::Dwa(DwaWeights::default()),
        }
    }

    fn error(&self, message: String) -> SourceError {
        SourceError {
            source_name: self.name.clone(),
            message,
        }
    }
}

impl WeightSource for OnnxPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn action(&mut self, observation: &Observation) -> Result<Action, SourceError> {
        observation
            .maps
            .write_tensor(&mut self.maps)
            .map_err(|e| self.error(e.to_string()))?;
        let state = observation.kinematics.to_array();
        let out = self
            .policy
            .infer(&self.maps, &state)
            .map_err(|e| self.error(e.to_string()))?;
        match out {
            PolicyOutput::Planner(a) => PlannerWeights::from_action(&a)
                .map(Action::Planner)
                .map_err(|e| self.error(e.to_string())),
            PolicyOutput::Dwa(a) => DwaWeights::from_action(&a)
                .map(Action::Dwa)
                .map_err(|e| self.error(e.to_string())),
        }
    }
}

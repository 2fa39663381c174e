//! The policy against the fixture models of `tests/fixtures` (made by `make_fixtures.py`):
//! the contract checks, inference against outputs computed independently (numpy), and the
//! errors. Needs the ONNX Runtime library (`ORT_DYLIB_PATH`, or the cached test environment
//! from `tools/python-env.sh`); without it every test fails saying so.

use std::path::{Path, PathBuf};

use swan_common::PlannerWeights;
use swan_local_maps::TENSOR_LEN;
use swan_weight_policy::{
    Controller, Policy, PolicyError, PolicyOptions, PolicyOutput, resolve_runtime_library,
};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn load(name: &str) -> Result<Policy, PolicyError> {
    Policy::load(&fixture(name), None)
}

fn valid() -> Policy {
    load("planner_valid.onnx").unwrap_or_else(|e| panic!("the valid fixture must load: {e}"))
}

#[derive(serde::Deserialize)]
struct Observation {
    maps: Vec<f32>,
    state: Vec<f32>,
}

#[derive(serde::Deserialize)]
struct Reference {
    observations: Vec<Observation>,
    actions: Vec<Vec<f64>>,
}

#[test]
fn valid_model_matches_the_independent_reference() {
    let mut p = valid();
    assert_eq!(p.controller(), Controller::Planner);
    let text = std::fs::read_to_string(fixture("planner_valid.reference.json")).expect("fixture");
    let r: Reference = serde_json::from_str(&text).expect("reference json");
    assert_eq!(r.observations.len(), r.actions.len());
    assert!(r.observations.len() >= 3);
    for (o, want) in r.observations.iter().zip(&r.actions) {
        let state: [f32; 5] = o.state.clone().try_into().expect("5 floats");
        let out = p.infer(&o.maps, &state).expect("inference");
        let PolicyOutput::Planner(a) = out else {
            panic!("a planner model gave {out:?}");
        };
        for (i, (got, want)) in a.iter().zip(want).enumerate() {
            assert!(
                (f64::from(*got) - want).abs() < 1e-5,
                "component {i}: ort {got}, numpy {want}"
            );
        }
        // The weights are the one mapping of the action.
        assert_eq!(
            out.planner_weights().expect("finite"),
            PlannerWeights::from_action(&a).expect("finite")
        );
    }
    // Deterministic: the same input gives the same bits.
    let o = &r.observations[0];
    let s: [f32; 5] = o.state.clone().try_into().expect("5 floats");
    assert_eq!(p.infer(&o.maps, &s), p.infer(&o.maps, &s));
}

#[test]
fn every_cell_and_state_component_reaches_the_output() {
    // Guards the input binding: swapping `maps` and `state`, or feeding one channel twice,
    // would leave some input without effect.
    let mut p = valid();
    let zeros = vec![0.0f32; TENSOR_LEN];
    let base = p.infer(&zeros, &[0.0; 5]).expect("inference");
    for cell in [0, 49, 2499, 2500, 4999] {
        let mut m = zeros.clone();
        m[cell] = 1.0;
        assert_ne!(
            p.infer(&m, &[0.0; 5]).expect("inference"),
            base,
            "cell {cell}"
        );
    }
    for k in 0..5 {
        let mut s = [0.0f32; 5];
        s[k] = 1.0;
        assert_ne!(p.infer(&zeros, &s).expect("inference"), base, "state {k}");
    }
}

#[test]
fn dwa_model_is_refused_for_the_planner_and_accepted_when_asked() {
    match load("dwa_valid.onnx") {
        Err(PolicyError::WrongController {
            found: Controller::Dwa,
            expected: Controller::Planner,
            ..
        }) => {}
        other => panic!("want WrongController, got {other:?}"),
    }
    let opts = PolicyOptions {
        expect_controller: None,
        ..PolicyOptions::default()
    };
    let mut p = Policy::load_with(&fixture("dwa_valid.onnx"), None, &opts).expect("loads");
    assert_eq!(p.controller(), Controller::Dwa);
    let out = p.infer(&vec![0.0; TENSOR_LEN], &[0.0; 5]).expect("infers");
    assert_eq!(out.action().len(), 4);
    assert!(matches!(
        out.planner_weights(),
        Err(PolicyError::NotPlanner { .. })
    ));
}

#[test]
fn contract_violations_are_typed_errors() {
    match load("wrong_input_shape.onnx") {
        Err(PolicyError::WrongShape {
            name: "maps",
            found,
            ..
        }) => {
            assert_eq!(found, vec![-1, 2, 40, 40]);
        }
        other => panic!("want WrongShape for maps, got {other:?}"),
    }
    match load("wrong_output_width.onnx") {
        Err(PolicyError::WrongShape {
            name: "action",
            found,
            ..
        }) => assert_eq!(found, vec![-1, 4]),
        other => panic!("want WrongShape for action, got {other:?}"),
    }
    match load("wrong_output_name.onnx") {
        Err(PolicyError::MissingTensor {
            kind: "output",
            name: "action",
            found,
            ..
        }) => assert_eq!(found, vec!["weights".to_string()]),
        other => panic!("want MissingTensor, got {other:?}"),
    }
    match load("no_metadata.onnx") {
        Err(
            e @ PolicyError::Metadata {
                key: "swan.contract",
                found: None,
                ..
            },
        ) => assert!(e.to_string().contains("swan.contract")),
        other => panic!("want Metadata, got {other:?}"),
    }
    match load("corrupt.onnx") {
        Err(PolicyError::NotOnnx { path, .. }) => assert!(path.ends_with("corrupt.onnx")),
        other => panic!("want NotOnnx, got {other:?}"),
    }
    match load("no_such_model.onnx") {
        Err(e @ PolicyError::ModelNotFound { .. }) => {
            assert!(e.to_string().contains("no_such_model.onnx"), "{e}");
        }
        other => panic!("want ModelNotFound, got {other:?}"),
    }
    let opts = PolicyOptions {
        intra_threads: 0,
        ..PolicyOptions::default()
    };
    assert_eq!(
        Policy::load_with(&fixture("planner_valid.onnx"), None, &opts).err(),
        Some(PolicyError::BadThreads(0))
    );
}

#[test]
fn nan_output_and_bad_inputs_are_errors() {
    let mut p = load("nan_output.onnx").expect("a NaN model still loads");
    match p.infer(&vec![0.0; TENSOR_LEN], &[0.0; 5]) {
        Err(PolicyError::NonFiniteOutput { index: 0, value }) => assert!(value.is_nan()),
        other => panic!("want NonFiniteOutput, got {other:?}"),
    }
    let mut p = valid();
    assert!(matches!(
        p.infer(&[0.0; 10], &[0.0; 5]),
        Err(PolicyError::InputSize { got: 10, .. })
    ));
    let mut m = vec![0.0; TENSOR_LEN];
    m[7] = f32::NAN;
    assert!(matches!(
        p.infer(&m, &[0.0; 5]),
        Err(PolicyError::NonFiniteInput {
            name: "maps",
            index: 7,
            ..
        })
    ));
    assert!(matches!(
        p.infer(&vec![0.0; TENSOR_LEN], &[0.0, f32::INFINITY, 0.0, 0.0, 0.0]),
        Err(PolicyError::NonFiniteInput {
            name: "state",
            index: 1,
            ..
        })
    ));
}

#[test]
fn runtime_library_resolution_and_errors() {
    let missing = Path::new("/nonexistent/libonnxruntime.so.1.31.1");
    match resolve_runtime_library(Some(missing)) {
        Err(e @ PolicyError::RuntimeLibraryNotFound { .. }) => {
            let s = e.to_string();
            assert!(
                s.contains("/nonexistent/") && s.contains("onnxruntime-lib.sh"),
                "{s}"
            );
        }
        other => panic!("want RuntimeLibraryNotFound, got {other:?}"),
    }
    match Policy::load(&fixture("planner_valid.onnx"), Some(missing)) {
        Err(PolicyError::RuntimeLibraryNotFound { .. }) => {}
        other => panic!("want RuntimeLibraryNotFound, got {other:?}"),
    }
    // The resolved library is a real file, and the explicit path wins when it exists.
    let lib = resolve_runtime_library(None).expect("the test environment has one");
    assert!(lib.is_file());
    assert_eq!(resolve_runtime_library(Some(&lib)).expect("exists"), lib);
    let p = valid();
    assert!(p.runtime_library().is_file());
}

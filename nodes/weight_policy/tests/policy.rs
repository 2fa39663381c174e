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

/// A `<model>.reference.json` as train/export.py writes it (and make_fixtures.py for the
/// fixture): observations and the action the exporter's framework computed for each.
#[derive(serde::Deserialize)]
struct Reference {
    contract: String,
    controller: String,
    cases: Vec<ReferenceCase>,
}

#[derive(serde::Deserialize)]
struct ReferenceCase {
    maps: Vec<f32>,
    state: Vec<f32>,
    action: Vec<f64>,
}

/// Runs `model` through ort on every case of `reference`; the largest difference, or why not.
fn check_reference(model: &Path, reference: &Path, tolerance: f64) -> Result<f64, String> {
    let text =
        std::fs::read_to_string(reference).map_err(|e| format!("{}: {e}", reference.display()))?;
    let r: Reference =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", reference.display()))?;
    let options = PolicyOptions {
        expect_controller: None,
        ..PolicyOptions::default()
    };
    let mut p = Policy::load_with(model, None, &options).map_err(|e| e.to_string())?;
    if r.contract != "1" || r.controller != p.controller().as_str() {
        return Err(format!(
            "reference for contract {} / {}, model is {}",
            r.contract,
            r.controller,
            p.controller()
        ));
    }
    if r.cases.len() < 3 {
        return Err(format!("only {} reference cases", r.cases.len()));
    }
    let mut worst: f64 = 0.0;
    for (k, c) in r.cases.iter().enumerate() {
        let state: [f32; 5] = c
            .state
            .clone()
            .try_into()
            .map_err(|_| format!("case {k}: state of {} floats", c.state.len()))?;
        let out = p
            .infer(&c.maps, &state)
            .map_err(|e| format!("case {k}: {e}"))?;
        if out.action().len() != c.action.len() {
            return Err(format!(
                "case {k}: {} outputs, reference {}",
                out.action().len(),
                c.action.len()
            ));
        }
        for (i, (got, want)) in out.action().iter().zip(&c.action).enumerate() {
            let d = (f64::from(*got) - want).abs();
            worst = worst.max(d);
            if d.is_nan() || d > tolerance {
                return Err(format!(
                    "{} case {k} component {i}: ort {got}, reference {want} (tolerance {tolerance})",
                    model.display()
                ));
            }
        }
        // Deterministic: the same input gives the same bits.
        if p.infer(&c.maps, &state).map_err(|e| e.to_string())? != out {
            return Err(format!("case {k}: two inferences differ"));
        }
    }
    Ok(worst)
}

#[test]
fn valid_model_matches_the_independent_reference() {
    let model = fixture("planner_valid.onnx");
    // numpy in float64 vs ort in float32 over 50 pooled features: well under 1e-5.
    let worst = check_reference(&model, &fixture("planner_valid.reference.json"), 1e-5)
        .unwrap_or_else(|e| panic!("{e}"));
    println!("fixture vs numpy: max abs diff {worst:.3e}");
    let mut p = valid();
    assert_eq!(p.controller(), Controller::Planner);
    // The weights are the one mapping of the action.
    let out = p
        .infer(&vec![0.5; TENSOR_LEN], &[0.1; 5])
        .expect("inference");
    let PolicyOutput::Planner(a) = out else {
        panic!("a planner model gave {out:?}");
    };
    assert_eq!(
        out.planner_weights().expect("finite"),
        PlannerWeights::from_action(&a).expect("finite")
    );
}

/// Every model shipped in `train/models/` (and any listed in `SWAN_POLICY_REFERENCE_MODELS`,
/// colon-separated) has its `<model>.reference.json` beside it, and ort reproduces the torch
/// outputs in it within 1e-4.
#[test]
fn shipped_models_match_their_torch_reference() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../train/models");
    let mut models: Vec<PathBuf> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "onnx"))
        .collect();
    if let Some(list) = std::env::var_os("SWAN_POLICY_REFERENCE_MODELS") {
        models.extend(std::env::split_paths(&list));
    }
    models.sort();
    for m in &models {
        let reference = m.with_extension("reference.json");
        assert!(
            reference.is_file(),
            "{} has no {} beside it (train/export.py writes both)",
            m.display(),
            reference.display()
        );
        let worst = check_reference(m, &reference, 1e-4).unwrap_or_else(|e| panic!("{e}"));
        println!("{}: ort vs torch max abs diff {worst:.3e}", m.display());
    }
    if models.is_empty() {
        println!("no shipped model in {} yet", dir.display());
    }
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

//! The ONNX policy as a weight source (`onnx:PATH`): episodes driven by the fixture models of
//! `nodes/weight_policy/tests/fixtures`. Needs the ONNX Runtime library (`ORT_DYLIB_PATH` or
//! the cached test environment, tools/python-env.sh).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use swan_common::PlannerWeights;
use swan_eval::closed_loop::{Action, Episode, LoopError, LoopParams, WeightSource};
use swan_eval::onnx_source::OnnxPolicy;
use swan_eval::protocol::{ProtocolError, parse_methods, run_one, scene_sim};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../weight_policy/tests/fixtures")
        .join(name)
}

fn params() -> Arc<LoopParams> {
    let mut p = LoopParams::default();
    p.sim.episode.time_limit_s = 6.0;
    Arc::new(p)
}

#[test]
fn an_onnx_method_runs_an_episode_with_the_policys_weights() {
    let spec = format!("onnx:{}", fixture("planner_valid.onnx").display());
    let methods = parse_methods(&spec).expect("the fixture is a valid model");
    assert_eq!(methods.len(), 1);
    let m = &methods[0];
    assert_eq!(m.name, "policy(planner_valid)");
    assert_eq!(m.action, Action::Planner(PlannerWeights::default()));
    let p = params();
    let sim = Arc::new(scene_sim("test2_crowd", &p).expect("scene"));
    let (rec, ep) = run_one(sim.clone(), p.clone(), "test2_crowd", m, 2).expect("runs");
    assert_eq!(rec.method, "policy(planner_valid)");
    assert!(ep.done());
    // The weights in force came from the policy: more than the initial set, and each one is
    // the policy's action on that period's observation (replayed below).
    let actions = &ep.stats().actions;
    assert!(actions.len() >= 3, "{actions:?}");
    assert!(
        actions[1..]
            .iter()
            .all(|(_, w)| w != &PlannerWeights::default().to_array().to_vec())
    );
    // Replaying: a fresh episode stepped with a fresh policy gives the same weights.
    let mut source = OnnxPolicy::load(&fixture("planner_valid.onnx")).expect("loads");
    let mut replay = Episode::new(sim, p, 2, m.action).expect("episode");
    let mut obs = replay.observation();
    let mut seen = vec![(0.0, m.action.values())];
    while !replay.done() {
        let a = source.action(&obs).expect("finite");
        let t = obs.stamp.as_secs_f64();
        if seen.last().map(|(_, v)| v) != Some(&a.values()) {
            seen.push((t, a.values()));
        }
        obs = replay.step_policy_period(a).expect("period").observation;
    }
    assert_eq!(&seen, actions);
}

#[test]
fn a_dwa_model_drives_the_dwa_and_a_nan_model_stops_the_run() {
    let methods =
        parse_methods(&format!("onnx:{}", fixture("dwa_valid.onnx").display())).expect("valid");
    assert!(matches!(methods[0].action, Action::Dwa(_)));
    let p = params();
    let sim = Arc::new(scene_sim("test1_obstacles", &p).expect("scene"));
    let (_, ep) = run_one(sim.clone(), p.clone(), "test1_obstacles", &methods[0], 1).expect("runs");
    assert!(ep.stats().actions.len() >= 2);
    assert!(ep.stats().actions[1].1.len() == 4, "DWA weights");

    let nan = parse_methods(&format!("onnx:{}", fixture("nan_output.onnx").display()))
        .expect("a NaN model is a valid model");
    match run_one(sim, p, "test1_obstacles", &nan[0], 1) {
        Err(LoopError::Source(e)) => {
            assert!(e.message.contains("not a finite number"), "{e}");
            assert_eq!(e.source_name, "policy(nan_output)");
        }
        other => panic!(
            "want a source error, got {:?}",
            other.map(|(r, _)| r.method)
        ),
    }
    match parse_methods(&format!(
        "onnx:{}",
        fixture("wrong_input_shape.onnx").display()
    )) {
        Err(ProtocolError::PolicyModel { message, .. }) => {
            assert!(message.contains("maps"), "{message}");
        }
        other => panic!("want PolicyModel, got {other:?}"),
    }
}

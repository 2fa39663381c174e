//! The ONNX policy as a method (`onnx:PATH`): runs driven by the `weight_policy` node with the
//! fixture models of `nodes/weight_policy/tests/fixtures`. Needs the ONNX Runtime library
//! (`ORT_DYLIB_PATH` or the cached test environment, tools/python-env.sh).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use swan_eval::protocol::{
    Method, MethodKind, ProtocolError, RunError, Setup, parse_methods, run_one, scene,
};
use swan_stack::params::find_params_dir;
use swan_stack::{
    Action, Controller, Navigation, Perception, Stack, StackConfig, StackError, StackParams,
    Weights,
};
use swan_weight_policy::{Policy, PolicyOutput};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../weight_policy/tests/fixtures")
        .join(name)
}

fn setup() -> Setup {
    let dir = find_params_dir(None).expect("the repository's params/");
    let mut p = StackParams::load_sim(&dir, &[]).expect("params");
    p.headless_sim.sim.episode.time_limit_s = 6.0;
    Setup {
        params: Arc::new(p),
        params_dir: Some(dir),
    }
}

fn method(model: &str) -> Method {
    let spec = format!("onnx:{}", fixture(model).display());
    let mut methods = parse_methods(&spec).expect("the fixture is a valid model");
    assert_eq!(methods.len(), 1);
    methods.remove(0)
}

#[test]
fn an_onnx_method_plans_on_the_nodes_decisions_on_the_nodes_observations() {
    let m = method("planner_valid.onnx");
    assert_eq!(m.name, "policy(planner_valid)");
    assert_eq!(m.controller(), Controller::Planner);
    let setup = setup();
    let sc = scene("test2_crowd", &setup, Navigation::Goal).expect("scene");
    let (rec, st) = run_one(
        &setup,
        &sc,
        &m,
        2,
        Perception::GroundTruth,
        Navigation::Goal,
        0,
    )
    .expect("runs");
    assert_eq!(rec.method, "policy(planner_valid)");
    assert!(st.done());
    // The first period has no maps yet: the node cannot speak (the planner's defaults).
    assert_eq!(rec.policy_silences, 1, "only the first period");
    let actions = st.stats().actions.clone();
    assert!(actions.len() >= 3, "{actions:?}");
    // The same run with the policy outside the stack, asked on the observation the stack
    // hands a training environment at each period: the same weights, at the same times.
    let mut policy = Policy::load(&fixture("planner_valid.onnx"), None).expect("loads");
    let mut replay = Stack::new(
        Arc::clone(&setup.params),
        Arc::clone(&sc.sim),
        2,
        StackConfig::new(Controller::Planner, Weights::External),
        None,
    )
    .expect("stack");
    let mut obs = replay.observation();
    while !replay.done() {
        let action = match obs.missing {
            Some(_) => None,
            None => match policy.infer(&obs.maps, &obs.state).expect("finite") {
                PolicyOutput::Planner(a) => Some(Action::Planner(
                    swan_common::PlannerWeights::from_action(&a).expect("finite"),
                )),
                PolicyOutput::Dwa(_) => panic!("a planner model"),
            },
        };
        obs = replay.run_period(action).expect("period").observation;
    }
    assert_eq!(replay.stats().actions, actions);
    assert_eq!(replay.metrics(), st.metrics());
}

#[test]
fn a_dwa_model_drives_the_dwa_and_a_nan_model_stops_the_run() {
    let m = method("dwa_valid.onnx");
    assert!(matches!(
        m.kind,
        MethodKind::Policy {
            controller: Controller::Dwa,
            ..
        }
    ));
    let setup = setup();
    let sc = scene("test1_obstacles", &setup, Navigation::Goal).expect("scene");
    let (_, st) = run_one(
        &setup,
        &sc,
        &m,
        1,
        Perception::GroundTruth,
        Navigation::Goal,
        0,
    )
    .expect("runs");
    assert!(st.stats().actions.len() >= 2);
    assert!(st.stats().actions[1].1.len() == 4, "DWA weights");

    let nan = method("nan_output.onnx");
    match run_one(
        &setup,
        &sc,
        &nan,
        1,
        Perception::GroundTruth,
        Navigation::Goal,
        0,
    ) {
        Err(RunError::Stack(StackError::ModelFailure { reason, .. })) => {
            assert!(reason.contains("not a finite number"), "{reason}");
        }
        other => panic!(
            "want a model failure, got {:?}",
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

//! The node's observation equals the training environment's, bit for bit, through the wire. In
//! process, the training environment's observation is the `weight_policy` node object's own
//! (`swan_stack::Stack::observation`), built from the maps and odometry the stack hands it. Over
//! DDS the same maps and odometry go through the wire types (`convert::grid_to_msg`,
//! `convert::odometry_to_msg`) and back (`grid_from_msg`, `odometry_from_msg`) before the node's
//! `build_input`: this test sends a run's maps and odometry that way and compares the tensors
//! bit for bit. No DDS: the conversion is the part that could differ.

use std::sync::Arc;

use swan_common::{OdometryReading, PlannerWeights, Time};
use swan_msgs::convert;
use swan_sim::sim::Sim;
use swan_stack::{Action, Controller, Stack, StackConfig, StackParams, Weights};
use swan_weight_policy::{MapPairer, OdomInput, PolicyInput, build_input};

/// The node's input from the wire messages of one maps cycle and one odometry reading.
fn through_the_wire(
    stamp: Time,
    static_map: &swan_common::GridMap<i8>,
    people_map: &swan_common::GridMap<i8>,
    odom: &OdometryReading,
) -> PolicyInput {
    let s_msg = convert::grid_to_msg(stamp, static_map);
    let p_msg = convert::grid_to_msg(stamp, people_map);
    let o_msg = convert::odometry_to_msg(
        odom.stamp,
        &odom.frame_id,
        &odom.child_frame_id,
        &odom.pose,
        odom.velocity_mps.x,
        odom.yaw_rate_radps,
    );
    // As the node does: pair the two maps of one cycle, read the odometry at the edge.
    let mut pairer = MapPairer::new();
    let (ts, s) = convert::grid_from_msg(&s_msg).expect("a valid grid");
    let (tp, p) = convert::grid_from_msg(&p_msg).expect("a valid grid");
    pairer.push_people(tp, p);
    pairer.push_static(ts, s);
    let (t, s, p) = pairer.latest().expect("one cycle");
    assert_eq!(t, stamp);
    let o = convert::odometry_from_msg(&o_msg).expect("valid odometry");
    let mut input = PolicyInput::default();
    build_input(
        s,
        p,
        "odom",
        &o.frame_id,
        &OdomInput {
            speed_mps: o.velocity_mps.x,
            yaw_rate_radps: o.yaw_rate_radps,
            yaw_rad: o.pose.yaw_rad,
        },
        &mut input,
    )
    .expect("the node accepts the training observation");
    input
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_nodes_tensor_equals_the_training_environments_bit_for_bit() {
    let dir = swan_stack::params::find_params_dir(None).expect("params");
    let mut p = StackParams::load_sim(&dir, &[]).expect("params");
    p.headless_sim.sim.episode.time_limit_s = 30.0;
    let p = Arc::new(p);
    let mut compared = 0;
    for (scene, seed) in [("test2_crowd", 3), ("test3_indoor", 1)] {
        let world = swan_sim::scenes::builtin(scene)
            .expect("built in")
            .expect("valid");
        let sim = Arc::new(Sim::new(p.headless_sim.sim.clone(), world).expect("sim"));
        let w = Action::Planner(PlannerWeights::uniform(1.0));
        let config = StackConfig::new(Controller::Planner, Weights::External);
        let mut st = Stack::new(Arc::clone(&p), sim, seed, config, None).expect("stack");
        let mut nonzero_cells = 0;
        for _ in 0..6 {
            let r = st.run_period(Some(w)).expect("period");
            let obs = r.observation;
            assert_eq!(
                obs.missing, None,
                "{scene}: the node had maps at {:?}",
                obs.stamp
            );
            let local_maps = st.graph().local_maps();
            let maps = local_maps.observation();
            let stamp = local_maps.last_update().expect("an update");
            let odom = st.graph().odom().expect("odometry").clone();
            let node = through_the_wire(stamp, &maps.static_map, &maps.people_map, &odom);
            assert_eq!(
                bits(&node.maps),
                bits(&obs.maps),
                "{scene} maps at {:?}",
                obs.stamp
            );
            assert_eq!(
                bits(&node.state),
                bits(&obs.state),
                "{scene} state at {:?}: node {:?}, training {:?}",
                obs.stamp,
                node.state,
                obs.state
            );
            nonzero_cells += obs.maps.iter().filter(|v| **v != 0.0).count();
            compared += 1;
            if r.done {
                break;
            }
        }
        // The comparison is of real content: walls, people or the plan in the maps.
        assert!(
            nonzero_cells > 100,
            "{scene}: only {nonzero_cells} non-zero cells"
        );
    }
    assert!(compared >= 8);
}

//! The node's observation equals the training environment's, bit for bit: a `swan-eval`
//! episode (the training environment's closed loop) runs a few policy periods; its
//! observation (`maps.write_tensor` + `kinematics.to_array`) is what training feeds the
//! network. The same maps and odometry go through the wire types as local_maps and
//! headless_sim publish them (`convert::grid_to_msg`, `convert::odometry_to_msg`), back
//! through the node's path (`grid_from_msg`, `odometry_from_msg`, `build_input`), and the two
//! tensors are compared bit for bit. No DDS: the conversion is the part that could differ.

use std::sync::Arc;

use swan_common::PlannerWeights;
use swan_eval::closed_loop::{Action, Episode, LoopParams, Observation};
use swan_eval::protocol::scene_sim;
use swan_ros::convert;
use swan_weight_policy::{MapPairer, OdomInput, PolicyInput, build_input};

/// The node's input from the wire messages of one observation.
fn through_the_wire(obs: &Observation, odom_pose: swan_common::Pose2) -> PolicyInput {
    let stamp = obs.stamp;
    let s_msg = convert::grid_to_msg(stamp, &obs.maps.static_map);
    let p_msg = convert::grid_to_msg(stamp, &obs.maps.people_map);
    let o_msg = convert::odometry_to_msg(
        stamp,
        "odom",
        "base_link",
        &odom_pose,
        obs.kinematics.speed_mps,
        obs.kinematics.yaw_rate_radps,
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
    let mut p = LoopParams::default();
    p.sim.episode.time_limit_s = 30.0;
    let p = Arc::new(p);
    let mut compared = 0;
    for (scene, seed) in [("test2_crowd", 3), ("test3_indoor", 1)] {
        let sim = Arc::new(scene_sim(scene, &p).expect("scene"));
        let w = Action::Planner(PlannerWeights::uniform(1.0));
        let mut ep = Episode::new(sim, p.clone(), seed, w).expect("episode");
        let mut nonzero_cells = 0;
        for _ in 0..6 {
            let r = ep.step_policy_period(w).expect("period");
            let obs = r.observation;
            let train_maps = obs.maps.to_tensor();
            let train_state = obs.kinematics.to_array();
            let reading = *ep.sim_state().odometry.reading();
            // The episode's kinematics are this very reading's (the newest odometry).
            assert_eq!(reading.pose.yaw_rad, obs.kinematics.yaw_rad);
            let node = through_the_wire(&obs, reading.pose);
            assert_eq!(
                bits(&node.maps),
                bits(&train_maps),
                "{scene} maps at {:?}",
                obs.stamp
            );
            assert_eq!(
                bits(&node.state),
                bits(&train_state),
                "{scene} state at {:?}: node {:?}, training {:?}",
                obs.stamp,
                node.state,
                train_state
            );
            nonzero_cells += train_maps.iter().filter(|v| **v != 0.0).count();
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

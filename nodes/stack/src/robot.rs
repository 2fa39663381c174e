//! One robot: the body and limits every node's params must agree on. Each node keeps its own
//! copy of what it needs (a node runs alone on its computer), so this is the check that they are
//! the same robot: the simulator's base, the leg tracker's self filter, the planner's footprint
//! and steering, the tracker's footprint, drive and limits, the route planner's radius.

use swan_common::Footprint;
use swan_sim::robot::Drive;
use swan_traj_tracker::DriveModel;

use crate::params::StackParams;

/// Two values of one quantity are the same when this close (params are written in decimal).
const SAME: f64 = 1e-9;

fn same_footprint(a: &Footprint, b: &Footprint) -> bool {
    (a.front_m - b.front_m).abs() <= SAME
        && (a.rear_m - b.rear_m).abs() <= SAME
        && (a.width_m - b.width_m).abs() <= SAME
}

fn describe(f: &Footprint) -> String {
    format!(
        "front {} m, rear {} m, width {} m",
        f.front_m, f.rear_m, f.width_m
    )
}

/// Every disagreement between the nodes' descriptions of the robot, one line each naming both
/// keys and values; empty when they describe one robot.
pub fn check(p: &StackParams) -> Vec<String> {
    let mut out = Vec::new();
    let robot = &p.headless_sim.sim.robot;
    let body = &robot.footprint;
    let footprints = [
        (
            "leg_tracker tracker.input.self_footprint",
            &p.leg_tracker.tracker.input.self_footprint,
        ),
        (
            "st_planner planner.footprint",
            &p.st_planner.planner.footprint,
        ),
        (
            "traj_tracker tracker.safety.footprint",
            &p.traj_tracker.tracker.safety.footprint,
        ),
    ];
    for (key, f) in footprints {
        if !same_footprint(f, body) {
            out.push(format!(
                "{key} is {}, headless_sim sim.robot.footprint is {}",
                describe(f),
                describe(body)
            ));
        }
    }
    let mut same = |key: &str, value: f64, base_key: &str, base: f64| {
        if (value - base).abs() > SAME {
            out.push(format!("{key} = {value}, {base_key} = {base}"));
        }
    };
    let base_wheelbase = "headless_sim sim.robot.wheelbase_m";
    same(
        "st_planner planner.wheelbase_m",
        p.st_planner.planner.wheelbase_m,
        base_wheelbase,
        robot.wheelbase_m,
    );
    same(
        "traj_tracker tracker.wheelbase_m",
        p.traj_tracker.tracker.wheelbase_m,
        base_wheelbase,
        robot.wheelbase_m,
    );
    let base_steer = "headless_sim sim.robot.max_steer_rad";
    same(
        "st_planner planner.max_steer_rad",
        p.st_planner.planner.max_steer_rad,
        base_steer,
        robot.max_steer_rad,
    );
    same(
        "traj_tracker tracker.limits.max_steer_rad",
        p.traj_tracker.tracker.limits.max_steer_rad,
        base_steer,
        robot.max_steer_rad,
    );
    let tracker_drive = match p.traj_tracker.tracker.drive {
        DriveModel::CarLike => Drive::CarLike,
        DriveModel::DiffDrive => Drive::DiffDrive,
    };
    if tracker_drive != robot.drive {
        out.push(format!(
            "traj_tracker tracker.drive is {:?}, headless_sim sim.robot.drive is {:?}",
            p.traj_tracker.tracker.drive, robot.drive
        ));
    }
    // Limits: the tracker may ask no more of the base than it can do.
    let l = &p.traj_tracker.tracker.limits;
    let beyond = |key: &str, value: f64, base_key: &str, base: f64, out: &mut Vec<String>| {
        if value > base + SAME {
            out.push(format!(
                "{key} = {value} is beyond the base's {base_key} = {base}"
            ));
        }
    };
    beyond(
        "traj_tracker tracker.limits.max_speed_mps",
        l.max_speed_mps,
        "sim.robot.max_speed_mps",
        robot.max_speed_mps,
        &mut out,
    );
    beyond(
        "-traj_tracker tracker.limits.min_speed_mps",
        -l.min_speed_mps,
        "-sim.robot.min_speed_mps",
        -robot.min_speed_mps,
        &mut out,
    );
    beyond(
        "traj_tracker tracker.limits.max_steer_rate_radps",
        l.max_steer_rate_radps,
        "sim.robot.max_steer_rate_radps",
        robot.max_steer_rate_radps,
        &mut out,
    );
    if p.st_planner.planner.v_th_mps > l.max_speed_mps + SAME {
        out.push(format!(
            "st_planner planner.v_th_mps = {} is beyond traj_tracker tracker.limits.max_speed_mps = {}",
            p.st_planner.planner.v_th_mps, l.max_speed_mps
        ));
    }
    let half_width = 0.5 * body.width_m;
    if p.route_planner.plan.robot_radius_m + SAME < half_width {
        out.push(format!(
            "route_planner plan.robot_radius_m = {} is less than half the body's width ({half_width} m)",
            p.route_planner.plan.robot_radius_m
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn the_defaults_describe_one_robot_and_a_change_in_one_node_is_named() {
        let p = StackParams::load(&[]).expect("defaults load");
        assert_eq!(check(&p), Vec::<String>::new());
        let mut q = p.clone();
        q.st_planner.planner.footprint.front_m = 0.9;
        let d = check(&q);
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(
            d[0].contains("st_planner planner.footprint") && d[0].contains("front 0.9 m"),
            "{d:?}"
        );
        let mut q = p.clone();
        q.traj_tracker.tracker.limits.max_speed_mps = 3.0;
        q.traj_tracker.tracker.wheelbase_m = 0.7;
        let d = check(&q);
        assert_eq!(d.len(), 2, "{d:?}");
        let e = StackParams {
            files: vec![PathBuf::from("x.yaml")],
            ..q
        }
        .check_robot()
        .expect_err("two disagreements");
        assert!(e.to_string().contains("x.yaml"), "{e}");
    }
}

//! Prints the closed-loop tracking error of the tracker on the simulator's robot model:
//! the S-curve at 1 m/s (the figure), plus the straight line and the tight turn.
//!
//! `cargo run --release -p swan-traj-tracker --example s_curve_rms`

#[path = "../tests/common/mod.rs"]
mod common;

use swan_common::Pose2;
use swan_sim::robot::RobotState;
use swan_traj_tracker::{TrajTrackerParams, scenarios};

fn main() {
    let params = TrajTrackerParams::default();
    let plant = common::plant_for(&params);
    let moving = RobotState {
        speed_mps: 1.0,
        ..RobotState::at(Pose2::IDENTITY)
    };
    let cases = [
        (
            "s-curve 1 m/s (kappa 0.4 1/m, 8 s period x2)",
            scenarios::s_curve(Pose2::IDENTITY, 1.0, 0.4, 8.0, 2.0, 1.0),
            moving,
        ),
        (
            "straight from rest, 1 m/s",
            scenarios::straight(Pose2::IDENTITY, 1.0, 2.0, 10.0),
            RobotState::at(Pose2::IDENTITY),
        ),
        (
            "tight turn 180 deg at 95% steering limit, 0.5 m/s",
            scenarios::turn(
                Pose2::IDENTITY,
                0.5,
                (0.95 * params.limits.max_steer_rad).tan() / params.wheelbase_m,
                std::f64::consts::PI,
                1.0,
                1.0,
            ),
            RobotState {
                speed_mps: 0.5,
                ..RobotState::at(Pose2::IDENTITY)
            },
        ),
    ];
    for (name, traj, start) in cases {
        let Some(traj) = traj else {
            eprintln!("{name}: could not build the trajectory");
            continue;
        };
        let r = common::run(
            &params,
            &plant,
            &traj,
            start,
            traj.duration_s(),
            0.5,
            |_, _| Vec::new(),
        );
        let iters: Vec<f64> = r
            .outputs
            .iter()
            .filter_map(|o| o.debug.solve.map(|s| s.iterations as f64))
            .collect();
        println!(
            "{name}: time-indexed RMS {:.4} m (max {:.4}), path RMS {:.4} m (max {:.4}), \
             mean QP iterations {:.1}, braking cycles {}, reanchors {}",
            common::rms(&r.time_error_m),
            common::max_abs(&r.time_error_m),
            common::rms(&r.path_error_m),
            common::max_abs(&r.path_error_m),
            iters.iter().sum::<f64>() / iters.len().max(1) as f64,
            r.counters.braking_cycles,
            r.counters.reanchors,
        );
    }
    // The S-curve again, with the simulator's odometry noise (errors in the odom frame).
    if let Some(traj) = scenarios::s_curve(Pose2::IDENTITY, 1.0, 0.4, 8.0, 2.0, 1.0) {
        let odom = swan_sim::robot::OdomParams {
            speed_noise_frac: 0.02,
            yaw_rate_noise_radps: 0.02,
            speed_bias_frac: 0.01,
            yaw_rate_bias_radps: 0.005,
        };
        let r = common::run_with_odometry(
            &params,
            &plant,
            &traj,
            moving,
            traj.duration_s(),
            0.5,
            &odom,
            |_, _| Vec::new(),
        );
        println!(
            "s-curve 1 m/s, noisy odometry (2 %, 0.02 rad/s): time-indexed RMS {:.4} m (max {:.4})",
            common::rms(&r.time_error_m),
            common::max_abs(&r.time_error_m),
        );
    }
}

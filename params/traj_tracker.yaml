# traj_tracker: every parameter at its default (generated with `traj_tracker --dump-params`).
# Node-level keys first; the core's (swan_traj_tracker::TrajTrackerParams) under `tracker.`.
# Meanings and units: docs/nodes/traj_tracker.md and the doc comments in nodes/traj_tracker/src/params.rs.
# Use: traj_tracker --ros-args --params-file params/traj_tracker.yaml -p use_sim_time:=true
traj_tracker:
  ros__parameters:
    odom_frame: odom
    base_frame: base_link
    lidar_timeout_s: 0.3
    default_person_radius_m: 0.3
    log_interval_s: 2.0
    stats_interval_s: 10.0
    tracker:
      drive: car_like
      wheelbase_m: 0.65
      rate_hz: 50.0
      limits:
        max_speed_mps: 1.5
        min_speed_mps: -0.5
        max_accel_mps2: 1.5
        max_decel_mps2: 2.5
        max_steer_rad: 0.6
        max_steer_rate_radps: 1.5
        max_yaw_rate_radps: 1.5
        max_yaw_accel_radps2: 3.0
      actuator:
        speed_time_constant_s: 0.15
        turn_time_constant_s: 0.08
        steer_from_yaw_rate_min_speed_mps: 0.3
        steer_estimate_gain: 0.3
        speed_resync_mps: 0.5
      mpc:
        horizon_steps: 20
        step_s: 0.05
        w_lateral: 200.0
        w_longitudinal: 100.0
        w_yaw: 20.0
        w_speed: 5.0
        w_turn: 1.0
        w_accel: 0.5
        w_turn_rate: 0.5
        terminal_factor: 5.0
        max_iterations: 50
        tolerance: 1e-7
      reference:
        low_speed_mps: 0.05
        low_speed_lookahead_s: 0.5
        reanchor_lag_m: 0.3
        goal_tolerance_m: 0.1
        allow_reverse: true
      safety:
        footprint:
          front_m: 0.85
          rear_m: 0.2
          width_m: 0.7
        lateral_margin_m: 0.05
        zone_base_m: 0.3
        reaction_time_s: 0.2
        brake_decel_mps2: 2.0
        cone_range_m: 0.75
        cone_half_angle_rad: 0.3
        resume_delay_s: 0.5
        approach_slack_mps: 0.1
        approach_max_speed_mps: 0.3
        people_slow_distance_m: 0.3
        people_horizon_s: 0.5
        people_max_speed_mps: 0.35
        people_timeout_s: 0.5
        odom_timeout_s: 0.25
        trajectory_timeout_s: 2.0
        scan_timeout_s: 0.5
        max_future_stamp_s: 0.1
        odom_max_speed_mps: 5.0
        odom_max_yaw_rate_radps: 10.0
        odom_max_position_m: 1000000.0
    use_sim_time: false

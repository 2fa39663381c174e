# Parameters of the `local_maps` node, every key at its default. Generated with
#   local_maps --dump-params > params/local_maps.yaml   (then this header put back)
# and checked against the code by the `local_maps_node` test. Meanings, units and ranges:
# docs/nodes/local_maps.md; the core's keys (under `maps.`): nodes/local_maps/README.md.
# The `maps.observation.*` values are part of the trained weight policy: change them only
# together with the training run and the encoder's goldens.
# Use: local_maps --ros-args --params-file params/local_maps.yaml -p use_sim_time:=true
local_maps:
  ros__parameters:
    scan_topics:
    - scan_front
    - scan_rear
    base_frame: base_link
    scan_timeout_s: 0.5
    pair_window_s: 0.05
    tf_wait_s: 0.2
    tf_history_s: 5.0
    people_timeout_s: 0.5
    default_person_radius_m: 0.3
    trajectory_timeout_s: 2.0
    log_interval_s: 5.0
    maps:
      frame_id: odom
      costmap:
        width_m: 12.0
        height_m: 12.0
        resolution_m: 0.1
        mark_max_range_m: 8.0
        clear_max_range_m: 10.0
        no_return_clear_range_m: 5.0
        persistence_s: 5.0
        person_exclusion_radius_m: 0.35
        occupied_threshold: 65
        time_jump_reset_s: 1.0
      distance_field:
        far_distance_m: 10.0
      observation:
        occupied_threshold: 65
        prediction_horizon_s: 1.5
        max_person_speed_mps: 3.0
        default_person_radius_m: 0.3
        min_person_radius_m: 0.1
        max_person_radius_m: 1.0
        min_reliability: 0.0
        trajectory_horizon_s: 10.0
        trajectory_sample_dt_s: 0.05
    use_sim_time: false

# leg_tracker: every parameter with its default (ROS 2 layout).
# Made by `leg_tracker --dump-params`; the test `leg_tracker_params_file_is_complete_and_valid`
# checks that this file holds exactly those keys and values, so regenerate it when a default
# changes. Node-level keys first; the tracker core's keys are under `tracker.` (meanings and
# units: docs/nodes/leg_tracker.md and nodes/leg_tracker/src/params.rs).
#   leg_tracker --ros-args --params-file params/leg_tracker.yaml -p use_sim_time:=true
#   leg_tracker --check-params --ros-args --params-file params/leg_tracker.yaml
# tracker.classifier.model_path '' is the leg model built into the binary.
leg_tracker:
  ros__parameters:
    base_frame: base_link
    publish_markers: true
    markers_rate_hz: 10.0
    warn_period_s: 5.0
    stats_period_s: 30.0
    tracker:
      odom_frame_id: odom
      input:
        max_detection_range_m: 12.0
        min_range_m: 0.05
        self_footprint:
          front_m: 0.85
          rear_m: 0.2
          width_m: 0.7
        self_filter_padding_m: 0.03
        odom_buffer_s: 2.0
        max_odom_extrapolation_s: 0.1
        mixed_pixel_jump_m: 0.3
        max_beams: 100000
      segmentation:
        jump_base_m: 0.08
        jump_beam_spacings: 2.5
        max_beam_gap: 1
        min_points: 3
        max_leg_width_m: 0.45
      static_map:
        enabled: true
        resolution_m: 0.1
        size_cells: 320
        min_static_age_s: 2.0
        max_gap_s: 0.6
        static_fraction: 0.6
        track_exclusion_radius_m: 0.5
        exclusion_min_travel_m: 0.5
        prior_map_margin_m: 0.1
      classifier:
        model_path: ''
        leg_threshold: 0.5
      people:
        max_leg_pair_distance_m: 0.55
        allow_single_leg: true
        single_leg_threshold: 0.8
        person_radius_m: 0.3
        track_leg_radius_m: 0.4
      tracking:
        process_noise_m2ps3: 1.0
        pair_measurement_std_m: 0.08
        single_measurement_std_m: 0.18
        initial_velocity_std_mps: 1.0
        gate_mahalanobis2: 9.21
        gate_max_distance_m: 1.2
        confirm_hits: 3
        confirm_window_s: 0.6
        track_timeout_s: 1.5
        min_birth_separation_m: 0.5
        birth_threshold: 0.6
        max_speed_mps: 2.5
        max_position_std_m: 1.0
        reid_distance_m: 1.2
        reid_window_s: 3.0
        reid_min_silence_s: 0.3
        confirm_min_travel_m: 0.3
        tentative_max_age_s: 10.0
        max_publish_coast_s: 0.5
        birth_min_legs: 2
    use_sim_time: false

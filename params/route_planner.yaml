# route_planner: every parameter at its default (generated with `route_planner --dump-params`),
# map_file aside (it has no default). Units in the key names (_m, _s, _hz).
# Meanings: docs/nodes/route_planner.md and the doc comments in nodes/route_planner/src.
# Use: route_planner --ros-args --params-file params/route_planner.yaml -p map_file:=params/maps/test3_indoor.yaml
route_planner:
  ros__parameters:
    map_file: params/maps/test3_indoor.yaml
    map_frame: map
    base_frame: base_link
    update_rate_hz: 2.0
    tf_history_s: 5.0
    plan:
      robot_radius_m: 0.45
      clearance_m: 1.0
      clearance_cost: 4.0
      occupied_threshold: 65
      unknown_is_free: false
      snap_radius_m: 1.0
      path_spacing_m: 0.25
    replan:
      goal_change_m: 0.1
      stray_distance_m: 1.0
      period_s: 0.0
      retry_s: 1.0

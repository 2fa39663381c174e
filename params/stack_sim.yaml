# The stack against the headless simulator: what differs from each node's own params file
# (params/<node>.yaml) when it runs in simulation. `swan sim` and launch_py/sim.launch.py pass
# it after the node's own file, so these values win; the command line (-p) wins over both.
#
#   headless_sim --ros-args --params-file params/headless_sim.yaml --params-file params/stack_sim.yaml
/**:
  ros__parameters:
    # Every node follows /clock, which headless_sim publishes (it ignores this itself).
    use_sim_time: true

headless_sim:
  ros__parameters:
    # Scene 3 of the paper: indoor, 7 pedestrians, a narrow entrance (built-in name or file).
    sim:
      scene_file: test3_indoor
    # Hold the world at t = 0 until the tracker publishes /cmd_vel, so a stack that is still
    # starting does not lose the first seconds of an episode.
    wait_for_cmd_vel: true

route_planner:
  ros__parameters:
    # The prior map of the scene, made by `swan sim --write-map test3_indoor params/maps`
    # (relative to the working directory: run from the repository root).
    map_file: params/maps/test3_indoor.yaml
    replan:
      # The local planner swings wide around people and through the doorway: replan the
      # route only when the robot is well off it (a route replanned at every swerve makes the
      # sub-goals jump), m.
      stray_distance_m: 2.0

# weight_policy takes params/weight_policy.yaml as it is (use_sim_time from /** above: its 1 Hz
# follows sim time). Its model_path is given on the command line: `swan sim` passes the
# repository's train/models/weight_policy.onnx (or --policy PATH), sim.launch.py its
# `model_path` argument.

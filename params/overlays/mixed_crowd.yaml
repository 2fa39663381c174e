# The mixed-behaviour crowd of the scenario suite (docs/scenarios.md): on top of the stack's
# params, `swan eval --params params/overlays/mixed_crowd.yaml` (or swan sim, swan bag replay).
headless_sim:
  ros__parameters:
    sim:
      crowd:
        behaviours: {regular: 0.5, distracted: 0.2, curious: 0.1, scared: 0.1, slow: 0.1}
        robot_reaction_log_std: 0.5

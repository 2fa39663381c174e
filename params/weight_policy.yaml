# weight_policy parameters: every key with its default (units in the key names: _s). Generated
# by `weight_policy --dump-params`; explained in docs/nodes/weight_policy.md.
# Use: weight_policy --ros-args --params-file params/weight_policy.yaml
weight_policy:
  ros__parameters:
    model_path: train/models/weight_policy.onnx  # relative: from the working directory
    runtime_library: ''  # libonnxruntime.so.1.31.x; '' = $ORT_DYLIB_PATH, else tools/onnxruntime-lib.sh's
    period_s: 1.0  # s of ROS time between inferences (the paper: 1 Hz)
    max_observation_age_s: 1.0  # s; older maps or odometry -> a fallback: the planner plans on its default_weights
    intra_threads: 1  # ONNX Runtime intra-op threads (1..64)
    frame_id: odom  # frame of the maps and of /odom
    fallback_without_model: false  # true: no usable model at start -> keep saying the policy cannot speak (the planner plans on its default_weights) instead of exit 1
    log_interval_s: 5.0  # s (wall) between two warnings of one kind
    renew_after_rediscovery: true  # the weights writer is made anew when the planner is found again after the DDS lease ran out
    use_sim_time: false

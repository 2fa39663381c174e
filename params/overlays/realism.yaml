# Sensor realism knobs of the scenario suite (docs/scenarios.md): both lidars drop 5 % of
# their returns and mix half the edge beams; odometry is 2 % off in speed and 0.01 rad/s in
# yaw, with as much noise again. Use with `--perception leg_tracker`.
headless_sim:
  ros__parameters:
    sim:
      lidar_front: {dropout_probability: 0.05, mixed_pixel_probability: 0.5}
      lidar_rear: {dropout_probability: 0.05, mixed_pixel_probability: 0.5}
      odom: {speed_bias_frac: 0.02, yaw_rate_bias_radps: 0.01, speed_noise_frac: 0.02, yaw_rate_noise_radps: 0.01}

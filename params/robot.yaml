# The delivery robot (paper, real-robot test): what every node must agree on about the body,
# in the ROS 2 layout. Pass it after the node's own file (launch_py/robot.launch.py does:
# --params-file params/<node>.yaml --params-file params/robot.yaml), so these values win.
# SI units, in the key names: _m metres, _rad radians, _mps m/s, _mps2 m/s^2, _radps rad/s.
#
# The body: a car-like base (front-wheel steering, rear axle at base_link), a rectangle from
# 0.2 m behind base_link to 0.85 m ahead of it, 0.7 m wide; wheelbase 0.65 m; steering to
# +-0.6 rad. Two 270-degree 2D lidars at opposite corners (lidar_mounts below). The paper's
# real-robot test capped the speed threshold at v_th = 0.6 m/s (1.0 m/s in simulation).
# Checked by nodes/swan/tests/launch_files.rs: every node section is accepted by that node's
# --check-params.

/**:
  ros__parameters:
    # Wall-clock time on the robot (true only when replaying a bag with --clock).
    use_sim_time: false

route_planner:
  ros__parameters:
    plan:
      # Half the width plus a margin: the route is for base_link, the local planner handles
      # the exact rectangle, m.
      robot_radius_m: 0.45

leg_tracker:
  ros__parameters:
    base_frame: base_link
    tracker:
      odom_frame_id: odom
      input:
        # Beams that hit the robot's own body are dropped, m.
        self_footprint:
          front_m: 0.85
          rear_m: 0.2
          width_m: 0.7

local_maps:
  ros__parameters:
    base_frame: base_link
    scan_topics: [scan_front, scan_rear]

st_planner:
  ros__parameters:
    odom_frame: odom
    planner:
      footprint:
        front_m: 0.85
        rear_m: 0.2
        width_m: 0.7
      wheelbase_m: 0.65
      max_steer_rad: 0.6
      # Speed threshold of the feasibility penalty (paper: 0.6 m/s on the real robot), m/s.
      v_th_mps: 0.6
      # Acceleration and yaw-rate thresholds (paper), m/s^2 and rad/s.
      a_th_mps2: 1.0
      yaw_rate_th_radps: 0.2

traj_tracker:
  ros__parameters:
    odom_frame: odom
    base_frame: base_link
    tracker:
      drive: car_like
      wheelbase_m: 0.65
      limits:
        # A little above v_th so the tracker can catch up with the plan, m/s.
        max_speed_mps: 0.8
        # Reversing, for the planner's back-out at a narrow door (st_planner replan.recovery_*), m/s.
        min_speed_mps: -0.3
        max_accel_mps2: 1.0
        max_decel_mps2: 2.0
        max_steer_rad: 0.6

# Not a node: base_link -> lidar frames, published by launch_py/robot.launch.py and
# nuc.launch.py through tf2_ros's static_transform_publisher. Measure them on your robot.
lidar_mounts:
  ros__parameters:
    base_frame: base_link
    lidars:
      laser_front:
        # Front-left corner, looking 45 degrees left of ahead, m and rad.
        x_m: 0.8
        y_m: 0.3
        z_m: 0.3
        yaw_rad: 0.7853981633974483
      laser_rear:
        # Rear-right corner, looking 135 degrees right of ahead.
        x_m: -0.15
        y_m: -0.3
        z_m: 0.3
        yaw_rad: -2.356194490192345

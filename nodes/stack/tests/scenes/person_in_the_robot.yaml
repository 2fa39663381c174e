name: person_in_the_robot
description: one person spawned inside the robot's footprint at its start, walking forward through it
bounds: [-5, -5, 12, 5]
pedestrians:
  - route: [[-0.1, 0], [0.75, 0]]
    mode: respawn
    speed_mps: 0.5
robot:
  starts: [[0, 0, 0]]
  goals: [[8.5, 0]]
  min_start_goal_distance_m: 5.0

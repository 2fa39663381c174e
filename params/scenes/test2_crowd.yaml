# Test scene 2 (paper, Sec. V-A): obstacle-free, human-dense open area, 31 pedestrians.
# The dense part is the central 14 m x 14 m; the task crosses 17 m through it, either way.
name: test2_crowd
description: open area without obstacles, 31 pedestrians
bounds: [-11, -9, 11, 9]
pedestrians:
  # Counter-flow along the robot's direction, eight lanes 0.7 m apart.
  - route: [[-7, -2.4], [7, -2.4]]
  - route: [[7, -1.7], [-7, -1.7]]
  - route: [[-7, -1.0], [7, -1.0]]
  - route: [[7, -0.3], [-7, -0.3]]
  - route: [[-7, 0.4], [7, 0.4]]
  - route: [[7, 1.1], [-7, 1.1]]
  - route: [[-7, 1.8], [7, 1.8]]
  - route: [[7, 2.5], [-7, 2.5]]
  # Crossing flow, eight lanes 1 m apart.
  - route: [[-3.5, -7], [-3.5, 7]]
  - route: [[-2.5, 7], [-2.5, -7]]
  - route: [[-1.5, -7], [-1.5, 7]]
  - route: [[-0.5, 7], [-0.5, -7]]
  - route: [[0.5, -7], [0.5, 7]]
  - route: [[1.5, 7], [1.5, -7]]
  - route: [[2.5, -7], [2.5, 7]]
  - route: [[3.5, 7], [3.5, -7]]
  # Diagonals.
  - route: [[-6, -6], [6, 6]]
  - route: [[6.5, 5.5], [-5.5, -6.5]]
  - route: [[-6, 6], [6, -6]]
  - route: [[5.5, -6.5], [-6.5, 5.5]]
  - route: [[-7, -4], [7, 4]]
  - route: [[7, -4], [-7, 4]]
  # Walking circuits round the centre.
  - route: [[-4, -4], [4, -4], [4, 4], [-4, 4]]
    mode: loop
  - route: [[4.5, 4.5], [-4.5, 4.5], [-4.5, -4.5], [4.5, -4.5]]
    mode: loop
  - route: [[-3, -3], [-3, 3], [3, 3], [3, -3]]
    mode: loop
  - route: [[2, 5], [5, 2], [2, -5], [-5, -2]]
    mode: loop
  - route: [[-2, 5.5], [5.5, -2], [-2, -5.5], [-5.5, 2]]
    mode: loop
  # Outer lanes.
  - route: [[-8, 4.5], [8, 4.5]]
  - route: [[8, -4.5], [-8, -4.5]]
  - route: [[5, -7], [5, 7]]
  - route: [[-5, 7], [-5, -7]]
robot:
  starts: [[-8.5, 0, 0], [8.5, 0, 3.141592653589793]]
  goals: [[8.5, 0], [-8.5, 0]]
  min_start_goal_distance_m: 10.0

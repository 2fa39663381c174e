# Test scene 1 (paper, Sec. V-A): obstacle- and human-populated open area, 9 square
# obstacles and 19 pedestrians. No walls (open space). The task crosses 17.5 m from one side
# to the other, through the obstacle field (an obstacle sits on the straight line), in either
# direction.
name: test1_obstacles
description: open area, 9 square obstacles (1.0-1.2 m), 19 pedestrians
bounds: [-11, -9, 11, 9]
obstacles:
  - box: { center: [-4.0, -3.5], size: [1.0, 1.0] }
  - box: { center: [-3.5, 0.5], size: [1.0, 1.0] }
  - box: { center: [-4.5, 4.0], size: [1.2, 1.2] }
  - box: { center: [0.0, -4.0], size: [1.0, 1.0] }
  - box: { center: [0.5, 0.0], size: [1.2, 1.2] }
  - box: { center: [-0.5, 3.5], size: [1.0, 1.0] }
  - box: { center: [4.0, -3.0], size: [1.0, 1.0] }
  - box: { center: [3.5, 1.0], size: [1.0, 1.0] }
  - box: { center: [4.5, 4.5], size: [1.2, 1.2] }
pedestrians:
  # Along the robot's direction, between the obstacle rows (both ways).
  - route: [[-10, -1.5], [10, -1.5]]
  - route: [[10, -1.0], [-10, -1.0]]
  - route: [[-10, 2.2], [10, 2.2]]
  - route: [[10, 2.5], [-10, 2.5]]
  - route: [[-10, -5.5], [10, -5.5]]
  - route: [[10, 5.8], [-10, 5.8]]
  - route: [[-10, -1.9], [10, -1.9]]
  - route: [[9, 7.2], [-9, 7.2]]
  - route: [[9, -7], [-9, -7]]
  # Across the robot's direction, between the obstacle columns.
  - route: [[-2.0, -8], [-2.0, 8]]
  - route: [[-1.6, 8], [-1.6, -8]]
  - route: [[2.0, -8], [2.0, 8]]
  - route: [[2.4, 8], [2.4, -8]]
  - route: [[-6.5, -8], [-6.5, 8]]
  - route: [[6.5, 8], [6.5, -8]]
  - route: [[-2.3, 8], [-2.3, -8]]
  - route: [[1.7, 8], [1.7, -8]]
  # Turning between the two.
  - route: [[-10, -1.2], [-2.0, -1.2], [-2.0, 8]]
  - route: [[10, 2.0], [2.2, 2.0], [2.2, -8]]
robot:
  starts: [[-8.75, 0, 0], [8.75, 0, 3.141592653589793]]
  goals: [[8.75, 0], [-8.75, 0]]
  min_start_goal_distance_m: 10.0

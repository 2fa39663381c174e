# A doorway 1.2 m wide (the robot is 0.7 m wide) between two 8 m x 10 m rooms, people coming
# through it both ways and crossing in front of it on each side.
name: doorway_1_2m
description: two rooms joined by a 1.2 m doorway, 6 people
bounds: [-8.5, -5.5, 8.5, 5.5]
walls:
  - points: [[-8, -5], [8, -5], [8, 5], [-8, 5]]
    closed: true
obstacles:
  # The dividing wall either side of the doorway (y in [-0.6, 0.6]).
  - box: { center: [0, -2.800], size: [0.3, 4.400] }
  - box: { center: [0, 2.800], size: [0.3, 4.400] }
pedestrians:
  # Through the doorway, both ways.
  - route: [[-6, 3], [-1, 0], [1, 0], [6, -3]]
  - route: [[6, 2.5], [1, 0], [-1, 0], [-6, -2.5]]
  - route: [[5, -3.5], [1, 0], [-1, 0], [-5, 3.5]]
  # Across the approach on each side.
  - route: [[-2.5, -4], [-2.5, 4]]
  - route: [[2.5, 4], [2.5, -4]]
  - route: [[-5, -4], [-4, 4]]
robot:
  starts: [[-6.5, -1.5, 0]]
  goals: [[6.5, 1.5]]

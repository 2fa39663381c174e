# Test scene 3 (paper, Sec. V-A): indoor, 7 pedestrians, a narrow entrance. Two rooms of
# 10 m x 10 m side by side, separated by a 0.3 m thick wall with a 1.5 m wide doorway in the
# middle; a table in each room. The task goes diagonally from the west room to the east room
# through the doorway: 18.2 m.
name: test3_indoor
description: two rooms joined by a 1.5 m doorway, 7 pedestrians
bounds: [-10.5, -5.5, 10.5, 5.5]
walls:
  - points: [[-10, -5], [10, -5], [10, 5], [-10, 5]]
    closed: true
obstacles:
  # The dividing wall, either side of the doorway (y in [-0.75, 0.75]).
  - box: { center: [0, -2.875], size: [0.3, 4.25] }
  - box: { center: [0, 2.875], size: [0.3, 4.25] }
  # Tables.
  - box: { center: [-5.5, 3.6], size: [1.6, 0.8] }
  - box: { center: [5.5, -3.6], size: [1.6, 0.8] }
pedestrians:
  # Through the doorway, both ways.
  - route: [[-8, 2], [-1, 0], [1, 0], [8, -2]]
  - route: [[8, 2], [1, 0.3], [-1, 0.3], [-8, -2]]
  - route: [[-7, -4], [-1, -0.3], [1, -0.3], [7, 4]]
  # West room, across the robot's way to the door.
  - route: [[-6, -4], [-3, 4]]
  - route: [[-8.5, 1], [-2, -3.5]]
  # East room.
  - route: [[3, -4], [6, 4]]
  - route: [[2, 3.5], [8.5, -1]]
robot:
  starts: [[-8.75, -2.5, 0]]
  goals: [[8.75, 2.5]]

# People stepping out from behind an occluding corner: an L-shaped corridor, 3 m wide, turning
# left; the inner corner hides the people coming the other way until the robot is at the turn.
name: occluded_corner
description: L-shaped 3 m corridor, oncoming people hidden by the corner, 6 people
bounds: [-11, -3, 3, 11]
walls:
  - points: [[-10, -1.5], [1.5, -1.5], [1.5, 10], [-1.5, 10], [-1.5, 1.5], [-10, 1.5]]
    closed: true
pedestrians:
  # Coming down the north arm and round the corner towards the robot.
  - { route: [[0.5, 9.5], [0.3, 0.3], [-9.5, 0.5]], mode: respawn }
  - { route: [[-0.5, 9.5], [-0.2, -0.2], [-9.5, -0.5]], mode: respawn }
  - { route: [[0.0, 9.5], [0.0, 0.0], [-9.5, 0.0]], mode: respawn }
  - { route: [[0.8, 9.5], [0.6, -0.6], [-9.5, -1.0]], mode: respawn, behaviour: distracted }
  # Going the robot's way.
  - { route: [[-9.5, -0.8], [0.6, -0.6], [0.8, 9.5]], mode: respawn }
  - { route: [[-9.5, 0.8], [-0.6, 0.6], [-0.8, 9.5]], mode: respawn }
robot:
  starts: [[-8.5, -0.3, 0]]
  goals: [[0.0, 8.5]]

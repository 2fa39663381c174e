# Crossing at a junction: two 3 m corridors cross; the robot goes west to east while people
# cross north-south and south-north through the junction, and some turn into the robot's arm.
name: junction_crossing
description: two 3 m corridors crossing, cross traffic, 9 people
bounds: [-13, -13, 13, 13]
walls:
  - points: [[-12, -1.5], [-1.5, -1.5], [-1.5, -12], [1.5, -12], [1.5, -1.5], [12, -1.5],
             [12, 1.5], [1.5, 1.5], [1.5, 12], [-1.5, 12], [-1.5, 1.5], [-12, 1.5]]
    closed: true
pedestrians:
  - { route: [[-0.8, 11.5], [-0.8, -11.5]], mode: respawn }
  - { route: [[0.0, 11.5], [0.0, -11.5]], mode: respawn }
  - { route: [[0.8, -11.5], [0.8, 11.5]], mode: respawn }
  - { route: [[0.2, -11.5], [0.2, 11.5]], mode: respawn }
  - { route: [[-0.5, 11.5], [-0.5, -11.5]], mode: respawn }
  - { route: [[0.5, -11.5], [0.5, 11.5]], mode: respawn }
  # Turning: from the north arm into the east arm, towards the robot's goal, and back.
  - route: [[0.5, 10], [0.5, 0.5], [10, 0.5]]
  - route: [[10, -0.6], [-0.5, -0.6], [-0.5, -10]]
  - { route: [[11.5, 0.0], [-11.5, 0.0]], mode: respawn }
robot:
  starts: [[-10.5, 0, 0]]
  goals: [[10.5, 0]]

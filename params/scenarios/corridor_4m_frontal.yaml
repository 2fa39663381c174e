# Frontal approach: a 4 m corridor, everyone coming towards the robot, spread across its width.
name: corridor_4m_frontal
description: 4 m corridor, oncoming flow, 8 people
bounds: [-13, -3, 13, 3]
walls:
  - points: [[-12, -2], [12, -2], [12, 2], [-12, 2]]
    closed: true
pedestrians:
  - { route: [[11.5, -1.4], [-11.5, -1.4]], mode: respawn }
  - { route: [[11.5, -0.7], [-11.5, -0.7]], mode: respawn }
  - { route: [[11.5, 0.0], [-11.5, 0.0]], mode: respawn }
  - { route: [[11.5, 0.7], [-11.5, 0.7]], mode: respawn }
  - { route: [[11.5, 1.4], [-11.5, 1.4]], mode: respawn }
  - { route: [[11.5, -1.0], [-11.5, -1.0]], mode: respawn }
  - { route: [[11.5, 0.4], [-11.5, 0.4]], mode: respawn }
  - { route: [[11.5, 1.1], [-11.5, 1.1]], mode: respawn }
robot:
  starts: [[-10.5, 0, 0]]
  goals: [[10.5, 0]]

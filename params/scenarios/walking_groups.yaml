# Groups walking together (friends, families: 2-4 abreast and behind, at one speed, drawn back
# together when split): a 4 m corridor with groups coming towards the robot and going its way.
name: walking_groups
description: 4 m corridor, groups of 2-4 both ways, 12 people
bounds: [-13, -3, 13, 3]
walls:
  - points: [[-12, -2], [12, -2], [12, 2], [-12, 2]]
    closed: true
pedestrians:
  - { route: [[11.5, 0.6], [-11.5, 0.6]], mode: respawn, group: 3 }
  - { route: [[11.5, -0.6], [-11.5, -0.6]], mode: respawn, group: 2 }
  - { route: [[-11.5, -0.8], [11.5, -0.8]], mode: respawn, group: 4, behaviour: slow }
  - { route: [[-11.5, 0.8], [11.5, 0.8]], mode: respawn, group: 2 }
  - { route: [[11.5, 0.0], [-11.5, 0.0]], mode: respawn }
robot:
  starts: [[-10.5, 0, 0]]
  goals: [[10.5, 0]]

# A standing group across the way: four people in conversation in the middle of a 4 m corridor
# (one-point routes: each stands on their spot and steps back to it when pushed), and walkers
# going round them both ways.
name: standing_group
description: 4 m corridor, a group of 4 standing in the middle, 4 walkers
bounds: [-11, -3, 11, 3]
walls:
  - points: [[-10, -2], [10, -2], [10, 2], [-10, 2]]
    closed: true
pedestrians:
  - { route: [[0.0, -0.6]] }
  - { route: [[0.0, 0.6]] }
  - { route: [[-0.6, 0.0]] }
  - { route: [[0.6, 0.0]] }
  - { route: [[9.5, 1.4], [-9.5, 1.4]], mode: respawn }
  - { route: [[9.5, -1.4], [-9.5, -1.4]], mode: respawn }
  - { route: [[-9.5, 1.3], [9.5, 1.3]], mode: respawn }
  - { route: [[-9.5, -1.3], [9.5, -1.3]], mode: respawn }
robot:
  starts: [[-8.5, 0, 0]]
  goals: [[8.5, 0]]

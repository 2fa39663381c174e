# Dense flows: a 24 m x 16 m concourse with four pillars and 40 people walking between its six
# entrances (a station hall at rush hour; test scene 2 has 31 in an open 14 m x 14 m centre). Routes drawn
# once (Python random, seed 2026, redrawn where a route would graze a pillar) and written out,
# so the file is the scenario.
name: dense_concourse_40
description: 24 m x 16 m hall, 4 pillars, 40 people between 6 entrances
bounds: [-12.5, -8.5, 12.5, 8.5]
walls:
  - points: [[-12, -8], [12, -8], [12, 8], [-12, 8]]
    closed: true
obstacles:
  - box: { center: [-5, -3], size: [0.8, 0.8] }
  - box: { center: [5, -3], size: [0.8, 0.8] }
  - box: { center: [-5, 3], size: [0.8, 0.8] }
  - box: { center: [5, 3], size: [0.8, 0.8] }
pedestrians:
  - { route: [[-11.2, -4.0], [11.3, -4.8]], mode: respawn }
  - { route: [[-11.2, 3.8], [-2.9, 7.4]], mode: respawn }
  - { route: [[3.5, -7.4], [11.2, 3.5]], mode: respawn }
  - { route: [[-3.8, 7.4], [-11.1, -4.1]], mode: respawn }
  - { route: [[3.4, -7.4], [11.1, 3.5]], mode: respawn }
  - { route: [[11.4, -4.0], [11.0, 3.7]], mode: respawn }
  - { route: [[-3.4, 7.4], [2.9, -7.4]], mode: respawn }
  - { route: [[2.6, -7.4], [-2.3, 7.4]], mode: respawn }
  - { route: [[11.2, -4.8], [3.8, -7.4]], mode: respawn }
  - { route: [[-2.3, 7.4], [11.2, 4.6]], mode: respawn }
  - { route: [[-3.2, 7.4], [11.2, 4.7]], mode: respawn }
  - { route: [[-3.0, 7.4], [11.3, 4.2]], mode: respawn }
  - { route: [[-11.0, 4.0], [-11.1, -3.6]], mode: respawn }
  - { route: [[11.1, 4.8], [3.7, -7.4]], mode: respawn }
  - { route: [[11.2, -3.0], [-2.9, 7.4]], mode: respawn }
  - { route: [[3.4, -7.4], [-2.4, 7.4]], mode: respawn }
  - { route: [[-11.0, 4.6], [-2.1, 7.4]], mode: respawn }
  - { route: [[11.3, 3.1], [-3.4, 7.4]], mode: respawn }
  - { route: [[11.2, 4.4], [-11.0, -4.5]], mode: respawn }
  - { route: [[11.0, 4.5], [11.2, -4.1]], mode: respawn }
  - { route: [[-11.4, -3.8], [3.9, -7.4]], mode: respawn }
  - { route: [[-2.7, 7.4], [11.3, -4.7]], mode: respawn }
  - { route: [[11.2, -3.1], [-2.3, 7.4]], mode: respawn }
  - { route: [[3.1, -7.4], [-11.2, 3.3]], mode: respawn }
  - { route: [[-3.4, 7.4], [2.8, -7.4]], mode: respawn }
  - { route: [[-11.1, 4.8], [2.6, -7.4]], mode: respawn }
  - { route: [[-11.2, -4.9], [3.7, -7.4]], mode: respawn }
  - { route: [[3.9, -7.4], [11.4, -4.9]], mode: respawn }
  - { route: [[11.3, 3.9], [11.4, -4.0]], mode: respawn }
  - { route: [[11.2, 3.3], [-2.8, 7.4]], mode: respawn }
  - { route: [[-11.2, 3.9], [11.1, 4.4]], mode: respawn }
  - { route: [[-3.9, 7.4], [11.3, 3.3]], mode: respawn }
  - { route: [[3.9, -7.4], [-3.9, 7.4]], mode: respawn }
  - { route: [[3.0, -7.4], [-11.1, 3.0]], mode: respawn }
  - { route: [[2.4, -7.4], [-2.2, 7.4]], mode: respawn }
  - { route: [[-11.1, 3.4], [2.5, -7.4]], mode: respawn }
  - { route: [[-2.3, 7.4], [11.2, 3.4]], mode: respawn }
  - { route: [[-11.2, 3.9], [11.2, -4.0]], mode: respawn }
  - { route: [[2.8, -7.4], [11.3, -3.3]], mode: respawn }
  - { route: [[3.9, -7.4], [-11.3, 3.3]], mode: respawn }
robot:
  starts: [[-10.5, 0, 0]]
  goals: [[10.5, 0.5]]

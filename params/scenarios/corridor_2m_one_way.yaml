# Overtaking and being overtaken in a narrow corridor: 2.2 m wide, everyone walking the robot's
# way. Two slow walkers ahead must be overtaken where there is barely room; faster people come
# up behind the robot.
name: corridor_2m_one_way
description: 2.2 m corridor, one-way flow with slow walkers, 6 people
bounds: [-13, -2, 13, 2]
walls:
  - points: [[-12, -1.1], [12, -1.1], [12, 1.1], [-12, 1.1]]
    closed: true
pedestrians:
  - { route: [[-6, -0.3], [11.5, -0.3]], mode: respawn, behaviour: slow }
  - { route: [[-4, 0.4], [11.5, 0.4]], mode: respawn, behaviour: slow }
  - { route: [[-11.5, 0.3], [11.5, 0.3]], mode: respawn, speed_mps: 1.6 }
  - { route: [[-11.5, -0.3], [11.5, -0.3]], mode: respawn, speed_mps: 1.5 }
  - { route: [[-11.5, 0.0], [11.5, 0.0]], mode: respawn }
  - { route: [[-11.5, 0.5], [11.5, 0.5]], mode: respawn }
robot:
  starts: [[-10.5, 0, 0]]
  goals: [[10.5, 0]]

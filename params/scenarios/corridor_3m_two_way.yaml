# Frontal approach and passing, overtaking and being overtaken: a 3.2 m corridor, 24 m long,
# with two-way foot traffic. People walk from end to end and start again (respawn), two lanes
# each way, keeping to the right as people do in a busy corridor: the robot meets the
# oncoming lanes head-on and catches up with the slower people of its own direction.
name: corridor_3m_two_way
description: 3.2 m corridor, two-way flow, 10 people
bounds: [-13, -2.5, 13, 2.5]
walls:
  - points: [[-12, -1.6], [12, -1.6], [12, 1.6], [-12, 1.6]]
    closed: true
pedestrians:
  # With the robot (west to east), on the south side.
  - { route: [[-11.5, -1.0], [11.5, -1.0]], mode: respawn }
  - { route: [[-11.5, -0.4], [11.5, -0.4]], mode: respawn }
  - { route: [[-11.5, -1.0], [11.5, -1.0]], mode: respawn, behaviour: slow }
  - { route: [[-11.5, -0.5], [11.5, -0.5]], mode: respawn }
  - { route: [[-11.5, -0.8], [11.5, -0.8]], mode: respawn }
  # Against it, on the north side.
  - { route: [[11.5, 1.0], [-11.5, 1.0]], mode: respawn }
  - { route: [[11.5, 0.4], [-11.5, 0.4]], mode: respawn }
  - { route: [[11.5, 0.8], [-11.5, 0.8]], mode: respawn }
  - { route: [[11.5, 0.3], [-11.5, 0.3]], mode: respawn }
  - { route: [[11.5, 1.0], [-11.5, 1.0]], mode: respawn }
robot:
  starts: [[-10.5, -0.2, 0]]
  goals: [[10.5, -0.2]]

# A queue: seven people standing in line along the north wall of a 4 m corridor, towards a
# counter at the east end (one-point routes: standing); the robot passes
# along the queue while people leave the counter past it.
name: queue
description: 4 m corridor, a queue of 7 along one wall, 3 walkers
bounds: [-11, -3, 11, 3]
walls:
  - points: [[-10, -2], [10, -2], [10, 2], [-10, 2]]
    closed: true
obstacles:
  # The counter.
  - box: { center: [9.4, 1.2], size: [1.2, 1.6] }
pedestrians:
  - { route: [[7.6, 1.2]] }
  - { route: [[6.9, 1.1]] }
  - { route: [[6.2, 1.25]] }
  - { route: [[5.5, 1.15]] }
  - { route: [[4.8, 1.2]] }
  - { route: [[4.1, 1.1]] }
  - { route: [[3.4, 1.2]] }
  # Leaving the counter, westwards past the queue and the robot.
  - { route: [[8.2, -0.2], [-9.5, -0.2]], mode: respawn }
  - { route: [[8.2, -1.2], [-9.5, -1.2]], mode: respawn }
  - { route: [[-9.5, -1.0], [8.0, -1.0]], mode: respawn }
robot:
  starts: [[-8.5, -0.3, 0]]
  goals: [[8.5, -0.6]]

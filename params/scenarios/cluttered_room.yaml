# A cluttered room (a canteen): three tables and six chairs, as the lidar plane sees them: their
# legs (tables 1.2 m x 0.7 m, chairs 0.42 m square). The simulator is 2D: contacts too are with
# the legs only, so a gap between a table's legs that a real robot could not pass under its top
# counts as free here; the chairs' legs are too close for the robot's 0.7 m width.
name: cluttered_room
description: 12 m x 9 m room, 3 tables and 6 chairs (legs only), 6 people
bounds: [-6.5, -5, 6.5, 5]
walls:
  - points: [[-6, -4.5], [6, -4.5], [6, 4.5], [-6, 4.5]]
    closed: true
obstacles:
  - box: { center: [-3.075, 1.175], size: [0.05, 0.05] }
  - box: { center: [-3.075, 1.825], size: [0.05, 0.05] }
  - box: { center: [-1.925, 1.175], size: [0.05, 0.05] }
  - box: { center: [-1.925, 1.825], size: [0.05, 0.05] }
  - box: { center: [-2.990, 1.960], size: [0.04, 0.04] }
  - box: { center: [-2.990, 2.340], size: [0.04, 0.04] }
  - box: { center: [-2.610, 1.960], size: [0.04, 0.04] }
  - box: { center: [-2.610, 2.340], size: [0.04, 0.04] }
  - box: { center: [-2.390, 0.660], size: [0.04, 0.04] }
  - box: { center: [-2.390, 1.040], size: [0.04, 0.04] }
  - box: { center: [-2.010, 0.660], size: [0.04, 0.04] }
  - box: { center: [-2.010, 1.040], size: [0.04, 0.04] }
  - box: { center: [-0.075, -1.825], size: [0.05, 0.05] }
  - box: { center: [-0.075, -1.175], size: [0.05, 0.05] }
  - box: { center: [1.075, -1.825], size: [0.05, 0.05] }
  - box: { center: [1.075, -1.175], size: [0.05, 0.05] }
  - box: { center: [0.010, -1.040], size: [0.04, 0.04] }
  - box: { center: [0.010, -0.660], size: [0.04, 0.04] }
  - box: { center: [0.390, -1.040], size: [0.04, 0.04] }
  - box: { center: [0.390, -0.660], size: [0.04, 0.04] }
  - box: { center: [0.610, -2.340], size: [0.04, 0.04] }
  - box: { center: [0.610, -1.960], size: [0.04, 0.04] }
  - box: { center: [0.990, -2.340], size: [0.04, 0.04] }
  - box: { center: [0.990, -1.960], size: [0.04, 0.04] }
  - box: { center: [2.425, 1.675], size: [0.05, 0.05] }
  - box: { center: [2.425, 2.325], size: [0.05, 0.05] }
  - box: { center: [3.575, 1.675], size: [0.05, 0.05] }
  - box: { center: [3.575, 2.325], size: [0.05, 0.05] }
  - box: { center: [2.510, 2.460], size: [0.04, 0.04] }
  - box: { center: [2.510, 2.840], size: [0.04, 0.04] }
  - box: { center: [2.890, 2.460], size: [0.04, 0.04] }
  - box: { center: [2.890, 2.840], size: [0.04, 0.04] }
  - box: { center: [3.110, 1.160], size: [0.04, 0.04] }
  - box: { center: [3.110, 1.540], size: [0.04, 0.04] }
  - box: { center: [3.490, 1.160], size: [0.04, 0.04] }
  - box: { center: [3.490, 1.540], size: [0.04, 0.04] }
pedestrians:
  - route: [[-5, -3.5], [-1, -0.2], [2.0, 0.0], [5, -3.5]]
  - route: [[5, 3.8], [1.2, 3.8], [1.2, 0.3], [-5, 0.2]]
  - route: [[-4.5, 3.5], [-4.5, -3.5]]
  - route: [[4.8, -3.5], [4.8, 3.5]]
  - route: [[-1.2, -3.8], [-1.2, 3.8]]
  - { route: [[-3.6, 2.4]] }
robot:
  starts: [[-5.2, -1.5, 0]]
  goals: [[5.2, 0.5]]

# Training world (paper, Sec. IV): two corridors crossing at a junction, 17 pedestrians
# walking back and forth between the corridor ends (social force). The robot starts at one of
# the four ends, facing the junction; the goal is one of the other three.
# Corridors: 24 m long, 3.6 m wide, crossing at the origin. Start-to-goal: 21 m (straight
# through, or 10.5 m + 10.5 m with a turn at the junction).
name: training
description: two 3.6 m corridors crossing at a junction, 17 pedestrians
bounds: [-12.5, -12.5, 12.5, 12.5]
walls:
  # The outline of the plus-shaped floor, end walls included.
  - points: [[-12, -1.8], [-1.8, -1.8], [-1.8, -12], [1.8, -12], [1.8, -1.8], [12, -1.8],
             [12, 1.8], [1.8, 1.8], [1.8, 12], [-1.8, 12], [-1.8, 1.8], [-12, 1.8]]
    closed: true
pedestrians:
  # West <-> east, five lanes.
  - route: [[-11.2, -1.1], [11.2, -1.1]]
  - route: [[11.2, -0.4], [-11.2, -0.4]]
  - route: [[-11.2, 0.3], [11.2, 0.3]]
  - route: [[11.2, 1.0], [-11.2, 1.0]]
  - route: [[-11.2, 0.0], [11.2, 0.0]]
  # South <-> north, four lanes.
  - route: [[-1.0, -11.2], [-1.0, 11.2]]
  - route: [[-0.3, 11.2], [-0.3, -11.2]]
  - route: [[0.4, -11.2], [0.4, 11.2]]
  - route: [[1.0, 11.2], [1.0, -11.2]]
  # Turning at the junction, one per pair of neighbouring arms and direction.
  - route: [[-11.2, 0.8], [-0.8, 0.8], [-0.8, 11.2]]
  - route: [[0.8, 11.2], [0.8, 0.8], [11.2, 0.8]]
  - route: [[11.2, -0.8], [0.8, -0.8], [0.8, -11.2]]
  - route: [[-0.8, -11.2], [-0.8, -0.8], [-11.2, -0.8]]
  - route: [[-11.2, -1.3], [-1.3, -1.3], [-1.3, -11.2]]
  - route: [[1.3, -11.2], [1.3, -1.3], [11.2, -1.3]]
  - route: [[11.2, 1.3], [1.3, 1.3], [1.3, 11.2]]
  - route: [[-1.3, 11.2], [-1.3, 1.3], [-11.2, 1.3]]
robot:
  # West, east, south, north ends, facing the junction.
  starts: [[-10.5, 0, 0], [10.5, 0, 3.141592653589793], [0, -10.5, 1.5707963267948966],
           [0, 10.5, -1.5707963267948966]]
  goals: [[-10.5, 0], [10.5, 0], [0, -10.5], [0, 10.5]]
  # Excludes the start's own end.
  min_start_goal_distance_m: 5.0

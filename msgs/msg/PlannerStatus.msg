# Outcome of one planning cycle of st_planner, published on /st_planner/status after every
# replan attempt.

# Why the planner replanned (values of `replan_reason`).
uint8 NEW_WEIGHTS=0          # new weights arrived on /st_planner/weights
uint8 PREDICTED_COLLISION=1  # fresh perception shows the current plan will collide
uint8 NEW_GOAL=2             # a new goal or global path arrived
uint8 TRACKING_ERROR=3       # the robot left the plan by more than the tracking threshold
uint8 PERIODIC=4             # the plan is older than the replan period
uint8 PLAN_EXHAUSTED=5       # the current plan's end is near and the goal is not reached
uint8 STALLED=6              # the robot stood still while its plan asked it to move: backing out

std_msgs/Header header   # stamp: when the cycle started
bool success             # true if a trajectory was found and published
uint8 replan_reason      # one of the constants above
string message           # human-readable detail, e.g. the failure cause
uint32 iterations        # optimiser iterations used (1)
float64 solve_time_s     # s, optimiser wall time (diagnostic only: cores never read clocks)
float64 j_control        # J_u, integral of squared jerk, m^2/s^5 (unweighted)
float64 j_time           # T, total duration, s (unweighted)
float64 j_feasibility    # J_f, velocity/acceleration penalty (unweighted)
float64 j_yaw_rate       # J_yawrate, yaw-rate penalty (unweighted)
float64 j_static         # J_s, static-obstacle clearance penalty (unweighted)
float64 j_dynamic        # J_h, pedestrian clearance penalty (unweighted)
float64 total            # the weighted objective J_u + w_T T + w_f J_f + ... the optimiser minimised

# Outcome of one planning cycle of st_planner, published on /st_planner/status after every
# replan attempt, on every hold, and at least once per status period.

# Why the planner replanned (values of `replan_reason`).
uint8 NEW_WEIGHTS=0          # new weights arrived on /st_planner/weights
uint8 PREDICTED_COLLISION=1  # fresh perception shows the current plan will collide
uint8 NEW_GOAL=2             # a new goal or global path arrived
uint8 TRACKING_ERROR=3       # the robot left the plan by more than the tracking threshold
uint8 PERIODIC=4             # the plan is older than the replan period
uint8 PLAN_EXHAUSTED=5       # the current plan's end is near and the goal is not reached
uint8 STALLED=6              # the robot stood still while its plan asked it to move: backing out

# Where the plan in force came from (values of `plan_source`).
uint8 PLAN_NONE=0            # no goal, or no plan could be made yet
uint8 PLAN_UNCHANGED=1       # no replan this cycle: the current plan stands
uint8 PLAN_OPTIMISED=2       # a fresh optimised plan
uint8 PLAN_KEPT_PREVIOUS=3   # the replan failed; the previous plan is collision-free and kept
uint8 PLAN_BRAKING=4         # the replan failed (or the node holds the robot): braking

# Where the weights in force came from (values of `weights_source`).
uint8 WEIGHTS_DEFAULT=0          # none received yet: planner.default_weights
uint8 WEIGHTS_POLICY=1           # the weight policy's
uint8 WEIGHTS_FIXED=2            # fixed weights a user or an evaluation publishes
uint8 WEIGHTS_POLICY_FALLBACK=3  # the policy said it cannot speak: planner.default_weights
uint8 WEIGHTS_TIMEOUT=4          # none for weights_timeout_s: planner.default_weights

# Why the node holds the robot instead of planning (values of `hold`).
uint8 HOLD_NONE=0                # planning
uint8 HOLD_ODOM=1                # odometry missing or stale
uint8 HOLD_COSTMAP=2             # the local costmap missing or stale
uint8 HOLD_PEOPLE=3              # people missing or stale
uint8 HOLD_GOAL_UNAVAILABLE=4    # a new goal cannot be transformed into the planning frame
uint8 HOLD_CANCELLED=5           # an empty /plan cancelled navigation

std_msgs/Header header   # stamp: when the cycle started
bool success             # true if a trajectory was found and published
uint8 replan_reason      # one of the reason constants above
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
uint8 plan_source        # one of the PLAN_* constants
uint8 hold               # one of the HOLD_* constants
uint8 weights_source     # one of the WEIGHTS_* constants
float64 w_time           # the weights in force this cycle (1)
float64 w_feasibility
float64 w_yaw_rate
float64 w_static
float64 w_dynamic
uint32 consecutive_failures  # failed replans in a row (1)

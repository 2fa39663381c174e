# The five objective weights the weight policy chose for the spatial-temporal planner
# (paper eq. 6: J = J_u + w_T T + w_f J_f + w_yawrate J_yawrate + w_s J_s + w_h J_h).
# Published on /st_planner/weights at 1 Hz. Weights are dimensionless multipliers of the
# planner's base cost scales.

# Where the weights came from (values of `source`).
uint8 POLICY=0    # output of the learned policy
uint8 FALLBACK=1  # the policy cannot speak (no model, stale observation, failed inference): the
                  # planner uses its own default_weights; the weight fields are NaN (none given)
uint8 FIXED=2     # set by a user or an evaluation run (fixed-weight baselines)

std_msgs/Header header   # stamp: when the observation the weights answer was taken
float64 w_time           # w_T, on the total duration T (1)
float64 w_feasibility    # w_f, on velocity/acceleration limit violations (1)
float64 w_yaw_rate       # w_yawrate, on yaw-rate limit violations (1)
float64 w_static         # w_s, on static-obstacle clearance (1)
float64 w_dynamic        # w_h, on pedestrian clearance (1)
uint8 source             # one of POLICY, FALLBACK, FIXED
string reason            # why this source, e.g. "maps are 2.5 s old" (empty for POLICY)

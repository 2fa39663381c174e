# The metrics of one simulated episode (the paper's and the standard social ones), carried by
# the END event of /sim/events.

bool complete                   # the robot reached the goal within the time limit
float64 time_s                  # s, from start to goal (or to the end)
float64 distance_m              # m, path length of base_link
bool collided                   # at least one active collision
uint64 active_collisions        # contact samples while faster than v_safe (the paper's TCC part)
uint64 contact_samples          # all contact samples, slow ones included
uint64 person_contact_samples
uint64 static_contact_samples
float64 min_person_distance_m   # m, smallest footprint-to-body distance (negative: overlap; inf: none)
uint64 intimate_intrusions      # times a person came within the intimate distance
uint64 personal_intrusions      # times a person came within the personal distance
float64 intimate_time_s         # s with someone within the intimate distance
float64 personal_time_s         # s with someone within the personal distance
uint64 invalid_commands         # commands that held NaN or infinity
float64 straight_line_m         # m, start to goal in a straight line (path efficiency = this / distance_m)
float64 stopped_time_s          # s slower than the stopped speed
float64 longest_stop_near_people_s  # s, the longest stop with someone within the freeze radius
bool froze                      # that stop lasted the freeze time or more
float64 min_ttc_s               # s, smallest time to collision with a person (0: contact; inf: none)
float64 rms_jerk_mps3           # m/s^3, RMS jerk along the heading
float64 turning_rad             # rad, integral of |yaw rate|
float64 min_turning_rad         # rad, from the start heading to the goal's bearing

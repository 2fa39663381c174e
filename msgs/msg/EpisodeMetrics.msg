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

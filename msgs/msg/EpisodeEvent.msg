# An event of a simulated episode, published by the headless simulator on /sim/events.

# Kinds of event (values of `kind`).
uint8 START=0         # the episode began; value: the robot's start-to-goal distance, m
uint8 GOAL_REACHED=1  # the robot reached the goal; value: time since START, s
uint8 COLLISION=2     # an active collision (contact while speed > threshold); value: speed, m/s
uint8 TIMEOUT=3       # the time limit passed without reaching the goal; value: the limit, s
uint8 END=4           # the episode ended (after any of the above); value: episode time, s

std_msgs/Header header   # stamp: simulation time of the event
uint32 episode           # episode number, counting from 0 per simulator run
uint8 kind               # one of the constants above
float64 value            # meaning depends on kind (see the constants)
string detail            # free text for people, e.g. which pedestrian was hit
uint64 seed              # the episode's seed
geometry_msgs/Pose start # the robot's start pose (map frame)
geometry_msgs/Point goal # the goal (map frame)
EpisodeMetrics metrics   # the episode's metrics so far (final in END)

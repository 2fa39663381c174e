# A planned trajectory as consecutive polynomial pieces, published by st_planner on
# /st_planner/trajectory. Piece i starts when pieces 0..i-1 have ended: its start time is
# start_time + sum of earlier durations. Position, velocity and acceleration at any time in
# [start_time, start_time + sum of durations] follow from the coefficients and their
# derivatives; outside that interval the trajectory is undefined (trackers hold the end).
# Positions are in header.frame_id (normally odom), m.

std_msgs/Header header                # stamp: when the plan was made; frame of the positions
builtin_interfaces/Time start_time    # ROS time at which piece 0's local time is 0
swan_msgs/PolyPiece[] pieces          # in time order; empty means "no plan: stop"

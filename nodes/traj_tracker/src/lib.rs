//! Trajectory-tracking MPC (clarabel) for the car-like robot and the safety stop.

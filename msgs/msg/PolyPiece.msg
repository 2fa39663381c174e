# One piece of a 2D polynomial trajectory: x(t) and y(t) quintics in the piece's local time
# t in [0, duration].
#   x(t) = coefficients[0] + coefficients[1] t + ... + coefficients[5] t^5
#   y(t) = coefficients[6] + coefficients[7] t + ... + coefficients[11] t^5
# Coefficient k of a row has unit m/s^k (so [0] and [6] are positions in m, [1] and [7]
# velocities in m/s, [2] and [8] half accelerations in m/s^2, ...). Positions are in the
# frame of the enclosing PolyTrajectory's header.

float64 duration          # s, > 0
float64[12] coefficients  # x row then y row, ascending powers of t (units above)

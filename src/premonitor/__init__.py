"""premonitor: predictive runtime monitoring of vehicle models.

Grid Bayesian estimation of the unmeasured control input, sound set-valued
reachability (Taylor models) precomputed into a table, and a monitor that turns
both into an upper bound on the probability of hitting an obstacle 2, 4 and 6 s
ahead.  Method: Chou, Yoon and Sankaranarayanan, IROS 2020.

Frames (the one place they are defined)
---------------------------------------
World frame: local ENU, ``x`` east and ``y`` north in metres, time in seconds.
Velocities ``vx``, ``vy`` are east and north components in m/s.  A positive turn
rate is counter-clockwise (a left turn), in rad/s.  Headings ``psi`` are measured
from the +x (east) axis, counter-clockwise positive.  Body frame (reach sets and
the forward model): origin at the measured position, +x along the measured
velocity at the prediction time.  NED sources map as ``(x_enu, y_enu) =
(y_ned, x_ned)``, which flips the sign of turn rates.
"""

__version__ = "0.1.0"

"""Noise-aware and mode-weighted table lookup (compiled kernels).

Measurement error (docs/table.md, "Measurement noise"): the true position is
within ``r = k sigma_p`` (Euclidean) of the measured one and the true velocity
within ``a = k sigma_v`` of the measured one.

* Position error: the models are translation invariant, so the future
  positions for all true positions are the table's set moved by every offset in
  the error disc; a set meets an obstacle ``O`` for some offset iff it meets
  ``O`` grown by the disc.  Obstacles are grown by the square of half width
  ``max(r - position_box, 0)`` (the table's own body-frame box already covers
  ``position_box``; a disc lies in a square), :func:`grow_obstacles`.
* Velocity error up to the table's ``velocity_error`` ``A`` is inside the
  stored sets (fixed-wing tables).  Beyond it, the true heading is within
  ``delta = asin(a / v)`` of the measured one and the true speed within
  ``v +- a``: the sets of every speed cell reaching ``[v - a + A, v + a - A]``
  are joined, and the rotation by any angle up to ``delta`` about the measured
  position is covered by growing each obstacle by ``2 rho sin(delta / 2)``,
  ``rho`` the obstacle's largest distance from that position (a point at
  distance ``rho`` moves at most that far under such a rotation).

Mode weighting (fixed-wing tables with a manoeuvre mode): a grid point's piece
0 is its steady set, piece 1 contains the steady and the manoeuvre set, and the
bound is ``sum_k w_k ((1 - q) [piece 0 meets] + q [piece 1 meets])``.
"""

from __future__ import annotations

import math

from premonitor.table.kernels import grow_obstacles, step_unions  # noqa: F401  (the kernels live there)


def heading_error(velocity_error: float, speed: float) -> float | None:
    """Largest heading error (rad) of a velocity measured within ``velocity_error`` of the truth; None if any."""
    if not velocity_error < speed:
        return None
    return math.asin(velocity_error / speed)

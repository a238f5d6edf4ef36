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

import numpy as np
from numba import njit

from premonitor.table.kernels import TIE4, body_obstacles, boxes_apart, pair_meets


@njit(cache=True, nogil=True)
def grow_obstacles(world, x0, y0, grow, rotation_sine):
    """Obstacles ``world (O, Vo, 2)`` grown by squares: ``(O, Vo + 4, 2)`` CCW convex polygons.

    Obstacle ``o`` is grown by the square of half width
    ``grow + 2 rho_o rotation_sine``, ``rho_o`` the largest distance of the
    position-grown obstacle from ``(x0, y0)`` (``rotation_sine = sin(delta / 2)``;
    0 for no rotation).  The result is the convex hull of every vertex moved to
    the four corners (Andrew's monotone chain), padded by repeating its last
    vertex, then moved outward by a relative 1e-12 about its vertex mean; the half width is padded
    for the rounding of the moved vertices.
    """
    n_o, n_w = world.shape[0], world.shape[1]
    n_out = n_w + 4
    out = np.empty((n_o, n_out, 2))
    pts = np.empty((4 * n_w, 2))
    hull = np.empty((8 * n_w + 2, 2))
    used = 3
    for o in range(n_o):
        rho = 0.0
        big = 0.0
        for w in range(n_w):
            rho = max(rho, math.hypot(world[o, w, 0] - x0, world[o, w, 1] - y0))
            big = max(big, abs(world[o, w, 0]), abs(world[o, w, 1]))
        g = grow + 2.0 * (rho + grow * math.sqrt(2.0)) * rotation_sine
        # relative pad for this sum, absolute pad for rounding the moved vertices at this magnitude
        g = g * (1.0 + 1e-12) + 16.0 * 2.220446049250313e-16 * (big + g) + 1e-300
        m = 0
        for w in range(n_w):
            for sx in (-1.0, 1.0):
                for sy in (-1.0, 1.0):
                    pts[m, 0] = world[o, w, 0] + sx * g
                    pts[m, 1] = world[o, w, 1] + sy * g
                    m += 1
        order = np.arange(m)                       # insertion sort by (x, y): m is small
        for a in range(1, m):
            i = order[a]
            b = a - 1
            while b >= 0 and (pts[order[b], 0] > pts[i, 0] or
                              (pts[order[b], 0] == pts[i, 0] and pts[order[b], 1] > pts[i, 1])):
                order[b + 1] = order[b]
                b -= 1
            order[b + 1] = i
        size = 0
        for pass_ in range(2):
            start = size
            for j in range(m):
                i = order[j] if pass_ == 0 else order[m - 1 - j]
                while size - start >= 2:
                    ax = hull[size - 1, 0] - hull[size - 2, 0]
                    ay = hull[size - 1, 1] - hull[size - 2, 1]
                    bx = pts[i, 0] - hull[size - 2, 0]
                    by = pts[i, 1] - hull[size - 2, 1]
                    if ax * by - ay * bx <= 0.0:
                        size -= 1
                    else:
                        break
                hull[size, 0] = pts[i, 0]
                hull[size, 1] = pts[i, 1]
                size += 1
            size -= 1                       # last point of each chain starts the other
        count = min(size, n_out)
        cx = 0.0
        cy = 0.0
        for v in range(count):
            cx += hull[v, 0]
            cy += hull[v, 1]
        cx /= count
        cy /= count
        used = max(used, count)
        for v in range(n_out):
            src = v if v < count else count - 1
            out[o, v, 0] = cx + (hull[src, 0] - cx) * (1.0 + 1e-12)
            out[o, v, 1] = cy + (hull[src, 1] - cy) * (1.0 + 1e-12)
    return out[:, :used]                   # repeated trailing vertices beyond every hull's count dropped


@njit(cache=True, nogil=True)
def step_unions(bbox, scale, nscale, steps, per_step, p_count):
    """Per cell, step and piece: the union box of the grid points' sets and the largest tolerance scales.

    Rows are ``(step, k, piece)``; returns ``(S, N, P, 4)``, ``(S, N, P)`` x 2.
    """
    n_s = bbox.shape[0]
    ubox = np.empty((n_s, steps, p_count, 4))
    us = np.zeros((n_s, steps, p_count))
    un = np.zeros((n_s, steps, p_count))
    for c in range(n_s):
        for step in range(steps):
            for piece in range(p_count):
                ubox[c, step, piece, 0] = ubox[c, step, piece, 1] = np.inf
                ubox[c, step, piece, 2] = ubox[c, step, piece, 3] = -np.inf
            for r in range(step * per_step, (step + 1) * per_step):
                piece = r % p_count
                ubox[c, step, piece, 0] = min(ubox[c, step, piece, 0], bbox[c, r, 0])
                ubox[c, step, piece, 1] = min(ubox[c, step, piece, 1], bbox[c, r, 1])
                ubox[c, step, piece, 2] = max(ubox[c, step, piece, 2], bbox[c, r, 2])
                ubox[c, step, piece, 3] = max(ubox[c, step, piece, 3], bbox[c, r, 3])
                us[c, step, piece] = max(us[c, step, piece], scale[c, r])
                un[c, step, piece] = max(un[c, step, piece], nscale[c, r])
    return ubox, us, un


@njit(cache=True, nogil=True)
def cell_range_bounds(verts, normals, offsets, bbox, scale, nscale, ubox, uscale, unscale, c0, c1, k_count,
                      p_count, world, x0, y0, c, s, piece_weights, additive, nested, horizon_steps, at, within):
    """Collision bounds over the sets of speed cells ``c0..c1`` (inclusive), joined.

    Arrays are the predictor's per-cell kernel arrays ``(S, R, ...)`` with rows
    ``(step, k, piece)``.  A (grid point, piece) meets an obstacle at a step if the
    set of *any* cell in the range does.  ``additive``: the bound adds
    ``piece_weights[k, p]`` for every meeting piece (mode weighting); otherwise
    pieces are one set (their union) weighted by ``piece_weights[k, 0]``.  ``nested`` (with
    ``additive``): each piece contains the one before (fixed-wing tables), so a piece is skipped
    when a larger one is apart from the obstacle.
    """
    ob, on, oo, ob_bbox, ob_scale, ob_nscale = body_obstacles(world, x0, y0, c, s)
    n_h = horizon_steps.shape[0]
    n_o = ob.shape[0]
    last = horizon_steps.max()
    at[:, :] = 0.0
    within[:, :] = 0.0
    groups = p_count if additive else 1
    # near[step, o, g]: obstacle o not apart from the union box of group g's sets (over the cells) at the step
    near = np.zeros((last, n_o, groups), dtype=np.bool_)
    box = np.empty((1, 4))
    for step in range(last):
        for g in range(groups):
            p_lo = g if additive else 0
            p_hi = g + 1 if additive else p_count
            box[0, 0] = box[0, 1] = np.inf
            box[0, 2] = box[0, 3] = -np.inf
            us = 0.0
            un = 0.0
            for cell in range(c0, c1 + 1):
                for piece in range(p_lo, p_hi):
                    box[0, 0] = min(box[0, 0], ubox[cell, step, piece, 0])
                    box[0, 1] = min(box[0, 1], ubox[cell, step, piece, 1])
                    box[0, 2] = max(box[0, 2], ubox[cell, step, piece, 2])
                    box[0, 3] = max(box[0, 3], ubox[cell, step, piece, 3])
                    us = max(us, uscale[cell, step, piece])
                    un = max(un, unscale[cell, step, piece])
            for o in range(n_o):
                tol = TIE4 * max(us, ob_scale[o]) * max(un, ob_nscale[o])
                near[step, o, g] = not boxes_apart(box, 0, ob_bbox, o, tol)
    first = np.empty(groups, dtype=np.int64)
    for k in range(k_count):
        for o in range(n_o):
            first[:] = -1
            for step in range(last):
                any_near = False
                for g in range(groups):
                    any_near = any_near or near[step, o, g]
                if not any_near:
                    continue
                is_horizon = False
                for hi in range(n_h):
                    if horizon_steps[hi] == step + 1:
                        is_horizon = True
                outer_apart = False
                for g_index in range(groups):
                    # nested pieces (piece 1 holds piece 0): test the outer one first; if it is apart, so is
                    # the inner one (a subset), which is then skipped
                    g = groups - 1 - g_index if nested else g_index
                    if first[g] >= 0 and not is_horizon:
                        continue
                    if nested and g < groups - 1 and outer_apart:
                        continue
                    meets = False
                    if not near[step, o, g]:
                        if nested and g == groups - 1:
                            outer_apart = True
                        continue
                    p_lo = g if additive else 0
                    p_hi = g + 1 if additive else p_count
                    for cell in range(c0, c1 + 1):
                        for piece in range(p_lo, p_hi):
                            r = (step * k_count + k) * p_count + piece
                            tol = TIE4 * max(scale[cell, r], ob_scale[o]) * max(nscale[cell, r], ob_nscale[o])
                            if not boxes_apart(bbox[cell], r, ob_bbox, o, tol) and \
                                    pair_meets(verts[cell], normals[cell], offsets[cell], bbox[cell], r,
                                               ob, on, oo, o, tol):
                                meets = True
                                break
                        if meets:
                            break
                    if nested and g == groups - 1 and not meets:
                        outer_apart = True
                    if meets:
                        if first[g] < 0:
                            first[g] = step
                        for hi in range(n_h):
                            if horizon_steps[hi] == step + 1:
                                at[hi, o] += piece_weights[k, g]
            for g in range(groups):
                if first[g] >= 0:
                    for hi in range(n_h):
                        if horizon_steps[hi] > first[g]:
                            within[hi, o] += piece_weights[k, g]


def heading_error(velocity_error: float, speed: float) -> float | None:
    """Largest heading error (rad) of a velocity measured within ``velocity_error`` of the truth; None if any."""
    if not velocity_error < speed:
        return None
    return math.asin(velocity_error / speed)

"""Compiled (numba) inner loop of the reach-table intersection test.

A stored reach set is the convex polygon ``P`` *and* the position part ``B``
of the state's interval hull: both contain every reachable position, so the
set ``S = P & B`` does too.  A set and an obstacle ``O`` are declared apart
only on a separation certificate, each sound on its own:

* ``O`` beyond an edge half-plane of ``P`` (the half-plane test of
  :func:`premonitor.geometry.tests.meet_by_half_planes`),
* ``O`` outside the box ``box = B & bbox(P)`` (the prefilter),
* ``P`` or the corners of ``box`` beyond an edge of ``O``.

With ``B`` ignored this is exactly the SAT test of ``P`` and ``O``; with it,
sets are tighter at long horizons, where the polygon is looser than the hull.

Before that exact test, :func:`lookup_bounds` gives *quick answers* from shapes
derived once per table (:func:`set_witnesses`, :func:`set_inner_polygons`,
:func:`set_supports`, packed by :func:`set_lanes`): "meets" where the obstacle
meets a rectangle, or its vertex mean lies in a polygon, stored inside the set
(by a margin: a common point, so no certificate could hold), "apart" where the
obstacle lies beyond a stored support value in a fixed direction (a sound
certificate).  First of all, per obstacle and step, the lookup grids
(:func:`set_grids`) decide whole runs of grid points at once: bit masks of the
grid points whose set contains a grid cell ("meets" for an obstacle point in it)
and of those whose polygon may touch it ("apart" for the others under the
obstacle's box).  They are checked against exact rational arithmetic in
``tests/test_kernel_certificates.py``.
Ties use :func:`premonitor.geometry.tests.tie_tolerance`.  :func:`lookup_bounds` is
the one lookup kernel (:func:`batch_bounds`: the same without lookup grids, the former arguments): V vehicles (a single monitor is a batch of one), speed-cell
ranges, obstacles grown for measurement noise, mode pieces, both questions.  Loops stop at the
first certificate and skip pairs already known to meet.  Obstacles are moved
into the body frame here, once per obstacle.  The cross-check against the numpy version is in
``tests/test_table.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TIE4 = 256.0 * np.finfo(float).eps


@njit(cache=True, nogil=True)
def body_obstacles(world, x0, y0, c, s):
    """Rotate/translate obstacles ``world (O, Vo, 2)`` into the body frame, with half planes and scales."""
    n_o, n_w = world.shape[0], world.shape[1]
    ob = np.empty((n_o, n_w, 2))
    on = np.empty((n_o, n_w, 2))
    oo = np.empty((n_o, n_w))
    bbox = np.empty((n_o, 4))
    scale = np.empty(n_o)
    nscale = np.empty(n_o)
    body_obstacles_into(world, x0, y0, c, s, ob, on, oo, bbox, scale, nscale)
    return ob, on, oo, bbox, scale, nscale


@njit(cache=True, nogil=True)
def body_obstacles_into(world, x0, y0, c, s, ob, on, oo, bbox, scale, nscale):
    """:func:`body_obstacles` into given arrays (first ``Vo`` vertices of ``ob, on, oo``; no allocation)."""
    n_o, n_w = world.shape[0], world.shape[1]
    for o in range(n_o):
        for w in range(n_w):
            dx = world[o, w, 0] - x0
            dy = world[o, w, 1] - y0
            ob[o, w, 0] = c * dx + s * dy
            ob[o, w, 1] = -s * dx + c * dy
        bbox[o, 0] = bbox[o, 1] = np.inf
        bbox[o, 2] = bbox[o, 3] = -np.inf
        scale[o] = 0.0
        nscale[o] = 0.0
        for w in range(n_w):
            nxt = (w + 1) % n_w
            ex = ob[o, nxt, 0] - ob[o, w, 0]
            ey = ob[o, nxt, 1] - ob[o, w, 1]
            on[o, w, 0] = ey
            on[o, w, 1] = -ex
            oo[o, w] = ey * ob[o, w, 0] - ex * ob[o, w, 1]
            bbox[o, 0] = min(bbox[o, 0], ob[o, w, 0])
            bbox[o, 1] = min(bbox[o, 1], ob[o, w, 1])
            bbox[o, 2] = max(bbox[o, 2], ob[o, w, 0])
            bbox[o, 3] = max(bbox[o, 3], ob[o, w, 1])
            scale[o] = max(scale[o], abs(ob[o, w, 0]), abs(ob[o, w, 1]))
            nscale[o] = max(nscale[o], abs(ey), abs(ex))
        scale[o] += 1.0
        nscale[o] += 1.0


@njit(cache=True, nogil=True, inline="always")
def vertex_mean(points, n):
    """The mean ``(x, y)`` of the first ``n`` rows of ``points`` (summed in row order)."""
    cx = 0.0
    cy = 0.0
    for i in range(n):
        cx += points[i, 0]
        cy += points[i, 1]
    return cx / n, cy / n


@njit(cache=True, nogil=True, inline="always")
def boxes_apart(bbox, r, ob_bbox, o, tol):
    """Obstacle ``o`` outside the box of set ``r`` by more than ``tol`` (the cheap certificate)."""
    return (bbox[r, 0] > ob_bbox[o, 2] + tol or ob_bbox[o, 0] > bbox[r, 2] + tol or
            bbox[r, 1] > ob_bbox[o, 3] + tol or ob_bbox[o, 1] > bbox[r, 3] + tol)


@njit(cache=True, nogil=True, inline="always")
def edge_count(normals, r):
    """Edges of set ``r``: they stop at the first zero normal (the kernel arrays are compacted)."""
    n_v = normals.shape[1]
    for i in range(n_v):
        if normals[r, i, 0] == 0.0 and normals[r, i, 1] == 0.0:
            return i
    return n_v


@njit(cache=True, nogil=True)
def edge_counts(normals):
    """``(R,)`` :func:`edge_count` of every set of ``normals (R, V, 2)``."""
    out = np.empty(normals.shape[0], dtype=np.int64)
    for r in range(normals.shape[0]):
        out[r] = edge_count(normals, r)
    return out


@njit(cache=True, nogil=True)
def pair_meets(verts, normals, offsets, bbox, r, ob, on, oo, o, tol):
    """True unless a polygon or box-corner certificate (module docstring) holds for set ``r`` and obstacle ``o``.

    Called only for pairs whose boxes are not apart (:func:`boxes_apart`).  (:func:`meets_rows` of one pair.)
    """
    edges = np.zeros((1, r + 1), dtype=np.int64)
    edges[0, r] = edge_count(normals, r)
    one = np.zeros(1, dtype=np.int64)
    out = np.zeros(1, dtype=np.bool_)
    meets_rows(verts.reshape((1,) + verts.shape), normals.reshape((1,) + normals.shape),
               offsets.reshape((1,) + offsets.shape), bbox.reshape((1,) + bbox.shape), edges, one,
               np.full(1, r, dtype=np.int64), np.full(1, tol), one, 1, ob, on, oo, o, out)
    return out[0]


@njit(cache=True, nogil=True, inline="always")
def meets_rows(verts, normals, offsets, bbox, edges, cells, rows, tols, groups, n, ob, on, oo, o, out):
    """The exact test (:func:`pair_meets`) of the sets ``(cells[j], rows[j])``, ``j < n``, and obstacle ``o``.

    Arrays ``(S, R, ...)`` of all speed cells, ``edges (S, R)`` their edge counts
    (:func:`edge_counts`); ``out[j]`` is True unless a certificate holds.  The
    polygon's vertices after its ``max(n_e, 1)`` first are repeats of earlier
    ones (compacted arrays), so the vertex minima stop there: the same values.
    One call for many pairs, with the test written inline: a call per pair
    costs more than most pairs' test.  Inlined where it is called (``inline="always"``:
    the same operations on the same values, so the same answers): a compiled call
    with these fifteen array arguments cost :func:`lookup_bounds` about a fifth of
    its time on a dense fleet (``benchmarks/bench_kernel_grid.py --baseline``).
    ``groups[j]`` (ascending runs): once a
    pair of a group meets, the group's later pairs are not tested (``out`` False:
    only "any pair of the group meets" is asked).
    """
    n_w = ob.shape[1]
    met = -1
    for j in range(n):
        if groups[j] == met:
            out[j] = False
            continue
        c = cells[j]
        r = rows[j]
        tol = tols[j]
        n_e = edges[c, r]
        n_v = max(n_e, 1)
        x_lo, y_lo, x_hi, y_hi = bbox[c, r, 0], bbox[c, r, 1], bbox[c, r, 2], bbox[c, r, 3]
        # a point of the obstacle (its vertex mean): inside the box and the polygon means the pair meets
        # (an error here can only say "meets", which keeps the bound an upper bound); otherwise the edge it
        # lies farthest beyond is the likeliest separating edge, so the edge scan starts there
        cx, cy = vertex_mean(ob[o], n_w)
        # the edge the point lies farthest beyond (distance over the normal's 1-norm), the likeliest to separate
        start = -1
        farthest = 0.0
        for i in range(n_e):
            nx = normals[c, r, i, 0]
            ny = normals[c, r, i, 1]
            beyond = nx * cx + ny * cy - offsets[c, r, i]
            if beyond > 0.0:
                beyond /= abs(nx) + abs(ny)
                if start < 0 or beyond > farthest:
                    start = i
                    farthest = beyond
        if start < 0 and x_lo <= cx <= x_hi and y_lo <= cy <= y_hi:
            out[j] = True
            met = groups[j]
            continue
        answer = -1                 # -1 undecided, 0 apart (a certificate), 1 meets
        if start < 0:
            start = 0
        elif n_e > 0:
            # the likeliest separating edge first; then cheap witnesses of a common point (a vertex of one
            # inside the other, and inside the box): where one holds no certificate can (each certificate
            # is a strict inequality beyond the tolerance that the witness contradicts up to rounding), so
            # the answer is the one the full scan below would give, sooner
            nx = normals[c, r, start, 0]
            ny = normals[c, r, start, 1]
            lowest = np.inf
            for w in range(n_w):
                lowest = min(lowest, nx * ob[o, w, 0] + ny * ob[o, w, 1])
            if lowest > offsets[c, r, start] + tol:
                answer = 0
            for w in range(n_w):
                if answer >= 0:
                    break
                px = ob[o, w, 0]
                py = ob[o, w, 1]
                if x_lo <= px <= x_hi and y_lo <= py <= y_hi:
                    inside = True
                    for i in range(n_e):
                        if normals[c, r, i, 0] * px + normals[c, r, i, 1] * py > offsets[c, r, i]:
                            inside = False
                            break
                    if inside:
                        answer = 1
            for q in range(n_v):
                if answer >= 0:
                    break
                px = verts[c, r, q, 0]
                py = verts[c, r, q, 1]
                if x_lo <= px <= x_hi and y_lo <= py <= y_hi:
                    inside = True
                    for w in range(n_w):
                        if on[o, w, 0] * px + on[o, w, 1] * py > oo[o, w]:
                            inside = False
                            break
                    if inside:
                        answer = 1
        if answer >= 0:
            out[j] = answer == 1
            if answer == 1:
                met = groups[j]
            continue
        # the certificates: the polygon's edges (from the likeliest), then the obstacle's edges against the
        # box's corners and the polygon's vertices
        for step in range(n_e):
            i = start + step
            if i >= n_e:
                i -= n_e
            nx = normals[c, r, i, 0]
            ny = normals[c, r, i, 1]
            lowest = np.inf
            for w in range(n_w):
                lowest = min(lowest, nx * ob[o, w, 0] + ny * ob[o, w, 1])
            if lowest > offsets[c, r, i] + tol:
                answer = 0
                break
        if answer < 0:
            for w in range(n_w):
                nx = on[o, w, 0]
                ny = on[o, w, 1]
                limit = oo[o, w] + tol
                corner = min(nx * x_lo + ny * y_lo, nx * x_hi + ny * y_lo, nx * x_lo + ny * y_hi, nx * x_hi + ny * y_hi)
                if corner > limit:
                    answer = 0
                    break
                lowest = np.inf
                for q in range(n_v):
                    lowest = min(lowest, nx * verts[c, r, q, 0] + ny * verts[c, r, q, 1])
                if lowest > limit:
                    answer = 0
                    break
        out[j] = answer != 0
        if out[j]:
            met = groups[j]


@njit(cache=True, nogil=True)
def table_hits(verts, normals, offsets, bbox, scale, nscale, rows, k_count, p_count, world, x0, y0, c, s, out):
    """Fill ``out[step, k, o]`` (bool, zeroed) for the first ``rows`` sets.

    Sets are rows ``(step, k, piece)`` of ``verts (R, V, 2)`` with normals,
    offsets ``(R, V)``, boxes ``(R, 4)`` (xmin, ymin, xmax, ymax; the polygon's
    bounding box intersected with the hull) and tolerance scales ``(R,)``.
    ``world (O, Vo, 2)`` are the obstacles in the world frame; the body frame
    has origin ``(x0, y0)`` and heading with cosine ``c`` and sine ``s``.
    """
    ob, on, oo, ob_bbox, ob_scale, ob_nscale = body_obstacles(world, x0, y0, c, s)
    for r in range(rows):
        step = r // (k_count * p_count)
        k = (r // p_count) % k_count
        for o in range(ob.shape[0]):
            if out[step, k, o]:
                continue
            tol = TIE4 * max(scale[r], ob_scale[o]) * max(nscale[r], ob_nscale[o])
            if not boxes_apart(bbox, r, ob_bbox, o, tol) and pair_meets(verts, normals, offsets, bbox, r,
                                                                          ob, on, oo, o, tol):
                out[step, k, o] = True


@njit(cache=True, nogil=True)
def weighted_bounds(hits, weights, horizon_steps, at, within):
    """Sum ``weights (K,)`` over grid points whose sets meet each obstacle.

    ``hits (N, K, O)``; fills ``at (H, O)`` (set at step ``horizon_steps[h]``) and
    ``within (H, O)`` (a set at any step up to it).
    """
    n_k = hits.shape[1]
    n_o = hits.shape[2]
    for hi in range(horizon_steps.shape[0]):
        n = horizon_steps[hi]
        for o in range(n_o):
            total_at = 0.0
            total_within = 0.0
            for k in range(n_k):
                if hits[n - 1, k, o]:
                    total_at += weights[k]
                for step in range(n):
                    if hits[step, k, o]:
                        total_within += weights[k]
                        break
            at[hi, o] = total_at
            within[hi, o] = total_within


@njit(cache=True, nogil=True)
def prepare_sets(verts, count, hull_low, hull_high, use_hull):
    """Kernel arrays of compacted sets ``verts (R, V, 2)`` with ``count (R,)`` distinct vertices.

    Edge ``i`` runs from vertex ``i`` to ``i + 1`` (the last distinct one back to
    the first); normals after the last distinct edge are zero.  Boxes are the
    polygon's bounding box, intersected with ``hull_low/high (R, 2)`` when
    ``use_hull``.  Returns normals, offsets, boxes and the two tolerance scales
    (``max |coordinate| + 1`` over vertices and box, ``max |normal component| + 1``).
    """
    n_r, n_v = verts.shape[0], verts.shape[1]
    normals = np.zeros((n_r, n_v, 2))
    offsets = np.zeros((n_r, n_v))
    bbox = np.empty((n_r, 4))
    scale = np.empty(n_r)
    nscale = np.empty(n_r)
    for r in range(n_r):
        n = count[r]
        xmin = ymin = np.inf
        xmax = ymax = -np.inf
        big = 0.0
        nbig = 0.0
        for i in range(n_v):
            x = verts[r, i, 0]
            y = verts[r, i, 1]
            xmin = min(xmin, x)
            xmax = max(xmax, x)
            ymin = min(ymin, y)
            ymax = max(ymax, y)
            big = max(big, abs(x), abs(y))
            if i < n:
                j = i + 1 if i + 1 < n else 0
                nx = verts[r, j, 1] - y
                ny = -(verts[r, j, 0] - x)
                normals[r, i, 0] = nx
                normals[r, i, 1] = ny
                offsets[r, i] = nx * x + ny * y
                nbig = max(nbig, abs(nx), abs(ny))
        if use_hull:
            xmin = max(xmin, hull_low[r, 0])
            ymin = max(ymin, hull_low[r, 1])
            xmax = min(xmax, hull_high[r, 0])
            ymax = min(ymax, hull_high[r, 1])
        bbox[r, 0] = xmin
        bbox[r, 1] = ymin
        bbox[r, 2] = xmax
        bbox[r, 3] = ymax
        scale[r] = max(big, abs(xmin), abs(ymin), abs(xmax), abs(ymax)) + 1.0
        nscale[r] = nbig + 1.0
    return normals, offsets, bbox, scale, nscale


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
        cx, cy = vertex_mean(hull, count)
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


GRID_SIZE = 32
"""The lookup grids (:func:`set_grids`) take as many cells as this many per side at every step would (sized by
step: :func:`premonitor.table.predictor.grid_sizes`; fewer where the table is large)."""
GRID_PAD = 0.02
"""Each grid cell is classified dilated by this fraction of its width (a lookup's rounding is far below)."""
GRID_TOUCH_CELLS = 64
"""At most this many grid cells under an obstacle's box are read for the "apart" answer, else it is not used."""


def set_grids(verts, edges, bbox, scale, steps: int, k_count: int, p_count: int, size):
    """:func:`set_grids_into` new arrays: ``(frame, grid)``, masks uint32 for at most 32 grid points, else uint64.

    ``size``: cells per side, one for every step or ``(steps,)`` per step (finer grids for the large sets of the
    long horizons).  The grids of all steps and pieces lie one after the other in ``grid (S, M, 2)``.
    """
    dtype = np.uint32 if k_count <= 32 else np.uint64
    sizes = np.broadcast_to(np.asarray(size, dtype=np.int64), (steps,)).copy()
    offsets = np.zeros((steps, p_count), dtype=np.int64)
    offsets.reshape(-1)[1:] = np.cumsum(np.repeat(sizes * sizes, p_count))[:-1]
    total = int(np.sum(sizes * sizes)) * p_count
    grid = np.zeros((verts.shape[0], max(total, 1), 2), dtype=dtype)
    return set_grids_into(verts, edges, bbox, scale, steps, k_count, p_count, sizes, offsets, grid), grid


@njit(cache=True, nogil=True)
def set_grids_into(verts, edges, bbox, scale, steps, k_count, p_count, sizes, offsets, grid):
    """Per cell, step and piece: a ``size x size`` grid over the sets' polygons, two masks of grid points per grid cell.

    Fills ``grid (S, M, 2)`` (zeros; unsigned integers of at least ``k_count``
    bits): masks ``(in, touch)`` (bit ``k``: grid point ``k``); the grid of step
    ``n`` and piece ``p`` has ``size = sizes[n]`` cells per side, cell ``(j, i)``
    (row ``y``, column ``x``) at ``offsets[n, p] + j size + i``; returns
    ``frame (S, N, P, 9)`` (origin ``x0, y0``, cell widths ``wx, wy``, the
    largest obstacle coordinate scale for which a lookup holds, ``1 / wx``,
    ``1 / wy``, the offset and the size; ``wx = 0``: no grid).
    Grid cell ``(j, i)`` is ``[x0 + i wx, x0 + (i + 1) wx] x [y0 + j wy, ...]``,
    classified dilated by :data:`GRID_PAD` widths on every side:

    * ``in``: the grid points whose set ``P_k & box_k`` (polygon ``verts``, box
      ``bbox``) contains the dilated cell, inside every edge's half plane and the
      box by a margin of ``1e-9 x`` the step's coordinate scale;
    * ``touch``: the grid points whose polygon ``P_k`` may meet the dilated cell
      (its band of rows clipped by the polygon's edges, widened by the margin).

    The grid spans the polygons' vertex boxes plus a tenth of a cell, so every
    polygon lies inside it.  Rows ``(step, k, piece)`` of ``verts (S, R, V, 2)``,
    ``edges (S, R)`` (:func:`edge_counts`), ``bbox (S, R, 4)``, ``scale (S, R)``.
    A step whose sets span less than ``1e-6 x`` their scale, or more than 64 grid
    points, gets no grid.  Checked against exact arithmetic in
    ``tests/test_kernel_certificates.py``.
    """
    n_s = verts.shape[0]
    frame = np.zeros((n_s, steps, p_count, 9))
    eps = 2.220446049250313e-16
    if k_count > 64 or k_count > 8 * grid.itemsize:
        return frame
    for c in range(n_s):
        for step in range(steps):
            size = sizes[step]
            for piece in range(p_count):
                off = offsets[step, piece]
                frame[c, step, piece, 7] = off
                frame[c, step, piece, 8] = size
                x_lo = y_lo = np.inf
                x_hi = y_hi = -np.inf
                big = 0.0
                for k in range(k_count):
                    r = (step * k_count + k) * p_count + piece
                    for q in range(max(edges[c, r], 1)):
                        x_lo = min(x_lo, verts[c, r, q, 0])
                        x_hi = max(x_hi, verts[c, r, q, 0])
                        y_lo = min(y_lo, verts[c, r, q, 1])
                        y_hi = max(y_hi, verts[c, r, q, 1])
                    big = max(big, scale[c, r])
                wx = (x_hi - x_lo) / (size - 0.2)
                wy = (y_hi - y_lo) / (size - 0.2)
                if not (wx >= 1e-6 * big and wy >= 1e-6 * big and wx < np.inf and wy < np.inf):
                    continue
                x0 = x_lo - 0.1 * wx
                y0 = y_lo - 0.1 * wy
                margin = 1e-9 * big
                frame[c, step, piece, 0] = x0
                frame[c, step, piece, 1] = y0
                frame[c, step, piece, 2] = wx
                frame[c, step, piece, 3] = wy
                # a lookup's point is in its cell dilated by 0.01 widths, and common points keep a margin, for
                # obstacle coordinates up to this scale (:func:`lookup_bounds`, step 0)
                frame[c, step, piece, 4] = min(1e5 * big, 1e-3 * min(wx, wy) / eps)
                frame[c, step, piece, 5] = 1.0 / wx
                frame[c, step, piece, 6] = 1.0 / wy
                for k in range(k_count):
                    bit = grid.dtype.type(1) << grid.dtype.type(k)
                    r = (step * k_count + k) * p_count + piece
                    n_e = edges[c, r]
                    n_v = max(n_e, 1)
                    b_x_lo, b_y_lo, b_x_hi, b_y_hi = bbox[c, r, 0], bbox[c, r, 1], bbox[c, r, 2], bbox[c, r, 3]
                    for j in range(size):
                        band_lo = y0 + (j - GRID_PAD) * wy
                        band_hi = y0 + (j + 1 + GRID_PAD) * wy
                        # touch: the polygon's x extent in the band (its edges clipped to the band), widened
                        t_lo = np.inf
                        t_hi = -np.inf
                        for e in range(n_v):
                            f = e + 1 if e + 1 < n_v else 0
                            ax, ay = verts[c, r, e, 0], verts[c, r, e, 1]
                            bx, by = verts[c, r, f, 0], verts[c, r, f, 1]
                            if (ay < band_lo - margin and by < band_lo - margin) or \
                                    (ay > band_hi + margin and by > band_hi + margin):
                                continue
                            if ay == by:
                                t_lo = min(t_lo, ax, bx)
                                t_hi = max(t_hi, ax, bx)
                                continue
                            ta = (band_lo - ay) / (by - ay)
                            tb = (band_hi - ay) / (by - ay)
                            s0 = max(0.0, min(ta, tb))
                            s1 = min(1.0, max(ta, tb))
                            if s0 > s1:               # (rounding only: the segment is within the margin)
                                s0, s1 = 0.0, 1.0
                            for s_ in (s0, s1):
                                x = ax + s_ * (bx - ax)
                                t_lo = min(t_lo, x)
                                t_hi = max(t_hi, x)
                        if t_lo <= t_hi:
                            i_lo = math.floor(max((t_lo - margin - x0) / wx - GRID_PAD, -1.0))
                            i_hi = math.floor(min((t_hi + margin - x0) / wx + GRID_PAD, float(size)))
                            for i in range(max(i_lo, 0), min(i_hi, size - 1) + 1):
                                grid[c, off + j * size + i, 1] |= bit
                        # in: the x range where the band lies inside every edge and the box by the margin
                        if n_e < 3 or band_lo < b_y_lo + margin or band_hi > b_y_hi - margin:
                            continue
                        x_in_lo = b_x_lo + margin
                        x_in_hi = b_x_hi - margin
                        for e in range(n_e):
                            f = e + 1 if e + 1 < n_e else 0
                            ax, ay = verts[c, r, e, 0], verts[c, r, e, 1]
                            nx = verts[c, r, f, 1] - ay
                            ny = -(verts[c, r, f, 0] - ax)
                            # nx x + ny y <= nx ax + ny ay - margin (|nx| + |ny|) for y in the band
                            rhs = nx * ax + ny * ay - margin * (abs(nx) + abs(ny)) - max(ny * band_lo, ny * band_hi)
                            if nx > 0.0:
                                x_in_hi = min(x_in_hi, rhs / nx)
                            elif nx < 0.0:
                                x_in_lo = max(x_in_lo, rhs / nx)
                            elif rhs < 0.0:
                                x_in_hi = -np.inf
                        if not x_in_lo < x_in_hi:
                            continue
                        i_lo = math.ceil(max((x_in_lo - x0) / wx + GRID_PAD, -1.0))
                        i_hi = math.floor(min((x_in_hi - x0) / wx - 1.0 - GRID_PAD, float(size)))
                        for i in range(max(i_lo, 0), min(i_hi, size - 1) + 1):
                            grid[c, off + j * size + i, 0] |= bit
    return frame

def support_directions(count: int = 16) -> np.ndarray:
    """``(D, 2)`` unit directions of the stored support values: ``count`` even angles, the axes left out.

    The axis directions are left out because the set's box (the box certificate)
    already holds their support values.
    """
    angles = np.arange(count) * (2.0 * np.pi / count)
    keep = (np.arange(count) * 4) % count != 0
    return np.ascontiguousarray(np.stack([np.cos(angles[keep]), np.sin(angles[keep])], axis=1))


@njit(cache=True, nogil=True)
def set_supports(verts, bbox, directions):
    """``(R, D)`` upper bounds of the support values of the sets ``verts (R, V, 2)`` & ``bbox (R, 4)``.

    Support of set ``r`` in direction ``d``: ``max over the set of d . x``, at most
    the smaller of the polygon's (its vertices) and the box's (its corners), so
    the set lies in the half plane ``d . x <= support[r, d]``: the products are
    padded by 8 ULP of the largest coordinate (their rounding is at most 3) and
    the sum rounded up (tested exactly in ``tests/test_kernel_certificates.py``).
    """
    n_r, n_v = verts.shape[0], verts.shape[1]
    n_d = directions.shape[0]
    out = np.empty((n_r, n_d))
    for r in range(n_r):
        big = max(abs(bbox[r, 0]), abs(bbox[r, 1]), abs(bbox[r, 2]), abs(bbox[r, 3]))
        for i in range(n_v):
            big = max(big, abs(verts[r, i, 0]), abs(verts[r, i, 1]))
        pad = 8.0 * 2.220446049250313e-16 * big    # fl(dx x + dy y) is within 3 ULP of |x| + |y| <= 2 big
        for d in range(n_d):
            dx = directions[d, 0]
            dy = directions[d, 1]
            poly = -np.inf
            for i in range(n_v):
                poly = max(poly, dx * verts[r, i, 0] + dy * verts[r, i, 1])
            box = max(dx * bbox[r, 0], dx * bbox[r, 2]) + max(dy * bbox[r, 1], dy * bbox[r, 3])
            out[r, d] = np.nextafter(min(poly, box) + pad, np.inf)
    return out


def polygon_directions(count: int = 16) -> np.ndarray:
    """``(count, 2)`` unit directions at even angles from +x, the axis components exactly 0 and +-1."""
    angles = np.arange(count) * (2.0 * np.pi / count)
    out = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    out[np.abs(out) < 1e-12] = 0.0
    out[np.abs(np.abs(out) - 1.0) < 1e-12] = np.sign(out[np.abs(np.abs(out) - 1.0) < 1e-12])
    return np.ascontiguousarray(out)


@njit(cache=True, nogil=True)
def set_inner_polygons(verts, edges, bbox, scale, directions, support):
    """``(R, D)`` offsets ``g`` of a polygon ``{x: d . x <= g[d] for all d}`` inside each set, or ``-inf``.

    ``support (R, D)`` is :func:`set_supports` of the same sets in the same ``directions``.

    The polygon is the set's outer polygon in the ``directions`` (its support
    values, :func:`set_supports`, intersected with its box by clipping), shrunk
    about the set's vertex mean ``c`` by the largest factor that keeps every
    vertex inside every edge of the set (cross products from the set's own
    vertices), times ``1 - 1e-6``; offsets then lowered by ``1e-9 x`` the set's
    coordinate scale.  Shrinking about ``c`` maps each half plane to a half plane,
    so the stored offsets describe the shrunk polygon exactly, and the margins are
    far beyond the rounding of the clipping (``c`` must lie ``1e-6 x`` the scale
    inside every edge, else no polygon: ``-inf``).  An obstacle point inside it
    is inside the set: the kernel's second "meets" witness.
    """
    n_r = verts.shape[0]
    n_d = directions.shape[0]
    out = np.full((n_r, n_d), -np.inf)
    poly = np.empty((n_d + 8, 2))
    clipped = np.empty((n_d + 8, 2))
    for r in range(n_r):
        n_e = edges[r]
        if n_e < 3:
            continue
        cx, cy = vertex_mean(verts[r], n_e)
        big = scale[r]
        ok = True
        for i in range(n_e):
            j = i + 1 if i + 1 < n_e else 0
            ex = verts[r, j, 0] - verts[r, i, 0]
            ey = verts[r, j, 1] - verts[r, i, 1]
            length = math.hypot(ex, ey)
            if length > 0.0 and (ex * (cy - verts[r, i, 1]) - ey * (cx - verts[r, i, 0])) / length < 1e-6 * big:
                ok = False
        if not ok or not (bbox[r, 0] < cx < bbox[r, 2] and bbox[r, 1] < cy < bbox[r, 3]):
            continue
        # the outer polygon: the box clipped by every direction's half plane (Sutherland-Hodgman, convex)
        poly[0, 0], poly[0, 1] = bbox[r, 0], bbox[r, 1]
        poly[1, 0], poly[1, 1] = bbox[r, 2], bbox[r, 1]
        poly[2, 0], poly[2, 1] = bbox[r, 2], bbox[r, 3]
        poly[3, 0], poly[3, 1] = bbox[r, 0], bbox[r, 3]
        n_p = 4
        for d in range(n_d):
            dx = directions[d, 0]
            dy = directions[d, 1]
            h = support[r, d]
            m = 0
            for a in range(n_p):
                b = a + 1 if a + 1 < n_p else 0
                va = dx * poly[a, 0] + dy * poly[a, 1] - h
                vb = dx * poly[b, 0] + dy * poly[b, 1] - h
                if va <= 0.0:
                    clipped[m, 0], clipped[m, 1] = poly[a, 0], poly[a, 1]
                    m += 1
                if (va < 0.0 < vb) or (vb < 0.0 < va):
                    t = va / (va - vb)
                    clipped[m, 0] = poly[a, 0] + t * (poly[b, 0] - poly[a, 0])
                    clipped[m, 1] = poly[a, 1] + t * (poly[b, 1] - poly[a, 1])
                    m += 1
            n_p = m
            for a in range(n_p):
                poly[a, 0], poly[a, 1] = clipped[a, 0], clipped[a, 1]
            if n_p == 0:
                break
        if n_p < 3:
            continue
        # the largest shrink factor about c that keeps the clipped polygon's vertices inside every edge
        factor = 1.0
        for i in range(n_e):
            j = i + 1 if i + 1 < n_e else 0
            ex = verts[r, j, 0] - verts[r, i, 0]
            ey = verts[r, j, 1] - verts[r, i, 1]
            inside = ex * (cy - verts[r, i, 1]) - ey * (cx - verts[r, i, 0])
            for a in range(n_p):
                toward = ex * (poly[a, 1] - cy) - ey * (poly[a, 0] - cx)
                if toward < 0.0:
                    factor = min(factor, inside / -toward)
        factor *= 1.0 - 1e-6
        for d in range(n_d):
            centre = directions[d, 0] * cx + directions[d, 1] * cy
            out[r, d] = centre + factor * (support[r, d] - centre) - 1e-9 * big
    return out


WITNESS_ASPECTS = (0.25, 0.5, 1.0, 2.0, 4.0)
"""Width-over-height ratios tried for the inner rectangle of a set (:func:`set_witnesses`)."""


@njit(cache=True, nogil=True)
def set_witnesses(verts, edges, bbox, scale):
    """``(R, 4)`` an axis-aligned rectangle ``(cx, cy, half width, half height)`` inside each set, or ``-1`` widths.

    The set is the CCW polygon ``verts[r, :edges[r]]`` and the box ``bbox[r]``.
    Centres tried: the vertex mean and the box centre; for each, the largest
    rectangle of each aspect in :data:`WITNESS_ASPECTS` inside every edge's
    half plane (distances from the vertices themselves, cross products over the
    edge length) and inside the box; the largest area is kept, shrunk by a
    relative 1e-9 and by ``1e-9 x`` the set's coordinate scale, far beyond the
    rounding of the distances.  A set with fewer than 3 edges, or no centre
    strictly inside, gets ``-1`` (no witness).  An obstacle that meets the
    rectangle meets the set: the kernel's quick "meets" answer.
    """
    n_r = verts.shape[0]
    out = np.full((n_r, 4), -1.0)
    n_aspects = len(WITNESS_ASPECTS)
    dist = np.empty(verts.shape[1])
    ux = np.empty(verts.shape[1])
    uy = np.empty(verts.shape[1])
    for r in range(n_r):
        n_e = edges[r]
        if n_e < 3:
            continue
        best = 0.0
        for which in range(2):
            if which == 0:
                cx, cy = vertex_mean(verts[r], n_e)
            else:
                cx = 0.5 * (bbox[r, 0] + bbox[r, 2])
                cy = 0.5 * (bbox[r, 1] + bbox[r, 3])
            room_x = min(cx - bbox[r, 0], bbox[r, 2] - cx)
            room_y = min(cy - bbox[r, 1], bbox[r, 3] - cy)
            if not (room_x > 0.0 and room_y > 0.0):
                continue
            # per edge: distance of the centre inside the edge's line (CCW: interior on the left) and the unit
            # normal's components, from the vertices themselves
            inside = True
            for i in range(n_e):
                j = i + 1 if i + 1 < n_e else 0
                ex = verts[r, j, 0] - verts[r, i, 0]
                ey = verts[r, j, 1] - verts[r, i, 1]
                length = math.hypot(ex, ey)
                if length == 0.0:
                    dist[i] = np.inf
                    ux[i] = uy[i] = 0.0
                    continue
                dist[i] = (ex * (cy - verts[r, i, 1]) - ey * (cx - verts[r, i, 0])) / length
                ux[i] = abs(ey) / length
                uy[i] = abs(ex) / length
                if not dist[i] > 0.0:
                    inside = False
            if not inside:
                continue
            for a in range(n_aspects):
                t = WITNESS_ASPECTS[a]
                size = min(room_x / t, room_y)         # half height; half width t * size
                for i in range(n_e):
                    # the rectangle's reach across the line per unit size: t |u_x| + |u_y|
                    reach = t * ux[i] + uy[i]
                    if reach > 0.0:
                        size = min(size, dist[i] / reach)
                if size > 0.0 and t * size * size > best:
                    best = t * size * size
                    pad = 1e-9 * scale[r]
                    out[r, 0] = cx
                    out[r, 1] = cy
                    out[r, 2] = t * size * (1.0 - 1e-9) - pad
                    out[r, 3] = size * (1.0 - 1e-9) - pad
        if not (out[r, 2] > 0.0 and out[r, 3] > 0.0):
            out[r, 2] = out[r, 3] = -1.0
    return out


LANE_FIELDS = ("x_lo", "y_lo", "x_hi", "y_hi", "scale", "nscale", "inner_cx", "inner_cy", "inner_half_width",
               "inner_half_height")
"""Fields of :func:`set_lanes`, in order; the support values follow (field ``LANE_SUPPORT + d``), then the
inner polygon's offsets (field ``LANE_SUPPORT + D + d``, :func:`set_inner_polygons`)."""
LANE_SUPPORT = len(LANE_FIELDS)


def set_lanes(bbox, scale, nscale, inner, support, inner_polygon, steps: int, k_count: int,
              p_count: int) -> np.ndarray:
    """``(S, N, P, F, K)`` the kernel's per-set quick-answer fields, grid points last (contiguous).

    From arrays ``(S, R, ...)`` with rows ``(step, k, piece)``: the box, the two
    tolerance scales, the inner rectangle (:func:`set_witnesses`), the support
    values (:func:`set_supports`) and the inner polygon (:func:`set_inner_polygons`).
    """
    fields = np.concatenate([bbox, scale[..., None], nscale[..., None], inner, support, inner_polygon],
                            axis=-1)                                                                # (S, R, F)
    s, _, f = fields.shape
    fields = fields.reshape(s, steps, k_count, p_count, f)
    return np.ascontiguousarray(fields.transpose(0, 1, 3, 4, 2))


LAZY_SETS = 6
"""At most this many of a step's grid points asked about and left by the box certificate: their quick answers are
computed one by one (:func:`_quick_answer`), else side by side for all grid points (the same answers)."""


@njit(cache=True, nogil=True, inline="always")
def _quick_answer(lane, k, so, o_x_lo, o_y_lo, o_x_hi, o_y_hi, on, oo, o, n_w, lowest_support, centre_projection,
                  lane_polygon, tol):
    """Set ``k`` of ``lane`` against obstacle ``o``: 1 a witness holds (meets), 0 a support certificate (apart), -1 neither.

    The same tests, margins and order as the kernel's side-by-side loops over grid points.
    """
    margin = 1e-9 * max(lane[4, k], so)
    half_w = lane[8, k]
    half_h = lane[9, k]
    cx = lane[6, k]
    cy = lane[7, k]
    if ((half_w > 0.0) and (cx - half_w < o_x_hi - margin) and (cx + half_w > o_x_lo + margin) and
            (cy - half_h < o_y_hi - margin) and (cy + half_h > o_y_lo + margin)):
        inside = True
        for w in range(n_w):
            nx = on[o, w, 0]
            ny = on[o, w, 1]
            ax = abs(nx)
            ay = abs(ny)
            if not (nx * cx + ny * cy - half_w * ax - half_h * ay <= oo[o, w] - margin * (ax + ay)):
                inside = False
                break
        if inside:
            return 1
    inside = True
    for d in range(centre_projection.shape[1]):
        if not (centre_projection[o, d] <= lane[lane_polygon + d, k] - margin):
            inside = False
            break
    if inside:
        return 1
    for d in range(lowest_support.shape[1]):
        if lowest_support[o, d] > lane[LANE_SUPPORT + d, k] + tol:
            return 0
    return -1


def _de_bruijn_table() -> np.ndarray:
    """Index of the lowest set bit of a 64-bit word from its isolated bit times :data:`_DE_BRUIJN` (top 6 bits)."""
    table = np.zeros(64, dtype=np.int64)
    for i in range(64):
        table[(((1 << i) * 0x03F79D71B4CB0A89) % (1 << 64)) >> 58] = i
    assert sorted(table.tolist()) == list(range(64))
    return table


_DE_BRUIJN = np.uint64(0x03F79D71B4CB0A89)
_LOWEST_BIT = _de_bruijn_table()


@njit(cache=True, nogil=True, inline="always")
def _lowest_bit(x):
    """Index of the lowest set bit of the nonzero uint64 ``x``."""
    return _LOWEST_BIT[((x & (~x + np.uint64(1))) * _DE_BRUIJN) >> np.uint64(58)]


@njit(cache=True, nogil=True, inline="always")
def _bit_count(x):
    """Set bits of the uint64 ``x``."""
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return int((x * np.uint64(0x0101010101010101)) >> np.uint64(56))


@njit(cache=True, nogil=True, inline="always")
def _grid_masks(grid_frame, grid, lo, hi_cell, step, p_lo, p_hi, ob, o, n_w, cx, cy, ob_bbox, so):
    """Step 0 of :func:`lookup_bounds` for obstacle ``o`` and the sets of cells ``lo..hi_cell``, pieces ``p_lo..p_hi - 1``.

    Returns masks ``(meets, touch)`` of grid points: ``meets`` bit ``k``, a set of grid point ``k`` meets the
    obstacle (its grid's ``in`` mask at an obstacle vertex or the vertex mean ``(cx, cy)``);
    ``touch`` bit ``k`` clear: every one of those sets is apart from it (their grids' ``touch`` masks under the
    obstacle's box).
    """
    every = ~np.uint64(0)
    meets = np.uint64(0)
    touch = np.uint64(0)
    for cell in range(lo, hi_cell + 1):
        for piece in range(p_lo, p_hi):
            x0 = grid_frame[cell, step, piece, 0]
            y0 = grid_frame[cell, step, piece, 1]
            if not (grid_frame[cell, step, piece, 2] > 0.0 and so <= grid_frame[cell, step, piece, 4]):
                touch = every                       # no grid answer for this set: it may touch
                continue
            ix = grid_frame[cell, step, piece, 5]
            iy = grid_frame[cell, step, piece, 6]
            off = int(grid_frame[cell, step, piece, 7])
            size = int(grid_frame[cell, step, piece, 8])
            cells = grid[cell]
            for w in range(n_w + 1):               # the vertices and the vertex mean
                fx = ((cx if w == n_w else ob[o, w, 0]) - x0) * ix
                fy = ((cy if w == n_w else ob[o, w, 1]) - y0) * iy
                if 0.0 <= fx < size and 0.0 <= fy < size:
                    meets |= cells[off + int(fy) * size + int(fx), 0]
            if touch == every:
                continue                            # every grid point may touch already
            i0 = max(math.floor(max((ob_bbox[o, 0] - x0) * ix, -1.0)), 0)
            i1 = min(math.floor(min((ob_bbox[o, 2] - x0) * ix, float(size))), size - 1)
            j0 = max(math.floor(max((ob_bbox[o, 1] - y0) * iy, -1.0)), 0)
            j1 = min(math.floor(min((ob_bbox[o, 3] - y0) * iy, float(size))), size - 1)
            if i0 > i1 or j0 > j1:                 # the obstacle's box beyond the grid: apart from every polygon
                continue
            if (i1 - i0 + 1) * (j1 - j0 + 1) > GRID_TOUCH_CELLS:
                touch = every
                continue
            for j in range(j0, j1 + 1):
                for i in range(i0, i1 + 1):
                    touch |= cells[off + j * size + i, 1]
    return meets, touch


@njit(cache=True, nogil=True, inline="always")
def _swept_box(lanes, uscale, unscale, cell, s_lo, s_hi, p_lo, p_hi, k_count, box, scales):
    """The swept box of the lazy within steps: per grid point ``k``, ``box[:, k]`` the union (``x_lo, y_lo, x_hi,
    y_hi``) of the boxes of its sets at steps ``s_lo..s_hi`` of speed cell ``cell``, pieces ``p_lo..p_hi - 1``;
    ``scales`` the largest tolerance scales of those steps' sets (:func:`step_unions`).  A NaN box field leaves
    that side of the swept box unbounded, a NaN scale makes the scales NaN (no grid point is then put apart:
    :func:`_swept_mask`; the steps are scanned one by one)."""
    for k in range(k_count):
        box[0, k] = np.inf
        box[1, k] = np.inf
        box[2, k] = -np.inf
        box[3, k] = -np.inf
    us = 0.0
    un = 0.0
    for step in range(s_lo, s_hi + 1):
        for piece in range(p_lo, p_hi):
            lane = lanes[cell, step, piece]
            for k in range(k_count):
                if not lane[0, k] >= box[0, k]:
                    box[0, k] = lane[0, k] if lane[0, k] == lane[0, k] else -np.inf
                if not lane[1, k] >= box[1, k]:
                    box[1, k] = lane[1, k] if lane[1, k] == lane[1, k] else -np.inf
                if not lane[2, k] <= box[2, k]:
                    box[2, k] = lane[2, k] if lane[2, k] == lane[2, k] else np.inf
                if not lane[3, k] <= box[3, k]:
                    box[3, k] = lane[3, k] if lane[3, k] == lane[3, k] else np.inf
            a = uscale[cell, step, piece]
            b = unscale[cell, step, piece]
            us = max(us, a) if a == a and us == us else np.nan      # (a NaN stays)
            un = max(un, b) if b == b and un == un else np.nan
    scales[0] = us
    scales[1] = un


@njit(cache=True, nogil=True, inline="always")
def _swept_mask(box, scales, k_count, o_x_lo, o_y_lo, o_x_hi, o_y_hi, so, sno):
    """Mask of the grid points whose swept box (:func:`_swept_box`) is not apart from the obstacle's box by the
    tie tolerance of the largest scales: a grid point outside it has every set of those steps apart from the
    obstacle by the box certificate (each set's box lies inside the swept box and its tolerance is at most this
    one; ``fl(a + t)`` and ``fl(c a b)`` are monotone), so no test at those steps can find it meeting."""
    tol = TIE4 * max(scales[0], so) * max(scales[1], sno)
    if not (tol == tol and scales[0] == scales[0] and scales[1] == scales[1]):
        return ~np.uint64(0)
    x_hi = o_x_hi + tol
    y_hi = o_y_hi + tol
    mask = np.uint64(0)
    for k in range(k_count):
        inside = ((box[0, k] <= x_hi) & (o_x_lo <= box[2, k] + tol) & (box[1, k] <= y_hi) &
                  (o_y_lo <= box[3, k] + tol))
        mask |= np.uint64(inside) << np.uint64(k)
    return mask


@njit(cache=True, nogil=True)
def _swept_masks(swept_box, swept_scales, vehicle_box, vehicle_scales, lo, hi_cell, c_min, iv, groups, k_count,
                 o_x_lo, o_y_lo, o_x_hi, o_y_hi, so, sno, swept_mask):
    """``swept_mask[iv, g]``: :func:`_swept_mask` of run ``iv`` for each group (one speed cell: its swept boxes, else
    the vehicle's union over its cells)."""
    for g in range(groups):
        if hi_cell == lo:
            swept_mask[iv, g] = _swept_mask(swept_box[lo - c_min, iv, g], swept_scales[lo - c_min, iv, g], k_count,
                                            o_x_lo, o_y_lo, o_x_hi, o_y_hi, so, sno)
        else:
            swept_mask[iv, g] = _swept_mask(vehicle_box[iv, g], vehicle_scales[iv, g], k_count, o_x_lo, o_y_lo,
                                            o_x_hi, o_y_hi, so, sno)


@njit(cache=True, nogil=True)
def _vehicle_swept(lanes, uscale, unscale, lo, hi_cell, c_min, n_iv, iv_lo, iv_hi, groups, additive, p_count, k_count,
                   swept_ready, swept_box, swept_scales, vehicle_box, vehicle_scales):
    """:func:`lookup_bounds`' swept boxes for a vehicle's speed cells ``lo..hi_cell``: each cell's per run ``iv``
    and group formed on first use (``swept_ready``, rows from ``c_min``), and with more than one cell their union
    in ``vehicle_box``, ``vehicle_scales``."""
    for iv in range(n_iv):
        for cell in range(lo, hi_cell + 1):
            if not swept_ready[cell - c_min, iv]:
                swept_ready[cell - c_min, iv] = True
                for g in range(groups):
                    _swept_box(lanes, uscale, unscale, cell, iv_lo[iv], iv_hi[iv], g if additive else 0,
                               g + 1 if additive else p_count, k_count, swept_box[cell - c_min, iv, g],
                               swept_scales[cell - c_min, iv, g])
        if hi_cell > lo:
            for g in range(groups):
                for f in range(4):
                    for k in range(k_count):
                        vehicle_box[iv, g, f, k] = np.inf if f < 2 else -np.inf
                vehicle_scales[iv, g, 0] = 0.0
                vehicle_scales[iv, g, 1] = 0.0
                for cell in range(lo, hi_cell + 1):
                    for k in range(k_count):
                        b = swept_box[cell - c_min, iv, g]
                        if b[0, k] < vehicle_box[iv, g, 0, k]:
                            vehicle_box[iv, g, 0, k] = b[0, k]
                        if b[1, k] < vehicle_box[iv, g, 1, k]:
                            vehicle_box[iv, g, 1, k] = b[1, k]
                        if b[2, k] > vehicle_box[iv, g, 2, k]:
                            vehicle_box[iv, g, 2, k] = b[2, k]
                        if b[3, k] > vehicle_box[iv, g, 3, k]:
                            vehicle_box[iv, g, 3, k] = b[3, k]
                    for f in range(2):
                        cs_ = swept_scales[cell - c_min, iv, g, f]
                        vs_ = vehicle_scales[iv, g, f]
                        vehicle_scales[iv, g, f] = max(cs_, vs_) if cs_ == cs_ and vs_ == vs_ else np.nan


@njit(cache=True, nogil=True)
def _crossing_by_grid(grid_frame, grid, lo, hi_cell, ob, o, n_w, cx, cy, ob_bbox, so, near, first_mask, cross_lo,
                      cross_end, groups, additive, p_count, piece_weights, v, threshold, pending, proven, maybe,
                      met_by, within):
    """The time-to-violation interval of :func:`lookup_bounds` (lazy within steps) decided by the lookup grids alone.

    ``pending[g]``: the grid points first met at the exact step ``cross_end`` and not asked about at the steps
    ``cross_lo + 1 .. cross_end - 1`` between (those apart there by the swept boxes left out).  At each step
    between, in order, the grids' ``in`` masks give pending grid points that meet (``proven``), their ``touch``
    masks the others that may (``maybe``, kept for the later steps); the eager bound of the step lies between the
    sum over the grid points met by it with ``proven`` (``lower``) and with ``maybe`` too (``upper``): the same
    terms in the same order, some left out, and a float sum of terms ``>= 0`` in a fixed order never decreases
    when a term is added.  So ``upper < theta``: the step is below theta (its bound ``upper``, an upper bound);
    ``lower >= theta``: the step is the eager first step ``>= theta`` (bound ``upper``); returned.  Neither at a
    step: -1 (undecided: the caller scans the interval with every test).  Every step below: ``cross_end``."""
    for g in range(groups):
        proven[g] = np.uint64(0)
        maybe[g] = np.uint64(0)
    for step in range(cross_lo + 1, cross_end):
        for g in range(groups):
            open_ = pending[g] & ~proven[g]
            if open_ == np.uint64(0) or not near[step, o, g]:
                continue
            meets_mask, touch_mask = _grid_masks(grid_frame, grid, lo, hi_cell, step, g if additive else 0,
                                                 g + 1 if additive else p_count, ob, o, n_w, cx, cy, ob_bbox, so)
            proven[g] |= open_ & meets_mask
            maybe[g] |= open_ & ~meets_mask & touch_mask
        for g in range(groups):
            met_by[g] = proven[g] | maybe[g]
        upper = _met_sum_with(first_mask, step, groups, piece_weights, v, met_by)
        within[v, step, o] = upper
        if upper < threshold:
            continue
        for g in range(groups):
            met_by[g] = proven[g]
        lower = _met_sum_with(first_mask, step, groups, piece_weights, v, met_by)
        if lower >= threshold:
            return step
        return -1
    return cross_end


@njit(cache=True, nogil=True, inline="always")
def _met_sum_with(first_mask, upto, groups, piece_weights, v, met_by):
    """:func:`_met_sum` with the grid points ``met_by[g]`` (given, and overwritten) met too."""
    rest = np.uint64(0)
    for g in range(groups):
        for n in range(upto + 1):
            met_by[g] |= first_mask[n, g]
        rest |= met_by[g]
    acc = 0.0
    while rest != np.uint64(0):
        k = _lowest_bit(rest)
        bit = rest & (~rest + np.uint64(1))
        for g in range(groups):
            if met_by[g] & bit:
                acc += _weight(piece_weights, v, 0, k, g)
        rest &= rest - np.uint64(1)
    return acc


@njit(cache=True, nogil=True)
def _run_near(step_union, iv_lo, iv_hi, n_iv, groups, n_o, ob_bbox, ob_scale, ob_nscale, near, any_near, counters):
    """:func:`lookup_bounds`' ``near[step, o, g]`` at the steps of the runs between exact steps (lazy within steps):
    an obstacle apart from the union of a run's steps' union boxes (``step_union[step, g]``: box and the largest
    tolerance scales), with the largest tolerance, is apart from each of them (``fl(a + t)``, ``fl(c a b)``
    monotone; a NaN field: each step tested); else each step is tested as at the other steps."""
    for iv in range(n_iv):
        for g in range(groups):
            r_x_lo = r_y_lo = np.inf
            r_x_hi = r_y_hi = -np.inf
            rs = 0.0
            rn = 0.0
            bad = False
            for step in range(iv_lo[iv], iv_hi[iv] + 1):
                u = step_union[step, g]
                bad = bad or u[0] != u[0] or u[1] != u[1] or u[2] != u[2] or u[3] != u[3] or u[4] != u[4] or u[5] != u[5]
                r_x_lo = min(r_x_lo, u[0])
                r_y_lo = min(r_y_lo, u[1])
                r_x_hi = max(r_x_hi, u[2])
                r_y_hi = max(r_y_hi, u[3])
                rs = max(rs, u[4])
                rn = max(rn, u[5])
            for o in range(n_o):
                tol = TIE4 * max(rs, ob_scale[o]) * max(rn, ob_nscale[o])
                if not bad and (r_x_lo > ob_bbox[o, 2] + tol or ob_bbox[o, 0] > r_x_hi + tol or
                                r_y_lo > ob_bbox[o, 3] + tol or ob_bbox[o, 1] > r_y_hi + tol):
                    for step in range(iv_lo[iv], iv_hi[iv] + 1):
                        near[step, o, g] = False
                    continue
                for step in range(iv_lo[iv], iv_hi[iv] + 1):
                    u = step_union[step, g]
                    tol = TIE4 * max(u[4], ob_scale[o]) * max(u[5], ob_nscale[o])
                    apart = (u[0] > ob_bbox[o, 2] + tol or ob_bbox[o, 0] > u[2] + tol or
                             u[1] > ob_bbox[o, 3] + tol or ob_bbox[o, 1] > u[3] + tol)
                    near[step, o, g] = not apart
                    if not apart:
                        any_near[o] = True
                        counters[1] += 1


@njit(cache=True, nogil=True)
def nested_order(groups):
    """The order in which :func:`lookup_bounds` tests nested piece groups: the outermost (``groups - 1``) first, then
    the inner ones ``0..groups - 2`` by bisection (midpoints breadth first, the upper one of two): ``(3, 1, 0, 2)``
    for four.  With :func:`_nested_wanted`'s rule each grid point's answers are then found by bisection."""
    order = np.empty(groups, dtype=np.int64)
    queue = np.empty((groups + 1, 2), dtype=np.int64)
    order[0] = groups - 1
    n = 1
    head = 0
    tail = 0
    if groups > 1:
        queue[0, 0], queue[0, 1] = 0, groups - 2
        tail = 1
    while head < tail:
        a, b = queue[head, 0], queue[head, 1]
        head += 1
        mid = (a + b + 1) // 2
        order[n] = mid
        n += 1
        if a <= mid - 1:
            queue[tail, 0], queue[tail, 1] = a, mid - 1
            tail += 1
        if mid + 1 <= b:
            queue[tail, 0], queue[tail, 1] = mid + 1, b
            tail += 1
    return order


@njit(cache=True, nogil=True, inline="always")
def _nested_wanted(g, groups, at_step, within_step, unmet, every_point, decided):
    """Nested pieces, as masks of grid points (bit ``k``): those whose group ``g`` is tested at this step.

    A grid point is asked about group ``g2`` at an at-step, or at a within step while ``g2`` has not met
    (``unmet``); ``decided[g2]``: its group ``g2`` answer is known at this step (tested, or implied: a group that
    meets implies every outer one meets, one apart that every inner one is apart, the pieces nesting).  Group ``g``
    is tested where it is not decided and some asked, undecided group lies at or below it and some at or above:
    then either answer decides at least one asked group, and every asked group is decided when its own turn
    in :func:`nested_order` comes."""
    below = np.uint64(0)
    above = np.uint64(0)
    for g2 in range(groups):
        asked = every_point if at_step else (unmet[g2] if within_step else np.uint64(0))
        open_ = asked & ~decided[g2]
        if g2 <= g:
            below |= open_
        if g2 >= g:
            above |= open_
    return below & above & ~decided[g]


@njit(cache=True, nogil=True, inline="always")
def _nested_record(g, groups, wanted, hit_mask, unmet, decided):
    """Nested pieces, masks: group ``g`` tested on ``wanted`` (its meets in ``hit_mask[g]``); what that implies.

    Where it meets, every outer group meets (set in ``hit_mask`` and ``unmet`` as a test's meeting would be; the
    first meetings are read from ``unmet``, :func:`lookup_bounds`' ``first_mask``); where it is apart, every inner
    group is apart; all of them decided (``decided``)."""
    met = wanted & hit_mask[g]
    apart = wanted & ~met
    decided[g] |= wanted
    for g2 in range(g + 1, groups):
        new = met & ~decided[g2]
        decided[g2] |= met
        hit_mask[g2] |= new
        unmet[g2] &= ~new
    for g2 in range(g):
        decided[g2] |= apart


@njit(cache=True, nogil=True, inline="always")
def _nested_needed(k, g, groups, at_step, within_step, first, decided_k):
    """:func:`_nested_wanted` for grid point ``k`` alone (``first[k, g2] < 0``: not met; ``decided_k[k, g2]``)."""
    below = False
    above = False
    for g2 in range(groups):
        if decided_k[k, g2] or not (at_step or (within_step and first[k, g2] < 0)):
            continue
        below = below or g2 <= g
        above = above or g2 >= g
    return below and above and not decided_k[k, g]


@njit(cache=True, nogil=True, inline="always")
def _nested_record_one(k, g, groups, hit, first, decided_k, step):
    """:func:`_nested_record` for grid point ``k`` alone, its group ``g`` tested (``hit[k, g]``: it meets)."""
    decided_k[k, g] = True
    if hit[k, g]:
        for g2 in range(g + 1, groups):
            if not decided_k[k, g2]:
                decided_k[k, g2] = True
                hit[k, g2] = True
                if first[k, g2] < 0:
                    first[k, g2] = step
    else:
        for g2 in range(g):
            decided_k[k, g2] = True


@njit(cache=True, nogil=True, inline="always")
def _weight(piece_weights, v, row, k, g):
    """The posterior weight of vehicle ``v``'s grid point ``k``, piece group ``g``, in the weights' row block
    ``row`` (0, or ``step * K`` with per-step weights): every read of the weights."""
    return piece_weights[v, row + k, g]


@njit(cache=True, nogil=True, inline="always")
def _met_sum(first_mask, upto, groups, piece_weights, v, met_by):
    """The within bound of step ``upto``: the weights of the grid points first met at steps ``0..upto``
    (``first_mask``), over the bits ascending, groups ascending, from 0.0 (one weight row for every step)."""
    rest = np.uint64(0)
    for g in range(groups):
        met_by[g] = np.uint64(0)
        for n in range(upto + 1):
            met_by[g] |= first_mask[n, g]
        rest |= met_by[g]
    acc = 0.0
    while rest != np.uint64(0):
        k = _lowest_bit(rest)
        bit = rest & (~rest + np.uint64(1))
        for g in range(groups):
            if met_by[g] & bit:
                acc += _weight(piece_weights, v, 0, k, g)
        rest &= rest - np.uint64(1)
    return acc


@njit(cache=True, nogil=True, inline="always")
def _within_sums(first_mask, n_within, groups, per_step, k_count, piece_weights, v, o, before, within, exact_step,
                 lazy):
    """``within[v, n, o]`` for steps ``n < n_within``: the sum over grid points ascending (groups ascending) of
    the weights met by step ``n`` (``first_mask``: per step, the grid points first met there), from 0.0.

    It changes only at a step where some grid point first meets (else the same terms in the same order), or at
    every step with per-step weights (row ``n``'s) once some grid point has met; only the met grid points'
    weights are added (a term 0.0 leaves a sum ``>= +0.0`` as it is).  ``lazy``: only the steps ``exact_step``
    are written (the others are set from the next exact step's, or summed where read: :func:`_met_sum`, the same
    sum)."""
    for g in range(groups):
        before[g] = np.uint64(0)                  # met by step n
    dirty = False                                 # some grid point first met since the last sum formed
    acc = 0.0
    for n in range(n_within):
        rest = np.uint64(0)
        for g in range(groups):
            dirty = dirty or first_mask[n, g] != np.uint64(0)
            before[g] |= first_mask[n, g]
            rest |= before[g]
        dirty = dirty or (per_step and rest != np.uint64(0))
        if lazy and not exact_step[n]:
            continue
        if dirty:
            dirty = False
            acc = 0.0
            row = n * k_count if per_step else 0
            while rest != np.uint64(0):
                k = _lowest_bit(rest)
                bit = rest & (~rest + np.uint64(1))
                for g in range(groups):
                    if before[g] & bit:
                        acc += _weight(piece_weights, v, row, k, g)
                rest &= rest - np.uint64(1)
        within[v, n, o] = acc


@njit(cache=True, nogil=True)
def batch_bounds(verts, normals, offsets, bbox, scale, nscale, edges, ubox, uscale, unscale, lanes,
                 directions, polygon_dirs, k_count, p_count, additive, nested, world, rows, c0, c1, x0, y0, cs, sn, grow, sine,
                 piece_weights, at_steps, n_within, exact_within, threshold, at, within, counters):
    """:func:`lookup_bounds` without lookup grids (the same bounds; every grid point searched one by one, every
    within step exact: ``exact_within`` and ``threshold`` are not read)."""
    n_s, n_steps, n_p = ubox.shape[0], ubox.shape[1], ubox.shape[2]
    lookup_bounds(verts, normals, offsets, bbox, scale, nscale, edges, ubox, uscale, unscale, lanes, directions,
                  polygon_dirs, np.zeros((n_s, n_steps, n_p, 9)), np.zeros((n_s, 1, 2), dtype=np.uint64),
                  k_count, p_count, additive, nested, world, rows, c0, c1, x0, y0, cs, sn, grow, sine, piece_weights,
                  at_steps, n_within, exact_within, threshold, at, within, counters)


# error_model="numpy": no zero-divisor branch at each division.  The divisors here are never zero (an
# obstacle's vertex count n_w >= 1 wherever a vertex mean is formed: an obstacle without vertices is never near;
# pieces per cell >= 1; an edge normal's 1-norm, the edges being those before the first zero normal), so the
# results are those of the default model bit for bit, sooner (benchmarks/bench_kernel_grid.py --baseline).
@njit(cache=True, nogil=True, error_model="numpy")
def lookup_bounds(verts, normals, offsets, bbox, scale, nscale, edges, ubox, uscale, unscale, lanes,
                  directions, polygon_dirs, grid_frame, grid, k_count, p_count, additive, nested, world, rows, c0, c1,
                  x0, y0, cs, sn, grow, sine, piece_weights, at_steps, n_within, exact_within, threshold, at, within,
                  counters):
    """Collision bounds of the vehicles ``rows``: the one lookup and intersection kernel.

    Parameters
    ----------
    verts, normals, offsets, bbox, scale, nscale : numpy.ndarray
        The stored sets per speed cell, rows ``(step, k, piece)``: ``(S, R, V, 2)``,
        ``(S, R, V, 2)``, ``(S, R, V)``, ``(S, R, 4)``, ``(S, R)``, ``(S, R)``
        (:attr:`premonitor.table.TablePredictor.set_arrays`).
    edges : numpy.ndarray
        ``(S, R)`` edge count of each set (:func:`edge_counts`).
    grid_frame, grid : numpy.ndarray
        Per cell, step and piece, the lookup grid of the grid points' sets
        (:func:`set_grids`; ``grid_frame[..., 2] = 0``: none).
    ubox, uscale, unscale : numpy.ndarray
        Per cell, step and piece, the union box of the grid points' sets and the
        largest tolerance scales (:func:`step_unions`).
    lanes, directions : numpy.ndarray
        ``(S, N, P, F, K)`` per cell, step and piece, the fields :data:`LANE_FIELDS`
        of the grid points' sets side by side (:func:`set_lanes`: boxes, scales,
        inner rectangles, support values in the ``(D, 2)`` unit ``directions``,
        inner polygons in the ``(Dp, 2)`` ``polygon_dirs``).
    k_count, p_count : int
        Grid points and pieces per step.
    additive, nested : bool
        ``additive``: a grid point adds ``piece_weights[v, k, p]`` for every
        piece that meets (mode weighting), else its pieces are one set (their
        union) weighted by ``piece_weights[v, k, 0]``.  ``nested`` (with
        ``additive``): each piece contains the one before, so a piece that
        meets implies every outer one meets and one apart that every inner one
        is apart: per grid point the pieces are decided by bisection, the
        outermost first (:func:`nested_order`), and an implied answer is not
        tested (the answers every piece tested on its own gives, where the
        tests' answers nest as the sets do:
        ``tests/test_predict_fused.py``).
    world : numpy.ndarray
        ``(O, Vo, 2)`` obstacles, world frame.
    rows : numpy.ndarray
        ``(n,)`` vehicle rows to answer; the other rows of the outputs are untouched.
    c0, c1 : numpy.ndarray
        ``(V,)`` first and last speed cell per vehicle: a (grid point, piece)
        meets at a step if the set of any cell in ``c0..c1`` does.
    x0, y0, cs, sn : numpy.ndarray
        ``(V,)`` body-frame origin and heading cosine and sine.
    grow, sine : numpy.ndarray
        ``(V,)`` obstacle growth for the position error and the rotation bound
        ``sin(delta / 2)`` (:func:`grow_obstacles`; both 0: the obstacles as given).
    piece_weights : numpy.ndarray
        ``(V, R K, G)`` posterior weight of each grid point's piece (``G = P`` when
        ``additive``, else 1), rows ``(r, k)``: ``R = 1``, the same weights at every
        step, or ``R`` = the table's steps, per-step weights (a set after step
        ``n`` weighted by row ``n - 1``: per-step manoeuvre probabilities).
    at_steps : numpy.ndarray
        ``(Ha,)`` 1-based steps whose set is asked about (the at-horizon question).
    n_within : int
        Steps ``1..n_within`` of the within-horizon question (0: not asked).
    exact_within : numpy.ndarray
        ``(n_within,)`` bool: the within steps whose bound must be exact (the
        steps a caller reads: horizons, alert steps).  All True: every step's
        bound exact (eager).  Otherwise (lazy; only with grids and one weight
        row for every step) the at-steps and the last within step are exact
        too, and every other step's output is the next exact step's bound (an
        upper bound: the bound never decreases with the step, the weights being
        ``>= 0``), except in the time-to-violation interval (``threshold``).
    threshold : float
        theta of the time to violation (NaN: not asked).  With lazy within
        steps, the steps between the last exact step whose bound is below theta
        and the next (whose bound is not) are computed exactly up to the first
        whose bound is ``>= theta``, so that the first step of the output whose
        bound is ``>= theta`` is the eager one's (``alerts.time_to_violation``).
    at, within : numpy.ndarray
        ``(V, Ha, O)`` and ``(V, n_within, O)`` outputs.
    counters : numpy.ndarray
        ``(5,)`` or ``(7,)`` int64, incremented: vehicle-obstacle pairs near any step's union
        box, step-obstacle pairs near it, set-obstacle pairs given the exact test
        (:func:`meets_rows`), pairs answered "meets" by a witness, pairs
        answered "apart" by a support value; and, if there, (grid point, step,
        obstacle) answers "meets" and "apart" given by the grid (step 0 below); and, if there (8), the
        (vehicle, obstacle) pairs whose time-to-violation interval was scanned again (lazy within steps);
        and, if there (9), those of them decided by the lookup grids alone (:func:`_crossing_by_grid`).

    Notes
    -----
    Per grid point, step and obstacle first (each answer sound on its own):

    0. the lookup grid (:func:`set_grids`), read at the obstacle's vertices and
       vertex mean (its ``in`` runs: those grid points meet, the point being a
       common point of obstacle and set by the margin, so that no certificate
       can hold: the answer the steps below give) and under the obstacle's box
       (grid points outside every cell's ``touch`` run are apart: the obstacle
       is apart from their polygons by the margin, a certificate like the
       support one below, under the same tie rule).  A grid point the grid
       leaves undecided goes on to the tests per set:

    Per set and obstacle, in order (each answer sound on its own):

    1. the box certificate (obstacle outside the set's box by more than the tie
       tolerance): apart;
    2. the witnesses: the obstacle meets a rectangle that lies inside the set
       (:func:`set_witnesses`), by a margin of ``1e-9 x`` the coordinate scale on
       every separating axis of the two (the rectangle's axes, the obstacle's
       edges), or the obstacle's vertex mean lies inside a polygon inside the
       set (:func:`set_inner_polygons`) by that margin: meets.  Where a common point exists no
       certificate can hold, so this is the answer the exact test gives;
    3. a support certificate: the obstacle beyond ``d . x <= support`` in a
       stored direction by more than the tie tolerance (``fl(lowest - support) > tol``;
       the tolerance is hundreds of ULP of the coordinates, the rounding a few): apart.  Sound; it can
       say apart where the exact test's axes (edge normals) see a gap below the
       tie tolerance (a pair within about ``1e-10`` of touching that the exact
       test calls meeting at a tie), never the other way;
    4. the exact test (:func:`meets_rows`).

    Per grid point and obstacle the steps are scanned in order; after the first
    meeting step only the at-steps are still tested (the within answer is known
    from then on).  With lazy within steps (``exact_within``) each exact step
    is tested before the steps between it and the exact step before, and a grid
    point (group) that first meets at the exact step is not tested at those
    steps between: the within bound at an exact step depends only on which grid
    points have met by then, and it counts that one either way.  The steps
    between are then scanned in order for the others, as above, after a
    swept pre-check (not with nested pieces): per run of steps between two
    exact steps, a grid point whose sets' boxes over the run (their union,
    with the largest tolerance) are apart from the obstacle is not asked about
    there, and a run with none asked, or whose steps' union boxes are all
    apart from the obstacle (:func:`_run_near`), is skipped whole.  For the
    time to violation the steps of its interval are scanned again for the grid
    points skipped there (less those the swept boxes put apart), first with the
    lookup grids alone (:func:`_crossing_by_grid`: bounds below and above each
    step's eager bound decide it, the step's output then the upper one), else
    in order with every test, until the bound reaches theta.  Pruning skips only pairs the box certificate rejects anyway
    (an obstacle apart from a union box, with the largest tolerance of its sets,
    is apart from each set's box with its own tolerance: ``fl(a + t)`` and
    ``fl(c a b)`` are monotone); nothing is pruned by weight.  Sums run over grid
    points in ascending order from 0.0 (pieces in test order for ``at``,
    ascending for ``within``), so one vehicle's answer does not depend on the
    others.  With grids (bit masks), only the met grid points' weights are added
    (over the bits, ascending; the within sum of step ``n`` from the masks of the
    grid points first met at each step up to ``n``): the same sums, since a term
    0.0 leaves a sum ``>= +0.0`` as it is.
    """
    n_h = at_steps.shape[0]
    last = n_within
    for hi in range(n_h):
        last = max(last, at_steps[hi])
    groups = p_count if additive else 1
    per_step = piece_weights.shape[1] > k_count          # rows (step, k): the weights of each step's sets
    is_at = np.zeros(last, dtype=np.bool_)
    at_index = np.full(last, -1, dtype=np.int64)
    for hi in range(n_h):
        is_at[at_steps[hi] - 1] = True
        at_index[at_steps[hi] - 1] = hi
    n_o = world.shape[0]
    n_d = directions.shape[0]
    near = np.zeros((last, n_o, groups), dtype=np.bool_)
    any_near = np.zeros(n_o, dtype=np.bool_)
    first = np.empty((k_count, groups), dtype=np.int64)
    hit = np.zeros((k_count, groups), dtype=np.bool_)
    # nested pieces: per step, the groups whose answer is known, tested or implied (_nested_wanted)
    decided_k = np.zeros((k_count, groups), dtype=np.bool_)
    order = nested_order(groups)
    most = 1
    for j in range(rows.shape[0]):
        most = max(most, c1[rows[j]] - c0[rows[j]] + 1)
    cand_k = np.empty(k_count * p_count * most, dtype=np.int64)
    cand_c = np.empty_like(cand_k)
    cand_r = np.empty_like(cand_k)
    cand_t = np.empty(k_count * p_count * most)
    result = np.empty(k_count * p_count * most, dtype=np.bool_)
    lowest_support = np.empty((n_o, n_d))
    n_pd = polygon_dirs.shape[0]
    centre_projection = np.empty((n_o, n_pd))
    lane_polygon = LANE_SUPPORT + n_d
    n_sets_most = most * p_count
    tols = np.empty((n_sets_most, k_count))
    box_in = np.empty((n_sets_most, k_count), dtype=np.bool_)
    witness = np.empty((n_sets_most, k_count), dtype=np.bool_)
    beyond = np.empty((n_sets_most, k_count), dtype=np.bool_)
    margins = np.empty(k_count)
    polygon = np.empty(k_count, dtype=np.bool_)
    lazy = np.zeros(n_sets_most, dtype=np.bool_)
    gap = np.empty(k_count)
    asked = np.zeros(k_count, dtype=np.bool_)
    centre_x = np.empty(n_o)
    centre_y = np.empty(n_o)
    projected = np.zeros(n_o, dtype=np.bool_)
    # grid points as bits of a word (k_count <= 64, with grids): which are asked about, met, not yet met, apart
    # (outer piece); else (batch_bounds) arrays over grid points, one by one
    masked = k_count <= 64 and grid.shape[1] > 1
    every_point = (np.uint64(1) << np.uint64(k_count)) - np.uint64(1) if k_count < 64 else ~np.uint64(0)
    hit_mask = np.zeros(groups, dtype=np.uint64)
    unmet = np.zeros(groups, dtype=np.uint64)
    decided = np.zeros(groups, dtype=np.uint64)
    changes = np.zeros(max(n_within, 1), dtype=np.bool_)
    # masked: per within step and group, the grid points that first meet at that step (bit k)
    first_mask = np.zeros((max(n_within, 1), groups), dtype=np.uint64)
    before = np.zeros(groups, dtype=np.uint64)
    grid_counts = counters.shape[0] >= 7
    # lazy within steps (exact_within): the exact steps, each before the steps between it and the one before
    # (seq: the steps asked about, in the order of the step loop; end_of[step]: the exact step that ends step's
    # interval)
    lazy_within = masked and not per_step and n_within > 0
    exact_step = np.ones(max(n_within, 1), dtype=np.bool_)
    if lazy_within:
        lazy_within = False
        for n in range(n_within - 1):
            exact_step[n] = n >= exact_within.shape[0] or exact_within[n] or is_at[n]     # (short: exact)
            lazy_within = lazy_within or not exact_step[n]
    seq = np.empty(last + n_within, dtype=np.int64)
    end_of = np.empty(last, dtype=np.int64)
    n_main = 0
    start = 0
    for n in range(n_within):
        if exact_step[n]:
            seq[n_main] = n
            n_main += 1
            for s2 in range(start, n):
                seq[n_main] = s2
                end_of[s2] = n
                n_main += 1
            end_of[n] = n
            start = n + 1
    for s2 in range(n_within, last):           # beyond the within steps, the at-steps only
        end_of[s2] = s2
        if is_at[s2]:
            seq[n_main] = s2
            n_main += 1
    ask = np.zeros(groups, dtype=np.uint64)
    met_by = np.zeros(groups, dtype=np.uint64)
    # lazy within steps, the swept pre-check: per run of steps between two exact steps (interval iv_of[step]) and
    # grid point, the union of its sets' boxes over the run's steps; a grid point whose union box is apart from an
    # obstacle is apart at every step of the run (box certificate) and is not asked about there.  The union boxes
    # per speed cell and group are formed on first use (swept_ready), per vehicle over its cells (one cell: read
    # in place), the masks per obstacle on first use (swept_done)
    swept = lazy_within and not nested
    iv_of = np.full(last, -1, dtype=np.int64)
    iv_lo = np.zeros(max(n_within, 1), dtype=np.int64)
    iv_hi = np.zeros(max(n_within, 1), dtype=np.int64)
    n_iv = 0
    c_min = 0
    c_max = -1
    if swept:
        n = 0
        while n < n_within:
            if not exact_step[n]:
                iv_lo[n_iv] = n
                while n + 1 < n_within and not exact_step[n + 1]:
                    n += 1
                iv_hi[n_iv] = n
                for s2 in range(iv_lo[n_iv], n + 1):
                    iv_of[s2] = n_iv
                n_iv += 1
            n += 1
        if rows.shape[0] > 0:
            c_min = c0[rows[0]]
            c_max = c1[rows[0]]
        for j in range(rows.shape[0]):
            c_min = min(c_min, c0[rows[j]])
            c_max = max(c_max, c1[rows[j]])
    swept_box = np.empty((max(c_max - c_min + 1, 0), max(n_iv, 1), groups, 4, k_count))
    swept_scales = np.empty((max(c_max - c_min + 1, 0), max(n_iv, 1), groups, 2))
    swept_ready = np.zeros((max(c_max - c_min + 1, 0), max(n_iv, 1)), dtype=np.bool_)
    vehicle_box = np.empty((max(n_iv, 1), groups, 4, k_count))
    vehicle_scales = np.empty((max(n_iv, 1), groups, 2))
    swept_mask = np.zeros((max(n_iv, 1), groups), dtype=np.uint64)
    step_union = np.zeros((last, groups, 6))
    swept_done = np.zeros(max(n_iv, 1), dtype=np.bool_)
    ttv_asked = threshold == threshold
    n_w0 = world.shape[1]
    ob0 = np.empty((n_o, n_w0, 2))
    on0 = np.empty((n_o, n_w0, 2))
    oo0 = np.empty((n_o, n_w0))
    ob_bbox0 = np.empty((n_o, 4))
    ob_scale0 = np.empty(n_o)
    ob_nscale0 = np.empty(n_o)
    for j in range(rows.shape[0]):
        v = rows[j]
        if grow[v] > 0.0 or sine[v] > 0.0:
            obstacles = grow_obstacles(world, x0[v], y0[v], grow[v], sine[v])
            ob, on, oo, ob_bbox, ob_scale, ob_nscale = body_obstacles(obstacles, x0[v], y0[v], cs[v], sn[v])
        else:
            ob, on, oo, ob_bbox, ob_scale, ob_nscale = ob0, on0, oo0, ob_bbox0, ob_scale0, ob_nscale0
            body_obstacles_into(world, x0[v], y0[v], cs[v], sn[v], ob, on, oo, ob_bbox, ob_scale, ob_nscale)
        n_w = ob.shape[1]
        lo, hi_cell = c0[v], c1[v]
        if n_iv > 0:
            _vehicle_swept(lanes, uscale, unscale, lo, hi_cell, c_min, n_iv, iv_lo, iv_hi, groups, additive, p_count,
                           k_count, swept_ready, swept_box, swept_scales, vehicle_box, vehicle_scales)
        for o in range(n_o):
            any_near[o] = False
            for hh in range(n_h):
                at[v, hh, o] = 0.0
            for n in range(n_within):
                within[v, n, o] = 0.0
        # near[step, o, g]: obstacle o not apart from the union box of group g's sets (over the cells)
        for step in range(last):
            if not is_at[step] and step >= n_within:
                continue
            for g in range(groups):
                p_lo = g if additive else 0
                p_hi = g + 1 if additive else p_count
                u_x_lo = u_y_lo = np.inf
                u_x_hi = u_y_hi = -np.inf
                us = 0.0
                un = 0.0
                for cell in range(lo, hi_cell + 1):
                    for piece in range(p_lo, p_hi):
                        u_x_lo = min(u_x_lo, ubox[cell, step, piece, 0])
                        u_y_lo = min(u_y_lo, ubox[cell, step, piece, 1])
                        u_x_hi = max(u_x_hi, ubox[cell, step, piece, 2])
                        u_y_hi = max(u_y_hi, ubox[cell, step, piece, 3])
                        us = max(us, uscale[cell, step, piece])
                        un = max(un, unscale[cell, step, piece])
                if iv_of[step] >= 0:                   # a step of a run between exact steps: _run_near, below
                    step_union[step, g, 0] = u_x_lo
                    step_union[step, g, 1] = u_y_lo
                    step_union[step, g, 2] = u_x_hi
                    step_union[step, g, 3] = u_y_hi
                    step_union[step, g, 4] = us
                    step_union[step, g, 5] = un
                    continue
                for o in range(n_o):
                    tol = TIE4 * max(us, ob_scale[o]) * max(un, ob_nscale[o])
                    apart = (u_x_lo > ob_bbox[o, 2] + tol or ob_bbox[o, 0] > u_x_hi + tol or
                             u_y_lo > ob_bbox[o, 3] + tol or ob_bbox[o, 1] > u_y_hi + tol)
                    near[step, o, g] = not apart
                    if not apart:
                        any_near[o] = True
                        counters[1] += 1
        if n_iv > 0:
            _run_near(step_union, iv_lo, iv_hi, n_iv, groups, n_o, ob_bbox, ob_scale, ob_nscale, near, any_near,
                      counters)
        for o in range(n_o):
            projected[o] = False
            if any_near[o]:
                counters[0] += 1
                centre_x[o], centre_y[o] = vertex_mean(ob[o], n_w)
        for o in range(n_o):
            if not any_near[o]:
                continue
            o_x_lo, o_y_lo, o_x_hi, o_y_hi = ob_bbox[o, 0], ob_bbox[o, 1], ob_bbox[o, 2], ob_bbox[o, 3]
            so = ob_scale[o]
            sno = ob_nscale[o]
            if not masked:
                first[:, :] = -1
            for iv in range(n_iv):
                swept_done[iv] = False
            for g in range(groups):
                unmet[g] = every_point
            if masked:
                first_mask[:, :] = np.uint64(0)
            n_seq = n_main
            si = 0
            refining = False          # the time-to-violation interval's steps, for the grid points skipped there
            just_refined = -1         # the step of that scan just done
            cross_end = -1            # the exact step ending that interval
            cross_lo = -1             # the exact step before it (-1: none)
            refined_upto = -1         # the last step of the interval with an exact bound
            while True:
                if just_refined >= 0:
                    # its new meetings move from the interval's exact step to this one; this step's bound, exact
                    for g in range(groups):
                        found = first_mask[cross_end, g] & ~unmet[g]
                        first_mask[cross_end, g] &= ~found
                    refined_upto = just_refined
                    within[v, just_refined, o] = _met_sum(first_mask, just_refined, groups, piece_weights, v, met_by)
                    just_refined = -1
                    if within[v, refined_upto, o] >= threshold:
                        break
                if si == n_seq:
                    if refining or not masked:
                        break
                    _within_sums(first_mask, n_within, groups, per_step, k_count, piece_weights, v, o, before, within,
                                 exact_step, lazy_within)
                    if not (lazy_within and ttv_asked):
                        break
                    # the first exact step whose bound is not below theta ends the interval of the eager time to
                    # violation (the bound never decreases; a NaN: every later one NaN)
                    prev = -1
                    cross_end = -1
                    for n in range(n_within):
                        if exact_step[n]:
                            if not (within[v, n, o] < threshold):
                                cross_end = n
                                break
                            prev = n
                    if cross_end < 0:
                        break
                    cross_lo = prev
                    refined_upto = cross_end - 1           # the steps between: exact unless some were skipped
                    pending = np.uint64(0)
                    pending_swept = np.uint64(0)
                    iv = iv_of[cross_lo + 1] if cross_end - cross_lo > 1 else -1
                    if iv >= 0 and not swept_done[iv]:
                        _swept_masks(swept_box, swept_scales, vehicle_box, vehicle_scales, lo, hi_cell, c_min, iv,
                                     groups, k_count, o_x_lo, o_y_lo, o_x_hi, o_y_hi, so, sno, swept_mask)
                        swept_done[iv] = True
                    for g in range(groups):
                        unmet[g] = first_mask[cross_end, g]     # the grid points skipped in the interval
                        pending |= unmet[g]
                        if iv >= 0:
                            pending_swept |= unmet[g] & swept_mask[iv, g]
                    if cross_end - cross_lo <= 1:
                        break
                    if pending == np.uint64(0):
                        # the steps between exact: their sums
                        for s2 in range(cross_lo + 1, cross_end):
                            within[v, s2, o] = _met_sum(first_mask, s2, groups, piece_weights, v, met_by)
                        break
                    if iv >= 0 and pending_swept == np.uint64(0):
                        # each of them apart from the obstacle at every step between (swept boxes): the scan would
                        # find no meeting; the bounds it would give, up to the first >= theta
                        for s2 in range(cross_lo + 1, cross_end):
                            refined_upto = s2
                            within[v, s2, o] = _met_sum(first_mask, s2, groups, piece_weights, v, met_by)
                            if within[v, s2, o] >= threshold:
                                break
                        break
                    if iv >= 0:
                        # first the lookup grids alone (no tests per set); undecided: the scan below
                        for g in range(groups):
                            ask[g] = unmet[g] & swept_mask[iv, g]
                        crossing = _crossing_by_grid(grid_frame, grid, lo, hi_cell, ob, o, n_w, centre_x[o],
                                                     centre_y[o], ob_bbox, so, near, first_mask, cross_lo, cross_end,
                                                     groups, additive, p_count, piece_weights, v, threshold, ask,
                                                     hit_mask, decided, met_by, within)
                        if crossing >= 0:
                            if counters.shape[0] >= 9:
                                counters[7] += 1
                                counters[8] += 1
                            elif counters.shape[0] >= 8:
                                counters[7] += 1
                            refined_upto = min(crossing, cross_end - 1)
                            break
                    refined_upto = cross_lo
                    for s2 in range(cross_lo + 1, cross_end):
                        seq[n_seq] = s2
                        n_seq += 1
                    refining = True
                    if counters.shape[0] >= 8:
                        counters[7] += 1
                    continue
                step = seq[si]
                si += 1
                if refining:
                    just_refined = step
                elif step < n_within and iv_of[step] >= 0 and step == iv_lo[iv_of[step]]:
                    # the first step of a run between two exact steps: no grid point asked at any of them (the swept
                    # boxes; the grid points asked only lose members along the run), the run is skipped
                    iv = iv_of[step]
                    run_near = False
                    for s2 in range(iv_lo[iv], iv_hi[iv] + 1):
                        for g in range(groups):
                            run_near = run_near or near[s2, o, g]
                    anything = np.uint64(0)
                    if run_near:
                        if not swept_done[iv]:
                            _swept_masks(swept_box, swept_scales, vehicle_box, vehicle_scales, lo, hi_cell, c_min,
                                         iv, groups, k_count, o_x_lo, o_y_lo, o_x_hi, o_y_hi, so, sno, swept_mask)
                            swept_done[iv] = True
                        for g in range(groups):
                            anything |= unmet[g] & ~first_mask[end_of[step], g] & swept_mask[iv, g]
                    if anything == np.uint64(0):
                        si += iv_hi[iv] - iv_lo[iv]
                        continue
                step_near = False
                for g in range(groups):
                    step_near = step_near or near[step, o, g]
                if not step_near:
                    continue
                if masked:
                    # within steps: the grid points not yet met, less those that first meet at the exact step
                    # ending this step's interval (tested before it; in the refinement none: unmet is the rest)
                    skip_end = end_of[step] if step < n_within and step != end_of[step] and not refining else -1
                    for g in range(groups):
                        hit_mask[g] = np.uint64(0)
                        before[g] = unmet[g]
                        decided[g] = np.uint64(0)
                        ask[g] = unmet[g] & ~first_mask[skip_end, g] if skip_end >= 0 else unmet[g]
                    iv = iv_of[step]
                    if iv >= 0:
                        # a step between two exact steps: the swept pre-check; nothing asked, nothing to do
                        if not swept_done[iv]:
                            _swept_masks(swept_box, swept_scales, vehicle_box, vehicle_scales, lo, hi_cell, c_min,
                                         iv, groups, k_count, o_x_lo, o_y_lo, o_x_hi, o_y_hi, so, sno, swept_mask)
                            swept_done[iv] = True
                        anything = np.uint64(0)
                        for g in range(groups):
                            ask[g] &= swept_mask[iv, g]
                            anything |= ask[g]
                        if anything == np.uint64(0):
                            continue
                else:
                    decided_k[:, :] = False
                    hit[:, :] = False
                for g_index in range(groups):
                    # nested pieces (each holds the one before): the outermost one first, then the inner ones by
                    # bisection (nested_order); a group that meets implies every outer one meets, one apart that
                    # every inner one is apart, and those are not tested (_nested_wanted, _nested_record)
                    g = order[g_index] if nested else g_index
                    p_lo = g if additive else 0
                    p_hi = g + 1 if additive else p_count
                    # which grid points are asked about (the quick answers are computed only if any is)
                    k_hi = -1
                    k_lo = 0
                    still = np.uint64(0)
                    wanted = np.uint64(0)
                    if masked:
                        # as masks of grid points (bit k); the same rules as the loop below
                        if nested:
                            wanted = _nested_wanted(g, groups, is_at[step], step < n_within, ask, every_point,
                                                    decided)
                        else:
                            wanted = every_point if is_at[step] else (ask[g] if step < n_within else np.uint64(0))
                        if not near[step, o, g]:
                            if nested:                 # apart from the union box: apart
                                _nested_record(g, groups, wanted, hit_mask, unmet, decided)
                            wanted = np.uint64(0)
                        if wanted != np.uint64(0):
                            # 0. the lookup grid: grid points that meet, grid points that may touch
                            meets_mask, touch_mask = _grid_masks(grid_frame, grid, lo, hi_cell, step, p_lo, p_hi, ob,
                                                                 o, n_w, centre_x[o], centre_y[o], ob_bbox, so)
                            met = wanted & meets_mask
                            apart = wanted & ~meets_mask & ~touch_mask
                            still = wanted & ~meets_mask & touch_mask
                            hit_mask[g] |= met
                            unmet[g] &= ~met                # (first meetings: first_mask, from unmet)
                            if grid_counts:
                                counters[5] += _bit_count(met)
                                counters[6] += _bit_count(apart)
                            if still != np.uint64(0):
                                # the rest goes to the tests per set, below (arrays over grid points)
                                asked[:] = False
                                k_lo = _lowest_bit(still)
                                rest = still
                                while rest != np.uint64(0):
                                    k = _lowest_bit(rest)
                                    asked[k] = True
                                    hit[k, g] = False
                                    k_hi = k
                                    rest &= rest - np.uint64(1)
                    else:
                        for k in range(k_count):
                            if nested:
                                needed = _nested_needed(k, g, groups, is_at[step], step < n_within, first, decided_k)
                            else:
                                needed = is_at[step] or (first[k, g] < 0 and step < n_within)
                            if needed and not near[step, o, g]:
                                if nested:             # apart from the union box: apart
                                    _nested_record_one(k, g, groups, hit, first, decided_k, step)
                                needed = False
                            asked[k] = needed
                            if needed:
                                k_hi = k
                    if k_hi >= 0 and not projected[o]:
                        # the obstacle's lowest values in the support directions, and its vertex mean (a point of
                        # it) projected on the inner polygons' directions
                        projected[o] = True
                        for d in range(n_d):
                            dx = directions[d, 0]
                            dy = directions[d, 1]
                            low = np.inf
                            for w in range(n_w):
                                low = min(low, dx * ob[o, w, 0] + dy * ob[o, w, 1])
                            lowest_support[o, d] = low
                        for d in range(n_pd):
                            centre_projection[o, d] = polygon_dirs[d, 0] * centre_x[o] + polygon_dirs[d, 1] * centre_y[o]
                    # the quick answers of every set of this step and group, grid points side by side (branch-free
                    # loops over k): box certificate, inner-rectangle witness, support certificate
                    per_cell = p_hi - p_lo
                    n_sets = (hi_cell - lo + 1) * per_cell
                    # few grid points left (by the grid): their sets' box certificate and quick answers one by one in
                    # the loop below (the answers of the side-by-side loops, which would take this lazy path too)
                    compact = masked and _bit_count(still) <= LAZY_SETS
                    for idx in range(n_sets if k_hi >= 0 and not compact else 0):
                        lane = lanes[lo + idx // per_cell, step, p_lo + idx % per_cell]
                        n_in = 0
                        for k in range(k_count):
                            tol = TIE4 * max(lane[4, k], so) * max(lane[5, k], sno)
                            tols[idx, k] = tol
                            inside = ((lane[0, k] <= o_x_hi + tol) & (o_x_lo <= lane[2, k] + tol) &
                                      (lane[1, k] <= o_y_hi + tol) & (o_y_lo <= lane[3, k] + tol))
                            box_in[idx, k] = inside
                            n_in += inside & asked[k]
                        # few sets asked about and left: their quick answers one by one, below
                        lazy[idx] = n_in <= LAZY_SETS
                        if n_in == 0 or lazy[idx]:
                            continue
                        for k in range(k_count):
                            big = max(lane[4, k], so)
                            margin = 1e-9 * big
                            margins[k] = margin
                            witness[idx, k] = ((lane[8, k] > 0.0) & (lane[6, k] - lane[8, k] < o_x_hi - margin) &
                                               (lane[6, k] + lane[8, k] > o_x_lo + margin) &
                                               (lane[7, k] - lane[9, k] < o_y_hi - margin) &
                                               (lane[7, k] + lane[9, k] > o_y_lo + margin))
                            beyond[idx, k] = False
                        for w in range(n_w):
                            nx = on[o, w, 0]
                            ny = on[o, w, 1]
                            ax = abs(nx)
                            ay = abs(ny)
                            limit = oo[o, w]
                            for k in range(k_count):
                                witness[idx, k] = witness[idx, k] & (
                                    nx * lane[6, k] + ny * lane[7, k] - lane[8, k] * ax - lane[9, k] * ay <=
                                    limit - margins[k] * (ax + ay))
                        for k in range(k_count):
                            polygon[k] = True
                        for d in range(n_pd):
                            projection = centre_projection[o, d]
                            for k in range(k_count):
                                polygon[k] = polygon[k] & (projection <= lane[lane_polygon + d, k] - margins[k])
                        for k in range(k_count):
                            witness[idx, k] = witness[idx, k] | polygon[k]
                        for d in range(n_d):
                            low = lowest_support[o, d]
                            for k in range(k_count):
                                beyond[idx, k] = beyond[idx, k] | (low > lane[LANE_SUPPORT + d, k] + tols[idx, k])
                    m = 0
                    for k in range(k_lo, k_hi + 1):
                        if not asked[k]:
                            continue
                        start = m
                        base = (step * k_count + k) * p_count
                        known = False
                        for idx in range(n_sets):
                            if compact:
                                lane = lanes[lo + idx // per_cell, step, p_lo + idx % per_cell]
                                tol = TIE4 * max(lane[4, k], so) * max(lane[5, k], sno)
                                tols[idx, k] = tol
                                if not ((lane[0, k] <= o_x_hi + tol) & (o_x_lo <= lane[2, k] + tol) &
                                        (lane[1, k] <= o_y_hi + tol) & (o_y_lo <= lane[3, k] + tol)):
                                    continue                   # 1. the box certificate
                                answer = _quick_answer(lane, k, so, o_x_lo, o_y_lo, o_x_hi, o_y_hi, on, oo, o, n_w,
                                                       lowest_support, centre_projection, lane_polygon, tol)
                            elif not box_in[idx, k]:           # 1. the box certificate
                                continue
                            elif lazy[idx]:
                                answer = _quick_answer(lanes[lo + idx // per_cell, step, p_lo + idx % per_cell], k, so,
                                                       o_x_lo, o_y_lo, o_x_hi, o_y_hi, on, oo, o, n_w,
                                                       lowest_support, centre_projection, lane_polygon, tols[idx, k])
                            else:
                                answer = 1 if witness[idx, k] else (0 if beyond[idx, k] else -1)
                            if answer == 1:                    # 2. a witness
                                known = True
                                counters[3] += 1
                                break
                            if answer == 0:                    # 3. a support certificate
                                counters[4] += 1
                                continue
                            cand_k[m] = k                      # 4. the exact test (below, all candidates at once)
                            cand_c[m] = lo + idx // per_cell
                            cand_r[m] = base + p_lo + idx % per_cell
                            cand_t[m] = tols[idx, k]
                            m += 1
                        if known:
                            m = start                 # its other sets are not needed: the grid point meets
                            hit[k, g] = True
                            if not masked and first[k, g] < 0:
                                first[k, g] = step
                    counters[2] += m
                    if m > 0:                          # (a call with many array arguments is not free)
                        meets_rows(verts, normals, offsets, bbox, edges, cand_c, cand_r, cand_t, cand_k, m, ob, on,
                                   oo, o, result)
                    j2 = 0
                    while j2 < m:                  # a (grid point, group) meets if any of its sets does
                        k = cand_k[j2]
                        meets = False
                        while j2 < m and cand_k[j2] == k:
                            meets = meets or result[j2]
                            j2 += 1
                        if meets:
                            hit[k, g] = True
                            if not masked and first[k, g] < 0:
                                first[k, g] = step
                    if masked and still != np.uint64(0):
                        rest = still
                        while rest != np.uint64(0):
                            k = _lowest_bit(rest)
                            bit = rest & (~rest + np.uint64(1))
                            if hit[k, g]:
                                hit_mask[g] |= bit
                                unmet[g] &= ~bit
                            rest &= rest - np.uint64(1)
                    if nested and masked:
                        _nested_record(g, groups, wanted, hit_mask, unmet, decided)
                    elif nested:
                        for k in range(k_lo, k_hi + 1):
                            if asked[k]:
                                _nested_record_one(k, g, groups, hit, first, decided_k, step)
                if masked and step < n_within:
                    for g in range(groups):
                        first_mask[step, g] |= before[g] & ~unmet[g]     # first met at this step
                if is_at[step]:
                    hi = at_index[step]
                    acc = at[v, hi, o]
                    row = step * k_count if per_step else 0
                    # grid points ascending, groups in test order
                    if masked:
                        rest = np.uint64(0)
                        for g in range(groups):
                            rest |= hit_mask[g]
                        while rest != np.uint64(0):
                            k = _lowest_bit(rest)
                            bit = rest & (~rest + np.uint64(1))
                            for g_index in range(groups):
                                g = groups - 1 - g_index if nested else g_index
                                if hit_mask[g] & bit:
                                    acc += _weight(piece_weights, v, row, k, g)
                            rest &= rest - np.uint64(1)
                    else:
                        for k in range(k_count):
                            for g_index in range(groups):
                                g = groups - 1 - g_index if nested else g_index
                                if hit[k, g]:
                                    acc += _weight(piece_weights, v, row, k, g)
                    at[v, hi, o] = acc
            if masked:
                # lazy: every other step's bound, the next exact step's (an upper bound), but the time to
                # violation's interval up to refined_upto
                if lazy_within:
                    for n in range(n_within - 2, -1, -1):
                        if not exact_step[n] and not (cross_end >= 0 and cross_lo < n <= refined_upto):
                            within[v, n, o] = within[v, n + 1, o]
                continue
            lowest = last
            for k in range(k_count):
                for g in range(groups):
                    if 0 <= first[k, g] < lowest:
                        lowest = first[k, g]
            for n in range(lowest, n_within):
                changes[n] = n == lowest
            for k in range(k_count):
                for g in range(groups):
                    if lowest <= first[k, g] < n_within:
                        changes[first[k, g]] = True
            for n in range(lowest, n_within):
                changed = changes[n] or per_step
                if not changed:
                    within[v, n, o] = within[v, n - 1, o]
                    continue
                acc = 0.0
                row = n * k_count if per_step else 0
                for k in range(k_count):
                    for g in range(groups):
                        acc += _weight(piece_weights, v, row, k, g) if 0 <= first[k, g] <= n else 0.0
                within[v, n, o] = acc

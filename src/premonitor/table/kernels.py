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
Ties use :func:`premonitor.geometry.tests.tie_tolerance`.  :func:`batch_bounds` is
the one lookup kernel: V vehicles (a single monitor is a batch of one), speed-cell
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
    return ob, on, oo, bbox, scale, nscale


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


@njit(cache=True, nogil=True)
def meets_rows(verts, normals, offsets, bbox, edges, cells, rows, tols, groups, n, ob, on, oo, o, out):
    """The exact test (:func:`pair_meets`) of the sets ``(cells[j], rows[j])``, ``j < n``, and obstacle ``o``.

    Arrays ``(S, R, ...)`` of all speed cells, ``edges (S, R)`` their edge counts
    (:func:`edge_counts`); ``out[j]`` is True unless a certificate holds.  The
    polygon's vertices after its ``max(n_e, 1)`` first are repeats of earlier
    ones (compacted arrays), so the vertex minima stop there: the same values.
    One call for many pairs, with the test written inline: a call per pair
    costs more than most pairs' test.  ``groups[j]`` (ascending runs): once a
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
        cx = 0.0
        cy = 0.0
        for w in range(n_w):
            cx += ob[o, w, 0]
            cy += ob[o, w, 1]
        cx /= n_w
        cy /= n_w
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
def batch_bounds(verts, normals, offsets, bbox, scale, nscale, edges, ubox, uscale, unscale, k_count, p_count,
                 additive, nested, world, rows, c0, c1, x0, y0, cs, sn, grow, sine, piece_weights, at_steps,
                 n_within, at, within, counters):
    """Collision bounds of the vehicles ``rows``: the one lookup and intersection kernel.

    Parameters
    ----------
    verts, normals, offsets, bbox, scale, nscale : numpy.ndarray
        The stored sets per speed cell, rows ``(step, k, piece)``: ``(S, R, V, 2)``,
        ``(S, R, V, 2)``, ``(S, R, V)``, ``(S, R, 4)``, ``(S, R)``, ``(S, R)``
        (:attr:`premonitor.table.TablePredictor.set_arrays`).
    edges : numpy.ndarray
        ``(S, R)`` edge count of each set (:func:`edge_counts`).
    ubox, uscale, unscale : numpy.ndarray
        Per cell, step and piece, the union box of the grid points' sets and the
        largest tolerance scales (:func:`step_unions`).
    k_count, p_count : int
        Grid points and pieces per step.
    additive, nested : bool
        ``additive``: a grid point adds ``piece_weights[v, k, p]`` for every
        piece that meets (mode weighting), else its pieces are one set (their
        union) weighted by ``piece_weights[v, k, 0]``.  ``nested`` (with
        ``additive``): each piece contains the one before, so a piece is not
        tested when a larger one is apart.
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
        ``(V, K, G)`` posterior weight of each grid point's piece (``G = P`` when
        ``additive``, else 1).
    at_steps : numpy.ndarray
        ``(Ha,)`` 1-based steps whose set is asked about (the at-horizon question).
    n_within : int
        Steps ``1..n_within`` of the within-horizon question (0: not asked).
    at, within : numpy.ndarray
        ``(V, Ha, O)`` and ``(V, n_within, O)`` outputs.
    counters : numpy.ndarray
        ``(3,)`` int64, incremented: vehicle-obstacle pairs near any step's union
        box, step-obstacle pairs near it, set-obstacle pairs given the exact test.

    Notes
    -----
    Per grid point and obstacle the steps are scanned in order; after the first
    meeting step only the at-steps are still tested (the within answer is known
    from then on).  Pruning skips only pairs the box certificate rejects anyway
    (an obstacle apart from a union box, with the largest tolerance of its sets,
    is apart from each set's box with its own tolerance: ``fl(a + t)`` and
    ``fl(c a b)`` are monotone); nothing is pruned by weight.  Sums run over grid
    points in ascending order from 0.0 (pieces in test order for ``at``,
    ascending for ``within``), so one vehicle's answer does not depend on the
    others.
    """
    n_h = at_steps.shape[0]
    last = n_within
    for hi in range(n_h):
        last = max(last, at_steps[hi])
    groups = p_count if additive else 1
    is_at = np.zeros(last, dtype=np.bool_)
    at_index = np.full(last, -1, dtype=np.int64)
    for hi in range(n_h):
        is_at[at_steps[hi] - 1] = True
        at_index[at_steps[hi] - 1] = hi
    n_o = world.shape[0]
    near = np.zeros((last, n_o, groups), dtype=np.bool_)
    any_near = np.zeros(n_o, dtype=np.bool_)
    box = np.empty((1, 4))
    first = np.empty((k_count, groups), dtype=np.int64)
    hit = np.zeros((k_count, groups), dtype=np.bool_)
    outer_apart = np.zeros(k_count, dtype=np.bool_)
    most = 1
    for j in range(rows.shape[0]):
        most = max(most, c1[rows[j]] - c0[rows[j]] + 1)
    cand_k = np.empty(k_count * p_count * most, dtype=np.int64)
    cand_c = np.empty_like(cand_k)
    cand_r = np.empty_like(cand_k)
    cand_t = np.empty(k_count * p_count * most)
    result = np.empty(k_count * p_count * most, dtype=np.bool_)
    for j in range(rows.shape[0]):
        v = rows[j]
        if grow[v] > 0.0 or sine[v] > 0.0:
            obstacles = grow_obstacles(world, x0[v], y0[v], grow[v], sine[v])
        else:
            obstacles = world
        ob, on, oo, ob_bbox, ob_scale, ob_nscale = body_obstacles(obstacles, x0[v], y0[v], cs[v], sn[v])
        lo, hi_cell = c0[v], c1[v]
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
                box[0, 0] = box[0, 1] = np.inf
                box[0, 2] = box[0, 3] = -np.inf
                us = 0.0
                un = 0.0
                for cell in range(lo, hi_cell + 1):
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
                    if near[step, o, g]:
                        any_near[o] = True
                        counters[1] += 1
        for o in range(n_o):
            if any_near[o]:
                counters[0] += 1
        for o in range(n_o):
            if not any_near[o]:
                continue
            first[:, :] = -1
            for step in range(last):
                step_near = False
                for g in range(groups):
                    step_near = step_near or near[step, o, g]
                if not step_near:
                    continue
                outer_apart[:] = False
                hit[:, :] = False
                for g_index in range(groups):
                    # nested pieces (piece 1 holds piece 0): the outer one is tested first; where it is apart, so
                    # is the inner one (a subset), which is then not tested; the outer one is tested whenever
                    # any piece is still asked about, since it decides whether the inner ones are tested
                    g = groups - 1 - g_index if nested else g_index
                    p_lo = g if additive else 0
                    p_hi = g + 1 if additive else p_count
                    m = 0
                    for k in range(k_count):
                        needed = is_at[step] or (first[k, g] < 0 and step < n_within)
                        if nested and g == groups - 1 and not needed:
                            for g2 in range(groups - 1):
                                if first[k, g2] < 0 and step < n_within:
                                    needed = True
                        if not needed:
                            continue
                        if nested and g < groups - 1 and outer_apart[k]:
                            continue
                        if not near[step, o, g]:
                            if nested and g == groups - 1:
                                outer_apart[k] = True
                            continue
                        start = m
                        base = (step * k_count + k) * p_count
                        for cell in range(lo, hi_cell + 1):
                            for piece in range(p_lo, p_hi):
                                r = base + piece
                                tol = TIE4 * max(scale[cell, r], ob_scale[o]) * max(nscale[cell, r], ob_nscale[o])
                                if not boxes_apart(bbox[cell], r, ob_bbox, o, tol):
                                    cand_k[m] = k
                                    cand_c[m] = cell
                                    cand_r[m] = r
                                    cand_t[m] = tol
                                    m += 1
                        if m == start and nested and g == groups - 1:
                            outer_apart[k] = True
                    counters[2] += m
                    meets_rows(verts, normals, offsets, bbox, edges, cand_c, cand_r, cand_t, cand_k, m, ob, on, oo,
                               o, result)
                    j = 0
                    while j < m:                  # a (grid point, group) meets if any of its sets does
                        k = cand_k[j]
                        meets = False
                        while j < m and cand_k[j] == k:
                            meets = meets or result[j]
                            j += 1
                        if meets:
                            hit[k, g] = True
                            if first[k, g] < 0:
                                first[k, g] = step
                        elif nested and g == groups - 1:
                            outer_apart[k] = True
                if is_at[step]:
                    hi = at_index[step]
                    for k in range(k_count):       # grid points ascending, groups in test order
                        for g_index in range(groups):
                            g = groups - 1 - g_index if nested else g_index
                            if hit[k, g]:
                                at[v, hi, o] += piece_weights[v, k, g]
            # within[n] = sum over grid points ascending (groups ascending) of the weights met by step n, from 0.0
            lowest = last
            for k in range(k_count):
                for g in range(groups):
                    if 0 <= first[k, g] < lowest:
                        lowest = first[k, g]
            for n in range(lowest, n_within):
                acc = 0.0
                for k in range(k_count):
                    for g in range(groups):
                        if 0 <= first[k, g] <= n:
                            acc += piece_weights[v, k, g]
                within[v, n, o] = acc

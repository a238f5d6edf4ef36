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
Ties use :func:`premonitor.geometry.tests.tie_tolerance`.  Loops stop at the
first certificate and skip pairs already known to meet.  Obstacles are moved
into the body frame here, once per obstacle.  The cross-check against the numpy version is in
``tests/test_table.py``.
"""

from __future__ import annotations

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


@njit(cache=True, nogil=True)
def pair_meets(verts, normals, offsets, bbox, r, ob, on, oo, o, tol):
    """True unless a polygon or box-corner certificate (module docstring) holds for set ``r`` and obstacle ``o``.

    Called only for pairs whose boxes are not apart (:func:`boxes_apart`).
    """
    n_v = verts.shape[1]
    n_w = ob.shape[1]
    # edges stop at the first zero normal (the kernel arrays are compacted: predictor._set_arrays)
    n_e = n_v
    for i in range(n_v):
        if normals[r, i, 0] == 0.0 and normals[r, i, 1] == 0.0:
            n_e = i
            break
    # a point of the obstacle (its vertex mean): inside the box and the polygon means the pair meets
    # (an error here can only say "meets", which keeps the bound an upper bound); otherwise the first
    # edge it lies beyond is the likeliest separating edge, so the edge scan starts there
    cx = 0.0
    cy = 0.0
    for w in range(n_w):
        cx += ob[o, w, 0]
        cy += ob[o, w, 1]
    cx /= n_w
    cy /= n_w
    start = -1
    for i in range(n_e):
        if normals[r, i, 0] * cx + normals[r, i, 1] * cy > offsets[r, i]:
            start = i
            break
    if start < 0 and bbox[r, 0] <= cx <= bbox[r, 2] and bbox[r, 1] <= cy <= bbox[r, 3]:
        return True
    if start < 0:
        start = 0
    for step in range(n_e):
        i = start + step
        if i >= n_e:
            i -= n_e
        nx = normals[r, i, 0]
        ny = normals[r, i, 1]
        lowest = np.inf
        for w in range(n_w):
            value = nx * ob[o, w, 0] + ny * ob[o, w, 1]
            if value < lowest:
                lowest = value
        if lowest > offsets[r, i] + tol:
            return False
    for j in range(n_w):
        nx = on[o, j, 0]
        ny = on[o, j, 1]
        limit = oo[o, j] + tol
        corner = min(nx * bbox[r, 0] + ny * bbox[r, 1], nx * bbox[r, 2] + ny * bbox[r, 1],
                     nx * bbox[r, 0] + ny * bbox[r, 3], nx * bbox[r, 2] + ny * bbox[r, 3])
        if corner > limit:
            return False
        lowest = np.inf
        for v in range(n_v):
            value = nx * verts[r, v, 0] + ny * verts[r, v, 1]
            if value < lowest:
                lowest = value
        if lowest > limit:
            return False
    return True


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
def table_bounds(verts, normals, offsets, bbox, scale, nscale, k_count, p_count, world, x0, y0, c, s,
                 weights, horizon_steps, at, within):
    """Collision bounds straight from the sets: ``at (H, O)`` and ``within (H, O)``.

    For each grid point and obstacle the steps are scanned in order; after the
    first meeting step only the horizon steps are still tested (the
    within-horizon answer is known from then on).  Equal to
    :func:`table_hits` followed by :func:`weighted_bounds`.
    """
    ob, on, oo, ob_bbox, ob_scale, ob_nscale = body_obstacles(world, x0, y0, c, s)
    n_h = horizon_steps.shape[0]
    n_o = ob.shape[0]
    last = horizon_steps.max()
    at[:, :] = 0.0
    within[:, :] = 0.0
    # per step, the union box of all grid points' sets: an obstacle apart from it (with the largest
    # tolerance of the step) is apart from every set of the step, so those pairs are skipped
    near = np.zeros((last, n_o), dtype=np.bool_)
    per_step = k_count * p_count
    ubox = np.empty((1, 4))
    for step in range(last):
        ubox[0, 0] = ubox[0, 1] = np.inf
        ubox[0, 2] = ubox[0, 3] = -np.inf
        uscale = 0.0
        unscale = 0.0
        for r in range(step * per_step, (step + 1) * per_step):
            ubox[0, 0] = min(ubox[0, 0], bbox[r, 0])
            ubox[0, 1] = min(ubox[0, 1], bbox[r, 1])
            ubox[0, 2] = max(ubox[0, 2], bbox[r, 2])
            ubox[0, 3] = max(ubox[0, 3], bbox[r, 3])
            uscale = max(uscale, scale[r])
            unscale = max(unscale, nscale[r])
        for o in range(n_o):
            tol = TIE4 * max(uscale, ob_scale[o]) * max(unscale, ob_nscale[o])
            near[step, o] = not boxes_apart(ubox, 0, ob_bbox, o, tol)
    for k in range(k_count):
        for o in range(n_o):
            first = -1
            for step in range(last):
                if not near[step, o]:
                    continue
                needed = first < 0
                if not needed:
                    for hi in range(n_h):
                        if horizon_steps[hi] == step + 1:
                            needed = True
                if not needed:
                    continue
                meets = False
                for piece in range(p_count):
                    r = (step * k_count + k) * p_count + piece
                    tol = TIE4 * max(scale[r], ob_scale[o]) * max(nscale[r], ob_nscale[o])
                    if not boxes_apart(bbox, r, ob_bbox, o, tol) and pair_meets(verts, normals, offsets, bbox, r,
                                                                                  ob, on, oo, o, tol):
                        meets = True
                        break
                if meets:
                    if first < 0:
                        first = step
                    for hi in range(n_h):
                        if horizon_steps[hi] == step + 1:
                            at[hi, o] += weights[k]
            if first >= 0:
                for hi in range(n_h):
                    if horizon_steps[hi] > first:
                        within[hi, o] += weights[k]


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

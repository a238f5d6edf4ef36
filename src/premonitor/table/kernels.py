"""Compiled (numba) inner loop of the reach-table intersection test.

Same test as :func:`premonitor.geometry.tests.meet_by_half_planes` with the
same tie tolerance (:func:`premonitor.geometry.tests.tie_tolerance`), written
as loops so it can stop at the first separating edge and skip pairs already
known to meet; a bounding-box prefilter (widened by the tolerance) rejects far
pairs before the exact test.  Obstacles are moved into the body frame here,
once per obstacle.  The cross-check against the numpy version is in
``tests/test_table.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_TIE4 = 256.0 * np.finfo(float).eps


@njit(cache=True, nogil=True)
def _body_obstacles(world, x0, y0, c, s):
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


@njit(cache=True, nogil=True)
def table_hits(verts, normals, offsets, bbox, scale, nscale, rows, k_count, p_count, world, x0, y0, c, s, out):
    """Fill ``out[step, k, o]`` (bool, zeroed) for the first ``rows`` sets.

    Sets are rows ``(step, k, piece)`` of ``verts (R, V, 2)`` with normals,
    offsets ``(R, V)``, bounding boxes ``(R, 4)`` (xmin, ymin, xmax, ymax) and
    tolerance scales ``(R,)``.  ``world (O, Vo, 2)`` are the obstacles in the
    world frame; the body frame has origin ``(x0, y0)`` and heading with
    cosine ``c`` and sine ``s``.
    """
    ob, on, oo, ob_bbox, ob_scale, ob_nscale = _body_obstacles(world, x0, y0, c, s)
    n_v = verts.shape[1]
    n_o = ob.shape[0]
    n_w = ob.shape[1]
    for r in range(rows):
        step = r // (k_count * p_count)
        k = (r // p_count) % k_count
        for o in range(n_o):
            if out[step, k, o]:
                continue
            tol = _TIE4 * max(scale[r], ob_scale[o]) * max(nscale[r], ob_nscale[o])
            if (bbox[r, 0] > ob_bbox[o, 2] + tol or ob_bbox[o, 0] > bbox[r, 2] + tol or
                    bbox[r, 1] > ob_bbox[o, 3] + tol or ob_bbox[o, 1] > bbox[r, 3] + tol):
                continue
            separated = False
            for i in range(n_v):
                nx = normals[r, i, 0]
                ny = normals[r, i, 1]
                limit = offsets[r, i] + tol
                lowest = np.inf
                for w in range(n_w):
                    value = nx * ob[o, w, 0] + ny * ob[o, w, 1]
                    if value < lowest:
                        lowest = value
                if lowest > limit:
                    separated = True
                    break
            if not separated:
                for j in range(n_w):
                    nx = on[o, j, 0]
                    ny = on[o, j, 1]
                    limit = oo[o, j] + tol
                    lowest = np.inf
                    for v in range(n_v):
                        value = nx * verts[r, v, 0] + ny * verts[r, v, 1]
                        if value < lowest:
                            lowest = value
                    if lowest > limit:
                        separated = True
                        break
            if not separated:
                out[step, k, o] = True

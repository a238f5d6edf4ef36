"""Joined speed cells: one lookup for a wide speed interval (large velocity error).

A measurement whose velocity error exceeds the table's (``noise_k sigma_v >
velocity_error``) is covered by the sets of every speed cell of the interval
``[v - e, v + e]`` (:mod:`premonitor.table.noise`): a grid point's piece meets
an obstacle at a step if the set of any of those cells does.  At 1 m/s and
``noise_k = 3`` that is some 50 cells of 0.1 m/s, and the cell-by-cell lookup
costs about 50 single lookups.

Here an interval of more than ``max_union_cells`` cells is looked up in one
*window* of consecutive cells instead, whose sets hold the convex hulls of the
union of the window's cells' sets (per step, grid point and piece), built the
first time a window is asked about and kept (a few per predictor).  A window
contains the interval, so each hull contains every set the cell-by-cell lookup
tests: the bound is an upper bound of that lookup's (never below it), and looser
by the hull (the union's gaps filled) and by the window's extra cells.

Windows: sizes :data:`WINDOW_SIZES` (and the whole table), starting at multiples
of a quarter of their size; an interval of ``L`` cells gets the smallest window
that holds it: a size holds every interval with ``L + size / 4 - 1 <= size``, and
the sizes grow by at most 1.5, so a window has fewer than ``2 L`` cells.

Vertices: the hulls are simplified outward to at most the table's vertex count
(:func:`fewer_vertices`: the exact test costs in proportion to it).

Boxes: the union of the cells' boxes (each the polygon's box intersected with
the position hull, :func:`premonitor.table.predictor._set_arrays`), a box of
every state the cells' sets bound.  Nested pieces stay nested (the hull of a
union of supersets holds the hull of the union).  Rounding: the hull keeps the
input vertices; a vertex dropped by a rounded orientation test lies within a
few ULP of the hull, far inside the kernel's tie tolerance (hundreds of ULP of
the coordinates), which every "apart" answer exceeds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: window sizes (cells) below the whole table: 2^j and 1.5 2^j
WINDOW_SIZES = (8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024)


def window_of(c0: int, c1: int, n_cells: int) -> tuple[int, int]:
    """The window ``[start, stop)`` of cells that holds cells ``c0..c1`` (see the module docstring)."""
    for size in WINDOW_SIZES:
        if size >= n_cells:
            break
        stride = size // 4
        start = (c0 // stride) * stride
        if c1 < start + size:
            return start, min(start + size, n_cells)
    return 0, n_cells


@njit(cache=True, nogil=True)
def _padded(polys, counts):
    """Rows ``polys[r, :counts[r]]`` in one ``(R, M, 2)`` array, ``M`` the largest count (at least 1), each row
    padded by repeating its last vertex."""
    n_r = polys.shape[0]
    width = 1
    for r in range(n_r):
        width = max(width, counts[r])
    out = np.empty((n_r, width, 2))
    for r in range(n_r):
        for i in range(width):
            k = min(i, counts[r] - 1)
            out[r, i, 0] = polys[r, k, 0]
            out[r, i, 1] = polys[r, k, 1]
    return out


@njit(cache=True, nogil=True)
def hull_rows(verts, start, stop):
    """Per row, the convex hull (counter-clockwise) of the vertices of cells ``start..stop-1``.

    ``verts (S, R, V, 2)``.  Returns ``(R, M, 2)`` hulls padded by repeating their last vertex (the engine's
    padding), ``M`` the most vertices of any row, or an empty ``(0, 0, 2)`` array where a vertex is not finite.
    Andrew's monotone chain on the vertices sorted by x, then y.
    """
    n_r, n_v = verts.shape[1], verts.shape[2]
    m = (stop - start) * n_v
    xs = np.empty(m)
    ys = np.empty(m)
    chain = np.empty((2 * m + 1, 2))
    hulls = np.empty((n_r, 2 * m + 1, 2))
    counts = np.zeros(n_r, dtype=np.int64)
    for r in range(n_r):
        i = 0
        for c in range(start, stop):
            for j in range(n_v):
                x = verts[c, r, j, 0]
                y = verts[c, r, j, 1]
                if not (np.isfinite(x) and np.isfinite(y)):
                    return np.empty((0, 0, 2))
                xs[i] = x
                ys[i] = y
                i += 1
        by_y = np.argsort(ys, kind="mergesort")
        order = by_y[np.argsort(xs[by_y], kind="mergesort")]          # x, then y
        n = 0
        for pass_ in range(2):                                       # lower hull, then upper hull
            floor = n
            for idx in range(m):
                q = order[idx] if pass_ == 0 else order[m - 1 - idx]
                px, py = xs[q], ys[q]
                while n >= floor + 2 and ((chain[n - 1, 0] - chain[n - 2, 0]) * (py - chain[n - 2, 1]) -
                                          (chain[n - 1, 1] - chain[n - 2, 1]) * (px - chain[n - 2, 0])) <= 0.0:
                    n -= 1
                chain[n, 0] = px
                chain[n, 1] = py
                n += 1
            n -= 1                                                   # the last point starts the other chain
            if pass_ == 0:
                floor = n
        # chain[0..n-1]: the hull; n <= 1 for a single point (repeated)
        if n < 1:
            n = 1
        # drop repeats of the first point (a hull of one distinct point)
        count = 0
        for i in range(n):
            if count > 0 and chain[i, 0] == hulls[r, count - 1, 0] and chain[i, 1] == hulls[r, count - 1, 1]:
                continue
            hulls[r, count, 0] = chain[i, 0]
            hulls[r, count, 1] = chain[i, 1]
            count += 1
        while count > 1 and hulls[r, count - 1, 0] == hulls[r, 0, 0] and hulls[r, count - 1, 1] == hulls[r, 0, 1]:
            count -= 1
        counts[r] = count
    return _padded(hulls, counts)


@njit(cache=True, nogil=True)
def union_boxes(bbox, start, stop):
    """Per row, the low and high corners ``(R, 2)`` of the union of the boxes ``bbox (S, R, 4)`` of cells ``start..stop-1``."""
    n_r = bbox.shape[1]
    low = np.empty((n_r, 2))
    high = np.empty((n_r, 2))
    for r in range(n_r):
        low[r, 0] = low[r, 1] = np.inf
        high[r, 0] = high[r, 1] = -np.inf
        for c in range(start, stop):
            low[r, 0] = min(low[r, 0], bbox[c, r, 0])
            low[r, 1] = min(low[r, 1], bbox[c, r, 1])
            high[r, 0] = max(high[r, 0], bbox[c, r, 2])
            high[r, 1] = max(high[r, 1], bbox[c, r, 3])
    return low, high


@njit(cache=True, nogil=True)
def fewer_vertices(hulls, most):
    """Convex polygons ``hulls (R, M, 2)`` (counter-clockwise, padded) with at most ``most`` vertices, each holding
    its input polygon.

    Greedy outer simplification: the edge whose two neighbour edges, extended, meet at the smallest added triangle
    is replaced by their meeting point, until ``most`` vertices are left (an edge whose neighbours do not meet
    ahead, turning by 180 degrees or more together, is never replaced).  The meeting point is rounded to the
    nearest double, within a few ULP of the exact one (see the module docstring: far inside the tie tolerance).
    Returns ``(R, M', 2)`` padded by repeating the last vertex, ``M'`` the most vertices left in a row (more than
    ``most`` only where no edge could go).
    """
    n_r, n_m = hulls.shape[0], hulls.shape[1]
    polys = np.empty((n_r, n_m, 2))
    counts = np.zeros(n_r, dtype=np.int64)
    for r in range(n_r):
        poly = polys[r]
        n = 0
        for i in range(n_m):
            if n > 0 and hulls[r, i, 0] == poly[n - 1, 0] and hulls[r, i, 1] == poly[n - 1, 1]:
                continue
            poly[n, 0] = hulls[r, i, 0]
            poly[n, 1] = hulls[r, i, 1]
            n += 1
        while n > most and n > 3:
            best = -1
            best_area = np.inf
            bx = by = 0.0
            for i in range(n):
                a = poly[(i - 1) % n]
                p = poly[i]
                q = poly[(i + 1) % n]
                b = poly[(i + 2) % n]
                d1x, d1y = p[0] - a[0], p[1] - a[1]
                d2x, d2y = b[0] - q[0], b[1] - q[1]
                den = d1x * d2y - d1y * d2x
                if not den > 0.0:
                    continue
                t = ((q[0] - p[0]) * d2y - (q[1] - p[1]) * d2x) / den
                u = (d1x * (q[1] - p[1]) - d1y * (q[0] - p[0])) / den
                if not (t >= 0.0 and u >= 0.0):          # the lines meet ahead of p and behind q
                    continue
                x = p[0] + t * d1x
                y = p[1] + t * d1y
                area = 0.5 * abs((x - p[0]) * (q[1] - p[1]) - (y - p[1]) * (q[0] - p[0]))
                if area < best_area and np.isfinite(x) and np.isfinite(y):
                    best, best_area, bx, by = i, area, x, y
            if best < 0:
                break
            # vertices best and best + 1 become the meeting point
            j = (best + 1) % n
            poly[best, 0] = bx
            poly[best, 1] = by
            for i in range(j, n - 1):
                poly[i, 0] = poly[i + 1, 0]
                poly[i, 1] = poly[i + 1, 1]
            n -= 1
        counts[r] = n
    return _padded(polys, counts)

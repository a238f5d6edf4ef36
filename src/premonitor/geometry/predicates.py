"""Exact planar predicates and the convexity check of obstacle polygons.

Orientation is decided exactly, whatever the coordinates' magnitude: a float
evaluation relative to one of the three points with Shewchuk's forward error
bound (``orient2d``'s stage A filter) answers when it can, and the few
undecided triples (and any whose products overflow or underflow) are
recomputed in rational arithmetic
(:class:`fractions.Fraction` holds every float exactly).  So a 1 mm sliver at
UTM northings (5e6 m) gets the same orientation as at the origin.

:func:`convex_polygon_ccw` is the obstacle check built on it: the polygon must
be simple and convex (a vertex may sit off the hull by at most a rounding-level
tolerance scaled by the length of the hull edge it sits on); what is stored is
its exact convex hull, counter-clockwise, which contains the polygon given, so
every test on the stored polygon is conservative.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

_EPS = np.finfo(float).eps / 2.0  # unit roundoff
# Shewchuk, "Adaptive precision floating-point arithmetic and fast robust geometric predicates" (1997):
# |det - fl(det)| <= (3 + 16 u) u (|detleft| + |detright|)
_CCW_ERRBOUND = (3.0 + 16.0 * _EPS) * _EPS
_UNDERFLOW = 1e-280  # below this the products may have lost bits to gradual underflow: decide exactly

#: Largest off-hull distance of a vertex accepted as rounding, per metre of the hull edge it sits on.
RELATIVE_TOLERANCE = 1e-9
#: ... plus this many units of the last place of the polygon's largest coordinate.
ULP_TOLERANCE = 8.0


def _orient_exact(ax, ay, bx, by, cx, cy) -> int:
    ax, ay, bx, by, cx, cy = (Fraction(float(v)) for v in (ax, ay, bx, by, cx, cy))
    det = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
    return (det > 0) - (det < 0)


def orient(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> int:
    """Scalar :func:`orient2d` (the same filter, then rational arithmetic when undecided)."""
    detleft = (ax - cx) * (by - cy)
    detright = (ay - cy) * (bx - cx)
    det = detleft - detright
    bound = _CCW_ERRBOUND * (abs(detleft) + abs(detright))
    if bound > _UNDERFLOW:
        if det > bound:
            return 1
        if -det > bound:
            return -1
    if (ax == cx or by == cy) and (ay == cy or bx == cx):
        return 0  # both products have a zero factor (float differences are zero only when exact)
    return _orient_exact(ax, ay, bx, by, cx, cy)


def orient2d(a, b, c) -> np.ndarray:
    """Exact sign of the turn ``a -> b -> c``: +1 left (CCW), -1 right (CW), 0 collinear.

    Parameters
    ----------
    a, b, c : array_like
        Points ``[..., 2]`` (broadcast against each other), finite floats.

    Returns
    -------
    numpy.ndarray of int
        ``[...]`` signs of ``(a - c) x (b - c)``, exact for the floats given.
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(p, dtype=float) for p in (a, b, c)))
    shape = a.shape[:-1]
    a, b, c = (p.reshape(-1, 2) for p in (a, b, c))
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):  # overflow lands in the exact path
        detleft = (a[..., 0] - c[..., 0]) * (b[..., 1] - c[..., 1])
        detright = (a[..., 1] - c[..., 1]) * (b[..., 0] - c[..., 0])
        det = detleft - detright
        bound = _CCW_ERRBOUND * (np.abs(detleft) + np.abs(detright))
    trusted = bound > _UNDERFLOW  # the error bound does not hold once products underflow
    sign = np.where(trusted & (det > bound), 1, np.where(trusted & (-det > bound), -1, 0)).astype(int)
    undecided = ~(trusted & ((det > bound) | (-det > bound)))
    # both products with a zero factor are exactly zero; recompute the rest
    zero_left = (a[:, 0] == c[:, 0]) | (b[:, 1] == c[:, 1])
    zero_right = (a[:, 1] == c[:, 1]) | (b[:, 0] == c[:, 0])
    undecided &= ~(zero_left & zero_right)
    for i in np.flatnonzero(undecided):
        sign[i] = _orient_exact(*a[i], *b[i], *c[i])
    return sign.reshape(shape)


def convex_hull_ccw(points) -> np.ndarray:
    """Indices of the exact convex hull's vertices, counter-clockwise, collinear points left out.

    Andrew's monotone chain with :func:`orient2d`.  Starts at the
    lexicographically smallest point.  Fewer than 3 indices means the points
    are collinear (zero area).
    """
    pts = [(float(x), float(y)) for x, y in np.asarray(points, dtype=float)]
    order = sorted(range(len(pts)), key=lambda i: pts[i])
    unique = [order[0]] if order else []
    for i in order[1:]:
        if pts[i] != pts[unique[-1]]:
            unique.append(i)
    if len(unique) < 3:
        return np.array(unique, dtype=int)

    def chain(indices):
        out: list[int] = []
        for i in indices:
            while len(out) >= 2 and orient(*pts[out[-2]], *pts[out[-1]], *pts[i]) <= 0:
                out.pop()
            out.append(i)
        return out

    lower = chain(unique)
    upper = chain(unique[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=int)


def _distance_to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance of ``p`` from segment ``ab``, computed relative to ``a`` (no cancellation at large offsets)."""
    d = b - a
    q = p - a
    length2 = float(d @ d)
    t = 0.0 if length2 == 0 else min(1.0, max(0.0, float(q @ d) / length2))
    return float(np.hypot(*(q - t * d)))


def convex_polygon_ccw(vertices, name: str = "polygon") -> np.ndarray:
    """Check a polygon is simple and convex; return its exact convex hull, counter-clockwise.

    Parameters
    ----------
    vertices : array_like
        ``(V, 2)`` finite vertices in either orientation (a closing vertex
        equal to the first, and repeated consecutive vertices, are allowed).
    name : str
        Used in error messages.

    Returns
    -------
    numpy.ndarray
        ``(H, 2)`` hull vertices, CCW, no three collinear; a superset of the
        polygon given.

    Raises
    ------
    ValueError
        When the polygon has zero area, is self-intersecting (visits its hull's
        corners out of order, e.g. a pentagram) or is not convex (a vertex lies
        off the hull by more than ``RELATIVE_TOLERANCE`` x the hull edge's
        length + ``ULP_TOLERANCE`` ulp of the largest coordinate).
    """
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ValueError(f"obstacle {name!r}: need at least 3 vertices of 2 coordinates")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"obstacle {name!r}: vertices must be finite")
    keep = np.any(v != np.roll(v, 1, axis=0), axis=1)  # drop repeats (and a closing vertex)
    given = np.flatnonzero(keep) if keep.any() else np.array([0])   # index in the input, for messages
    v = v[given]
    hull = convex_hull_ccw(v)
    if len(hull) < 3:
        raise ValueError(f"obstacle {name!r}: polygon has zero area")
    # walk the polygon: its hull corners must come in the hull's cyclic order (either direction),
    # each once, and every other vertex must lie on the hull edge between the corners around it
    rank = {int(i): r for r, i in enumerate(hull)}
    h = len(hull)
    corners = [i for i in range(len(v)) if i in rank]
    ranks = [rank[i] for i in corners]
    start = ranks.index(0)
    ranks = ranks[start:] + ranks[:start]
    if ranks != list(range(h)) and ranks != [0] + list(range(h - 1, 0, -1)):
        raise ValueError(f"obstacle {name!r}: polygon is self-intersecting "
                         "(its corners are not visited in order around it)")
    ulp = ULP_TOLERANCE * np.spacing(float(np.max(np.abs(v))))
    n = len(v)
    for k, ci in enumerate(corners):
        cj = corners[(k + 1) % len(corners)]
        a, b = v[ci], v[cj]
        tol = RELATIVE_TOLERANCE * float(np.hypot(*(b - a))) + ulp
        i = (ci + 1) % n
        while i != cj:
            if _distance_to_segment(v[i], a, b) > tol:
                raise ValueError(f"obstacle {name!r}: polygon is not convex at vertex {int(given[i])} "
                                 "(split it into convex parts)")
            i = (i + 1) % n
    return np.ascontiguousarray(v[hull])


def convex_polygons_meet_exact(a, b) -> bool:
    """Whether two convex polygons (sequences of exact ``(x, y)`` pairs) share a point.

    The separating-axis test done in whatever exact number type the vertices
    carry (:class:`fractions.Fraction` for a reference answer): the polygons
    are apart exactly when the projections onto some edge normal are apart.
    Touching counts as meeting.  A reference oracle for tests and benchmarks
    of the float kernels, not a run-time path.
    """
    for poly in (a, b):
        for i in range(len(poly)):
            (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % len(poly)]
            nx, ny = y1 - y0, x0 - x1
            if nx == 0 and ny == 0:
                continue
            pa = [nx * x + ny * y for x, y in a]
            pb = [nx * x + ny * y for x, y in b]
            if max(pa) < min(pb) or max(pb) < min(pa):
                return False
    return True

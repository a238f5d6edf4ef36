"""Property-based tests (hypothesis) of the polygon predicates, against exact rational arithmetic.

Coordinates are drawn near the origin, at 5 km and at UTM scale (up to 1e7 m), and polygons
include near-degenerate ones (nearly collinear points, slivers).  Every float converts exactly
to a :class:`fractions.Fraction`, so the references below are exact.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from premonitor.geometry import ConvexPolygon, convex_polygons_intersect, points_in_convex_polygons
from premonitor.geometry.predicates import (RELATIVE_TOLERANCE, ULP_TOLERANCE, convex_hull_ccw, convex_polygon_ccw,
                                           convex_polygons_meet_exact, orient, orient2d)

# derandomized: CI runs the same examples every time (a local run with max_examples=1500 explored further)
FAST = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])

offsets = st.sampled_from([0.0, 5e3, 5e5, 5e6, -1e7])
local = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
extreme = st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False)  # products overflow and underflow


@st.composite
def points(draw, n_min=3, n_max=9):
    """Points around an offset; some nearly collinear, some tiny."""
    ox, oy = draw(offsets), draw(offsets)
    scale = draw(st.sampled_from([1.0, 1e-3, 1e-6]))
    n = draw(st.integers(n_min, n_max))
    pts = [(ox + draw(local) * scale, oy + draw(local) * scale) for _ in range(n)]
    if n >= 2 and draw(st.booleans()):  # a near-collinear point between two others
        t = draw(st.floats(0.0, 1.0))
        (ax, ay), (bx, by) = pts[0], pts[1]
        pts.append((ax + t * (bx - ax), ay + t * (by - ay)))
    return np.array(pts)


def exact_orient(a, b, c) -> int:
    ax, ay, bx, by, cx, cy = (Fraction(float(v)) for v in (*a, *b, *c))
    d = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
    return (d > 0) - (d < 0)


def exact_inside(p, poly) -> bool:
    """``p`` in the closed CCW convex polygon ``poly``, exactly."""
    return all(exact_orient(poly[i], poly[(i + 1) % len(poly)], p) >= 0 for i in range(len(poly)))


def exact_polygons_meet(a, b) -> bool:
    """Closed convex polygons meet, exactly: no edge normal of either separates them strictly."""
    return convex_polygons_meet_exact([(Fraction(float(x)), Fraction(float(y))) for x, y in a],
                                 [(Fraction(float(x)), Fraction(float(y))) for x, y in b])


@FAST
@given(st.tuples(extreme, extreme), st.tuples(extreme, extreme), st.tuples(extreme, extreme))
def test_orient2d_is_exact_at_extreme_magnitudes(a, b, c):
    exact = exact_orient(a, b, c)
    assert int(orient2d(a, b, c)) == exact and orient(*a, *b, *c) == exact


@FAST
@given(points(), st.floats(-3.0, 3.0))
def test_orient2d_is_exact_near_collinear_far_from_the_origin(pts, t):
    a, b = pts[0], pts[1]
    c = a + t * (b - a)
    assert int(orient2d(a, b, c)) == exact_orient(a, b, c)


@FAST
@given(points())
def test_hull_is_exactly_convex_ccw_and_contains_every_point(pts):
    hull = convex_hull_ccw(pts)
    if len(hull) < 3:
        assert all(exact_orient(pts[0], p, q) == 0 for p in pts for q in pts)
        return
    poly = pts[hull]
    n = len(poly)
    assert all(exact_orient(poly[i - 1], poly[i], poly[(i + 1) % n]) > 0 for i in range(n))
    assert all(exact_inside(p, poly) for p in pts)


@FAST
@given(points(), st.integers(0, 8), st.booleans())
def test_a_convex_polygon_in_either_order_from_any_start_is_accepted_as_itself(pts, start, reverse):
    hull = convex_hull_ccw(pts)
    assume(len(hull) >= 3)
    ring = list(pts[hull])
    k = start % len(ring)
    ring = ring[k:] + ring[:k]
    if reverse:
        ring = ring[::-1]
    stored = convex_polygon_ccw(np.array(ring))
    assert sorted(map(tuple, stored.tolist())) == sorted(map(tuple, pts[hull].tolist()))
    n = len(stored)
    assert all(exact_orient(stored[i - 1], stored[i], stored[(i + 1) % n]) > 0 for i in range(n))


@FAST
@given(points(n_min=4), st.randoms(use_true_random=False))
def test_a_shuffled_convex_polygon_is_refused_unless_still_in_order(pts, rnd):
    hull = convex_hull_ccw(pts)
    assume(len(hull) >= 4)
    ring = [tuple(p) for p in pts[hull].tolist()]
    order = list(range(len(ring)))
    rnd.shuffle(order)
    shuffled = np.array([ring[i] for i in order])
    rotations = [order[i:] + order[:i] for i in range(len(order))]
    identity = list(range(len(order)))
    in_order = any(r == identity or r == identity[::-1] for r in rotations)
    if in_order:
        convex_polygon_ccw(shuffled)
    else:
        with pytest.raises(ValueError, match="self-intersecting"):
            convex_polygon_ccw(shuffled)


@FAST
@given(points(), st.integers(0, 8))
def test_a_vertex_pushed_inside_is_refused(pts, where):
    hull = convex_hull_ccw(pts)
    assume(len(hull) >= 3)
    ring = pts[hull]
    centre = ring.mean(axis=0)
    k = where % len(ring)
    a, b = ring[k], ring[(k + 1) % len(ring)]
    notch = centre + 0.5 * ((a + b) / 2 - centre)     # halfway between the centre and the edge's midpoint
    # the notch must be well inside (not rounded onto the edge) for the polygon to be truly non-convex
    length = float(np.hypot(*(b - a)))
    assume(all(exact_orient(ring[i], ring[(i + 1) % len(ring)], notch) > 0 for i in range(len(ring))))
    depth = abs(float((b - a)[0] * (notch - a)[1] - (b - a)[1] * (notch - a)[0])) / length
    # beyond the documented rounding allowance (with a factor 2): a real notch
    allowance = RELATIVE_TOLERANCE * length + ULP_TOLERANCE * float(np.spacing(np.max(np.abs(ring))))
    assume(depth > 2 * allowance)
    dart = np.concatenate([ring[:k + 1], notch[None], ring[k + 1:]])
    with pytest.raises(ValueError, match="not convex"):
        ConvexPolygon(dart)


@FAST
@given(points(), st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=8))
def test_point_test_never_misses_a_point_inside(poly_pts, mixes):
    hull = convex_hull_ccw(poly_pts)
    assume(len(hull) >= 3)
    poly = ConvexPolygon(poly_pts[hull])
    v = poly.vertices
    # convex combinations of three corners (inside, or rounded just off an edge) and the corners themselves
    probes = [(a * v[0] + b * v[1 % len(v)] + c * v[2 % len(v)]) / max(a + b + c, 1e-300) for a, b, c in mixes]
    queries = np.concatenate([np.array(probes), v, v.mean(axis=0)[None]])
    got = points_in_convex_polygons(queries, v[None])[:, 0]
    for q, g in zip(queries, got):
        if exact_inside(q, v):
            assert g, (q, v)


@FAST
@given(points(), points(), st.floats(-1.0, 1.0))
def test_polygon_intersection_never_misses_a_meeting_pair(p1, p2, shift):
    h1, h2 = convex_hull_ccw(p1), convex_hull_ccw(p2)
    assume(len(h1) >= 3 and len(h2) >= 3)
    a = ConvexPolygon(p1[h1]).vertices
    b = ConvexPolygon(p2[h2]).vertices
    b = b - b.mean(axis=0) + a.mean(axis=0) + shift * (np.ptp(a, axis=0) + np.ptp(b, axis=0)) / 2
    assume(np.all(np.isfinite(b)))
    try:
        b = ConvexPolygon(b).vertices
    except ValueError:
        return  # the shift rounded it flat
    if exact_polygons_meet(a, b):
        assert convex_polygons_intersect(a, b)


@FAST
@given(points(), points(), offsets, offsets, st.floats(-np.pi, np.pi), st.floats(-1.0, 1.0))
def test_table_kernel_never_misses_a_meeting_pair_at_any_offset(p_body, p_obs, ox, oy, heading, shift):
    """The compiled kernel, one body-frame set against one world obstacle, vs exact SAT in the body frame."""
    from premonitor.table.kernels import prepare_sets, table_hits
    h1, h2 = convex_hull_ccw(p_body), convex_hull_ccw(p_obs)
    assume(len(h1) >= 3 and len(h2) >= 3)
    body = p_body[h1] - p_body[h1].mean(axis=0)              # a set near the vehicle, body frame
    obstacle_body = p_obs[h2] - p_obs[h2].mean(axis=0) + shift * np.ptp(body, axis=0)
    c, s = float(np.cos(heading)), float(np.sin(heading))
    origin = np.array([ox, oy])
    world = origin + obstacle_body @ np.array([[c, s], [-s, c]])   # world = origin + R(heading) body
    try:
        world = ConvexPolygon(world).vertices
    except ValueError:
        return
    # exact image of the stored world obstacle under the kernel's map body = [[c, s], [-s, c]] (w - origin)
    fc, fs, fx, fy = Fraction(c), Fraction(s), Fraction(ox), Fraction(oy)
    exact_body = [((fc * (Fraction(float(x)) - fx) + fs * (Fraction(float(y)) - fy)),
                   (-fs * (Fraction(float(x)) - fx) + fc * (Fraction(float(y)) - fy))) for x, y in world]
    fa = [(Fraction(float(x)), Fraction(float(y))) for x, y in body]
    meets = convex_polygons_meet_exact(fa, exact_body)
    verts = np.ascontiguousarray(body[None])
    count = np.array([len(body)])
    normals, offs, bbox, scale, nscale = prepare_sets(verts, count, np.zeros((1, 2)), np.zeros((1, 2)), False)
    out = np.zeros((1, 1, 1), dtype=np.bool_)
    stored = np.ascontiguousarray(world[None]).copy()
    stored.flags.writeable = False                           # as ObstacleSet.vertices: the predictor's specialisation
    table_hits(verts, normals, offs, bbox, scale, nscale, 1, 1, 1, stored,
               float(ox), float(oy), c, s, out)
    if meets:
        assert out[0, 0, 0]


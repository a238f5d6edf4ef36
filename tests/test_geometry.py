"""Containment and intersection tests against shapely, including ties."""

import numpy as np
import pytest
import shapely

from premonitor.geometry import ConvexPolygon, ObstacleSet, box, convex_polygons_intersect, points_in_convex_polygons
from premonitor.geometry.obstacles import square
from premonitor.geometry.transforms import to_body_frame, to_world_frame


def _random_convex(rng, n=6, scale=10.0):
    pts = rng.normal(scale=scale, size=(n, 2)) + rng.normal(scale=30, size=2)
    hull = shapely.convex_hull(shapely.multipoints(pts))
    v = np.array(hull.exterior.coords)[:-1][::-1]  # shapely rings are clockwise here: make CCW
    if np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]) < 0:
        v = v[::-1]
    return np.concatenate([v, v[-1:].repeat(n - len(v), axis=0)])  # pad to n by repeating


def test_points_in_polygons_agree_with_shapely():
    rng = np.random.default_rng(3)
    polys = [_random_convex(rng, n) for n in (3, 5, 8, 12)]
    obstacles = ObstacleSet(tuple(ConvexPolygon(p, f"p{i}") for i, p in enumerate(polys)))
    pts = rng.uniform(-60, 60, size=(4000, 2))
    got = points_in_convex_polygons(pts, obstacles.vertices)
    for j, p in enumerate(polys):
        ref = shapely.covers(shapely.Polygon(p), shapely.points(pts))
        assert np.array_equal(got[:, j], ref)


def test_boundary_points_count_as_inside():
    sq = box(0.0, 1.0, 0.0, 1.0)
    pts = np.array([[0.0, 0.5], [1.0, 1.0], [0.5, 0.0], [1.0 + 1e-15, 0.5], [1.0 + 1e-6, 0.5]])
    got = points_in_convex_polygons(pts, sq.vertices[None])[:, 0]
    assert got.tolist() == [True, True, True, True, False]


def test_polygon_intersection_agrees_with_shapely():
    rng = np.random.default_rng(5)
    a = np.stack([_random_convex(rng, 8) for _ in range(300)])
    b = np.stack([_random_convex(rng, 8) for _ in range(300)])
    got = convex_polygons_intersect(a, b)
    ref = np.array([shapely.intersects(shapely.Polygon(p), shapely.Polygon(q)) for p, q in zip(a, b)])
    assert got.sum() > 20 and (~got).sum() > 20
    assert np.array_equal(got, ref)


def test_touching_and_rounding_level_gaps_meet():
    a = box(0.0, 1.0, 0.0, 1.0).vertices
    touching = box(1.0, 2.0, 0.3, 0.6).vertices
    near = box(1.0 + 1e-15, 2.0, 0.3, 0.6).vertices
    apart = box(1.0 + 1e-9, 2.0, 0.3, 0.6).vertices
    got = convex_polygons_intersect(np.stack([a, a, a]), np.stack([touching, near, apart]))
    assert got.tolist() == [True, True, False]


def test_padding_by_repeated_vertices_never_separates():
    tri = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 2.0]])
    padded = np.concatenate([tri, tri[-1:].repeat(5, axis=0)])
    other = square(1.0, 1.0, 0.5).vertices
    far = square(10.0, 10.0, 0.5).vertices
    assert convex_polygons_intersect(padded, other)
    assert not convex_polygons_intersect(padded, far)


def test_body_and_world_transforms_are_inverse():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(10, 2))
    body = to_body_frame(pts, (3.0, -2.0), 0.7)
    np.testing.assert_allclose(to_world_frame(body, (3.0, -2.0), 0.7), pts)
    # heading along +x in the body frame: a point straight ahead in world maps to +x
    ahead = np.array([3.0 + np.cos(0.7), -2.0 + np.sin(0.7)])
    np.testing.assert_allclose(to_body_frame(ahead, (3.0, -2.0), 0.7), [1.0, 0.0], atol=1e-15)


def test_obstacle_validation():
    with pytest.raises(ValueError, match="not convex"):
        ConvexPolygon(np.array([[0, 0], [4, 0], [1, 1], [0, 4]]), "dart")
    with pytest.raises(ValueError, match="zero area"):
        ConvexPolygon(np.array([[0, 0], [1, 1], [2, 2]]))
    with pytest.raises(ValueError, match="finite"):
        ConvexPolygon(np.array([[0, 0], [1, np.nan], [2, 0]]))
    cw = ConvexPolygon(np.array([[0, 0], [0, 1], [1, 0]]))
    x, y = cw.vertices[:, 0], cw.vertices[:, 1]
    assert np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # stored counter-clockwise

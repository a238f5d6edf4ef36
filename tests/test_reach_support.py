"""Support-function polygons (reachability.support): soundness by simulation, edge check, format."""

from __future__ import annotations

import numpy as np
import pytest

import premonitor.reachability.engine as engine
from premonitor.models import CTForwardModel, DubinsForwardModel
from premonitor.reachability import ReachConfig, compute_reach_sets, points_in_polygons, polygon_area
from premonitor.reachability.support import (check_edges, directions, halfplane_polygon, reduced_halfplane_polygon,
                                             tm_support)
from test_reach_containment import H, STEPS, TURN_GRID
from test_reach_sim import simulate


@pytest.fixture
def support_only(monkeypatch):
    """Make the engine output the support polygon wherever its check passed (not the smaller one)."""
    stats = {"ok": 0, "all": 0}

    def best(x, y, max_generators, box_lo, box_hi, D=24):
        zono = engine._polygon(x, y, max_generators)
        sup, ok = halfplane_polygon(tm_support(x, y, 24), box_lo, box_hi, zono.shape[1])
        stats["ok"] += int(ok.sum())
        stats["all"] += ok.size
        return np.where(ok[:, None, None], sup, zono)

    monkeypatch.setattr(engine, "_best_polygon", best)
    return stats


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_support_polygons_contain_simulations(support_only, degree):
    rng = np.random.default_rng(500 + degree)
    n = 40
    speed = rng.uniform(0.0, 29.9, n)
    speed[:3] = [0.0, 15.0, 29.9]
    turn = rng.choice(TURN_GRID, n)
    turn[:3] = [0.0, -0.3, 0.3]
    fm = CTForwardModel()
    sets = compute_reach_sets(fm, speed, speed + 0.1, turn[:, None], STEPS, H, degree=degree,
                              split=1 if degree != 2 else 2)
    assert support_only["ok"] >= 0.99 * support_only["all"]
    pos, _ = simulate(fm, sets.initial_low, sets.initial_high, sets.initial_inputs, STEPS, H, 2000, rng)
    for k in range(STEPS):
        inside = points_in_polygons(sets.vertices[:, k], pos[k])
        assert inside.all(), f"step {k + 1}: {np.count_nonzero(~inside)} positions outside"


def test_support_polygons_dubins(support_only):
    rng = np.random.default_rng(12)
    n = 16
    speed = rng.uniform(0.0, 10.0, n)
    u = rng.choice(np.linspace(-0.5, 0.5, 5), size=(n, 2))
    fm = DubinsForwardModel()
    sets = compute_reach_sets(fm, speed, speed + 0.1, u, STEPS, H, degree=2)
    assert support_only["ok"] >= 0.99 * support_only["all"]
    pos, _ = simulate(fm, sets.initial_low, sets.initial_high, sets.initial_inputs, STEPS, H, 1000, rng)
    for k in range(STEPS):
        assert points_in_polygons(sets.vertices[:, k], pos[k]).all()


def _cloud_sets(rng, B, n=400):
    """Random point clouds (B, n, 2) of various shapes and their exact support / box."""
    t = rng.uniform(-1, 1, size=(B, n, 2))
    A = rng.normal(size=(B, 2, 2)) * rng.uniform(0.01, 50, size=(B, 1, 1))
    A[: B // 4, 1] *= 1e-3  # thin slivers
    pts = np.einsum("bij,bnj->bni", A, t) + rng.uniform(-200, 200, size=(B, 1, 2))
    d = directions(24)
    h = (pts @ d.T).max(axis=1) * (1 + 1e-12) + 1e-12
    return pts, h, pts.min(axis=1), pts.max(axis=1)


def test_halfplane_polygon_random_sets():
    rng = np.random.default_rng(0)
    pts, h, lo, hi = _cloud_sets(rng, 400)
    w, ok = halfplane_polygon(h, lo, hi, 24)
    assert ok.mean() > 0.7  # slivers may be refused
    assert np.all(np.isfinite(w))
    w = w[ok]
    assert np.all(points_in_polygons(w[:, None], pts[ok]))
    assert np.all(polygon_area(w) > 0)
    e = np.roll(w, -1, axis=1) - w
    turn = e[..., 0] * np.roll(e, -1, axis=1)[..., 1] - e[..., 1] * np.roll(e, -1, axis=1)[..., 0]
    assert np.all(turn >= 0)
    # never larger than the box (up to the outward shift)
    lo, hi = lo[ok], hi[ok]
    pad = 2e-8 * (np.abs(lo + hi).sum(axis=1) / 2 + (hi - lo).sum(axis=1) + 1)  # the outward shift
    box_area = np.prod(hi - lo + 2 * pad[:, None], axis=1)
    assert np.all(polygon_area(w) <= box_area)


def test_edge_check_has_teeth():
    """Moving one vertex inward must make the sound edge check fail."""
    rng = np.random.default_rng(1)
    pts, h, lo, hi = _cloud_sets(rng, 50)
    pts, h, lo, hi = pts[25:], h[25:], lo[25:], hi[25:]  # no slivers
    w, ok = halfplane_polygon(h, lo, hi, 24)
    assert ok.all()
    # rebuild the line labels the way halfplane_polygon does: check an untouched copy first
    d = directions(24)
    n_kept = np.array([len(np.unique(p, axis=0)) for p in w])
    e = np.roll(w, -1, axis=1) - w
    normal = np.stack([e[..., 1], -e[..., 0]], axis=2)
    line = np.argmax(normal @ d.T / (np.linalg.norm(normal, axis=2, keepdims=True) + 1e-300), axis=2)
    line_of_start = np.where(np.arange(24)[None] < n_kept[:, None] - 1, line, line[:, -1:])
    tiny = np.zeros(w.shape[0])
    assert check_edges(w, line_of_start, n_kept, h, lo, hi, tiny).all()
    centre = w.mean(axis=1, keepdims=True)
    shrunk = w.copy()
    shrunk[:, 0] = centre[:, 0] + (1 - 1e-6) * (w[:, 0] - centre[:, 0])
    shrunk[n_kept == 24, -1] = w[n_kept == 24, -1]
    pad = (np.arange(24)[None] >= n_kept[:, None])[..., None]
    shrunk = np.where(pad, shrunk[np.arange(len(w)), n_kept - 1][:, None], shrunk)
    assert not check_edges(shrunk, line_of_start, n_kept, h, lo, hi, tiny).any()


def test_engine_polygons_never_larger_than_zonotope():
    fm = CTForwardModel()
    speed = np.array([0.0, 5.0, 15.0, 25.0])
    turn = np.array([[0.0], [0.3], [-0.3], [0.1]])
    new = compute_reach_sets(fm, speed, speed + 0.1, turn, STEPS, H, degree=2)
    old = compute_reach_sets(fm, speed, speed + 0.1, turn, STEPS, H, degree=2,
                             config=ReachConfig(support_directions=0))
    assert np.all(np.isfinite(new.vertices)) and new.vertices.shape == old.vertices.shape
    a_new, a_old = polygon_area(new.vertices), polygon_area(old.vertices)
    assert np.all(a_new <= a_old) and np.all(a_new > 0)
    assert np.mean(a_new[:, 9:] < 0.95 * a_old[:, 9:]) > 0.5  # tighter at long horizons


@pytest.mark.parametrize("D", [3, 4, 6, 30])
def test_invalid_support_directions(D):
    with pytest.raises(ValueError):
        ReachConfig(support_directions=D)


def test_few_generators_fall_back_to_zonotope():
    fm = CTForwardModel()
    for g in (3, 5):
        sets = compute_reach_sets(fm, [10.0], [10.1], [[0.2]], 5, H, config=ReachConfig(max_generators=g))
        assert sets.vertices.shape[-2] == 2 * g and np.all(polygon_area(sets.vertices) > 0)


def _support(pts, D):
    return (pts @ directions(D).T).max(axis=1) * (1 + 1e-12) + 1e-12


def _arcs(rng, B, n=500):
    """Thin curved bands (B, n, 2): the shape of the short-horizon reach sets."""
    t = rng.uniform(-1, 1, (B, n))
    radius = rng.uniform(20, 200, (B, 1)) + rng.uniform(0.2, 3, (B, 1)) * rng.uniform(-0.5, 0.5, (B, n))
    angle = rng.uniform(0.2, 1.2, (B, 1)) * t + rng.uniform(0, 2 * np.pi, (B, 1))
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=2)


def test_reduced_polygon_contains_and_keeps_at_most_V():
    rng = np.random.default_rng(7)
    pts, _, lo, hi = _cloud_sets(rng, 200)
    pts = np.concatenate([pts, _arcs(rng, 50, 400)])
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    w, ok = reduced_halfplane_polygon(_support(pts, 96), lo, hi, 24)
    assert w.shape == (250, 24, 2) and np.all(np.isfinite(w))
    assert ok[50:].mean() > 0.9          # slivers (the first 50) may be refused: their tips are single points
    assert np.all(points_in_polygons(w[ok][:, None], pts[ok]))
    n_distinct = np.array([len(np.unique(p, axis=0)) for p in w[ok]])
    assert np.all((n_distinct >= 3) & (n_distinct <= 24))
    e = np.roll(w[ok], -1, axis=1) - w[ok]
    turn = e[..., 0] * np.roll(e, -1, axis=1)[..., 1] - e[..., 1] * np.roll(e, -1, axis=1)[..., 0]
    assert np.all(turn >= 0)
    # a set shrunk by 1 % about its vertex mean loses points
    c = w[ok].mean(axis=1, keepdims=True)
    shrunk = c + 0.99 * (w[ok] - c)
    assert not np.any(points_in_polygons(shrunk[:, None], pts[ok]).all(axis=1))
    # unbounded input is refused
    h = _support(pts[:4], 96)
    h[0, 5] = np.inf
    h[1, 7] = np.nan
    assert not reduced_halfplane_polygon(h, lo[:4], hi[:4], 24)[1][:2].any()


def test_reduced_polygon_follows_thin_bands():
    """Per-set lines from 96 candidates: well below the uniform 24-gon on thin curved bands, and close to the hull."""
    import shapely
    rng = np.random.default_rng(8)
    pts = _arcs(rng, 40)
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    w, ok = reduced_halfplane_polygon(_support(pts, 96), lo, hi, 24)
    u, ok_u = halfplane_polygon(_support(pts, 24), lo, hi, 24)
    assert ok.all() and ok_u.all()
    hull = np.array([shapely.MultiPoint(p).convex_hull.area for p in pts])
    assert np.all(polygon_area(w) < polygon_area(u))
    assert np.median(polygon_area(w) / hull) < 1.06 < np.median(polygon_area(u) / hull)


def test_reduced_polygon_edge_check_has_teeth():
    rng = np.random.default_rng(9)
    pts = _arcs(rng, 20)
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    h = _support(pts, 96)
    w, ok = reduced_halfplane_polygon(h, lo, hi, 24)
    assert ok.all()
    d = directions(96)
    n_kept = np.array([len(np.unique(p, axis=0)) for p in w])
    e = np.roll(w, -1, axis=1) - w
    normal = np.stack([e[..., 1], -e[..., 0]], axis=2)
    line = np.argmax(normal @ d.T / (np.linalg.norm(normal, axis=2, keepdims=True) + 1e-300), axis=2)
    line_of_start = np.where(np.arange(24)[None] < n_kept[:, None] - 1, line, line[:, -1:])
    tiny = np.zeros(len(w))
    assert check_edges(w, line_of_start, n_kept, h, lo, hi, tiny).all()
    centre = w.mean(axis=1, keepdims=True)
    shrunk = w.copy()
    shrunk[:, 0] = centre[:, 0] + (1 - 1e-6) * (w[:, 0] - centre[:, 0])
    pad = (np.arange(24)[None] >= n_kept[:, None])[..., None]
    shrunk = np.where(pad, shrunk[np.arange(len(w)), n_kept - 1][:, None], shrunk)
    assert not check_edges(shrunk, line_of_start, n_kept, h, lo, hi, tiny).any()

"""Graded fixed-wing tables (issue 10): nested steady levels of several coverages plus the manoeuvre piece."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import GRADED_BASE as BASE, GRADED_LEVELS as LEVELS
from premonitor.geometry.obstacles import ObstacleSet, box
from premonitor.reachability.zonotope import points_in_polygons
from premonitor.table import TablePredictor, precompute
from premonitor.table.build import join_levels
from premonitor.table.spec import PRESETS, TableSpec, spec_to_toml
from premonitor.table.store import ReachTable



def graded_spec(levels=LEVELS, coverages=(0.5, 0.7, 0.99)):
    return TableSpec(**BASE, forward=levels[-1], steady_levels=coverages, level_forward=tuple(levels[:-1]))


@pytest.fixture(scope="module")
def graded_table():
    return precompute(graded_spec(), workers=1)


def test_spec_round_trips_and_older_specs_keep_their_json(tmp_path):
    spec = graded_spec()
    path = tmp_path / "graded.toml"
    path.write_text(spec_to_toml(spec))
    assert TableSpec.from_toml(path) == spec
    assert TableSpec.from_dict(spec.to_dict()) == spec
    assert spec.piece_probabilities() == (0.5, 0.2, 0.05)
    for name, preset in PRESETS.items():       # no graded key in any existing spec's JSON
        assert "steady_levels" not in preset.to_json() and "level_forward" not in preset.to_json(), name
    plain = TableSpec(**BASE, forward=LEVELS[-1])
    assert graded_spec([LEVELS[-1]], (0.99,)) != plain and graded_spec([LEVELS[-1]], (0.99,)).to_json() != plain.to_json()


def test_graded_json_leaves_out_tight_sets_at_its_default():
    """Graded tables built before ``tight_sets`` existed keep their JSON (and checksum); a set value is written."""
    spec = graded_spec()
    assert "tight_sets" not in spec.to_json()
    tight = graded_spec([level + (("tight_sets", 1.0),) for level in LEVELS])
    levels_json = tight.to_dict()["level_forward"]
    assert all(f["tight_sets"] == 1.0 for f in levels_json) and tight.to_dict()["forward"]["tight_sets"] == 1.0
    assert TableSpec.from_dict(tight.to_dict()) == tight and TableSpec.from_dict(spec.to_dict()) == spec


def test_spec_validation():
    with pytest.raises(ValueError, match="non-increasing"):     # q_1 < q_2: a negative piece weight
        graded_spec([LEVELS[1], LEVELS[0], LEVELS[2]])
    with pytest.raises(ValueError, match="level_forward"):
        TableSpec(**BASE, forward=LEVELS[-1], steady_levels=(0.5, 0.99))
    with pytest.raises(ValueError, match="ascending"):
        graded_spec(coverages=(0.7, 0.5, 0.99))
    with pytest.raises(ValueError, match="mode-aware"):
        graded_spec([LEVELS[0], LEVELS[1], LEVELS[2] + (("manoeuvre_probability_turning", 0.04),)])
    with pytest.raises(ValueError, match="fixed-wing"):
        TableSpec(steady_levels=(0.99,))


def _inside(outer, inner):
    """Whether every vertex of each ``inner`` polygon lies in the matching ``outer`` (..., V, 2), exactly."""
    return np.all(points_in_polygons(outer[..., None, :, :], inner, tol=0.0), axis=-1)


def test_join_levels_nests_pieces_that_do_not_nest():
    """A wider level whose set misses part of the narrower one's: the stored piece is grown to hold it."""
    def square(x0, x1, y0, y1):    # CCW
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    def sets(*polys):
        v = np.stack(polys)[:, None, None]                               # (B=2, N=1, split=1, V, 2)
        lo = v.min(axis=-2)[:, :, 0][..., [0, 0, 1, 1]]                  # any (B, N, 4) box holding the set
        hi = v.max(axis=-2)[:, :, 0][..., [0, 0, 1, 1]]
        return SimpleNamespace(vertices=v, hull_low=lo, hull_high=hi, input_low=lo[..., :1], input_high=hi[..., :1])
    low = sets(square(-2, 2, -1, 1), square(0, 1, 0, 1))
    mid = sets(square(-1, 3, -1, 1), square(-1, 2, -1, 2))               # first: misses x < -1 of the level below
    top = sets(square(-1, 1, -5, 5), square(-3, 3, -3, 3))               # first: misses x > 1
    manoeuvre = sets(square(-10, 10, -10, 10), square(-0.5, 0.5, -0.5, 0.5))   # second: smaller than all
    assert not _inside(mid.vertices[0, 0, 0], low.vertices[0, 0, 0])     # the raw levels are not nested
    out = join_levels([low, mid, top], manoeuvre)["vertices"]            # (B, N, 4, V, 2)
    assert out.shape[2] == 4
    for j in range(1, 4):
        assert np.all(_inside(out[:, :, j], out[:, :, j - 1])), j
        raw = [mid, top, manoeuvre][j - 1].vertices[:, :, 0]
        assert np.all(_inside(out[:, :, j], raw))                        # and each level's own set
    assert np.array_equal(out[1, 0, 0, :4], low.vertices[1, 0, 0])       # the innermost piece as computed


def test_graded_table_pieces_nest(graded_table):
    v = graded_table.vertices                                             # (S, K, N, 4, V, 2)
    assert v.shape[3] == 4
    for j in range(1, 4):
        assert np.all(_inside(v[:, :, :, j], v[:, :, :, j - 1])), j


def _single_piece(table: ReachTable, piece: int) -> ReachTable:
    """The table's piece ``piece`` alone, as a one-piece table (a spec without a manoeuvre mode)."""
    spec = table.spec
    forward = tuple((k, 0.0 if k == "manoeuvre_probability" else v) for k, v in spec.forward)
    one = dataclasses.replace(spec, steady_levels=(), level_forward=(), forward=forward)
    return dataclasses.replace(table, spec=one, vertices=np.ascontiguousarray(table.vertices[:, :, :, piece:piece + 1]))


def test_graded_bound_is_the_experiment_formula(graded_table):
    """(1 - q_1) A_1 + (q_1 - q_2) A_2 + (q_2 - q_3) A_3 + q_3 A_M, A_j = sum_k w_k [piece j of k meets O]."""
    q = graded_table.spec.piece_probabilities()
    coef = [1 - q[0], q[0] - q[1], q[1] - q[2], q[2]]
    pred = TablePredictor(graded_table, noise_k=0.0)
    parts = [TablePredictor(_single_piece(graded_table, j), noise_k=0.0) for j in range(4)]
    grid = graded_table.grid_points
    rng = np.random.default_rng(3)
    state = np.array([0.0, 13.0, 0.0, 0.0])
    graded_differs = 0
    for trial in range(40):
        weights = rng.dirichlet(np.ones(len(grid)))
        x, y = rng.uniform(0, 90), rng.uniform(-45, 45)
        obstacles = ObstacleSet((box(x - 2, x + 2, y - 2, y + 2),))
        got = pred.predict(state, grid, weights, obstacles, (3, 5, 8))
        a = [p.predict(state, grid, weights, obstacles, (3, 5, 8)) for p in parts]
        want_at = sum(c * r.at_horizon for c, r in zip(coef, a))
        want_within = sum(c * r.within_horizon for c, r in zip(coef, a))
        np.testing.assert_allclose(got.at_horizon, want_at, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.within_horizon, want_within, rtol=0, atol=1e-12)
        # the graded figure is strictly between the steady-only and the all-pieces figures somewhere
        graded_differs += int(np.any((want_at > a[0].at_horizon * coef[0] + 1e-9) & (want_at < a[3].at_horizon - 1e-9)))
    assert graded_differs > 0


def test_one_level_graded_table_is_the_two_piece_table():
    plain = TableSpec(**BASE, forward=LEVELS[-1])
    one = graded_spec([LEVELS[-1]], (0.99,))
    a, b = precompute(plain, workers=1), precompute(one, workers=1)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.hull_low, b.hull_low)
    pa, pb = TablePredictor(a), TablePredictor(b)
    grid = a.grid_points
    weights = np.random.default_rng(0).dirichlet(np.ones(len(grid)))
    obstacles = ObstacleSet(tuple(box(x - 2, x + 2, y - 2, y + 2) for x, y in ((40, 0), (70, 20), (-30, 5))))
    state = np.array([0.0, 13.0, 0.0, 0.0])
    ra, rb = (p.predict(state, grid, weights, obstacles, (3, 5, 8)) for p in (pa, pb))
    assert np.array_equal(ra.at_horizon, rb.at_horizon) and np.array_equal(ra.within_horizon, rb.within_horizon)
    assert np.any(ra.at_horizon > 0)


def test_graded_online_fallback_matches_the_table(graded_table):
    """A speed outside the table is computed online with the same nested pieces."""
    pred = TablePredictor(graded_table, noise_k=0.0)
    grid = graded_table.grid_points
    weights = np.full(len(grid), 1 / len(grid))
    obstacles = ObstacleSet((box(40, 44, -2, 2), box(20, 24, 20, 24)))
    inside = pred.predict(np.array([0.0, 13.2, 0.0, 0.0]), grid, weights, obstacles, (5, 8))
    outside = pred.predict(np.array([0.0, 14.2, 0.0, 0.0]), grid, weights, obstacles, (5, 8))
    assert outside.status.value == "online_fallback"
    assert np.all(np.isfinite(outside.at_horizon)) and np.any(outside.at_horizon > 0)
    assert inside.status.value == "ok"


def test_graded_table_refuses_a_single_manoeuvre_probability(graded_table):
    with pytest.raises(ValueError, match="graded"):
        TablePredictor(graded_table, manoeuvre_probability=0.1)
    joined = TablePredictor(graded_table, manoeuvre_probability=0.0)      # pieces joined: the full weight
    grid = graded_table.grid_points
    weights = np.full(len(grid), 1 / len(grid))
    r = joined.predict(np.array([0.0, 13.0, 0.0, 0.0]), grid, weights, ObstacleSet((box(-60, 60, -60, 60),)), (8,))
    assert r.at_horizon[0, 0] == pytest.approx(1.0)


def test_calibrate_cli_levels(tmp_path, capsys):
    """``calibrate --levels`` fits every level in one run: held-out coverage per level, q non-increasing,
    each level fitted at its own coverage; the spec reads back and the single-level run is unchanged by it."""
    from premonitor.cli.main import main
    from premonitor.io.track import write_track
    from test_calibration import synthetic_flight
    paths = []
    for seed in range(3):
        track, _ = synthetic_flight(40 + seed, seconds=300, sigma_p=0.05, sigma_v=0.02, dt=0.2)
        write_track(track, tmp_path / f"flight{seed}.csv")
        paths.append(str(tmp_path / f"flight{seed}.csv"))
    out, plain = tmp_path / "graded.toml", tmp_path / "plain.toml"
    assert main(["calibrate", "--data", *paths, "--out", str(out), "--levels", "0.5,0.9", "--folds", "3"]) == 0
    text = capsys.readouterr().out
    assert text.count("steady coverage (Wilson 95%)") == 2 and "graded levels 0.5, 0.9" in text
    spec = TableSpec.from_toml(out)
    assert spec.steady_levels == (0.5, 0.9) and len(spec.level_forward) == 1
    inner, outer = spec.level_parameters()
    # (the fitted profiles need not nest, e.g. a larger top band B with a smaller first step: the build nests them)
    assert inner.turn_rate_band != outer.turn_rate_band
    assert inner.manoeuvre_probability >= outer.manoeuvre_probability > 0
    assert main(["calibrate", "--data", *paths, "--out", str(plain), "--coverage", "0.9", "--folds", "3"]) == 0
    single = TableSpec.from_toml(plain)
    assert single.steady_levels == () and single.forward == spec.forward
    assert main(["calibrate", "--data", *paths, "--out", str(out), "--levels", "0.9,0.5"]) == 2
    assert main(["calibrate", "--data", *paths, "--out", str(out), "--levels", "0.5,0.9", "--mode-aware"]) == 2


def test_batched_convex_hulls_are_qhulls():
    """The join's batched hulls (monotone chain) have Qhull's vertex sets, counter-clockwise, on random sets with
    repeated and collinear points, and the joined piece holds every vertex of both polygons."""
    from scipy.spatial import ConvexHull
    from premonitor.table.build import _enclosing, convex_hulls
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(400, 24, 2)) * rng.uniform(0.1, 100.0, size=(400, 1, 1))
    pts[:, 12:16] = pts[:, :4]                                   # repeated points (the tables' padding)
    pts[:100, :, 1] = np.round(pts[:100, :, 1])                  # many collinear points
    hulls, counts = convex_hulls(pts)
    for m in range(len(pts)):
        expected = np.unique(pts[m][ConvexHull(pts[m]).vertices], axis=0)
        got = hulls[m, :counts[m]]
        assert np.array_equal(np.unique(got, axis=0), expected) and len(got) == len(expected)
        x, y = got[:, 0], got[:, 1]
        assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0          # counter-clockwise
        assert np.all(hulls[m, counts[m]:] == got[-1])                            # padding repeats the last
    # points put on segments by arithmetic (near-duplicates, near-collinear: where hull algorithms may keep
    # either of two points a rounding apart): every point within rounding of the hull, vertices from the set
    near = pts[100:150].copy()
    near[:, 20:] = near[:, :1] + np.linspace(0, 1, 4)[:, None] * (near[:, 1:2] - near[:, :1])
    hulls, counts = convex_hulls(near)
    for m in range(len(near)):
        got = hulls[m, :counts[m]]
        assert all(np.any(np.all(v == near[m], axis=1)) for v in got)
        e = np.roll(got, -1, axis=0) - got
        side = e[:, None, 0] * (near[m][None, :, 1] - got[:, None, 1]) - e[:, None, 1] * (near[m][None, :, 0] - got[:, None, 0])
        assert side.min() >= -1e-12 * np.abs(near[m]).max() ** 2
    # a line of points has no hull: refused as before
    line = np.zeros((1, 5, 2))
    line[0, :, 0] = np.arange(5.0)
    with pytest.raises(Exception):
        convex_hulls(line)
    # _enclosing: squares whose corners poke out of the outer polygon get the hull, which holds both
    def square(c, r):
        return np.array([[c - r, -r], [c + r, -r], [c + r, r], [c - r, r]], dtype=float)
    inner = np.stack([square(0.0, 1.0), square(0.5, 1.0)])[:, None]              # (B=2, N=1, V, 2)
    outer = np.stack([square(0.0, 2.0), square(0.0, 1.2)])[:, None]
    joined, vmax = _enclosing(inner, outer)
    assert np.array_equal(joined[0, 0, :4], outer[0, 0]) and np.all(joined[0, 0, 4:] == outer[0, 0, -1])   # kept
    assert _inside(joined[1:], inner[1:]).all() and _inside(joined[1:], outer[1:]).all()

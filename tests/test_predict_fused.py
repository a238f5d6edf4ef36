"""One vehicle's prediction in one compiled call, and wide speed intervals in windows of joined cells (issue 10).

``TablePredictor.predict`` answers in one compiled call (``_predict_one``) what it answered as a batch of one
(``predict_batch``); a speed interval of more than ``max_union_cells`` cells is looked up in a window of joined
cells (:mod:`premonitor.table.joined`), in both ways.  Checked here: the two ways bit for bit on randomized
measurements (NaN, inf, bad sigmas, speeds outside the table, repeated and unsorted horizons); the window's bound
never below the cell-by-cell union's (and equal where the interval is narrow); the hulls hold their cells' vertices;
the fused monitor tick still gives the batch-of-one records where the interval is wide.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.prediction.base import PredictionStatus
from premonitor.table import TablePredictor, TableSpec, precompute
from premonitor.table.joined import fewer_vertices, hull_rows, window_of

COMMON = (("velocity_error", 0.3), ("speed_band", 1.0), ("speed_band_first_step", 0.3), ("speed_band_rate", 0.8),
          ("velocity_disturbance", 0.05))
LEVELS = [COMMON + (("turn_rate_band", 0.04), ("manoeuvre_probability", 0.5)),
          COMMON + (("turn_rate_band", 0.25), ("manoeuvre_probability", 0.05))]


@pytest.fixture(scope="module")
def tables():
    """A two-piece table (steady and manoeuvre) and a graded one (two levels and the manoeuvre piece), fine cells."""
    base = dict(speed_min=12.0, speed_max=15.0, speed_cell=0.1, inputs=(("turn_rate", -0.4, 0.4, 5),), steps=6,
                forward_kind="fixed-wing", noise_k=3.0)
    two = TableSpec(**base, forward=LEVELS[-1] + (("manoeuvre_probability", 0.1),))
    graded = TableSpec(**base, forward=LEVELS[-1], steady_levels=(0.5, 0.99), level_forward=tuple(LEVELS[:-1]))
    return {"two-piece": precompute(two, workers=1), "graded": precompute(graded, workers=1)}


def _obstacles(rng, centre, n=6):
    return ObstacleSet(tuple(square(*(centre + rng.uniform(-60, 60, 2)), rng.uniform(1, 12), f"o{i}")
                             for i in range(n)))


def _measurements(rng, n):
    """``(state, sigma, horizons)`` per measurement, bad ones mixed in."""
    out = []
    for _ in range(n):
        speed, heading = rng.uniform(11.0, 16.0), rng.uniform(-np.pi, np.pi)
        state = np.array([rng.uniform(-30, 30), speed * np.cos(heading), rng.uniform(-30, 30), speed * np.sin(heading)])
        sigma = (float(rng.uniform(0, 2)), float(rng.choice([0.05, 0.1, 0.3, 0.5, 0.8, 1.2])))
        kind = rng.integers(0, 12)
        if kind == 0:
            state[rng.integers(0, 4)] = np.nan
        elif kind == 1:
            state[3] = np.inf
        elif kind == 2:
            sigma = (sigma[0], np.nan)
        elif kind == 3:
            sigma = (-1.0, sigma[1])
        elif kind == 4:
            sigma = (None, None)
        elif kind == 5:
            sigma = None
        elif kind == 6:
            sigma = (sigma[0], 6.0)                     # velocity error above the speed: heading unknown
        elif kind == 7:
            state[[1, 3]] *= 2.0                        # a speed outside the table
        horizons = [(6,), (2, 4, 6), (6, 2, 2), (1,), (3, 3), (5, 1, 6)][rng.integers(0, 6)]
        out.append((state, sigma, horizons))
    return out


def _same_prediction(a, b):
    assert a.horizon_steps == b.horizon_steps and a.status is b.status and a.detail == b.detail
    for x, y in ((a.at_horizon, b.at_horizon), (a.within_horizon, b.within_horizon)):
        assert x.dtype == y.dtype and x.shape == y.shape
        np.testing.assert_array_equal(x, y)                         # bit for bit, NaN where NaN


@pytest.mark.parametrize("name", ["two-piece", "graded"])
@pytest.mark.parametrize("max_union_cells", [4, 0])
@pytest.mark.parametrize("online_fallback", [True, False])
def test_compiled_predict_equals_the_batch_of_one(tables, name, max_union_cells, online_fallback):
    table = tables[name]
    fast = TablePredictor(table, max_union_cells=max_union_cells, online_fallback=online_fallback)
    reference = TablePredictor(table, max_union_cells=max_union_cells, online_fallback=online_fallback)
    reference._one = None                                           # the batch-of-one way (predict_batch)
    assert fast._one is not None and fast.noise_k == 3.0 and fast._q_max > 0
    rng = np.random.default_rng(3)
    grid = table.grid_points
    statuses = set()
    measurements = _measurements(rng, 140)
    if online_fallback:
        # a finite speed outside the table (60 % of these draws) is declined by the compiled call and computed
        # online the same way in both (reach sets in Python, ~0.1 s each): 12 of them check the hand-over; every
        # other measurement (the in-table bulk, the bad ones) is kept
        outside = [i for i, (state, sigma, _) in enumerate(measurements)
                   if np.all(np.isfinite(state)) and not 12.0 <= np.hypot(state[1], state[3]) <= 15.0]
        measurements = [m for i, m in enumerate(measurements) if i not in outside[12:]]
    for state, sigma, horizons in measurements:
        weights = rng.dirichlet(np.ones(len(grid)))
        if rng.random() < 0.05:
            weights[0] = np.nan                                      # NaN weights: NaN bounds, never SAFE
        obstacles = _obstacles(rng, np.nan_to_num(state[[0, 2]], nan=0.0, posinf=0.0, neginf=0.0))
        a = fast.predict(state, grid, weights, obstacles, horizons, measurement_sigma=sigma)
        b = reference.predict(state, grid, weights, obstacles, horizons, measurement_sigma=sigma)
        _same_prediction(a, b)
        statuses.add(a.status)
        if not np.all(np.isfinite(state)):
            assert a.status is PredictionStatus.UNKNOWN and np.all(np.isnan(a.at_horizon))
    np.testing.assert_array_equal(fast.counters, reference.counters)
    expected = {PredictionStatus.OK, PredictionStatus.UNKNOWN} | \
        ({PredictionStatus.ONLINE_FALLBACK} if online_fallback else set())
    assert statuses == expected
    if max_union_cells:
        assert fast._windows and fast._windows.keys() == reference._windows.keys()    # wide intervals were asked


@pytest.mark.parametrize("name", ["two-piece", "graded"])
def test_window_bound_is_never_below_the_cell_by_cell_union(tables, name):
    table = tables[name]
    joined, cells = TablePredictor(table), TablePredictor(table, max_union_cells=0)
    rng = np.random.default_rng(11)
    grid = table.grid_points
    wide = looser = online = 0
    for _ in range(120):
        speed, heading = rng.uniform(12.5, 14.5), rng.uniform(-np.pi, np.pi)
        state = np.array([0.0, speed * np.cos(heading), 0.0, speed * np.sin(heading)])
        sv = float(rng.uniform(0.0, 0.7))
        weights = rng.dirichlet(np.ones(len(grid)))
        obstacles = _obstacles(rng, np.zeros(2), n=8)
        error = 3.0 * sv - joined.velocity_error
        low, high = (speed - error, speed + error) if error > 0 else (speed, speed)
        outside = not table.speed_edges[0] <= low <= high <= table.speed_edges[-1]
        if outside and online >= 6:
            continue                # (computed online in both, ~0.1 s a set: six of them check that)
        a = joined.predict(state, grid, weights, obstacles, (2, 4, 6), measurement_sigma=(0.5, sv))
        b = cells.predict(state, grid, weights, obstacles, (2, 4, 6), measurement_sigma=(0.5, sv))
        assert a.status is b.status and a.detail == b.detail
        if outside:
            online += 1
            assert a.status is PredictionStatus.ONLINE_FALLBACK
            _same_prediction(a, b)                                     # computed online in both
            continue
        if table.speed_cell(high) - table.speed_cell(low) + 1 <= joined.max_union_cells:
            _same_prediction(a, b)                                     # cell by cell in both
            continue
        wide += 1
        assert a.status is PredictionStatus.OK
        assert np.all(a.at_horizon >= b.at_horizon) and np.all(a.within_horizon >= b.within_horizon)
        looser += int(np.any(a.at_horizon > b.at_horizon))
    assert wide > 30 and looser > 0                                    # the windows were used, and are looser


def test_hulls_hold_their_cells_vertices_and_fewer_vertices_hold_the_hulls():
    rng = np.random.default_rng(5)
    verts = rng.normal(size=(7, 30, 9, 2)) * rng.uniform(0.1, 100, size=(1, 30, 1, 1))
    verts[:, :3] = 1.0                                                 # degenerate rows: one point, repeated
    verts[:, 3, :, 1] = 2.0                                            # a segment
    for start, stop in ((0, 7), (2, 5), (4, 5)):
        hulls = hull_rows(verts, start, stop)
        for r in range(verts.shape[1]):
            points = verts[start:stop, r].reshape(-1, 2)
            hull = hulls[r]
            distinct = [hull[0]] + [q for i, q in enumerate(hull[1:], 1) if np.any(q != hull[i - 1])]
            if r >= 4:
                qhull = ConvexHull(points)
                assert {tuple(p) for p in distinct} == {tuple(p) for p in points[qhull.vertices]}
            # counter-clockwise and convex; every input point inside (cross products >= 0 up to rounding)
            d = np.array(distinct)
            for i in range(len(d)):
                a, b = d[i], d[(i + 1) % len(d)]
                cross = (b[0] - a[0]) * (points[:, 1] - a[1]) - (b[1] - a[1]) * (points[:, 0] - a[0])
                assert np.all(cross >= -1e-9 * np.max(np.abs(points)) ** 2)
        for most in (3, 5, 8):
            fewer = fewer_vertices(hulls, most)
            assert fewer.shape[1] <= max(most, 3)
            for r in range(verts.shape[1]):
                points = verts[start:stop, r].reshape(-1, 2)
                d = [fewer[r, 0]] + [q for i, q in enumerate(fewer[r, 1:], 1) if np.any(q != fewer[r, i - 1])]
                while len(d) > 1 and np.all(d[-1] == d[0]):
                    d.pop()
                d = np.array(d)
                scale = np.max(np.abs(d)) + 1.0
                for i in range(len(d) if len(d) > 2 else 0):     # holds every input point, convex
                    a, b = d[i], d[(i + 1) % len(d)]
                    cross = (b[0] - a[0]) * (points[:, 1] - a[1]) - (b[1] - a[1]) * (points[:, 0] - a[0])
                    assert np.all(cross >= -1e-9 * scale ** 2)
                    c = d[(i + 2) % len(d)]
                    assert (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) >= -1e-9 * scale ** 2
    nan = verts.copy()
    nan[3, 5, 2, 0] = np.nan
    assert hull_rows(nan, 0, 7).shape[0] == 0 and hull_rows(nan, 4, 7).shape[0] == 30


def test_windows_hold_their_intervals():
    for n_cells in (9, 30, 280):
        for c0 in range(n_cells):
            for c1 in range(c0, n_cells):
                start, stop = window_of(c0, c1, n_cells)
                assert 0 <= start <= c0 <= c1 < stop <= n_cells
                if c1 - c0 + 1 >= 5:                            # (windows are asked for more than 4 cells)
                    assert stop - start < 2 * (c1 - c0 + 1) or (start, stop) == (0, n_cells)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_fused_monitor_tick_with_wide_intervals_equals_the_batch_of_one(tables):
    from test_monitor_fused import _assert_same, _ticks

    from premonitor.estimation.grid import FilterConfig, GridBayesFilter, InputGrid
    from premonitor.models import CoordinatedTurn
    from premonitor.monitor import Monitor, MonitorConfig
    rng = np.random.default_rng(2)
    obstacles = ObstacleSet(tuple(square(*rng.uniform(-100, 100, 2), rng.uniform(5, 20), f"o{i}") for i in range(8)))
    table = tables["two-piece"]

    def make():
        return Monitor(GridBayesFilter(CoordinatedTurn(), InputGrid(table.grid_points), FilterConfig()),
                       TablePredictor(table), obstacles, MonitorConfig(horizons=(0.8, 1.6, 2.4)))
    fused, reference = make(), make()
    assert fused._fused is not None
    reference._fused = None
    # wide: 3 x 0.45 - 0.3 = 1.05 m/s, 22 cells; speeds near the table's middle keep most intervals inside it (the
    # windows answer 28 ticks, 4 windows), the bad ticks and sped-up ones still go online or unknown
    for row in _ticks(4, n=80, speeds=(13.1, 13.9)):
        sv = row["sv"] if row["sv"] is not None else 0.45
        args = (row["t"], row["x"], row["y"], row["vx"], row["vy"], row["sp"], sv)
        _assert_same(fused.update(*args), reference.update(*args))
    assert fused.predictor._windows
    np.testing.assert_array_equal(fused.predictor.counters, reference.predictor.counters)


# ---------------------------------------------------------------- nested pieces decided by bisection
def _kernel_args(predictor, pieces):
    """``lookup_bounds``' table arguments of ``predictor``'s pieces ``pieces`` (a piece may repeat: coinciding
    sets), with and without lookup grids."""
    from premonitor.table.kernels import edge_counts, step_unions
    from premonitor.table.predictor import _lookup_grids, _quick_answers
    n, k, p = predictor._shape
    chosen = []
    for a in predictor.set_arrays:
        b = a.reshape(a.shape[0], n, k, p, *a.shape[2:])[:, :, :, list(pieces)]
        chosen.append(np.ascontiguousarray(b.reshape(a.shape[0], n * k * len(pieces), *a.shape[2:])))
    chosen = tuple(chosen)
    shape = (n, k, len(pieces))
    edges = edge_counts(chosen[1].reshape(-1, chosen[1].shape[2], 2)).reshape(chosen[1].shape[0], -1)
    common = (*chosen, edges, *step_unions(chosen[3], chosen[4], chosen[5], n, k * len(pieces), len(pieces)),
              *_quick_answers(chosen, edges, shape))
    return common, _lookup_grids(chosen, edges, shape)


@pytest.mark.parametrize("name, pieces", [("graded", (0, 1, 2)), ("two-piece", (0, 1)), ("graded", (0, 0, 1, 2)),
                                          ("graded", (0, 1, 1, 2, 2)), ("graded", (2, 2, 2, 2)),
                                          ("two-piece", (0, 0, 0, 1))])
def test_nested_bisection_equals_every_piece_tested(tables, name, pieces):
    """The kernel decides nested pieces by bisection (``nested_order``: a piece that meets implies the outer ones
    meet, one apart that the inner ones are apart); every piece tested on its own (``nested=False``) must give the
    same answer for every (grid point, piece, step, obstacle), with and without lookup grids.  Weights 2^-i make
    each sum exact in any order, so equal sums are equal answers; repeated pieces are sets that coincide."""
    from premonitor.table.kernels import batch_bounds, lookup_bounds, nested_order
    predictor = TablePredictor(tables[name])
    common, grids = _kernel_args(predictor, pieces)
    n, k, _ = predictor._shape
    g = len(pieces)
    assert sorted(nested_order(g).tolist()) == list(range(g)) and nested_order(g)[0] == g - 1
    weights = np.ldexp(1.0, -1 - np.arange(k * g)).reshape(1, k, g)          # bit k g + piece: exact sums
    rng = np.random.default_rng(17)
    asked = met = 0
    for trial in range(150):
        speed, heading = rng.uniform(12.2, 14.8), rng.uniform(-np.pi, np.pi)
        cell = tables[name].speed_cell(speed)
        c1 = min(cell + int(rng.integers(0, 3)), len(tables[name].speed_edges) - 2)
        spread = [8.0, 30.0, 80.0][trial % 3]
        world = _obstacles(rng, np.zeros(2), n=int(rng.integers(1, 9))).vertices * rng.uniform(0.2, 1.0)
        world = world + rng.uniform(-spread, spread, 2)
        at_steps = np.unique(rng.integers(1, n + 1, size=int(rng.integers(1, 4))))
        n_within = int(rng.choice([0, n, int(rng.integers(1, n + 1))]))
        grow = float(rng.choice([0.0, rng.uniform(0, 3)]))
        sine = float(rng.choice([0.0, rng.uniform(0, 0.05)]))
        state = (np.zeros(1, dtype=np.int64), np.array([cell]), np.array([c1]), np.zeros(1), np.zeros(1),
                 np.array([np.cos(heading)]), np.array([np.sin(heading)]), np.array([grow]), np.array([sine]))
        answers = []
        for nested in (True, False):
            for grid in (True, False):
                at = np.full((1, at_steps.size, world.shape[0]), np.nan)
                within = np.full((1, n_within, world.shape[0]), np.nan)
                counters = np.zeros(7, dtype=np.int64)
                if grid:
                    lookup_bounds(*common, *grids, k, g, True, nested, world, *state, weights, at_steps, n_within,
                                  np.ones(n_within, dtype=bool), np.nan, at, within, counters)
                else:
                    batch_bounds(*common, k, g, True, nested, world, *state, weights, at_steps, n_within,
                                 np.ones(n_within, dtype=bool), np.nan, at, within, counters)
                answers.append((at, within))
        for at, within in answers[1:]:
            np.testing.assert_array_equal(at, answers[0][0])
            np.testing.assert_array_equal(within, answers[0][1])
        asked += answers[0][0].size
        met += int(np.count_nonzero(answers[0][0]))
        if len(set(pieces)) == len(pieces):         # nested, distinct: some grid point meets an outer piece only
            bits = (answers[0][0] * 2.0 ** (k * g)).astype(np.int64)
            for kk in range(k):
                outer = (bits >> (k * g - 1 - (kk * g + g - 1))) & 1
                inner = (bits >> (k * g - 1 - kk * g)) & 1
                assert np.all(inner <= outer)                                # nested: inner meets => outer meets
    assert 0 < met < asked                                                   # both answers were given

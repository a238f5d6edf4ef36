"""The lookup kernel on a fleet: every vehicle's bounds are its own exact first meetings, whatever the order.

Random fleets over several speed cells (vehicles with one cell and with cell ranges, obstacles grown for some),
both questions (at-horizon steps and every step of the within-horizon question, every step exact, and lazily: exact
at the at-steps, the same times to violation), the vehicles given to
:func:`~premonitor.table.kernels.lookup_bounds` in a shuffled order.  Each vehicle's bounds must be, bit for bit,
those of the same vehicle asked alone and of the kernel without lookup grids, and the float sums, in the documented
order, of the weights whose sets meet the obstacle (exact rational test per set, the obstacle in the vehicle's body
frame as the kernel forms it).  A kernel whose answer depended on the other vehicles, on the visiting order or on
where a row was written, or whose exact test, witnesses, grids or sums gave another answer, fails here.
"""

from __future__ import annotations

import numpy as np

from premonitor.geometry.predicates import convex_polygons_meet_exact
from premonitor.monitor.alerts import time_to_violation
from premonitor.table.kernels import batch_bounds, body_obstacles, edge_counts, grow_obstacles, lookup_bounds, step_unions
from premonitor.table.predictor import _lookup_grids, _quick_answers, _set_arrays
from test_kernel_certificates import distinct, fractions, obstacles_around, random_sets

CELLS, STEPS, K = 3, 4, 8
AT_STEPS = np.array([2, 4])


def fleet(rng, n_v=14, n_o=6):
    """Sets ``(CELLS, STEPS * K, V, 2)``, world obstacles and the vehicles' arguments of the kernel."""
    sets = random_sets(rng, CELLS * STEPS * K, 0.0, size=20.0, vertices=10).reshape(CELLS, STEPS * K, -1, 2)
    sets[..., 0] += np.repeat(np.arange(STEPS) * 9.0, K)[None, :, None]          # steps move on
    world = obstacles_around(rng, sets.reshape(-1, *sets.shape[-2:]), n_o, 0.0)
    c0 = rng.integers(0, CELLS, n_v)
    c1 = np.minimum(c0 + rng.integers(0, 2, n_v), CELLS - 1)                    # one cell or two
    heading = rng.normal(0.0, 0.25, n_v)
    vehicles = dict(c0=c0, c1=c1, x0=rng.normal(0.0, 2.0, n_v), y0=rng.normal(0.0, 2.0, n_v),
                    cs=np.cos(heading), sn=np.sin(heading),
                    grow=np.where(rng.random(n_v) < 0.3, 0.4, 0.0), sine=np.where(rng.random(n_v) < 0.2, 0.01, 0.0))
    weights = rng.dirichlet(np.ones(K), n_v)[:, :, None]
    weights[rng.integers(n_v), rng.integers(K), 0] = 3e-60
    return sets, world, vehicles, weights


def bounds(sets, world, vehicles, weights, rows, with_grids=True, lazy=False, threshold=np.nan):
    """``(at, within, counters)`` of the kernel for the vehicles ``rows`` (every step asked: within; ``lazy``: only
    the at-steps' within bounds exact, and the time to violation of ``threshold``)."""
    arrays = _set_arrays(sets)
    edges = edge_counts(arrays[1].reshape(-1, *arrays[1].shape[-2:])).reshape(sets.shape[:2])
    unions = step_unions(arrays[3], arrays[4], arrays[5], STEPS, K, 1)
    quick = _quick_answers(arrays, edges, (STEPS, K, 1))
    n_v, n_o = weights.shape[0], world.shape[0]
    at = np.full((n_v, len(AT_STEPS), n_o), -1.0)
    within = np.full((n_v, STEPS, n_o), -1.0)
    v = vehicles
    rest = (K, 1, False, False, np.ascontiguousarray(world), np.asarray(rows, dtype=np.int64), v["c0"], v["c1"],
            v["x0"], v["y0"], v["cs"], v["sn"], v["grow"], v["sine"], np.ascontiguousarray(weights), AT_STEPS, STEPS,
            np.zeros(STEPS, dtype=bool) if lazy else np.ones(STEPS, dtype=bool), threshold, at, within)
    counters = np.zeros(7, dtype=np.int64)
    if with_grids:
        lookup_bounds(*arrays, edges, *unions, *quick, *_lookup_grids(arrays, edges, (STEPS, K, 1)), *rest, counters)
    else:
        batch_bounds(*arrays, edges, *unions, *quick, *rest, counters[:5])
    return at, within, counters


def test_fleet_bounds_are_each_vehicles_exact_first_meetings_in_any_order():
    rng = np.random.default_rng(12)
    counters = np.zeros(7, dtype=np.int64)
    met = apart = 0
    for trial in range(3):
        sets, world, vehicles, weights = fleet(rng)
        n_v = weights.shape[0]
        order = rng.permutation(n_v)
        at, within, c = bounds(sets, world, vehicles, weights, order)
        counters += c
        assert np.all(at >= 0.0) and np.all(within >= 0.0)                     # every row written
        at_sorted, within_sorted, _ = bounds(sets, world, vehicles, weights, np.sort(order))
        at_plain, within_plain, _ = bounds(sets, world, vehicles, weights, order, with_grids=False)
        assert np.array_equal(at, at_sorted) and np.array_equal(within, within_sorted), trial
        assert np.array_equal(at, at_plain) and np.array_equal(within, within_plain), trial
        # lazy within steps, the fleet's way: exact at the at-steps, the same times to violation, in any order
        for theta in rng.permutation(np.unique(within[within > 0]))[:6]:
            at_lazy, within_lazy, _ = bounds(sets, world, vehicles, weights, order, lazy=True, threshold=theta)
            assert np.array_equal(at_lazy, at) and np.array_equal(within_lazy[:, AT_STEPS - 1], within[:, AT_STEPS - 1])
            assert np.all(within_lazy >= within), (trial, theta)
            assert np.array_equal(time_to_violation(within_lazy, 1.0, theta), time_to_violation(within, 1.0, theta),
                                  equal_nan=True), (trial, theta)
        rows = sets.reshape(CELLS, STEPS, K, *sets.shape[-2:])
        for v in order:
            alone_at, alone_within, _ = bounds(sets, world, vehicles, weights, [v])
            assert np.array_equal(alone_at[v], at[v]) and np.array_equal(alone_within[v], within[v]), (trial, v)
            p = {name: a[v] for name, a in vehicles.items()}
            grown = world
            if p["grow"] > 0.0 or p["sine"] > 0.0:
                grown = grow_obstacles(np.ascontiguousarray(world), p["x0"], p["y0"], p["grow"], p["sine"])
            ob = body_obstacles(np.ascontiguousarray(grown), p["x0"], p["y0"], p["cs"], p["sn"])[0]
            for o in range(world.shape[0]):
                shape = fractions(distinct(ob[o]))
                meets = np.array([[any(convex_polygons_meet_exact(fractions(distinct(rows[cell, n, j])), shape)
                                       for cell in range(p["c0"], p["c1"] + 1)) for j in range(K)]
                                  for n in range(STEPS)])
                met += int(meets.sum())
                apart += int((~meets).sum())
                for n in range(STEPS):                  # grid points ascending from 0.0, met by step n + 1
                    total = 0.0
                    for j in range(K):
                        if meets[:n + 1, j].any():
                            total += weights[v, j, 0]
                    assert within[v, n, o] == total, (trial, v, o, n)
                for h, n in enumerate(AT_STEPS):
                    total = 0.0
                    for j in range(K):
                        if meets[n - 1, j]:
                            total += weights[v, j, 0]
                    assert at[v, h, o] == total, (trial, v, o, n)
    # every path was taken: grid answers both ways, witnesses, support certificates, exact tests; both answers
    assert counters[2] > 20 and counters[3] > 20 and counters[4] > 5 and counters[5] > 50 and counters[6] > 50
    assert met > 100 and apart > 100

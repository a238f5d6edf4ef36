"""The turn-drift dynamic program (reachability.heading, issue 11): its cell values bound every sampled
path from above and are close to the best; the position bound contains costate-extreme and random
trajectories (the v = 0 cell included, where the sector bound gives up) and a shrunk bound fails."""

from __future__ import annotations

import numpy as np
import pytest

from premonitor.models import NUMPY_OPS, CTForwardModel
from premonitor.models.ctheading import CTHeadingForwardModel
from premonitor.reachability.extremes import ct_extreme_points, drift_sequences
from premonitor.reachability.heading import (SplitTurnDriftSupport, TurnDriftSupport, drift_position_support,
                                            split_drift_position_support)
from premonitor.reachability.support import directions
from test_reach_sim import simulate

H, DRIFT, W = 0.4, 0.045, 0.3


def _path_sums(alpha, omega0, drifts):
    """Exact unit-speed path sums ``sum_i h sinc(a_i / 2) cos(alpha + psi_{i-1} + a_i / 2)`` per sequence."""
    S, r = drifts.shape
    omega = omega0[:, None] + DRIFT * np.concatenate([np.zeros((S, 1)), np.cumsum(drifts, axis=1)[:, :-1]], axis=1)
    a = H * omega
    psi = np.concatenate([np.zeros((S, 1)), np.cumsum(a, axis=1)[:, :-1]], axis=1)
    return (H * NUMPY_OPS.sinc(a / 2) * np.cos(alpha[:, None] + psi + a / 2)).sum(axis=1)


@pytest.fixture(scope="module")
def small_program():
    angles = np.array([0.0, 1.0, -2.5, 3.0])
    return TurnDriftSupport(H, DRIFT, 1.0, 6, angles, alpha_cells=2048, rows_per_drift=8), angles


def test_cells_bound_sampled_paths_and_are_close(small_program):
    tds, angles = small_program
    rng = np.random.default_rng(0)
    n_rows = tds.columns.shape[2]
    for r in (1, 3, 6):
        for j, alpha in enumerate(angles):
            S = 4000
            k = rng.integers(tds.k0 - 60, tds.k0 + 60, S)                 # rows within +-0.34 rad/s
            omega0 = tds.omega_low[k] + rng.uniform(0, 1, S) * (tds.omega_high[k] - tds.omega_low[k])
            u = rng.uniform(-1, 1, (S, r))
            u[: S // 2] = np.sign(u[: S // 2])
            al = alpha + rng.uniform(-1e-9, 1e-9, S)
            sums = _path_sums(al, omega0, u)
            bound = tds.columns[r, j, k]
            assert np.all(sums <= bound), (r, alpha, (sums - bound).max())
            # not vacuous: the best bang-bang path from the row's middle is within 0.02 m per m/s
            mid = tds.k0 + 10
            best = _path_sums(np.full(S, alpha), np.full(S, 0.5 * (tds.omega_low[mid] + tds.omega_high[mid])), u).max()
            assert tds.columns[r, j, mid] - best < 0.02 * r, (r, alpha)
    assert n_rows == 2 * tds.k0


def test_shrunk_program_fails(small_program):
    tds, angles = small_program
    rng = np.random.default_rng(1)
    S = 4000
    u = np.sign(rng.uniform(-1, 1, (S, 6)))
    k = np.full(S, tds.k0 + 3)
    omega0 = 0.5 * (tds.omega_low[k] + tds.omega_high[k])
    sums = _path_sums(np.full(S, angles[1]), omega0, u)
    assert sums.max() > tds.columns[6, 1, k[0]] - 0.03 * abs(tds.columns[6, 1, k[0]])


CELLS = [(0.0, 0.0), (0.0, 0.6), (2.0, -0.6), (2.0, 0.0), (29.9, 0.6), (29.9, -0.06), (12.5, 0.001), (6.0, 0.3)]


@pytest.fixture(scope="module")
def reached():
    fm = CTForwardModel()
    rng = np.random.default_rng(11)
    dirs = directions(24)
    dr = drift_sequences(15, rng, n_two_switch=150, n_random=60)
    return dirs, [ct_extreme_points(fm, v, v + 0.1, om, 15, H, dirs, dr) for v, om in CELLS]


@pytest.mark.parametrize("k", [0, 4, 9, 14])
def test_position_bound_contains_extremes_and_random(reached, k):
    dirs, ext = reached
    fm = CTHeadingForwardModel()
    low = np.array([fm.initial_box(v, v + 0.1)[0] for v, _ in CELLS])
    high = np.array([fm.initial_box(v, v + 0.1)[1] for v, _ in CELLS])
    omega0 = np.array([om for _, om in CELLS])
    bound = drift_position_support(k, low, high, omega0, dirs, H, DRIFT, W)
    assert np.all(np.isfinite(bound))
    rng = np.random.default_rng(k)
    pos, _ = simulate(fm, low, high, omega0[:, None], k + 1, H, 2000, rng)
    for b in range(len(CELLS)):
        pts = np.concatenate([ext[b][k], pos[k, b]])
        assert np.all(pts @ dirs.T <= bound[b]), (CELLS[b], k)
        # a bound shrunk by 3 % of the reached extent fails somewhere (extreme points touch it)
    reach = np.array([(ext[b][k] @ dirs.T).max(axis=0) for b in range(len(CELLS))])
    extent = reach + np.roll(reach, dirs.shape[0] // 2, axis=1)
    shrunk = bound - 0.03 * extent
    assert np.any(reach > shrunk)


def test_tighter_than_sector_bound_where_the_sectors_wrap():
    fm = CTHeadingForwardModel()
    dirs = directions(24)
    low, high = fm.initial_box(29.9, 30.0)
    sector = fm.sector_support(14, low[None], high[None], np.array([[0.6]]), dirs)[0]
    program = drift_position_support(14, low[None], high[None], np.array([0.6]), dirs, H, DRIFT, W)[0]
    assert np.all(fm.position_support(14, low[None], high[None], np.array([[0.6]]), dirs)[0] <= sector)
    assert np.mean(program < sector) > 0.8 and np.max(sector - program) > 20.0


def test_beyond_the_table_is_no_bound():
    tds = TurnDriftSupport(H, DRIFT, 0.2, 3, [0.0], alpha_cells=512, rows_per_drift=4)
    assert np.isinf(tds.columns[3, 0, 0]) and np.isinf(tds.columns[3, 0, -1])
    assert np.isfinite(tds.columns[3, 0, tds.k0])
    with pytest.raises(ValueError):
        TurnDriftSupport(H, DRIFT, 10.0, 3, [0.0])


def test_batched_hook_matches_the_per_step_bounds():
    fm = CTHeadingForwardModel()
    dirs = directions(24)
    rng = np.random.default_rng(4)
    v = rng.uniform(0, 30, 40)
    v[:3] = 0.0
    low = np.array([fm.initial_box(a, a + 0.1)[0] for a in v])
    high = np.array([fm.initial_box(a, a + 0.1)[1] for a in v])
    u0 = rng.uniform(-0.6, 0.6, (40, 1))
    batched = fm.position_support_steps(15, low, high, u0, dirs)
    sector = fm.sector_support_steps(15, low, high, u0, dirs)
    for k in (0, 6, 14):
        assert np.array_equal(sector[k], fm.sector_support(k, low, high, u0, dirs))
        assert np.array_equal(batched[k], fm.position_support(k, low, high, u0, dirs))


# --- the program split by the turn rate split_layers steps before the end (couples the terms) ---

def _paths(omega0, drifts):
    """Turn rates ``Omega_0 .. Omega_{r-1}`` of each sequence (``(S, r)``) and its exact path sums at angle 0."""
    S, r = drifts.shape
    return omega0[:, None] + DRIFT * np.concatenate([np.zeros((S, 1)), np.cumsum(drifts, axis=1)[:, :-1]], axis=1)


def test_split_classes_bound_their_sampled_paths_and_are_close():
    angles = np.array([0.0, 1.0, -2.5])
    s = SplitTurnDriftSupport(H, DRIFT, 1.0, 7, angles, split_layers=3, group_rows=3, alpha_cells=1024,
                              rows_per_drift=4)
    rng = np.random.default_rng(5)
    S = 3000

    def group_of(omega):   # the group of the (lower) row holding omega; on a row edge both rows hold it
        return np.searchsorted(s.group_starts, s.rows(omega, omega)[0], side="right") - 1

    for r in (4, 7):
        k = rng.integers(s.k0 - 30, s.k0 + 30, S)
        omega0 = s.omega_low[k] + rng.uniform(0, 1, S) * (s.omega_high[k] - s.omega_low[k])
        u = rng.uniform(-1, 1, (S, r))
        u[: S // 2] = np.sign(u[: S // 2])
        g_of = group_of(_paths(omega0, u)[:, r - 3])      # the class: Omega_t, t = r - split_layers steps on
        for j, alpha in enumerate(angles):
            sums = _path_sums(np.full(S, alpha), omega0, u)
            assert np.all(sums <= s.full[r, j, k])
            own = np.array([s.column(g, r)[j, kk] for g, kk in zip(g_of, k)])
            assert np.all(sums <= own), (r, alpha, (sums - own).max())
        # close: from one start, each well-sampled class's bound is within 0.05 m per step of its best path
        mid = s.k0 + 5
        om = np.full(S, 0.5 * (s.omega_low[mid] + s.omega_high[mid]))
        g_mid = group_of(_paths(om, u)[:, r - 3])
        sums = _path_sums(np.zeros(S), om, u)
        checked = 0
        for g in np.unique(g_mid):
            if np.sum(g_mid == g) >= 50:
                assert s.column(g, r)[0, mid] - sums[g_mid == g].max() < 0.05 * r, (r, g)
                checked += 1
        assert checked >= 2
    # a class that no path from the start reaches is -inf (4 steps, split 1 step on: rows within K of the start)
    far = group_of(np.array([s.omega_low[s.k0 + 20]]))[0]
    assert s.column(far, 4)[0, s.k0] == -np.inf and s.column(group_of(np.array([s.omega_low[s.k0]]))[0], 4)[0, s.k0] > 0


def test_split_position_bound_contains_extremes_and_random_and_is_tighter(reached):
    dirs, ext = reached
    fm = CTHeadingForwardModel()
    low = np.array([fm.initial_box(v, v + 0.1)[0] for v, _ in CELLS])
    high = np.array([fm.initial_box(v, v + 0.1)[1] for v, _ in CELLS])
    omega0 = np.array([om for _, om in CELLS])
    assert np.all(np.isinf(split_drift_position_support(4, low, high, omega0, dirs, H, DRIFT, W)))   # n <= 5
    for k in (7, 14):
        bound = split_drift_position_support(k, low, high, omega0, dirs, H, DRIFT, W)
        assert np.all(np.isfinite(bound))
        rng = np.random.default_rng(100 + k)
        pos, _ = simulate(fm, low, high, omega0[:, None], k + 1, H, 2000, rng)
        for b in range(len(CELLS)):
            pts = np.concatenate([ext[b][k], pos[k, b]])
            assert np.all(pts @ dirs.T <= bound[b]), (CELLS[b], k)
        reach = np.array([(ext[b][k] @ dirs.T).max(axis=0) for b in range(len(CELLS))])
        extent = reach + np.roll(reach, dirs.shape[0] // 2, axis=1)
        assert np.any(reach > bound - 0.03 * extent)                   # shrunk by 3 %: fails somewhere
    # the slow, hard-turning cell (v 2, Omega0 -0.6) at step 15: the coupling takes metres off the unsplit program
    unsplit = drift_position_support(14, low, high, omega0, dirs, H, DRIFT, W)
    assert np.max(unsplit[2] - bound[2]) > 2.0


def test_model_cap_is_the_smallest_of_its_bounds():
    fm = CTHeadingForwardModel()
    dirs = directions(24)
    low, high = fm.initial_box(2.0, 2.1)
    u0 = np.array([[0.54]])
    cap = fm.position_support(14, low[None], high[None], u0, dirs)
    bounds = [fm.sector_support(14, low[None], high[None], u0, dirs),
              drift_position_support(14, low[None], high[None], u0[:, 0], dirs, H, DRIFT, W)]
    bounds += [split_drift_position_support(14, low[None], high[None], u0[:, 0], dirs, H, DRIFT, W, split_layers=s)
               for s in fm.split_layers]
    assert np.array_equal(cap, np.minimum.reduce(bounds))
    # each split helps somewhere here: no one of them alone gives the cap
    assert all(np.any(b > cap) for b in bounds[2:])

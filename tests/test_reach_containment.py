"""Soundness of the reach sets by simulation containment (the issue's containment test).

Every simulated position must lie in the union of the step's polygons and every
state in the step's interval hull, for random cells across speeds, the turn-rate
grid (0 and both ends included) and all three degrees, with disturbance
sequences at the bounds' vertices (bang-bang, constant sign, alternating) and in
the interior.
"""

from __future__ import annotations

import numpy as np
import pytest

from premonitor.models import CTForwardModel, DubinsForwardModel
from premonitor.reachability import compute_reach_sets, interval_reach, points_in_polygons
from test_reach_sim import simulate

H = 0.4
STEPS = 15
TURN_GRID = np.linspace(-0.3, 0.3, 21)  # includes exactly 0 and both ends


def _check(fm, sets, lo, hi, u0, n_traj, rng, interval=None):
    pos, states = simulate(fm, lo, hi, u0, STEPS, H, n_traj, rng)
    for k in range(STEPS):
        inside = points_in_polygons(sets.vertices[:, k], pos[k])
        assert inside.all(), f"step {k + 1}: {np.count_nonzero(~inside)} positions outside"
        s = np.moveaxis(states[k], 0, -1)  # (cells, traj, n_state)
        assert np.all(s >= sets.hull_low[:, k, None, :]), f"step {k + 1}: state below hull"
        assert np.all(s <= sets.hull_high[:, k, None, :]), f"step {k + 1}: state above hull"
        if interval is not None:
            assert np.all(s >= interval.hull_low[:, k, None, :]) and np.all(s <= interval.hull_high[:, k, None, :])


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_ct_containment(degree):
    rng = np.random.default_rng(100 + degree)
    n = 70  # 210 cells over the three degrees
    speed = rng.uniform(0.0, 29.9, n)
    speed[:3] = [0.0, 15.0, 29.9]
    turn = rng.choice(TURN_GRID, n)
    turn[:3] = [0.0, -0.3, 0.3]
    fm = CTForwardModel()
    sets = compute_reach_sets(fm, speed, speed + 0.1, turn[:, None], STEPS, H, degree=degree)
    lo, hi = sets.initial_low, sets.initial_high
    iv = interval_reach(fm, speed, speed + 0.1, turn[:, None], STEPS, H)
    _check(fm, sets, lo, hi, sets.initial_inputs, 2000, rng, iv)


def test_ct_containment_split():
    rng = np.random.default_rng(7)
    speed = np.array([0.0, 5.0, 15.0, 25.0, 29.9, 20.0])
    turn = np.array([0.0, 0.3, -0.3, 0.0, 0.1, 0.1])
    fm = CTForwardModel()
    for degree, split in [(2, 3), (3, 2)]:
        sets = compute_reach_sets(fm, speed, speed + 0.1, turn, STEPS, H, degree=degree, split=split)
        assert sets.vertices.shape[2] == split
        _check(fm, sets, sets.initial_low, sets.initial_high, sets.initial_inputs, 3000, rng)


def test_dubins_containment():
    rng = np.random.default_rng(11)
    n = 24
    speed = rng.uniform(0.0, 10.0, n)
    u = rng.choice(np.linspace(-0.5, 0.5, 5), size=(n, 2))
    fm = DubinsForwardModel()
    for degree in (1, 2, 3):
        sets = compute_reach_sets(fm, speed, speed + 0.1, u, STEPS, H, degree=degree)
        _check(fm, sets, sets.initial_low, sets.initial_high, sets.initial_inputs, 1000, rng)


def test_containment_check_can_fail():
    """Shrinking the sets slightly must make the same check fail (the test has teeth)."""
    rng = np.random.default_rng(3)
    fm = CTForwardModel()
    speed = np.array([20.0])
    sets = compute_reach_sets(fm, speed, speed + 0.1, [[0.1]], STEPS, H, degree=2)
    pos, _ = simulate(fm, sets.initial_low, sets.initial_high, sets.initial_inputs, STEPS, H, 4000, rng)
    k = 2
    v = sets.vertices[:, k]
    centre = v.mean(axis=-2, keepdims=True)
    shrunk = centre + 0.7 * (v - centre)
    assert not points_in_polygons(shrunk, pos[k]).all()

"""Regression guard for tightness: enclosures within stated factors of sampled sets.

Factors are the measured values (degree 2, no split, 20000 samples, seed 0) plus
about 15%; a change that loosens the sets by more fails here.  Soundness is
checked elsewhere (containment); here ratios must also stay >= 1.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from premonitor.models import CTForwardModel
from premonitor.reachability import compute_reach_sets
from test_reach_sim import simulate

# (speed, turn rate): {step: (max hull-width ratio x, y; max polygon-area ratio)}
FACTORS = {
    (20.0, 0.1): {5: (1.18, 1.16, 1.37), 10: (1.51, 1.29, 2.4), 15: (2.41, 1.97, 6.8)},
    (15.0, 0.0): {5: (1.2, 1.16, 1.26), 10: (1.58, 1.25, 2.0), 15: (2.43, 1.8, 5.0)},
}


@pytest.mark.parametrize("cell", list(FACTORS))
def test_tightness_guard(cell):
    speed, omega = cell
    fm = CTForwardModel()
    sets = compute_reach_sets(fm, [speed], [speed + 0.1], [[omega]], 15, 0.4, degree=2)
    rng = np.random.default_rng(0)
    pos, _ = simulate(fm, sets.initial_low, sets.initial_high, sets.initial_inputs, 15, 0.4, 20000, rng)
    results = []
    for k, (fx, fy, fa) in FACTORS[cell].items():
        p = pos[k - 1][0]
        wx = (sets.hull_high[0, k - 1, 0] - sets.hull_low[0, k - 1, 0]) / np.ptp(p[:, 0])
        wy = (sets.hull_high[0, k - 1, 2] - sets.hull_low[0, k - 1, 2]) / np.ptp(p[:, 1])
        area = shapely.Polygon(sets.vertices[0, k - 1, 0]).area / shapely.MultiPoint(p).convex_hull.area
        results.append((k, wx, wy, area))
    for (k, wx, wy, area) in results:
        fx, fy, fa = FACTORS[cell][k]
        assert 1.0 <= wx <= fx and 1.0 <= wy <= fy and 1.0 <= area <= fa, (cell, k, wx, wy, area)

"""Experiment (issue 10): would a *graded* bound over nested steady sets move the operating curves?

Usage: python scripts/graded_experiment.py OUT_DIR TABLE_LOW TABLE_MID TABLE_HIGH FLIGHT...
(run from the repository root; the three tables are the same fold's calibrated tables at increasing
coverage, e.g. /tmp/fwtables2/fw-{0.7,0.9,0.99}-B.npz, fitted on the other fold; FLIGHTs the scored fold).

Method ``graded``: with the tables' steady sets S_1, S_2, S_3 (coverages c_1 < c_2 < c_3, manoeuvre
probabilities q_1 > q_2 > q_3) and the manoeuvre piece M of the last table,

    bound = (1 - q_1) A_1 + (q_1 - q_2) A_2 + (q_2 - q_3) A_3 + q_3 A_M,   A_j = sum_k w_k [S_j of k meets O]

an upper bound on P(collision) *if the sets are nested per grid point* (S_1 of k inside S_2 of k inside
S_3 of k inside M of k; bands fitted at a higher coverage are wider, but the calibration does not enforce
it: an assumption of this experiment, not checked) and each q_j bounds the probability of leaving the mode
of level j.  It is scored by ``premonitor evaluate`` beside reach (the last table) and the baselines.
Not a product: three tables at run time; a table with nested pieces would be the real thing.
"""
import sys

import numpy as np

from premonitor.cli.main import main
from premonitor.evaluation.methods import PROBABILITY, Method, register_method
from premonitor.prediction.base import Prediction, PredictionStatus
from premonitor.table import TablePredictor, load_table

out, tables, flights = sys.argv[1], sys.argv[2:5], sys.argv[5:]
loaded = [load_table(t) for t in tables]
q = [t.spec.manoeuvre_probability for t in loaded]
assert q[0] >= q[1] >= q[2] > 0, q


def nesting(lower, upper, piece_upper=0, samples=3000, seed=0):
    """Fraction of sampled (speed cell, grid point, step) sets of ``lower``'s steady piece whose vertices all
    lie in ``upper``'s set (piece ``piece_upper``), to 1 mm."""
    from premonitor.reachability.zonotope import points_in_polygons
    rng = np.random.default_rng(seed)
    s, k, n = lower.vertices.shape[:3]
    idx = (rng.integers(s, size=samples), rng.integers(k, size=samples), rng.integers(n, size=samples))
    inner = lower.vertices[idx[0], idx[1], idx[2], 0]                     # (M, V, 2)
    outer = upper.vertices[idx[0], idx[1], idx[2], piece_upper][:, None]  # (M, 1, V, 2)
    inside = points_in_polygons(outer, inner, tol=1e-3)                  # (M, V)
    return float(np.mean(np.all(inside, axis=1)))


print("nesting of the steady sets (fraction of sampled sets inside the next level's): "
      f"{nesting(loaded[0], loaded[1]):.4f}, {nesting(loaded[1], loaded[2]):.4f}, "
      f"inside the manoeuvre piece {nesting(loaded[2], loaded[2], 1):.4f}; q = {q}", flush=True)


class GradedPredictor:
    name = "graded"
    accepts_measurement_sigma = True

    def __init__(self):
        # manoeuvre_probability 1e-300: the additive mode with the steady piece at full weight (A_j)
        self.steady = [TablePredictor(t, manoeuvre_probability=1e-300) for t in loaded]
        self.manoeuvre = TablePredictor(loaded[2], manoeuvre_probability=1.0)
        self.h = self.manoeuvre.h
        self.forward_model = self.manoeuvre.forward_model
        self.coef = [1 - q[0], q[0] - q[1], q[1] - q[2], q[2]]

    def predict(self, state, grid_points, weights, obstacles, horizon_steps, measurement_sigma=None):
        parts = [p.predict(state, grid_points, weights, obstacles, horizon_steps, measurement_sigma=measurement_sigma)
                 for p in (*self.steady, self.manoeuvre)]
        if any(p.status not in (PredictionStatus.OK, PredictionStatus.ONLINE_FALLBACK) for p in parts):
            bad = next(p for p in parts if p.status not in (PredictionStatus.OK, PredictionStatus.ONLINE_FALLBACK))
            return bad
        at = sum(c * p.at_horizon for c, p in zip(self.coef, parts))
        within = sum(c * p.within_horizon for c, p in zip(self.coef, parts))
        return Prediction(tuple(horizon_steps), np.minimum(at, 1.0), np.minimum(within, 1.0), parts[-1].status,
                          parts[-1].detail)


register_method(Method("graded", PROBABILITY, lambda ctx: GradedPredictor(),
                       description="graded bound over three nested calibrated tables (experiment)"))
sys.exit(main(["evaluate", "--data", *flights, "--table", tables[2], "--placement", "unselected", "--baselines",
               "--methods", "graded", "--no-figures", "--label", "graded experiment", "--out", out]))

"""Geometric baselines: what users run today, behind the :class:`~premonitor.prediction.base.Predictor` interface.

Each baseline predicts one position per step (or one disc) from the measured
state and alarms on an obstacle when the predicted shape comes within a
``margin`` (m) of it.  Their "probability" is 1.0 (alarm) or 0.0, so a monitor
alarms at any threshold in ``(0, 1]`` exactly when the clearance is within the
margin.  :meth:`clearance` gives the distance itself, which lets an evaluation
sweep the margin without re-predicting.

* :class:`ConstantVelocityPredictor`: ``p(t0 + n h) = p0 + v0 n h`` (the
  PX4 / ArduPilot geofence "predict" style), plus a margin.
* :class:`ConstantTurnPredictor`: the exact constant-turn arc with the turn rate
  of the filter's posterior mean (the grid filter's estimate from the most
  recent heading changes; with epsilon = 0.3 it forgets within a few steps),
  plus a margin.  ``margin`` may be a mapping ``steps -> metres`` (a
  split-conformal fit, :func:`conformal_margins`).
* :class:`DiscPredictor`: heading-free disc of radius ``speed x horizon``
  around the current position (ASTM F3442 style cylinder), plus a margin.

The clearance is the Euclidean distance from a predicted point to the closed
obstacle polygon (0 inside); for "within the horizon" it is the smallest over
steps ``1..N``.  None of these is a sound bound; they are what the reach
monitor is measured against.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from premonitor.geometry.obstacles import ObstacleSet
from premonitor.geometry.tests import points_in_convex_polygons
from premonitor.prediction.base import Prediction


def point_polygon_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance ``(..., O)`` from points ``(..., 2)`` to closed convex polygons ``(O, V, 2)`` (0 inside)."""
    points = np.asarray(points, dtype=float)
    vertices = np.asarray(vertices, dtype=float)
    a = vertices                                  # (O, V, 2)
    b = np.roll(vertices, -1, axis=1)
    ab = b - a
    p = points[..., None, None, :]                # (..., 1, 1, 2)
    denom = np.einsum("ovd,ovd->ov", ab, ab)
    t = np.einsum("...ovd,ovd->...ov", p - a, ab) / np.where(denom > 0, denom, 1.0)
    t = np.clip(np.where(denom > 0, t, 0.0), 0.0, 1.0)
    nearest = a + t[..., None] * ab
    dist = np.sqrt(np.sum((p - nearest) ** 2, axis=-1)).min(axis=-1)     # (..., O)
    inside = points_in_convex_polygons(points, vertices)
    return np.where(inside, 0.0, dist)


def _turn_arc(speed: float, heading: float, turn_rate: float, times: np.ndarray) -> np.ndarray:
    """World-frame displacement ``(N, 2)`` after ``times`` (s) on a constant-turn arc."""
    a = turn_rate * times
    sinc = np.sinc(a / np.pi)                                    # sin(a) / a
    versinc = 0.5 * a * np.sinc(a / (2 * np.pi)) ** 2            # (1 - cos a) / a
    along, left = speed * times * sinc, speed * times * versinc
    c, s = math.cos(heading), math.sin(heading)
    return np.stack([c * along - s * left, s * along + c * left], axis=-1)


def _margin_for(margin, steps: int) -> float:
    if isinstance(margin, Mapping):
        return float(margin[int(steps)])
    return float(margin)


@dataclass
class _PathBaseline:
    """Shared parts: a predicted point per step, clearance to obstacles, alarm within the margin."""

    model: object
    h: float = 0.4
    margin: float | Mapping[int, float] = 5.0
    margin_within: float | Mapping[int, float] | None = None
    name: str = "baseline"

    def __post_init__(self) -> None:
        if not self.h > 0:
            raise ValueError("h must be positive")

    def path(self, state: np.ndarray, grid_points: np.ndarray, weights: np.ndarray, steps: int) -> np.ndarray:
        raise NotImplementedError

    def clearance(self, state: np.ndarray, grid_points: np.ndarray, weights: np.ndarray, obstacles: ObstacleSet,
                  horizon_steps: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """``(at, within)``, each ``(H, O)``: metres from the predicted point(s) to each obstacle."""
        steps = max(horizon_steps)
        pts = self.path(np.asarray(state, dtype=float), grid_points, weights, steps)       # (steps, 2)
        dist = point_polygon_distance(pts, obstacles.vertices)                             # (steps, O)
        running = np.minimum.accumulate(dist, axis=0)
        idx = np.asarray(horizon_steps) - 1
        return dist[idx], running[idx]

    def predict(self, state: np.ndarray, grid_points: np.ndarray, weights: np.ndarray,
                obstacles: ObstacleSet, horizon_steps: tuple[int, ...]) -> Prediction:
        """1.0 where the clearance is within the margin, else 0.0; UNKNOWN for a non-finite state."""
        state = np.asarray(state, dtype=float)
        if not np.isfinite(state).all() or (weights is not None and not np.isfinite(weights).all()):
            return Prediction.unknown(horizon_steps, len(obstacles), "non-finite state or weights")
        at, within = self.clearance(state, grid_points, weights, obstacles, horizon_steps)
        m_at = np.array([_margin_for(self.margin, n) for n in horizon_steps])[:, None]
        mw = self.margin if self.margin_within is None else self.margin_within
        m_within = np.array([_margin_for(mw, n) for n in horizon_steps])[:, None]
        return Prediction(tuple(horizon_steps), (at <= m_at).astype(float), (within <= m_within).astype(float))


@dataclass
class ConstantVelocityPredictor(_PathBaseline):
    """Straight-line extrapolation of the measured velocity plus ``margin`` (m); see the module docstring."""

    name: str = "cv"

    def path(self, state, grid_points, weights, steps):
        origin, heading, speed = self.model.pose(state)
        return _turn_arc(float(speed), float(heading), 0.0, self.h * np.arange(1, steps + 1)) + origin


@dataclass
class ConstantTurnPredictor(_PathBaseline):
    """Constant-turn arc at the posterior-mean turn rate plus ``margin``; see the module docstring.

    ``turn_rate_index`` is the column of the grid points holding the turn rate
    (rad/s, counter-clockwise positive; the CT model's only input).
    """

    turn_rate_index: int = 0
    name: str = "ct"

    def turn_rate(self, grid_points, weights) -> float:
        w = np.asarray(weights, dtype=float)
        return float(w @ np.asarray(grid_points, dtype=float)[:, self.turn_rate_index] / w.sum())

    def path(self, state, grid_points, weights, steps):
        origin, heading, speed = self.model.pose(state)
        omega = self.turn_rate(grid_points, weights)
        return _turn_arc(float(speed), float(heading), omega, self.h * np.arange(1, steps + 1)) + origin


@dataclass
class DiscPredictor(_PathBaseline):
    """Heading-free disc of radius ``speed x n h`` around the current position, plus ``margin``.

    The disc at the horizon holds every position reachable up to it at the
    measured speed, so the clearance is the same for both questions.
    """

    name: str = "disc"

    def clearance(self, state, grid_points, weights, obstacles, horizon_steps):
        origin, _, speed = self.model.pose(np.asarray(state, dtype=float))
        d0 = point_polygon_distance(np.asarray(origin, dtype=float), obstacles.vertices)      # (O,)
        radius = float(speed) * self.h * np.asarray(horizon_steps, dtype=float)
        at = np.maximum(d0[None, :] - radius[:, None], 0.0)
        return at, at.copy()


def conformal_quantile(scores, alpha: float) -> float:
    """Split-conformal margin: the ``ceil((n + 1)(1 - alpha))``-th smallest of ``n`` scores.

    With exchangeable calibration and test rows, a new score is <= this value
    with probability >= ``1 - alpha``.  Infinite when ``n`` is too small for the
    level (``ceil((n + 1)(1 - alpha)) > n``).
    """
    s = np.sort(np.asarray(scores, dtype=float)[np.isfinite(np.asarray(scores, dtype=float))])
    if not 0 < alpha < 1:
        raise ValueError("alpha must be in (0, 1)")
    n = len(s)
    k = math.ceil((n + 1) * (1 - alpha))
    if k > n:
        return math.inf
    return float(s[k - 1])


def conformal_margins(residuals_at: Mapping[int, np.ndarray], residuals_within: Mapping[int, np.ndarray],
                      alpha: float) -> tuple[dict[int, float], dict[int, float]]:
    """Per-horizon margins ``(at, within)`` from calibration residuals (m) of the constant-turn path.

    ``residuals_at[n]``: distances between the predicted and the true position
    after ``n`` steps; ``residuals_within[n]``: the largest such distance over
    steps ``1..n``.
    """
    return ({n: conformal_quantile(r, alpha) for n, r in residuals_at.items()},
            {n: conformal_quantile(r, alpha) for n, r in residuals_within.items()})


@dataclass
class ConformalTurnPredictor(ConstantTurnPredictor):
    """:class:`ConstantTurnPredictor` with per-horizon split-conformal margins fitted on other flights."""

    alpha: float = 0.05
    calibration_rows: int = 0
    name: str = "ct-conformal"
    margin: Mapping[int, float] = field(default_factory=dict)

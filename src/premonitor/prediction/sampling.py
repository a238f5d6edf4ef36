"""Monte-Carlo baseline predictor (paper Ex. 5.2 and Section VI).

For each grid point, ``M`` trajectories of the forward model are simulated from
the measured state: initial states drawn uniformly from the forward model's
body-frame box (measured speed along +x), disturbances drawn uniformly within
their bounds at every step.  A grid point counts as hitting an obstacle if at
least one of its trajectories is inside it (at the horizon step, or at any step
up to it).  All grid points, samples and obstacles are processed as arrays; only
the N steps are a Python loop.  Being an under-approximation, this can miss
collisions; it is the baseline the reach table must beat.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from premonitor.geometry.obstacles import ObstacleSet
from premonitor.geometry.tests import points_in_convex_polygons
from premonitor.models.base import ForwardModel
from premonitor.prediction.base import Prediction, weights_of_hits


@dataclass
class SamplingPredictor:
    """Sampling predictor.

    Parameters
    ----------
    forward_model : ForwardModel
    h : float
        Forward-model step (s).
    samples_per_point : int
        Simulations per grid point (the paper: 100).
    seed : int
        Seed of the predictor's own random generator (reproducible runs).
    """

    forward_model: ForwardModel
    h: float = 0.4
    samples_per_point: int = 100
    seed: int = 0
    name: str = "sampling"
    rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.samples_per_point < 1:
            raise ValueError("samples_per_point must be >= 1")
        if not self.h > 0:
            raise ValueError("h must be positive")
        self.rng = np.random.default_rng(self.seed)

    def simulate(self, speed: float, grid_points: np.ndarray, steps: int) -> np.ndarray:
        """Body-frame positions ``(steps, K, M, 2)`` of ``M`` forward-model runs per grid point."""
        fm = self.forward_model
        grid_points = np.asarray(grid_points, dtype=float)
        k, m = len(grid_points), self.samples_per_point
        low, high = fm.initial_box(speed, speed)
        state = tuple(self.rng.uniform(lo, hi, size=(k, m)) if hi > lo else np.full((k, m), lo)
                      for lo, hi in zip(low, high))
        inputs = tuple(np.broadcast_to(grid_points[:, i, None], (k, m)) for i in range(grid_points.shape[1]))
        half = fm.disturbance_half_widths()
        noise = self.rng.uniform(-1.0, 1.0, size=(steps, len(half), k, m)) * half[None, :, None, None]
        positions = np.empty((steps, k, m, 2))
        for n in range(steps):
            state, inputs = fm.forward_step(state, inputs, tuple(noise[n]), self.h)
            px, py = fm.position(state)
            positions[n, ..., 0] = px
            positions[n, ..., 1] = py
        return positions

    def predict(self, state: np.ndarray, grid_points: np.ndarray, weights: np.ndarray,
                obstacles: ObstacleSet, horizon_steps: tuple[int, ...]) -> Prediction:
        """Monte-Carlo collision probabilities; see the module docstring."""
        origin, heading, speed = self.forward_model.model.pose(np.asarray(state, dtype=float))
        steps = max(horizon_steps)
        positions = self.simulate(float(speed), grid_points, steps)
        body_obstacles = obstacles.in_body_frame(origin, heading)
        inside = points_in_convex_polygons(positions, body_obstacles)      # (N, K, M, O)
        hit_at = inside.any(axis=2)                                        # (N, K, O)
        hit_within = np.logical_or.accumulate(hit_at, axis=0)
        idx = np.asarray(horizon_steps) - 1
        return Prediction(tuple(horizon_steps), weights_of_hits(weights, hit_at[idx]),
                          weights_of_hits(weights, hit_within[idx]))

"""Sampling predictor benchmark (issue 2): time per prediction.

Run:  .venv/bin/python benchmarks/bench_sampling.py

41 turn-rate grid points x 100 simulations x 15 steps of the CT forward model (Ex. 5.1),
from the states of the bundled ALFA flight, 3 horizons, 1 and 10 obstacles (5 x 5 m squares
within 150 m, seeded).  Prints the median and 95th percentile; asserts nothing.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from premonitor.cli.demo import demo_track_path
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.io.track import read_track
from premonitor.models import CTForwardModel
from premonitor.prediction.sampling import SamplingPredictor


def main() -> None:
    track = read_track(demo_track_path())
    forward = CTForwardModel()
    grid = np.linspace(-0.6, 0.6, 41)[:, None]
    weights = np.full(41, 1 / 41)
    sampler = SamplingPredictor(forward, 0.4, 100, seed=0)
    rng = np.random.default_rng(0)
    states = [forward.model.state_from_track(track.x[i], track.y[i], track.vx[i], track.vy[i]) for i in range(len(track))]
    for n_obstacles in (1, 10):
        sim, total = [], []
        for i, state in enumerate(states):
            centres = np.array([track.x[i], track.y[i]]) + rng.uniform(-150, 150, size=(n_obstacles, 2))
            obstacles = ObstacleSet(tuple(square(cx, cy, 5.0, f"o{j}") for j, (cx, cy) in enumerate(centres)))
            t0 = time.perf_counter()
            sampler.simulate(float(np.hypot(state[1], state[3])), grid, 15)
            t1 = time.perf_counter()
            sampler.predict(state, grid, weights, obstacles, (5, 10, 15))
            t2 = time.perf_counter()
            sim.append(t1 - t0)
            total.append(t2 - t1)
        print(f"sampling, 41 x 100 x 15, {n_obstacles:2d} obstacles, {len(states)} states: simulation median "
              f"{1e3 * statistics.median(sim):.2f} ms; whole prediction median {1e3 * statistics.median(total):.2f} ms, "
              f"p95 {1e3 * float(np.percentile(total, 95)):.2f} ms (paper, Matlab: 0.41-0.53 s)")


if __name__ == "__main__":
    main()

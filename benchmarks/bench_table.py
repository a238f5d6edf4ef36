"""Reach-table benchmark (issue 4): precompute time, table size, load time, prediction time vs sampling.

Run:  .venv/bin/python benchmarks/bench_table.py [--preset paper-ct] [--workers 2]

Prints figures, asserts nothing.  Prediction: every measurement of the bundled ALFA flight
(real speeds and headings), 3 horizons (2, 4, 6 s), 10 obstacles (5 x 5 m squares drawn
uniformly within 150 m of the vehicle, seeded), both questions (at and within the horizon),
the table predictor and the sampling predictor (100 simulations per grid point) on the same
states, grid and weights, in the same run: once interleaved per state (each predictor finds
its caches cold after the other) and once each in a loop of its own.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from premonitor.cli.demo import demo_track_path
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.io.track import read_track
from premonitor.prediction.sampling import SamplingPredictor
from premonitor.table import TablePredictor, load_table, preset

from _timing import timed_precompute


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="paper-ct")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--repeat", type=int, default=3, help="timed passes over the flight")
    args = parser.parse_args()
    spec = preset(args.preset)

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "table.npz"
        table, computed, total, size = timed_precompute(spec, args.workers, path)
        loads = []
        for _ in range(5):
            t0 = time.perf_counter()
            loaded = load_table(path)
            predictor = TablePredictor(loaded)
            loads.append(time.perf_counter() - t0)

    print(f"table {args.preset}: {spec.cells} sets ({spec.speed_cells} speed cells x {len(spec.input_grid())} "
          f"inputs), {spec.steps} steps, degree {spec.degree}, {args.workers} workers")
    print(f"  precompute {computed:.2f} s, with writing {total:.2f} s (target <= 15 s); "
          f"{1e3 * computed / spec.cells:.2f} ms per set wall, {1e3 * computed * args.workers / spec.cells:.2f} ms "
          f"per set per core (Flow* here: ~12 ms per set at order 2)")
    print(f"  file size {size / 1e6:.1f} MB (target <= 50 MB)")
    print(f"  load + predictor setup: median {statistics.median(loads):.3f} s, max {max(loads):.3f} s (target <= 1 s)")

    track = read_track(demo_track_path())
    model = predictor.forward_model.model
    grid = predictor.grid_points
    weights = np.full(len(grid), 1.0 / len(grid))
    sampler = SamplingPredictor(predictor.forward_model, spec.h, 100, seed=0)
    rng = np.random.default_rng(0)
    states, obstacle_sets = [], []
    for i in range(len(track)):
        states.append(model.state_from_track(track.x[i], track.y[i], track.vx[i], track.vy[i]))
        centres = np.array([track.x[i], track.y[i]]) + rng.uniform(-150, 150, size=(10, 2))
        obstacle_sets.append(ObstacleSet(tuple(square(cx, cy, 5.0, f"o{j}") for j, (cx, cy) in enumerate(centres))))
    horizons = (5, 10, 15)
    predictor.predict(states[0], grid, weights, obstacle_sets[0], horizons)  # compile the kernel
    timings = {"reach": [], "sampling": []}
    disagreements = 0
    for _ in range(args.repeat):
        for state, obstacles in zip(states, obstacle_sets):
            t0 = time.perf_counter()
            reach = predictor.predict(state, grid, weights, obstacles, horizons)
            t1 = time.perf_counter()
            sampled = sampler.predict(state, grid, weights, obstacles, horizons)
            t2 = time.perf_counter()
            timings["reach"].append(t1 - t0)
            timings["sampling"].append(t2 - t1)
            # a sampled hit must lie in a reach set: the bound can never be below the sampler
            disagreements += int(np.sum(sampled.at_horizon > reach.at_horizon + 1e-12))
    # the same calls, each predictor in a loop of its own (a deployed monitor runs one of them per tick)
    alone = {"reach": [], "sampling": []}
    for name, method in (("reach", predictor), ("sampling", sampler)):
        for _ in range(args.repeat):
            for state, obstacles in zip(states, obstacle_sets):
                t0 = time.perf_counter()
                method.predict(state, grid, weights, obstacles, horizons)
                alone[name].append(time.perf_counter() - t0)
    print(f"prediction per measurement ({len(states)} states x {args.repeat}, 3 horizons, 10 obstacles, "
          f"{len(grid)} grid points, both questions):")
    for label, data in (("interleaved (reach, then sampling, per state)", timings),
                        ("each predictor in its own loop", alone)):
        med = {k: statistics.median(v) for k, v in data.items()}
        p95 = {k: float(np.percentile(v, 95)) for k, v in data.items()}
        print(f"  {label}:")
        for k in ("reach", "sampling"):
            print(f"    {k:>8}: median {1e3 * med[k]:.3f} ms, p95 {1e3 * p95[k]:.3f} ms")
        print(f"    ratio sampling / reach: {med['sampling'] / med['reach']:.1f}x (median; target >= 50x, "
              f"reach <= 1 ms)")
    print("  paper: 0.103 s reach vs 0.41-0.53 s sampling (4-5x)")
    print(f"  sampled probability above the reach bound: {disagreements} times (must be 0)")

if __name__ == "__main__":
    main()

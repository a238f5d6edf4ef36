"""Fixed-wing table benchmark (issue 10): precompute time and noise-aware prediction time.

Run:  .venv/bin/python benchmarks/bench_fixed_wing.py [--spec SPEC.toml | --preset alfa-fixed-wing]
      [--table TABLE.npz] [--workers 2] [--repeat 3]

Prints figures, asserts nothing.  Precompute: the spec's table (two modes when it has a
manoeuvre probability) on ``--workers`` processes (skipped with ``--table``).  Prediction:
every measurement of the bundled ALFA flight, 3 horizons (2, 4, 6 s), 10 obstacles (5 x 5 m
squares within 150 m, seeded), both questions, uniform weights, in one run:

* ``fixed-wing, sigma in table``: the track's own sigmas (0.59-0.69 m, 0.2 m/s): obstacles grown by
  the position error, the velocity error inside the stored sets (one speed cell, two pieces);
* ``fixed-wing, sigma_v 1 m/s``: velocity error beyond the table's (rotation bound; the speed interval, some
  50 cells of 0.1 m/s, in one window of joined cells, :mod:`premonitor.table.joined`; the windows are built on
  their first use, inside the timing: the median leaves them out, the count is printed);
* ``fixed-wing, sigma_v 1 m/s, cell by cell``: the same with ``max_union_cells=0`` (every cell of the interval
  looked up, the union of their sets: the tighter bound);
* ``paper-ct`` (the cached paper table, the pre-noise lookup), for the ratio.

After the timings, one more pass (not timed) prints a digest per run: the sha256 of every prediction's status,
at- and within-horizon bounds, for a comparison of two checkouts' outputs (the same digest: the same bounds).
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
from premonitor.table import TablePredictor, load_table, preset
from premonitor.table.cache import cached_preset_table
from premonitor.table.spec import TableSpec

from _timing import timed_precompute


def _time(predictor, states, sigmas, grid, weights, obstacle_sets, repeat):
    per = []
    for _ in range(repeat):
        for state, sigma, obs in zip(states, sigmas, obstacle_sets):
            t0 = time.perf_counter()
            predictor.predict(state, grid, weights, obs, (5, 10, 15), measurement_sigma=sigma)
            per.append(time.perf_counter() - t0)
    return per


def _digest(predictor, states, sigmas, grid, weights, obstacle_sets) -> str:
    """sha256 (first 16 hex digits) of every prediction's status and bounds, in order."""
    import hashlib
    h = hashlib.sha256()
    for state, sigma, obs in zip(states, sigmas, obstacle_sets):
        p = predictor.predict(state, grid, weights, obs, (5, 10, 15), measurement_sigma=sigma)
        h.update(str(p.status).encode())
        h.update(np.ascontiguousarray(p.at_horizon, dtype=float).tobytes())
        h.update(np.ascontiguousarray(p.within_horizon, dtype=float).tobytes())
    return h.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spec", help="TOML spec (default: --preset)")
    parser.add_argument("--preset", default="alfa-fixed-wing")
    parser.add_argument("--table", help="a built table of the spec (skips the precompute)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    if args.table:
        table = load_table(args.table)
        spec = table.spec
        print(f"table {args.table}: precompute not timed")
    else:
        spec = TableSpec.from_toml(args.spec) if args.spec else preset(args.preset)
        with tempfile.TemporaryDirectory() as tmp:
            table, computed, _, size = timed_precompute(spec, args.workers, Path(tmp) / "table.npz")
        modes = 2 if spec.manoeuvre_probability > 0 else 1
        print(f"table {args.spec or args.preset}: {spec.cells} cells x {modes} mode(s), {spec.steps} steps, "
              f"{args.workers} workers")
        print(f"  precompute {computed:.2f} s (target <= 60 s on 2 cores), file {size / 1e6:.1f} MB")
    paper = TablePredictor(load_table(cached_preset_table("paper-ct", workers=args.workers, log=lambda *_: None)))
    track = read_track(demo_track_path())
    rng = np.random.default_rng(0)
    states, sigmas, obstacle_sets = [], [], []
    for i in range(len(track)):
        speed = float(np.hypot(track.vx[i], track.vy[i]))
        if not (spec.speed_min + 1 <= speed <= spec.speed_max - 1):
            continue
        states.append(np.array([track.x[i], track.vx[i], track.y[i], track.vy[i]]))
        sigmas.append((float(track.sigma_position[i]), float(track.sigma_velocity[i])))
        centres = np.array([track.x[i], track.y[i]]) + rng.uniform(-150, 150, size=(10, 2))
        obstacle_sets.append(ObstacleSet(tuple(square(cx, cy, 5.0, f"o{j}") for j, (cx, cy) in enumerate(centres))))
    grid = table.grid_points
    weights = np.full(len(grid), 1.0 / len(grid))
    fw = TablePredictor(table)
    runs = {
        "fixed-wing, sigma in table": (fw, sigmas),
        "fixed-wing, sigma_v 1 m/s": (fw, [(s[0], 1.0) for s in sigmas]),
        "paper-ct (no noise handling)": (paper, [None] * len(sigmas)),
    }
    if "max_union_cells" in getattr(TablePredictor, "__dataclass_fields__", {}):     # (older code: no windows)
        runs["fixed-wing, sigma_v 1 m/s, cell by cell"] = (TablePredictor(table, max_union_cells=0),
                                                           [(s[0], 1.0) for s in sigmas])
    for pred, sig in runs.values():                       # warm-up (numba compilation)
        _time(pred, states[:3], sig[:3], grid, weights, obstacle_sets[:3], 1)
    print(f"prediction per measurement ({len(states)} states x {args.repeat}, 3 horizons, 10 obstacles, "
          "both questions):")
    medians = {}
    for name, (pred, sig) in runs.items():
        per = _time(pred, states, sig, grid, weights, obstacle_sets, args.repeat)
        medians[name] = statistics.median(per)
        print(f"  {name:32s} median {1e3 * medians[name]:.4f} ms, p95 {1e3 * float(np.quantile(per, 0.95)):.4f} ms "
              f"(target <= 0.1 ms)")
    if hasattr(fw, "_windows_built"):
        print(f"  windows of joined cells built (sigma_v 1 m/s, inside the timing): {fw._windows_built}")
    for name, (pred, sig) in runs.items():
        print(f"  digest {name}: {_digest(pred, states, sig, grid, weights, obstacle_sets)}")
    base = medians["paper-ct (no noise handling)"]
    for name in runs:
        if name != "paper-ct (no noise handling)":
            print(f"  ratio {name} / paper-ct: {medians[name] / base:.2f}")


if __name__ == "__main__":
    main()

"""Predictions (at, within, status) on the benchmark's ALFA states and random states, saved for a bit-for-bit comparison
of two codes (``compare_bounds.py``).

Usage (repository root): PYTHONPATH=CODE/src .venv/bin/python docs/results/fixed-wing-predict-cost/same_bounds.py
TABLE.npz OUT.npz N_RANDOM [max_union_cells=4]

Cases: each ALFA bench state (``benchmarks/bench_fixed_wing.py``'s, 10 obstacles) with the track's sigmas and with
sigma_v 1 m/s; then N_RANDOM random states (speeds 4.5 m/s inside the table's range, 1-14 squares of 0.5-20 m within
120 m, Dirichlet weights, sigma_p 0-3 m, sigma_v 0-1.5 m/s: windows of joined cells included, horizons of 1-3 steps).
"""
import sys, time
import numpy as np
from premonitor.cli.demo import demo_track_path
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.io.track import read_track
from premonitor.table import TablePredictor, load_table

table_path, out, n_random = sys.argv[1], sys.argv[2], int(sys.argv[3])
extra = dict(a.split("=") for a in sys.argv[4:])
table = load_table(table_path)
spec = table.spec
grid = table.grid_points
track = read_track(demo_track_path())
rng = np.random.default_rng(0)
cases = []
for i in range(len(track)):
    speed = float(np.hypot(track.vx[i], track.vy[i]))
    if not (spec.speed_min + 1 <= speed <= spec.speed_max - 1):
        continue
    st = np.array([track.x[i], track.vx[i], track.y[i], track.vy[i]])
    centres = np.array([track.x[i], track.y[i]]) + rng.uniform(-150, 150, size=(10, 2))
    obs = ObstacleSet(tuple(square(cx, cy, 5.0, f"o{j}") for j, (cx, cy) in enumerate(centres)))
    w = np.full(len(grid), 1.0 / len(grid))
    for sv in (float(track.sigma_velocity[i]), 1.0):
        cases.append((st, (float(track.sigma_position[i]), sv), obs, w, (5, 10, 15)))
for _ in range(n_random):
    speed = rng.uniform(spec.speed_min + 4.5, spec.speed_max - 4.5); hd = rng.uniform(-np.pi, np.pi)
    st = np.array([rng.uniform(-50, 50), speed * np.cos(hd), rng.uniform(-50, 50), speed * np.sin(hd)])
    n_o = int(rng.integers(1, 15))
    obs = ObstacleSet(tuple(square(*(st[[0, 2]] + rng.uniform(-120, 120, 2)), rng.uniform(0.5, 20), f"o{j}") for j in range(n_o)))
    w = rng.dirichlet(np.ones(len(grid)) * rng.choice([0.1, 1.0]))
    sig = (float(rng.uniform(0, 3)), float(rng.choice([0.0, 0.1, 0.2, 0.3, 0.6, 1.0, 1.5])))
    hz = [(5, 10, 15), (15,), (1, 2, 3), (7, 3, 12)][rng.integers(0, 4)]
    cases.append((st, sig, obs, w, hz))
pred = TablePredictor(table, **{k: int(v) for k, v in extra.items()})
at, within, status = [], [], []
t0 = time.perf_counter()
for st, sig, obs, w, hz in cases:
    p = pred.predict(st, grid, w, obs, hz, measurement_sigma=sig)
    a = np.full((3, 15), np.nan); b = np.full((3, 15), np.nan)
    a[:len(hz), :p.at_horizon.shape[1]] = p.at_horizon; b[:len(hz), :p.within_horizon.shape[1]] = p.within_horizon
    at.append(a); within.append(b); status.append(str(p.status))
print(len(cases), "cases", time.perf_counter() - t0, "s; counters", pred.counters.tolist())
np.savez(out, at=np.array(at), within=np.array(within), status=np.array(status))

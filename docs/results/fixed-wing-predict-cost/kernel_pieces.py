"""Kernel time (``lookup_bounds`` called alone) on the bench's states for subsets of a graded table's pieces.

Usage: PYTHONPATH=CODE/src .venv/bin/python docs/results/fixed-wing-predict-cost/kernel_pieces.py GRADED.npz
Prints per subset (the outer piece 3 alone, 0 and 3, 2 and 3, all four) the median kernel time over the bench's
331 ALFA states (sigma in table, 3 horizons, 10 obstacles) twice, and the kernel counters.
"""
import sys, time, statistics
import numpy as np
from premonitor.cli.demo import demo_track_path
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.io.track import read_track
from premonitor.table import TablePredictor, load_table
from premonitor.table.predictor import _quick_answers, _lookup_grids
from premonitor.table.kernels import edge_counts, step_unions, lookup_bounds

table = load_table(sys.argv[1]); spec = table.spec; grid = table.grid_points
pred = TablePredictor(table)
n, k, p = pred._shape
track = read_track(demo_track_path()); rng = np.random.default_rng(0)
cases = []
for i in range(len(track)):
    speed = float(np.hypot(track.vx[i], track.vy[i]))
    if not (spec.speed_min + 1 <= speed <= spec.speed_max - 1):
        continue
    st = np.array([track.x[i], track.vx[i], track.y[i], track.vy[i]])
    centres = np.array([track.x[i], track.y[i]]) + rng.uniform(-150, 150, size=(10, 2))
    obs = ObstacleSet(tuple(square(cx, cy, 5.0, f"o{j}") for j, (cx, cy) in enumerate(centres)))
    cases.append((st, float(track.sigma_position[i]), obs))

def args_for(pieces):
    sel = []
    for a in pred.set_arrays:
        s = a.shape[0]
        b = a.reshape(s, n, k, p, *a.shape[2:])[:, :, :, pieces]
        sel.append(np.ascontiguousarray(b.reshape(s, n * k * len(pieces), *a.shape[2:])))
    sel = tuple(sel)
    pp = len(pieces)
    edges = edge_counts(sel[1].reshape(-1, sel[1].shape[2], 2)).reshape(sel[1].shape[0], -1)
    shape = (n, k, pp)
    return (*sel, edges, *step_unions(sel[3], sel[4], sel[5], n, k * pp, pp), *_quick_answers(sel, edges, shape),
            *_lookup_grids(sel, edges, shape)), pp

def run(pieces, nested=True):
    targs, pp = args_for(pieces)
    w = np.full((1, k, pp), 1.0 / (k * pp))
    counters = np.zeros(7, dtype=np.int64)
    at_steps = np.array([5, 10, 15]); per = []
    for st, sp, obs in cases:
        world = np.ascontiguousarray(obs.vertices)
        speed = np.hypot(st[1], st[3]); hd = np.arctan2(st[3], st[1])
        c = table.speed_cell(speed)
        rows = np.zeros(1, dtype=np.int64)
        c0 = np.array([c]); c1 = np.array([c])
        at = np.zeros((1, 3, 10)); within = np.zeros((1, 15, 10))
        t0 = time.perf_counter()
        lookup_bounds(*targs, k, pp, pp > 1, nested and pp > 1, world, rows, c0, c1, np.array([st[0]]), np.array([st[2]]),
                      np.array([np.cos(hd)]), np.array([np.sin(hd)]), np.array([max(3 * sp - pred.position_box, 0)]),
                      np.zeros(1), w, at_steps, 15, at, within, counters)
        per.append(time.perf_counter() - t0)
    return statistics.median(per), counters

for pieces in ([3], [0, 3], [2, 3], [0, 1, 2, 3]):
    run(pieces)
    for rep in range(2):
        m, c = run(pieces)
        print(pieces, f"median {1e3*m:.4f} ms", c.tolist())

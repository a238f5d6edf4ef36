"""The lookup kernel of one vehicle timed two ways on the bench's states (graded table, sigma in table): inside
``_lookup_rows`` (the compiled code ``TablePredictor.predict`` runs, numba/LLVM compiling ``lookup_bounds`` into
it) and ``lookup_bounds`` called alone; each state twice in a row (the two ways alternating first), 4 rounds.

Usage: PYTHONPATH=CODE/src .venv/bin/python docs/results/fixed-wing-predict-cost/kernel_fused.py GRADED.npz
"""
import sys, time, statistics
import numpy as np
sys.argv = [sys.argv[0], sys.argv[1]]
exec(open(__file__.replace("kernel_fused.py", "kernel_pieces.py")).read().split("def args_for")[0])
from premonitor.table.predictor import _lookup_rows
w = np.full(len(grid), 1.0 / len(grid))
pw = pred._piece_weights(w[None])
one = pred._one
at_steps = np.array([5, 10, 15]); at_rows = np.arange(3); within_rows = np.array([4, 9, 14])
T = {"fused _lookup_rows": [], "direct lookup_bounds": []}
for rep in range(4):
    for st, sp, obs in cases:
        world = np.ascontiguousarray(obs.vertices)
        speed = np.hypot(st[1], st[3]); hd = np.arctan2(st[3], st[1]); c = table.speed_cell(speed)
        a = (np.zeros(1, dtype=np.int64), np.array([c]), np.array([c]), np.array([st[0]]), np.array([st[2]]), np.array([np.cos(hd)]), np.array([np.sin(hd)]), np.array([max(3 * sp - pred.position_box, 0)]), np.zeros(1))
        scratch = np.stack([a[3], a[4], a[5], a[6], a[7], a[8]])
        at = np.zeros((1, 3, 10)); within = np.zeros((1, 15, 10)); ao = np.empty((3, 10)); wo = np.empty((3, 10))
        order = ["fused _lookup_rows", "direct lookup_bounds"] if rep % 2 == 0 else ["direct lookup_bounds", "fused _lookup_rows"]
        for name in order:
            t0 = time.perf_counter()
            if name[0] == "d":
                lookup_bounds(*pred._table_args, *pred._grid_args, k, p, True, True, world, *a, pw, at_steps, 15, at, within, pred.counters)
            else:
                _lookup_rows(*one[:-4], k, p, True, True, world, a[0], a[1], a[2], scratch, pw, at_steps, 15, at_rows, within_rows, pred.counters, ao, wo)
            T[name].append(time.perf_counter() - t0)
for name, v in T.items():
    print(f"{name}: median {1e3*statistics.median(v):.4f} ms")

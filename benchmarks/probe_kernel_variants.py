"""Compiled-call, error-model and exact-test variants of the lookup kernel on one captured tick (prints figures; not a test).

Usage: ``python benchmarks/probe_kernel_variants.py [--vehicles 10000] [--layout dense] [--repeat 7]``
(run from ``benchmarks/``, like ``bench_kernel_grid.py``).

The tick of :mod:`bench_kernel_grid` (its capture: the :mod:`bench_fleet` scenario after five ticks of the filter)
is given to copies of this checkout's :mod:`premonitor.table.kernels`, each edited as text and imported from a
temporary folder (:func:`probe_within_cost.variant`), alternating, CPU time on one core, for the at-horizon
question alone and with the within-horizon question at every step:

* ``as is``: the kernel unchanged;
* ``exact test called``: :func:`~premonitor.table.kernels.meets_rows` compiled as its own function and called
  (the kernel before it was inlined);
* ``python error model``: :func:`~premonitor.table.kernels.lookup_bounds` with numba's default error model (a
  zero-divisor branch at each division; the kernel before ``error_model="numpy"``);
* ``vertex witness first``: in the exact test, the obstacle-vertex witness before the farthest-edge scan where the
  obstacle's vertex mean is in the set's box (the same answers: a witness vertex rules out the start edge's
  certificate on the same computed values);
* ``branch-free exact test``: the exact test with every certificate and witness evaluated, without early exits
  (bit masks of the witnesses; the same answers);
* ``vertex scan from start``: in the exact test's obstacle-vertex witness, each vertex's edge scan started at
  the edge its vertex mean lies farthest beyond (a conjunction: the same answers);
* ``exact test says meets``: the exact test replaced by "meets" (timing only: wrong bounds).

For each: the best time, the median of the per-pair ratios (``as is`` / variant: above 1, the variant is faster)
and whether the bounds are bit for bit those of ``as is``.  Then the kernel's memory-bound part: the captured
vehicles visited once, and each twice in a row (the second visit finds that vehicle's sets, lanes and grid cells
in cache and its branches trained: the time a perfect visiting order could reach at best); and per step the
grid lookups, grid points asked, grid points left to the tests per set and exact tests per vehicle.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import bench_kernel_grid  # noqa: E402
import probe_within_cost  # noqa: E402
from bench_kernel_grid import N_WITHIN  # noqa: E402
from premonitor.table import kernels  # noqa: E402

ROWS = 20                # position of rows in lookup_bounds' arguments
MR_DECORATOR = '@njit(cache=True, nogil=True, inline="always")\ndef meets_rows('
LB_DECORATOR = '@njit(cache=True, nogil=True, error_model="numpy")\ndef lookup_bounds('
MR_CALL = ("                        meets_rows(verts, normals, offsets, bbox, edges, cand_c, cand_r, cand_t, cand_k, "
           "m, ob, on,\n                                   oo, o, result)")
MEAN = "        cx, cy = vertex_mean(ob[o], n_w)\n        # the edge the point lies farthest beyond"
WITNESS_LOOP = "            for w in range(n_w):\n                if answer >= 0:\n                    break\n"
UNDECIDED = ("        answer = -1                 # -1 undecided, 0 apart (a certificate), 1 meets\n"
             "        if start < 0:\n            start = 0\n")
OUTSIDE = """                if x_lo <= px <= x_hi and y_lo <= py <= y_hi:
                    inside = True
                    for i in range(n_e):
                        if normals[c, r, i, 0] * px + normals[c, r, i, 1] * py > offsets[c, r, i]:
                            inside = False
                            break
"""
VERTEX_FIRST = MEAN.replace("        # the edge", """        tried = False
        if n_e > 0 and x_lo <= cx <= x_hi and y_lo <= cy <= y_hi:
            tried = True
            early = False
            for w in range(n_w):
                px = ob[o, w, 0]
                py = ob[o, w, 1]
""" + OUTSIDE + """                    if inside:
                        early = True
                        break
            if early:
                out[j] = True
                met = groups[j]
                continue
        # the edge""")
BRANCH_FREE = """        if n_w <= 64 and n_v <= 64:
            if start >= 0:
                nx = normals[c, r, start, 0]
                ny = normals[c, r, start, 1]
                lowest = np.inf
                for w in range(n_w):
                    lowest = min(lowest, nx * ob[o, w, 0] + ny * ob[o, w, 1])
                if lowest > offsets[c, r, start] + tol:
                    out[j] = False
                    continue
            certified = False
            ob_in = np.uint64(0)
            for w in range(n_w):
                ob_in |= np.uint64(x_lo <= ob[o, w, 0] <= x_hi and y_lo <= ob[o, w, 1] <= y_hi) << np.uint64(w)
            for i in range(n_e):
                nx = normals[c, r, i, 0]
                ny = normals[c, r, i, 1]
                off = offsets[c, r, i]
                lowest = np.inf
                for w in range(n_w):
                    d = nx * ob[o, w, 0] + ny * ob[o, w, 1]
                    lowest = min(lowest, d)
                    ob_in &= ~(np.uint64(d > off) << np.uint64(w))
                certified = certified | (lowest > off + tol)
            v_in = np.uint64(0)
            for q in range(n_v):
                v_in |= np.uint64(x_lo <= verts[c, r, q, 0] <= x_hi and y_lo <= verts[c, r, q, 1] <= y_hi) << np.uint64(q)
            for w in range(n_w):
                nx = on[o, w, 0]
                ny = on[o, w, 1]
                limit = oo[o, w] + tol
                corner = min(nx * x_lo + ny * y_lo, nx * x_hi + ny * y_lo, nx * x_lo + ny * y_hi, nx * x_hi + ny * y_hi)
                certified = certified | (corner > limit)
                lowest = np.inf
                for q in range(n_v):
                    e = nx * verts[c, r, q, 0] + ny * verts[c, r, q, 1]
                    lowest = min(lowest, e)
                    v_in &= ~(np.uint64(e > oo[o, w]) << np.uint64(q))
                certified = certified | (lowest > limit)
            meets = (start >= 0 and (ob_in != np.uint64(0) or v_in != np.uint64(0))) or not certified
            out[j] = meets
            if meets:
                met = groups[j]
            continue
"""

VARIANTS = {
    "as is": [],
    "exact test called": [(MR_DECORATOR, "@njit(cache=True, nogil=True)\ndef meets_rows(")],
    "python error model": [(LB_DECORATOR, "@njit(cache=True, nogil=True)\ndef lookup_bounds(")],
    "vertex witness first": [(MEAN, VERTEX_FIRST),
                             (WITNESS_LOOP, WITNESS_LOOP.replace("answer >= 0", "answer >= 0 or tried"))],
    "branch-free exact test": [(UNDECIDED, BRANCH_FREE + UNDECIDED)],
    "vertex scan from start": [(OUTSIDE, OUTSIDE.replace(
        "                    for i in range(n_e):\n",
        "                    for step_i in range(n_e):\n                        i = start + step_i\n"
        "                        if i >= n_e:\n                            i -= n_e\n"))],
    "exact test says meets": [(MR_CALL, "                        result[:m] = True")],
}
# per step (counters[7 + i * 15 + step]): grid lookups, grid points asked, left to the tests per set, exact tests
STEP_COUNTS = [("                            if grid_counts:\n", """                            counters[7 + step] += 1
                            counters[22 + step] += _bit_count(wanted)
                            counters[37 + step] += _bit_count(still)
                            if grid_counts:
"""), ("                    counters[2] += m\n", "                    counters[2] += m\n                    counters[52 + step] += m\n")]


def call_args(base: list, n_within: int, counters: int = 7) -> list:
    a = probe_within_cost.call_args(base, counters)
    a[N_WITHIN] = n_within
    a[-2] = np.zeros((base[-2].shape[0], n_within, base[-2].shape[2]))
    return a


def best_of(f, a, repeat: int) -> float:
    f(*a)
    times = []
    for _ in range(repeat):
        start = time.thread_time()
        f(*a)
        times.append(time.thread_time() - start)
    return min(times) * 1e3


def main() -> None:
    args, base = bench_kernel_grid.captured_tick()
    folder = Path(tempfile.mkdtemp(prefix="premonitor-probe-variants-"))
    print(f"{args.layout} layout, V = {args.vehicles}, one captured tick, one core, CPU time, best of {args.repeat} "
          f"(load average {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    modules = {name: probe_within_cost.variant(name, edits, folder) for name, edits in VARIANTS.items()}
    print(f"{'questions':>9} {'variant':>22} {'ms':>7} {'x as is':>7} {'identical':>9}")
    for questions, n_within in (("at", 0), ("at+within", base[N_WITHIN])):
        calls = [(name, m.lookup_bounds, call_args(base, n_within)) for name, m in modules.items()]
        for _, f, a in calls:
            f(*a)
        times = {name: [] for name, _, _ in calls}
        for _ in range(args.repeat):
            for name, f, a in calls:
                start = time.thread_time()
                f(*a)
                times[name].append(time.thread_time() - start)
        ref = calls[0][2]
        for name, f, a in calls:
            same = np.array_equal(a[-3], ref[-3]) and np.array_equal(a[-2], ref[-2])
            ratio = float(np.median(np.array(times["as is"]) / np.array(times[name])))
            print(f"{questions:>9} {name:>22} {min(times[name]) * 1e3:>7.1f} {ratio:>7.2f} {str(same):>9}")
    rows = base[ROWS]
    for questions, n_within in (("at", 0), ("at+within", base[N_WITHIN])):
        a = call_args(base, n_within)
        once = best_of(kernels.lookup_bounds, a, args.repeat)
        a[ROWS] = np.repeat(rows, 2)
        twice = best_of(kernels.lookup_bounds, a, args.repeat)
        print(f"{questions}: vehicles once {once:.1f} ms; each twice in a row {twice:.1f} ms, so a second visit "
              f"{twice - once:.1f} ms ({once / (twice - once):.2f}x faster than the first)")
    counted = probe_within_cost.variant("steps", STEP_COUNTS, folder)
    a = call_args(base, base[N_WITHIN], 67)
    counted.lookup_bounds(*a)
    c = a[-1] / args.vehicles
    print("per vehicle, at+within: step, grid lookups, grid points asked, left to the tests per set, exact tests")
    for step in range(base[N_WITHIN]):
        print(f"{step + 1:>4} {c[7 + step]:>6.2f} {c[22 + step]:>7.1f} {c[37 + step]:>6.2f} {c[52 + step]:>6.2f}")


if __name__ == "__main__":
    main()

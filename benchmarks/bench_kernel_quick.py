"""The lookup kernel's quick answers, on and off, in one run (prints figures; not a test).

Without the lookup grids (:func:`~premonitor.table.kernels.batch_bounds`; with them: ``bench_kernel_grid.py``).

Usage: ``python benchmarks/bench_kernel_quick.py [--vehicles 10000] [--layout dense] [--repeat 5]``

One tick of the :mod:`bench_fleet` scenario (its table, obstacles and vehicles, after five
ticks of the filter) is captured and :func:`~premonitor.table.kernels.batch_bounds` is timed on
it, alternating, one core:

* ``off``: the quick answers switched off in the same kernel (no inner rectangles, support
  values +inf, no inner polygons) and the vehicles in their own order: the box certificate, then the exact test
  of every pair it leaves (the decision path before the quick answers);
* ``sorted``: as ``off``, vehicles in speed-cell order (what ``predict_batch`` does);
* ``on``: inner-rectangle and inner-polygon witnesses and support certificate on, vehicles in speed-cell order.

For each, both questions (``at``: the horizon steps; ``at+within``: every step), best and
median-of-pairs ratio to ``off``, the exact tests per vehicle, and whether the bounds are
bit-for-bit those of ``off``.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

import bench_kernel_grid  # noqa: E402
from bench_kernel_grid import GRIDS  # noqa: E402
from premonitor.table import kernels  # noqa: E402
from premonitor.table.kernels import LANE_SUPPORT  # noqa: E402


def capture(layout: str, vehicles: int, ticks: int = 6):
    """:func:`bench_kernel_grid.capture`'s kernel arguments, as :func:`~premonitor.table.kernels.batch_bounds` takes them."""
    args = bench_kernel_grid.capture(layout, vehicles, ticks)
    args[-1] = np.zeros(5, dtype=np.int64)
    return args[:GRIDS.start] + args[GRIDS.stop:]      # batch_bounds' arguments: without the lookup grids


def main() -> None:
    args, base = bench_kernel_grid.captured_tick(capture)
    lanes_at = 10                                   # positions of the arguments used below
    rows_at, n_within_at = 18, 29
    lanes = base[lanes_at]
    off_lanes = lanes.copy()
    off_lanes[..., 8:10, :] = -1.0                  # no inner rectangle
    n_d = base[11].shape[0]
    off_lanes[..., LANE_SUPPORT:LANE_SUPPORT + n_d, :] = np.inf     # no support certificate
    off_lanes[..., LANE_SUPPORT + n_d:, :] = -np.inf                # no inner polygon
    rows = base[rows_at]
    unsorted = np.sort(rows)
    variants = {"off": (off_lanes, unsorted), "sorted": (off_lanes, rows), "on": (lanes, rows)}
    print(f"{args.layout} layout, V = {args.vehicles}, one captured tick, one core, best of {args.repeat} "
          f"(load average {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    print(f"{'questions':>9} {'variant':>7} {'ms':>8} {'x off':>6} {'exact tests/veh':>15} {'identical':>9}")
    for questions, n_within in (("at", 0), ("at+within", base[n_within_at])):
        calls = {}
        for name, (lane, order) in variants.items():
            a = list(base)
            a[lanes_at], a[rows_at] = lane, order
            a[n_within_at] = n_within
            a[-3] = np.zeros_like(base[-3])                                           # at
            a[-2] = np.zeros((base[-2].shape[0], n_within, base[-2].shape[2]))        # within
            a[-1] = np.zeros(5, dtype=np.int64)
            kernels.batch_bounds(*a)                    # warm (compiled, cached)
            calls[name] = a
        times = {name: [] for name in variants}
        for _ in range(args.repeat):
            for name, a in calls.items():
                a[-1][:] = 0
                start = time.perf_counter()
                kernels.batch_bounds(*a)
                times[name].append(time.perf_counter() - start)
        ref = calls["off"]
        for name, a in calls.items():
            same = np.array_equal(a[-3], ref[-3]) and np.array_equal(a[-2], ref[-2])
            ratio = float(np.median(np.array(times["off"]) / np.array(times[name])))
            print(f"{questions:>9} {name:>7} {min(times[name]) * 1e3:>8.1f} {ratio:>6.2f} "
                  f"{a[-1][2] / len(rows):>15.1f} {str(same):>9}")


if __name__ == "__main__":
    main()

"""The time-to-violation rescans' share of the lazy kernel, on one captured dense tick (prints figures; not a test).

Usage: ``python benchmarks/probe_rescan_cost.py [--vehicles 10000] [--layout dense] [--repeat 7]``

The tick of :mod:`bench_kernel_grid` (its capture: the fleet's exact within steps and threshold) is given to this
checkout's :func:`premonitor.table.kernels.lookup_bounds` twice, alternating, CPU time on one core: with the
captured threshold and with none (NaN: no time to violation, so no interval is scanned again).  Prints the best
time of each, the median ratio (threshold / none) and per vehicle the exact tests, the intervals scanned again
(``counters[7]``) and, where a kernel counts them (``counters[8]``; 0 otherwise), those of them decided by the
lookup grids alone (no tests per set; the others scanned with every test).  docs/fleet.md, "Lazy within steps".
"""

from __future__ import annotations

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

import bench_kernel_grid as grid_bench  # noqa: E402
from premonitor.table import kernels  # noqa: E402


def main() -> None:
    args, base = grid_bench.captured_tick()
    threshold = float(base[grid_bench.EXACT + 1])
    calls = []
    for name, theta in ((f"theta {threshold}", threshold), ("no threshold", np.nan)):
        a = list(base)
        a[grid_bench.EXACT + 1] = theta
        a[-3] = np.zeros_like(base[-3])
        a[-2] = np.zeros_like(base[-2])
        a[-1] = np.zeros(9, dtype=np.int64)
        kernels.lookup_bounds(*a)                       # compile (or load) and warm up
        calls.append((name, a))
    times: dict[str, list[float]] = {name: [] for name, _ in calls}
    for _ in range(args.repeat):
        for name, a in calls:
            start = time.thread_time()
            kernels.lookup_bounds(*a)
            times[name].append(time.thread_time() - start)
    v = base[-2].shape[0]
    runs = args.repeat + 1
    print(f"captured {args.layout} tick, V = {v}, CPU time, best of {args.repeat}, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for name, a in calls:
        c = a[-1] / (v * runs)
        print(f"{name:>14}: {min(times[name]) * 1e3:7.1f} ms  exact tests/veh {c[2]:5.1f}  rescanned/veh {c[7]:5.3f}  "
              f"by the grids alone/veh {c[8]:5.3f}")
    ratio = float(np.median(np.array(times[calls[0][0]]) / np.array(times[calls[1][0]])))
    print(f"ratio threshold / none (median of pairs): {ratio:.3f}")


if __name__ == "__main__":
    main()

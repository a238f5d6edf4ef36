"""The fleet tick's CPU time and the lookup kernel's share of it (prints figures; not a test).

Usage: ``python benchmarks/probe_fleet_split.py [--layout dense] [--vehicles 10000] [--repeat 2]``

:func:`bench_fleet.time_fleet` (the :mod:`bench_fleet` scenario, 20 timed ticks after two warm-up ticks, one core)
with the kernel that ``predict_batch`` calls wrapped to add up its own CPU time (``time.thread_time``) per call:
per timed tick, the whole tick's CPU time and the kernel's, for the at-horizon question and for both questions.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import bench_fleet  # noqa: E402
import premonitor.table.predictor as predictor_module  # noqa: E402
from premonitor.fleet import FleetConfig  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layout", default="dense", choices=list(bench_fleet.LAYOUTS))
    ap.add_argument("--vehicles", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    table = bench_fleet.bench_table()
    side = bench_fleet.LAYOUTS[args.layout]
    data = bench_fleet.scenario(args.vehicles, 22, side)
    obstacles = bench_fleet.obstacles(side)
    real = predictor_module.lookup_bounds
    calls: list[float] = []

    def timed(*a):
        start = time.thread_time()
        real(*a)
        calls.append(time.thread_time() - start)

    predictor_module.lookup_bounds = timed
    try:
        for questions in (("at",), ("at", "within")):
            for _ in range(args.repeat):
                calls.clear()
                _, _, cpu = bench_fleet.time_fleet(table, obstacles, FleetConfig(questions=questions), data,
                                                   args.vehicles)
                kernel = float(np.mean(calls[2:]))            # the timed ticks (after the two warm-up ticks)
                print(f"{'+'.join(questions):>9}: tick {cpu * 1e3:.1f} ms CPU, kernel {kernel * 1e3:.1f} ms, rest "
                      f"{(cpu - kernel) * 1e3:.1f} ms ({args.vehicles / cpu:,.0f} CPU upd/s; load average "
                      f"{' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    finally:
        predictor_module.lookup_bounds = real


if __name__ == "__main__":
    main()

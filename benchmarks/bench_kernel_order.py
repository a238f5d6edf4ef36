"""The lookup kernel on one captured tick with its vehicles visited in other orders (prints figures; not a test).

Usage: ``python benchmarks/bench_kernel_order.py [--vehicles 10000] [--layout dense] [--repeat 5] [--fleet 0]``

The tick of ``bench_kernel_grid.py`` (the :mod:`bench_fleet` scenario after five ticks of the filter, both
questions, with the lookup grids) is captured with the rows ``predict_batch`` passes: its vehicles sorted by
first speed cell (stable).  :func:`~premonitor.table.kernels.lookup_bounds` is then timed, alternating, on one
core, in CPU time (``time.thread_time``), with the same vehicles in other orders:

* ``cell``: as captured (``predict_batch``'s order);
* ``slot``: ascending slot, the order without that sort;
* ``random``: a random permutation;
* ``cell, heading``, ``cell, x/20 m, y``, ``cell, heading/45 deg, x/20 m, y``: within a speed cell, vehicles of
  like pose together (their obstacles in like body-frame places: the same lookup-grid cells and sets).

For each: the best time, the median of the per-pair ratios (``cell`` / this: above 1, faster than ``cell``) and
whether every vehicle's bounds are bit for bit those of ``cell`` (each answer written to the vehicle's own slot).

``--fleet N``: also N alternating pairs of :func:`bench_fleet.time_fleet` runs (both questions, 20 timed ticks)
as ``predict_batch`` runs them (``cell``) and with the kernel given the rows in ascending slot order (``slot``:
``lookup_bounds`` wrapped to sort its rows; the order without ``predict_batch``'s sort): CPU upd/s of each run
and whether the last ticks' bounds are the same.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

import bench_fleet  # noqa: E402
import premonitor.table.predictor as predictor_module  # noqa: E402
from bench_kernel_grid import captured_tick  # noqa: E402
from premonitor.fleet import FleetConfig, FleetMonitor  # noqa: E402
from premonitor.table import kernels  # noqa: E402

ROWS, C0, X0, Y0, CS, SN = 20, 21, 23, 24, 25, 26      # positions in lookup_bounds' arguments


def orders(base: list) -> dict[str, np.ndarray]:
    """The visiting orders timed (permutations of the captured rows)."""
    rows, c0 = base[ROWS], base[C0]
    x0, y0 = base[X0][rows], base[Y0][rows]
    heading = np.arctan2(base[SN][rows], base[CS][rows])
    cell = c0[rows]
    return {
        "cell": rows,
        "slot": np.sort(rows),
        "random": np.random.default_rng(0).permutation(rows),
        "cell, heading": rows[np.lexsort((heading, cell))],
        "cell, x/20 m, y": rows[np.lexsort((y0, np.floor(x0 / 20.0), cell))],
        "cell, heading/45 deg, x/20 m, y": rows[np.lexsort((y0, np.floor(x0 / 20.0), np.floor(heading / (np.pi / 4)),
                                                            cell))],
    }


def fleet_pairs(layout: str, vehicles: int, pairs: int, ticks: int = 22) -> None:
    """``pairs`` alternating fleet runs in ``predict_batch``'s order and in slot order (CPU upd/s)."""
    table = bench_fleet.bench_table()
    side = bench_fleet.LAYOUTS[layout]
    obs = bench_fleet.obstacles(side)
    config = FleetConfig(questions=("at", "within"))
    data = bench_fleet.scenario(vehicles, ticks, side)
    real = predictor_module.lookup_bounds

    def slot_order(*a):
        a = list(a)
        a[ROWS] = np.sort(a[ROWS])
        return real(*a)

    print(f"fleet, {layout} layout, V = {vehicles}, at+within, {ticks - 2} timed ticks, one core, CPU upd/s "
          f"(load average {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    results = {"cell": [], "slot": []}
    for _ in range(pairs):
        for name, kernel in (("cell", real), ("slot", slot_order)):
            predictor_module.lookup_bounds = kernel
            try:
                _, _, cpu_tick = bench_fleet.time_fleet(table, obs, config, data, vehicles)
            finally:
                predictor_module.lookup_bounds = real
            results[name].append(vehicles / cpu_tick)
    ratios = np.array(results["cell"]) / np.array(results["slot"])
    for name, values in results.items():
        print(f"{name:>6} cpu upd/s {' '.join(f'{x:,.0f}' for x in values)}")
    print(f"cell / slot upd/s per pair {' '.join(f'{x:.2f}' for x in ratios)} (median {np.median(ratios):.2f}); "
          f"load average after {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    # the same answers either way (a fleet's last tick, both orders)
    ticks_out = []
    for kernel in (real, slot_order):
        predictor_module.lookup_bounds = kernel
        try:
            fleet = FleetMonitor(table, obs, config, vehicles=vehicles)
            for i in range(4):
                tick = fleet.update(*[data[k][i] for k in ("t", "x", "y", "vx", "vy")])
        finally:
            predictor_module.lookup_bounds = real
        ticks_out.append(tick)
    same = all(np.array_equal(getattr(ticks_out[0], f), getattr(ticks_out[1], f), equal_nan=True)
               for f in ("probability", "probability_within", "alarm", "alarm_within", "status"))
    print(f"fleet outputs of tick 4 identical in both orders: {same}")


def main() -> None:
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--fleet", type=int, default=0, help="alternating pairs of fleet runs (cell order, slot order)")
    fleet = ap.parse_known_args()[0].fleet
    args, base = captured_tick()
    args.fleet = fleet
    assert np.all(np.diff(base[C0][base[ROWS]]) >= 0), "predict_batch's rows are sorted by speed cell"
    calls = {}
    for name, rows in orders(base).items():
        a = list(base)
        a[ROWS] = np.ascontiguousarray(rows)
        a[-3] = np.zeros_like(base[-3])
        a[-2] = np.zeros_like(base[-2])
        a[-1] = np.zeros(7, dtype=np.int64)
        kernels.lookup_bounds(*a)                        # warm (compiled, cached)
        calls[name] = a
    load = os.getloadavg()
    times = {name: [] for name in calls}
    for _ in range(args.repeat):
        for name, a in calls.items():
            start = time.thread_time()
            kernels.lookup_bounds(*a)
            times[name].append(time.thread_time() - start)
    print(f"{args.layout} layout, V = {args.vehicles}, at+within, one captured tick, one core, CPU time, best of "
          f"{args.repeat}, alternating (load average {' '.join(f'{x:.2f}' for x in load)} before, "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} after); vehicles per speed cell: median "
          f"{int(np.median(np.unique(base[C0][base[ROWS]], return_counts=True)[1]))}")
    print(f"{'order':>32} {'ms':>8} {'us/veh':>7} {'x cell':>7} {'identical':>9}")
    ref = calls["cell"]
    for name, a in calls.items():
        same = np.array_equal(a[-3], ref[-3]) and np.array_equal(a[-2], ref[-2])
        ratio = float(np.median(np.array(times["cell"]) / np.array(times[name])))
        best = min(times[name])
        print(f"{name:>32} {best * 1e3:>8.1f} {best * 1e6 / args.vehicles:>7.1f} {ratio:>7.2f} {str(same):>9}")
    if args.fleet:
        fleet_pairs(args.layout, args.vehicles, args.fleet)


if __name__ == "__main__":
    main()

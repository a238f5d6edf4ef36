"""The lookup kernel with and without its lookup grids, in one run (prints figures; not a test).

Usage: ``python benchmarks/bench_kernel_grid.py [--vehicles 10000] [--layout dense] [--repeat 5] [--baseline PATH]``

One tick of the :mod:`bench_fleet` scenario (its table, obstacles and vehicles, after five ticks of
the filter) is captured and, alternating, on one core, timed in CPU time (``time.thread_time``,
less disturbed by other processes than wall time):

* ``grids``: :func:`~premonitor.table.kernels.lookup_bounds` with the predictor's lookup grids
  (what ``predict_batch`` runs);
* ``no grids``: :func:`~premonitor.table.kernels.batch_bounds`, the same kernel without them (every
  grid point to the tests per set).

For each, both questions (``at``: the horizon steps; ``at+within``: every step), the best time,
the median of the per-pair ratios, the decisions per vehicle (exact tests, witness "meets",
support "apart", grid "meets", grid "apart") and whether the bounds are bit for bit the same.
To compare with another checkout's kernel, run ``bench_fleet.py`` with that checkout's ``src``
first on ``PYTHONPATH``, alternating with this one.

``--baseline PATH``: also time another checkout's ``kernels.py`` (copied to a temporary folder and
imported from there, so that numba's cache is written there) on the same captured tick, alternating
with this checkout's, with the lookup grids: best times, the median of the per-pair ratios
(baseline / this) and whether the bounds are bit for bit the same (a baseline that has lazy within steps itself is
timed both ways too: ``baseline ms`` lazy, ``base eager ms`` every step exact, each compared with this checkout's
same mode).  This checkout's kernel runs twice:
``eager`` (every within step exact: the bounds must equal the baseline's at every step) and ``lazy`` (the
captured call's exact within steps and threshold, as the fleet asks: the at bounds and the within bounds
at the exact steps must equal the baseline's, every other step's be ``>=`` it, and the time to violation
be the same; ``identical`` says all of that).  ``exact/veh``: exact tests per vehicle (eager, lazy);
``rescanned/veh``: (vehicle, obstacle) pairs per vehicle whose time-to-violation interval the lazy kernel scanned
again.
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
from premonitor.fleet import FleetConfig, FleetMonitor  # noqa: E402
from premonitor.table import kernels  # noqa: E402

N_WITHIN = 31            # position of n_within in lookup_bounds' arguments
EXACT = 32               # exact_within (then threshold): main 5f604f4's kernel has neither
GRIDS = slice(13, 15)    # grid_frame, grid


def capture(layout: str, vehicles: int, ticks: int = 6) -> list:
    """The kernel arguments of the last of ``ticks`` fleet ticks (both questions)."""
    table = bench_fleet.bench_table()
    side = bench_fleet.LAYOUTS[layout]
    fleet = FleetMonitor(table, bench_fleet.obstacles(side), FleetConfig(questions=("at", "within")),
                         vehicles=vehicles)
    data = bench_fleet.scenario(vehicles, ticks, side)
    captured = []
    real = predictor_module.lookup_bounds
    predictor_module.lookup_bounds = lambda *args: (captured.append(args), real(*args))[1]
    try:
        for i in range(ticks):
            fleet.update(*[data[k][i] for k in ("t", "x", "y", "vx", "vy")])
    finally:
        predictor_module.lookup_bounds = real
    return list(captured[-1])


def captured_tick(capture_fn=capture) -> tuple[argparse.Namespace, list]:
    """The command line (``--vehicles``, ``--layout``, ``--repeat``) and ``capture_fn``'s arguments, pinned to one core."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--vehicles", type=int, default=10000)
    ap.add_argument("--layout", default="dense", choices=list(bench_fleet.LAYOUTS))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline", default=None, help="another checkout's kernels.py, timed alternating with this one")
    args, _ = ap.parse_known_args()
    base = capture_fn(args.layout, args.vehicles)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    return args, base


def load_kernels(path: str):
    """Another checkout's ``kernels.py`` as a module, imported from a copy in a temporary folder."""
    import importlib.util
    import shutil
    import tempfile
    folder = tempfile.mkdtemp(prefix="premonitor-baseline-kernels-")
    copy = os.path.join(folder, "baseline_kernels.py")
    shutil.copyfile(path, copy)
    spec = importlib.util.spec_from_file_location("baseline_kernels", copy)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _eager(a: list) -> list:
    """The arguments ``a`` with every within step exact (this checkout's kernel)."""
    a = list(a)
    a[EXACT] = np.ones(max(len(a[EXACT]), 1), dtype=bool)
    return a


def _ttv(within: np.ndarray, threshold: float) -> np.ndarray:
    """``alerts.time_to_violation`` in steps (h = 1)."""
    from premonitor.monitor.alerts import time_to_violation
    return time_to_violation(within, 1.0, threshold)


def compare_baseline(base: list, path: str, repeat: int) -> None:
    """Time the baseline's ``lookup_bounds`` and this checkout's (eager and lazy within steps), alternating, on the
    captured tick (both questions)."""
    import inspect
    other = load_kernels(path)
    old_signature = "exact_within" not in inspect.signature(other.lookup_bounds.py_func).parameters
    exact = np.asarray(base[EXACT], dtype=bool)
    threshold = float(base[EXACT + 1])
    print(f"baseline {path} vs this checkout, with grids, alternating, CPU time, best of {repeat} "
          f"(load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}); exact within steps "
          f"{[int(n) + 1 for n in np.flatnonzero(exact)]} (and the at-steps), threshold {threshold}")
    print(f"{'questions':>9} {'baseline ms':>11} {'base eager ms':>13} {'eager ms':>8} {'lazy ms':>8} {'x eager':>8} {'x lazy':>7} "
          f"{'identical':>9} {'exact/veh':>9} {'lazy exact/veh':>14} {'rescanned/veh':>13}")
    for questions, n_within in (("at", 0), ("at+within", base[N_WITHIN])):
        calls = []
        variants = [(other.lookup_bounds, "baseline"), (kernels.lookup_bounds, "eager"), (kernels.lookup_bounds, "lazy")]
        if not old_signature:                   # a baseline with lazy within steps: also its eager mode
            variants.append((other.lookup_bounds, "baseline eager"))
        for f, variant in variants:
            a = _eager(base) if variant.endswith("eager") else list(base)
            a[N_WITHIN] = n_within
            a[-3] = np.zeros_like(base[-3])
            a[-2] = np.zeros((base[-2].shape[0], n_within, base[-2].shape[2]))
            a[-1] = np.zeros(8, dtype=np.int64)
            if variant == "baseline" and old_signature:
                del a[EXACT:EXACT + 2]
            f(*a)
            calls.append((f, a))
        times = tuple([] for _ in calls)
        for _ in range(repeat):
            for i, (f, a) in enumerate(calls):
                a[-1][:] = 0
                start = time.thread_time()
                f(*a)
                times[i].append(time.thread_time() - start)
        (_, a0), (_, a1), (_, a2) = calls[:3]
        e0 = calls[3][1] if len(calls) > 3 else a0              # the baseline's every-step-exact bounds
        at_same = np.array_equal(a0[-3], a1[-3]) and np.array_equal(a0[-3], a2[-3]) and np.array_equal(e0[-3], a1[-3])
        eager_same = np.array_equal(e0[-2], a1[-2])
        rows = np.flatnonzero(exact[:n_within])
        lazy_same = np.array_equal(a0[-2][:, rows], a2[-2][:, rows]) and bool(np.all(a2[-2] >= a0[-2]))
        if n_within:
            lazy_same = lazy_same and np.array_equal(_ttv(a0[-2], threshold), _ttv(a2[-2], threshold),
                                                     equal_nan=True)
        same = at_same and eager_same and lazy_same
        r1 = float(np.median(np.array(times[3 if len(calls) > 3 else 0]) / np.array(times[1])))
        r2 = float(np.median(np.array(times[0]) / np.array(times[2])))
        v = base[-2].shape[0]
        base_eager = f"{min(times[3]) * 1e3:.1f}" if len(calls) > 3 else "-"
        print(f"{questions:>9} {min(times[0]) * 1e3:>11.1f} {base_eager:>13} {min(times[1]) * 1e3:>8.1f} {min(times[2]) * 1e3:>8.1f} "
              f"{r1:>8.2f} {r2:>7.2f} {str(same):>9} {a1[-1][2] / v:>9.1f} {a2[-1][2] / v:>14.1f} "
              f"{a2[-1][7] / v:>13.2f}")


def main() -> None:
    args, base = captured_tick()
    if args.baseline:
        compare_baseline(base, args.baseline, args.repeat)
        return
    grid_mb = sum(a.nbytes for a in base[GRIDS]) / 1e6
    print(f"{args.layout} layout, V = {args.vehicles}, one captured tick, one core, CPU time, best of {args.repeat} "
          f"(load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}); grids {grid_mb:.0f} MB, "
          f"cells per side by step {'/'.join(str(int(x)) for x in base[GRIDS][0][0, :, 0, 8])}")
    print(f"{'questions':>9} {'variant':>8} {'ms':>8} {'x no grids':>10} {'exact/veh':>9} {'witness':>8} "
          f"{'support':>8} {'grid in':>8} {'grid out':>8} {'identical':>9}")
    for questions, n_within in (("at", 0), ("at+within", base[N_WITHIN])):
        calls = {}
        for name in ("no grids", "grids"):
            a = _eager(base)                             # every within step exact (batch_bounds' answers)
            a[N_WITHIN] = n_within
            a[-3] = np.zeros_like(base[-3])                                           # at
            a[-2] = np.zeros((base[-2].shape[0], n_within, base[-2].shape[2]))        # within
            a[-1] = np.zeros(7, dtype=np.int64)
            if name == "no grids":
                a = a[:GRIDS.start] + a[GRIDS.stop:]
                a[-1] = np.zeros(5, dtype=np.int64)
                f = kernels.batch_bounds
            else:
                f = kernels.lookup_bounds
            f(*a)                                        # warm (compiled, cached)
            calls[name] = (f, a)
        times = {name: [] for name in calls}
        for _ in range(args.repeat):
            for name, (f, a) in calls.items():
                a[-1][:] = 0
                start = time.thread_time()
                f(*a)
                times[name].append(time.thread_time() - start)
        ref = calls["no grids"][1]
        for name, (f, a) in calls.items():
            same = np.array_equal(a[-3], ref[-3]) and np.array_equal(a[-2], ref[-2])
            ratio = float(np.median(np.array(times["no grids"]) / np.array(times[name])))
            c = np.zeros(7)
            c[:len(a[-1])] = a[-1] / args.vehicles
            print(f"{questions:>9} {name:>8} {min(times[name]) * 1e3:>8.1f} {ratio:>10.2f} {c[2]:>9.1f} {c[3]:>8.1f} "
                  f"{c[4]:>8.1f} {c[5]:>8.1f} {c[6]:>8.1f} {str(same):>9}")


if __name__ == "__main__":
    main()

"""Fleet monitor throughput and memory on one core (prints figures; not a test).

Usage: ``python benchmarks/bench_fleet.py [--vehicles 1 100 10000] [--ticks 20] [--single-subset 200]``

Setup: a 41-point CT table (turn rates [-0.6, 0.6] rad/s, speeds 10-25 m/s in
0.1 m/s cells, 15 steps of 0.4 s; built once with 2 workers and cached in the
temp dir), horizons 2/4/6 s, 10 obstacles (5 m squares).  Two layouts:

* ``sparse``: vehicles and obstacles spread uniformly over 5 km x 5 km (a
  realistic UTM density: an obstacle is rarely within a vehicle's 6 s reach);
* ``dense``: vehicles and obstacles in one 200 m x 200 m box (every obstacle
  near every vehicle: the worst case for the intersection tests).

Vehicles fly constant turns (12-22 m/s, turn rates within +-0.3 rad/s), GPS
noise 0.5 m / 0.2 m/s, one measurement every 0.4 s.  Throughput is
vehicle-updates per second of :meth:`FleetMonitor.update` (filter + lookup +
intersection + alert levels, everything a tick does) after a warm-up tick, in wall
time (``upd/s``) and in the thread's CPU time (``cpu upd/s``, ``time.thread_time``:
less disturbed by other processes on a shared machine); the
baseline is a Python loop over single :class:`~premonitor.monitor.Monitor`
objects (:func:`~premonitor.fleet.single_monitor`: the same batch code, one
vehicle per call), timed on all vehicles up to ``--single-subset`` and on that
many vehicles (extrapolated per vehicle) above.  ``us/upd`` at ``V = 1`` is the
per-update cost of a batch of one (target <= 100 us); the dense layout at
``V = 10000`` has the throughput target (>= 100,000 updates/s on one core).
Memory: the shared set arrays (once per process, whatever V), the persistent
per-vehicle filter state, and the tracemalloc peak of three ticks (temporaries
plus the returned :class:`FleetTick`) divided by V.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from premonitor.fleet import FleetConfig, FleetMonitor, single_monitor  # noqa: E402
from premonitor.geometry.obstacles import ObstacleSet, square  # noqa: E402
from premonitor.models import CoordinatedTurn  # noqa: E402
from premonitor.table import TableSpec, load_table, precompute, save_table  # noqa: E402
from premonitor.table.cache import table_digest  # noqa: E402

SPEC = TableSpec(speed_min=10.0, speed_max=25.0, speed_cell=0.1, inputs=(("turn_rate", -0.6, 0.6, 41),))
LAYOUTS = {"sparse": 5000.0, "dense": 200.0}


def bench_table(workers: int = 2, spec: TableSpec = SPEC):
    """The benchmark table, built once and cached in the temp dir (keyed on the spec and the engine's source)."""
    path = Path(tempfile.gettempdir()) / f"premonitor-bench-fleet-{table_digest(spec)}.npz"
    if not path.exists():
        t = time.perf_counter()
        save_table(precompute(spec, workers=workers), path)
        print(f"built the table ({spec.cells} sets) in {time.perf_counter() - t:.1f} s -> {path}")
    return load_table(path)


def scenario(v: int, ticks: int, side: float, seed: int = 0) -> dict[str, np.ndarray]:
    """``(ticks, v)`` noisy ENU measurements of constant-turn flights over a ``side`` x ``side`` square."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(-np.pi, np.pi, v)
    speed = rng.uniform(12.0, 22.0, v)
    state = np.stack([rng.uniform(0, side, v), speed * np.cos(heading), rng.uniform(0, side, v),
                      speed * np.sin(heading)], axis=1)
    omega = np.where(rng.uniform(size=v) < 0.6, rng.uniform(-0.05, 0.05, v), rng.uniform(-0.3, 0.3, v))
    model = CoordinatedTurn()
    out = {k: np.empty((ticks, v)) for k in ("t", "x", "y", "vx", "vy")}
    for i in range(ticks):
        z = state + rng.normal(size=state.shape) * [0.5, 0.2, 0.5, 0.2]
        out["t"][i] = i * 0.4
        out["x"][i], out["vx"][i], out["y"][i], out["vy"][i] = z.T
        state = model.step(state, omega[:, None], 0.4)
    return out


def obstacles(side: float, n: int = 10, seed: int = 1) -> ObstacleSet:
    rng = np.random.default_rng(seed)
    return ObstacleSet(tuple(square(*rng.uniform(0, side, 2), 5.0, f"o{i}") for i in range(n)))


def time_fleet(table, obs, config, data, v):
    fleet = FleetMonitor(table, obs, config, vehicles=v)
    args = lambda i: [data[k][i] for k in ("t", "x", "y", "vx", "vy")]  # noqa: E731
    fleet.update(*args(0))                                  # warm-up (RESET tick; numba compiled/cached)
    fleet.update(*args(1))
    fleet.counters[:] = 0
    n = data["t"].shape[0] - 2
    start = time.perf_counter()
    cpu = time.thread_time()
    for i in range(2, data["t"].shape[0]):
        tick = fleet.update(*args(i))
    cpu = time.thread_time() - cpu
    elapsed = time.perf_counter() - start
    assert np.all(tick.status == 0), np.unique(tick.status, return_counts=True)
    return elapsed / n, fleet.counters / n, cpu / n


def time_single(table, obs, config, data, v):
    predictor = config.predictor(table)                                  # stateless: one for all monitors
    monitors = [single_monitor(table, obs, config, predictor) for _ in range(v)]
    cols = [[data[k][:, j].tolist() for k in ("t", "x", "y", "vx", "vy")] for j in range(v)]
    for j, m in enumerate(monitors):                         # the same two warm-up ticks
        for i in (0, 1):
            m.update(*(c[i] for c in cols[j]))
    n = data["t"].shape[0] - 2
    start = time.perf_counter()
    for i in range(2, data["t"].shape[0]):
        for j, m in enumerate(monitors):
            m.update(*(c[i] for c in cols[j]))
    return (time.perf_counter() - start) / n / v              # seconds per vehicle-update


def memory(table, obs, config, data, v):
    """(shared bytes, per-vehicle state bytes, tick peak bytes) of a fleet of ``v``."""
    fleet = FleetMonitor(table, obs, config, vehicles=v)
    shared = sum(a.nbytes for a in (*fleet.predictor._table_args, *getattr(fleet.predictor, "_grid_args", ())))
    filt = fleet.filter
    state = sum(a.nbytes for a in (fleet._active, filt.has_anchor, filt.anchor_t, filt.anchor_state,
                                   filt.posterior, filt.prior, fleet._index))
    tracemalloc.start()
    for i in range(3):
        tick = fleet.update(*[data[k][i] for k in ("t", "x", "y", "vx", "vy")])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    del tick, fleet
    return shared, state, peak


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--vehicles", type=int, nargs="+", default=[1, 100, 10000])
    ap.add_argument("--ticks", type=int, default=22, help="ticks per run (2 of them warm-up)")
    ap.add_argument("--single-subset", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2, help="processes for building the table (once)")
    ap.add_argument("--layouts", nargs="+", default=list(LAYOUTS))
    ap.add_argument("--forward-kind", default="default", help="'ct-heading': the issue-11 sets (same grid)")
    args = ap.parse_args()
    table = bench_table(args.workers, dataclasses.replace(SPEC, forward_kind=args.forward_kind))
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})   # one core from here on
    print(f"table: {SPEC.cells} sets, K = {len(table.grid_points)}, {SPEC.steps} steps, "
          f"{table.vertices.shape[-2]} vertices per set; horizons 2/4/6 s; 10 obstacles; one core")
    print(f"{'layout':>6} {'questions':>9} {'V':>6} {'ms/tick':>9} {'upd/s':>10} {'us/upd':>8} "
          f"{'single us/upd':>13} {'x single':>8} {'near pairs/veh':>14} {'exact tests/veh':>15} {'cpu upd/s':>10}")
    target = {("dense", 10000): 100_000}
    for layout in args.layouts:
        side = LAYOUTS[layout]
        obs = obstacles(side)
        for questions in (("at",), ("at", "within")):
            config = FleetConfig(questions=questions)
            for v in args.vehicles:
                ticks = max(args.ticks, 202) if v == 1 else args.ticks
                data = scenario(v, ticks, side)
                per_tick, counters, cpu_tick = time_fleet(table, obs, config, data, v)
                sub = min(v, args.single_subset)
                sub_data = {k: a[:min(ticks, 22), :sub] for k, a in data.items()}
                single = time_single(table, obs, config, sub_data, sub)
                note = "" if sub == v else f"  (single: {sub} vehicles, extrapolated)"
                print(f"{layout:>6} {'+'.join(questions):>9} {v:>6} {per_tick * 1e3:>9.3f} {v / per_tick:>10.0f} "
                      f"{per_tick / v * 1e6:>8.2f} {single * 1e6:>13.1f} {single / (per_tick / v):>8.1f} "
                      f"{counters[0] / v:>14.2f} {counters[2] / v:>15.1f} {v / cpu_tick:>10.0f}{note}"
                      + (f"  (target >= {target[layout, v]:,} upd/s)" if (layout, v) in target else "")
                      + ("  (target <= 100 us/upd)" if v == 1 else ""))
    v = max(args.vehicles)
    shared, state, peak = memory(table, obstacles(LAYOUTS["sparse"]), FleetConfig(),
                                 scenario(v, 3, LAYOUTS["sparse"]), v)
    print(f"memory at V = {v} (both questions): shared table arrays {shared / 1e6:.0f} MB (once per process); "
          f"per vehicle {state / v:.0f} B filter state + {peak / v:.0f} B tick peak (tracemalloc, incl. the "
          f"returned FleetTick) = {(state + peak) / v / 1e3:.2f} kB")

if __name__ == "__main__":
    main()

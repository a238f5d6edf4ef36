"""Single-vehicle monitor, end to end through ``Monitor.replay`` (issue 12): per-tick cost, sampler over reach.

Run:  .venv/bin/python benchmarks/bench_replay.py [--repeat 5] [--table-preset paper-ct]

Prints figures, asserts nothing.  The bundled ALFA flight (331 ticks, 0.4 s), the demo's 12
obstacles, horizons 2/4/6 s, alert levels and time to violation on (the monitor asks every step
1..15), one core.  Each method replays the whole flight through a fresh :class:`Monitor` (the
library call behind ``premonitor replay``: filter, prediction, alerts, the per-tick record),
best of ``--repeat`` passes, in the same run:

* ``reach``: the cached paper-ct table (``TablePredictor``, a batch of one);
* ``sampling``: 100 simulations per grid point (the paper's baseline);

then the ratio sampling / reach per tick (target >= 50x) and the reach monitor's time per
update (target <= 0.1 ms), wall clock and CPU time (the thread's; on a shared, loaded machine the wall
clock also counts time the process waited for the core), and the load average.  Table loading is not timed (done once before).
"""

from __future__ import annotations

import argparse
import os
import time
from importlib import resources

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from premonitor.cli.demo import demo_obstacles, demo_track_path  # noqa: E402
from premonitor.io.track import read_track  # noqa: E402
from premonitor.monitor.factory import MonitorSettings, build_monitor  # noqa: E402
from premonitor.table import TablePredictor, load_table  # noqa: E402
from premonitor.table.cache import cached_preset_table  # noqa: E402


def per_tick(make, track, repeat: int) -> tuple[float, float]:
    """Best seconds per tick of ``make().replay(track)`` over ``repeat`` passes (one warm-up first): wall
    clock, and this thread's CPU time (which time spent descheduled on a loaded machine does not inflate)."""
    make().replay(track)
    best = cpu = float("inf")
    for _ in range(repeat):
        monitor = make()
        start, start_cpu = time.perf_counter(), time.thread_time()
        monitor.replay(track)
        best = min(best, (time.perf_counter() - start) / len(track))
        cpu = min(cpu, (time.thread_time() - start_cpu) / len(track))
    return best, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--table-preset", default="paper-ct")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    with resources.as_file(demo_track_path()) as path:
        track = read_track(path)
    obstacles = demo_obstacles(track)
    table = load_table(cached_preset_table(args.table_preset, log=lambda *_: None))
    predictor = TablePredictor(table)
    reach = per_tick(lambda: build_monitor(obstacles, MonitorSettings(), predictor=predictor), track, args.repeat)
    sampling = per_tick(lambda: build_monitor(obstacles, MonitorSettings(method="sampling")), track, args.repeat)
    print(f"replay of the bundled flight ({len(track)} ticks, {len(obstacles)} obstacles, horizons 2/4/6 s, "
          f"alerts on, one core, best of {args.repeat}):")
    print(f"  reach ({args.table_preset}): {reach[0] * 1e3:.4f} ms per update (target <= 0.1 ms); "
          f"CPU time {reach[1] * 1e3:.4f} ms")
    print(f"  sampling (100 per grid point): {sampling[0] * 1e3:.3f} ms per update; CPU time {sampling[1] * 1e3:.3f} ms")
    print(f"  ratio sampling / reach per tick: {sampling[0] / reach[0]:.1f}x (target >= 50x); "
          f"CPU time {sampling[1] / reach[1]:.1f}x")
    print(f"  load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()

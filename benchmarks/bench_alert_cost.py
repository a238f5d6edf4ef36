"""What the alert levels cost per single-vehicle tick (the demo flight, paper-ct table, 12 obstacles).

Prints, best of 5 passes over the 331 ticks of the bundled flight, one core:

* the table predictor asked for the horizon steps only (5, 10, 15) and for every step 1..15, as
  the monitor now asks (the per-step within-horizon bounds give ``time_to_violation_s``), and
  their ratio;
* the alert step of :class:`~premonitor.monitor.Monitor` (raw levels, time to violation,
  persistence and hold, the result record) per tick.

Run: ``python benchmarks/bench_alert_cost.py``
"""

from __future__ import annotations

import time
from importlib import resources

from premonitor.cli.demo import demo_obstacles, demo_track_path
from premonitor.io.track import read_track
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.table.cache import cached_preset_table


def main() -> None:
    with resources.as_file(demo_track_path()) as path:
        track = read_track(path)
    obstacles = demo_obstacles(track)
    settings = MonitorSettings(method="reach", table=str(cached_preset_table("paper-ct")))
    monitor = build_monitor(obstacles, settings)
    results = monitor.replay(track)
    model, predictor, points = monitor.filter.model, monitor.predictor, monitor.filter.grid.points
    states = [model.state_from_track(track.x[i], track.y[i], track.vx[i], track.vy[i]) for i in range(len(track))]
    cases = [(i, r.posterior) for i, r in enumerate(results) if r.posterior is not None]
    timing = {}
    for label, steps in (("horizon steps", tuple(monitor.steps)), ("every step", monitor._all_steps)):
        best = float("inf")
        for _ in range(5):
            start = time.perf_counter()
            for i, weights in cases:
                predictor.predict(states[i], points, weights, obstacles, steps)
            best = min(best, (time.perf_counter() - start) / len(cases))
        timing[label] = best
        print(f"predict, {label:13s} {steps}: {best * 1e6:7.1f} us per tick")
    print(f"every step / horizon steps: {timing['every step'] / timing['horizon steps']:.2f}")
    best = float("inf")
    for _ in range(5):
        fresh = build_monitor(obstacles, settings)
        raw = [fresh._predict_tick(track.t[i], track.x[i], track.y[i], track.vx[i], track.vy[i])
               for i in range(len(track))]
        start = time.perf_counter()
        for r in raw:
            fresh._with_alerts(r)
        best = min(best, (time.perf_counter() - start) / len(raw))
    print(f"alert step (levels, time to violation, persistence, hold, record): {best * 1e6:.1f} us per tick")


if __name__ == "__main__":
    main()

"""What the alert levels cost per single-vehicle tick (the demo flight, paper-ct table, 12 obstacles).

Prints, best of 5 passes over the 331 ticks of the bundled flight, one core:

* the table predictor asked for the horizon steps only (5, 10, 15), for every step 1..15 through
  ``predict`` (at and within at every step, as the monitor asked before issue 12's batch
  monitor), and as the monitor now asks it (``predict_batch``, a batch of one: the at-horizon
  question at the horizon steps, the within-horizon question at every step, which gives
  ``time_to_violation_s``), and the ratios to the first;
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
    import numpy as np
    sigma = (np.array([settings.sigma_position]), np.array([settings.sigma_velocity]))
    calls = {
        "horizon steps": lambda s, w: predictor.predict(s, points, w, obstacles, tuple(monitor.steps)),
        "every step": lambda s, w: predictor.predict(s, points, w, obstacles, monitor._all_steps),
        "as the monitor": lambda s, w: predictor.predict_batch(s[None], w[None], obstacles, monitor._batch_at,
                                                               monitor._all_steps[-1], sigma),
    }
    for label, call in calls.items():
        best = float("inf")
        for _ in range(5):
            start = time.perf_counter()
            for i, weights in cases:
                call(states[i], weights)
            best = min(best, (time.perf_counter() - start) / len(cases))
        timing[label] = best
        print(f"predict, {label:14s}: {best * 1e6:7.1f} us per tick")
    for label in ("every step", "as the monitor"):
        print(f"{label} / horizon steps: {timing[label] / timing['horizon steps']:.2f}")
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

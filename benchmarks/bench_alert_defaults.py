"""Choose the alert persistence and hold defaults: flicker against late alerts on real flights.

Flights: the bundled ALFA Carbon-Z flight (GPS, 0.4 s) and the ALFA flights under
``../shared/data/alfa-merged`` (velocity integrated, resampled to 0.4 s), each
through the reach-table monitor (``paper-ct``, theta 0.95, horizons 2/4/6 s).

Encounters, placed from the realised track every 10 s (as the demo places them):
an *on-path* 5 x 5 m square centred on the position at ``t_c`` (the vehicle flies
through it; arrival = first tick inside) and an *off-path* one 20 m to the right
of the direction of travel there (a near miss that should not alarm).

The raw levels of every tick are computed once per flight; each persistence /
hold candidate is then replayed over them with :class:`AlertTracker`, so all
candidates see the same predictions.  Per candidate:

* ``late warning``: on-path encounters whose reported level reached ``warning``
  (the 2 s level) less than 1.6 s before arrival, i.e. more than one tick after
  an ideal 2 s warning, or never;
* ``late corrective``: the same for ``corrective`` or higher (4 s level) with
  less than 3.6 s;
* ``missed``: no alert at all within 10 s before arrival;
* ``lead_s``: median time from the first reported warning / corrective+ level
  (within 10 s before arrival) to arrival;
* ``flicker``: level drops followed by a rise again within 4 s, per obstacle and
  flight-hour (all obstacles), the on-off-on chatter a ground station shows;
* ``changes_h``: reported level changes per obstacle-hour;
* ``raises_h``: alerts raised out of ``none`` per obstacle-hour;
* ``nuisance``: off-path encounters with a reported ``corrective`` or ``warning``
  level within 8 s before the closest approach.

Run: ``python benchmarks/bench_alert_defaults.py [--flights N]`` (about 2-4 min
with all flights on one core once the table is cached).
"""

from __future__ import annotations

import argparse
import glob
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np

from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.io.flight import read_flight
from premonitor.io.track import read_track
from premonitor.monitor.alerts import AlertConfig, AlertTracker
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.table.cache import cached_preset_table

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
#: (M, N, hold s, escalate)
CANDIDATES = [(1, 1, 0.0, False), (1, 1, 2.0, False), (2, 3, 0.0, False), (2, 3, 2.0, False), (2, 3, 4.0, False),
              (3, 3, 2.0, False), (2, 3, 0.0, True), (2, 3, 1.0, True), (2, 3, 2.0, True), (2, 3, 4.0, True),
              (3, 3, 2.0, True), (3, 5, 2.0, True)]


def flights(limit: int | None):
    with resources.as_file(resources.files("premonitor") / "data" / "alfa_carbonz_2018-07-18-15-53-31.csv") as p:
        yield "bundled", read_track(p)
    files = sorted(glob.glob(str(DATA / "alfa-merged" / "*" / "*.csv")))
    for f in files[:limit]:
        try:
            yield Path(f).stem, read_flight(f, "alfa-merged", resample=0.4)
        except Exception as exc:  # a flight that does not read is reported, not fatal
            print(f"skip {f}: {exc}", file=sys.stderr)


def encounters(track, every=10.0, offset=20.0):
    obstacles, arrivals = [], []
    t = track.t
    for k, tc in enumerate(np.arange(t[0] + 10.0, t[-1] - 2.0, every)):
        i = int(np.argmin(np.abs(t - tc)))
        if not (np.isfinite(track.x[i]) and track.speed[i] > 5.0):
            continue
        heading = np.arctan2(track.vy[i], track.vx[i])
        right = np.array([np.sin(heading), -np.cos(heading)])
        cx, cy = track.x[i], track.y[i]
        inside = (np.abs(track.x - cx) <= 2.5) & (np.abs(track.y - cy) <= 2.5) & (t >= tc - 3) & (t <= tc)
        arrivals.append(float(t[np.argmax(inside)]) if inside.any() else float(t[i]))
        obstacles.append(square(cx, cy, 5.0, f"on{k}"))
        obstacles.append(square(cx + offset * right[0], cy + offset * right[1], 5.0, f"off{k}"))
    return ObstacleSet(tuple(obstacles)), np.array(arrivals)


def raw_run(track, obstacles, table):
    settings = MonitorSettings(method="reach", table=table, alerts=AlertConfig(raise_m=1, raise_n=1, hold_s=0.0))
    monitor = build_monitor(obstacles, settings)
    results = monitor.replay(track)
    t = np.array([r.t for r in results])
    predicted = np.array([r.alert_raw is not None for r in results])
    raw = np.array([r.alert_raw if r.alert_raw is not None else np.zeros(len(obstacles), np.int8) for r in results])
    return t, raw, predicted


def apply(config, t, raw, predicted):
    tracker = AlertTracker(config, 1, raw.shape[1])
    return np.stack([tracker.update(t[i:i + 1], raw[i:i + 1], predicted[i:i + 1])[0] for i in range(len(t))])


def score(levels, t, arrivals):
    n_o = levels.shape[1]
    on, off = np.arange(0, n_o, 2), np.arange(1, n_o, 2)
    late = late_c = missed = nuisance = 0
    leads, warn_leads = [], []
    for j, ta in zip(on, arrivals):
        window = (t >= ta - 10.0) & (t < ta)
        lv = levels[window, j]
        tw = t[window]
        missed += int(not (lv > 0).any())
        lead_w = ta - tw[np.argmax(lv >= 3)] if (lv >= 3).any() else 0.0
        lead_c = ta - tw[np.argmax(lv >= 2)] if (lv >= 2).any() else 0.0
        late += int(lead_w < 1.6 - 1e-9)
        late_c += int(lead_c < 3.6 - 1e-9)
        if (lv >= 2).any():
            leads.append(lead_c)
        if (lv >= 3).any():
            warn_leads.append(lead_w)
    for j, ta in zip(off, arrivals):
        window = (t >= ta - 8.0) & (t <= ta)
        nuisance += int((levels[window, j] >= 2).any())
    flicker = changes = raises = 0
    for j in range(n_o):
        lv = levels[:, j].astype(int)
        d = np.diff(lv)
        changes += int(np.count_nonzero(d))
        raises += int(np.count_nonzero((lv[:-1] == 0) & (lv[1:] > 0)))
        drops = np.nonzero(d < 0)[0]
        rises = np.nonzero(d > 0)[0]
        for k in drops:
            later = rises[rises > k]
            if later.size and t[later[0] + 1] - t[k + 1] <= 4.0:
                flicker += 1
    return dict(late=late, late_c=late_c, missed=missed, leads=leads, warn_leads=warn_leads, nuisance=nuisance,
                flicker=flicker, changes=changes, raises=raises, n_on=len(on), n_off=len(off))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--flights", type=int, default=None, help="use only the first N merged flights")
    args = parser.parse_args()
    table = str(cached_preset_table("paper-ct"))
    totals = {c: dict(late=0, late_c=0, missed=0, leads=[], warn_leads=[], nuisance=0, flicker=0, changes=0, raises=0, n_on=0, n_off=0)
              for c in CANDIDATES}
    hours = obstacle_hours = 0.0
    started = time.perf_counter()
    n_flights = ticks = 0
    for name, track in flights(args.flights):
        obstacles, arrivals = encounters(track)
        if len(obstacles) == 0:
            continue
        t, raw, predicted = raw_run(track, obstacles, table)
        n_flights += 1
        ticks += len(t)
        duration = (t[-1] - t[0]) / 3600.0
        hours += duration
        obstacle_hours += duration * len(obstacles)
        for c in CANDIDATES:
            s = score(apply(AlertConfig(raise_m=c[0], raise_n=c[1], hold_s=c[2], escalate=c[3]), t, raw, predicted), t, arrivals)
            for key, value in s.items():
                totals[c][key] += value
    print(f"{n_flights} flights, {hours * 3600:.0f} s, {ticks} ticks, {totals[CANDIDATES[0]]['n_on']} on-path and "
          f"{totals[CANDIDATES[0]]['n_off']} off-path encounters ({time.perf_counter() - started:.0f} s)")
    print("| M of N | hold s | escalate | late warning (<1.6 s) | late corrective (<3.6 s) | missed | median warning lead s | "
          "median corrective lead s | flicker /obstacle-h | changes /obstacle-h | raises /obstacle-h | off-path corrective+ |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c in CANDIDATES:
        s = totals[c]
        lead = np.median(s["leads"]) if s["leads"] else float("nan")
        wlead = np.median(s["warn_leads"]) if s["warn_leads"] else float("nan")
        print(f"| {c[0]}/{c[1]} | {c[2]:g} | {'yes' if c[3] else 'no'} | {s['late']} of {s['n_on']} | {s['late_c']} | {s['missed']} | {wlead:.1f} | "
              f"{lead:.1f} | "
              f"{s['flicker'] / obstacle_hours:.1f} | {s['changes'] / obstacle_hours:.1f} | {s['raises'] / obstacle_hours:.1f} | "
              f"{s['nuisance']} of {s['n_off']} |")


if __name__ == "__main__":
    main()

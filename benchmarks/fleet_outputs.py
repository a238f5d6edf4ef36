"""Every per-vehicle output of a fleet run, written to one ``.npz`` (for a byte comparison of two checkouts; not a test).

Usage: ``python benchmarks/fleet_outputs.py OUT.npz [--layout dense] [--vehicles 2000] [--ticks 8] [--threshold T]
[--alert-horizons 1.5,1.0,0.5] [--alert-question within|at]``

The :mod:`bench_fleet` scenario (its table, obstacles and vehicles), both questions, every tick's array fields of
:class:`~premonitor.fleet.FleetTick` (status, probabilities at and within the horizons, alarms, alert levels, time
to violation, ...) stacked over the ticks.  Run it with two checkouts' ``src`` on ``PYTHONPATH`` and compare the
two files with ``cmp`` (``np.savez`` writes no time stamps: equal arrays give equal files).  ``--threshold`` (default
the config's 0.95) and the alert options change :class:`~premonitor.fleet.FleetConfig`'s: a lower theta puts more
times to violation between the exact within steps (only the public API is used, so main's ``src`` runs it too).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import bench_fleet
from premonitor.fleet import FleetConfig, FleetMonitor
from premonitor.monitor.alerts import AlertConfig


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--layout", default="dense", choices=list(bench_fleet.LAYOUTS))
    ap.add_argument("--vehicles", type=int, default=2000)
    ap.add_argument("--ticks", type=int, default=8)
    ap.add_argument("--threshold", type=float, default=None)
    ap.add_argument("--alert-horizons", default=None, help="comma-separated seconds, longest first")
    ap.add_argument("--alert-question", default="within", choices=("within", "at"))
    args = ap.parse_args()
    options = {} if args.threshold is None else {"threshold": args.threshold}
    horizons = None if args.alert_horizons is None else tuple(float(x) for x in args.alert_horizons.split(","))
    options["alerts"] = AlertConfig(horizons=horizons, question=args.alert_question)
    side = bench_fleet.LAYOUTS[args.layout]
    fleet = FleetMonitor(bench_fleet.bench_table(), bench_fleet.obstacles(side), FleetConfig(questions=("at", "within"), **options),
                         vehicles=args.vehicles)
    data = bench_fleet.scenario(args.vehicles, args.ticks, side)
    fields: dict[str, list] = {}
    for i in range(args.ticks):
        tick = fleet.update(*[data[k][i] for k in ("t", "x", "y", "vx", "vy")])
        for f in dataclasses.fields(tick):
            value = getattr(tick, f.name)
            if isinstance(value, np.ndarray):
                fields.setdefault(f.name, []).append(value)
    np.savez(args.out, **{name: np.stack(values) for name, values in fields.items()})
    print(f"{args.out}: {', '.join(f'{n} {np.stack(v).shape}' for n, v in fields.items())}")


if __name__ == "__main__":
    main()

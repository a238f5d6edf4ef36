"""Every per-vehicle output of a fleet run, written to one ``.npz`` (for a byte comparison of two checkouts; not a test).

Usage: ``python benchmarks/fleet_outputs.py OUT.npz [--layout dense] [--vehicles 2000] [--ticks 8]``

The :mod:`bench_fleet` scenario (its table, obstacles and vehicles), both questions, every tick's array fields of
:class:`~premonitor.fleet.FleetTick` (status, probabilities at and within the horizons, alarms, alert levels, time
to violation, ...) stacked over the ticks.  Run it with two checkouts' ``src`` on ``PYTHONPATH`` and compare the
two files with ``cmp`` (``np.savez`` writes no time stamps: equal arrays give equal files).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import bench_fleet
from premonitor.fleet import FleetConfig, FleetMonitor


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--layout", default="dense", choices=list(bench_fleet.LAYOUTS))
    ap.add_argument("--vehicles", type=int, default=2000)
    ap.add_argument("--ticks", type=int, default=8)
    args = ap.parse_args()
    side = bench_fleet.LAYOUTS[args.layout]
    fleet = FleetMonitor(bench_fleet.bench_table(), bench_fleet.obstacles(side), FleetConfig(questions=("at", "within")),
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

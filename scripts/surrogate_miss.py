"""The surrogate's missed-collision rate at the alarm threshold against the evaluated one (a check after the fact).

`calibrate --levels auto` constrains the surrogate missed-collision rate at theta (docs/forward-model.md,
"Choosing the levels"). This asks whether that surrogate is a good proxy of the monitor's missed rate, for
result folders of a LOFO fold (each with its `spec.toml` and `operating_point.csv`). Per folder, per horizon:

- `inner`: the quantity the choice constrains, on the inner held-out windows of the fold's training flights
  (each level fitted on the other inner folds), for the folder's level set;
- `scored`: the same surrogate on the scored fold's windows with the folder's own spec (its levels' bands and q);
- `paper` / `unselected`: the evaluated missed rate at theta (`operating_point.csv`, method reach, at horizon).

Usage: python scripts/surrogate_miss.py --fold A|B DIR... [--theta 0.95]
The fold's flights are read from scripts/fixed_wing_lofo.sh (fold X is scored, the other fold trains).
"""

from __future__ import annotations

import argparse
import csv
import re
from pathlib import Path

import numpy as np

from premonitor.evaluation.pipeline import expand_paths
from premonitor.evaluation.protocol import load_tracks
from premonitor.models.calibration import _windows, flight_steps
from premonitor.models.fixedwing import FixedWingParameters
from premonitor.models.levels import PROTOCOL_HORIZONS, choose_levels, graded_bounds, obstacle_hits
from premonitor.table.spec import TableSpec

ROOT = Path(__file__).resolve().parent.parent


def fold_files(name: str) -> list[str]:
    text = (ROOT / "scripts" / "fixed_wing_lofo.sh").read_text()
    data = re.search(r'^D=(\S+)$', text, re.M).group(1)
    files = re.search(rf'^{name}="([^"]+)"$', text, re.M).group(1).replace("$D", data).split()
    return [str((ROOT / f).resolve()) if not Path(f).is_absolute() else f for f in files]


def steps_of(files: list[str]):
    paths = expand_paths(files)
    return [flight_steps(t, 0.4, name=str(p)) for t, p in zip(load_tracks(paths, 0.4, "auto"), paths)]


def evaluated(directory: Path, placement: str, theta: float) -> list[float]:
    rows = list(csv.DictReader(open(directory / "operating_point.csv")))
    out = []
    for h in PROTOCOL_HORIZONS:
        r = next(r for r in rows if r["placement"] == placement and r["method"] == "reach"
                 and r["question"] == "at_horizon" and float(r["horizon_s"]) == h and abs(float(r["theta"]) - theta) < 1e-9)
        out.append(int(r["missed"]) / int(r["collisions"]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fold", choices=("A", "B"), required=True)
    parser.add_argument("--theta", type=float, default=0.95)
    parser.add_argument("dirs", nargs="+")
    args = parser.parse_args()
    train = steps_of(fold_files("B" if args.fold == "A" else "A"))
    test = steps_of(fold_files(args.fold))
    specs = {d: TableSpec.from_toml(Path(d) / "spec.toml") for d in args.dirs}
    grid = next(iter(specs.values())).input_grid().points[:, 0]
    limits = FixedWingParameters(bank_limit=50.0, roll_rate=70.0, velocity_disturbance=0.0)
    # a plain spec's coverage is the folder's name (scripts/fixed_wing_lofo.sh's coverage-C)
    level_sets = {d: s.steady_levels or (float(re.search(r"coverage-([0-9.]+)", str(d)).group(1)),)
                  for d, s in specs.items()}
    pool = tuple(sorted({c for levels in level_sets.values() for c in levels}))
    inner = {c.levels: c for count in (1, 3) if count <= len(pool)
             for c in choose_levels(train, grid, 15, limits, pool=pool, count=count, folds=5,
                                    threshold=args.theta, miss_target=1.0).candidates}
    win = _windows(test, grid, 15)
    steps = [round(t / 0.4) for t in PROTOCOL_HORIZONS]
    print(f"fold {args.fold} scored ({win.count} windows), theta {args.theta:g}: missed collisions 2 / 4 / 6 s (%)")
    print("| folder | levels | surrogate, inner held-out training | surrogate, scored flights | evaluated, paper "
          "placement | evaluated, unselected |")
    print("|---|---|---|---|---|---|")
    for d, spec in specs.items():
        params = spec.level_parameters()
        hits = [obstacle_hits(win, p, 0.4, steps) for p in params]
        _, pos, _ = graded_bounds([p.manoeuvre_probability for p in params], [h[0] for h in hits], [h[1] for h in hits])
        scored = [float(np.mean(np.round(pos[s], 12) < args.theta)) for s in range(len(steps))]
        levels = level_sets[d]
        inner_missed = inner[levels].missed
        fmt = lambda v: " / ".join(f"{100 * x:.1f}" for x in v)  # noqa: E731
        print(f"| {d} | {'/'.join(f'{c:g}' for c in levels)}{'' if spec.steady_levels else ' (plain)'} | "
              f"{fmt(inner_missed)} | {fmt(scored)} | "
              f"{fmt(evaluated(Path(d), 'paper', args.theta))} | {fmt(evaluated(Path(d), 'unselected', args.theta))} |")


if __name__ == "__main__":
    main()

"""Rank of given level sets under `calibrate --levels auto`'s criterion, on training flights only.

Usage: python scripts/level_choice.py --data FLIGHTS... [--show 0.5,0.7,0.99 0.7,0.9,0.99] [--folds 5]
(docs/results/fixed-wing-lofo-graded/auto/README.md). Reads only the flights given.
"""

from __future__ import annotations

import argparse

from premonitor.evaluation.pipeline import expand_paths
from premonitor.evaluation.protocol import load_tracks
from premonitor.models.calibration import flight_steps
from premonitor.models.fixedwing import FixedWingParameters
from premonitor.models.levels import choose_levels
from premonitor.table.spec import TableSpec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", nargs="+", required=True)
    parser.add_argument("--show", nargs="*", default=[])
    parser.add_argument("--folds", type=int, default=5)
    args = parser.parse_args()
    files = expand_paths(args.data)
    flights = [flight_steps(t, 0.4, name=str(f)) for t, f in zip(load_tracks(files, 0.4, "auto"), files)]
    grid = TableSpec(forward_kind="fixed-wing", h=0.4, steps=15).input_grid().points[:, 0]
    choice = choose_levels(flights, grid, 15, FixedWingParameters(bank_limit=50.0, roll_rate=70.0,
                                                                  velocity_disturbance=0.0), folds=args.folds)
    ranked = sorted(choice.candidates, key=lambda c: -round(c.score, 9))
    print(f"chosen {choice.levels}")
    for text in args.show:
        want = tuple(float(v) for v in text.split(","))
        i = [c.levels for c in ranked].index(want)
        c = ranked[i]
        print(f"{text}: rank {i + 1} of {len(ranked)}, score {c.score:.4f}, per horizon "
              f"{'/'.join(f'{v:.3f}' for v in c.per_horizon)}, refuted {list(c.refuted) or '-'}")


if __name__ == "__main__":
    main()

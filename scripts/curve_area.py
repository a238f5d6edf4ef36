"""Normalised area under an evaluated operating curve up to a false-alarm rate, per horizon (soc.csv).

The same quantity as `calibrate --levels auto`'s criterion, but on the monitor's real curve: the check of the
surrogate after the fact (docs/results/fixed-wing-lofo-graded/auto/README.md).
Usage: python scripts/curve_area.py RESULT_DIR... [--method graded] [--placement unselected] [--cap 0.5]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np


def area(points: list[tuple[float, float]], cap: float) -> float:
    """Points (false-alarm rate, recall) of a curve; upper envelope joined linearly from (0, 0), area to cap / cap."""
    pts = sorted(set(points) | {(0.0, 0.0)})
    f = np.array([p[0] for p in pts])
    r = np.maximum.accumulate(np.array([p[1] for p in pts]))
    grid = np.linspace(0.0, cap, 2001)
    return float(np.trapezoid(np.interp(grid, f, r), grid) / cap) if hasattr(np, "trapezoid") else \
        float(np.trapz(np.interp(grid, f, r), grid) / cap)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+")
    parser.add_argument("--method", default=None, help="method name in soc.csv (default: reach, else graded)")
    parser.add_argument("--placement", default="unselected")
    parser.add_argument("--cap", type=float, default=0.5)
    args = parser.parse_args()
    for d in args.dirs:
        rows = list(csv.DictReader(open(Path(d) / "soc.csv")))
        methods = {r["method"] for r in rows}
        method = args.method or ("graded" if "graded" in methods else "reach")
        out = []
        for h in ("2.0", "4.0", "6.0"):
            pts = [(float(r["false_alarm_rate"]), float(r["recall"])) for r in rows
                   if r["method"] == method and r["placement"] == args.placement and r["question"] == "at_horizon"
                   and r["horizon_s"] == h]
            out.append(area(pts, args.cap))
        print(f"{d} ({method}, {args.placement}): {'/'.join(f'{v:.3f}' for v in out)}, mean {np.mean(out):.3f}")


if __name__ == "__main__":
    main()

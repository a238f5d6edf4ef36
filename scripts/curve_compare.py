"""Operating curves compared at fixed false-alarm rates (issue 10).

Usage: python scripts/curve_compare.py DIR [METHOD] [--counts]   (an ``evaluate --placement unselected --baselines``
folder). For each horizon (unselected placement, at the horizon) and false-alarm rate 10, 20, ..., 70 %: the highest
recall METHOD's curve (default ``reach``) reaches at a false-alarm rate <= that, and the best baseline's
(every other method in ``soc.csv`` but sampling is a baseline here too); ``+`` where METHOD's is higher.
``--counts`` adds one line below the table: the cells where METHOD's is higher (strictly) and where it is not lower
(higher or equal, to 1e-12: a tie at 100 % can never be won strictly); without it the output is as before.
"""
import csv
import sys
from collections import defaultdict

args = [a for a in sys.argv[1:] if a != "--counts"]
counts = len(args) < len(sys.argv) - 1
d = args[0]
ours = args[1] if len(args) > 1 else "reach"
higher = not_lower = cells_total = 0
curves = defaultdict(list)
for r in csv.DictReader(open(f"{d}/soc.csv")):
    if r["placement"] == "unselected" and r["question"] == "at_horizon":
        curves[(r["method"], float(r["horizon_s"]))].append((float(r["false_alarm_rate"]), float(r["recall"])))
methods = sorted({m for m, _ in curves})
others = [m for m in methods if m not in (ours, "reach", "graded")]
levels = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
print(f"| horizon | " + " | ".join(f"FA <= {100 * x:.0f} %" for x in levels) + " |")
print("|---|" + "---|" * len(levels))
for h in sorted({h for _, h in curves}):
    cells = []
    for x in levels:
        mine = max((r for f, r in curves[(ours, h)] if f <= x + 1e-12), default=0.0)
        best = max(((max((r for f, r in curves[(m, h)] if f <= x + 1e-12), default=0.0), m) for m in others))
        cells.append(f"{'+' if mine > best[0] + 1e-12 else ' '}{100 * mine:.1f} / {best[1]} {100 * best[0]:.1f}")
        higher += mine > best[0] + 1e-12
        not_lower += mine >= best[0] - 1e-12
        cells_total += 1
    print(f"| {h:g} s | " + " | ".join(cells) + " |")
if counts:
    print(f"\ncells higher: {higher} of {cells_total}; not lower: {not_lower} of {cells_total}")

"""Operating curves compared at fixed false-alarm rates (issue 10).

Usage: python scripts/curve_compare.py DIR [METHOD]   (an ``evaluate --placement unselected --baselines`` folder)
For each horizon (unselected placement, at the horizon) and false-alarm rate 10, 20, ..., 70 %: the highest
recall METHOD's curve (default ``reach``) reaches at a false-alarm rate <= that, and the best baseline's
(every other method in ``soc.csv`` but sampling is a baseline here too); ``+`` where METHOD's is higher.
"""
import csv
import sys
from collections import defaultdict

d = sys.argv[1]
ours = sys.argv[2] if len(sys.argv) > 2 else "reach"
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
    print(f"| {h:g} s | " + " | ".join(cells) + " |")

"""Lowest false-alarm rate on the reach curve (paper placement, at the horizon) at recall >= R, per horizon."""
import csv, sys
from collections import defaultdict
R = float(sys.argv[1])
for d in sys.argv[2:]:
    soc = defaultdict(list)
    for r in csv.DictReader(open(f"{d}/soc.csv")):
        if r["method"] == "reach" and r["question"] == "at_horizon" and r["placement"] == "paper":
            soc[float(r["horizon_s"])].append((float(r["false_alarm_rate"]), float(r["recall"]), float(r["parameter"])))
    cells = []
    for hz in sorted(soc):
        pts = [p for p in soc[hz] if p[1] >= R - 1e-12]
        f, rec, th = min(pts)
        cells.append(f"{hz:g} s {100*f:.1f} % (recall {100*rec:.1f}, theta {th:.3g})")
    print(d, "|", " | ".join(cells))

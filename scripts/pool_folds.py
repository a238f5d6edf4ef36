"""Pool leave-flights-out evaluation folds into one summary (markdown on stdout).

Usage: python scripts/pool_folds.py DIR [DIR ...]    (each DIR an ``evaluate --placement unselected
--baselines`` output folder; the folds of one configuration)

Prints, for the ``reach`` method pooled over the folders: paper-placement misses and false alarms per
horizon and at the paper's rows 4 s / 20 m and 6 s / 70 m; unselected-placement recall and false-alarm
rate per horizon; the reliability bins (unselected, at the horizon) pooled by summing counts, with the
Wilson lower bound against the bin's top; and per fold and horizon, the best recall each baseline's
operating curve reaches at a false-alarm rate no higher than reach's at theta = 0.95.
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict
from pathlib import Path

Z = 1.959963984540054


def wilson_low(k: int, n: int) -> float:
    if n == 0:
        return 0.0
    p = k / n
    centre = (p + Z * Z / (2 * n)) / (1 + Z * Z / n)
    half = Z * math.sqrt(p * (1 - p) / n + Z * Z / (4 * n * n)) / (1 + Z * Z / n)
    return 0.0 if k == 0 else max(centre - half, 0.0)


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main(dirs: list[str]) -> None:
    dirs = [Path(d) for d in dirs]
    print(f"Pooled over: {', '.join(str(d) for d in dirs)}\n")
    # paper placement, table1.csv
    fn = defaultdict(int); ncol = defaultdict(int); fp = defaultdict(int); nsafe = defaultdict(int)
    rows_of = defaultdict(lambda: [0, 0])
    for d in dirs:
        for r in rows(d / "table1.csv"):
            if r["question"] != "at_horizon":
                continue
            h = float(r["horizon_s"])
            fn[h] += int(r["reach_fn"]); fp[h] += int(r["reach_fp"])
            n = int(r["n"]); c = int(r["n_collision"])
            ncol[h] += c; nsafe[h] += n - c
            key = (h, float(r["distance_m"]), r["trajectory_type"])
            rows_of[key][0] += int(r["reach_fp"]); rows_of[key][1] += n
    print("| paper placement (at the horizon) | 2 s | 4 s | 6 s |\n|---|---|---|---|")
    hs = sorted(fn)
    print("| missed collisions | " + " | ".join(f"{fn[h]} of {ncol[h]} ({100 * fn[h] / max(ncol[h], 1):.1f} %)"
                                            for h in hs) + " |")
    print("| false alarms | " + " | ".join(f"{fp[h]} of {nsafe[h]} ({100 * fp[h] / max(nsafe[h], 1):.1f} %)"
                                       for h in hs) + " |")
    for h, dist in ((4.0, 20.0), (6.0, 70.0)):
        parts = [f"{kind} {rows_of[(h, dist, kind)][0]} of {rows_of[(h, dist, kind)][1]}" for kind in ("straight", "curved")]
        print(f"\nFalse alarms at {h:g} s / {dist:g} m: " + ", ".join(parts))
    # unselected operating point
    print("\n| unselected (at the horizon), method | 2 s recall / FA | 4 s | 6 s |\n|---|---|---|---|")
    acc = defaultdict(lambda: [0, 0, 0, 0])
    for d in dirs:
        for r in rows(d / "operating_point.csv"):
            if r["placement"] == "unselected" and r["question"] == "at_horizon" and r["fold"] == "all":
                a = acc[(r["method"], float(r["horizon_s"]))]
                a[0] += int(r["collisions"]); a[1] += int(r["missed"]); a[2] += int(r["safe"]); a[3] += int(r["false_alarms"])
    methods = sorted({m for m, _ in acc}, key=lambda m: (m != "reach", m))
    for m in methods:
        cells = []
        for h in hs:
            c, miss, s, f = acc[(m, h)]
            cells.append(f"{100 * (c - miss) / max(c, 1):.1f} % / {100 * f / max(s, 1):.1f} %")
        print(f"| {m} | " + " | ".join(cells) + " |")
    # reliability pooled
    bins = defaultdict(lambda: [0, 0])
    for d in dirs:
        for r in rows(d / "reliability.csv"):
            if r["placement"] == "unselected" and r["method"] == "reach" and r["question"] == "at_horizon":
                b = bins[(float(r["horizon_s"]), float(r["bin_low"]), float(r["bin_high"]))]
                b[0] += int(r["n"]); b[1] += int(r["collisions"])
    print("\n| reliability (unselected, reach, at the horizon) | bin | n | collisions | Wilson low | holds |\n"
          "|---|---|---|---|---|---|")
    for (h, lo, hi), (n, k) in sorted(bins.items()):
        wl = wilson_low(k, n)
        print(f"| {h:g} s | ({lo:g}, {hi:g}] | {n} | {k} | {wl:.4f} | {'yes' if wl <= hi else 'NO'} |")
    # operating curves: baselines' best recall at reach's false-alarm rate
    print("\n| fold | horizon | reach recall / FA at theta 0.95 | best baseline recall at FA <= reach's |\n|---|---|---|---|")
    for d in dirs:
        op = {(r["method"], float(r["horizon_s"])): r for r in rows(d / "operating_point.csv")
              if r["placement"] == "unselected" and r["question"] == "at_horizon" and r["fold"] == "all"}
        curves = defaultdict(list)
        for r in rows(d / "soc.csv"):
            if r["placement"] == "unselected" and r["question"] == "at_horizon":
                curves[(r["method"], float(r["horizon_s"]))].append((float(r["false_alarm_rate"]), float(r["recall"])))
        for h in hs:
            reach = op.get(("reach", h))
            if reach is None:
                continue
            fa, rec = float(reach["false_alarm_rate"]), float(reach["recall"])
            best = []
            for m in methods:
                if m in ("reach",):
                    continue
                pts = [r for f, r in curves.get((m, h), []) if f <= fa + 1e-12]
                best.append((max(pts) if pts else float("nan"), m))
            top = max((b for b in best if not math.isnan(b[0])), default=(float("nan"), "-"))
            print(f"| {d.name} | {h:g} s | {100 * rec:.1f} % / {100 * fa:.1f} % | {top[1]} {100 * top[0]:.1f} % |")


if __name__ == "__main__":
    main(sys.argv[1:])

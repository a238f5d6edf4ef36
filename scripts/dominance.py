"""Does a table's operating curve dominate paper-ct's operating point? (issue 10 results)

Usage: python scripts/dominance.py RUN_DIR PAPER_DIR   (evaluate outputs of the same flights)
For each placement and horizon (at the horizon): paper-ct's recall / false-alarm rate at theta 0.95, and on
RUN's reach curve (soc.csv, theta swept) the lowest false-alarm rate at a recall >= paper-ct's, with its theta.
"""
import csv
import sys
from collections import defaultdict


def load(d):
    op = {}
    for r in csv.DictReader(open(f"{d}/operating_point.csv")):
        if r["method"] == "reach" and r["question"] == "at_horizon" and r["fold"] == "all":
            op[(r["placement"], float(r["horizon_s"]))] = (float(r["recall"]), float(r["false_alarm_rate"]))
    soc = defaultdict(list)
    for r in csv.DictReader(open(f"{d}/soc.csv")):
        if r["method"] == "reach" and r["question"] == "at_horizon":
            soc[(r["placement"], float(r["horizon_s"]))].append(
                (float(r["false_alarm_rate"]), float(r["recall"]), float(r["parameter"])))
    return op, soc


run, paper = load(sys.argv[1]), load(sys.argv[2])
print("| placement | horizon | paper-ct recall / FA (theta 0.95) | run recall / FA (theta 0.95) | run: lowest FA at recall >= paper-ct's (theta) |")
print("|---|---|---|---|---|")
for key in sorted(paper[0]):
    pr, pf = paper[0][key]
    rr, rf = run[0][key]
    pts = [(f, r, t) for f, r, t in run[1][key] if r >= pr - 1e-12]
    best = min(pts) if pts else None
    cell = f"{100 * best[0]:.1f} % (recall {100 * best[1]:.1f} %, theta {best[2]:.3g})" if best else "-"
    print(f"| {key[0]} | {key[1]:g} s | {100 * pr:.1f} % / {100 * pf:.1f} % | {100 * rr:.1f} % / {100 * rf:.1f} % | {cell} |")

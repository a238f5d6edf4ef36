"""Summary of scripts/graded_experiment.py outputs against paper-ct and the baselines (issue 10).

Usage: python scripts/graded_summary.py GRADED_DIR PAPER_CT_DIR [METHOD]   (the same fold's evaluate outputs;
METHOD the graded method's name: "graded" for the experiment (default), "reach" for a graded product table)
Prints, at the horizon: validity of the graded bound (unselected, reliability bins: Wilson lower bound <= bin
top), its operating point (theta 0.95), the lowest false-alarm rate on its curve at a recall >= paper-ct's
(paper and unselected placement), and the best recall each curve (graded, reach, baselines) reaches at a
false-alarm rate <= graded's at theta 0.95 (unselected).
"""
import csv
import sys
from collections import defaultdict

graded, paper = sys.argv[1], sys.argv[2]
METHOD = sys.argv[3] if len(sys.argv) > 3 else "graded"
OTHERS = tuple(m for m in ("reach", "sampling", "cv", "ct", "disc", "ct-conformal") if m != METHOD)


def rows(path):
    return list(csv.DictReader(open(path)))


bad = [r for r in rows(f"{graded}/reliability.csv") if r["method"] == METHOD and r["placement"] == "unselected"
       and r["question"] == "at_horizon" and r["bound_holds"] == "False"]
print(f"graded bound, unselected reliability bins failing: {len(bad)}")
op = {(r["placement"], r["method"], float(r["horizon_s"])): (float(r["recall"]), float(r["false_alarm_rate"]))
      for r in rows(f"{graded}/operating_point.csv") if r["question"] == "at_horizon" and r["fold"] == "all"}
pop = {(r["placement"], float(r["horizon_s"])): (float(r["recall"]), float(r["false_alarm_rate"]))
       for r in rows(f"{paper}/operating_point.csv") if r["question"] == "at_horizon" and r["fold"] == "all"
       and r["method"] == "reach"}
curves = defaultdict(list)
for r in rows(f"{graded}/soc.csv"):
    if r["question"] == "at_horizon":
        curves[(r["placement"], r["method"], float(r["horizon_s"]))].append((float(r["false_alarm_rate"]), float(r["recall"]),
                                                                           float(r["parameter"])))
print("| placement | horizon | graded recall / FA (theta 0.95) | paper-ct recall / FA | graded: lowest FA at recall >= paper-ct's (theta) |")
print("|---|---|---|---|---|")
for (pl, h), (pr, pf) in sorted(pop.items()):
    gr, gf = op[(pl, METHOD, h)]
    pts = [p for p in curves[(pl, METHOD, h)] if p[1] >= pr - 1e-12]
    best = min(pts) if pts else None
    cell = f"{100 * best[0]:.1f} % (recall {100 * best[1]:.1f} %, theta {best[2]:.3g})" if best else "-"
    print(f"| {pl} | {h:g} s | {100 * gr:.1f} % / {100 * gf:.1f} % | {100 * pr:.1f} % / {100 * pf:.1f} % | {cell} |")
print("\n| horizon | graded recall / FA (theta 0.95) | best recall at FA <= graded's: " + ", ".join(OTHERS) + " |")
print("|---|---|---|")
for h in (2.0, 4.0, 6.0):
    gr, gf = op[("unselected", METHOD, h)]
    cells = []
    for m in OTHERS:
        pts = [rc for fa, rc, _ in curves[("unselected", m, h)] if fa <= gf + 1e-12]
        cells.append(f"{m} {100 * max(pts):.1f} %" if pts else f"{m} -")
    print(f"| {h:g} s | {100 * gr:.1f} % / {100 * gf:.1f} % | " + ", ".join(cells) + " |")
print("\n| horizon | paper placement: lowest FA at recall >= 98 % (missed <= 2 %): " + ", ".join(
    (METHOD,) + OTHERS) + " |")
print("|---|---|")
for h in (2.0, 4.0, 6.0):
    cells = []
    for m in (METHOD,) + OTHERS:
        pts = [fa for fa, rc, _ in curves[("paper", m, h)] if rc >= 0.98 - 1e-12]
        cells.append(f"{m} {100 * min(pts):.1f} %" if pts else f"{m} -")
    print(f"| {h:g} s | " + ", ".join(cells) + " |")

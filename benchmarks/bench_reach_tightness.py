"""Tightness of the reach sets against Flow* and the true reachable set (prints tables).

Usage: ``python benchmarks/bench_reach_tightness.py [--samples 100000] [--grid-only] [--speed-stride 40]``
(``--dense-step 5 --speed-stride 1``: step 5 alone over every speed cell of the grid)

Table 0 (issue 11): over the ``paper-ct`` grid (every turn rate, speed cells every
``--speed-stride`` cells plus both ends; stride 1 = every cell), width of each set in x
and y over the truly reached width, and set area over the area of the truly reached hull,
worst and median per step (and the cells of the worst area and the worst width), for today's
engine (``paper-ct``) and the ``paper-ct-tight`` caps (heading-sector bounds and the turn-drift
dynamic program of :mod:`premonitor.reachability.heading`, the smaller of the two).  The set is what the kernels test: polygon(s) intersected with
the position box.  The reference is the convex hull of truly reachable positions: costate-
optimised extremes in 32 directions over ~900 turn-drift sequences
(:mod:`premonitor.reachability.extremes`) plus ``--grid-samples`` random adversarial
trajectories per cell; every one of them must lie in the sets (violations are printed).

Table 1: the cell vx in [20, 20.1], x, y, vy in [-0.1, 0.1], Omega0 = 0.1 (and
Omega0 = 0 at step 15): interval-hull widths of x and y divided by the widths
reached by trajectories optimised over the initial state and the disturbance
sequence (figures from the issue), next to Flow*'s ratio.
Table 2: polygon-union area / area of the convex hull of simulated end
positions (bang-bang, constant, alternating and uniform disturbance sequences),
speeds 5, 15, 25 m/s, turn rates 0 and +-0.3 rad/s; each configuration with the
default polygons (smaller of zonotope and support-function polygon) and, in the
row below, ``zonotope only`` (``support_directions=0``, the polygons before the
support-function polygon was added).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import shapely

from premonitor.models import NUMPY_OPS, CTForwardModel
from premonitor.reachability import ReachConfig, compute_reach_sets, interval_reach, points_in_polygons
from premonitor.reachability.extremes import ct_extreme_points, drift_sequences
from premonitor.reachability.support import directions
from premonitor.table.spec import preset

REACHED = {0.1: {5: ((37.82, 41.48), (0.32, 7.75)), 10: ((60.45, 86.10), (-11.03, 40.19)),
                 15: ((43.41, 133.42), (-49.00, 88.71))},
           0.0: {15: ((68.89, 133.84), (-73.04, 73.04))}}
FLOWSTAR = {0.1: {5: ((37.79, 41.88), (0.14, 7.85)), 10: ((57.45, 98.71), (-16.23, 47.88)),
                  15: ((-17.08, 243.50), (-119.96, 190.00))},
            0.0: {15: ((43.24, 197.36), (-122.44, 122.44))}}
TARGET_W11 = {5: 1.05, 10: 1.10, 15: 1.15}    # issue 11
TARGET_A11 = {5: 1.1, 10: 1.3, 15: 1.5}
TARGET_HULL = {5: 1.05, 10: 1.15, 15: 1.3}
TARGET_AREA = {5: 1.2, 10: 1.4, 15: 1.8}
CONFIGS = [("interval", None, None)] + [(f"TM d{d} split {s}", d, s) for s in (1, 4) for d in (1, 2, 3)]


def simulate_end_positions(fm, speed, omega, steps, n, rng, speed_high=None):
    lo, hi = fm.initial_box(speed, speed + 0.1 if speed_high is None else speed_high)
    hw = fm.disturbance_half_widths()
    u = rng.uniform(0, 1, size=(4, n))
    u[:, : n // 2] = np.round(u[:, : n // 2])
    state = tuple(lo[:, None] + u * (hi - lo)[:, None])
    inputs = (np.full(n, omega),)
    q = n // 4
    out = {}
    kinds = np.arange(n) // max(q, 1)
    const = rng.choice([-1.0, 1.0], size=(3, n))
    for k in range(steps):
        bang = rng.choice([-1.0, 1.0], size=(3, n))
        alt = const * (1 if k % 2 == 0 else -1)
        unif = rng.uniform(-1, 1, size=(3, n))
        sym = np.where(kinds == 0, bang, np.where(kinds == 1, const, np.where(kinds == 2, alt, unif)))
        state, inputs = fm.forward_step(state, inputs, tuple(sym * hw[:, None]), 0.4, ops=NUMPY_OPS)
        out[k + 1] = np.stack(fm.position(state), axis=1)
    return out


def union_area(polys):
    return shapely.union_all([shapely.Polygon(p) for p in polys]).area


def set_geometry(vertices, hull_low, hull_high):
    """(x width, y width, area) of the union of the polygons intersected with the position box."""
    box = shapely.box(hull_low[0], hull_low[2], hull_high[0], hull_high[2])
    g = shapely.intersection(shapely.union_all([shapely.Polygon(p) for p in vertices]), box)
    x0, y0, x1, y1 = g.bounds
    return x1 - x0, y1 - y0, g.area


def grid_table(args) -> None:
    spec_plain, spec_tight = preset("paper-ct"), preset("paper-ct-tight")
    edges = spec_plain.speed_edges()
    idx = sorted(set(range(0, len(edges) - 1, args.speed_stride)) | {len(edges) - 2})
    grid = spec_plain.input_grid().points[:, 0]
    cells = [(float(edges[i]), float(edges[i + 1]), float(w)) for i in idx for w in grid]
    lo_s = np.array([c[0] for c in cells])
    hi_s = np.array([c[1] for c in cells])
    u0 = np.array([[c[2]] for c in cells])
    t0 = time.perf_counter()
    sets = {}
    for name, spec in (("paper-ct (today)", spec_plain), ("paper-ct-tight", spec_tight)):
        t = time.perf_counter()
        cfg = ReachConfig(workers=args.workers, max_generators=spec.max_generators)
        if spec is spec_tight and args.tight_directions:       # a finer support polygon (not the preset's)
            cfg = ReachConfig(workers=args.workers, max_generators=args.tight_directions // 2,
                              support_directions=args.tight_directions)
            name = f"paper-ct-tight D{args.tight_directions}"
        sets[name] = compute_reach_sets(spec.forward_model(), lo_s, hi_s, u0, spec.steps, spec.h, degree=spec.degree,
                                        config=cfg)
        print(f"{name}: {len(cells)} cells in {time.perf_counter() - t:.1f} s")
    fm = CTForwardModel()
    rng = np.random.default_rng(11)
    dirs = directions(32)
    drifts = drift_sequences(15, rng)
    steps = (5, 10, 15)
    ratios = {name: {k: [] for k in steps} for name in sets}
    violations = {name: 0 for name in sets}
    worst_cell = {name: {k: (0.0, 0.0, 0.0) for k in steps} for name in sets}
    worst_width = {name: {k: (0.0, 0.0, 0.0) for k in steps} for name in sets}
    n_points = 0
    for b, (vl, vh, w) in enumerate(cells):
        ext = ct_extreme_points(fm, vl, vh, w, 15, 0.4, dirs, drifts)
        sim = simulate_end_positions(fm, vl, w, 15, args.grid_samples, rng, speed_high=vh)
        for k in range(1, 16):
            pts = np.concatenate([ext[k - 1], sim[k]])
            n_points += len(pts)
            for name, r in sets.items():
                inside = points_in_polygons(r.vertices[b, k - 1], pts)
                lo, hi = r.hull_low[b, k - 1, [0, 2]], r.hull_high[b, k - 1, [0, 2]]
                inside &= np.all((pts >= lo) & (pts <= hi), axis=1)
                violations[name] += int(np.count_nonzero(~inside))
            if k in steps:
                ref_w = pts.max(axis=0) - pts.min(axis=0)
                ref_a = shapely.MultiPoint(pts).convex_hull.area
                for name, r in sets.items():
                    wx, wy, a = set_geometry(r.vertices[b, k - 1], r.hull_low[b, k - 1], r.hull_high[b, k - 1])
                    ratios[name][k].append((wx / ref_w[0], wy / ref_w[1], a / ref_a))
                    worst_cell[name][k] = max(worst_cell[name][k], (a / ref_a, vl, w))
                    worst_width[name][k] = max(worst_width[name][k], (max(wx / ref_w[0], wy / ref_w[1]), vl, w))
    print(f"reference: {n_points} truly reachable positions over {len(cells)} cells x 15 steps "
          f"({time.perf_counter() - t0:.0f} s in all)")
    print(f"Table 0: set / truly reached, worst (median) over {len(cells)} cells of the paper-ct grid "
          f"(speed cells {', '.join(f'{edges[i]:g}' for i in idx)} m/s; all {len(grid)} turn rates)")
    print(f"  {'sets':<18} {'step':>4} {'width x':>15} {'width y':>15} {'area':>16}  targets w / area   violations")
    for name in sets:
        for k in steps:
            a = np.array(ratios[name][k])
            worst, med = a.max(axis=0), np.median(a, axis=0)
            cols = [f"{worst[i]:6.3f} ({med[i]:5.3f})" for i in range(3)]
            tag = f"{violations[name]}" if k == steps[0] else ""
            wc, ww = worst_cell[name][k], worst_width[name][k]
            print(f"  {name:<18} {k:>4} {cols[0]:>15} {cols[1]:>15} {cols[2]:>16}  "
                  f"<= {TARGET_W11[k]:.2f} / {TARGET_A11[k]:.1f}   {tag:>10}   worst area at v {wc[1]:g}, Omega0 {wc[2]:+.2f};"
                  f" width at v {ww[1]:g}, Omega0 {ww[2]:+.2f}")
    # the cell of Flow*'s published figure (Table 1's), against the new reference
    vl, vh, w = 20.0, 20.1, 0.1
    ext = ct_extreme_points(fm, vl, vh, w, 15, 0.4, dirs, drifts)
    one = {name: compute_reach_sets(spec.forward_model(), [vl], [vh], [[w]], 15, 0.4, degree=spec.degree)
           for name, spec in (("paper-ct (today)", spec_plain), ("paper-ct-tight", spec_tight))}
    print(f"  cell v [{vl:g}, {vh:g}], Omega0 {w:g}: width x / y over reached (Flow*: its published hull)")
    for k in (5, 10, 15):
        pts = ext[k - 1]
        ref = pts.max(axis=0) - pts.min(axis=0)
        row = []
        for name, r in one.items():
            wx, wy, _ = set_geometry(r.vertices[0, k - 1], r.hull_low[0, k - 1], r.hull_high[0, k - 1])
            row.append(f"{name} {wx / ref[0]:.2f} {wy / ref[1]:.2f}")
        (fxl, fxh), (fyl, fyh) = FLOWSTAR[0.1][k]
        row.append(f"Flow* {(fxh - fxl) / ref[0]:.2f} {(fyh - fyl) / ref[1]:.2f}")
        print(f"    step {k:>2}: " + "   ".join(row))
    print()


def dense_step_table(args) -> None:
    """One step (``--dense-step``) of ``paper-ct-tight`` over speed cells every ``--speed-stride`` (plus the last) x all
    turn rates: worst and median area and widths over the truly reached hull (costate extremes of that step plus
    ``--grid-samples`` random trajectories per cell), and the reference positions outside the sets."""
    spec = preset("paper-ct-tight")
    edges = spec.speed_edges()
    idx = sorted(set(range(0, len(edges) - 1, args.speed_stride)) | {len(edges) - 2})
    grid = spec.input_grid().points[:, 0]
    cells = [(float(edges[i]), float(edges[i + 1]), float(w)) for i in idx for w in grid]
    k = int(args.dense_step)
    t0 = time.perf_counter()
    sets = compute_reach_sets(spec.forward_model(), [c[0] for c in cells], [c[1] for c in cells],
                              [[c[2]] for c in cells], spec.steps, spec.h, degree=spec.degree,
                              config=ReachConfig(workers=args.workers, max_generators=spec.max_generators))
    fm = CTForwardModel()
    rng = np.random.default_rng(5)
    dirs = directions(32)
    drifts = drift_sequences(k, rng)
    rows, outside, n_points = [], 0, 0
    for b, (vl, vh, w) in enumerate(cells):
        pts = np.concatenate([ct_extreme_points(fm, vl, vh, w, k, spec.h, dirs, drifts)[k - 1],
                              simulate_end_positions(fm, vl, w, k, args.grid_samples, rng, speed_high=vh)[k]])
        n_points += len(pts)
        lo, hi = sets.hull_low[b, k - 1, [0, 2]], sets.hull_high[b, k - 1, [0, 2]]
        inside = points_in_polygons(sets.vertices[b, k - 1], pts) & np.all((pts >= lo) & (pts <= hi), axis=1)
        outside += int(np.count_nonzero(~inside))
        wx, wy, a = set_geometry(sets.vertices[b, k - 1], sets.hull_low[b, k - 1], sets.hull_high[b, k - 1])
        ref_w = pts.max(axis=0) - pts.min(axis=0)
        rows.append((a / shapely.MultiPoint(pts).convex_hull.area, wx / ref_w[0], wy / ref_w[1], vl, w))
    r = np.array(rows)
    worst = rows[int(np.argmax(r[:, 0]))]
    print(f"paper-ct-tight step {k} over {len(cells)} cells ({len(idx)} speed cells x {len(grid)} turn rates), "
          f"{n_points} truly reachable positions, {time.perf_counter() - t0:.0f} s:")
    print(f"  area   worst {r[:, 0].max():.3f} (v {worst[3]:g}, Omega0 {worst[4]:+.2f}), median {np.median(r[:, 0]):.3f}"
          f"  (target {TARGET_A11.get(k, float('nan'))})")
    print(f"  widths worst {r[:, 1].max():.3f} / {r[:, 2].max():.3f}, median {np.median(r[:, 1]):.3f} / "
          f"{np.median(r[:, 2]):.3f}  (target {TARGET_W11.get(k, float('nan'))});  positions outside the sets: {outside}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--grid-only", action="store_true", help="print only Table 0")
    ap.add_argument("--speed-stride", type=int, default=40, help="Table 0: every n-th speed cell (1 = all 280)")
    ap.add_argument("--grid-samples", type=int, default=2000, help="Table 0: random trajectories per cell")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tight-directions", type=int, default=0,
                    help="Table 0: paper-ct-tight with this many support directions and vertices (0 = the preset's 24)")
    ap.add_argument("--dense-step", type=int, default=0,
                    help="only this step of paper-ct-tight, over speed cells every --speed-stride (area, widths, outside)")
    args = ap.parse_args()
    if args.dense_step:
        dense_step_table(args)
        return
    grid_table(args)
    if args.grid_only:
        return
    fm = CTForwardModel()
    rng = np.random.default_rng(0)
    print("Table 1: interval-hull width / reached width (x, y); Flow* in the last row; target in header")
    for om in (0.1, 0.0):
        steps = sorted(REACHED[om])
        print(f"Omega0 = {om}: " + "  ".join(f"step {k} (<= {TARGET_HULL[k]})" for k in steps))
        for name, d, s in CONFIGS:
            if d is None:
                r = interval_reach(fm, [20.0], [20.1], [[om]], 15, 0.4)
            else:
                r = compute_reach_sets(fm, [20.0], [20.1], [[om]], 15, 0.4, degree=d, split=s)
            cells = []
            for k in steps:
                (xl, xh), (yl, yh) = REACHED[om][k]
                wx = (r.hull_high[0, k - 1, 0] - r.hull_low[0, k - 1, 0]) / (xh - xl)
                wy = (r.hull_high[0, k - 1, 2] - r.hull_low[0, k - 1, 2]) / (yh - yl)
                cells.append(f"{wx:5.2f} {wy:5.2f}")
            print(f"  {name:<16} " + "   ".join(cells))
        cells = []
        for k in steps:
            (xl, xh), (yl, yh) = REACHED[om][k]
            (fxl, fxh), (fyl, fyh) = FLOWSTAR[om][k]
            cells.append(f"{(fxh - fxl) / (xh - xl):5.2f} {(fyh - fyl) / (yh - yl):5.2f}")
        print(f"  {'Flow*':<16} " + "   ".join(cells))
    print()
    print(f"Table 2: polygon-union area / convex hull of {args.samples} simulated end positions "
          f"(targets {TARGET_AREA})")
    cases = [(v, w) for v in (5.0, 15.0, 25.0) for w in (0.0, -0.3, 0.3)]
    sims = {c: simulate_end_positions(fm, c[0], c[1], 15, args.samples, rng) for c in cases}
    hull_area = {c: {k: shapely.MultiPoint(sims[c][k]).convex_hull.area for k in (5, 10, 15)} for c in cases}
    print(f"  {'config':<16} " + " ".join(f"{f'v{v:g} w{w:+g}':>17}" for v, w in cases))
    for name, d, s in CONFIGS[1:]:
        speed = np.array([c[0] for c in cases])
        for label, D in ((name, 24), ("  zonotope only", 0)):
            r = compute_reach_sets(fm, speed, speed + 0.1, np.array([[c[1]] for c in cases]), 15, 0.4, degree=d,
                                   split=s, config=ReachConfig(support_directions=D))
            row = []
            for i, c in enumerate(cases):
                row.append("/".join(f"{union_area(r.vertices[i, k - 1]) / hull_area[c][k]:.2f}" for k in (5, 10, 15)))
            print(f"  {label:<16} " + " ".join(f"{x:>17}" for x in row))
    print("  (each entry: steps 5/10/15)")


if __name__ == "__main__":
    main()

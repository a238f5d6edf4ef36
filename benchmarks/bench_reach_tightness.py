"""Tightness of the reach sets against Flow* and the true reachable set (prints tables).

Usage: ``python benchmarks/bench_reach_tightness.py [--samples 100000]``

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

import numpy as np
import shapely

from premonitor.models import NUMPY_OPS, CTForwardModel
from premonitor.reachability import ReachConfig, compute_reach_sets, interval_reach

REACHED = {0.1: {5: ((37.82, 41.48), (0.32, 7.75)), 10: ((60.45, 86.10), (-11.03, 40.19)),
                 15: ((43.41, 133.42), (-49.00, 88.71))},
           0.0: {15: ((68.89, 133.84), (-73.04, 73.04))}}
FLOWSTAR = {0.1: {5: ((37.79, 41.88), (0.14, 7.85)), 10: ((57.45, 98.71), (-16.23, 47.88)),
                  15: ((-17.08, 243.50), (-119.96, 190.00))},
            0.0: {15: ((43.24, 197.36), (-122.44, 122.44))}}
TARGET_HULL = {5: 1.05, 10: 1.15, 15: 1.3}
TARGET_AREA = {5: 1.2, 10: 1.4, 15: 1.8}
CONFIGS = [("interval", None, None)] + [(f"TM d{d} split {s}", d, s) for s in (1, 4) for d in (1, 2, 3)]


def simulate_end_positions(fm, speed, omega, steps, n, rng):
    lo, hi = fm.initial_box(speed, speed + 0.1)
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=100_000)
    args = ap.parse_args()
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

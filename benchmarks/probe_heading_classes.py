"""What partitioning the paths by the heading at a set's last step would gain (not built: measured here).

For one cell of a fixed-wing spec (speed cell ``[v, v + 0.1]``, grid point ``Omega_0``, steady mode) and 24 uniform
directions, the tight (level 1) support bound recomputed outside the model from its own pieces (per-step turn
intervals, heading band, lengths, :meth:`FixedWingForwardModel._distance_banded_sum`), once over every path
(``K = 1``: level 1's sector bound) and once per heading class: the heading after the last step ``k``, in its forward
interval, is split into ``K`` equal pieces; a path in piece ``J`` has ``psi_n`` in ``Q_n = P_n cap (Q_{n+1} - A_{n+1})``
(``P_n`` the forward interval, ``A_n`` the step's turn interval), and the class's bound uses those intervals; the
largest class bound bounds the support.  Prints the area of the 24-gon of the class bound over the ``K = 1`` one.
The per-step turn intervals are 0.3-0.56 rad wide at 18 m/s after the first steps, so a class constrains only the
last one or two steps before ``k``: the gain is small.

    python benchmarks/probe_heading_classes.py --spec docs/results/fixed-wing-lofo-tight2/coverage-0.7/fold-A/spec.toml
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from premonitor.models.fixedwing import FixedWingForwardModel
from premonitor.reachability.support import directions
from premonitor.table.spec import TableSpec

from probe_fixed_wing_caps import _area


def _cos_bound(psi_lo, psi_hi, new_lo, new_hi, a_lo, a_hi, beta_lo, beta_hi, theta):
    d_lo = max(psi_lo + 0.5 * a_lo, 0.5 * (psi_lo + new_lo), new_lo - 0.5 * a_hi)
    d_hi = max(min(psi_hi + 0.5 * a_hi, 0.5 * (psi_hi + new_hi), new_hi - 0.5 * a_lo), d_lo)
    lo, hi = beta_lo + d_lo, beta_hi + d_hi
    inside = (hi - lo >= 2 * np.pi) | (np.mod(theta - lo, 2 * np.pi) <= hi - lo)
    return np.where(inside, 1.0, np.maximum(np.cos(lo - theta), np.cos(hi - theta)))


def class_bound(fm: FixedWingForwardModel, v: float, omega0: float, k: int, K: int, d: np.ndarray) -> np.ndarray:
    """Support bound (24 directions) of the set after step ``k`` (1-based), the largest over ``K`` heading classes."""
    p, h = fm.parameters, fm.h
    theta = np.arctan2(d[:, 1], d[:, 0])
    low, high = fm.initial_box(v, v + 0.1)
    c_max, c_min = np.hypot(high[1], high[3]), low[1]
    beta_lo, beta_hi = np.arctan2(low[3], low[1]), np.arctan2(high[3], low[1])
    A, P, r_hi, r_lo, sinc, E = [], [(0.0, 0.0)], [], [], [], []
    for j in range(k):
        n = j + 1
        lo, hi = fm.turn_rate_interval(j, np.array([low[1]]), np.array([omega0]))
        a = (float(lo[0]) * h, float(hi[0]) * h)
        new = (P[-1][0] + a[0], P[-1][1] + a[1])
        dl, dh = p.heading_interval(n, h, np.array([omega0]))
        new = (max(new[0], n * h * omega0 + float(dl[0])), min(new[1], n * h * omega0 + float(dh[0])))
        A.append(a); P.append(new)
        half = 0.5 * max(abs(a[0]), abs(a[1]))
        sinc.append(np.sin(half) / half if half > 0 else 1.0)
        rel = fm.speed_deviation(n) / low[1]
        r_hi.append(h * (1 + rel) * c_max); r_lo.append(max(h * sinc[-1] * max(1 - rel, 0.0) * c_min, 0.0))
        E.append(fm.distance_deviation(n))
    best = np.full(len(d), -np.inf)
    edges = np.linspace(P[k][0], P[k][1], K + 1)
    for c in range(K):
        Q = list(P)
        Q[k] = (edges[c], edges[c + 1])
        for n in range(k - 1, 0, -1):
            Q[n] = (max(P[n][0], Q[n + 1][0] - A[n][1]), min(P[n][1], Q[n + 1][1] - A[n][0]))
        u = [_cos_bound(*Q[n - 1], *Q[n], *A[n - 1], beta_lo, beta_hi, theta) for n in range(1, k + 1)]
        per_step = sum(np.where(un >= 0, r_hi[n] * un, r_lo[n] * un) for n, un in enumerate(u))
        parts = fm._distance_banded_sum([un[None] for un in u], [np.array([x]) for x in r_hi],
                                        [np.array([x]) for x in r_lo], [np.array([x]) for x in sinc],
                                        [np.array([x]) for x in E], np.array([c_min]), np.array([c_max]), True)[0]
        best = np.maximum(best, np.minimum(per_step, parts))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", required=True)
    ap.add_argument("--cells", default="18:0,18:0.3,18:-0.6", help="v:omega0,...")
    ap.add_argument("--steps", default="5,10,15")
    ap.add_argument("--classes", default="4,16")
    args = ap.parse_args()
    p = dataclasses.replace(TableSpec.from_toml(args.spec).forward_parameters(), tight_sets=1.0)
    fm = FixedWingForwardModel(p, h=0.4)
    d = directions(24)
    for cell in args.cells.split(","):
        v, omega0 = map(float, cell.split(":"))
        for k in map(int, args.steps.split(",")):
            one = class_bound(fm, v, omega0, k, 1, d)
            row = [f"K {K}: {_area(d, class_bound(fm, v, omega0, k, K, d)) / _area(d, one):.3f}"
                   for K in map(int, args.classes.split(","))]
            print(f"v {v:g} Omega0 {omega0:g} step {k:2d}: class bound's area over the K = 1 bound's, " + ", ".join(row))


if __name__ == "__main__":
    main()

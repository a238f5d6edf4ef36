"""How far the fixed-wing support caps are above a near-optimal reachable point, direction by direction.

For one cell (speed cell ``[v, v + 0.1]``, grid point ``Omega_0``) of a fixed-wing spec's steady mode and 24 directions,
a reference extreme per direction: a point dynamic program over the heading (turn of each step on a 0.004 rad
grid inside the per-step interval, summed turn in the heading band) with the step lengths fixed, alternated four
times with the linear program over the speed changes (``|e_n| <= a_n``, ``|h sum_{m <= n} e_m| <= E_n``), initial
velocity at the box's top speed, no lateral velocity, so close to a reachable extreme (not a bound: the grid
rounding can let it stray by a grid step).  ``--no-distance-band`` drops the distance band (the heading
coupling alone).  Prints the caps minus the reference (max, median over the directions) for the default bound
and for ``tight_sets``.

``--corners`` makes the reference the largest over six initial velocities of the box (top and bottom speed, lateral
velocity 0 and at either end: each a reachable start, run in the direction turned by its angle) plus the initial
position box's support: without them the reference misses the true extreme behind the vehicle (the lowest speed)
and to the sides (the velocity error's angle).  It also prints the area of the 24-gon of each level's caps over the
24-gon of the reference (at most 1 where the reference is below the caps everywhere).  ``--levels`` picks the
``tight_sets`` levels printed (default ``0,1``).

    python benchmarks/probe_fixed_wing_caps.py --spec docs/results/fixed-wing-lofo-tight/coverage-0.7/fold-A/spec.toml
    python benchmarks/probe_fixed_wing_caps.py --spec docs/results/fixed-wing-lofo-tight2/coverage-0.7/fold-A/spec.toml \
        --corners --levels 1,2 --cells 18:0,18:0.3,18:-0.6 --steps 5,10
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np
from scipy.optimize import linprog

from premonitor.models.fixedwing import FixedWingForwardModel
from premonitor.reachability.support import directions
from premonitor.table.spec import TableSpec


def reference(fm, v, omega0, N, theta, dx=0.004, rounds=4, c0=None):
    """Near-optimal reachable ``d . position`` in direction ``theta`` from an initial velocity ``(c0, 0)`` (default
    the box's top speed)."""
    p, h = fm.parameters, fm.h
    low, high = fm.initial_box(v, v + 0.1)
    c0 = high[1] if c0 is None else c0
    A = np.array([fm.speed_deviation(n) for n in range(1, N + 1)])
    E = np.array([min(fm.distance_deviation(n), 1e6) for n in range(1, N + 1)])
    lo, hi, blo, bhi = [], [], [], []
    for k in range(N):
        a, b = fm.turn_rate_interval(k, np.array([low[1]]), np.array([omega0]))
        lo.append(a[0]); hi.append(b[0])
        dl, dh = p.heading_interval(k + 1, h, np.array([omega0]))
        blo.append((k + 1) * h * omega0 + dl[0]); bhi.append((k + 1) * h * omega0 + dh[0])
    X = np.arange(-8, 8, dx)
    e = np.zeros(N)
    best = -np.inf
    for _ in range(rounds):
        F = np.full(len(X), -np.inf); F[np.argmin(abs(X))] = 0.0
        arg = []
        for k in range(N):
            G = np.full(len(X), -np.inf); Ga = np.zeros(len(X))
            for s in range(int(math.ceil(lo[k] * h / dx)), int(math.floor(hi[k] * h / dx)) + 1):
                a = s * dx
                val = F + h * (c0 + e[k]) * np.sinc(a / 2 / np.pi) * np.cos(X + a / 2 - theta)
                sh = np.full(len(X), -np.inf)
                if s >= 0:
                    sh[s:] = val[:len(X) - s]
                else:
                    sh[:s] = val[-s:]
                m = sh > G; G = np.where(m, sh, G); Ga = np.where(m, a, Ga)
            G[(X < blo[k]) | (X > bhi[k])] = -np.inf
            F = G; arg.append(Ga.copy())
        j = int(np.argmax(F)); path = []
        for k in range(N - 1, -1, -1):
            a = arg[k][j]; path.append(a); j -= int(round(a / dx))
        path = path[::-1]
        psi = np.cumsum([0.0] + path[:-1])
        g = np.array([np.sinc(a / 2 / np.pi) * math.cos(q + a / 2 - theta) for a, q in zip(path, psi)])
        L = np.tril(np.ones((N, N))) * h
        e = linprog(-h * g, A_ub=np.vstack([L, -L]), b_ub=np.concatenate([E, E]), bounds=list(zip(-A, A))).x
        x = y = q = 0.0
        for k in range(N):
            step = h * np.sinc(path[k] / 2 / np.pi) * (c0 + e[k])
            x += step * math.cos(q + path[k] / 2); y += step * math.sin(q + path[k] / 2); q += path[k]
        best = max(best, x * math.cos(theta) + y * math.sin(theta))
    return best


def _area(d: np.ndarray, support: np.ndarray) -> float:
    """Area of the polygon ``{x : d_i . x <= support_i}`` (uniform directions ``d``, the support's centre inside)."""
    from scipy.spatial import ConvexHull, HalfspaceIntersection
    D = len(d)
    inner = np.array([support[0] - support[D // 2], support[D // 4] - support[3 * D // 4]]) / 2
    return float(ConvexHull(HalfspaceIntersection(np.hstack([d, -support[:, None]]), inner).intersections).volume)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", required=True)
    ap.add_argument("--cells", default="18:0,18:0.3,18:-0.6", help="v:omega0,...")
    ap.add_argument("--steps", default="5,10,15")
    ap.add_argument("--no-distance-band", action="store_true")
    ap.add_argument("--corners", action="store_true", help="reference over six initial velocities and the position box")
    ap.add_argument("--levels", default="0,1", help="tight_sets levels printed")
    args = ap.parse_args()
    levels = [float(x) for x in args.levels.split(",")]
    names = {0.0: "default", 1.0: "tight", 2.0: "tight2"}
    p = TableSpec.from_toml(args.spec).forward_parameters()
    if args.no_distance_band:
        p = dataclasses.replace(p, distance_band_fraction=0.0)
    d = directions(24)
    theta = np.arctan2(d[:, 1], d[:, 0])
    for cell in args.cells.split(","):
        v, omega0 = map(float, cell.split(":"))
        for N in map(int, args.steps.split(",")):
            fm0 = FixedWingForwardModel(p, h=0.4)
            low, high = fm0.initial_box(v, v + 0.1)
            if args.corners:
                starts = [(a, b) for a in (high[1], low[1]) for b in (0.0, high[3], low[3])]
                ref = np.max([[reference(fm0, v, omega0, N, t - math.atan2(b, a), c0=math.hypot(a, b)) for t in theta]
                              for a, b in starts], axis=0)
                ref = ref + np.maximum(d[:, 0] * high[0], d[:, 0] * low[0]) + np.maximum(d[:, 1] * high[2],
                                                                                        d[:, 1] * low[2])
            else:
                ref = np.array([reference(fm0, v, omega0, N, t) for t in theta])
            row = []
            for tight in levels:
                fm = FixedWingForwardModel(dataclasses.replace(p, tight_sets=tight), h=0.4)
                cap = fm.position_support(N - 1, low[None], high[None], np.array([[omega0]]), d)[0]
                text = (f"{names[tight]} cap - reference: max {np.max(cap - ref):6.2f} "
                        f"median {np.median(cap - ref):6.2f} m")
                if args.corners:
                    text += f", 24-gon area over the reference's {_area(d, cap) / _area(d, ref):.3f}"
                row.append(text)
            print(f"v {v:g} Omega0 {omega0:g} step {N:2d}: " + "; ".join(row))


if __name__ == "__main__":
    main()

"""Speed and memory of the reachability engine (prints figures; not a test).

Usage: ``python benchmarks/bench_reach_speed.py [--cells 5600] [--workers 2] [--degrees 1 2 3]
[--support-directions 24 0]`` (``0``: zonotope polygons only, the cost before the
support-function polygons; several values are timed in turn in the same run)

Paper-sized batch: 280 speed cells of 0.1 m/s in [0, 28) x 20 turn rates in
[-0.3, 0.3], 15 steps, h = 0.4 s, CT forward model of Ex. 5.1.  Anchors: Flow*
(C++) on this machine ~12 ms (order 2) / ~14 ms (order 3) per 15-step set; the
paper reports 3.5-13.7 s per set.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from premonitor.models import CTForwardModel
from premonitor.reachability import ReachConfig, compute_reach_sets, interval_reach

FLOWSTAR_MS = {1: 12.0, 2: 12.0, 3: 14.0}
PAPER_S = (3.5, 13.7)


def batch(n_cells: int):
    n_turn = 20
    n_speed = max(1, n_cells // n_turn)
    v = np.arange(n_speed) * 0.1
    w = np.linspace(-0.3, 0.3, n_turn)
    V, W = np.meshgrid(v, w, indexing="ij")
    return V.ravel(), V.ravel() + 0.1, W.ravel()[:, None]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells", type=int, default=5600)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--degrees", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--split", type=int, default=1)
    ap.add_argument("--support-directions", type=int, nargs="+", default=[24])
    args = ap.parse_args()
    fm = CTForwardModel()
    lo, hi, u = batch(args.cells)
    B = lo.shape[0]
    t = time.perf_counter()
    compute_reach_sets(fm, [20.0], [20.1], [[0.1]], 15, 0.4, degree=2)  # warm the structure caches
    print(f"warm-up {time.perf_counter() - t:.2f} s")
    t = time.perf_counter()
    interval_reach(fm, lo, hi, u, 15, 0.4)
    print(f"interval baseline, {B} cells: {time.perf_counter() - t:.3f} s")
    print(f"{'deg':>3} {'split':>5} {'sup':>3} {'one set ms':>10} {'batch s':>8} {'ms/set':>7} {'x Flow*':>8} {'x paper':>12} {'MB f32 table':>12}")
    for d in args.degrees:
        for D in args.support_directions:
            one_cfg = ReachConfig(support_directions=D)
            t = time.perf_counter()
            for _ in range(3):
                compute_reach_sets(fm, [20.0], [20.1], [[0.1]], 15, 0.4, degree=d, split=args.split, config=one_cfg)
            one = (time.perf_counter() - t) / 3 * 1e3
            cfg = ReachConfig(workers=args.workers, chunk_size=max(1, -(-B // (2 * args.workers))),
                              support_directions=D)
            t = time.perf_counter()
            rs = compute_reach_sets(fm, lo, hi, u, 15, 0.4, degree=d, split=args.split, config=cfg)
            total = time.perf_counter() - t
            per = total / B * 1e3
            mb = rs.vertices.size * 4 / 1e6
            print(f"{d:>3} {args.split:>5} {D:>3} {one:>10.1f} {total:>8.2f} {per:>7.3f} {FLOWSTAR_MS[d] / per:>8.1f} "
                  f"{PAPER_S[0] * 1e3 / per:>5.0f}-{PAPER_S[1] * 1e3 / per:<6.0f} {mb:>12.1f}")
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak RSS: main process {own:.0f} MB, largest worker {kids:.0f} MB")


if __name__ == "__main__":
    main()

"""False "no intersection" answers of the table kernel on small/thin obstacles far from the origin (issue 13 item 1).

Random pairs of a stored reach set (``small-ct`` table, body frame) and a small or
thin rectangle (sides 1e-5 .. 1 m, aspect up to 1e4) placed over the set's box,
moved into the world frame at a random heading and at 0 m, 5 km, 500 km or 5e6 m
from the origin, are given to the compiled kernel (``table_hits``) through the
project's own obstacle class.  The reference is exact: separating-axis test in
rational arithmetic of the set and the *exact* image of the stored obstacle under
the kernel's body-frame map.  A kernel "no" where the exact answer is "meet" is
a false no (unsound); a "yes" for a pair exactly apart is conservative and
counted separately.

    python benchmarks/bench_kernel_offsets.py --pairs 20000
"""

from __future__ import annotations

import argparse
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

from premonitor.geometry.obstacles import ConvexPolygon
from premonitor.geometry.predicates import convex_polygons_meet_exact
from premonitor.table import load_table, precompute, preset, save_table
from premonitor.table.kernels import prepare_sets, table_hits

OFFSETS = (0.0, 5e3, 5e5, 5e6)



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "small-ct.npz"
        save_table(precompute(preset("small-ct"), workers=1), path)
        table = load_table(path)
    verts_all = table.vertices  # (S, K, N, P, V, 2)
    rng = np.random.default_rng(args.seed)
    counts = {o: [0, 0, 0, 0] for o in OFFSETS}   # pairs, exact meets, false no, conservative yes
    refused = 0
    start = time.perf_counter()
    for _ in range(args.pairs):
        s, k, n = (rng.integers(m) for m in verts_all.shape[:3])
        body = verts_all[s, k, n, 0]
        keep = np.ones(len(body), dtype=bool)
        keep[1:] = np.any(body[1:] != body[:-1], axis=1)
        body = body[keep]
        if len(body) > 1 and np.all(body[-1] == body[0]):
            body = body[:-1]
        lo, hi = body.min(axis=0), body.max(axis=0)
        centre = lo + rng.random(2) * (hi - lo)
        size = 10.0 ** rng.uniform(-5, 0)
        thin = 10.0 ** rng.uniform(-4, 0)
        a = rng.uniform(0, 2 * np.pi)
        u, w = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
        rect = centre + np.array([[0, 0], size * u, size * u + thin * size * w, thin * size * w])
        offset = OFFSETS[rng.integers(len(OFFSETS))]
        origin = offset + rng.uniform(-100, 100, 2)
        heading = rng.uniform(-np.pi, np.pi)
        c, sn = float(np.cos(heading)), float(np.sin(heading))
        world = origin + rect @ np.array([[c, sn], [-sn, c]])
        if rng.random() < 0.5:
            world = world[::-1]
        try:
            stored = ConvexPolygon(world).vertices
        except ValueError:
            refused += 1   # rounded flat or bent by the world-frame rounding: refused with an error
            continue
        fc, fs, fx, fy = Fraction(c), Fraction(sn), Fraction(float(origin[0])), Fraction(float(origin[1]))
        exact_body = [(fc * (Fraction(float(x)) - fx) + fs * (Fraction(float(y)) - fy),
                       -fs * (Fraction(float(x)) - fx) + fc * (Fraction(float(y)) - fy)) for x, y in stored]
        fa = [(Fraction(float(x)), Fraction(float(y))) for x, y in body]
        meets = convex_polygons_meet_exact(fa, exact_body)
        verts = np.ascontiguousarray(body[None])
        normals, offs, bbox, scale, nscale = prepare_sets(verts, np.array([len(body)]), np.zeros((1, 2)),
                                                          np.zeros((1, 2)), False)
        out = np.zeros((1, 1, 1), dtype=np.bool_)
        table_hits(verts, normals, offs, bbox, scale, nscale, 1, 1, 1, np.ascontiguousarray(stored[None]),
                   float(origin[0]), float(origin[1]), c, sn, out)
        row = counts[offset]
        row[0] += 1
        row[1] += meets
        row[2] += meets and not out[0, 0, 0]
        row[3] += (not meets) and bool(out[0, 0, 0])
    print(f"{args.pairs} pairs in {time.perf_counter() - start:.1f} s; {refused} obstacles refused at construction")
    print(f"{'offset m':>10} {'pairs':>7} {'exact meets':>12} {'false no':>9} {'conservative yes':>17}")
    for o, (pairs, meets, false_no, cons) in counts.items():
        print(f"{o:>10g} {pairs:>7} {meets:>12} {false_no:>9} {cons:>17}")
    total = sum(r[2] for r in counts.values())
    print(f"false no in total: {total}")


if __name__ == "__main__":
    main()

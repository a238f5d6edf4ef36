"""Fixed-wing sets with and without ``tight_sets``: area ratios per step, containment and build time.

``--levels A,B`` compares ``tight_sets = B`` with ``tight_sets = A`` (default ``0,1``: "default" is level A, "tight"
level B), e.g. ``--levels 1,2`` for level 2's program over the speed changes against level 1.

For a grid of cells of a fixed-wing spec (speed cells every ``--speed-stride`` cells, grid ends included, every
turn rate), both modes: the area of the tight set over the default one per step (worst, median, best over the
cells), each set's area over the convex hull of adversarial simulated positions
(:func:`premonitor.reachability.extremes.fixed_wing_trajectories`: truly reachable, so the hull is inside the
true one and the ratios overstate ours), and the containment violations of both against those positions (the
model's moving speed is floored at 0; the counts are also given for a simulator without the floor, whose
backward moves are not futures of the model, to show where the floor matters).  With ``--time-table``, the
whole table is built with and without, alternating, in the same minutes (``premonitor.table.precompute``, 2
workers).  With ``--compare-tables DEFAULT TIGHT``, two stored tables of the same spec with and without
``tight_sets`` are compared set by set (every cell, step and piece): how many tight polygons are larger.

    python benchmarks/bench_reach_fixed_wing_tight.py --spec docs/results/fixed-wing-lofo-tight/coverage-0.7/fold-A/spec.toml
    python benchmarks/bench_reach_fixed_wing_tight.py --preset alfa-fixed-wing --time-table 1
    python benchmarks/bench_reach_fixed_wing_tight.py --compare-tables DEFAULT.npz TIGHT.npz
    python benchmarks/bench_reach_fixed_wing_tight.py --spec docs/results/fixed-wing-lofo-tight2/coverage-0.7/fold-A/spec.toml --levels 1,2
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from scipy.spatial import ConvexHull

from premonitor.models.fixedwing import SPEED_FLOOR, FixedWingForwardModel
from premonitor.reachability import ReachConfig, compute_reach_sets
from premonitor.reachability.extremes import fixed_wing_trajectories
from premonitor.reachability.zonotope import points_in_polygons, polygon_area
from premonitor.table import precompute
from premonitor.table.spec import TableSpec, preset


def _spec(args) -> TableSpec:
    spec = TableSpec.from_toml(args.spec) if args.spec else preset(args.preset)
    if spec.forward_kind != "fixed-wing":
        raise SystemExit("need a fixed-wing spec")
    return spec


def _with(spec: TableSpec, tight: float) -> TableSpec:
    forward = tuple(sorted({**dict(spec.forward), "tight_sets": tight}.items()))
    levels = tuple(tuple(sorted({**dict(f), "tight_sets": tight}.items())) for f in spec.level_forward)
    return dataclasses.replace(spec, forward=forward, level_forward=levels)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", help="fixed-wing spec (TOML); default: --preset")
    ap.add_argument("--preset", default="alfa-fixed-wing")
    ap.add_argument("--speed-stride", type=int, default=28, help="every k-th speed cell (the last one always)")
    ap.add_argument("--samples", type=int, default=2000, help="adversarial trajectories per cell and mode")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--time-table", type=int, default=0, help="build the whole table this many times each way")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--compare-tables", nargs=2, metavar=("DEFAULT", "TIGHT"))
    ap.add_argument("--levels", default="0,1", help="tight_sets levels compared: 'default' A, 'tight' B")
    ap.add_argument("--time-support", type=int, default=0,
                    help="only time the support bounds of every cell of the table (both modes, chunks of 700, the "
                         "engine's 96 candidate directions), this many rounds each way, alternating (CPU seconds)")
    args = ap.parse_args()
    level = dict(zip(("default", "tight"), map(float, args.levels.split(","))))
    if not args.compare_tables:
        print(f"levels: 'default' = tight_sets {level['default']:g}, 'tight' = tight_sets {level['tight']:g}")
    if args.compare_tables:
        _compare_tables(*args.compare_tables)
        return
    spec = _spec(args)
    params = spec.forward_parameters()
    if args.time_support:
        _time_support(spec, params, level, args.time_support)
        return
    edges = spec.speed_edges()
    idx = sorted(set(range(0, spec.speed_cells, args.speed_stride)) | {spec.speed_cells - 1})
    omegas = spec.input_grid().points[:, 0]
    v = np.repeat(edges[idx], len(omegas))
    o = np.tile(omegas, len(idx))
    print(f"spec {args.spec or args.preset}: {len(v)} cells (speed cells from {', '.join(f'{edges[i]:g}' for i in idx)} "
          f"m/s x {len(omegas)} turn rates), {spec.steps} steps, {args.samples} adversarial trajectories per cell "
          "and mode")
    rng = np.random.default_rng(args.seed)
    cfg = ReachConfig(workers=args.workers)
    for steady in (True, False):
        models = {name: FixedWingForwardModel(dataclasses.replace(params, tight_sets=t), h=spec.h, steady=steady)
                  for name, t in level.items()}
        sets, secs = {}, {}
        for name, fm in models.items():
            t0 = time.perf_counter()
            sets[name] = compute_reach_sets(fm, v, v + spec.speed_cell, o, steps=spec.steps, h=spec.h,
                                            degree=spec.degree, config=cfg)
            secs[name] = time.perf_counter() - t0
        area = {name: polygon_area(s.vertices[:, :, 0]) for name, s in sets.items()}        # (B, N)
        # cells whose speed band stays below the lowest speed (elsewhere the floor at 0 is what holds the speed)
        low_speed = np.array([models["default"].initial_box(a, a + spec.speed_cell)[0][1] for a in v])
        forward = models["default"].speed_deviation(spec.steps) < np.maximum(low_speed, SPEED_FLOOR)
        ref = np.empty_like(area["tight"])
        viol = {(name, fwd): 0 for name in sets for fwd in (True, False)}
        n_traj = {True: 0, False: 0}
        for b in range(len(v)):
            for fwd in (True, False):
                traj = fixed_wing_trajectories(models["default"], v[b], v[b] + spec.speed_cell, o[b], rng,
                                               args.samples // 2, steps=spec.steps, floor_speed=fwd)
                n_traj[fwd] += len(traj)
                if fwd:
                    pts = traj
                for name, s in sets.items():
                    for k in range(spec.steps):
                        viol[(name, fwd)] += int((~points_in_polygons(s.vertices[b, k], traj[:, k])).sum())
            for k in range(spec.steps):
                ref[b, k] = ConvexHull(pts[:, k]).volume
        mode = "steady" if steady else "manoeuvre"
        print(f"\n{mode} mode: compute_reach_sets {secs['default']:.1f} s default, {secs['tight']:.1f} s tight "
              f"({args.workers} workers, same minutes)")
        print(f"  {int(forward.sum())} of {len(v)} cells have a speed band below their lowest speed ('worst fwd' "
              "is over those; the others are slow cells, where the speed's floor at 0 binds)")
        print("  step   tight / default area: worst  worst fwd  median   best    default / reached: worst median"
              "    tight / reached: worst median")
        for k in range(spec.steps):
            r = area["tight"][:, k] / area["default"][:, k]
            a0 = area["default"][:, k] / ref[:, k]
            a1 = area["tight"][:, k] / ref[:, k]
            fwd_worst = np.max(r[forward]) if forward.any() else np.nan
            print(f"  {k + 1:4d}   {np.max(r):31.3f} {fwd_worst:10.3f} {np.median(r):7.3f} {np.min(r):6.3f}    "
                  f"{np.max(a0):20.3f} {np.median(a0):6.3f}    {np.max(a1):18.3f} {np.median(a1):6.3f}")
        for fwd in (True, False):
            kind = "moving speed floored at 0 (the model)" if fwd else "no floor (backward moves: not the model)"
            print(f"  violations, {n_traj[fwd]} trajectories x {spec.steps} steps, {kind}: "
                  f"default {viol[('default', fwd)]}, tight {viol[('tight', fwd)]}")
    if args.time_table:
        print(f"\nwhole table ({spec.cells} sets x {1 + (spec.manoeuvre_probability > 0)} pieces), "
              f"{args.workers} workers, alternating:")
        for r in range(args.time_table):
            for name, t in level.items():
                t0 = time.perf_counter()
                precompute(_with(spec, t), workers=args.workers)
                print(f"  {name:8s} {time.perf_counter() - t0:6.1f} s")


def _time_support(spec: TableSpec, params, level: dict, rounds: int) -> None:
    from premonitor.models.fixedwing import TIGHT_CANDIDATES
    from premonitor.reachability.support import directions
    edges = spec.speed_edges()[:spec.speed_cells]
    omegas = spec.input_grid().points[:, 0]
    v = np.repeat(edges, len(omegas))
    o = np.tile(omegas, len(edges))
    d = directions(TIGHT_CANDIDATES)
    print(f"support bounds of {len(v)} cells x 2 modes, {spec.steps} steps, {TIGHT_CANDIDATES} directions, chunks of 700, "
          "CPU seconds (time.process_time), alternating:")
    for r in range(rounds):
        for name, t in level.items():
            cpu = 0.0
            for steady in (True, False):
                fm = FixedWingForwardModel(dataclasses.replace(params, tight_sets=t), h=spec.h, steady=steady)
                low, high = map(np.array, zip(*[fm.initial_box(a, a + spec.speed_cell) for a in v]))
                for s in range(0, len(v), 700):
                    t0 = time.process_time()
                    fm.position_support_steps(spec.steps, low[s:s + 700], high[s:s + 700], o[s:s + 700, None], d)
                    cpu += time.process_time() - t0
            print(f"  round {r + 1} {name} (tight_sets {t:g}): {cpu:.2f} s")


def _compare_tables(default_path: str, tight_path: str) -> None:
    from premonitor.table import load_table
    a, b = load_table(default_path), load_table(tight_path)
    if dict(a.spec.forward).get("tight_sets", 0.0) >= dict(b.spec.forward).get("tight_sets", 0.0):
        raise SystemExit("need a table of a lower tight_sets level (default: 0), then one of a higher level")
    area_a = polygon_area(a.vertices)          # (speed cells, inputs, steps, pieces)
    area_b = polygon_area(b.vertices)
    ratio = area_b / area_a
    larger = area_b > area_a * (1 + 1e-9) + 1e-9
    print(f"{default_path} vs {tight_path}: {area_a.size} polygons (cells x steps x pieces {area_a.shape})")
    print(f"  tight larger than default: {int(larger.sum())}; tight / default area: worst {np.max(ratio):.4f}, "
          f"median {np.median(ratio):.4f}, best {np.min(ratio):.4f}")
    for j in range(area_a.shape[-1]):
        print(f"  piece {j}: median per step " + " ".join(f"{np.median(ratio[..., k, j]):.3f}"
                                                       for k in range(area_a.shape[-2])))


if __name__ == "__main__":
    main()

"""In-sample diagnosis of the operating curves against the baselines (issue 10), on a fold's TRAINING flights.

Usage (repository root):
  python scripts/insample_diagnosis.py run --table TABLE.npz --out ROWS.npz --data FLIGHTS...
  python scripts/insample_diagnosis.py cells ROWS.npz
  python scripts/insample_diagnosis.py top ROWS.npz --table TABLE.npz --data FLIGHTS... [--fa 0.1]
  python scripts/insample_diagnosis.py decay ROWS.npz --data FLIGHTS... [--rho 1,0.9,0.8]
  python scripts/insample_diagnosis.py centre --data FLIGHTS... [--decay 0,0.075,0.2]
  python scripts/insample_diagnosis.py thresholds ROWS.npz [--at 1,0.999,0.962,0.95,0.017,1e-9]

``run`` runs the unselected placement of ``premonitor evaluate`` (the same filter, ticks, obstacles and truth:
``evaluation.stream.run_stream``) with reach, cv, ct and disc (no sampling, no ct-conformal: those need folds or
time) and saves every row's reach bound and baseline clearances, the ticks, their posteriors and the grid. Give it
the flights the table was **calibrated on** (fold A's table: fold B's flights), so that nothing scored is read.

``cells`` prints, per horizon and false-alarm rate 5-70 %, the best recall of reach and of each baseline at a
false-alarm rate <= that, from the exact curves (every distinct threshold; ``soc.csv`` keeps at most about 200).

``top`` compares the alarms of reach and ct at the threshold of each with the best recall at false-alarm rate <=
``--fa``: the collision rows that ct alarms and reach does not, and the safe rows that reach alarms and ct does
not. For up to 60 rows of each it evaluates the table once per grid point (all weight on it) and prints whether
the posterior's most likely grid point gives bound 1 (its innermost piece meets the obstacle), where the mass
whose innermost piece misses sits (mean distance from that grid point, in grid steps), the largest posterior
weight and the position sigma.

``decay`` scores, beside reach, cv and ct, a point predictor whose turn rate decays from the posterior mean by a
factor ``rho`` per step (``rho`` 1 is ct, checked against the saved ct clearances): the clearance from its point
after each horizon, as the margin baselines are scored. A diagnosis of the path the sets are centred on (the
constant turn), not a method of the package.

``thresholds`` prints, per horizon, the recall, the false-alarm rate and the missed collisions of "alarm where the
reach bound >= t" at each ``--at`` threshold (0.95: the operating point's misses; bounds of exactly 0 are never
alarmed), and the collision rows whose bound is exactly 0.

``centre`` prints, for the calibration windows of the flights (grid point nearest the window's own last turn rate,
as ``premonitor calibrate`` takes it), the least-squares decay of ``--turn-decay auto`` and the root mean square of
the lateral offset from the nominal path at 2 / 4 / 6 s for each ``--decay``.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

BASELINES = ("cv", "ct", "disc")
HORIZONS = (2.0, 4.0, 6.0)


def best_recall(score: np.ndarray, truth: np.ndarray, fa_max: float) -> float:
    """Highest recall of "alarm where score >= t" over every distinct t with false-alarm rate <= ``fa_max``."""
    s = np.where(np.isfinite(score), score, np.inf)
    order = np.argsort(-s, kind="stable")
    ss, tt = s[order], truth[order]
    last = np.r_[ss[1:] != ss[:-1], True]
    recall = np.cumsum(tt)[last] / max(int(tt.sum()), 1)
    far = np.cumsum(~tt)[last] / max(int((~tt).sum()), 1)
    ok = far <= fa_max + 1e-12
    return float(recall[ok].max()) if ok.any() else 0.0


def threshold_at(score: np.ndarray, truth: np.ndarray, fa_max: float) -> float:
    """The threshold of :func:`best_recall` (alarm where score >= it)."""
    s = np.where(np.isfinite(score), score, np.inf)
    order = np.argsort(-s, kind="stable")
    ss, tt = s[order], truth[order]
    far = np.cumsum(~tt) / max(int((~tt).sum()), 1)
    last = np.r_[ss[1:] != ss[:-1], True]
    ok = np.flatnonzero(last & (far <= fa_max + 1e-12))
    return float(ss[ok[-1]]) if len(ok) else np.inf


def _predictor_and_tracks(table, data):
    from premonitor.evaluation.pipeline import expand_paths
    from premonitor.evaluation.protocol import ProtocolConfig, load_tracks
    from premonitor.table import TablePredictor, load_table
    config = ProtocolConfig()
    tracks = load_tracks(expand_paths(data), config.h, "auto")
    return config, tracks, TablePredictor(load_table(table, expect_model="ct", expect_h=config.h))


def run(args) -> None:
    from premonitor.evaluation.pipeline import _Context, assign_folds
    from premonitor.evaluation.stream import run_stream
    from premonitor.monitor.factory import MonitorSettings
    config, tracks, pred = _predictor_and_tracks(args.table, args.data)
    settings = MonitorSettings(epsilon=0.3, threshold=0.95, samples_per_point=100, seed=config.seed,
                               horizons=tuple(config.horizons), h=config.h)
    fold_of = assign_folds(len(tracks), None, config.seed)
    ctx = _Context(tracks, pred, settings, config, fold_of, 5.0, 0.05, need_passes=True)
    stream = run_stream(tracks, ctx.predictor_for, ("reach",) + BASELINES, config, settings, ctx.grid, fold_of,
                        progress=False, passes=ctx.passes)
    s = stream.scores
    rows = dict(h=s.horizon_index, track=s.track, tick=s.tick, obstacle=s.obstacle, kind=s.kind.astype(str),
                truth=s.truth["at_horizon"], reach=s.probability["reach"]["at_horizon"],
                ticks=np.array(stream.ticks), grid=pred.grid_points,
                post=np.array([ctx.passes[t].posterior[r] for t, r in stream.ticks]))
    rows.update({m: s.clearance[m]["at_horizon"] for m in BASELINES})
    np.savez(args.out, **rows)
    print(f"{len(s)} rows, collisions at 2/4/6 s: "
          + "/".join(str(int(rows["truth"][rows["h"] == j].sum())) for j in range(len(HORIZONS))))


def cells(args) -> None:
    d = np.load(args.rows, allow_pickle=True)
    levels = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
    print("| horizon | " + " | ".join(f"FA <= {100 * x:.0f} %" for x in levels) + " |")
    print("|---|" + "---|" * len(levels))
    for j, hs in enumerate(HORIZONS):
        sel = d["h"] == j
        t = d["truth"][sel]
        out = []
        for x in levels:
            mine = best_recall(d["reach"][sel], t, x)
            best = max((best_recall(-d[m][sel], t, x), m) for m in BASELINES)
            mark = "+" if mine > best[0] + 1e-12 else "=" if mine >= best[0] - 1e-12 else " "
            out.append(f"{mark}{100 * mine:.1f} / {best[1]} {100 * best[0]:.1f}")
        print(f"| {hs:g} s | " + " | ".join(out) + " |")


def top(args) -> None:
    from premonitor.evaluation.stream import UnselectedConfig, _polygon, _squares, unselected_obstacles
    from premonitor.geometry.obstacles import ObstacleSet
    d = np.load(args.rows, allow_pickle=True)
    config, tracks, pred = _predictor_and_tracks(args.table, args.data)
    grid = d["grid"][:, 0]
    k_count = len(grid)
    for j, hs in enumerate(HORIZONS):
        sel = np.flatnonzero(d["h"] == j)
        t, r, ct = d["truth"][sel], d["reach"][sel], -d["ct"][sel]
        ar, ac = r >= threshold_at(r, t, args.fa), ct >= threshold_at(ct, t, args.fa)
        post = d["post"][d["tick"][sel]]
        mean = post @ grid
        sd = np.sqrt(np.maximum(post @ grid ** 2 - mean ** 2, 0.0))
        print(f"--- {hs:g} s, false alarms <= {100 * args.fa:g} %: recall reach {(ar & t).sum()} ct {(ac & t).sum()} "
              f"of {t.sum()}")
        for name, m in (("ct-only collision", ac & ~ar & t), ("reach-only safe", ar & ~ac & ~t),
                        ("both collision", ac & ar & t)):
            if not m.any():
                continue
            stats = []
            for row in sel[m][:60]:
                tick = d["tick"][row]
                ti, i0 = d["ticks"][tick]
                tr = tracks[ti]
                centre = unselected_obstacles(tr, i0, ti, config, UnselectedConfig()).reshape(-1, 2)[d["obstacle"][row]]
                obstacles = ObstacleSet((_polygon(_squares(centre[None], config.obstacle_side)[0]),))
                state = np.array([tr.x[i0], tr.vx[i0], tr.y[i0], tr.vy[i0]])
                sigma = (None if tr.sigma_position is None else float(tr.sigma_position[i0]),
                         None if tr.sigma_velocity is None else float(tr.sigma_velocity[i0]))
                w = d["post"][tick]
                c = np.array([pred.predict(state, pred.grid_points, np.eye(k_count)[k], obstacles,
                                           (int(round(hs / config.h)),), sigma).at_horizon[0, 0]
                              for k in range(k_count)])
                k_map = int(np.argmax(w))
                miss = w * (1 - c)
                dist = np.abs(np.arange(k_count) - k_map)
                stats.append((c[k_map] >= 1, (miss * dist).sum() / max(miss.sum(), 1e-300), w.max(),
                              np.nan if sigma[0] is None else sigma[0]))
            s = np.array(stats, dtype=float)
            kinds = {x: int((d["kind"][sel][m] == x).sum()) for x in ("straight", "curved", "other")}
            print(f"  {name:18s} n={m.sum():4d} bound median {np.median(r[m]):.5f}, ct clearance median "
                  f"{np.median(-ct[m]):.2f} m, posterior sd median {np.median(sd[m]):.3f} rad/s {kinds}; "
                  f"of {len(s)}: most likely grid point's bound 1 in {100 * s[:, 0].mean():.0f} %, missing mass "
                  f"{np.median(s[:, 1]):.2f} grid steps from it (median), largest weight {np.median(s[:, 2]):.3f}, "
                  f"sigma_p {np.nanmedian(s[:, 3]):.2f} m")


def decayed_points(p0, v0, omega, rho, h, steps):
    """``(steps, 2)`` positions of exact CT steps whose turn rate is ``omega rho^(n-1)`` in step ``n``."""
    speed, psi = float(np.hypot(*v0)), float(np.arctan2(v0[1], v0[0]))
    rates = omega * rho ** np.arange(steps)
    start = psi + np.concatenate([[0.0], np.cumsum(rates)[:-1]]) * h
    half = 0.5 * rates * h
    length = speed * h * np.sinc(half / np.pi)
    move = length[:, None] * np.stack([np.cos(start + half), np.sin(start + half)], axis=-1)
    return np.asarray(p0, dtype=float) + np.cumsum(move, axis=0)


def decay(args) -> None:
    from premonitor.evaluation.pipeline import expand_paths
    from premonitor.evaluation.protocol import ProtocolConfig, load_tracks
    from premonitor.evaluation.stream import UnselectedConfig, _squares, unselected_obstacles
    from premonitor.prediction.baselines import point_polygon_distance
    d = np.load(args.rows, allow_pickle=True)
    config = ProtocolConfig()
    tracks = load_tracks(expand_paths(args.data), config.h, "auto")
    omega = d["post"] @ d["grid"][:, 0]
    steps = config.horizon_steps
    per = UnselectedConfig().per_horizon
    clear = {rho: np.empty((len(d["ticks"]), len(steps), per)) for rho in args.rho}
    for tick, (ti, i0) in enumerate(d["ticks"]):
        tr = tracks[ti]
        centres = unselected_obstacles(tr, i0, ti, config, UnselectedConfig())
        for rho in args.rho:
            pts = decayed_points((tr.x[i0], tr.y[i0]), (tr.vx[i0], tr.vy[i0]), omega[tick], rho, config.h, max(steps))
            for j, n in enumerate(steps):
                clear[rho][tick, j] = point_polygon_distance(pts[n - 1], _squares(centres[j], config.obstacle_side))
    for j, hs in enumerate(HORIZONS):
        sel = d["h"] == j
        t, tick, ob = d["truth"][sel], d["tick"][sel], d["obstacle"][sel] - j * per
        if 1.0 in clear:
            gap = np.max(np.abs(clear[1.0][tick, j, ob] - d["ct"][sel]))
            assert gap < 1e-6, f"rho 1 is not ct: {gap}"
        cells = []
        for x in (0.05, 0.1, 0.2):
            parts = [f"reach {100 * best_recall(d['reach'][sel], t, x):.1f}"]
            parts += [f"{m} {100 * best_recall(-d[m][sel], t, x):.1f}" for m in ("cv", "ct")]
            parts += [f"rho {rho:g} {100 * best_recall(-clear[rho][tick, j, ob], t, x):.1f}" for rho in args.rho]
            cells.append(f"FA <= {100 * x:g} %: " + ", ".join(parts))
        print(f"{hs:g} s | " + " | ".join(cells))


def centre(args) -> None:
    from premonitor.evaluation.pipeline import expand_paths
    from premonitor.evaluation.protocol import load_tracks
    from premonitor.models.calibration import fit_turn_decay, flight_steps, window_deviations
    from premonitor.table.spec import TableSpec
    h, steps = 0.4, 15
    flights = [flight_steps(t, h) for t in load_tracks(expand_paths(args.data), h, "auto")]
    grid = TableSpec(forward_kind="fixed-wing").input_grid().points[:, 0]
    print(f"least-squares decay (calibrate --turn-decay auto): {fit_turn_decay(flights, grid, steps):g}")
    for d in args.decay:
        lat = np.concatenate([window_deviations(f, grid, steps, d).lateral for f in flights])
        lat = lat[np.isfinite(lat).all(axis=1)]
        rms = [float(np.sqrt(np.mean(lat[:, n - 1] ** 2))) for n in (5, 10, 15)]
        print(f"decay {d:g}: lateral offset rms at 2/4/6 s {rms[0]:.2f} / {rms[1]:.2f} / {rms[2]:.2f} m "
              f"({len(lat)} windows)")


def thresholds(args) -> None:
    d = np.load(args.rows, allow_pickle=True)
    for j, hs in enumerate(HORIZONS):
        sel = d["h"] == j
        t, r = d["truth"][sel], d["reach"][sel]
        parts = []
        for x in args.at:
            alarm = ~(r < x)
            parts.append(f">= {x:g}: recall {100 * (alarm & t).sum() / t.sum():.1f} % FA "
                         f"{100 * (alarm & ~t).sum() / (~t).sum():.1f} % missed {(~alarm & t).sum()}")
        print(f"{hs:g} s ({t.sum()} collisions, {(~t).sum()} safe; collisions with bound 0: {((r == 0) & t).sum()}) | "
              + " | ".join(parts))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("run")
    p.add_argument("--table", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--data", nargs="+", required=True)
    p = sub.add_parser("cells")
    p.add_argument("rows")
    p = sub.add_parser("top")
    p.add_argument("rows")
    p.add_argument("--table", required=True)
    p.add_argument("--data", nargs="+", required=True)
    p.add_argument("--fa", type=float, default=0.1)
    p = sub.add_parser("decay")
    p.add_argument("rows")
    p.add_argument("--data", nargs="+", required=True)
    p.add_argument("--rho", type=lambda v: tuple(float(x) for x in v.split(",")), default=(1.0, 0.95, 0.9, 0.85, 0.8))
    p = sub.add_parser("centre")
    p.add_argument("--data", nargs="+", required=True)
    p.add_argument("--decay", type=lambda v: tuple(float(x) for x in v.split(",")), default=(0.0, 0.075, 0.2))
    p = sub.add_parser("thresholds")
    p.add_argument("rows")
    p.add_argument("--at", type=lambda v: tuple(float(x) for x in v.split(",")),
                   default=(1.0, 0.999, 0.962, 0.95, 0.017, 1e-9))
    args = parser.parse_args(argv)
    {"run": run, "cells": cells, "top": top, "decay": decay, "centre": centre,
     "thresholds": thresholds}[args.what](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())

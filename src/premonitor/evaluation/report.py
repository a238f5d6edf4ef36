"""Tables, figures and ``summary.json`` of an evaluation run."""

from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path

import numpy as np

from premonitor.evaluation import paper
from premonitor.evaluation.protocol import CURVED, STRAIGHT
from premonitor.evaluation.runner import METHODS, EvaluationRun, is_unknown

QUESTIONS = ("at_horizon", "within_horizon")
TABLE1_COLUMNS = ["question", "horizon_s", "epsilon", "trajectory_type", "ground_truth", "distance_m", "n",
                  "n_collision", "reach_accuracy", "paper_reach_accuracy", "sampling_accuracy",
                  "paper_sampling_accuracy", "reach_fn", "reach_fp", "sampling_fn", "sampling_fp",
                  "reach_unknown", "sampling_unknown"]


def _label(truth: np.ndarray) -> str:
    if truth.size and truth.all():
        return "COLLISION"
    if not truth.any():
        return "SAFE"
    return f"mixed ({int(truth.sum())} COLLISION)"


def table1_rows(run: EvaluationRun) -> list[dict]:
    """Accuracy, false negatives and false positives per question x horizon x type x distance."""
    cfg, theta = run.config, run.settings.threshold
    rows = []
    for question in QUESTIONS:
        within = question == "within_horizon"
        for j, horizon in enumerate(cfg.horizons):
            for kind in (STRAIGHT, CURVED):
                segs = [s for s in run.segments if s.inputs.segment.kind == kind]
                for k, d in enumerate(cfg.distances):
                    truth = np.array([(s.inputs.truth_within if within else s.inputs.truth_at)[j, k] for s in segs],
                                     dtype=bool)
                    row = {"question": question, "horizon_s": horizon, "epsilon": run.settings.epsilon,
                           "trajectory_type": kind, "ground_truth": _label(truth), "distance_m": d, "n": len(segs),
                           "n_collision": int(truth.sum())}
                    ref = paper.TABLE1.get((float(horizon), kind, float(d))) if not within else None
                    for m, method in enumerate(run.methods):
                        alarm = np.array([s.alarm(method, theta, within)[j, k] for s in segs], dtype=bool)
                        unknown = sum(is_unknown(s.status[method]) for s in segs)
                        row[f"{method}_accuracy"] = float(np.mean(alarm == truth)) if len(segs) else None
                        if method in METHODS:
                            row[f"paper_{method}_accuracy"] = None if ref is None else ref[m]
                        row[f"{method}_fn"] = int(np.sum(truth & ~alarm))
                        row[f"{method}_fp"] = int(np.sum(~truth & alarm))
                        row[f"{method}_unknown"] = int(unknown)
                    rows.append(row)
    return rows


def _fmt(v, digits=2):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def extra_methods_of(rows: list[dict]) -> list[str]:
    """Methods beside reach and sampling in Table I rows (from their ``*_accuracy`` keys, in order)."""
    return [k[:-len("_accuracy")] for k in (rows[0] if rows else {})
            if k.endswith("_accuracy") and not k.startswith("paper_") and k[:-len("_accuracy")] not in METHODS]


def write_table1(rows: list[dict], out: Path) -> None:
    extra = extra_methods_of(rows)
    columns = TABLE1_COLUMNS + [f"{m}_{c}" for m in extra for c in ("accuracy", "fn", "fp", "unknown")]
    with (out / "table1.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r[k] is None else r[k]) for k in columns})
    lines = ["# Table I: prediction accuracy (ours beside the paper's)", "",
             "Accuracy = fraction of segments where the alarm (probability >= theta) matches the ground truth "
             "from the true track. FN = missed collisions, FP = false alarms (counts). Paper values: "
             "Chou et al. 2020, Table I (at-horizon question only).", ""]
    for question in QUESTIONS:
        title = ("At the horizon (the paper's question: is the position at t0 + N h inside the obstacle?)"
                 if question == "at_horizon" else
                 "Within the horizon (any position at steps 1..N inside the obstacle; not in the paper)")
        lines += [f"## {title}", "",
                  "| Time horizon | eps | Trajectory type | Ground truth | Obstacle distance (m) | n | "
                  "Reach (ours) | Reach (paper) | Sampling (ours) | Sampling (paper) | Reach FN / FP | "
                  "Sampling FN / FP |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in (r for r in rows if r["question"] == question):
            lines.append(f"| {r['horizon_s']:g} s | {r['epsilon']:g} | {r['trajectory_type']} | {r['ground_truth']} | "
                         f"{r['distance_m']:g} | {r['n']} | {_fmt(r['reach_accuracy'])} | "
                         f"{_fmt(r['paper_reach_accuracy'])} | {_fmt(r['sampling_accuracy'])} | "
                         f"{_fmt(r['paper_sampling_accuracy'])} | {r['reach_fn']} / {r['reach_fp']} | "
                         f"{r['sampling_fn']} / {r['sampling_fp']} |")
        lines.append("")
    if extra:
        lines += ["## Baselines beside reach (same segments and obstacles, at-horizon question)", "",
                  "Accuracy, with missed collisions / false alarms in brackets. The geometric baselines alarm when "
                  "their predicted point (or disc) comes within their margin of the obstacle.", "",
                  "| Time horizon | Trajectory type | Ground truth | Obstacle distance (m) | n | Reach | "
                  + " | ".join(extra) + " |", "|---|---|---|---|---|---|" + "---|" * len(extra)]
        for r in (r for r in rows if r["question"] == "at_horizon"):
            cells = [f"{_fmt(r[f'{m}_accuracy'])} ({r[f'{m}_fn']} / {r[f'{m}_fp']})" for m in ["reach"] + extra]
            lines.append(f"| {r['horizon_s']:g} s | {r['trajectory_type']} | {r['ground_truth']} | "
                         f"{r['distance_m']:g} | {r['n']} | " + " | ".join(cells) + " |")
        lines.append("")
    (out / "table1.md").write_text("\n".join(lines), encoding="utf-8")


def _stats(values) -> dict:
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {"n": 0, "median": None, "p95": None, "mean": None, "max": None}
    return {"n": int(a.size), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "mean": float(a.mean()), "max": float(a.max())}


def table2_numbers(run: EvaluationRun, precompute: dict) -> dict:
    """Precompute and prediction timings with the paper's figures beside them."""
    pred = {}
    for horizon in run.config.horizons:
        key = f"{horizon:g}"
        ref = paper.TABLE2_PREDICTION.get(float(horizon))
        pred[key] = {m: _stats(run.predict_times_per_horizon[m][key]) for m in METHODS}
        pred[key]["paper"] = None if ref is None else {"reach": ref[0], "sampling": ref[1]}
    combined = {m: _stats(run.predict_times[m]) for m in METHODS}
    fallback = {"ticks": len(run.fallback_times), "all_in_one_call": _stats(run.fallback_times),
                "per_horizon": {k: _stats(v) for k, v in run.fallback_times_per_horizon.items()}}
    per_set = []
    for item in precompute.get("per_set", []):
        ref = paper.TABLE2_PRECOMPUTE.get((float(item["horizon_s"]), int(item["degree"])))
        per_set.append(dict(item, paper_calculations=None if ref is None else ref[0],
                            paper_seconds_per_set=None if ref is None else ref[1]))
    return {"precompute": dict(precompute, per_set=per_set, paper_total=paper.PRECOMPUTE_TOTAL),
            "prediction_per_horizon": pred, "prediction_all_in_one_call": combined,
            "online_fallback": fallback,
            "obstacles_per_call": len(run.config.horizons) * len(run.config.distances)}


def _ms(v):
    return "-" if v is None else f"{1000 * v:.2f} ms"


def write_table2(numbers: dict, out: Path) -> None:
    pre = numbers["precompute"]
    lines = ["# Table II: computation time (ours beside the paper's)", "",
             "Ours: this machine, Python/NumPy (+numba kernels). Paper: Flow* (C++) for the precomputation, "
             "Matlab on a 2.6 GHz Core i7 laptop for the prediction.", "",
             "## Precomputation", "",
             "Per reach set: average over a batch of the table's cells computed together "
             f"({pre.get('per_set_batch', '-')} cells at {pre.get('per_set_speed', '-')} m/s), steps 1..N, wall time "
             "/ cells, one process.", "",
             "| Time horizon | Taylor degree | # sets (ours, table) | s / set (ours) | # calculations (paper) | "
             "s / calculation (paper) |", "|---|---|---|---|---|---|"]
    for item in pre.get("per_set", []):
        lines.append(f"| {item['horizon_s']:g} s | {item['degree']} | {pre.get('cells', '-')} | "
                     f"{item['seconds_per_set']:.5f} | {_fmt(item['paper_calculations'])} | "
                     f"{_fmt(item['paper_seconds_per_set'], 1)} |")
    total = pre.get("total_seconds")
    lines += ["", f"Whole table `{pre.get('table', '?')}` ({pre.get('cells', '?')} sets, all steps 1..15, degree "
              f"{pre.get('degree', '?')}): " + (f"{total:.1f} s wall on {pre.get('workers')} worker(s) "
                                                f"({pre.get('source')})." if total is not None else
                                                f"not timed ({pre.get('source')}).")
              + f" Paper: {pre['paper_total']['cores']} cores, within {pre['paper_total']['hours']:g} h in all.", "",
              "## Real-time prediction per measurement", "",
              "One `predict()` call at t0 for one horizon and one obstacle (the paper's setting), over all segments.",
              "", "| Time horizon | Reach median | Reach p95 | Reach (paper) | Sampling median | Sampling p95 | "
              "Sampling (paper) |", "|---|---|---|---|---|---|---|"]
    for key, v in numbers["prediction_per_horizon"].items():
        ref = v.get("paper") or {}
        lines.append(f"| {key} s | {_ms(v['reach']['median'])} | {_ms(v['reach']['p95'])} | "
                     f"{_ms(ref.get('reach'))} | {_ms(v['sampling']['median'])} | {_ms(v['sampling']['p95'])} | "
                     f"{_ms(ref.get('sampling'))} |")
    c = numbers["prediction_all_in_one_call"]
    lines += ["", f"The evaluation's own call (all horizons, {numbers['obstacles_per_call']} obstacles at once): "
              f"reach median {_ms(c['reach']['median'])}, p95 {_ms(c['reach']['p95'])}; sampling median "
              f"{_ms(c['sampling']['median'])}, p95 {_ms(c['sampling']['p95'])}.", ""]
    fb = numbers.get("online_fallback") or {"ticks": 0}
    if fb["ticks"]:
        one = fb["all_in_one_call"]
        lines += [f"Online fallback (speed outside the table, reach sets computed in the tick): {fb['ticks']} t0 "
                  f"tick(s), timed apart from the lookups above: median {_ms(one['median'])}, max "
                  f"{_ms(one['max'])} per call.", ""]
    else:
        lines += ["Online fallback (speed outside the table): no t0 tick needed it; every reach time above is a "
                  "table lookup.", ""]
    (out / "table2.md").write_text("\n".join(lines), encoding="utf-8")


def time_precompute(spec, table_name: str, workers: int, build: bool = True, batch_speed: float = 15.0) -> tuple:
    """Build the table of ``spec`` (timed, if ``build``) and time per-set batches as in Table II.

    Returns ``(table or None, numbers)``.
    """
    from premonitor.reachability import ReachConfig, compute_reach_sets
    from premonitor.table.build import precompute
    fm = spec.forward_model()
    grid = spec.input_grid().points
    k = len(grid)
    per_set = []
    for degree in (1, 2):
        for n in sorted({5, 10, 15} & set(range(1, spec.steps + 1))):
            t = time.perf_counter()
            compute_reach_sets(fm, np.full(k, batch_speed), np.full(k, batch_speed + spec.speed_cell), grid, steps=n,
                               h=spec.h, degree=degree, split=spec.split,
                               config=ReachConfig(max_generators=spec.max_generators))
            per_set.append({"horizon_s": round(n * spec.h, 9), "steps": n, "degree": degree,
                            "seconds_per_set": (time.perf_counter() - t) / k})
    numbers = {"table": table_name, "cells": spec.cells, "degree": spec.degree, "per_set": per_set,
               "per_set_batch": k, "per_set_speed": batch_speed, "workers": workers, "total_seconds": None,
               "source": "table given with --table"}
    table = None
    if build:
        t = time.perf_counter()
        table = precompute(spec, workers=workers, progress=False)
        numbers["total_seconds"] = time.perf_counter() - t
        numbers["source"] = "fresh precompute in this run"
    return table, numbers


def segment_records(run: EvaluationRun, names: list[str] | None = None) -> list[dict]:
    """Per-segment records; ``names``: track names as the user gave them (index = track index)."""
    recs = []
    for s in run.segments:
        d = s.inputs.segment.to_dict()
        if names is not None:
            d["track"] = names[s.inputs.segment.track_index]
        d.update(status=s.status, history_events=s.history_events, turn_rate_mode=s.input_mode,
                 obstacle_sides=s.inputs.obstacles.sides.astype(int).tolist(),
                 truth_within=s.inputs.truth_within.astype(int).tolist(), reasons=s.reason,
                 probability={m: [[None if math.isnan(v) else float(f"{float(v):.6g}") for v in row] for row in p]
                              for m, p in s.probability.items()})
        recs.append(d)
    return recs


def write_summary(out: Path, doc: dict) -> None:
    def clean(o):
        if isinstance(o, dict):
            return {str(k): clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        if isinstance(o, (np.floating, float)):
            return None if not math.isfinite(float(o)) else float(o)
        if isinstance(o, np.integer):
            return int(o)
        if isinstance(o, np.bool_):
            return bool(o)
        return o
    (out / "summary.json").write_text(json.dumps(clean(doc), indent=1), encoding="utf-8")

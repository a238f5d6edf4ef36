"""Beyond Table I: reliability, operating point, operating curves and encounters, written as CSV and Markdown.

Inputs are :class:`~premonitor.evaluation.scoring.ScoreSet` rows of one
placement each (``paper``: the protocol's segments and obstacles; ``unselected``:
:mod:`premonitor.evaluation.stream`) and, for the unselected run, the
encounters.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from premonitor.evaluation.methods import get_method
from premonitor.evaluation.scoring import (QUESTIONS, ScoreSet, encounter_rows, operating_point_rows,
                                           reliability_rows, soc_rows)

RELIABILITY_COLUMNS = ["placement", "method", "question", "horizon_s", "bin_low", "bin_high", "n", "collisions",
                       "frequency", "wilson_low", "bound_holds"]
SOC_COLUMNS = ["placement", "method", "question", "horizon_s", "parameter_name", "parameter", "recall",
               "false_alarm_rate"]
OPERATING_COLUMNS = ["placement", "method", "question", "horizon_s", "fold", "theta", "collisions", "safe",
                     "alarmed_collisions", "missed", "false_alarms", "recall", "false_alarm_rate", "unknown"]
ENCOUNTER_COLUMNS = ["method", "horizon_s", "obstacle", "fold", "encounters", "missed", "late", "warning_time_median_s",
                     "warning_time_p5_s", "flicker_per_encounter", "never_reached", "nuisance", "nuisance_rate"]


def paper_scores(run, fold_of: dict[int, int]) -> ScoreSet:
    """The protocol's segments x horizons x distances as flat rows (``obstacle`` = distance index)."""
    cfg = run.config
    H, D = len(cfg.horizons), len(cfg.distances)
    segs = run.segments
    n = len(segs) * H * D
    hj = np.tile(np.repeat(np.arange(H), D), len(segs))
    track = np.repeat([s.inputs.segment.track_index for s in segs], H * D).astype(int)
    scores = ScoreSet(tuple(cfg.horizons), hj, track, np.array([fold_of.get(int(t), 0) for t in track], dtype=int),
                      np.repeat(np.arange(len(segs)), H * D), np.tile(np.arange(D), len(segs) * H),
                      np.repeat([s.inputs.segment.kind for s in segs], H * D).astype(object),
                      {"at_horizon": np.concatenate([s.inputs.truth_at.ravel() for s in segs]) if segs else
                       np.zeros(0, bool),
                       "within_horizon": np.concatenate([s.inputs.truth_within.ravel() for s in segs]) if segs else
                       np.zeros(0, bool)}, horizon_steps=tuple(cfg.horizon_steps))
    for m in run.methods:
        scores.probability[m] = {
            "at_horizon": np.concatenate([s.probability[m].ravel() for s in segs]) if segs else np.zeros(0),
            "within_horizon": np.concatenate([s.probability_within[m].ravel() for s in segs]) if segs else
            np.zeros(0)}
        if all(m in s.clearance for s in segs) and segs:
            scores.clearance[m] = {"at_horizon": np.concatenate([s.clearance[m][0].ravel() for s in segs]),
                                   "within_horizon": np.concatenate([s.clearance[m][1].ravel() for s in segs])}
        elif segs and any(m in s.clearance for s in segs):
            full = {q: np.full(n, np.nan) for q in QUESTIONS}
            for i, s in enumerate(segs):
                if m in s.clearance:
                    full["at_horizon"][i * H * D:(i + 1) * H * D] = s.clearance[m][0].ravel()
                    full["within_horizon"][i * H * D:(i + 1) * H * D] = s.clearance[m][1].ravel()
            scores.clearance[m] = full
    return scores


def score_placement(scores: ScoreSet, placement: str, methods, theta: float, folds: bool, conformal_margin=None,
                    ) -> dict:
    """Reliability, operating-point and curve rows of one placement for every method."""
    rel, op, soc = [], [], []
    for m in methods:
        kind = get_method(m).kind
        if kind != "probability" and m not in scores.clearance:
            kind = "probability"          # no clearance to sweep: the 0/1 output is the curve
        if kind == "conformal" and conformal_margin is None:
            kind = "margin"
        for q in QUESTIONS:
            rel += [dict(r, placement=placement) for r in reliability_rows(scores, m, q)]
            soc += soc_rows(scores, m, kind, placement, q, conformal_margin,
                            extra_params=(theta,) if kind == "probability" else ())
        op += [dict(r, placement=placement) for r in operating_point_rows(scores, m, theta, folds)]
    return {"reliability": rel, "operating_point": op, "soc": soc}


def write_csv(path: Path, rows: list[dict], columns: list[str]) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})


def write_extended(out: Path, parts: dict[str, dict], encounters: list[dict] | None) -> None:
    """``reliability.csv``, ``operating_point.csv``, ``soc.csv`` (all placements) and ``encounters.csv``."""
    write_csv(out / "reliability.csv", [r for p in parts.values() for r in p["reliability"]], RELIABILITY_COLUMNS)
    write_csv(out / "operating_point.csv", [r for p in parts.values() for r in p["operating_point"]],
              OPERATING_COLUMNS)
    write_csv(out / "soc.csv", [r for p in parts.values() for r in p["soc"]], SOC_COLUMNS)
    if encounters is not None:
        write_csv(out / "encounters.csv", encounters, ENCOUNTER_COLUMNS)


def matched_rows(parts: dict[str, dict], reference: str = "reach", question: str = "at_horizon") -> list[dict]:
    """Each method against ``reference`` on the same rows, per placement and horizon.

    ``far_at_reference_recall``: the method's lowest false-alarm rate on its
    curve among points with recall >= the reference's recall at its operating
    point; ``reference_far_at_method_recall``: the same for the reference's
    curve at the method's operating-point recall.  Lower is better; None where
    the curve never reaches that recall.
    """
    out = []
    for placement, p in parts.items():
        op = {(r["method"], r["horizon_s"]): r for r in p["operating_point"]
              if r["question"] == question and r["fold"] == "all"}
        curves: dict = {}
        for r in p["soc"]:
            if r["question"] == question:
                curves.setdefault((r["method"], r["horizon_s"]), []).append(r)
        for (m, h), r in op.items():
            ref = op.get((reference, h))
            if ref is None or m == reference:
                continue
            out.append({"placement": placement, "method": m, "horizon_s": h,
                        "reference_recall": ref["recall"], "reference_far": ref["false_alarm_rate"],
                        "far_at_reference_recall": _best_far(curves.get((m, h), []), ref["recall"]),
                        "method_recall": r["recall"], "method_far": r["false_alarm_rate"],
                        "reference_far_at_method_recall": _best_far(curves.get((reference, h), []), r["recall"]),
                        "method_far_at_full_recall": _best_far(curves.get((m, h), []), 1.0),
                        "reference_far_at_full_recall": _best_far(curves.get((reference, h), []), 1.0)})
    return out


def _best_far(curve: list[dict], recall) -> float | None:
    if recall is None:
        return None
    ok = [r["false_alarm_rate"] for r in curve if r["recall"] >= recall - 1e-12]
    return min(ok) if ok else None


def _pct(v):
    return "-" if v is None else f"{100 * v:.1f} %"


def _num(v, digits=1):
    return "-" if v is None else f"{v:.{digits}f}"


def report_markdown(parts: dict[str, dict], encounters: list[dict] | None, theta: float, methods,
                    fold_ids=()) -> str:
    """``report.md``: the short tables a user reads first."""
    lines = ["# Evaluation report: better from worse", "",
             f"Operating point: probability methods alarm at theta = {theta:g}; margin baselines at their margin; "
             "the conformal baseline at its fitted margin. Recall = alarmed collisions / collisions; false-alarm "
             "rate = alarms on SAFE rows / SAFE rows. A tick without a prediction counts as an alarm.", ""]
    for placement, p in parts.items():
        lines += [f"## Recall and false-alarm rate at the operating point ({placement} placement, at the horizon, "
                  "pooled over folds)", "",
                  "| Method | " + " | ".join(f"{h:g} s recall | {h:g} s false alarms" for h in
                                           sorted({r['horizon_s'] for r in p['operating_point']})) + " |",
                  "|---|" + "---|---|" * len({r['horizon_s'] for r in p['operating_point']})]
        for m in methods:
            rs = [r for r in p["operating_point"] if r["method"] == m and r["question"] == "at_horizon"
                  and r["fold"] == "all"]
            cells = [f"{_pct(r['recall'])} ({r['missed']} missed of {r['collisions']}) | "
                     f"{_pct(r['false_alarm_rate'])} ({r['false_alarms']} of {r['safe']})" for r in rs]
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
        lines.append("")
        if fold_ids:
            lines += [f"Per fold ({placement}, at the horizon): recall / false-alarm rate", "",
                      "| Method | Horizon | " + " | ".join(f"fold {f}" for f in fold_ids) + " |",
                      "|---|---|" + "---|" * len(fold_ids)]
            for m in methods:
                for h in sorted({r['horizon_s'] for r in p['operating_point']}):
                    rs = {r["fold"]: r for r in p["operating_point"] if r["method"] == m and r["horizon_s"] == h
                          and r["question"] == "at_horizon"}
                    lines.append(f"| {m} | {h:g} s | " + " | ".join(
                        f"{_pct(rs[f]['recall'])} / {_pct(rs[f]['false_alarm_rate'])}" if f in rs else "-"
                        for f in fold_ids) + " |")
            lines.append("")
        bad = [r for r in p["reliability"] if r["bound_holds"] is False and r["question"] == "at_horizon"]
        lines += [f"Reliability ({placement}): bins where the 95 % Wilson lower bound of the observed collision "
                  "frequency exceeds the bin's upper edge (the figure is not an upper bound there):", ""]
        if not bad:
            lines += ["none.", ""]
        else:
            lines += ["| Method | Horizon | Bin | n | Collisions | Frequency | Wilson low |", "|---|---|---|---|---|---|---|"]
            for r in bad:
                lines.append(f"| {r['method']} | {r['horizon_s']:g} s | ({r['bin_low']:g}, {r['bin_high']:g}] | "
                             f"{r['n']} | {r['collisions']} | {r['frequency']:.3f} | {r['wilson_low']:.3f} |")
            lines.append("")
    lines += ["## Against reach on the same rows (at the horizon)", "",
              "Left: each method's lowest false-alarm rate at the recall reach has at theta = 0.95 (on the method's "
              "curve). Right: reach's lowest false-alarm rate at the method's own operating-point recall. Lower "
              "is better; '-' where the curve never gets there. Last two: the lowest false-alarm rate at which "
              "nothing is missed (recall 100 %), for the method and for reach.", "",
              "| Placement | Method | Horizon | reach recall / FA at theta | method FA at that recall | method recall / "
              "FA at its point | reach FA at that recall | method FA, miss nothing | reach FA, miss nothing |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in matched_rows(parts):
        lines.append(f"| {r['placement']} | {r['method']} | {r['horizon_s']:g} s | {_pct(r['reference_recall'])} / "
                     f"{_pct(r['reference_far'])} | {_pct(r['far_at_reference_recall'])} | "
                     f"{_pct(r['method_recall'])} / {_pct(r['method_far'])} | "
                     f"{_pct(r['reference_far_at_method_recall'])} | {_pct(r['method_far_at_full_recall'])} | "
                     f"{_pct(r['reference_far_at_full_recall'])} |")
    lines.append("")
    if encounters:
        lines += ["## Encounters (obstacles fixed in the world, watched over the window before arrival, 10 s by default; alarm = the "
                  "within-horizon question at any horizon, or at the one named; warning times are capped by the window)", "",
                  "| Method | Horizon (s) | Reached | Missed | Late (< 2 s) | Warning median (s) | Warning p5 (s) | "
                  "Flicker / encounter | Never reached | Nuisance |", "|---|---|---|---|---|---|---|---|---|---|"]
        for r in (r for r in encounters if r["obstacle"] == "all" and r["fold"] == "all"):
            lines.append(f"| {r['method']} | {r['horizon_s']} | {r['encounters']} | {r['missed']} | {r['late']} | "
                         f"{_num(r['warning_time_median_s'])} | {_num(r['warning_time_p5_s'])} | "
                         f"{_num(r['flicker_per_encounter'], 2)} | {r['never_reached']} | {r['nuisance']} "
                         f"({_pct(r['nuisance_rate'])}) |")
        lines.append("")
    return "\n".join(lines)


def encounters_table(enc, methods, folds: bool) -> list[dict]:
    return encounter_rows(enc, methods, folds)

"""Scoring a method on flat rows (one tick x horizon x obstacle): reliability, operating point, curves, encounters.

Everything here is pure array arithmetic on a :class:`ScoreSet`, so it can be
checked on synthetic rows with known answers.  A missing prediction (NaN, an
UNKNOWN tick) is an alarm at every threshold and every margin ("not known to be
safe") and is left out of the reliability bins (counted in ``unknown``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from premonitor.evaluation.methods import CONFORMAL, MARGIN, PROBABILITY

QUESTIONS = ("at_horizon", "within_horizon")
#: upper edges of the reliability bins after the exact-zero bin [0, 0]: (0, 0.05], (0.05, 0.1], ...
RELIABILITY_EDGES = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0)
#: two-sided 95 % Wilson interval
WILSON_Z = 1.959963984540054
#: miscoverage levels swept for conformal methods
CONFORMAL_ALPHAS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5)
#: margins (m) always on a margin method's curve, beside the data's own quantiles
MARGIN_GRID = (0.0, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0)


@dataclass
class ScoreSet:
    """Rows ``r = 0..R-1``, one per (tick, horizon, obstacle) of one placement.

    Attributes
    ----------
    horizons : tuple of float
        Seconds; ``horizon_index[r]`` indexes it.
    horizon_index, track, fold, tick, obstacle : numpy.ndarray
        ``(R,)`` ints: which horizon, flight, fold, tick (into the placement's
        tick list) and obstacle (within the tick's set) each row is.
    kind : numpy.ndarray
        ``(R,)`` str: straight / curved / other (the tick's true heading change).
    truth : dict
        question -> ``(R,)`` bool COLLISION from the true track.
    probability : dict
        method -> question -> ``(R,)`` float (NaN = no prediction).
    clearance : dict
        method -> question -> ``(R,)`` metres, for margin and conformal methods.
    """

    horizons: tuple[float, ...]
    horizon_index: np.ndarray
    track: np.ndarray
    fold: np.ndarray
    tick: np.ndarray
    obstacle: np.ndarray
    kind: np.ndarray
    truth: dict[str, np.ndarray]
    probability: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    clearance: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    horizon_steps: tuple[int, ...] = ()

    def __len__(self) -> int:
        return len(self.horizon_index)


def wilson_lower(k, n, z: float = WILSON_Z):
    """Lower end of the Wilson score interval for ``k`` successes in ``n`` trials (0 where ``n == 0``)."""
    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    safe = np.where(n > 0, n, 1.0)
    p = np.clip(np.where(n > 0, k / safe, 0.0), 0.0, 1.0)
    centre = p + z * z / (2 * safe)
    spread = z * np.sqrt(p * (1 - p) / safe + z * z / (4 * safe * safe))
    out = (centre - spread) / (1 + z * z / safe)
    return np.where((n > 0) & (k > 0), np.maximum(out, 0.0), 0.0)


def reliability_rows(scores: ScoreSet, method: str, question: str = "at_horizon",
                     edges=RELIABILITY_EDGES) -> list[dict]:
    """Observed collision frequency per bin of the method's figure, per horizon.

    Bins: ``[0, 0]`` (exactly zero), then ``(edges[i], edges[i+1]]``; the last
    bin also holds every figure above its top edge (a bound that is a sum of
    posterior weights can exceed 1 by a rounding), so every finite figure is in
    exactly one bin.  An upper bound is contradicted in a bin where
    ``wilson_low > bin_high``.
    """
    p = scores.probability[method][question]
    truth = scores.truth[question]
    rows = []
    for j, horizon in enumerate(scores.horizons):
        sel = (scores.horizon_index == j) & np.isfinite(p)
        pj, tj = p[sel], truth[sel]
        bins = [(0.0, 0.0, pj == 0.0)]
        bins += [(lo, hi, (pj > lo) & (pj <= hi)) for lo, hi in zip(edges[:-2], edges[1:-1])]
        bins.append((edges[-2], edges[-1], pj > edges[-2]))
        for lo, hi, inside in bins:
            n = int(inside.sum())
            k = int(tj[inside].sum())
            wl = float(wilson_lower(k, n))
            rows.append({"method": method, "question": question, "horizon_s": horizon, "bin_low": lo, "bin_high": hi,
                         "n": n, "collisions": k, "frequency": (k / n) if n else None,
                         "wilson_low": wl if n else None, "bound_holds": (wl <= hi + 1e-12) if n else None})
    return rows


def rates(alarm: np.ndarray, truth: np.ndarray) -> dict:
    """Recall (alarmed collisions / collisions) and false-alarm rate (alarmed safe rows / safe rows)."""
    alarm, truth = np.asarray(alarm, dtype=bool), np.asarray(truth, dtype=bool)
    nc, ns = int(truth.sum()), int((~truth).sum())
    hits, fa = int((alarm & truth).sum()), int((alarm & ~truth).sum())
    return {"collisions": nc, "safe": ns, "alarmed_collisions": hits, "missed": nc - hits, "false_alarms": fa,
            "recall": hits / nc if nc else None, "false_alarm_rate": fa / ns if ns else None}


def alarm_at(scores: ScoreSet, method: str, question: str, theta: float) -> np.ndarray:
    """The method's alarms at its operating point: figure >= theta (NaN alarms)."""
    return ~(scores.probability[method][question] < theta)


def operating_point_rows(scores: ScoreSet, method: str, theta: float, folds: bool = False) -> list[dict]:
    """Recall and false-alarm rate at ``theta`` per question x horizon, pooled (and per fold if ``folds``)."""
    rows = []
    fold_ids = [None] + (sorted(int(f) for f in np.unique(scores.fold)) if folds else [])
    for question in QUESTIONS:
        alarm = alarm_at(scores, method, question, theta)
        unknown = ~np.isfinite(scores.probability[method][question])
        for j, horizon in enumerate(scores.horizons):
            for fold in fold_ids:
                sel = scores.horizon_index == j
                if fold is not None:
                    sel &= scores.fold == fold
                r = rates(alarm[sel], scores.truth[question][sel])
                rows.append(dict({"method": method, "question": question, "horizon_s": horizon,
                                  "fold": "all" if fold is None else fold, "theta": theta,
                                  "unknown": int(unknown[sel].sum())}, **r))
    return rows


def _curve(values: np.ndarray, truth: np.ndarray, params: np.ndarray, alarm_if_ge: bool) -> tuple:
    """Recall and false-alarm rate at each parameter: alarm where value >= p (or <= p); NaN always alarms."""
    nan = ~np.isfinite(values)
    nc, ns = max(int(truth.sum()), 1), max(int((~truth).sum()), 1)
    out = []
    for cls, total in ((truth, nc), (~truth, ns)):
        v = np.sort(values[cls & ~nan])
        if alarm_if_ge:
            count = len(v) - np.searchsorted(v, params, side="left")
        else:
            count = np.searchsorted(v, params, side="right")
        out.append((count + int((cls & nan).sum())) / total)
    return out[0], out[1]


def soc_rows(scores: ScoreSet, method: str, kind: str, placement: str, question: str = "at_horizon",
             conformal_margin=None, extra_params=()) -> list[dict]:
    """Kuchar's system operating characteristic: recall vs false-alarm rate over the method's parameter.

    ``kind`` probability: theta over the data's distinct figures (at most about
    200, by quantile) and ``extra_params``; margin: the margin over
    :data:`MARGIN_GRID` and the clearances' quantiles; conformal: alpha over
    :data:`CONFORMAL_ALPHAS`, with ``conformal_margin(fold, alpha)`` giving
    ``(at, within)`` margins per horizon step (refitted on the other folds).
    """
    truth = scores.truth[question]
    rows = []
    for j, horizon in enumerate(scores.horizons):
        sel = scores.horizon_index == j
        t = truth[sel]
        if kind == PROBABILITY:
            v = scores.probability[method][question][sel]
            params = _params(v, (0.0, 1.0, math.inf) + tuple(extra_params))     # inf: never alarm
            recall, far = _curve(v, t, params, True)
            name = "theta"
        elif kind == MARGIN:
            v = scores.clearance[method][question][sel]
            params = _params(v, (-math.inf,) + MARGIN_GRID + tuple(extra_params))   # -inf: never alarm
            recall, far = _curve(v, t, params, False)
            name = "margin_m"
        elif kind == CONFORMAL:
            v = scores.clearance[method][question][sel]
            folds = scores.fold[sel]
            params = np.array(CONFORMAL_ALPHAS)
            recall, far = np.empty(len(params)), np.empty(len(params))
            for a, alpha in enumerate(params):
                margin = np.full(len(v), np.nan)
                for f in np.unique(folds):
                    m_at, m_within = conformal_margin(int(f), float(alpha))
                    m = (m_at if question == "at_horizon" else m_within)[_steps_of(scores, j)]
                    margin[folds == f] = m
                alarm = ~(v > margin)
                r = rates(alarm, t)
                recall[a], far[a] = r["recall"] or 0.0, r["false_alarm_rate"] or 0.0
            name = "alpha"
        else:
            raise ValueError(f"unknown kind {kind!r}")
        for p, rc, fa in zip(params, recall, far):
            rows.append({"method": method, "placement": placement, "question": question, "horizon_s": horizon,
                         "parameter_name": name, "parameter": float(p), "recall": float(rc),
                         "false_alarm_rate": float(fa)})
    return rows


def _steps_of(scores: ScoreSet, j: int) -> int:
    return int(scores.horizon_steps[j])


def _params(values: np.ndarray, fixed) -> np.ndarray:
    v = values[np.isfinite(values)]
    distinct = np.unique(v)
    if len(distinct) > 200:
        distinct = np.unique(np.quantile(v, np.linspace(0, 1, 201)))
    return np.unique(np.concatenate([distinct, np.asarray(fixed, dtype=float)]))


# ------------------------------------------------------------------ encounters
@dataclass
class Encounters:
    """Obstacles fixed in the world, watched tick by tick before the vehicle arrives (or passes).

    Attributes
    ----------
    reached : numpy.ndarray
        ``(E,)`` bool: the true path enters the obstacle (a collision or
        within-horizon conflict); False: never reached (a nuisance candidate).
    arrival : numpy.ndarray
        ``(E,)`` time (s) of the first true position inside (reached), or of the
        closest approach (not reached).
    tick_times : numpy.ndarray
        ``(E, W)`` times of the window's ticks (before arrival), NaN padding.
    track, fold : numpy.ndarray
        ``(E,)`` flight and fold of each encounter.
    kind : numpy.ndarray
        ``(E,)`` str: on_path / beside_<d>m.
    alarms : dict
        method -> ``(E, W)`` bool, alarm at each window tick (padding False).
    """

    reached: np.ndarray
    arrival: np.ndarray
    tick_times: np.ndarray
    track: np.ndarray
    fold: np.ndarray
    kind: np.ndarray
    alarms: dict[str, np.ndarray] = field(default_factory=dict)
    horizons: tuple[float, ...] = ()
    alarms_per_horizon: dict[str, np.ndarray] = field(default_factory=dict)    # method -> (E, W, H)


def encounter_metrics(alarms: np.ndarray, tick_times: np.ndarray, arrival: np.ndarray, reached: np.ndarray,
                      late_s: float = 2.0) -> dict:
    """DO-365 / F3442 style alerting figures of one method over a set of encounters.

    Warning time = arrival - first alarmed tick (over reached encounters that
    were alarmed at all); missed = reached and never alarmed before arrival;
    late = alarmed but with warning time < ``late_s``; flicker = on -> off
    switches after the first alarm, per reached encounter; nuisance = never
    reached but alarmed at some tick.
    """
    alarms = np.asarray(alarms, dtype=bool)
    reached = np.asarray(reached, dtype=bool)
    valid = np.isfinite(tick_times)
    alarms = alarms & valid
    any_alarm = alarms.any(axis=1)
    first = np.where(any_alarm, np.argmax(alarms, axis=1), 0)
    t_first = np.take_along_axis(np.where(valid, tick_times, np.nan), first[:, None], axis=1)[:, 0]
    warning = np.where(any_alarm, arrival - t_first, np.nan)
    switches_off = (alarms[:, :-1] & ~alarms[:, 1:] & valid[:, 1:]).sum(axis=1) if alarms.shape[1] > 1 else \
        np.zeros(len(alarms), dtype=int)
    r = reached
    warned = r & any_alarm
    w = warning[warned]
    n_r, n_nr = int(r.sum()), int((~r).sum())
    return {"encounters": n_r, "missed": int((r & ~any_alarm).sum()),
            "late": int((warned & (warning < late_s)).sum()),
            "warning_time_median_s": float(np.median(w)) if len(w) else None,
            "warning_time_p5_s": float(np.percentile(w, 5)) if len(w) else None,
            "flicker_per_encounter": float(switches_off[r].mean()) if n_r else None,
            "never_reached": n_nr, "nuisance": int((~r & any_alarm).sum()),
            "nuisance_rate": float((~r & any_alarm).sum() / n_nr) if n_nr else None}


def encounter_rows(enc: Encounters, methods, folds: bool = False, late_s: float = 2.0) -> list[dict]:
    """:func:`encounter_metrics` per method and encounter kind, pooled (and per fold if ``folds``)."""
    rows = []
    kinds = ["all"] + sorted(set(enc.kind.tolist()))
    fold_ids = [None] + (sorted(int(f) for f in np.unique(enc.fold)) if folds else [])
    for method in methods:
        series = [("any", enc.alarms[method])]
        if method in enc.alarms_per_horizon:
            series += [(f"{h:g}", enc.alarms_per_horizon[method][:, :, j]) for j, h in enumerate(enc.horizons)]
        for horizon, alarms in series:
            for kind in kinds:
                for fold in fold_ids:
                    sel = np.ones(len(enc.reached), dtype=bool) if kind == "all" else enc.kind == kind
                    if fold is not None:
                        sel &= enc.fold == fold
                    m = encounter_metrics(alarms[sel], enc.tick_times[sel], enc.arrival[sel], enc.reached[sel],
                                          late_s)
                    rows.append(dict({"method": method, "horizon_s": horizon, "obstacle": kind,
                                      "fold": "all" if fold is None else fold}, **m))
    return rows

"""Choosing a graded table's steady levels from the training flights only (``premonitor calibrate --levels auto``).

A graded table (docs/forward-model.md, "Graded bound over nested steady levels") needs a level set
``c_1 < ... < c_L``.  Choosing it on the flights that are then scored fits the choice to the score, so
:func:`choose_levels` receives the *training* flights only and splits them again by flight (the inner
folds of ``calibrate --folds``): for every inner fold, every level of a small fixed pool is fitted on the
other inner folds, and the candidates (every ascending ``count``-subset of the pool) are scored on the
inner held-out flights' windows by a stated criterion:

**Criterion.**  The mean, over the protocol's horizons (2, 4, 6 s), of the partial area under a *surrogate*
operating curve (recall against false-alarm rate, thresholds swept) for false-alarm rates up to
:data:`FALSE_ALARM_CAP`, normalised by the cap (1 = perfect ranking).  A candidate is refused when the
inner held-out windows refute one of its manoeuvre probabilities (the Wilson lower bound of the held-out
fraction of windows leaving level ``j`` above the stated ``q_j``); if every candidate is refused, all
are kept (and the output says so).  Ties go to the first candidate in the pool's order.

**Operating-point constraint.**  The monitor alarms at a threshold ``theta`` (:data:`DEFAULT_THRESHOLD`, the
paper's 0.95), and issue 10 asks for at most :data:`DEFAULT_MISS_TARGET` (2 %) missed collisions there at
every horizon.  The area rewards the curve, not that point: with an innermost level at 0.3 (``q_1`` about
0.7) the bound reaches 0.95 only where the 0.3 level's set meets the obstacle.  So the candidate's surrogate
missed-collision rate at ``theta`` (COLLISION obstacles whose bound is below ``theta``) is computed at each
horizon, and among the admissible candidates whose worst horizon is at most the target the area decides; if
none meets it, the candidate with the smallest worst-horizon missed rate is taken (ties: the larger area),
and :attr:`LevelChoice.constraint_met` says so.  Besides the ascending ``count``-subsets, each single pool
level (a one-level table: one steady level plus the manoeuvre piece, the plain ``--coverage`` table) is a
candidate, so that the constraint can fall back to a plain table when no graded one meets it.

**Surrogate (no table is built, no filter is run).**  Each inner held-out window is a prediction at
``t0`` with all posterior weight on its grid point.  A level's set after step ``n`` is a box in the frame
of the constant-turn path (along, lateral): lateral ``h sum_{m <= n} (v_0 + a_m) sin(psi)`` over the level's
heading interval ``[lo_m, hi_m]`` at step ``m`` (extremes, clipped at +-pi/2), along from
``-E_n - h sum (v_0 + a_m)(1 - min cos psi)`` to ``E_n`` (``a_m`` the speed band, ``E_n`` the distance band).
The window's true offset is ``h sum (v_m cos psi_m - v_0)``, ``h sum v_m sin psi_m`` with ``psi_m`` its
heading turned beyond the constant turn.  Obstacles as in the paper protocol (``evaluation.protocol``):
a 5 m square centred on the true position (COLLISION) and at 10-200 m perpendicular to the true heading
on both sides (SAFE).  The bound is ``sum_j w_j [piece j meets O] + q_L`` with the graded piece weights
``w_j``, piece ``j`` the union of levels ``1..j`` (nested, as ``table.build.join_levels`` makes them),
the manoeuvre piece taken to meet every obstacle (its weight ``q_L`` counts everywhere).

With ``per_step`` (``calibrate --levels auto --per-step-q``) each horizon's bound weights the pieces by the
levels' per-step probabilities at that step (the inner fits' :attr:`~premonitor.models.calibration.Fit.probability_by_step`),
as a table with ``manoeuvre_probability_by_step`` does; the refusal test still reads the whole window's ``q_j``.

What the surrogate leaves out, so its figures are not the monitor's: the filter's posterior spread over
grid points, the reach sets' true shape (Taylor models, turn-rate bands inside the heading band), the
measurement noise and the speed cells.  It ranks level sets by how well their nested bands separate where
the vehicle went from positions 10-200 m beside it; it is cheap (fits only: about a second per pool level
on ten ALFA flights).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from premonitor.models.calibration import FlightSteps, _windows, fit, folds_of, wilson_bounds
from premonitor.models.fixedwing import FixedWingParameters

DEFAULT_POOL = (0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.99)
"""Candidate coverages (fixed before any scored run); every ascending ``count``-subset is a candidate."""

DEFAULT_COUNT = 3
"""Levels per candidate: three steady levels plus the manoeuvre piece (the product's table size)."""

PROTOCOL_HORIZONS = (2.0, 4.0, 6.0)
PROTOCOL_DISTANCES = (0.0, 10.0, 20.0, 50.0, 70.0, 100.0, 200.0)
OBSTACLE_SIDE = 5.0
DEFAULT_THRESHOLD = 0.95
"""The monitor's alarm threshold at which the surrogate missed-collision rate is constrained (the paper's)."""

DEFAULT_MISS_TARGET = 0.02
"""Largest surrogate missed-collision rate at :data:`DEFAULT_THRESHOLD`, at every horizon (issue 10's target)."""

FALSE_ALARM_CAP = 0.5
"""Partial area under the surrogate operating curve up to this false-alarm rate (the paper's false-alarm
figures are 34-58 %; the graded bound's gains were below 40 %)."""


@dataclass(frozen=True)
class CandidateScore:
    """One candidate level set on the inner held-out flights."""

    levels: tuple[float, ...]
    score: float                           # mean normalised partial AUC over horizons
    per_horizon: tuple[float, ...]
    probabilities: tuple[float, ...]       # q_j (mean over inner folds, after q_j := max(q_j, ..., q_L))
    held_out_left: tuple[float, ...]       # inner held-out fraction of windows leaving each level
    refuted: tuple[float, ...]             # levels whose q_j the held-out windows refute
    recall_at_threshold: float             # surrogate recall / false-alarm rate at the threshold (pooled horizons)
    false_alarm_at_threshold: float
    missed: tuple[float, ...] = ()         # surrogate missed-collision rate at the threshold, per horizon

    @property
    def worst_missed(self) -> float:
        """The largest per-horizon surrogate missed-collision rate at the threshold."""
        return max(self.missed) if self.missed else math.nan


@dataclass(frozen=True)
class LevelChoice:
    levels: tuple[float, ...]
    candidates: tuple[CandidateScore, ...]
    folds: int
    windows: int
    all_refuted: bool
    blocks: bool = False                   # one flight, split into time blocks
    constraint_met: bool = True            # some admissible candidate's worst missed rate is within the target
    threshold: float = DEFAULT_THRESHOLD
    miss_target: float = DEFAULT_MISS_TARGET


def partial_auc(positive: np.ndarray, negative: np.ndarray, cap: float = FALSE_ALARM_CAP) -> float:
    """Area under the operating curve (recall against false-alarm rate, an alarm when a score is at least the
    threshold, thresholds swept; ties joined linearly) for false-alarm rates in ``[0, cap]``, divided by ``cap``."""
    positive = np.round(np.asarray(positive, dtype=float), 12)
    negative = np.round(np.asarray(negative, dtype=float), 12)
    if positive.size == 0 or negative.size == 0:
        return math.nan
    thresholds = np.unique(np.concatenate([positive, negative]))[::-1]
    tpr = np.concatenate([[0.0], [(positive >= t).mean() for t in thresholds]])
    fpr = np.concatenate([[0.0], [(negative >= t).mean() for t in thresholds]])
    # the curve up to the first point at or beyond cap, cut at cap by linear interpolation
    k = int(np.searchsorted(fpr, cap, side="left"))
    f, t = list(fpr[:k]), list(tpr[:k])
    if k < fpr.size:
        f0, t0, f1, t1 = fpr[k - 1], tpr[k - 1], fpr[k], tpr[k]
        f.append(cap)
        t.append(t0 + (t1 - t0) * (cap - f0) / (f1 - f0) if f1 > f0 else t0)
    else:
        f.append(cap)
        t.append(tpr[-1])
    f, t = np.asarray(f), np.asarray(t)
    return float(np.sum(np.diff(f) * (t[1:] + t[:-1]) / 2) / cap)


def true_offsets(windows, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(W, N)`` along and lateral offsets (m) of each window's true path from its constant-turn path."""
    psi = windows.heading
    v = windows.ground_speed
    along = h * np.cumsum(v * np.cos(psi) - windows.initial_speed[:, None], axis=1)
    lateral = h * np.cumsum(v * np.sin(psi), axis=1)
    return along, lateral


def surrogate_boxes(windows, params: FixedWingParameters, h: float) -> tuple[np.ndarray, ...]:
    """``(W, N)`` arrays ``along_lo, along_hi, lateral_lo, lateral_hi``: the level's surrogate set per step
    (module docstring)."""
    steps = windows.heading.shape[1]
    v0 = windows.initial_speed
    a = np.array([params.speed_deviation(m) for m in range(1, steps + 1)])
    e = np.array([params.distance_deviation(m, h) for m in range(1, steps + 1)])
    lo = np.stack([params.heading_interval(m, h, windows.grid_point)[0] for m in range(1, steps + 1)], axis=1)
    hi = np.stack([params.heading_interval(m, h, windows.grid_point)[1] for m in range(1, steps + 1)], axis=1)
    half = math.pi / 2
    s_hi = np.where(hi >= half, 1.0, np.sin(np.minimum(hi, half)))
    s_lo = np.where(lo <= -half, -1.0, np.sin(np.maximum(lo, -half)))
    c_min = np.where((hi >= math.pi) | (lo <= -math.pi), -1.0,
                     np.minimum(np.cos(np.clip(lo, -math.pi, math.pi)), np.cos(np.clip(hi, -math.pi, math.pi))))
    vmax = v0[:, None] + a[None, :]
    lat_lo = h * np.cumsum(vmax * s_lo, axis=1)
    lat_hi = h * np.cumsum(vmax * s_hi, axis=1)
    along_lo = -np.minimum(e, 1e12)[None, :] - h * np.cumsum(vmax * (1.0 - c_min), axis=1)
    along_hi = np.broadcast_to(np.minimum(e, 1e12)[None, :], lat_lo.shape)
    if params.lateral_band > 0:     # the level's lateral band clips the box across the path, as the table does
        band = np.array([params.lateral_deviation(m, h) for m in range(1, steps + 1)])[None, :]
        if params.lateral_band_relative:
            band = band * v0[:, None]
        lat_lo, lat_hi = np.maximum(lat_lo, -band), np.minimum(lat_hi, band)
    return along_lo, along_hi, lat_lo, lat_hi


def obstacle_hits(windows, params: FixedWingParameters, h: float, horizon_steps: list[int],
                  distances=PROTOCOL_DISTANCES, side: float = OBSTACLE_SIDE) -> tuple[np.ndarray, np.ndarray]:
    """Whether the level's surrogate set meets each protocol obstacle: ``(S, W)`` for the COLLISION obstacle
    (distance 0) and ``(S, W * 2 * D')`` for the SAFE ones (``D'`` distances > 0, both sides), ``S`` horizons."""
    along, lateral = true_offsets(windows, h)
    boxes = surrogate_boxes(windows, params, h)
    r = side / 2
    far = np.asarray([d for d in distances if d > 0], dtype=float)
    pos, neg = [], []
    for n in horizon_steps:
        j = n - 1
        a_lo, a_hi, l_lo, l_hi = (b[:, j][:, None] for b in boxes)
        psi = windows.heading[:, j][:, None]
        offsets = np.concatenate([far, -far])[None, :]                     # (1, 2 D')
        cx = along[:, j][:, None] + offsets * -np.sin(psi)
        cy = lateral[:, j][:, None] + offsets * np.cos(psi)
        meets = lambda x, y: (x + r >= a_lo) & (x - r <= a_hi) & (y + r >= l_lo) & (y - r <= l_hi)  # noqa: E731
        pos.append(meets(along[:, j][:, None], lateral[:, j][:, None])[:, 0])
        neg.append(meets(cx, cy).reshape(-1))
    return np.stack(pos), np.stack(neg)


def graded_bounds(probabilities, positive_hits, negative_hits) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The surrogate graded bound ``sum_j w_j [piece j meets O] + q_L`` of every obstacle.

    ``probabilities`` are the levels' ``q_j`` (innermost first; made non-increasing, ``q_j := max(q_j..q_L)``),
    ``positive_hits`` / ``negative_hits`` each level's :func:`obstacle_hits`; piece ``j`` is the union of levels
    ``1..j``.  Returns ``(q, positive bound, negative bound)``.
    """
    q = np.asarray(probabilities, dtype=float)
    q = np.array([q[j:].max() for j in range(q.size)])
    weights = np.concatenate([[1.0 - q[0]], q[:-1] - q[1:]])
    pos_any = np.zeros_like(positive_hits[0])
    neg_any = np.zeros_like(negative_hits[0])
    pos_bound = np.full(pos_any.shape, q[-1])
    neg_bound = np.full(neg_any.shape, q[-1])
    for w, pos, neg in zip(weights, positive_hits, negative_hits):
        pos_any = pos_any | pos                   # piece j = union of levels 1..j (nested)
        neg_any = neg_any | neg
        pos_bound = pos_bound + w * pos_any
        neg_bound = neg_bound + w * neg_any
    return q, pos_bound, neg_bound


def split_flight(steps: FlightSteps, blocks: int) -> list[FlightSteps]:
    """``blocks`` contiguous time blocks of one flight, each a :class:`FlightSteps` of its own (windows that
    would cross a block edge are lost)."""
    n = steps.speed.size
    edges = np.linspace(0, n, blocks + 1).round().astype(int)
    return [FlightSteps(f"{steps.name}[{a}:{b}]", steps.turn_rate[a:max(b - 1, a)], steps.speed[a:b],
                        steps.bank[a:max(b - 1, a)], steps.roll_rate[a:max(b - 2, a)],
                        steps.velocity_change[a:max(b - 1, a)], steps.h)
            for a, b in zip(edges[:-1], edges[1:])]


def refuted_levels(levels, left, windows: int, stated) -> tuple[float, ...]:
    """The levels whose stated probability of leaving (``stated``) the held-out count refutes: ``left`` of
    ``windows`` held-out windows left the level, and the Wilson 95 % lower bound of that rate is above it."""
    return tuple(c for c, k, q in zip(levels, left, stated) if wilson_bounds(int(k), int(windows))[0] > q)


def choose_levels(flights: list[FlightSteps], grid: np.ndarray, horizon: int, limits: FixedWingParameters,
                  pool: tuple[float, ...] = DEFAULT_POOL, count: int = DEFAULT_COUNT, folds: int = 5,
                  cap: float = FALSE_ALARM_CAP, threshold: float = DEFAULT_THRESHOLD,
                  miss_target: float = DEFAULT_MISS_TARGET, singles: bool = True, per_step: bool = False,
                  lateral: bool | str = False) -> LevelChoice:
    """The level set (``count`` of ``pool``) with the best surrogate criterion on inner held-out flights.

    Only ``flights`` (the training flights) are read; they are dealt round-robin into ``folds`` inner folds
    (:func:`~premonitor.models.calibration.folds_of`); a single flight is cut into ``folds`` contiguous time
    blocks (:func:`split_flight`) that stand in for flights.  See the module docstring for the criterion.
    ``per_step``: each horizon's surrogate bound weights the pieces by the levels' per-step probabilities at that
    step (:attr:`~premonitor.models.calibration.Fit.probability_by_step`), as a table with
    ``manoeuvre_probability_by_step`` does.
    """
    pool = tuple(sorted(float(c) for c in pool))
    if count < 1 or count > len(pool):
        raise ValueError(f"need 1 <= count <= {len(pool)} pool coverages, got {count}")
    if len(set(pool)) != len(pool) or not all(0.0 < c < 1.0 for c in pool):
        raise ValueError("pool coverages must be distinct and in (0, 1)")
    if not 0.0 < threshold <= 1.0 or not miss_target >= 0.0:
        raise ValueError("need a threshold in (0, 1] and a miss target >= 0")
    blocks = len(flights) == 1 and folds >= 2
    if blocks:
        # one training flight: its contiguous time blocks stand in for flights (stated in the output)
        flights = split_flight(flights[0], folds)
    inner = folds_of(len(flights), folds)
    if len(inner) < 2:
        raise ValueError("choosing levels needs at least two inner folds (--folds >= 2)")
    h = flights[0].h
    horizon_steps = [round(t / h) for t in PROTOCOL_HORIZONS if 1 <= round(t / h) <= horizon]
    if not horizon_steps:
        horizon_steps = [horizon]
    per_fold = []     # per inner fold: windows count, {level: (q, left count, pos hits, neg hits)}
    total = 0
    for test in inner:
        train = [flights[i] for i in range(len(flights)) if i not in test]
        win = _windows([flights[i] for i in test], grid, horizon)
        total += win.count
        if win.count == 0:
            continue
        entry = {}
        for c in pool:
            fitted = fit(train, grid, horizon, c, limits, lateral=lateral)
            params = fitted.parameters
            left = int(np.sum(~win.steady(params, h)[:, -1]))
            q_at = ([fitted.probability_by_step[n - 1] for n in horizon_steps] if per_step
                    else [params.manoeuvre_probability] * len(horizon_steps))
            entry[c] = (params.manoeuvre_probability, left, *obstacle_hits(win, params, h, horizon_steps), q_at)
        per_fold.append((win.count, entry))
    if not per_fold:
        raise ValueError("no prediction windows in the inner held-out flights")
    scores = []
    candidates = list(itertools.combinations(pool, count))
    if singles and count > 1:
        candidates += [(c,) for c in pool]
    for levels in candidates:
        size = len(levels)
        pos_rows, neg_rows = [[] for _ in horizon_steps], [[] for _ in horizon_steps]
        q_sum = np.zeros(size)
        left = np.zeros(size)
        n_sum = 0
        for n_win, entry in per_fold:
            q, pos_bound, neg_bound = graded_bounds([entry[c][0] for c in levels], [entry[c][2] for c in levels],
                                                    [entry[c][3] for c in levels])
            for s in range(len(horizon_steps)):
                if per_step:      # the horizon's own probabilities (q_j(n) := max_{i >= j} q_i(n) inside)
                    _, pos_s, neg_s = graded_bounds([entry[c][4][s] for c in levels],
                                                    [entry[c][2][s:s + 1] for c in levels],
                                                    [entry[c][3][s:s + 1] for c in levels])
                    pos_rows[s].append(pos_s[0])
                    neg_rows[s].append(neg_s[0])
                    continue
                pos_rows[s].append(pos_bound[s])
                neg_rows[s].append(neg_bound[s])
            q_sum += n_win * q
            left += np.array([entry[c][1] for c in levels])
            n_sum += n_win
        per_h = tuple(partial_auc(np.concatenate(p), np.concatenate(ng), cap) for p, ng in zip(pos_rows, neg_rows))
        stated = q_sum / n_sum
        refuted = refuted_levels(levels, left, n_sum, stated)
        all_pos = np.concatenate([np.concatenate(p) for p in pos_rows])
        all_neg = np.concatenate([np.concatenate(ng) for ng in neg_rows])
        # a COLLISION obstacle is missed when its bound is below the threshold (the alarm is bound >= threshold)
        missed = tuple(float(np.mean(np.round(np.concatenate(p), 12) < threshold)) for p in pos_rows)
        scores.append(CandidateScore(tuple(levels), float(np.mean(per_h)), per_h, tuple(float(v) for v in stated),
                                     tuple(float(k / n_sum) for k in left), refuted,
                                     float(np.mean(np.round(all_pos, 12) >= threshold)),
                                     float(np.mean(np.round(all_neg, 12) >= threshold)), missed))
    admissible = [s for s in scores if not s.refuted]
    all_refuted = not admissible
    kept = admissible or scores
    feasible = [s for s in kept if round(s.worst_missed, 9) <= miss_target]
    if feasible:
        best = max(feasible, key=lambda s: round(s.score, 9))        # max keeps the first of equals
    else:   # no candidate meets the target: the smallest worst-horizon missed rate, then the larger area
        best = min(kept, key=lambda s: (round(s.worst_missed, 9), -round(s.score, 9)))
    return LevelChoice(best.levels, tuple(scores), len(inner), total, all_refuted, blocks, bool(feasible),
                       float(threshold), float(miss_target))

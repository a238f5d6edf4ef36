"""Alert levels per obstacle: what a ground station shows, without flicker.

The monitor's bounds answer "how much posterior weight meets obstacle o within
horizon T".  An alert condenses them, per obstacle, into one of four levels in
the spirit of DAIDALUS's bands (``none < preventive < corrective < warning``):

* **raw level**: the shortest alert horizon whose bound reaches the threshold
  theta sets it (default 6 s -> preventive, 4 s -> corrective, 2 s -> warning).
  With the within-horizon question (the default) the bound grows with the
  horizon, so a 2 s crossing implies the 4 s and 6 s ones;
* **time to violation**: the earliest step ``n`` whose within-horizon bound at
  step ``n`` reaches theta, as ``n * h`` seconds (NaN when none does within the
  longest horizon predicted);
* **persistence**: a level is *confirmed* when at least ``M`` of the last ``N``
  ticks with a prediction had a raw level at least that high (default 2 of 3);
* **escalation**: while an alert stands, a higher raw level is confirmed at once
  (``escalate``, default on), so persistence delays only alerts out of a quiet
  sky;
* **hold**: the reported level stays at a confirmed level for ``hold_s`` seconds
  after its last confirmation before it is lowered (default 2 s); raising is
  immediate once confirmed.

Ticks without a prediction (``SKIPPED``, ``UNKNOWN``) never lower a level: they do
not enter the M-of-N window, the reported level stays, and its hold restarts
(nothing new is known, so it cannot become safer).

Everything here is written for a batch: ``V`` vehicles by ``O`` obstacles, with
the per-step bounds as ``(V, N, O)`` arrays.  :class:`~premonitor.monitor.Monitor`
uses it with ``V = 1``.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numba import njit


class AlertLevel(enum.IntEnum):
    """Alert level of one obstacle, ordered by urgency."""

    NONE = 0
    PREVENTIVE = 1
    CORRECTIVE = 2
    WARNING = 3

    @property
    def label(self) -> str:
        """Lower-case name as written in the per-tick output."""
        return self.name.lower()


#: level names indexed by level value
LEVEL_NAMES: tuple[str, ...] = tuple(level.label for level in AlertLevel)


@dataclass(frozen=True)
class AlertConfig:
    """How bounds become alert levels (see the module docstring).

    Attributes
    ----------
    horizons : tuple of float or None
        Alert horizons in seconds, longest first: ``(preventive, corrective,
        warning)``.  Fewer than three give the most urgent levels only, e.g.
        ``(4.0, 2.0)`` is corrective at 4 s and warning at 2 s.  Each must be a
        whole number of predictor steps, no longer than the monitor's longest
        horizon.  None (the default) takes the monitor's three shortest
        horizons (2, 4, 6 s by default: warning, corrective, preventive).
    question : str
        ``"within"`` (default: any step up to the horizon) or ``"at"`` (the
        position at the horizon) selects the bound that sets the raw level.
        The time to violation always uses the within-horizon bound per step.
    raise_m, raise_n : int
        Persistence: a level is confirmed when ``raise_m`` of the last
        ``raise_n`` predicted ticks reach it (default 2 of 3; 1 of 1 is none).
    hold_s : float
        Seconds a confirmed level is kept after its last confirmation before
        it is lowered (default 2; 0 lowers at once).
    escalate : bool
        While an alert stands (reported level above ``none``), a higher raw
        level is shown at once, without waiting for ``raise_m`` ticks:
        persistence then filters alerts out of a quiet sky, not escalations of
        one already shown (default True).
    """

    horizons: tuple[float, ...] | None = None
    question: str = "within"
    raise_m: int = 2
    raise_n: int = 3
    hold_s: float = 2.0
    escalate: bool = True

    def __post_init__(self) -> None:
        if self.horizons is not None:
            h = tuple(float(v) for v in self.horizons)
            object.__setattr__(self, "horizons", h)
            self._check_horizons(h)
        if self.question not in ("within", "at"):
            raise ValueError(f"alert question must be 'within' or 'at', got {self.question!r}")
        if not (isinstance(self.raise_m, int) and isinstance(self.raise_n, int) and 1 <= self.raise_m <= self.raise_n):
            raise ValueError(f"alert persistence needs 1 <= M <= N, got {self.raise_m} of {self.raise_n}")
        if not (math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise ValueError(f"alert hold must be finite and >= 0 s, got {self.hold_s}")

    @staticmethod
    def _check_horizons(h: tuple[float, ...]) -> None:
        if not 1 <= len(h) <= 3 or not all(math.isfinite(v) and v > 0 for v in h):
            raise ValueError("alert horizons: one to three positive, finite seconds")
        if any(a <= b for a, b in zip(h, h[1:])):
            raise ValueError(f"alert horizons must be strictly decreasing (preventive, corrective, warning), got {h}")

    def resolved(self, monitor_horizons: tuple[float, ...]) -> tuple[float, ...]:
        """The alert horizons for a monitor with ``monitor_horizons`` (ValueError if one is longer)."""
        if self.horizons is None:
            return tuple(sorted(set(float(v) for v in monitor_horizons))[:3])[::-1]
        longest = max(monitor_horizons)
        if max(self.horizons) > longest + 1e-9:
            raise ValueError(f"alert horizon {max(self.horizons):g} s is longer than the monitor's longest "
                             f"horizon {longest:g} s")
        return self.horizons

    def levels(self, monitor_horizons: tuple[float, ...]) -> tuple[AlertLevel, ...]:
        """The level each alert horizon raises, in the order of :meth:`resolved`."""
        n = len(self.resolved(monitor_horizons))
        return tuple(AlertLevel(3 - n + 1 + i) for i in range(n))

    def steps(self, monitor_horizons: tuple[float, ...], h: float) -> np.ndarray:
        """Step number (1-based) of each level ``1..3``; 0 for a level without a horizon."""
        out = np.zeros(3, dtype=np.int64)
        for level, horizon in zip(self.levels(monitor_horizons), self.resolved(monitor_horizons)):
            n = round(horizon / h)
            if n < 1 or abs(n * h - horizon) > 1e-9 * max(1.0, horizon):
                raise ValueError(f"alert horizon {horizon} s is not a whole number of {h} s steps")
            out[level - 1] = n
        return out


def raw_levels(bound_steps: np.ndarray, level_steps: np.ndarray, threshold: float) -> np.ndarray:
    """Raw alert level per obstacle from per-step bounds.

    Parameters
    ----------
    bound_steps : numpy.ndarray
        ``(V, N, O)`` bounds at steps ``1..N`` (within- or at-horizon).
    level_steps : numpy.ndarray
        ``(3,)`` step of each level 1..3 (0: the level is not used), from
        :meth:`AlertConfig.steps`.
    threshold : float
        theta.

    Returns
    -------
    numpy.ndarray
        ``(V, O)`` int8: the highest level whose step's bound is >= theta.
        NaN bounds reach nothing (the caller masks ticks without a prediction).
    """
    bound_steps = np.ascontiguousarray(bound_steps, dtype=float)
    out = np.zeros(bound_steps.shape[:1] + bound_steps.shape[2:], dtype=np.int8)
    _raw_levels(bound_steps, np.ascontiguousarray(level_steps, dtype=np.int64), float(threshold), out)
    return out


@njit(cache=True, nogil=True)
def _raw_levels_of(bound_steps, v, level_steps, threshold, out):
    """Row ``v``'s raw level per obstacle: the last of the three level steps whose bound reaches theta."""
    for o in range(bound_steps.shape[2]):
        level = 0
        for lv in range(3):
            step = level_steps[lv]
            if step > 0 and bound_steps[v, step - 1, o] >= threshold:
                level = lv + 1
        out[v, o] = level


@njit(cache=True, nogil=True)
def _raw_levels(bound_steps, level_steps, threshold, out):
    for v in range(bound_steps.shape[0]):
        _raw_levels_of(bound_steps, v, level_steps, threshold, out)


def time_to_violation(within_steps: np.ndarray, h: float, threshold: float) -> np.ndarray:
    """Earliest ``n * h`` whose within-horizon bound at step ``n`` is >= theta.

    Parameters
    ----------
    within_steps : numpy.ndarray
        ``(V, N, O)`` within-horizon bounds at steps ``1..N``.
    h : float
        Step (s).
    threshold : float

    Returns
    -------
    numpy.ndarray
        ``(V, O)`` seconds; NaN where no step up to ``N`` reaches theta.
    """
    within_steps = np.ascontiguousarray(within_steps, dtype=float)
    out = np.empty(within_steps.shape[:1] + within_steps.shape[2:])
    _time_to_violation(within_steps, float(h), float(threshold), out)
    return out


@njit(cache=True, nogil=True)
def _time_to_violation(within_steps, h, threshold, out):
    # the steps last to first, obstacles inner (the array's order): the last write is the first step reaching theta
    for v in range(within_steps.shape[0]):
        for o in range(within_steps.shape[2]):
            out[v, o] = np.nan
        for n in range(within_steps.shape[1] - 1, -1, -1):
            for o in range(within_steps.shape[2]):
                if within_steps[v, n, o] >= threshold:
                    out[v, o] = (n + 1) * h


class AlertTracker:
    """Persistence and hold for ``V`` vehicles by ``O`` obstacles.

    Parameters
    ----------
    config : AlertConfig
    n_vehicles, n_obstacles : int
    """

    def __init__(self, config: AlertConfig, n_vehicles: int, n_obstacles: int) -> None:
        self.config = config
        shape = (n_vehicles, n_obstacles)
        self._history = np.zeros((config.raise_n,) + shape, dtype=np.int8)  # raw levels, ring buffer
        self._slot = np.zeros(n_vehicles, dtype=np.int64)                    # next ring slot per vehicle
        self._last = np.full((3,) + shape, -np.inf)                          # last time level l+1 was confirmed
        self.level = np.zeros(shape, dtype=np.int8)                          # reported level

    def reset(self, vehicles: np.ndarray | None = None) -> None:
        """Forget the history of ``vehicles`` (bool mask or indices; all when None)."""
        sel = slice(None) if vehicles is None else vehicles
        self._history[:, sel] = 0
        self._slot[sel] = 0
        self._last[:, sel] = -np.inf
        self.level[sel] = 0

    def grow(self, extra: int) -> None:
        """Add ``extra`` vehicles (fresh state) at the end."""
        n_o = self.level.shape[1]
        self._history = np.concatenate([self._history, np.zeros((self.config.raise_n, extra, n_o), np.int8)], axis=1)
        self._slot = np.concatenate([self._slot, np.zeros(extra, np.int64)])
        self._last = np.concatenate([self._last, np.full((3, extra, n_o), -np.inf)], axis=1)
        self.level = np.concatenate([self.level, np.zeros((extra, n_o), np.int8)])

    def update(self, t: np.ndarray, raw: np.ndarray, predicted: np.ndarray) -> np.ndarray:
        """Advance one tick and return the reported levels ``(V, O)`` int8.

        Parameters
        ----------
        t : numpy.ndarray
            ``(V,)`` measurement times (s).  Vehicles with a non-finite time are
            left as they are.
        raw : numpy.ndarray
            ``(V, O)`` raw levels (:func:`raw_levels`); ignored where not predicted.
        predicted : numpy.ndarray
            ``(V,)`` bool: the tick has a prediction.  Vehicles without one keep
            their level, and its hold restarts at ``t``.
        """
        t = np.ascontiguousarray(t, dtype=float)
        raw = np.ascontiguousarray(raw, dtype=np.int8)
        predicted = np.ascontiguousarray(predicted, dtype=np.bool_)
        cfg = self.config
        _advance(self._history, self._slot, self._last, self.level, t, raw, predicted, cfg.raise_m,
                 float(cfg.hold_s), cfg.escalate)
        return self.level.copy()


    def step(self, t: np.ndarray, predicted: np.ndarray, bounds: np.ndarray, level_steps: np.ndarray,
             threshold: float, within_steps: np.ndarray | None, h: float):
        """One tick of the whole alert logic in one compiled call: raw levels, time to violation, levels.

        ``bounds (V, N, O)`` and ``level_steps`` as :func:`raw_levels`; ``within_steps (V, N', O)`` per-step
        within-horizon bounds for :func:`time_to_violation` (None: not computed).  Returns
        ``(level (V, O), raw (V, O), time_to_violation (V, O) or None)``; rows not ``predicted`` have raw 0.
        """
        n_v, n_o = self.level.shape
        raw = np.zeros((n_v, n_o), dtype=np.int8)
        ttv = np.empty((n_v, n_o)) if within_steps is not None else None
        cfg = self.config
        _alert_step(np.ascontiguousarray(bounds, dtype=float), level_steps, float(threshold),
                    np.ascontiguousarray(within_steps, dtype=float) if within_steps is not None else _NO_STEPS,
                    ttv if ttv is not None else _NO_TTV, float(h), self._history, self._slot, self._last, self.level,
                    np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(predicted, dtype=np.bool_), raw,
                    cfg.raise_m, float(cfg.hold_s), cfg.escalate)
        return self.level.copy(), raw, ttv


_NO_STEPS = np.zeros((0, 0, 0))
_NO_TTV = np.zeros((0, 0))


@njit(cache=True, nogil=True)
def _alert_step(bounds, level_steps, threshold, within_steps, ttv, h, history, slot, last, level, t, predicted, raw,
                raise_m, hold, escalate):
    """:meth:`AlertTracker.step`: raw levels of predicted rows, time to violation, then :func:`_advance`."""
    for v in range(raw.shape[0]):
        if predicted[v]:
            _raw_levels_of(bounds, v, level_steps, threshold, raw)
    if ttv.shape[0] > 0:
        _time_to_violation(within_steps, h, threshold, ttv)
    _advance(history, slot, last, level, t, raw, predicted, raise_m, hold, escalate)


@njit(cache=True, nogil=True)
def _advance(history, slot, last, level, t, raw, predicted, raise_m, hold, escalate):
    """One tick of :meth:`AlertTracker.update`, in place (see the module docstring for the rules)."""
    n_window = history.shape[0]
    for v in range(level.shape[0]):
        now = t[v]
        if not np.isfinite(now):
            continue
        if predicted[v]:
            s = slot[v]
            for o in range(level.shape[1]):
                history[s, v, o] = raw[v, o]
            slot[v] = (s + 1) % n_window
        for o in range(level.shape[1]):
            shown = level[v, o]
            out = 0
            c1 = c2 = c3 = 0                       # ticks of the window at level >= 1, 2, 3 (one pass)
            if predicted[v]:
                for k in range(n_window):
                    past = history[k, v, o]
                    c1 += past >= 1
                    c2 += past >= 2
                    c3 += past >= 3
            for lv in range(1, 4):
                if predicted[v]:
                    count = c1 if lv == 1 else (c2 if lv == 2 else c3)
                    # confirmed by M of N, or an escalation of a standing alert
                    support = count >= raise_m or (escalate and shown > 0 and raw[v, o] >= lv)
                else:
                    support = shown >= lv          # no prediction: what is shown stays
                if support and now > last[lv - 1, v, o]:
                    last[lv - 1, v, o] = now
                if support or now - last[lv - 1, v, o] < hold:
                    out = lv
            level[v, o] = out


def level_names(levels: np.ndarray) -> list[str]:
    """``(O,)`` integer levels -> their names."""
    return [LEVEL_NAMES[int(v)] for v in np.asarray(levels).ravel()]

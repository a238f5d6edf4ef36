"""What the monitor reports per tick.

Status values (``TickResult.status``):

* ``OK``: the filter updated and the predictor answered.
* ``RESET``: the filter (re)started from its prior (first measurement, or after a
  gap longer than ``max_gap``); the prediction uses the prior ``p0``.
* ``MODEL_MISMATCH``: no grid point explains the measurement; the filter reset
  to ``p0`` and the prediction uses it.
* ``SKIPPED``: the measurement was not used (non-finite value, repeated or
  earlier timestamp); no prediction, the filter is unchanged.
* ``UNKNOWN``: no sound prediction could be made (for example a speed outside
  the reach table); probabilities are null and alarms are null.

A consumer must treat anything but a prediction with ``alarm == False`` as
"not known to be safe".
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np



class FixedAfterConstruction:
    """Mixin: the fields named in ``_fixed_fields`` cannot be rebound once ``__post_init__`` has run.

    A monitor compiles its obstacles, predictor, filter and configuration into arrays at
    construction (the fused tick's arguments, the alert tracker's shape).  Rebinding one of those
    fields afterwards would leave that state describing the old value: new obstacles ignored (a
    silent SAFE) or a numba shape error.  So rebinding raises :class:`AttributeError`; build a new
    monitor instead (the filter object may be shared to keep its posterior).
    """

    _fixed_fields: tuple[str, ...] = ()

    def __setattr__(self, name: str, value) -> None:
        if name in self._fixed_fields and "_constructed" in self.__dict__:
            kind = type(self).__name__
            raise AttributeError(f"{kind}.{name} is fixed at construction (its compiled state holds it); "
                                 f"build a new {kind} with the new {name} instead")
        object.__setattr__(self, name, value)

class Status(enum.Enum):
    """Per-tick status of the monitor."""

    OK = "OK"
    SKIPPED = "SKIPPED"
    RESET = "RESET"
    MODEL_MISMATCH = "MODEL_MISMATCH"
    UNKNOWN = "UNKNOWN"


def _nullable(values: np.ndarray | None, cast=float):
    if values is None:
        return None
    return [[None if (isinstance(v, float) and math.isnan(v)) else cast(v) for v in row] for row in values.tolist()]


@dataclass(frozen=True)
class TickResult:
    """One tick of the monitor.

    Attributes
    ----------
    index : int
        Measurement number (0-based, every measurement counts).
    t : float
        Measurement time (s).
    status : Status
    reason : str
        Why the status is not OK (empty otherwise).
    horizons : tuple of float
        Horizons in seconds.
    obstacles : tuple of str
        Obstacle names.
    probability : numpy.ndarray or None
        ``(H, O)`` collision-probability figure at the horizon (the paper's
        question); an upper bound for the reach predictor.
    probability_within : numpy.ndarray or None
        ``(H, O)`` figure for "any step up to the horizon".
    alarm, alarm_within : numpy.ndarray or None
        ``(H, O)`` bool, probability >= threshold.
    input_mode, input_mean : tuple of float or None
        Posterior mode and mean of the input (CT: turn rate, rad/s).
    predictor : str
        Predictor name and how it answered (``reach``, ``reach:online_fallback``, ...).
    posterior : numpy.ndarray or None
        ``(K,)`` input weights the prediction used (not written by :meth:`to_dict`).
    alert : numpy.ndarray or None
        ``(O,)`` int8 reported alert level per obstacle after persistence and
        hold (:mod:`premonitor.monitor.alerts`); kept on ticks without a prediction.
    alert_raw : numpy.ndarray or None
        ``(O,)`` int8 level of this tick alone (None without a prediction).
    time_to_violation : numpy.ndarray or None
        ``(O,)`` seconds to the earliest step whose within-horizon bound reaches
        the threshold (NaN: none within the longest horizon).
    within_steps : numpy.ndarray or None
        ``(N, O)`` within-horizon bounds at every step ``1..N`` (not written by
        :meth:`to_dict`).
    """

    index: int
    t: float
    status: Status
    reason: str
    horizons: tuple[float, ...]
    obstacles: tuple[str, ...]
    probability: np.ndarray | None
    probability_within: np.ndarray | None
    alarm: np.ndarray | None
    alarm_within: np.ndarray | None
    input_mode: tuple[float, ...] | None
    input_mean: tuple[float, ...] | None
    predictor: str
    posterior: np.ndarray | None = None
    alert: np.ndarray | None = None
    alert_raw: np.ndarray | None = None
    time_to_violation: np.ndarray | None = None
    within_steps: np.ndarray | None = None

    @property
    def any_alarm(self) -> bool:
        """True if any horizon/obstacle pair alarms (at-horizon question)."""
        return bool(self.alarm is not None and np.any(self.alarm))

    def to_dict(self) -> dict:
        """JSON-ready dictionary (NaN becomes null)."""
        return {
            "index": self.index,
            "t": self.t if math.isfinite(self.t) else None,
            "status": self.status.value,
            "reason": self.reason,
            "horizons": list(self.horizons),
            "obstacles": list(self.obstacles),
            "probability": _nullable(self.probability),
            "probability_within": _nullable(self.probability_within),
            "alarm": _nullable(self.alarm, bool),
            "alarm_within": _nullable(self.alarm_within, bool),
            "input_mode": None if self.input_mode is None else list(self.input_mode),
            "input_mean": None if self.input_mean is None else list(self.input_mean),
            "predictor": self.predictor,
            **_alert_fields(self),
        }


def _alert_fields(result: TickResult) -> dict:
    """The alert keys of :meth:`TickResult.to_dict` (absent when the monitor tracked no alerts)."""
    if result.alert is None:
        return {}
    from premonitor.monitor.alerts import level_names
    ttv = result.time_to_violation
    return {
        "alert": level_names(result.alert),
        "alert_raw": None if result.alert_raw is None else level_names(result.alert_raw),
        "time_to_violation_s": None if ttv is None else [None if math.isnan(v) else round(float(v), 6)
                                                          for v in ttv.tolist()],
    }

"""The :class:`Monitor`: measurements in, collision-probability bounds out.

Per measurement: convert ENU position/velocity to the model state, update the
grid filter (:mod:`premonitor.estimation`), then ask the predictor for every
horizon and obstacle using the posterior weights (paper Section V-B: the
posterior after the Bayes update, before the epsilon transition, which the
forward model's input drift stands for).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from premonitor.estimation.base import FilterEvent
from premonitor.estimation.grid import GridBayesFilter
from premonitor.geometry.obstacles import ObstacleSet
from premonitor.monitor.base import Status, TickResult
from premonitor.prediction.base import PredictionStatus, Predictor

_EVENT_STATUS = {
    FilterEvent.UPDATED: Status.OK,
    FilterEvent.STARTED: Status.RESET,
    FilterEvent.RESET_GAP: Status.RESET,
    FilterEvent.MODEL_MISMATCH: Status.MODEL_MISMATCH,
    FilterEvent.SKIPPED_NONFINITE: Status.SKIPPED,
    FilterEvent.SKIPPED_NOT_LATER: Status.SKIPPED,
}


@dataclass(frozen=True)
class MonitorConfig:
    """Settings of the :class:`Monitor`.

    Attributes
    ----------
    horizons : tuple of float
        Prediction horizons (s); each must be a whole number of predictor steps.
    threshold : float
        Alarm when the probability figure is >= threshold (paper: 0.95).
    sigma_position, sigma_velocity : float
        Default GPS measurement standard deviations (m, m/s) when a
        measurement carries none.
    """

    horizons: tuple[float, ...] = (2.0, 4.0, 6.0)
    threshold: float = 0.95
    sigma_position: float = 1.0
    sigma_velocity: float = 0.5

    def __post_init__(self) -> None:
        if not self.horizons or not all(math.isfinite(h) and h > 0 for h in self.horizons):
            raise ValueError("horizons must be positive and finite")
        if not 0.0 <= self.threshold <= 1.0:
            raise ValueError("threshold must be in [0, 1]")
        if not (self.sigma_position > 0 and self.sigma_velocity > 0):
            raise ValueError("measurement standard deviations must be positive")


def horizon_steps(horizons: tuple[float, ...], h: float) -> tuple[int, ...]:
    """Horizons in seconds as whole numbers of steps of ``h`` (ValueError if not whole)."""
    steps = []
    for horizon in horizons:
        n = round(horizon / h)
        if n < 1 or abs(n * h - horizon) > 1e-9 * max(1.0, horizon):
            raise ValueError(f"horizon {horizon} s is not a whole number of {h} s steps")
        steps.append(int(n))
    return tuple(steps)


@dataclass
class Monitor:
    """Predictive runtime monitor for one vehicle.

    Parameters
    ----------
    filter : GridBayesFilter
    predictor : Predictor
        Any object with ``predict(state, grid_points, weights, obstacles, horizon_steps)``.
    obstacles : ObstacleSet
    config : MonitorConfig
    """

    filter: GridBayesFilter
    predictor: Predictor
    obstacles: ObstacleSet
    config: MonitorConfig = field(default_factory=MonitorConfig)

    def __post_init__(self) -> None:
        self.steps = horizon_steps(self.config.horizons, self.predictor.h)
        self._index = 0

    def update(self, t: float, x: float, y: float, vx: float, vy: float,
               sigma_position: float | None = None, sigma_velocity: float | None = None) -> TickResult:
        """Process one ENU measurement and return the tick's result."""
        model = self.filter.model
        index, self._index = self._index, self._index + 1
        state = model.state_from_track(x, y, vx, vy)
        sp = self.config.sigma_position if sigma_position is None else sigma_position
        sv = self.config.sigma_velocity if sigma_velocity is None else sigma_velocity
        noise = model.noise_from_track(sp, sv, math.hypot(vx, vy) if math.isfinite(vx) and math.isfinite(vy) else 1.0)
        update = self.filter.update(float(t), state, noise)
        status = _EVENT_STATUS[update.event]
        base = dict(index=index, t=float(t), horizons=tuple(self.config.horizons),
                    obstacles=tuple(self.obstacles.names))
        if status is Status.SKIPPED:
            return TickResult(status=status, reason=update.reason, probability=None, probability_within=None,
                              alarm=None, alarm_within=None, input_mode=None, input_mean=None,
                              predictor=self.predictor.name, **base)
        weights = update.posterior
        points = self.filter.grid.points
        mode = tuple(float(v) for v in points[int(np.argmax(weights))])
        mean = tuple(float(v) for v in weights @ points)
        try:
            if getattr(self.predictor, "accepts_measurement_sigma", False):   # noise-aware sets
                prediction = self.predictor.predict(state, points, weights, self.obstacles, self.steps,
                                                    measurement_sigma=(sp, sv))
            else:
                prediction = self.predictor.predict(state, points, weights, self.obstacles, self.steps)
        except Exception as exc:  # a predictor failure must never read as SAFE
            return TickResult(status=Status.UNKNOWN, reason=f"predictor failed: {exc}", probability=None,
                              probability_within=None, alarm=None, alarm_within=None, input_mode=mode,
                              input_mean=mean, predictor=self.predictor.name, posterior=weights, **base)
        label = self.predictor.name if prediction.status is PredictionStatus.OK else \
            f"{self.predictor.name}:{prediction.status.value}"
        finite = np.all(np.isfinite(prediction.at_horizon)) and np.all(np.isfinite(prediction.within_horizon))
        if prediction.status is PredictionStatus.UNKNOWN or not finite:
            reason = prediction.detail or "non-finite prediction"
            return TickResult(status=Status.UNKNOWN, reason=reason, probability=None, probability_within=None,
                              alarm=None, alarm_within=None, input_mode=mode, input_mean=mean, predictor=label,
                              posterior=weights, **base)
        reason = update.reason
        if prediction.detail:
            reason = f"{reason}; {prediction.detail}" if reason else prediction.detail
        threshold = self.config.threshold
        return TickResult(status=status, reason=reason, probability=prediction.at_horizon,
                          probability_within=prediction.within_horizon,
                          alarm=prediction.at_horizon >= threshold,
                          alarm_within=prediction.within_horizon >= threshold,
                          input_mode=mode, input_mean=mean, predictor=label, posterior=weights, **base)

    def replay(self, track, progress=None) -> list[TickResult]:
        """Feed every row of ``track`` (a :class:`~premonitor.io.track.Track`) in order."""
        results = []
        rows = range(len(track))
        if progress is not None:
            rows = progress(rows)
        for i in rows:
            sp = None if track.sigma_position is None else float(track.sigma_position[i])
            sv = None if track.sigma_velocity is None else float(track.sigma_velocity[i])
            results.append(self.update(float(track.t[i]), float(track.x[i]), float(track.y[i]),
                                       float(track.vx[i]), float(track.vy[i]), sp, sv))
        return results


def summarize(results: list[TickResult]) -> dict:
    """Counts of statuses and alarms over a replay."""
    counts = {s.value: 0 for s in Status}
    alarms = np.zeros(0)
    first_alarm = None
    for r in results:
        counts[r.status.value] += 1
        if r.alarm is not None:
            a = r.alarm.any(axis=1)
            alarms = a.astype(int) if alarms.size == 0 else alarms + a
            if first_alarm is None and a.any():
                first_alarm = r.t
    horizons = results[0].horizons if results else ()
    return {
        "ticks": len(results),
        "status_counts": counts,
        "alarm_ticks_per_horizon": {f"{h:g}s": int(n) for h, n in zip(horizons, alarms)} if alarms.size else {},
        "first_alarm_t": first_alarm,
    }

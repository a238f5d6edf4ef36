"""The :class:`Monitor`: measurements in, collision-probability bounds out.

Per measurement: convert ENU position/velocity to the model state, update the
grid filter (:mod:`premonitor.estimation`), then ask the predictor for every
horizon and obstacle using the posterior weights (paper Section V-B: the
posterior after the Bayes update, before the epsilon transition, which the
forward model's input drift stands for).

One vehicle is a batch of one: the filter is a
:class:`~premonitor.estimation.grid.BatchGridFilter` of one vehicle, a batch
predictor (the reach table) is asked through ``predict_batch`` with one row
(at-horizon question at the horizon steps, within-horizon question at every
step), and the alert logic is :mod:`premonitor.monitor.alerts` over ``(1, O)``;
:class:`~premonitor.fleet.FleetMonitor` runs the same code for V vehicles.
With the plain CT filter on a reach table that composition runs as the fused tick
(:meth:`Monitor._fused_arguments`): the filter's ``update_one``, then one compiled
call of the lookup, bounds and alert kernels (:mod:`premonitor.monitor.tick`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numba.core.errors import NumbaError

from premonitor import libm
from premonitor.estimation.base import FilterEvent
from premonitor.estimation.grid import EV_UPDATED, EVENT_OF_CODE, GridBayesFilter, event_reason
from premonitor.geometry.obstacles import ObstacleSet
from premonitor.monitor.alerts import AlertConfig, AlertTracker
from premonitor.monitor.base import FixedAfterConstruction, Status, TickResult
from premonitor.monitor.tick import NOT_SETTLED, SETTLED, reach_tick
from premonitor.prediction.base import PredictionStatus, Predictor, predict_for_measurement
from premonitor.prediction.base import P_OK, P_UNKNOWN

# the alert step's predicted flag of a batch of one (the step only reads it)
_PREDICTED, _NOT_PREDICTED = np.ones(1, dtype=np.bool_), np.zeros(1, dtype=np.bool_)

_new = object.__new__


def _tick_result(index, t, status, reason, horizons, obstacles, probability, probability_within, alarm, alarm_within,
                 input_mode, input_mean, predictor, posterior, within_steps, alert=None, alert_raw=None,
                 time_to_violation=None) -> TickResult:
    """``TickResult(...)`` of a predicted tick (alert fields None unless given, then ``_with_alerts`` fills them),
    its fields set in their order without the frozen dataclass's ``__init__`` (one ``object.__setattr__`` per
    field, every tick).
    TickResult has no ``__post_init__``; ``test_monitor`` checks the record equals one built by ``__init__``."""
    result = _new(TickResult)
    result.__dict__.update(index=index, t=t, status=status, reason=reason, horizons=horizons, obstacles=obstacles,
                           probability=probability, probability_within=probability_within, alarm=alarm,
                           alarm_within=alarm_within, input_mode=input_mode, input_mean=input_mean,
                           predictor=predictor, posterior=posterior, alert=alert, alert_raw=alert_raw,
                           time_to_violation=time_to_violation, within_steps=within_steps)
    return result


@njit(cache=True, nogil=True)
def _all_finite(a, b):
    """``np.isfinite(a).all() and np.isfinite(b).all()`` in one compiled call (tiny arrays, every tick)."""
    for x in a.ravel():
        if not np.isfinite(x):
            return False
    for x in b.ravel():
        if not np.isfinite(x):
            return False
    return True

_EVENT_STATUS = {
    FilterEvent.UPDATED: Status.OK,
    FilterEvent.STARTED: Status.RESET,
    FilterEvent.RESET_GAP: Status.RESET,
    FilterEvent.MODEL_MISMATCH: Status.MODEL_MISMATCH,
    FilterEvent.SKIPPED_NONFINITE: Status.SKIPPED,
    FilterEvent.SKIPPED_NOT_LATER: Status.SKIPPED,
}
#: batch filter event code -> status (EV_IDLE, which a batch of one with a measurement never has: None)
_STATUS_OF_CODE = tuple(None if e is None else _EVENT_STATUS[e] for e in EVENT_OF_CODE)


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
    max_abs_position : float
        A measured ``|x|`` or ``|y|`` above this (m; default 1e8, beyond any
        point on Earth in a local frame) is non-physical: the tick is SKIPPED;
        so is a position standard deviation above it.
    max_speed : float
        A measured speed above this (m/s; default 1e4, beyond orbital speed)
        is non-physical: the tick is SKIPPED; so is a velocity standard
        deviation above it.
    alerts : AlertConfig
        Alert levels, persistence and hold (:mod:`premonitor.monitor.alerts`).
    """

    horizons: tuple[float, ...] = (2.0, 4.0, 6.0)
    threshold: float = 0.95
    sigma_position: float = 1.0
    sigma_velocity: float = 0.5
    max_abs_position: float = 1e8
    max_speed: float = 1e4
    alerts: AlertConfig = field(default_factory=AlertConfig)

    def __post_init__(self) -> None:
        if not self.horizons or not all(math.isfinite(h) and h > 0 for h in self.horizons):
            raise ValueError("horizons must be positive and finite")
        if not 0.0 <= self.threshold <= 1.0:
            raise ValueError("threshold must be in [0, 1]")
        if not (self.sigma_position > 0 and self.sigma_velocity > 0):
            raise ValueError("measurement standard deviations must be positive")
        if not (self.max_abs_position > 0 and self.max_speed > 0):
            raise ValueError("max_abs_position and max_speed must be positive")


def nonphysical_reason(config: MonitorConfig, what: str) -> str:
    """The reason of a tick SKIPPED for a non-physical ``"position"``, ``"velocity"`` or ``"noise"``."""
    if what == "position":
        return f"non-physical position: |x| or |y| > {config.max_abs_position:g} m"
    if what == "velocity":
        return f"non-physical velocity: speed > {config.max_speed:g} m/s"
    return (f"non-physical measurement noise: sigma_position > {config.max_abs_position:g} m or "
            f"sigma_velocity > {config.max_speed:g} m/s")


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
class Monitor(FixedAfterConstruction):
    """Predictive runtime monitor for one vehicle.

    Parameters
    ----------
    filter : GridBayesFilter
    predictor : Predictor
        Any object with ``predict(state, grid_points, weights, obstacles, horizon_steps)``.
    obstacles : ObstacleSet
    config : MonitorConfig

    Notes
    -----
    ``filter``, ``predictor``, ``obstacles`` and ``config`` are fixed once constructed (rebinding one
    raises ``AttributeError``): for new obstacles build a new monitor, e.g. ``Monitor(monitor.filter,
    monitor.predictor, obstacles, monitor.config)`` to keep the filter's posterior.
    """

    _fixed_fields = ("filter", "predictor", "obstacles", "config")

    filter: GridBayesFilter
    predictor: Predictor
    obstacles: ObstacleSet
    config: MonitorConfig = field(default_factory=MonitorConfig)

    def __post_init__(self) -> None:
        self.steps = horizon_steps(self.config.horizons, self.predictor.h)
        self._index = 0
        # the predictor answers every step 1..N (the per-step bounds give the time to violation);
        # the configured horizons are rows of that answer
        self._all_steps = tuple(range(1, max(self.steps) + 1))
        self._rows = np.asarray(self.steps) - 1
        self._alert_steps = self.config.alerts.steps(self.config.horizons, self.predictor.h)
        self._alerts = AlertTracker(self.config.alerts, 1, len(self.obstacles))
        self._no_bounds = np.zeros((1, max(self._all_steps[-1], 1), len(self.obstacles)))
        # a batch predictor (the reach table) answers this vehicle as a batch of one, asked for the at-horizon
        # question at the horizon steps (and the alert steps, when the alerts read that question) and for the
        # within-horizon question at every step (the time to violation)
        from premonitor.models.ct import CoordinatedTurn
        self._ct = type(self.filter.model) is CoordinatedTurn
        # the plain filter is asked as its batch of one (GridBayesFilter.update's record is not needed here)
        self._plain = type(self.filter) is GridBayesFilter
        self._t1 = np.empty(1)
        self._live1 = np.ones(1, dtype=np.bool_)
        self._t_alert = np.empty(1)        # the alert step's time (read by it, never kept)
        self._base = dict(horizons=tuple(self.config.horizons), obstacles=tuple(self.obstacles.names))
        grid_points = getattr(self.predictor, "grid_points", None)
        self._batch = hasattr(self.predictor, "predict_batch") and grid_points is not None and \
            np.array_equal(grid_points, self.filter.grid.points)
        at_steps = set(self.steps)
        if self.config.alerts.question == "at":
            at_steps |= set(int(n) for n in self._alert_steps if n)
        self._batch_at = tuple(sorted(at_steps))
        self._batch_rows = np.array([self._batch_at.index(n) for n in self.steps], dtype=np.int64)
        self._batch_alert = np.array([self._batch_at.index(int(n)) + 1 if n and int(n) in at_steps else 0
                                      for n in self._alert_steps], dtype=np.int64)     # used for "at" only
        self._fused = self._fused_arguments()
        self._constructed = True

    def _fused_arguments(self):
        """The fixed arguments of :func:`~premonitor.monitor.tick.reach_tick`, or None where this monitor is not
        a plain CT filter on a :class:`~premonitor.table.TablePredictor` covering its horizons with obstacles
        to test (those ticks go the batch-of-one way: ``_filter_batch``, ``_predict_batch``, ``_with_alerts``).

        The fused tick is the batch-of-one composition in one compiled call: the filter's
        :meth:`~premonitor.estimation.grid.BatchGridFilter.update_one`, then ``reach_tick`` (``_prepare``,
        ``lookup_bounds``, ``_alert_step``: the functions ``predict_batch`` and ``AlertTracker.step`` call).
        """
        from premonitor.models.ct import CoordinatedTurn
        from premonitor.table.predictor import TablePredictor
        pred = self.predictor
        if not (self._batch and self._plain and self._ct and type(pred) is TablePredictor and len(self.obstacles)
                and type(pred.forward_model.model).pose is CoordinatedTurn.pose
                and max(self._batch_at[-1], self._all_steps[-1]) <= pred.steps):
            return None
        _, k, p = pred._shape
        q = pred._q_max
        alerts = self.config.alerts
        alert_within = alerts.question == "within"
        self._st = np.empty((1, 4))                # the measured state and its standard deviations
        self._sg = np.empty((1, 4))
        self._st_row, self._sg_row = self._st[0], self._sg[0]
        self._sp1, self._sv1 = np.empty(1), np.empty(1)
        world = np.ascontiguousarray(self.obstacles.vertices, dtype=float)
        head = (*pred._table_args, *pred._grid_args, k, p, q > 0, q > 0 and pred._nested, world)
        middle = (pred.noise_k > 0 or q > 0, float(pred.noise_k), pred.position_box, pred.velocity_error,
                  pred._edges_array, float(pred.table.spec.speed_cell), pred.online_fallback,
                  float(pred.max_online_speed), pred._max_cells)
        tail = (np.array(self._batch_at, dtype=np.int64), int(self._all_steps[-1]), pred.counters, alert_within,
                self._alert_steps if alert_within else self._batch_alert, float(self.config.threshold), float(pred.h),
                self._alerts._history, self._alerts._slot, self._alerts._last, self._alerts.level, self._t_alert,
                alerts.raise_m, float(alerts.hold_s), alerts.escalate, self._batch_rows,
                np.ascontiguousarray(self._rows, dtype=np.int64))
        return head, middle, tail

    def update(self, t: float, x: float, y: float, vx: float, vy: float,
               sigma_position: float | None = None, sigma_velocity: float | None = None) -> TickResult:
        """Process one ENU measurement and return the tick's result, alert levels included."""
        result = self._predict_tick(t, x, y, vx, vy, sigma_position, sigma_velocity)
        return result if result.alert is not None else self._with_alerts(result)      # (the fused tick's are set)

    def _with_alerts(self, result: TickResult) -> TickResult:
        """``result`` with the alert fields of :mod:`premonitor.monitor.alerts` (a batch of one vehicle)."""
        within_steps = result.within_steps
        predicted = within_steps is not None and result.probability is not None
        if not predicted:
            bounds, steps, within = self._no_bounds, self._alert_steps, None
        elif self.config.alerts.question == "within":
            bounds, steps, within = within_steps[None], self._alert_steps, within_steps[None]
        elif self._at_batch:
            bounds, steps, within = self._at_steps[None], self._batch_alert, within_steps[None]
        else:
            bounds, steps, within = self._at_steps[None], self._alert_steps, within_steps[None]
        self._t_alert[0] = result.t
        level, raw, ttv = self._alerts.step(self._t_alert, _PREDICTED if predicted else _NOT_PREDICTED, bounds, steps,
                                            self.config.threshold, within, self.predictor.h)
        # the record was made by this tick and nobody holds it yet: its alert fields are filled in place
        # (``dataclasses.replace`` would build it twice)
        object.__setattr__(result, "alert", level[0])
        object.__setattr__(result, "alert_raw", raw[0] if predicted else None)
        object.__setattr__(result, "time_to_violation", ttv[0] if predicted else None)
        return result

    def _predict_tick(self, t: float, x: float, y: float, vx: float, vy: float,
                      sigma_position: float | None = None, sigma_velocity: float | None = None) -> TickResult:
        """Filter update and prediction of one measurement (alert fields None, but where the fused tick
        filled them: ``reach_tick`` runs the alert step, see :meth:`_fused_arguments`)."""
        model = self.filter.model
        index, self._index = self._index, self._index + 1
        base = dict(index=index, t=float(t), **self._base)
        sp = self.config.sigma_position if sigma_position is None else sigma_position
        sv = self.config.sigma_velocity if sigma_velocity is None else sigma_velocity
        implausible = self._implausible(x, y, vx, vy, sp, sv)
        if implausible:  # garbage never reaches the filter or the predictor (no prediction from it)
            return TickResult(status=Status.SKIPPED, reason=implausible, probability=None, probability_within=None,
                              alarm=None, alarm_within=None, input_mode=None, input_mean=None,
                              predictor=self.predictor.name, **base)
        if self._fused is not None:       # the CT conversions into the fused tick's (1, 4) arrays
            state, noise, z, zs = self._st, self._sg, self._st_row, self._sg_row
            z[0] = x; z[1] = vx; z[2] = y; z[3] = vy                      # noqa: E702 (item by item: cheaper)
            zs[0] = sp; zs[1] = sv; zs[2] = sp; zs[3] = sv                # noqa: E702
        elif self._ct:                    # the CT conversions (state x, vx, y, vy), without broadcasting
            state = np.array((x, vx, y, vy), dtype=float)
            noise = np.array((sp, sv, sp, sv), dtype=float)
        else:
            state = model.state_from_track(x, y, vx, vy)
            noise = model.noise_from_track(sp, sv, math.hypot(vx, vy) if math.isfinite(vx) and math.isfinite(vy)
                                           else 1.0)
        if self._fused is not None:       # the batch of one with its work arrays kept (update_one)
            batch = self.filter.batch
            code, dt, min_chi2 = batch.update_one(base["t"], state, noise)
            status = _STATUS_OF_CODE[code]
            filter_reason = "" if code == EV_UPDATED else event_reason(code, dt, min_chi2, batch.config)
            weights = batch.posterior[0].copy()
        elif self._plain:                 # the batch of one directly (no per-measurement record)
            status, filter_reason, weights = self._filter_batch(float(t), state, noise)
        else:
            update = self.filter.update(float(t), state, noise)
            status, filter_reason, weights = _EVENT_STATUS[update.event], update.reason, update.posterior
        if status is Status.SKIPPED:
            return TickResult(status=status, reason=filter_reason, probability=None, probability_within=None,
                              alarm=None, alarm_within=None, input_mode=None, input_mean=None,
                              predictor=self.predictor.name, **base)
        points = self.filter.grid.points
        mode = tuple(points[int(weights.argmax())].tolist())
        mean = tuple((weights @ points).tolist())
        if self._fused is not None:
            return self._fused_predict(base, status, filter_reason, state, weights, mode, mean, sp, sv)
        if self._batch:
            return self._predict_batch(base, status, filter_reason, state, weights, mode, mean, sp, sv)
        try:
            prediction = predict_for_measurement(self.predictor, state, points, weights, self.obstacles,
                                                 self._all_steps, measurement_sigma=(sp, sv))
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
        at = prediction.at_horizon[self._rows]
        self._at_steps, self._at_batch = prediction.at_horizon, False
        return self._result(base, status, filter_reason, prediction.detail, at, prediction.within_horizon[self._rows],
                            prediction.within_horizon, mode, mean, label, weights)

    def _fused_predict(self, base, status, filter_reason, state, weights, mode, mean, sp, sv) -> TickResult:
        """Lookup, bounds and alert step of the fused tick (:func:`~premonitor.monitor.tick.reach_tick`); a tick
        it does not settle is answered by :meth:`_predict_batch` (and then ``_with_alerts``)."""
        head, middle, tail = self._fused
        self._sp1[0], self._sv1[0] = sp, sv
        self._t_alert[0] = base["t"]
        # CoordinatedTurn.pose's heading and speed: the same ufuncs on the same (1,) views of the (1, 4) state
        heading, speed = libm.arctan2(state[..., 3], state[..., 1]), np.hypot(state[..., 1], state[..., 3])
        n_h, n_o = len(self.steps), len(self.obstacles)
        values = np.empty((2 * n_h + self._all_steps[-1] + 1, n_o))   # the record's arrays, side by side
        flags = np.empty((2 * n_h, n_o), dtype=np.bool_)
        levels = np.empty((2, n_o), dtype=np.int8)
        piece_weights = self.predictor._piece_weights(self.filter.batch.posterior)    # predict_batch's own
        try:
            code = reach_tick(*head, state, heading, speed, self._sp1, self._sv1, *middle, piece_weights, *tail,
                              values, flags, levels)
        except (TypeError, NumbaError) as exc:   # refused at dispatch (nothing ran): a kernel's arguments changed
            warnings.warn(f"the fused reach tick does not fit the kernels ({type(exc).__name__}: {exc}); this "
                          f"monitor answers the batch-of-one way from now on", RuntimeWarning, stacklevel=2)
            self._fused = None
            code = NOT_SETTLED
        if code == NOT_SETTLED:           # a speed outside the table, a bad sigma...: the batch way
            return self._predict_batch(base, status, filter_reason, state[0], weights, mode, mean, sp, sv)
        name = self.predictor.name
        if code != SETTLED:               # non-finite bounds (as _predict_batch: UNKNOWN, alerts not advanced)
            return TickResult(status=Status.UNKNOWN, reason="non-finite prediction", probability=None,
                              probability_within=None, alarm=None, alarm_within=None, input_mode=mode,
                              input_mean=mean, predictor=f"{name}:unknown", posterior=weights, **base)
        return _tick_result(base["index"], base["t"], status, filter_reason, base["horizons"], base["obstacles"],
                            values[:n_h], values[n_h:2 * n_h], flags[:n_h], flags[n_h:], mode, mean, name, weights,
                            values[2 * n_h:-1], levels[0], levels[1], values[-1])

    def _filter_batch(self, t: float, state: np.ndarray, noise: np.ndarray):
        """:meth:`GridBayesFilter.update` of the plain filter, without its record: ``(status, reason, posterior)``."""
        batch = self.filter.batch
        self._t1[0] = t
        out = batch.update(self._t1, state[None], noise[None], self._live1)
        code = int(out.event[0])
        reason = "" if code == EV_UPDATED else event_reason(code, float(out.dt[0]), float(out.min_chi2[0]),
                                                            batch.config)
        return _STATUS_OF_CODE[code], reason, batch.posterior[0].copy()

    def _predict_batch(self, base, status, filter_reason, state, weights, mode, mean, sp, sv) -> TickResult:
        """The prediction of a batch predictor, this vehicle a batch of one (see ``__post_init__``)."""
        name = self.predictor.name
        try:
            out = self.predictor.predict_batch(state[None], weights[None], self.obstacles, self._batch_at,
                                               self._all_steps[-1], (np.array([sp]), np.array([sv])))
        except Exception as exc:  # a predictor failure must never read as SAFE
            return TickResult(status=Status.UNKNOWN, reason=f"predictor failed: {exc}", probability=None,
                              probability_within=None, alarm=None, alarm_within=None, input_mode=mode,
                              input_mean=mean, predictor=name, posterior=weights, **base)
        code = int(out.status[0])
        at_all, within_steps = out.at[0], out.within[0]
        if code == P_UNKNOWN or not _all_finite(at_all, within_steps):
            return TickResult(status=Status.UNKNOWN, reason=out.detail[0] or "non-finite prediction",
                              probability=None, probability_within=None, alarm=None, alarm_within=None,
                              input_mode=mode, input_mean=mean, predictor=f"{name}:unknown", posterior=weights,
                              **base)
        label = name if code == P_OK else f"{name}:online_fallback"
        self._at_steps, self._at_batch = at_all, True
        return self._result(base, status, filter_reason, out.detail[0], at_all[self._batch_rows],
                            within_steps[self._rows], within_steps, mode, mean, label, weights)

    def _result(self, base, status, filter_reason, detail, at, within, within_steps, mode, mean, label,
                weights) -> TickResult:
        reason = filter_reason
        if detail:
            reason = f"{reason}; {detail}" if reason else detail
        threshold = self.config.threshold
        return _tick_result(base["index"], base["t"], status, reason, base["horizons"], base["obstacles"], at, within,
                            at >= threshold, within >= threshold, mode, mean, label, weights, within_steps)

    def _implausible(self, x, y, vx, vy, sigma_position, sigma_velocity) -> str:
        """Why a finite measurement is non-physical ('' if it is not; non-finite ones are the filter's)."""
        limit = self.config.max_abs_position
        if (math.isfinite(x) and abs(x) > limit) or (math.isfinite(y) and abs(y) > limit):
            return nonphysical_reason(self.config, "position")
        if math.isfinite(vx) and math.isfinite(vy) and not math.hypot(vx, vy) <= self.config.max_speed:
            return nonphysical_reason(self.config, "velocity")
        if sigma_position > self.config.max_abs_position or sigma_velocity > self.config.max_speed:
            return nonphysical_reason(self.config, "noise")
        return ""

    def replay(self, track, progress=None) -> list[TickResult]:
        """Feed every row of ``track`` (a :class:`~premonitor.io.track.Track`) in order."""
        results = []
        rows = range(len(track))
        if progress is not None:
            rows = progress(rows)
        # the columns as Python floats once (the same values as ``float(column[i])``), not a numpy scalar per row
        t, x, y, vx, vy = (np.asarray(c, dtype=float).tolist() for c in (track.t, track.x, track.y, track.vx, track.vy))
        sps = None if track.sigma_position is None else np.asarray(track.sigma_position, dtype=float).tolist()
        svs = None if track.sigma_velocity is None else np.asarray(track.sigma_velocity, dtype=float).tolist()
        update = self.update
        for i in rows:
            results.append(update(t[i], x[i], y[i], vx[i], vy[i], None if sps is None else sps[i],
                                  None if svs is None else svs[i]))
        return results


class ReplaySummary:
    """Counts of statuses and alarms, accumulated one tick at a time (constant memory).

    >>> summary = ReplaySummary()                     # doctest: +SKIP
    >>> for result in results: summary.add(result)
    >>> summary.as_dict() == summarize(results)
    """

    def __init__(self) -> None:
        self.ticks = 0
        self.counts = {s.value: 0 for s in Status}
        self.alarms = np.zeros(0, dtype=int)
        self.first_alarm = None
        self.horizons: tuple[float, ...] = ()
        self.unknown_reasons: dict[str, int] = {}
        self.online_fallback_ticks = 0
        self.alert_pairs: dict[str, int] | None = None      # per level, once a tick carried alert levels
        self.first_alert: dict[str, float | None] = {}

    def add(self, result: TickResult) -> None:
        """Count one tick."""
        if self.ticks == 0:
            self.horizons = tuple(result.horizons)
        self.ticks += 1
        self.counts[result.status.value] += 1
        if result.status is Status.UNKNOWN:
            reason = result.reason or "no reason given"
            self.unknown_reasons[reason] = self.unknown_reasons.get(reason, 0) + 1
        if result.predictor.endswith(":online_fallback"):
            self.online_fallback_ticks += 1
        if result.alarm is not None:
            a = np.asarray(result.alarm).any(axis=1).astype(int)
            self.alarms = a if self.alarms.size == 0 else self.alarms + a
            if self.first_alarm is None and a.any():
                self.first_alarm = result.t
        if result.alert is not None:
            self._add_alerts(result)

    def _add_alerts(self, result: TickResult) -> None:
        """Per alert level: how many (tick, obstacle) pairs showed it, and when it was first shown."""
        from premonitor.monitor.alerts import LEVEL_NAMES
        if self.alert_pairs is None:
            self.alert_pairs = {name: 0 for name in LEVEL_NAMES[1:]}
            self.first_alert = {name: None for name in LEVEL_NAMES[1:]}
        levels = np.asarray(result.alert)
        for k, name in enumerate(LEVEL_NAMES[1:], start=1):
            shown = int(np.count_nonzero(levels == k))
            self.alert_pairs[name] += shown
            if shown and self.first_alert[name] is None:
                self.first_alert[name] = float(result.t)

    def as_dict(self) -> dict:
        """The summary: ``ticks``, ``status_counts``, ``alarm_ticks_per_horizon``, ``first_alarm_t``,
        ``unknown_reasons`` (UNKNOWN ticks by reason) and ``online_fallback_ticks`` (ticks answered by
        online reach computation)."""
        return {
            "ticks": self.ticks,
            "status_counts": dict(self.counts),
            "alarm_ticks_per_horizon": ({f"{h:g}s": int(n) for h, n in zip(self.horizons, self.alarms)}
                                        if self.alarms.size else {}),
            "first_alarm_t": self.first_alarm,
            "unknown_reasons": dict(self.unknown_reasons),
            "online_fallback_ticks": self.online_fallback_ticks,
            **({} if self.alert_pairs is None else
               {"alert_pairs": dict(self.alert_pairs), "first_alert_t": dict(self.first_alert)}),
        }


def summarize(results: list[TickResult]) -> dict:
    """Counts of statuses and alarms over a replay (see :class:`ReplaySummary`)."""
    summary = ReplaySummary()
    for r in results:
        summary.add(r)
    return summary.as_dict()

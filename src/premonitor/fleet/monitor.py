"""The :class:`FleetMonitor`: V vehicles per tick, on the same batch code as the single monitor.

Per tick, for all vehicles at once:

1. plausibility (the single monitor's limits), then the batch grid filter
   (:class:`~premonitor.estimation.grid.BatchGridFilter`, the one filter
   implementation; :class:`~premonitor.estimation.grid.GridBayesFilter` is a
   batch of one);
2. the reach-table lookup and intersection test of every vehicle with a
   prediction in one kernel call (:meth:`~premonitor.table.TablePredictor.predict_batch`,
   :func:`~premonitor.table.kernels.lookup_bounds`, the one lookup kernel):
   speed-cell ranges, obstacles grown by the measurement error
   (``noise_k > 0``), mode pieces weighted by ``q`` (fixed-wing tables), and,
   with ``online_fallback=True``, sets computed online for a speed outside the
   table (one vehicle at a time; rare by design);
3. alert levels, persistence, hold and the time to violation
   (:mod:`premonitor.monitor.alerts`, written for ``(V, O)``).

Equivalence with V independent :class:`~premonitor.monitor.Monitor` objects
built by :func:`single_monitor`: statuses, reasons, indices, modes, posteriors,
probabilities, alarms, alert levels and times to violation are bit for bit equal
(tested), since both run the same code; the posterior mean differs in the last
bits (the single monitor's is a BLAS dot product; the tests allow 1e-12).

Differences by design: a fleet whose horizons exceed the table is refused at
construction (the single monitor answers UNKNOWN per tick); with
``questions=("at",)`` the within-horizon figures and the time to violation are
not computed (``None``), and only the horizon steps are tested.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Hashable, Sequence

import numpy as np

from premonitor.estimation.grid import (EV_GAP, EV_IDLE, EV_MISMATCH, EV_NONFINITE, EV_NOT_LATER, EV_RESIDUAL,
                                        EV_STARTED, EV_UPDATED, NONFINITE_RESIDUAL, BatchGridFilter, FilterConfig,
                                        GridBayesFilter, InputGrid)
from premonitor.geometry.obstacles import ObstacleSet
from premonitor.monitor.alerts import AlertConfig, AlertTracker
from premonitor.monitor.base import FixedAfterConstruction, Status, TickResult
from premonitor.monitor.monitor import Monitor, MonitorConfig, horizon_steps, nonphysical_reason
from premonitor.prediction.base import P_FALLBACK, P_UNKNOWN
from premonitor.table.predictor import TablePredictor
from premonitor.table.store import ReachTable

# ---------------------------------------------------------------- status and reason codes
OK, SKIPPED, RESET, MODEL_MISMATCH, UNKNOWN, IDLE = range(6)
"""Status codes of :attr:`FleetTick.status` (``IDLE``: no measurement this tick, or a free slot)."""

STATUS_OF_CODE: tuple[Status | None, ...] = (Status.OK, Status.SKIPPED, Status.RESET, Status.MODEL_MISMATCH,
                                             Status.UNKNOWN, None)
"""Code -> :class:`~premonitor.monitor.Status` (``None`` for ``IDLE``)."""

(R_NONE, R_NONFINITE, R_REPEATED, R_EARLIER, R_STARTED, R_GAP, R_MISMATCH, R_SPEED, R_IDLE,
 R_POSITION, R_VELOCITY, R_RESIDUAL, R_NOISE, R_PREDICTOR) = range(14)
"""Reason codes of :attr:`FleetTick.reason_code` (R_POSITION/R_VELOCITY: non-physical, as the single monitor;
R_PREDICTOR: the predictor's own words, :attr:`FleetTick.detail`, for UNKNOWN and online-fallback ticks;
R_SPEED is kept for old readers and no longer set: a speed outside the table is R_PREDICTOR)."""

# filter event -> (status, reason) codes
_STATUS_OF_EVENT = np.array([OK, RESET, SKIPPED, SKIPPED, RESET, MODEL_MISMATCH, SKIPPED, IDLE], dtype=np.int8)
_REASON_OF_EVENT = np.array([R_NONE, R_STARTED, R_NONFINITE, R_REPEATED, R_GAP, R_MISMATCH, R_RESIDUAL, R_IDLE],
                            dtype=np.uint8)
assert (EV_UPDATED, EV_STARTED, EV_NONFINITE, EV_NOT_LATER, EV_GAP, EV_MISMATCH, EV_RESIDUAL, EV_IDLE) == tuple(range(8))


@dataclass(frozen=True)
class FleetConfig:
    """Settings of the :class:`FleetMonitor` (defaults are the single monitor's).

    Attributes
    ----------
    horizons : tuple of float
        Prediction horizons (s), whole numbers of the table's step.
    threshold : float
        Alarm when a probability bound is >= threshold.
    sigma_position, sigma_velocity : float
        Default GPS standard deviations (m, m/s).
    epsilon, max_gap, mismatch_chi2 : float
        Filter settings (see :class:`~premonitor.estimation.grid.FilterConfig`).
    questions : tuple of str
        ``("at",)``: only the position at each horizon (the paper's question;
        only the horizon steps are tested, no time to violation); ``("at",
        "within")``: also "any step up to the horizon", per step (every step up
        to the largest horizon), and the time to violation.
    alerts : AlertConfig
        Alert levels as the single monitor's.  The raw level uses the
        within-horizon bounds when the fleet answers that question (as the
        single monitor), else the at-horizon ones (then the alert horizons must
        be fleet horizons).
    noise_k, manoeuvre_probability : float, optional
        The table predictor's (:class:`~premonitor.table.TablePredictor`;
        default: the table spec's).  ``noise_k > 0``: the bounds cover every
        measurement error within ``noise_k`` sigma, per vehicle and tick.
    online_fallback : bool
        Compute reach sets online for a vehicle whose speed (interval) leaves
        the table (status OK, predictor ``reach:online_fallback``), instead of
        UNKNOWN (default False: a fleet tick has a bounded cost).
    filter_noise : str
        ``"measurement"``, ``"innovation"`` or ``"auto"`` (innovation when
        the predictor is noise-aware), as :class:`~premonitor.monitor.factory.MonitorSettings`.
    model_error_position, model_error_velocity : float
        Model-error floors of the innovation noise (m, m/s).
    """

    horizons: tuple[float, ...] = (2.0, 4.0, 6.0)
    threshold: float = 0.95
    sigma_position: float = 1.0
    sigma_velocity: float = 0.5
    epsilon: float = 0.3
    max_gap: float = 2.0
    mismatch_chi2: float = 50.0
    questions: tuple[str, ...] = ("at", "within")
    alerts: AlertConfig = field(default_factory=AlertConfig)
    noise_k: float | None = None
    manoeuvre_probability: float | None = None
    online_fallback: bool = False
    filter_noise: str = "auto"
    model_error_position: float = 0.0
    model_error_velocity: float = 0.15

    def __post_init__(self) -> None:
        object.__setattr__(self, "horizons", tuple(float(h) for h in self.horizons))
        object.__setattr__(self, "questions", tuple(self.questions))
        self.monitor_config()
        self.filter_config()
        if "at" not in self.questions or not set(self.questions) <= {"at", "within"}:
            raise ValueError(f"questions must be ('at',) or ('at', 'within'), got {self.questions}")
        if self.filter_noise not in ("auto", "measurement", "innovation"):
            raise ValueError(f"filter_noise must be auto, measurement or innovation, got {self.filter_noise!r}")

    @property
    def within(self) -> bool:
        """Whether the within-horizon question is answered."""
        return "within" in self.questions

    def monitor_config(self) -> MonitorConfig:
        """The equivalent single-monitor settings."""
        return MonitorConfig(horizons=self.horizons, threshold=self.threshold, sigma_position=self.sigma_position,
                             sigma_velocity=self.sigma_velocity, alerts=self.alerts)

    def filter_config(self) -> FilterConfig:
        """The equivalent filter settings (noise comes with each measurement, as in the single monitor)."""
        return FilterConfig(epsilon=self.epsilon,
                            measurement_noise=(self.sigma_position, self.sigma_velocity) * 2,
                            max_gap=self.max_gap, mismatch_chi2=self.mismatch_chi2)

    def predictor(self, table: ReachTable) -> TablePredictor:
        """The table predictor of these settings (shared by the fleet and :func:`single_monitor`)."""
        return TablePredictor(table, online_fallback=self.online_fallback, noise_k=self.noise_k,
                              sigma_position=self.sigma_position, sigma_velocity=self.sigma_velocity,
                              manoeuvre_probability=self.manoeuvre_probability)

    def innovation(self, predictor: TablePredictor) -> tuple[float, float] | None:
        """Model-error floors when the filter uses innovation noise, else None."""
        if self.filter_noise == "innovation" or (self.filter_noise == "auto" and predictor.noise_k > 0):
            return (self.model_error_position, self.model_error_velocity)
        return None


def single_monitor(table: ReachTable, obstacles: ObstacleSet, config: FleetConfig = FleetConfig(),
                   predictor: TablePredictor | None = None) -> Monitor:
    """The single-vehicle :class:`~premonitor.monitor.Monitor` each fleet vehicle behaves like.

    It uses ``config.predictor(table)`` (pass ``predictor`` to share one among
    many monitors: it holds no per-vehicle state) and the same filter noise.
    """
    predictor = predictor or config.predictor(table)
    grid = InputGrid(table.grid_points)
    innovation = config.innovation(predictor)
    if innovation is not None:
        from premonitor.estimation.noise import InnovationGridFilter
        from premonitor.models import CoordinatedTurn
        filt = InnovationGridFilter(CoordinatedTurn(), grid, config.filter_config(), *innovation)
    else:
        filt = GridBayesFilter(table.spec.forward_model().model, grid, config.filter_config())
    return Monitor(filt, predictor, obstacles, config.monitor_config())


@dataclass(frozen=True)
class FleetTick:
    """One tick of the fleet: arrays over vehicle slots ``V``.

    Attributes
    ----------
    t : numpy.ndarray
        ``(V,)`` measurement times given.
    index : numpy.ndarray
        ``(V,)`` int, per-vehicle measurement number (as ``TickResult.index``; -1 when IDLE).
    status : numpy.ndarray
        ``(V,)`` int8 codes (:data:`OK`, :data:`SKIPPED`, :data:`RESET`,
        :data:`MODEL_MISMATCH`, :data:`UNKNOWN`, :data:`IDLE`).
    reason_code : numpy.ndarray
        ``(V,)`` uint8 (``R_*``); :meth:`reason` gives the single monitor's string.
    dt, min_chi2, speed : numpy.ndarray
        ``(V,)`` numbers the reason strings quote (NaN where not computed).
    probability : numpy.ndarray
        ``(V, H, O)`` at-horizon bounds; NaN where there is no prediction.
    probability_within : numpy.ndarray or None
        ``(V, H, O)`` within-horizon bounds (None unless asked for).
    alarm, alarm_within : numpy.ndarray or None
        ``(V, H, O)`` bool, bound >= threshold; False where there is no
        prediction, so test :attr:`predicted` too (anything but a prediction
        without alarm is "not known to be safe").
    input_mode, input_mean : numpy.ndarray
        ``(V,)`` posterior mode and mean of the turn rate (NaN when SKIPPED or IDLE).
    horizons : tuple of float
    obstacles : tuple of str
    max_gap, mismatch_chi2 : float
        Settings quoted by the reason strings.
    speed_range : tuple of float
        The table's speed range.
    alert, alert_raw : numpy.ndarray or None
        ``(V, O)`` int8 reported and raw alert levels.
    time_to_violation : numpy.ndarray or None
        ``(V, O)`` seconds (NaN: none within the longest horizon, or no
        prediction); None with ``questions=("at",)``.
    detail : tuple of str or None
        Per slot, the predictor's words (UNKNOWN reason, online fallback).
    fallback : numpy.ndarray or None
        ``(V,)`` bool: the bounds come from sets computed online.
    """

    t: np.ndarray
    index: np.ndarray
    status: np.ndarray
    reason_code: np.ndarray
    dt: np.ndarray
    min_chi2: np.ndarray
    speed: np.ndarray
    probability: np.ndarray
    probability_within: np.ndarray | None
    alarm: np.ndarray
    alarm_within: np.ndarray | None
    input_mode: np.ndarray
    input_mean: np.ndarray
    horizons: tuple[float, ...]
    obstacles: tuple[str, ...]
    max_gap: float
    mismatch_chi2: float
    speed_range: tuple[float, float]
    alert: np.ndarray | None = None
    alert_raw: np.ndarray | None = None
    time_to_violation: np.ndarray | None = None
    detail: tuple[str, ...] | None = None
    fallback: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.status)

    @property
    def predicted(self) -> np.ndarray:
        """``(V,)`` bool: a prediction was made (OK, RESET or MODEL_MISMATCH)."""
        return (self.status == OK) | (self.status == RESET) | (self.status == MODEL_MISMATCH)

    @property
    def any_alarm(self) -> np.ndarray:
        """``(V,)`` bool: any horizon/obstacle alarms (at-horizon question)."""
        return self.alarm.any(axis=(1, 2))

    def status_of(self, i: int) -> Status | None:
        """The :class:`~premonitor.monitor.Status` of vehicle slot ``i`` (None when IDLE)."""
        return STATUS_OF_CODE[int(self.status[i])]

    def reason(self, i: int) -> str:
        """The reason string the single monitor gives for vehicle slot ``i``."""
        text = self._reason(i)
        if self.fallback is not None and self.fallback[i] and int(self.reason_code[i]) != R_PREDICTOR:
            detail = self.detail[i]
            return f"{text}; {detail}" if text else detail
        return text

    def _reason(self, i: int) -> str:
        code = int(self.reason_code[i])
        if code == R_NONE:
            return ""
        if code == R_PREDICTOR:
            return self.detail[i] if self.detail is not None else ""
        if code == R_NONFINITE:
            return "non-finite time, measurement or noise"
        if code in (R_REPEATED, R_EARLIER):
            what = "repeated" if float(self.dt[i]) == 0 else "earlier"
            return f"{what} timestamp ({float(self.dt[i]):+.3f} s)"
        if code == R_STARTED:
            return "filter started from its prior"
        if code == R_GAP:
            return f"gap of {float(self.dt[i]):.3f} s > {self.max_gap} s: reset"
        if code == R_MISMATCH:
            return (f"no grid point explains the measurement (min chi2 {float(self.min_chi2[i]):.1f} > "
                    f"{self.mismatch_chi2}): reset to p0")
        if code in (R_POSITION, R_VELOCITY, R_NOISE):
            what = {R_POSITION: "position", R_VELOCITY: "velocity", R_NOISE: "noise"}[code]
            return nonphysical_reason(MonitorConfig(), what)
        if code == R_RESIDUAL:
            return NONFINITE_RESIDUAL
        if code == R_SPEED:
            low, high = self.speed_range
            return f"speed {float(self.speed[i]):.2f} m/s outside the table [{low:g}, {high:g}] m/s"
        return "no measurement this tick"

    def reasons(self) -> list[str]:
        """All reason strings (slot order)."""
        return [self.reason(i) for i in range(len(self))]

    def tick_result(self, i: int) -> TickResult | None:
        """Vehicle slot ``i`` as the single monitor's :class:`~premonitor.monitor.TickResult` (None when IDLE).

        ``posterior`` is not kept (None); ``probability_within`` and
        ``alarm_within`` are None when the fleet does not answer that question.
        """
        code = int(self.status[i])
        if code == IDLE:
            return None
        status = STATUS_OF_CODE[code]
        has = code in (OK, RESET, MODEL_MISMATCH)
        has_input = code != SKIPPED
        within = self.probability_within is not None and has
        return TickResult(index=int(self.index[i]), t=float(self.t[i]), status=status, reason=self.reason(i),
                          horizons=self.horizons, obstacles=self.obstacles,
                          probability=self.probability[i].copy() if has else None,
                          probability_within=self.probability_within[i].copy() if within else None,
                          alarm=self.alarm[i].copy() if has else None,
                          alarm_within=self.alarm_within[i].copy() if within else None,
                          input_mode=(float(self.input_mode[i]),) if has_input else None,
                          input_mean=(float(self.input_mean[i]),) if has_input else None,
                          predictor=self._predictor_label(i),
                          alert=None if self.alert is None else self.alert[i].copy(),
                          alert_raw=self.alert_raw[i].copy() if has and self.alert_raw is not None else None,
                          time_to_violation=(self.time_to_violation[i].copy()
                                             if has and self.time_to_violation is not None else None))

    def _predictor_label(self, i: int) -> str:
        if int(self.status[i]) == UNKNOWN:
            return "reach:unknown"
        if self.fallback is not None and self.fallback[i]:
            return "reach:online_fallback"
        return "reach"


def _as_vector(value, n: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(n, float(default))
    out = np.asarray(value, dtype=float)
    return np.full(n, float(out)) if out.ndim == 0 else out


@dataclass
class FleetMonitor(FixedAfterConstruction):
    """Predictive runtime monitor for a fleet of vehicles on one reach table.

    Parameters
    ----------
    table : ReachTable
        A reach table (:func:`premonitor.table.precompute` or
        :func:`premonitor.table.load_table`): CT or fixed-wing (the fixed-wing
        tables' two pieces are weighted by the manoeuvre probability, as in the
        single monitor).
    obstacles : ObstacleSet
        Obstacles shared by all vehicles.
    config : FleetConfig
    vehicles : int or sequence of hashable
        Number of vehicle slots, or their ids (default: one slot, id 0).

    Notes
    -----
    Vehicle ``i`` of every array argument and result is slot ``i``; :attr:`ids`
    names them.  :meth:`add` fills free slots (or grows the arrays),
    :meth:`remove` frees slots (their filters are forgotten); free slots and
    vehicles left out by ``mask`` are ``IDLE`` (nothing happens to them, as if
    the single monitor was not called).  A vehicle with any NaN input is
    ``SKIPPED``, as in the single monitor.  ``table``, ``obstacles`` and
    ``config`` are fixed once constructed (rebinding one raises
    ``AttributeError``; build a new fleet monitor instead).
    """

    _fixed_fields = ("table", "obstacles", "config")

    table: ReachTable
    obstacles: ObstacleSet
    config: FleetConfig = field(default_factory=FleetConfig)
    vehicles: int | Sequence[Hashable] = 1

    def __post_init__(self) -> None:
        spec = self.table.spec
        self.predictor = self.config.predictor(self.table)
        self.model = self.predictor.forward_model.model
        if tuple(self.model.state_names) != ("x", "vx", "y", "vy"):
            raise ValueError(f"the fleet monitor needs a table on the CT state (x, vx, y, vy), got model "
                             f"{spec.model!r}")
        self.grid = InputGrid(self.table.grid_points)
        self.points = self.grid.points                       # (K, 1)
        self.h_steps = horizon_steps(self.config.horizons, spec.h)
        if max(self.h_steps) > spec.steps:
            raise ValueError(f"horizon of {max(self.h_steps)} steps beyond the table's {spec.steps}")
        self.n_within = max(self.h_steps) if self.config.within else 0
        # alert level -> its step (within) or 1 + its at-step's index (at), 0: level unused
        alert_steps = self.config.alerts.steps(self.config.horizons, spec.h)
        use_within = self.config.within and self.config.alerts.question == "within"
        at_steps = set(self.h_steps)
        if not use_within:                      # the raw level reads the at-horizon bounds at the alert steps
            at_steps |= set(int(n) for n in alert_steps if n)
        self.at_steps = tuple(sorted(at_steps))
        self._at_rows = np.array([self.at_steps.index(n) for n in self.h_steps], dtype=np.int64)
        self._within_rows = np.array(self.h_steps, dtype=np.int64) - 1
        self._use_within = use_within
        # the within steps read: the horizons' and, with the within question, the alert levels'
        self._exact_within = tuple(sorted(set(self.h_steps) | (set(int(n) for n in alert_steps if n) if use_within
                                                               else set())))
        self._alert_rows = alert_steps.copy() if use_within else np.array(
            [self.at_steps.index(int(n)) + 1 if n else 0 for n in alert_steps], np.int64)
        self.set_arrays = self.predictor.set_arrays
        self.counters = self.predictor.counters
        self._limits = self.config.monitor_config()
        if isinstance(self.vehicles, (int, np.integer)):
            ids = list(range(int(self.vehicles)))
        else:
            ids = list(self.vehicles)
        if len(set(ids)) != len(ids):
            raise ValueError("vehicle ids must be unique")
        self.filter = BatchGridFilter(self.model, self.grid, self.config.filter_config(), vehicles=0,
                                      innovation=self.config.innovation(self.predictor))
        self.ids: list[Hashable | None] = []
        self._slot: dict[Hashable, int] = {}
        self._active = np.zeros(0, dtype=bool)
        self._index = np.zeros(0, dtype=np.int64)
        self._alerts = AlertTracker(self.config.alerts, 0, len(self.obstacles))
        self.add(ids)
        self._constructed = True

    # ------------------------------------------------------------------ slots
    def _grow(self, extra: int) -> None:
        self._active = np.concatenate([self._active, np.zeros(extra, dtype=bool)])
        self._index = np.concatenate([self._index, np.zeros(extra, dtype=np.int64)])
        self.filter.grow(extra)
        self.ids.extend([None] * extra)
        self._alerts.grow(extra)

    def _forget(self, slots: np.ndarray) -> None:
        self.filter.reset(slots)
        self._index[slots] = 0
        self._alerts.reset(slots)

    @property
    def size(self) -> int:
        """Number of vehicle slots ``V`` (the length every array argument must have)."""
        return len(self.ids)

    @property
    def active(self) -> np.ndarray:
        """``(V,)`` bool: slots holding a vehicle (read-only copy)."""
        return self._active.copy()

    def slot(self, vehicle_id: Hashable) -> int:
        """Slot of ``vehicle_id`` (KeyError if absent)."""
        return self._slot[vehicle_id]

    def add(self, ids: Sequence[Hashable]) -> np.ndarray:
        """Add vehicles (fresh filters), reusing free slots first; returns their slots."""
        ids = list(ids)
        clash = [i for i in ids if i in self._slot]
        if clash or len(set(ids)) != len(ids):
            raise ValueError(f"vehicle ids already present or repeated: {clash or ids}")
        free = list(np.flatnonzero(~self._active))
        if len(ids) > len(free):
            start = self.size
            self._grow(len(ids) - len(free))
            free += list(range(start, self.size))
        slots = np.array(free[:len(ids)], dtype=np.int64)
        self._forget(slots)
        for vid, s in zip(ids, slots):
            self.ids[s] = vid
            self._slot[vid] = int(s)
        self._active[slots] = True
        return slots

    def remove(self, ids: Sequence[Hashable]) -> np.ndarray:
        """Free the slots of ``ids`` (their filters are forgotten); returns the slots."""
        slots = np.array([self._slot.pop(i) for i in ids], dtype=np.int64)
        for s in slots:
            self.ids[s] = None
        self._active[slots] = False
        self._forget(slots)
        return slots

    def posterior(self) -> np.ndarray:
        """``(V, K)`` current posteriors (copy)."""
        return self.filter.posterior.copy()

    # ------------------------------------------------------------------ tick
    def update(self, t, x, y, vx, vy, sigma_position=None, sigma_velocity=None, mask=None) -> FleetTick:
        """Process one measurement per vehicle slot.

        Parameters
        ----------
        t, x, y, vx, vy : array_like
            ``(V,)`` times (s), ENU positions (m) and velocities (m/s); a scalar
            ``t`` is shared by all vehicles.
        sigma_position, sigma_velocity : float or array_like, optional
            Scalar or ``(V,)`` measurement standard deviations (default: the config's).
        mask : array_like of bool, optional
            ``(V,)``: vehicles with a measurement this tick (default: all active
            slots); the others are ``IDLE`` and untouched.

        Returns
        -------
        FleetTick
        """
        v = self.size
        t = _as_vector(t, v, np.nan)
        x, y, vx, vy = (np.asarray(a, dtype=float) for a in (x, y, vx, vy))
        for a in (t, x, y, vx, vy):
            if a.shape != (v,):
                raise ValueError(f"expected arrays of shape ({v},), got {a.shape}")
        sp = _as_vector(sigma_position, v, self.config.sigma_position)
        sv = _as_vector(sigma_velocity, v, self.config.sigma_velocity)
        live = self._active.copy()
        if mask is not None:
            live &= np.asarray(mask, dtype=bool)
        state = self.model.state_from_track(x, y, vx, vy)                  # (V, 4)
        sigma = self.model.noise_from_track(sp, sv)                        # (V, 4)
        index = np.where(live, self._index, -1)
        self._index[live] += 1
        limits = self._limits
        with np.errstate(invalid="ignore", over="ignore"):
            far = (np.abs(x) > limits.max_abs_position) | (np.abs(y) > limits.max_abs_position)
            fast = np.isfinite(vx) & np.isfinite(vy) & ~(np.hypot(vx, vy) <= limits.max_speed)
            loud = (sp > limits.max_abs_position) | (sv > limits.max_speed)
        update = self.filter.update(t, state, sigma, live & ~far & ~fast & ~loud)
        status = _STATUS_OF_EVENT[update.event]
        reason = _REASON_OF_EVENT[update.event]
        # garbage never reaches the filter (the single monitor's order: position, velocity, noise)
        status[live & loud], reason[live & loud] = SKIPPED, R_NOISE
        status[live & fast], reason[live & fast] = SKIPPED, R_VELOCITY
        status[live & far], reason[live & far] = SKIPPED, R_POSITION

        rows = np.flatnonzero((status == OK) | (status == RESET) | (status == MODEL_MISMATCH))
        weights = self.filter.posterior
        mode = np.full(v, np.nan)
        mean = np.full(v, np.nan)
        speed = np.full(v, np.nan)
        if rows.size:
            w = weights if rows.size == v else weights[rows]     # all rows (ascending): no (V, K) copy
            mode[rows] = self.points[np.argmax(w, axis=1), 0]
            mean[rows] = w @ self.points[:, 0]
            speed[rows] = np.hypot(state[rows, 1], state[rows, 3])
        # within bounds exact where read (horizons, alert steps) and for the time to violation; an upper bound at
        # the other steps (FleetTick keeps no per-step within bounds)
        out = self.predictor.predict_batch(state, weights, self.obstacles, self.at_steps, self.n_within, (sp, sv), rows,
                                           exact_within=self._exact_within, threshold=self.config.threshold)
        unknown = rows[out.status[rows] == P_UNKNOWN]
        fallback = out.status == P_FALLBACK
        status[unknown], reason[unknown] = UNKNOWN, R_PREDICTOR
        prob = out.at[:, self._at_rows]
        within = out.within[:, self._within_rows] if self.config.within else None
        threshold = self.config.threshold
        with np.errstate(invalid="ignore"):
            alarm = prob >= threshold
            alarm_within = within >= threshold if within is not None else None
        predicted = (status == OK) | (status == RESET) | (status == MODEL_MISMATCH)
        alert, raw, ttv = self._alerts.step(np.where(live, t, np.nan), predicted,    # IDLE slots untouched
                                            out.within if self._use_within else out.at, self._alert_rows, threshold,
                                            out.within if self.config.within else None, self.predictor.h)
        edges = self.table.speed_edges
        return FleetTick(t=t, index=index, status=status, reason_code=reason, dt=update.dt,
                         min_chi2=update.min_chi2, speed=speed, probability=prob, probability_within=within,
                         alarm=alarm, alarm_within=alarm_within, input_mode=mode, input_mean=mean,
                         horizons=self.config.horizons, obstacles=tuple(self.obstacles.names),
                         max_gap=self.config.max_gap, mismatch_chi2=self.config.mismatch_chi2,
                         speed_range=(float(edges[0]), float(edges[-1])), alert=alert, alert_raw=raw,
                         time_to_violation=ttv, detail=tuple(out.detail), fallback=fallback)

    def replay(self, t, x, y, vx, vy, sigma_position=None, sigma_velocity=None) -> "FleetReplay":
        """Feed ``(T, V)`` arrays tick by tick; returns the stacked results."""
        t, x, y, vx, vy = (np.asarray(a, dtype=float) for a in (t, x, y, vx, vy))
        ticks = []
        for i in range(t.shape[0]):
            sp = None if sigma_position is None else np.asarray(sigma_position)[i]
            sv = None if sigma_velocity is None else np.asarray(sigma_velocity)[i]
            ticks.append(self.update(t[i], x[i], y[i], vx[i], vy[i], sp, sv))
        return FleetReplay.stack(ticks, list(self.ids))


@dataclass(frozen=True)
class FleetReplay:
    """Stacked :class:`FleetTick` arrays of a replay (``T`` ticks x ``V`` slots).

    Attributes
    ----------
    ids : list
        Vehicle id per slot.
    status : numpy.ndarray
        ``(T, V)`` int8 codes.
    probability : numpy.ndarray
        ``(T, V, H, O)``.
    alarm : numpy.ndarray
        ``(T, V, H, O)`` bool.
    input_mode : numpy.ndarray
        ``(T, V)``.
    """

    ids: list
    status: np.ndarray
    probability: np.ndarray
    alarm: np.ndarray
    input_mode: np.ndarray

    @classmethod
    def stack(cls, ticks: list[FleetTick], ids: list) -> "FleetReplay":
        return cls(ids, np.stack([k.status for k in ticks]), np.stack([k.probability for k in ticks]),
                   np.stack([k.alarm for k in ticks]), np.stack([k.input_mode for k in ticks]))

    def select(self, ids: Sequence[Hashable]) -> "FleetReplay":
        """The columns of ``ids`` in that order."""
        where = {vid: i for i, vid in enumerate(self.ids)}
        cols = np.array([where[i] for i in ids], dtype=np.int64)
        return FleetReplay(list(ids), self.status[:, cols], self.probability[:, cols], self.alarm[:, cols],
                           self.input_mode[:, cols])

    @classmethod
    def concat(cls, parts: list["FleetReplay"]) -> "FleetReplay":
        """Join replays of disjoint vehicle sets (same ticks) along the vehicle axis."""
        return cls([i for p in parts for i in p.ids], np.concatenate([p.status for p in parts], axis=1),
                   np.concatenate([p.probability for p in parts], axis=1),
                   np.concatenate([p.alarm for p in parts], axis=1),
                   np.concatenate([p.input_mode for p in parts], axis=1))

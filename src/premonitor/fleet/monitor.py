"""The :class:`FleetMonitor`: V vehicles per tick with array operations.

Per tick, for all vehicles at once:

1. the grid filter (:class:`~premonitor.estimation.grid.GridBayesFilter`
   semantics, vectorised): non-finite measurement or noise -> SKIPPED; first
   measurement -> RESET; timestamp not after the anchor -> SKIPPED; gap longer
   than ``max_gap`` -> RESET; otherwise the CT step of every vehicle's anchor
   for every grid point in one ``(V, K)`` call of
   :meth:`premonitor.models.CoordinatedTurn.step`, chi-square, mismatch test
   (-> MODEL_MISMATCH, reset to ``p0``), log-domain Bayes with ``logsumexp``
   along the grid, epsilon mix;
2. the reach-table lookup: speed cell per vehicle; a speed outside the table
   -> UNKNOWN (the fleet never computes reach sets online, unlike
   :class:`~premonitor.table.TablePredictor` with ``online_fallback=True``);
3. one numba call (:func:`premonitor.fleet.kernels.fleet_predict`) looping over
   vehicles x stored sets x obstacles with the single monitor's exact test.

Equivalence with V independent :class:`~premonitor.monitor.Monitor` objects
built on ``TablePredictor(table, online_fallback=False)`` (see
:func:`single_monitor`): statuses, reasons, indices, modes, posteriors and
probabilities/alarms of both questions are bit for bit equal (tested): the
filter runs the single filter's elementwise numpy operations, the kernel tests
the single predictor's own set arrays with the single kernel's primitives, and
the sums run over grid points in ascending order as ``table_bounds`` does.  The
posterior mean differs in the last bits (the single monitor's is a BLAS dot
product; the tests allow 1e-12).

Differences by design: a fleet whose horizons exceed the table, or whose table
is not a CT table, is refused at construction (the single monitor answers
UNKNOWN per tick); with ``questions=("at",)`` the within-horizon figures are
not computed (``probability_within is None``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Hashable, Sequence

import numpy as np
from scipy.special import logsumexp

from premonitor.estimation.grid import NONFINITE_RESIDUAL, FilterConfig, GridBayesFilter, InputGrid
from premonitor.geometry.obstacles import ObstacleSet
from premonitor.models import CoordinatedTurn
from premonitor.monitor.alerts import AlertConfig, AlertTracker, raw_levels
from premonitor.monitor.base import Status, TickResult
from premonitor.monitor.monitor import Monitor, MonitorConfig, horizon_steps, nonphysical_reason
from premonitor.table.predictor import TablePredictor
from premonitor.table.store import ReachTable

from premonitor.fleet.kernels import fleet_predict

# ---------------------------------------------------------------- status and reason codes
OK, SKIPPED, RESET, MODEL_MISMATCH, UNKNOWN, IDLE = range(6)
"""Status codes of :attr:`FleetTick.status` (``IDLE``: no measurement this tick, or a free slot)."""

STATUS_OF_CODE: tuple[Status | None, ...] = (Status.OK, Status.SKIPPED, Status.RESET, Status.MODEL_MISMATCH,
                                             Status.UNKNOWN, None)
"""Code -> :class:`~premonitor.monitor.Status` (``None`` for ``IDLE``)."""

_BLOCK = 2048
"""Vehicles per block of the vectorised filter update."""

(R_NONE, R_NONFINITE, R_REPEATED, R_EARLIER, R_STARTED, R_GAP, R_MISMATCH, R_SPEED, R_IDLE,
 R_POSITION, R_VELOCITY, R_RESIDUAL, R_NOISE) = range(13)
"""Reason codes of :attr:`FleetTick.reason_code` (R_POSITION/R_VELOCITY: non-physical, as the single monitor)."""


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
        only the horizon steps are tested); ``("at", "within")``: also "any
        step up to the horizon" (every step up to the largest horizon is tested).
    alerts : AlertConfig
        Alert levels as the single monitor's; the alert horizons must be
        fleet horizons.  The raw level uses the within-horizon bounds when the
        fleet answers that question (as the single monitor), else the
        at-horizon ones; the fleet gives no time to violation.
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

    def __post_init__(self) -> None:
        object.__setattr__(self, "horizons", tuple(float(h) for h in self.horizons))
        object.__setattr__(self, "questions", tuple(self.questions))
        self.monitor_config()
        self.filter_config()
        if "at" not in self.questions or not set(self.questions) <= {"at", "within"}:
            raise ValueError(f"questions must be ('at',) or ('at', 'within'), got {self.questions}")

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


def single_monitor(table: ReachTable, obstacles: ObstacleSet, config: FleetConfig = FleetConfig(),
                   predictor: TablePredictor | None = None) -> Monitor:
    """The single-vehicle :class:`~premonitor.monitor.Monitor` each fleet vehicle behaves like.

    It uses ``TablePredictor(table, online_fallback=False)`` (pass ``predictor``
    to share one among many monitors: it holds no per-vehicle state); the fleet
    never computes reach sets online (a single monitor with the default
    ``online_fallback=True`` would, for speeds outside the table).
    """
    predictor = predictor or TablePredictor(table, online_fallback=False)
    filt = GridBayesFilter(CoordinatedTurn(), InputGrid(table.grid_points), config.filter_config())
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
        The table's speed range, quoted by the UNKNOWN reason.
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
        code = int(self.reason_code[i])
        if code == R_NONE:
            return ""
        if code == R_NONFINITE:
            return "non-finite time, measurement or noise"
        if code in (R_REPEATED, R_EARLIER):
            what = "repeated" if code == R_REPEATED else "earlier"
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
                          predictor="reach:unknown" if code == UNKNOWN else "reach",
                          alert=None if self.alert is None else self.alert[i].copy(),
                          alert_raw=self.alert_raw[i].copy() if has and self.alert_raw is not None else None)


def _union_boxes(bbox: np.ndarray, scale: np.ndarray, nscale: np.ndarray) -> tuple[np.ndarray, ...]:
    """Union of boxes ``(..., R, 4)`` and largest scales over the ``R`` axis."""
    union = np.concatenate([bbox[..., :2].min(axis=-2), bbox[..., 2:].max(axis=-2)], axis=-1)
    return np.ascontiguousarray(union), np.ascontiguousarray(scale.max(axis=-1)), \
        np.ascontiguousarray(nscale.max(axis=-1))


def _as_vector(value, n: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(n, float(default))
    out = np.asarray(value, dtype=float)
    return np.full(n, float(out)) if out.ndim == 0 else out


@dataclass
class FleetMonitor:
    """Predictive runtime monitor for a fleet of CT vehicles on one reach table.

    Parameters
    ----------
    table : ReachTable
        A CT reach table (:func:`premonitor.table.precompute` or
        :func:`premonitor.table.load_table`).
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
    ``SKIPPED``, as in the single monitor.
    """

    table: ReachTable
    obstacles: ObstacleSet
    config: FleetConfig = field(default_factory=FleetConfig)
    vehicles: int | Sequence[Hashable] = 1

    def __post_init__(self) -> None:
        spec = self.table.spec
        if spec.model != "ct":
            raise ValueError(f"the fleet monitor needs a CT table, got model {spec.model!r}")
        self.model = CoordinatedTurn()
        self.grid = InputGrid(self.table.grid_points)
        self.points = self.grid.points                       # (K, 1)
        self.h_steps = horizon_steps(self.config.horizons, spec.h)
        if max(self.h_steps) > spec.steps:
            raise ValueError(f"horizon of {max(self.h_steps)} steps beyond the table's {spec.steps}")
        if self.config.within:
            needed = np.arange(1, max(self.h_steps) + 1)
        else:
            needed = np.array(sorted(set(self.h_steps)))
        self.steps_needed = needed.astype(np.int64)
        self.at_row = np.array([int(np.searchsorted(needed, n)) for n in self.h_steps], dtype=np.int64)
        # alert level -> 1 + its horizon's index (0: level unused), for raw_levels on (V, H, O) bounds
        alert_steps = self.config.alerts.steps(self.config.horizons, spec.h)
        if not set(int(n) for n in alert_steps if n) <= set(self.h_steps):
            raise ValueError(f"alert horizons {self.config.alerts.resolved(self.config.horizons)} must be fleet "
                             f"horizons {self.config.horizons}")
        self._alert_rows = np.array([self.h_steps.index(int(n)) + 1 if n else 0 for n in alert_steps], np.int64)
        s_cells, k, n, p = self.table.vertices.shape[:4]
        self._k, self._p = k, p
        # the single predictor's own set arrays (rows (step, k, piece) per speed cell), so both test the same sets
        self.predictor = TablePredictor(self.table, online_fallback=False)
        self.set_arrays = self.predictor.set_arrays
        bbox, scale, nscale = self.set_arrays[3], self.set_arrays[4], self.set_arrays[5]
        per_step = (bbox.reshape(s_cells, n, k * p, 4), scale.reshape(s_cells, n, k * p),
                    nscale.reshape(s_cells, n, k * p))
        self._step_union = _union_boxes(*per_step)          # (S, N, 4), (S, N), (S, N)
        idx = needed - 1
        self._cell_union = _union_boxes(per_step[0][:, idx].reshape(s_cells, -1, 4),
                                        per_step[1][:, idx].reshape(s_cells, -1),
                                        per_step[2][:, idx].reshape(s_cells, -1))
        self._world = np.ascontiguousarray(self.obstacles.vertices, dtype=float)
        if len(self.obstacles) == 0:
            self._world = np.zeros((0, 3, 2))
        self.counters = np.zeros(3, dtype=np.int64)
        if isinstance(self.vehicles, (int, np.integer)):
            ids = list(range(int(self.vehicles)))
        else:
            ids = list(self.vehicles)
        if len(set(ids)) != len(ids):
            raise ValueError("vehicle ids must be unique")
        self.ids: list[Hashable | None] = []
        self._slot: dict[Hashable, int] = {}
        self._alloc(0)
        self.add(ids)

    # ------------------------------------------------------------------ slots
    def _alloc(self, v: int) -> None:
        self._active = np.zeros(v, dtype=bool)
        self._has_anchor = np.zeros(v, dtype=bool)
        self._anchor_t = np.full(v, np.nan)
        self._anchor_state = np.full((v, 4), np.nan)
        self._posterior = np.tile(self.grid.base, (v, 1))
        self._prior = np.tile(self.grid.base, (v, 1))
        self._index = np.zeros(v, dtype=np.int64)
        self._alerts = AlertTracker(self.config.alerts, v, len(self.obstacles))

    def _grow(self, extra: int) -> None:
        k = len(self.points)
        self._active = np.concatenate([self._active, np.zeros(extra, dtype=bool)])
        self._has_anchor = np.concatenate([self._has_anchor, np.zeros(extra, dtype=bool)])
        self._anchor_t = np.concatenate([self._anchor_t, np.full(extra, np.nan)])
        self._anchor_state = np.concatenate([self._anchor_state, np.full((extra, 4), np.nan)])
        self._posterior = np.concatenate([self._posterior, np.tile(self.grid.base, (extra, 1))])
        self._prior = np.concatenate([self._prior, np.tile(self.grid.base, (extra, 1))])
        self._index = np.concatenate([self._index, np.zeros(extra, dtype=np.int64)])
        self.ids.extend([None] * extra)
        self._alerts.grow(extra)
        assert self._posterior.shape[1] == k

    def _forget(self, slots: np.ndarray) -> None:
        self._has_anchor[slots] = False
        self._anchor_t[slots] = np.nan
        self._anchor_state[slots] = np.nan
        self._posterior[slots] = self.grid.base
        self._prior[slots] = self.grid.base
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

    # ------------------------------------------------------------------ filter
    def posterior(self) -> np.ndarray:
        """``(V, K)`` current posteriors (copy)."""
        return self._posterior.copy()

    def _filter(self, t, state, sigma, live):
        """Vectorised :meth:`GridBayesFilter.update`; returns status, reason, dt, min_chi2 per slot."""
        v = len(t)
        status = np.full(v, IDLE, dtype=np.int8)
        reason = np.full(v, R_IDLE, dtype=np.uint8)
        dt = np.full(v, np.nan)
        min_chi2 = np.full(v, np.nan)
        finite = np.isfinite(t) & np.all(np.isfinite(state), axis=1) & np.all(np.isfinite(sigma), axis=1) & \
            np.all(sigma > 0, axis=1)
        bad = live & ~finite
        status[bad], reason[bad] = SKIPPED, R_NONFINITE
        good = live & finite
        start = good & ~self._has_anchor
        status[start], reason[start] = RESET, R_STARTED
        anchored = good & self._has_anchor
        with np.errstate(invalid="ignore"):
            d = t - self._anchor_t
        dt[anchored] = d[anchored]
        repeated = anchored & (d == 0)
        earlier = anchored & (d < 0)
        status[repeated], reason[repeated] = SKIPPED, R_REPEATED
        status[earlier], reason[earlier] = SKIPPED, R_EARLIER
        gap = anchored & (d > self.config.max_gap)
        status[gap], reason[gap] = RESET, R_GAP
        cand = np.flatnonzero(anchored & (d > 0) & (d <= self.config.max_gap))
        restart = start | gap
        for lo in range(0, cand.size, _BLOCK):      # blocks of vehicles keep the (n, K) temporaries in cache
            block = cand[lo:lo + _BLOCK]
            mm, upd, mc, overflow = self._bayes(block, d[block], state[block], sigma[block])
            min_chi2[block] = mc
            status[overflow], reason[overflow] = SKIPPED, R_RESIDUAL
            status[mm], reason[mm] = MODEL_MISMATCH, R_MISMATCH
            restart[mm] = True
            self._anchor_t[upd] = t[upd]
            self._anchor_state[upd] = state[upd]
            status[upd], reason[upd] = OK, R_NONE
        rs = np.flatnonzero(restart)
        if rs.size:
            self._posterior[rs] = self.grid.base
            self._prior[rs] = self.grid.base
            self._anchor_t[rs] = t[rs]
            self._anchor_state[rs] = state[rs]
            self._has_anchor[rs] = True
        return status, reason, dt, min_chi2

    def _bayes(self, rows, dt, state, sigma):
        """Bayes update of vehicle ``rows`` (anchored, ``0 < dt <= max_gap``).

        Returns (mismatched, updated, min chi2, rows with a non-finite residual: skipped, untouched).

        The CT step of every anchor for every grid point is one broadcast call of
        the model's step (component form, :meth:`CoordinatedTurn.step_components`);
        the chi-square adds the four components in order, as ``np.sum`` over the
        last axis does in the single filter.
        """
        anchor = self._anchor_state[rows]
        comps = tuple(anchor[:, i:i + 1] for i in range(4))                      # (n, 1) each
        predicted = self.model.step_components(comps, (self.points[None, :, 0],), dt[:, None])   # (n, K) each
        chi2 = None
        with np.errstate(over="ignore", invalid="ignore"):
            for i in range(4):
                term = ((state[:, i:i + 1] - predicted[i]) / sigma[:, i:i + 1]) ** 2
                chi2 = term if chi2 is None else chi2 + term
        allfinite = np.all(np.isfinite(chi2), axis=1)
        mc = np.where(allfinite, np.min(chi2, axis=1), np.nan)
        mismatch = allfinite & ~(mc <= self.config.mismatch_chi2)
        ok = allfinite & ~mismatch
        upd = rows[ok]
        if upd.size:
            with np.errstate(divide="ignore"):
                log_post = np.log(self._prior[upd]) - 0.5 * chi2[ok]
            log_post -= logsumexp(log_post, axis=-1, keepdims=True)
            post = np.exp(log_post)
            post /= post.sum(axis=-1, keepdims=True)
            self._posterior[upd] = post
            eps = self.config.epsilon
            self._prior[upd] = (1.0 - eps) * post + eps * self.grid.base
        return rows[mismatch], upd, mc, rows[~allfinite]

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
        limits = self.config.monitor_config()
        with np.errstate(invalid="ignore", over="ignore"):
            far = (np.abs(x) > limits.max_abs_position) | (np.abs(y) > limits.max_abs_position)
            fast = np.isfinite(vx) & np.isfinite(vy) & ~(np.hypot(vx, vy) <= limits.max_speed)
            loud = (sp > limits.max_abs_position) | (sv > limits.max_speed)
        status, reason, dt, min_chi2 = self._filter(t, state, sigma, live & ~far & ~fast & ~loud)
        # garbage never reaches the filter (the single monitor's order: position, velocity, noise)
        status[live & loud], reason[live & loud] = SKIPPED, R_NOISE
        status[live & fast], reason[live & fast] = SKIPPED, R_VELOCITY
        status[live & far], reason[live & far] = SKIPPED, R_POSITION

        has_input = (status == OK) | (status == RESET) | (status == MODEL_MISMATCH)
        weights = self._posterior
        mode = np.full(v, np.nan)
        mean = np.full(v, np.nan)
        rows = np.flatnonzero(has_input)
        if rows.size:
            w = weights[rows]
            mode[rows] = self.points[np.argmax(w, axis=1), 0]
            mean[rows] = w @ self.points[:, 0]

        speed = np.full(v, np.nan)
        cells = np.zeros(v, dtype=np.int64)
        _, heading, sp_all = self.model.pose(state[rows])
        speed[rows] = sp_all
        edges = self.table.speed_edges
        inside = (edges[0] <= sp_all) & (sp_all <= edges[-1])
        cells[rows] = np.clip(np.searchsorted(edges, sp_all, side="right") - 1, 0, len(edges) - 2)
        outside = rows[~inside]
        status[outside], reason[outside] = UNKNOWN, R_SPEED
        go = rows[inside]
        c = np.zeros(v)
        s = np.zeros(v)
        # math.cos/sin of each float heading, as the single predictor does (numpy's SIMD cos may differ by an ULP)
        c[rows] = [math.cos(a) for a in heading.tolist()]
        s[rows] = [math.sin(a) for a in heading.tolist()]

        n_h, n_o = len(self.h_steps), len(self.obstacles)
        prob = np.full((v, n_h, n_o), np.nan)
        within = np.full((v, n_h, n_o), np.nan) if self.config.within else np.empty((0, n_h, n_o))
        if go.size and n_o:
            fleet_predict(*self.set_arrays, *self._step_union, *self._cell_union, self._k, self._p,
                          self.steps_needed, self.at_row, np.asarray(self.h_steps, dtype=np.int64),
                          self.config.within, self._world, go, cells, np.ascontiguousarray(state[:, 0]),
                          np.ascontiguousarray(state[:, 2]), c, s,
                          weights, prob, within if self.config.within else prob, self.counters)
        elif go.size:
            prob[go] = 0.0
            if self.config.within:
                within[go] = 0.0
        threshold = self.config.threshold
        with np.errstate(invalid="ignore"):
            alarm = prob >= threshold
            alarm_within = within >= threshold if self.config.within else None
        use_within = self.config.within and self.config.alerts.question == "within"
        raw = raw_levels(within if use_within else prob, self._alert_rows, threshold)
        predicted = (status == OK) | (status == RESET) | (status == MODEL_MISMATCH)
        alert = self._alerts.update(np.where(live, t, np.nan), raw, predicted)   # IDLE slots untouched
        return FleetTick(t=t, index=index, status=status, reason_code=reason, dt=dt, min_chi2=min_chi2,
                         speed=speed, probability=prob, probability_within=within if self.config.within else None,
                         alarm=alarm, alarm_within=alarm_within, input_mode=mode, input_mean=mean,
                         horizons=self.config.horizons, obstacles=tuple(self.obstacles.names),
                         max_gap=self.config.max_gap, mismatch_chi2=self.config.mismatch_chi2,
                         speed_range=(edges[0], edges[-1]), alert=alert, alert_raw=raw)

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

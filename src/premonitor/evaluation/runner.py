"""Running the protocol: one filter pass per segment, both predictors at ``t0``.

Per segment: the grid filter (the monitor's, as built by
:func:`~premonitor.monitor.factory.build_monitor`) takes the 8 s of history
without predicting, then a copy of it goes to each predictor's
:class:`~premonitor.monitor.Monitor` for the ``t0`` tick, so both predictors see
exactly the same posterior.  All ``H x D`` obstacles of the segment are one
obstacle set; the entry for (horizon ``j``, distance ``k``) is read at
``probability[j, j * D + k]``.

A tick that is not a prediction (status UNKNOWN, no probability) counts as an
alarm ("not known to be safe") and is counted separately.

Timing: every ``predict()`` call at ``t0`` is timed with ``perf_counter``
(all horizons and obstacles in one call); in addition each horizon is timed
alone with its distance-0 obstacle (the paper's Table II reports per horizon),
using a separate sampler so the timed calls do not change the results.
"""

from __future__ import annotations

import copy
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from premonitor.estimation.grid import InputGrid
from premonitor.evaluation.protocol import ProtocolConfig, SegmentInputs
from premonitor.geometry.obstacles import ObstacleSet
from premonitor.io.track import Track
from premonitor.monitor.base import Status
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.monitor.monitor import Monitor
from premonitor.prediction.base import PredictionStatus, predict_for_measurement
from premonitor.prediction.sampling import SamplingPredictor

METHODS = ("reach", "sampling")


class TimedPredictor:
    """Wraps a predictor and records the wall time of every ``predict()`` call."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.name = inner.name
        self.h = inner.h
        self.accepts_measurement_sigma = getattr(inner, "accepts_measurement_sigma", False)
        self.times: list[float] = []

    def predict(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return self.inner.predict(*args, **kwargs)
        finally:
            self.times.append(time.perf_counter() - start)


@dataclass
class SegmentResult:
    """Both predictors' answers for one segment (arrays are ``(H, D)``)."""

    inputs: SegmentInputs
    probability: dict[str, np.ndarray]          # method -> at-horizon figure (NaN if no prediction)
    probability_within: dict[str, np.ndarray]
    status: dict[str, str]
    posterior: np.ndarray
    history_events: dict[str, int]
    input_mode: float
    clearance: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)   # margin methods
    reason: dict[str, str] = field(default_factory=dict)                              # why not OK

    def alarm(self, method: str, threshold: float, within: bool = False) -> np.ndarray:
        """``(H, D)`` alarms; a missing prediction is an alarm."""
        p = (self.probability_within if within else self.probability)[method]
        return ~(p < threshold)   # NaN -> True


@dataclass
class EvaluationRun:
    """Everything measured by :func:`run_protocol`."""

    config: ProtocolConfig
    settings: MonitorSettings
    segments: list[SegmentResult]
    predict_times: dict[str, list[float]]                       # method -> seconds per t0 call
    predict_times_per_horizon: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    wall_time: float = 0.0
    methods: tuple[str, ...] = METHODS
    #: seconds of the reach ``predict()`` calls answered by online computation (speed outside the table),
    #: kept apart from ``predict_times["reach"]`` (table lookups only)
    fallback_times: list[float] = field(default_factory=list)
    fallback_times_per_horizon: dict[str, list[float]] = field(default_factory=dict)


def _feed_filter(filt, track: Track, i: int) -> str:
    """One history measurement into the filter, as :meth:`Monitor.update` converts it (no prediction)."""
    model = filt.model
    x, y, vx, vy = (float(track.x[i]), float(track.y[i]), float(track.vx[i]), float(track.vy[i]))
    state = model.state_from_track(x, y, vx, vy)
    sp = None if track.sigma_position is None else float(track.sigma_position[i])
    sv = None if track.sigma_velocity is None else float(track.sigma_velocity[i])
    return filt.update(float(track.t[i]), state, _noise(filt, model, sp, sv, float(np.hypot(vx, vy)))).event.value


def _noise(filt, model, sp, sv, speed):
    if sp is None and sv is None:
        return None
    default = filt.config.measurement_noise
    sp = default[0] if sp is None else sp
    sv = default[1] if sv is None else sv
    return model.noise_from_track(sp, sv, speed)


def run_protocol(tracks: list[Track], prepared: list[SegmentInputs], table_predictor, config: ProtocolConfig,
                 settings: MonitorSettings | None = None, progress: bool | None = None,
                 extra_methods: tuple[str, ...] = (), predictors_for=None) -> EvaluationRun:
    """Run both predictors on every prepared segment.

    Parameters
    ----------
    tracks : list of Track
        The resampled tracks the segments index into.
    prepared : list of SegmentInputs
        From :func:`~premonitor.evaluation.protocol.prepare_segments`.
    table_predictor : TablePredictor
        The reach-table predictor (its grid is the filter's grid).
    config : ProtocolConfig
    settings : MonitorSettings, optional
        Filter and alarm settings (default: the paper's, eps 0.3, theta 0.95,
        100 samples per grid point, seed ``config.seed``).
    progress : bool, optional
        tqdm bar on stderr (default: only on a terminal).
    extra_methods : tuple of str
        More methods to score beside reach and sampling (e.g. the baselines);
        ``predictors_for(method, track_index)`` gives each one's predictor for
        a flight (a fitted method's is fitted without that flight's fold).
    """
    from tqdm import tqdm
    settings = settings or MonitorSettings(epsilon=0.3, threshold=0.95, samples_per_point=100, seed=config.seed,
                                           horizons=tuple(config.horizons), h=config.h)
    if abs(table_predictor.h - config.h) > 1e-12:
        raise ValueError(f"table step {table_predictor.h} s differs from the protocol step {config.h} s")
    grid = InputGrid(table_predictor.grid_points)
    forward = table_predictor.forward_model
    predictors = {"reach": TimedPredictor(table_predictor),
                  "sampling": TimedPredictor(SamplingPredictor(forward, config.h, settings.samples_per_point,
                                                               settings.seed))}
    timing_sampler = SamplingPredictor(forward, config.h, settings.samples_per_point, settings.seed + 7919)
    per_h = {m: {f"{v:g}": [] for v in config.horizons} for m in METHODS}
    fallback_per_h = {f"{v:g}": [] for v in config.horizons}
    fallback_times: list[float] = []
    methods = METHODS + tuple(m for m in extra_methods if m not in METHODS)
    H, D = len(config.horizons), len(config.distances)
    steps = config.horizon_steps
    show = sys.stderr.isatty() if progress is None else progress
    results = []
    start = time.perf_counter()
    for item in tqdm(prepared, desc="evaluate", unit="segment", disable=not show, file=sys.stderr):
        seg = item.segment
        track = tracks[seg.track_index]
        base = build_monitor(item.obstacles.obstacles, settings, grid=grid, predictor=predictors["reach"])
        events: dict[str, int] = {}
        for i in range(seg.i0 - config.history_steps, seg.i0):
            ev = _feed_filter(base.filter, track, i)
            events[ev] = events.get(ev, 0) + 1
        sp = None if track.sigma_position is None else float(track.sigma_position[seg.i0])
        sv = None if track.sigma_velocity is None else float(track.sigma_velocity[seg.i0])
        row = (float(track.t[seg.i0]), float(track.x[seg.i0]), float(track.y[seg.i0]), float(track.vx[seg.i0]),
               float(track.vy[seg.i0]), sp, sv)
        prob, prob_w, status, clearance, reason = {}, {}, {}, {}, {}
        posterior, mode = None, float("nan")
        for method in methods:
            pred = predictors[method] if method in predictors else predictors_for(method, seg.track_index)
            mon = Monitor(copy.deepcopy(base.filter), pred, item.obstacles.obstacles, base.config)
            tick = mon.update(*row)
            status[method] = tick.status.value
            if tick.reason:
                reason[method] = tick.reason
            if method == "reach" and tick.predictor.endswith(PredictionStatus.ONLINE_FALLBACK.value):
                fallback_times.append(predictors["reach"].times.pop())
            if hasattr(pred, "clearance") and tick.posterior is not None:
                D_ = len(config.distances)
                ca, cw = pred.clearance(mon.filter.model.state_from_track(*row[1:5]), grid.points, tick.posterior,
                                        item.obstacles.obstacles, tuple(steps))
                clearance[method] = (np.stack([ca[j, j * D_:(j + 1) * D_] for j in range(H)]),
                                     np.stack([cw[j, j * D_:(j + 1) * D_] for j in range(H)]))
            if tick.probability is None:
                prob[method] = np.full((H, D), np.nan)
                prob_w[method] = np.full((H, D), np.nan)
            else:
                prob[method] = np.stack([tick.probability[j, j * D:(j + 1) * D] for j in range(H)])
                prob_w[method] = np.stack([tick.probability_within[j, j * D:(j + 1) * D] for j in range(H)])
            if posterior is None and tick.posterior is not None:
                posterior = tick.posterior
                mode = float(tick.input_mode[0]) if tick.input_mode else float("nan")
        # per-horizon timing, one obstacle (distance index 0), paper Table II style
        if posterior is not None:
            state = base.filter.model.state_from_track(*row[1:5])
            sigma = (base.config.sigma_position if sp is None else sp,      # as the monitor hands them on
                     base.config.sigma_velocity if sv is None else sv)
            for j, n in enumerate(steps):
                one = ObstacleSet((item.obstacles.obstacles.obstacles[item.obstacles.index(j, 0)],))
                for method, pred in (("reach", table_predictor), ("sampling", timing_sampler)):
                    t = time.perf_counter()
                    answer = predict_for_measurement(pred, state, grid.points, posterior, one, (n,),
                                                     measurement_sigma=sigma)
                    key = f"{config.horizons[j]:g}"
                    if method == "reach" and answer.status is PredictionStatus.ONLINE_FALLBACK:
                        fallback_per_h[key].append(time.perf_counter() - t)
                    else:
                        per_h[method][key].append(time.perf_counter() - t)
        results.append(SegmentResult(item, prob, prob_w, status,
                                     np.full(len(grid), np.nan) if posterior is None else posterior, events, mode,
                                     clearance, reason))
    wall = time.perf_counter() - start
    return EvaluationRun(config, settings, results, {m: list(predictors[m].times) for m in METHODS}, per_h, wall,
                         methods, fallback_times, fallback_per_h)


def is_unknown(status: str) -> bool:
    return status in (Status.UNKNOWN.value, Status.SKIPPED.value)

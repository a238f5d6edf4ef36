"""The unselected placement and the encounters: the monitor run along every flight, tick by tick.

The paper's placement (:mod:`premonitor.evaluation.protocol`) puts each obstacle
on the realised future position or beside it, so it is chosen from the
outcome.  Here nothing is chosen from the outcome:

* **Filter.** One grid filter runs along each whole flight (as ``replay``
  would); its posterior after each measurement is what every method uses.
* **Ticks.** Every row with 8 s of gap-free history before it and a gap-free
  longest horizon after it (speed >= ``min_speed`` throughout) is a tick,
  whatever its heading change (``kind`` straight / curved / other, by the
  protocol's thresholds).
* **Unselected obstacles.** Per tick and horizon ``T``, ``per_horizon`` 5 x 5 m
  squares centred at ``p0 + v0 T + r (cos a, sin a)``: the constant-velocity
  prediction from the measurement at ``t0``, ``a`` uniform, ``r`` uniform on
  ``[0, R]`` with ``R = radius_min + radius_per_distance * speed * T`` (so the
  density falls off as ``1/r`` around the straight-line guess), drawn from
  ``default_rng([seed, 2, track, row])``.  Ground truth as in the protocol: the
  true position at ``t0 + T`` in the square (at the horizon), or any true
  position at steps ``1..N`` (within the horizon).
* **Encounters.** Every ``encounter_spacing`` seconds along a flight, a square on
  the true path and one ``d`` metres to the side for each ``beside``
  distance.  Each is watched at the ticks of the ``window`` seconds before the
  vehicle first enters it (reached) or before its closest approach (never
  reached within the window and one longest horizon after it).  The alarm at a
  tick is "any horizon alarms within the horizon" (and, per horizon, that
  horizon's within-horizon alarm).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from premonitor.estimation.grid import InputGrid
from premonitor.evaluation.protocol import CURVED, STRAIGHT, ProtocolConfig, headings
from premonitor.evaluation.scoring import Encounters, ScoreSet
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.geometry.tests import points_in_convex_polygons
from premonitor.io.track import Track
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.prediction.base import PredictionStatus, predict_for_measurement

OTHER = "other"


@dataclass(frozen=True)
class UnselectedConfig:
    """Constants of the unselected placement and the encounters (see the module docstring)."""

    per_horizon: int = 24
    radius_min: float = 10.0
    radius_per_distance: float = 0.5
    encounter_spacing: float = 2.0
    window: float = 10.0
    beside: tuple[float, ...] = (10.0, 20.0, 50.0)

    def to_dict(self) -> dict:
        return {"obstacles_per_horizon": self.per_horizon, "radius_min_m": self.radius_min,
                "radius_per_distance": self.radius_per_distance, "encounter_spacing_s": self.encounter_spacing,
                "encounter_window_s": self.window, "encounter_beside_m": list(self.beside)}


@dataclass
class TrackPass:
    """The filter run along one flight."""

    posterior: np.ndarray      # (n, K), NaN where the measurement was skipped
    events: list[str]
    history_ok: np.ndarray     # (n,) bool: 8 s gap-free history up to this row
    tick: np.ndarray           # (n,) bool: also a gap-free longest horizon after it
    kind: np.ndarray           # (n,) str


@dataclass
class StreamRun:
    """Everything :func:`run_stream` measured."""

    scores: ScoreSet
    encounters: Encounters
    ticks: list[tuple[int, int]]                  # (track, row) of each tick with a prediction
    tick_obstacles: list[np.ndarray]              # per tick: (O, V, 2) unselected obstacles (horizon-major)
    passes: list[TrackPass]
    status: dict[str, dict[str, int]] = field(default_factory=dict)
    unknown_reasons: dict[str, dict[str, int]] = field(default_factory=dict)
    predict_seconds: dict[str, float] = field(default_factory=dict)
    wall_time: float = 0.0


def _gap_free(track: Track, config: ProtocolConfig) -> tuple[np.ndarray, np.ndarray]:
    n = len(track)
    finite = np.isfinite(track.t) & np.isfinite(track.x) & np.isfinite(track.y) & \
        np.isfinite(track.vx) & np.isfinite(track.vy)
    speed = np.hypot(track.vx, track.vy)
    good = finite & (np.nan_to_num(speed) >= config.min_speed)
    joined = np.zeros(n, dtype=bool)
    joined[1:] = np.abs(np.diff(track.t) - config.h) <= 1e-6
    return good, joined


def run_filter(track: Track, settings: MonitorSettings, grid: InputGrid, config: ProtocolConfig) -> TrackPass:
    """Run the monitor's grid filter along the whole ``track``; mark the ticks."""
    from premonitor.evaluation.runner import _noise
    dummy = ObstacleSet((square(0.0, 0.0, 1.0),))
    filt = build_monitor(dummy, settings, grid=grid, predictor=_NoPredictor(settings.h)).filter
    model = filt.model
    n, k = len(track), len(grid)
    posterior = np.full((n, k), np.nan)
    events = []
    for i in range(n):
        state = model.state_from_track(float(track.x[i]), float(track.y[i]), float(track.vx[i]), float(track.vy[i]))
        sp = None if track.sigma_position is None else float(track.sigma_position[i])
        sv = None if track.sigma_velocity is None else float(track.sigma_velocity[i])
        update = filt.update(float(track.t[i]), state,
                             _noise(filt, model, sp, sv, float(np.hypot(track.vx[i], track.vy[i]))))
        events.append(update.event.value)
        if update.posterior is not None and update.event.value not in ("skipped_nonfinite", "skipped_not_later"):
            posterior[i] = update.posterior
    good, joined = _gap_free(track, config)
    hist, nmax = config.history_steps, config.max_steps
    history_ok = np.zeros(n, dtype=bool)
    tick = np.zeros(n, dtype=bool)
    kind = np.full(n, OTHER, dtype=object)
    psi = headings(track)
    run_good = np.concatenate([[0], np.cumsum(good)])
    run_join = np.concatenate([[0], np.cumsum(joined)])
    for i in range(hist, n):
        a = i - hist
        if run_good[i + 1] - run_good[a] == hist + 1 and run_join[i + 1] - run_join[a + 1] == hist:
            history_ok[i] = np.isfinite(posterior[i]).all()
        b = i + nmax + 1
        if history_ok[i] and b <= n and run_good[b] - run_good[i] == nmax + 1 and \
                run_join[b] - run_join[i + 1] == nmax:
            tick[i] = True
            deg = math.degrees(float(np.max(np.abs(psi[i + 1:b] - psi[i]))))
            kind[i] = STRAIGHT if deg <= config.straight_max_deg else CURVED if deg >= config.curved_min_deg else OTHER
    return TrackPass(posterior, events, history_ok, tick, kind)


@dataclass
class _NoPredictor:
    """Stands in for a predictor when only the filter of :func:`build_monitor` is wanted."""

    h: float
    name: str = "none"
    grid_points = None

    def predict(self, *args, **kwargs):  # pragma: no cover - never called
        raise RuntimeError("not a predictor")


def unselected_obstacles(track: Track, i0: int, track_index: int, config: ProtocolConfig,
                         placement: UnselectedConfig) -> np.ndarray:
    """``(H, M, 2)`` centres of the unselected squares of tick ``i0`` (see the module docstring)."""
    rng = np.random.default_rng([config.seed, 2, track_index, i0])
    p0 = np.array([track.x[i0], track.y[i0]])
    v0 = np.array([track.vx[i0], track.vy[i0]])
    speed = float(np.hypot(*v0))
    out = np.empty((len(config.horizons), placement.per_horizon, 2))
    for j, horizon in enumerate(config.horizons):
        radius = placement.radius_min + placement.radius_per_distance * speed * horizon
        r = rng.uniform(0.0, radius, placement.per_horizon)
        a = rng.uniform(0.0, 2 * math.pi, placement.per_horizon)
        out[j] = p0 + v0 * horizon + np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
    return out


def _squares(centres: np.ndarray, side: float) -> np.ndarray:
    """``(O, 4, 2)`` axis-aligned squares (counter-clockwise) around ``centres (O, 2)``."""
    half = side / 2
    corners = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    return centres[:, None, :] + corners[None]


@dataclass
class _Encounter:
    track: int
    kind: str
    vertices: np.ndarray    # (4, 2)
    reached: bool
    arrival_row: int        # first row inside, or the reference row
    arrival_t: float
    window: list[int]       # rows of the watching ticks


def plan_encounters(track: Track, track_index: int, tp: TrackPass, config: ProtocolConfig,
                    placement: UnselectedConfig) -> list[_Encounter]:
    """Encounter obstacles of one flight (see the module docstring); only fully watchable ones are kept."""
    n = len(track)
    step = max(1, int(round(placement.encounter_spacing / config.h)))
    w = int(round(placement.window / config.h))
    nmax = config.max_steps
    good, joined = _gap_free(track, config)
    out = []
    rng = np.random.default_rng([config.seed, 3, track_index])
    for a in range(w, n, step):
        if not (good[a] and tp.history_ok[a - w:a].all()):
            continue
        p = np.array([track.x[a], track.y[a]])
        v = np.array([track.vx[a], track.vy[a]])
        left = np.array([-v[1], v[0]]) / np.hypot(*v)
        centres = [("on_path", p)] + [(f"beside_{d:g}m", p + rng.choice([-1.0, 1.0]) * d * left)
                                      for d in placement.beside]
        for kind, c in centres:
            verts = _squares(c[None], config.obstacle_side)[0]
            lo, hi = a - w + 1, min(n, a + nmax + 1)
            if not (good[a - w:hi].all() and joined[a - w + 1:hi].all()) or hi - a < nmax + 1:
                continue
            pts = np.stack([track.x[lo:hi], track.y[lo:hi]], axis=-1)
            inside = points_in_convex_polygons(pts, verts[None])[:, 0]
            if inside.any():
                first = lo + int(np.argmax(inside))
                window = [i for i in range(first - w, first) if i >= 0 and tp.history_ok[i]]
                if len(window) < w:
                    continue
                out.append(_Encounter(track_index, kind, verts, True, first, float(track.t[first]), window))
            else:
                out.append(_Encounter(track_index, kind, verts, False, a, float(track.t[a]), list(range(a - w, a))))
    return out


def run_stream(tracks: list[Track], predictors_for, methods, config: ProtocolConfig, settings: MonitorSettings,
               grid: InputGrid, fold_of: dict[int, int], placement: UnselectedConfig = UnselectedConfig(),
               progress: bool | None = None, passes: list[TrackPass] | None = None) -> StreamRun:
    """Score every method on the unselected placement and the encounters.

    ``predictors_for(method, track_index)`` returns the predictor to use on that
    flight (fitted methods: one fitted without the flight's fold).
    """
    import sys
    from tqdm import tqdm
    start = time.perf_counter()
    H, M = len(config.horizons), placement.per_horizon
    steps = config.horizon_steps
    passes = passes or [run_filter(t, settings, grid, config) for t in tracks]
    plans = [plan_encounters(t, ti, passes[ti], config, placement) for ti, t in enumerate(tracks)]
    enc_all = [e for plan in plans for e in plan]
    enc_index = {id(e): i for i, e in enumerate(enc_all)}
    wmax = int(round(placement.window / config.h))
    enc_alarm = {m: np.zeros((len(enc_all), wmax, H), dtype=bool) for m in methods}
    enc_times = np.full((len(enc_all), wmax), np.nan)
    rows = {k: [] for k in ("h", "track", "tick", "obstacle", "kind", "at", "within")}
    prob = {m: {"at_horizon": [], "within_horizon": []} for m in methods}
    clear = {m: {"at_horizon": [], "within_horizon": []} for m in methods}
    status = {m: {} for m in methods}
    reasons = {m: {} for m in methods}
    seconds = {m: 0.0 for m in methods}
    ticks, tick_obstacles = [], []
    points = grid.points
    show = sys.stderr.isatty() if progress is None else progress
    total = sum(int(p.history_ok.sum()) for p in passes)
    bar = tqdm(total=total, desc="unselected", unit="tick", disable=not show, file=sys.stderr)
    for ti, track in enumerate(tracks):
        tp = passes[ti]
        active: dict[int, list] = {}
        for e in plans[ti]:
            for slot, i in enumerate(e.window):
                active.setdefault(i, []).append((e, slot))
        model = None
        for i in np.flatnonzero(tp.history_ok):
            bar.update(1)
            is_tick = bool(tp.tick[i])
            if not is_tick and i not in active:
                continue
            blocks = []
            if is_tick:
                centres = unselected_obstacles(track, i, ti, config, placement).reshape(-1, 2)
                blocks.append(_squares(centres, config.obstacle_side))
            enc_here = active.get(i, [])
            if enc_here:
                blocks.append(np.stack([e.vertices for e, _ in enc_here]))
            verts = np.concatenate(blocks)
            obstacles = ObstacleSet(tuple(_polygon(v) for v in verts))
            n_unsel = H * M if is_tick else 0
            state = None
            for method in methods:
                pred = predictors_for(method, ti)
                if model is None:
                    model = vehicle_model(pred)
                if state is None:
                    state = model.state_from_track(float(track.x[i]), float(track.y[i]), float(track.vx[i]),
                                                   float(track.vy[i]))
                t = time.perf_counter()
                sigma = (None if track.sigma_position is None else float(track.sigma_position[i]),
                         None if track.sigma_velocity is None else float(track.sigma_velocity[i]))
                at, within, st, why = _predict(pred, state, points, tp.posterior[i], obstacles, steps, sigma)
                seconds[method] += time.perf_counter() - t
                if is_tick:
                    status[method][st] = status[method].get(st, 0) + 1
                    if why:
                        reasons[method][why] = reasons[method].get(why, 0) + 1
                    idx = np.arange(H)[:, None] * M + np.arange(M)[None, :]
                    prob[method]["at_horizon"].append(np.take_along_axis(at, idx, axis=1).ravel())
                    prob[method]["within_horizon"].append(np.take_along_axis(within, idx, axis=1).ravel())
                    if hasattr(pred, "clearance"):
                        ca, cw = pred.clearance(state, points, tp.posterior[i], obstacles, steps)
                        clear[method]["at_horizon"].append(np.take_along_axis(ca, idx, axis=1).ravel())
                        clear[method]["within_horizon"].append(np.take_along_axis(cw, idx, axis=1).ravel())
                for o, (e, slot) in enumerate(enc_here):
                    enc_alarm[method][enc_index[id(e)], slot] = ~(within[:, n_unsel + o] < settings.threshold)
            for e, slot in enc_here:
                enc_times[enc_index[id(e)], slot] = float(track.t[i])
            if is_tick:
                truth_at, truth_within = _truth(track, i, steps, verts[:n_unsel].reshape(H, M, -1, 2))
                ticks.append((ti, int(i)))
                tick_obstacles.append(verts[:n_unsel])
                rows["h"].append(np.repeat(np.arange(H), M))
                rows["track"].append(np.full(H * M, ti))
                rows["tick"].append(np.full(H * M, len(ticks) - 1))
                rows["obstacle"].append(np.arange(H * M))
                rows["kind"].append(np.full(H * M, tp.kind[i], dtype=object))
                rows["at"].append(truth_at.ravel())
                rows["within"].append(truth_within.ravel())
    bar.close()
    cat = lambda parts, dtype=float: np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)  # noqa: E731
    track_idx = cat(rows["track"], int).astype(int)
    scores = ScoreSet(tuple(config.horizons), cat(rows["h"], int).astype(int), track_idx,
                      np.array([fold_of.get(int(t), 0) for t in track_idx], dtype=int),
                      cat(rows["tick"], int).astype(int), cat(rows["obstacle"], int).astype(int),
                      cat(rows["kind"], object), {"at_horizon": cat(rows["at"], bool).astype(bool),
                                                  "within_horizon": cat(rows["within"], bool).astype(bool)},
                      {m: {q: cat(v) for q, v in d.items()} for m, d in prob.items()},
                      {m: {q: cat(v) for q, v in d.items()} for m, d in clear.items() if d["at_horizon"]},
                      tuple(steps))
    enc_track = np.array([e.track for e in enc_all], dtype=int)
    encounters = Encounters(np.array([e.reached for e in enc_all], dtype=bool),
                            np.array([e.arrival_t for e in enc_all], dtype=float), enc_times, enc_track,
                            np.array([fold_of.get(int(t), 0) for t in enc_track], dtype=int),
                            np.array([e.kind for e in enc_all], dtype=object),
                            {m: a.any(axis=2) for m, a in enc_alarm.items()}, horizons=tuple(config.horizons),
                            alarms_per_horizon=enc_alarm)
    return StreamRun(scores, encounters, ticks, tick_obstacles, passes, status, reasons, seconds,
                     time.perf_counter() - start)


def vehicle_model(pred):
    """The vehicle model of a predictor (reach/sampling: its forward model's; baselines: their own)."""
    if hasattr(pred, "forward_model"):
        return pred.forward_model.model
    return pred.model


def _polygon(vertices):
    from premonitor.geometry.obstacles import ConvexPolygon
    return ConvexPolygon(vertices)


def _predict(pred, state, points, weights, obstacles, steps, sigma=None):
    """``(at, within, status, reason)``; a failure or UNKNOWN is NaN (an alarm), never safe.

    ``sigma``: the row's (sigma_position, sigma_velocity), handed to noise-aware predictors.
    """
    shape = (len(steps), len(obstacles))
    if not np.isfinite(weights).all():
        return np.full(shape, np.nan), np.full(shape, np.nan), "UNKNOWN", "no posterior"
    try:
        p = predict_for_measurement(pred, state, points, weights, obstacles, tuple(steps), measurement_sigma=sigma)
    except Exception as exc:  # a predictor failure must never read as SAFE
        return np.full(shape, np.nan), np.full(shape, np.nan), "UNKNOWN", f"predictor failed: {exc}"
    if p.status is PredictionStatus.UNKNOWN:
        return p.at_horizon, p.within_horizon, "UNKNOWN", p.detail
    label = "OK" if p.status is PredictionStatus.OK else p.status.value
    return p.at_horizon, p.within_horizon, label, (p.detail if p.status is not PredictionStatus.OK else "")


def _truth(track: Track, i0: int, steps, verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(H, M)`` truth at / within the horizon for obstacles ``verts (H, M, V, 2)`` of their own horizon."""
    H, M = verts.shape[:2]
    nmax = max(steps)
    future = np.stack([track.x[i0 + 1:i0 + nmax + 1], track.y[i0 + 1:i0 + nmax + 1]], axis=-1)
    inside = points_in_convex_polygons(future, verts.reshape(H * M, -1, 2)).reshape(nmax, H, M)
    at = np.stack([inside[n - 1, j] for j, n in enumerate(steps)])
    within = np.stack([inside[:n, j].any(axis=0) for j, n in enumerate(steps)])
    return at, within


def calibration_residuals(tracks: list[Track], passes: list[TrackPass], model, grid: InputGrid,
                          config: ProtocolConfig):
    """Constant-turn residuals (m) at every tick of every flight, for split-conformal fits.

    Fitted at every step ``1..N`` of the longest horizon, not only at the horizons: the monitor asks
    predictors for every step (alert levels, time to violation), and a margin missing for a step would
    make the predictor fail there.
    """
    from premonitor.evaluation.methods import Calibration
    from premonitor.prediction.baselines import ConstantTurnPredictor
    ct = ConstantTurnPredictor(model, config.h)
    nmax = max(config.horizon_steps)
    steps = range(1, nmax + 1)
    cal = Calibration()
    for ti, (track, tp) in enumerate(zip(tracks, passes)):
        at = {n: [] for n in steps}
        within = {n: [] for n in steps}
        for i in np.flatnonzero(tp.tick):
            state = model.state_from_track(float(track.x[i]), float(track.y[i]), float(track.vx[i]),
                                           float(track.vy[i]))
            path = ct.path(state, grid.points, tp.posterior[i], nmax)
            true = np.stack([track.x[i + 1:i + nmax + 1], track.y[i + 1:i + nmax + 1]], axis=-1)
            err = np.hypot(*(path - true).T)
            for n in steps:
                at[n].append(err[n - 1])
                within[n].append(err[:n].max())
        cal.at[ti] = {n: np.asarray(v, dtype=float) for n, v in at.items()}
        cal.within[ti] = {n: np.asarray(v, dtype=float) for n, v in within.items()}
    return cal

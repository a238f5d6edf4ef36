"""Calibrating the fixed-wing forward model from flight logs (``premonitor calibrate``).

From tracks resampled to the table step ``h`` (speed >= ``min_speed``):

* per-step turn rate ``Omega_i = wrap(psi_{i+1} - psi_i) / h`` (velocity heading),
  bank ``phi_i = atan(Omega_i v_i / g)``, roll rate ``|phi_{i+1} - phi_i| / h``;
* per-step velocity change beyond the turn, ``v_{i+1} - R(Omega_i h) v_i`` (speed change
  and slip), largest component;
* prediction windows: every row ``i0`` with ``N`` steps after it; the turn rate at
  ``i0`` is the grid point nearest ``Omega_{i0-1}`` (what the filter's likelihood of the
  last step favours); ``dev_n = |Omega_{i0+n-1} - Omega_0|``, ``n = 1..N``.

Fits (split conformal, finite sample): with ``m`` scores, the ``ceil((m + 1) c)``-th
smallest is a ``c``-coverage bound for a new exchangeable score.  Ticks of one
flight are not exchangeable, so coverage is reported on held-out flights
(``folds``: flights dealt round-robin into K folds; each fold is predicted from
the others).  The physical limits (bank limit, roll rate, per-step velocity
change) are the larger of the autopilot's limit given and the data's
``coverage`` quantile.  The band is a profile laid over the per-step ``coverage`` quantiles of
``max_{m <= n} dev_m``, then scaled by the conformal quantile of the windows'
scores ``max_n dev_n / b_n`` (so a whole window lies inside the band with the
stated coverage).  The profile ``b_n = B - (B - b_1) r^(n - 1)`` fits the concave quantile
curves the data show (fast early, saturating).  The speed band ``a_n`` is fitted the same way to the speed
changes ``|v_{i0+n} - v_{i0}|``; the accumulated per-step velocity disturbance
is the one given (default 0).  For comparison the per-step rate that an
accumulated disturbance would need, ``max_n |v_{i0+n} - v_{i0}| / (n sqrt 2)``,
is reported too.  The speed band is fitted at ``max(c, 0.99)``: like the bank and roll limits it is an
assumption of both modes (not counted in ``q``), and so is the manoeuvre mode's distance band, the
steady distance band's profile scaled at that coverage (``manoeuvre_distance_scale``); their held-out
coverage is reported.

The steady mode also bounds the heading turned beyond the constant turn,
``|h sum_{m <= n} (Omega_{i0+m-1} - Omega_0)| <= c_n = f_psi h (b_1 + ... + b_n)``, and the distance flown
beyond the initial speed's, ``|h sum_{m <= n} (v_{i0+m} - v_{i0})| <= E_n = f_d h (a_1 + ... + a_n)``
(turn-rate and speed deviations rarely stay at their bands' edges for long: on ALFA the 99 % heading
deviation is about 0.75 of the per-step band's worst case, the 90 % one about 0.55).  The fractions are
the ``coverage`` quantiles of the windows' ratios ``max_n dev_n / (h sum b)``; a window is *steady* when
all three (turn rate, heading, distance) are inside, and one conformal scale applies to the largest of the
three normalised scores, so a whole window is steady with the stated coverage.  The manoeuvre
probability is the probability that a window is not steady, ``1 - c`` by the conformal guarantee, or the
Wilson upper bound of the fitting flights' exceedance rate if that is larger.

Mode-aware manoeuvre probabilities (``mode_aware``, ``premonitor calibrate --mode-aware``): the windows
are split by the class of their grid point, *straight* (``|Omega_0| < turning_threshold``) or *turning*,
and each class gets its own probability of leaving the steady mode, the one-sided Clopper-Pearson upper
bound (:func:`clopper_pearson_upper`, 97.5 %) of its exceedance count: a finite-sample statement per class
(a Mondrian split: conditional on the class, not marginal).  ``premonitor calibrate`` takes the larger of
the bound on the fitting windows and the bound on the held-out windows of its folds (each fold's windows
against a fit on the other folds), since the fitting windows' own count is optimistic for the bands fitted
on them.

Per-horizon steady bands (``premonitor calibrate --per-horizon-bands``, :func:`fit_horizons`): each shorter horizon
``H`` gets its own steady bands, :func:`fit` on the windows truncated at ``H`` steps with the whole window's speed band
(``speed_from``), so the sets up to ``H`` are not as wide as the whole window's one conformal scale makes them; the
per-step manoeuvre probability then counts the windows that left, for some step ``m <= n``, the band of ``m``'s own
horizon by step ``m`` (:func:`left_own_band`; docs/forward-model.md, "Per-horizon steady bands").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from premonitor import libm
from premonitor.models.fixedwing import GRAVITY, FixedWingForwardModel, FixedWingParameters



SPEED_COVERAGE = 0.99
"""Coverage at which the speed band and the manoeuvre mode's distance band are fitted (or the
calibration's, if higher): they are assumptions of the bound, not counted in the manoeuvre probability."""


MIN_SPEED_BAND = 0.01
"""Smallest fitted speed band (m/s): far below any real track's (ALFA: 1-8 m/s), far above rounding."""


def conformal_quantile(scores: np.ndarray, coverage: float) -> float:
    """The ``ceil((m + 1) coverage)``-th smallest of ``m`` scores (``inf`` if that exceeds ``m``)."""
    scores = np.sort(np.asarray(scores, dtype=float))
    m = scores.size
    rank = math.ceil((m + 1) * coverage)
    return float(scores[rank - 1]) if 1 <= rank <= m else math.inf


def wilson_bounds(hits: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval (lower, upper) of a proportion ``hits / n``."""
    if n == 0:
        return 0.0, 1.0
    p = hits / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(centre - half, 0.0), min(centre + half, 1.0)


def clopper_pearson_upper(hits: int, n: int, confidence: float = 0.975) -> float:
    """One-sided Clopper-Pearson upper bound of a proportion ``hits / n``: with probability at least
    ``confidence`` over the sample, the true proportion is at most this (1 when ``n`` is 0 or ``hits = n``)."""
    if n <= 0 or hits >= n:
        return 1.0
    from scipy.stats import beta
    return float(beta.ppf(confidence, hits + 1, n - hits))


def class_counts(straight: np.ndarray, left: np.ndarray) -> dict[str, tuple[int, int]]:
    """``{"straight": (windows, left), "turning": (windows, left)}`` from per-window class and exceedance."""
    straight = np.asarray(straight, dtype=bool)
    left = np.asarray(left, dtype=bool)
    return {"straight": (int(straight.sum()), int((left & straight).sum())),
            "turning": (int((~straight).sum()), int((left & ~straight).sum()))}


def class_probabilities(counts: dict[str, tuple[int, int]], confidence: float = 0.975) -> tuple[float, float]:
    """``(q_straight, q_turning)``: Clopper-Pearson upper bounds of each class's exceedance rate."""
    return (clopper_pearson_upper(counts["straight"][1], counts["straight"][0], confidence),
            clopper_pearson_upper(counts["turning"][1], counts["turning"][0], confidence))


@dataclass
class FlightSteps:
    """Per-step quantities of one resampled flight (NaN where not defined)."""

    name: str
    turn_rate: np.ndarray        # (n - 1,) rad/s over step i -> i + 1
    speed: np.ndarray            # (n,) m/s
    bank: np.ndarray             # (n - 1,) rad
    roll_rate: np.ndarray        # (n - 2,) rad/s
    velocity_change: np.ndarray  # (n - 1,) m/s, largest body-axis component beyond the turn
    h: float
    #: (n, 4) x, y, vx, vy of the resampled track (m, m/s), for the lateral band; None if not kept
    state: np.ndarray | None = None
    #: (n,) the grid point (rad/s) each window starting at that row is centred on, e.g. the filter's most likely
    #: one (:func:`filter_centres`, ``calibrate --centre filter``); NaN drops the window; None: the grid point
    #: nearest the last step's turn rate (the default)
    centre: np.ndarray | None = None


def flight_steps(track, h: float, min_speed: float = 3.0, name: str = "") -> FlightSteps:
    """Per-step turn rate, bank, roll rate and velocity change of a track on a uniform ``h`` grid."""
    vx = np.asarray(track.vx, dtype=float)
    vy = np.asarray(track.vy, dtype=float)
    speed = np.hypot(vx, vy)
    psi = libm.arctan2(vy, vx)
    slow = ~(speed >= min_speed)
    dpsi = (np.diff(psi) + np.pi) % (2 * np.pi) - np.pi
    omega = dpsi / h
    omega[slow[:-1] | slow[1:]] = np.nan
    v_mid = 0.5 * (speed[:-1] + speed[1:])
    bank = libm.arctan(omega * v_mid / GRAVITY)
    roll = np.abs(np.diff(bank)) / h
    c, s = np.cos(omega * h), np.sin(omega * h)
    rx = vx[1:] - (c * vx[:-1] - s * vy[:-1])
    ry = vy[1:] - (s * vx[:-1] + c * vy[:-1])
    # components in the body frame of the step's start (the forward model's disturbance axes)
    cb, sb = np.cos(psi[:-1]), np.sin(psi[:-1])
    along = cb * rx + sb * ry
    across = -sb * rx + cb * ry
    change = np.maximum(np.abs(along), np.abs(across))
    change[np.isnan(omega)] = np.nan
    state = np.stack([np.asarray(track.x, dtype=float), np.asarray(track.y, dtype=float), vx, vy], axis=1)
    return FlightSteps(name, omega, speed, bank, roll, change, h, state)


@dataclass
class Windows:
    """Prediction windows of ``N`` steps: per-step deviations ``(W, N)`` from the steady forward model."""

    turn: np.ndarray       # |Omega_{i0+n-1} - Omega_0| (rad/s)
    speed: np.ndarray      # |v_{i0+n} - v_{i0}| (m/s)
    heading: np.ndarray    # h sum_{m <= n} (Omega_{i0+m-1} - Omega_0) (rad, signed): heading turned beyond the constant turn
    distance: np.ndarray   # |h sum_{m <= n} (v_{i0+m} - v_{i0})| (m): distance flown beyond the initial speed's
    grid_point: np.ndarray  # (W,) Omega_0 (rad/s)
    initial_speed: np.ndarray | None = None   # (W,) v_{i0} (m/s)
    ground_speed: np.ndarray | None = None    # (W, N) v_{i0+n} (m/s)
    #: (W, N) |lateral offset| (m) after step n from the constant-turn path of the window's initial state at
    #: Omega_0 (normal to that path's heading at step n); None where the flights carry no positions
    lateral: np.ndarray | None = None

    @staticmethod
    def concatenate(parts: list["Windows"]) -> "Windows":
        names = ["turn", "speed", "heading", "distance", "grid_point"]
        if all(w.ground_speed is not None for w in parts):
            names += ["initial_speed", "ground_speed"]
            if all(w.lateral is not None for w in parts):
                names += ["lateral"]
        return Windows(**{f: np.concatenate([getattr(w, f) for w in parts]) for f in names})

    def heading_sides(self, turning: float) -> tuple[np.ndarray, np.ndarray]:
        """Heading deviations ``(W, N)`` away from the turn (outer) and towards it (inner), >= 0; a grid
        point below ``turning`` (rad/s) counts ``|deviation|`` on both sides."""
        s = np.where(np.abs(self.grid_point) >= turning, np.sign(self.grid_point), 0.0)[:, None]
        straight = s == 0
        outer = np.where(straight, np.abs(self.heading), np.maximum(-s * self.heading, 0.0))
        inner = np.where(straight, np.abs(self.heading), np.maximum(s * self.heading, 0.0))
        return outer, inner

    def steady(self, params: FixedWingParameters, h: float) -> np.ndarray:
        """``(W, N)``: the window is inside the steady mode's bands (turn rate, heading, distance) up to step n."""
        steps = range(1, self.turn.shape[1] + 1)
        band = np.array([params.band(n) for n in steps])
        distance = np.array([params.distance_deviation(n, h) for n in steps])
        ok = (self.turn <= band[None, :]) & (self.distance <= distance[None, :])
        if params.lateral_band > 0:
            if self.lateral is None:
                raise ValueError("a lateral band needs windows with positions (FlightSteps.state)")
            lateral = np.array([params.lateral_deviation(n, h) for n in steps])[None, :]
            if params.lateral_band_relative:
                lateral = lateral * self.initial_speed[:, None]
            ok &= self.lateral <= lateral
        for j, n in enumerate(steps):
            lo, hi = params.heading_interval(n, h, self.grid_point)
            ok[:, j] &= (self.heading[:, j] >= lo) & (self.heading[:, j] <= hi)
        return np.cumprod(ok, axis=1).astype(bool)

    @property
    def count(self) -> int:
        return int(self.turn.shape[0])


def window_deviations(steps: FlightSteps, grid: np.ndarray, horizon: int, decay: float = 0.0) -> Windows:
    """Every window's deviations: turn rate from the grid point, speed, heading and distance (:class:`Windows`).

    ``decay`` (the steady mode's ``turn_decay``, docs/forward-model.md "Decaying nominal turn"): the turn rate,
    heading and lateral deviations are taken from the nominal path whose turn rate in step ``n`` is ``Omega_0 (1 -
    decay)^(n - 1)`` (0: the constant turn, as before).

    ``steps.centre`` (if given): each window's ``Omega_0`` is the centre at its first row ``i0`` instead of the grid
    point nearest ``Omega_{i0-1}``, and windows whose centre is NaN are dropped."""
    omega = steps.turn_rate
    n_win = omega.size - horizon
    if n_win <= 0:
        empty = np.zeros((0, horizon))
        return Windows(empty, empty, empty, empty, np.zeros(0), np.zeros(0), empty,
                       None if steps.state is None else empty)
    # window i0 = j + 1: Omega_0 from step j (ending at i0), future steps j + 1 .. j + horizon
    idx = np.arange(1, n_win + 1)
    last = omega[idx - 1]
    if steps.centre is None:
        near = grid[np.argmin(np.abs(grid[None, :] - np.nan_to_num(last)[:, None]), axis=1)]
    else:
        held = np.asarray(steps.centre, dtype=float)[idx]
        last = np.where(np.isfinite(held), last, np.nan)     # no centre: the window is dropped below
        near = np.nan_to_num(held)
    future = np.stack([omega[idx + n - 1] for n in range(1, horizon + 1)], axis=1)
    if decay > 0:
        signed = future - near[:, None] * (1.0 - decay) ** np.arange(horizon)[None, :]
    else:
        signed = future - near[:, None]
    speed = steps.speed
    dspeed = np.stack([speed[idx + n] - speed[idx] for n in range(1, horizon + 1)], axis=1)
    ok = np.isfinite(last) & np.all(np.isfinite(signed), axis=1) & np.all(np.isfinite(dspeed), axis=1)
    signed, dspeed = signed[ok], dspeed[ok]
    h = steps.h
    future_speed = np.stack([speed[idx + n] for n in range(1, horizon + 1)], axis=1)[ok]
    # NaN where a window's positions are missing: such a window is outside any lateral band (never steady)
    lateral = None if steps.state is None else lateral_offsets(steps.state, idx[ok], near[ok], horizon, h, decay)
    return Windows(np.abs(signed), np.abs(dspeed), np.cumsum(signed, axis=1) * h,
                   np.abs(np.cumsum(dspeed, axis=1)) * h, near[ok], speed[idx][ok], future_speed, lateral)


def filter_centres(posterior: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The most likely grid point of each row's posterior, ``(n,)`` rad/s; NaN where the row is not finite.

    Parameters
    ----------
    posterior : ndarray, shape (n, K)
        The filter's posterior over the ``K`` grid points at each row of a flight (NaN rows: no update).
    grid : ndarray, shape (K,)
        The turn rates of the grid points (rad/s).

    Returns
    -------
    ndarray, shape (n,)
        ``grid[argmax posterior[i]]`` (the first on ties), NaN where ``posterior[i]`` has a non-finite entry; the
        centres of :attr:`FlightSteps.centre` for ``calibrate --centre filter``.
    """
    post = np.asarray(posterior, dtype=float)
    grid = np.asarray(grid, dtype=float)
    if post.ndim != 2 or post.shape[1] != grid.size:
        raise ValueError(f"posterior of shape {post.shape} does not match a grid of {grid.size} points")
    good = np.all(np.isfinite(post), axis=1)
    out = np.full(post.shape[0], np.nan)
    out[good] = grid[np.argmax(post[good], axis=1)]
    return out


def lateral_offsets(state: np.ndarray, start: np.ndarray, turn_rate: np.ndarray, horizon: int, h: float,
                    decay: float = 0.0) -> np.ndarray:
    """``(W, N)`` |lateral offset| (m) of the positions after steps ``1..N`` from the constant-turn path.

    For window ``w`` starting at row ``start[w]`` of ``state`` (``x, y, vx, vy``), the path of that row's position
    and velocity at the turn rate ``turn_rate[w]``; the offset is the component of ``p_{i0+n} - path_n`` normal to
    the path's heading at step ``n`` (the quantity the steady mode's lateral band bounds,
    :meth:`~premonitor.models.fixedwing.FixedWingForwardModel.lateral_strip`).  With ``decay`` > 0 the path is
    the nominal one of :meth:`~premonitor.models.fixedwing.FixedWingParameters.nominal_path` (turn rate ``Omega_0
    (1 - decay)^(n - 1)`` in step ``n``), scaled by the initial speed and turned to the initial velocity.
    """
    start = np.asarray(start, dtype=np.int64)
    x0, y0, vx, vy = (state[start, c][:, None] for c in range(4))
    if decay > 0:
        params = FixedWingParameters(turn_decay=float(decay))
        rows = start[:, None] + np.arange(1, horizon + 1)[None, :]
        speed, beta = np.hypot(vx, vy), np.arctan2(vy, vx)
        out = np.empty(rows.shape)
        for n in range(1, horizon + 1):
            pos, psi = params.nominal_path(n, h, np.asarray(turn_rate, dtype=float))
            cb, sb = np.cos(beta[:, 0]), np.sin(beta[:, 0])
            px = x0[:, 0] + speed[:, 0] * (cb * pos[:, 0] - sb * pos[:, 1])
            py = y0[:, 0] + speed[:, 0] * (sb * pos[:, 0] + cb * pos[:, 1])
            heading = beta[:, 0] + psi
            ex, ey = state[rows[:, n - 1], 0] - px, state[rows[:, n - 1], 1] - py
            out[:, n - 1] = np.abs(-np.sin(heading) * ex + np.cos(heading) * ey)
        return out
    om = np.asarray(turn_rate, dtype=float)[:, None]
    t = h * np.arange(1, horizon + 1)[None, :]
    tiny = np.abs(om) < 1e-12
    safe = np.where(tiny, 1.0, om)
    sin_t = np.where(tiny, t, np.sin(om * t) / safe)                    # sin(Omega t) / Omega
    vers_t = np.where(tiny, 0.5 * om * t * t, 2.0 * np.sin(0.5 * om * t) ** 2 / safe)   # (1 - cos) / Omega
    px = x0 + vx * sin_t - vy * vers_t
    py = y0 + vy * sin_t + vx * vers_t
    heading = np.arctan2(vy, vx) + om * t
    rows = start[:, None] + np.arange(1, horizon + 1)[None, :]
    ex, ey = state[rows, 0] - px, state[rows, 1] - py
    return np.abs(-np.sin(heading) * ex + np.cos(heading) * ey)


def band_profile(dev: np.ndarray, coverage: float) -> tuple[float, float, float]:
    """Profile ``b_n = B - (B - b1) r^(n - 1)`` above the per-step ``coverage`` quantiles ``q_n`` of
    ``max_{m <= n} dev_m``: ``b1 = q_1``, ``B = q_N`` and the largest ``r`` with ``b_n >= q_n`` for all
    ``n`` (the tightest such profile): ``(b1, r, B)``."""
    running = np.maximum.accumulate(dev, axis=1)
    q = np.array([conformal_quantile(running[:, n], coverage) for n in range(dev.shape[1])])
    if not np.all(np.isfinite(q)):
        raise ValueError(f"too few windows ({dev.shape[0]}) for coverage {coverage}")
    b1, top = float(q[0]), float(q[-1])
    if top <= b1 or dev.shape[1] == 1:
        return top, 0.0, top
    gap = (top - q[1:]) / (top - b1)                     # must be >= r^(n - 1)
    n = np.arange(1, dev.shape[1])
    # steps already at the top are left to the conformal scale (a geometric profile only approaches B)
    ok = gap > 1e-9
    rate = float(np.min(gap[ok] ** (1.0 / n[ok]))) if np.any(ok) else 0.0
    return b1, min(max(rate, 0.0), 0.999999), top


def lateral_profile(lateral: np.ndarray, coverage: float, h: float) -> tuple[float, float]:
    """Lateral band profile ``L_n = A (n h)^p`` over the per-step ``coverage`` quantiles ``q_n`` of ``|lateral|``:
    ``p`` the least-squares slope of ``log q_n`` on ``log(n h)`` (clipped to ``[0.5, 3]``), ``A`` the smallest
    value with ``L_n >= q_n`` at every step (the profile's shape; the conformal scale of :func:`fit` sets its size).
    Returns ``(A, p)``."""
    q = np.array([conformal_quantile(lateral[:, n], coverage) for n in range(lateral.shape[1])])
    if not np.all(np.isfinite(q)):
        raise ValueError(f"too few windows ({lateral.shape[0]}) for coverage {coverage}")
    t = h * np.arange(1, lateral.shape[1] + 1)
    q = np.maximum(q, 1e-6)
    power = float(np.polyfit(np.log(t), np.log(q), 1)[0]) if lateral.shape[1] > 1 else 1.0
    power = min(max(power, 0.5), 3.0)
    return float(np.max(q / t ** power)), power


def _profile_values(profile: tuple[float, float, float], horizon: int) -> np.ndarray:
    b1, rate, top = profile
    n = np.arange(horizon)
    return top - (top - min(b1, top)) * rate ** n


def band_scores(dev: np.ndarray, profile: tuple[float, float, float]) -> np.ndarray:
    """Scale ``lambda`` each window needs: ``max_n dev_n / b_n`` (the band is ``lambda`` times the profile)."""
    b = np.maximum(_profile_values(profile, dev.shape[1]), 1e-9)
    return np.max(dev / b[None, :], axis=1)


@dataclass
class Fit:
    """What one calibration fit estimated."""

    parameters: FixedWingParameters
    bank_limit_data: float          # deg, coverage quantile of |bank|
    roll_rate_data: float           # deg/s, coverage quantile
    velocity_change_data: float     # m/s per step, coverage quantile of max_n |dv_n| / (n sqrt 2) (reported)
    windows: int
    band_exceedance: float          # fraction of fitting windows outside the band
    switch_rate: float              # roll-in / roll-out events per second (|bank| crossing 10 deg)
    sigma_position: float
    sigma_velocity: float
    #: fitting windows per class of grid point, and how many left the steady mode (:func:`class_counts`)
    class_counts: dict = field(default_factory=dict)
    #: per step n = 1..N, fitting windows that left the steady mode by step n (the last: ``band_exceedance``'s)
    left_by_step: tuple = ()
    #: per step, the Wilson upper bound of the fitting windows' rate of leaving by step n
    #: (:func:`per_step_probabilities`), at most ``parameters.manoeuvre_probability`` (the last step's: equal
    #: unless the ``1 - c`` floor of the whole window's figure is larger)
    probability_by_step: tuple = ()


def _switches(steps: FlightSteps, threshold_deg: float = 10.0) -> tuple[int, float]:
    """Roll-in / roll-out events (|bank| crossing ``threshold_deg``) and seconds flown."""
    bank = np.abs(np.degrees(steps.bank))
    ok = np.isfinite(bank)
    turning = bank > threshold_deg
    events = int(np.sum(ok[1:] & ok[:-1] & (turning[1:] != turning[:-1])))
    return events, float(np.sum(ok) * steps.h)


def _windows(flights, grid, horizon, decay: float = 0.0) -> Windows:
    return Windows.concatenate([window_deviations(f, grid, horizon, decay) for f in flights])


def fit_turn_decay(flights: list[FlightSteps], grid: np.ndarray, horizon: int, turning: float = 0.1,
                   candidates: np.ndarray | None = None) -> float:
    """Least-squares per-step decay ``d`` of the turn rate towards 0: the ``d`` of ``candidates`` (default 0,
    0.005, ..., 0.5) that minimises ``sum (Omega_{i0+n-1} - Omega_0 (1 - d)^(n - 1))^2`` over every window of
    ``flights`` whose grid point ``Omega_0`` (the nearest to the last step's turn rate, as the steady mode's) is
    turning (``|Omega_0| >= turning``) and steps ``n = 1..horizon``; 0 if no window turns."""
    win = _windows(flights, grid, horizon)
    ok = np.abs(win.grid_point) >= turning
    if not np.any(ok):
        return 0.0
    omega0 = win.grid_point[ok]
    # signed future turn rates from the undecayed deviations: |dev| lost the sign, so take it from heading steps
    future = np.diff(np.concatenate([np.zeros((ok.sum(), 1)), win.heading[ok]], axis=1), axis=1) / flights[0].h \
        + omega0[:, None]
    cand = np.arange(0.0, 0.5001, 0.005) if candidates is None else np.asarray(candidates, dtype=float)
    n = np.arange(horizon)
    cost = [float(np.sum((future - omega0[:, None] * (1.0 - d) ** n[None, :]) ** 2)) for d in cand]
    return float(cand[int(np.argmin(cost))])


def cumulative_ratios(dev: np.ndarray, per_step: np.ndarray, h: float) -> np.ndarray:
    """``(W, N)`` ratios ``dev_n / (h sum_{m <= n} per_step_m)``: the fraction of the per-step bound's
    worst case that a cumulative deviation (heading, distance) needs at step ``n``."""
    worst = np.maximum(h * np.cumsum(per_step), 1e-12)
    return dev / worst[None, :]


def fraction_profile(ratios: np.ndarray, coverage: float) -> tuple[float, float, float]:
    """Profile ``f_n = F + (f_1 - F) r^(n - 1)`` above the per-step ``coverage`` quantiles ``q_n`` of
    ``ratios``: ``f_1 = q_1``, ``F = q_N`` and the smallest ``r`` with ``f_n >= q_n`` (``f_1 <= F``: the
    constant ``max q``): ``(f_1, r, F)``."""
    q = np.array([conformal_quantile(ratios[:, n], coverage) for n in range(ratios.shape[1])])
    if not np.all(np.isfinite(q)):
        raise ValueError(f"too few windows ({ratios.shape[0]}) for coverage {coverage}")
    first, top = float(q[0]), float(q[-1])
    if first <= top or ratios.shape[1] == 1:
        return float(q.max()), 0.0, float(q.max())
    n = np.arange(1, ratios.shape[1])
    gap = (q[1:] - top) / (first - top)                     # must be <= r^(n - 1)
    need = np.where(gap > 0, np.clip(gap, 0.0, 1.0) ** (1.0 / n), 0.0)
    return first, min(float(need.max()), 0.999999), top


def fraction_values(profile: tuple[float, float, float], horizon: int) -> np.ndarray:
    first, rate, top = profile
    return top + (max(first, top) - top) * rate ** np.arange(horizon)


def fit(flights: list[FlightSteps], grid: np.ndarray, horizon: int, coverage: float, limits: FixedWingParameters,
        noise=None, noise_k: float = 3.0, declared_sigma_velocity: float = 0.0, mode_aware: bool = False,
        speed_from: FixedWingParameters | None = None, lateral: bool | str = False) -> Fit:
    """Fit the fixed-wing parameters on ``flights`` (see the module docstring); ``mode_aware``: per-class
    manoeuvre probabilities from the fitting windows' exceedance counts; ``speed_from``: take the speed band
    (an assumption of both modes) and the manoeuvre mode's distance scale from these parameters instead of
    fitting them (a per-horizon fit on truncated windows shares the whole window's, :func:`fit_horizons`);
    ``lateral``: the steady mode also has a lateral band (:func:`lateral_profile`), a fourth score in the one
    conformal scale (docs/forward-model.md, "Lateral band"); ``"relative"``: the band relative to the window's
    initial speed (offsets divided by it), ``True`` or ``"metres"``: in metres."""
    bank = np.concatenate([np.abs(f.bank[np.isfinite(f.bank)]) for f in flights])
    roll = np.concatenate([f.roll_rate[np.isfinite(f.roll_rate)] for f in flights])
    bank_q = math.degrees(conformal_quantile(bank, coverage))
    roll_q = math.degrees(conformal_quantile(roll, coverage))
    win = _windows(flights, grid, horizon, limits.turn_decay)
    dev, dspeed = win.turn, win.speed
    h = flights[0].h
    profile = band_profile(dev, coverage)
    turn_scale = conformal_quantile(band_scores(dev, profile), coverage)
    if not math.isfinite(turn_scale):
        raise ValueError(f"too few windows ({dev.shape[0]}) for coverage {coverage}")
    n = np.arange(1, horizon + 1)
    dv_q = conformal_quantile(np.max(dspeed / (n * math.sqrt(2.0))[None, :], axis=1), coverage)
    # the speed band is an assumption of both modes (like the bank and roll limits): fitted at a high coverage
    speed_coverage = max(coverage, SPEED_COVERAGE)
    speed_profile = band_profile(dspeed, speed_coverage)
    speed_scale = conformal_quantile(band_scores(dspeed, speed_profile), speed_coverage)
    if not math.isfinite(speed_scale):
        raise ValueError(f"too few windows ({dspeed.shape[0]}) for the speed band's coverage {speed_coverage}")
    speed_band = speed_scale * _profile_values(speed_profile, horizon)
    speed_params = (speed_scale * speed_profile[0], speed_profile[1], speed_scale * speed_profile[2])
    if speed_from is not None:
        speed_params = (speed_from.speed_band_first_step, speed_from.speed_band_rate, speed_from.speed_band)
        speed_band = np.array([speed_from.speed_deviation(m) for m in range(1, horizon + 1)])
    elif speed_params[2] < MIN_SPEED_BAND:
        # a track flown at an exactly constant speed (synthetic) would get a band of ~1e-19 m/s, below the
        # rounding of the distances it must hold (fit and check would disagree): a constant floor instead
        speed_params = (MIN_SPEED_BAND, 0.0, MIN_SPEED_BAND)
        speed_band = np.full(horizon, MIN_SPEED_BAND)
    # steady mode = turn rate, heading and distance in their bands: one score per window, the largest
    # of the three (each normalised by its own coverage quantile), one conformal scale for all
    band0 = turn_scale * _profile_values(profile, horizon)
    # heading: the outer side (away from the turn) and the inner side have their own profiles
    outer, inner = win.heading_sides(limits.turning_threshold)
    outer_ratios = cumulative_ratios(outer, band0, h)
    inner_ratios = cumulative_ratios(inner, band0, h)
    side = 1.0 - 0.5 * (1.0 - coverage)          # each side leaves half the windows the whole band may
    outer_profile = fraction_profile(outer_ratios, side)
    inner_profile = fraction_profile(inner_ratios, side)
    f_out = fraction_values(outer_profile, horizon)[None, :]
    f_in = fraction_values(inner_profile, horizon)[None, :]
    straight = (np.abs(win.grid_point) < limits.turning_threshold)[:, None]
    heading_ratio = np.max(np.where(straight, outer_ratios / np.maximum(f_out, f_in),
                                    np.maximum(outer_ratios / f_out, inner_ratios / f_in)), axis=1)
    distance_ratios = cumulative_ratios(win.distance, speed_band, h)
    distance_profile = fraction_profile(distance_ratios, coverage)
    distance_ratio = np.max(distance_ratios / fraction_values(distance_profile, horizon)[None, :], axis=1)
    heading_q = conformal_quantile(heading_ratio, coverage)
    distance_q = conformal_quantile(distance_ratio, coverage)
    parts = [band_scores(dev, profile) / turn_scale, heading_ratio / max(heading_q, 1e-12),
             distance_ratio / max(distance_q, 1e-12)]
    lateral_step = None
    if lateral:
        if win.lateral is None:
            raise ValueError("a lateral band needs flights with positions (FlightSteps.state)")
        if lateral not in (True, "metres", "relative"):
            raise ValueError(f"lateral must be False, True, 'metres' or 'relative', got {lateral!r}")
        offsets = np.where(np.isfinite(win.lateral), win.lateral, np.inf)     # no positions: outside
        if lateral == "relative":
            offsets = offsets / win.initial_speed[:, None]
        lat_a, lat_p = lateral_profile(offsets, coverage, h)
        lat_values = lat_a * (h * np.arange(1, horizon + 1)) ** lat_p
        lat_ratio = np.max(offsets / lat_values[None, :], axis=1)
        lat_q = conformal_quantile(lat_ratio, coverage)
        if not math.isfinite(lat_q):
            raise ValueError(f"too few windows ({lat_ratio.size}) for coverage {coverage}")
        parts.append(lat_ratio / max(lat_q, 1e-12))
        lateral_step = offsets / lat_values[None, :] / max(lat_q, 1e-12)
    scores = np.maximum.reduce(parts)
    joint = conformal_quantile(scores, coverage)
    if not math.isfinite(joint):
        raise ValueError(f"too few windows ({scores.size}) for coverage {coverage}")
    outside = int(np.sum(scores > joint))
    # per step n: the windows that left the steady mode by step n (the same normalised scores, running maximum
    # over steps 1..n; the last step's is the whole window's, so its count is ``outside``)
    heading_step = np.where(straight, outer_ratios / np.maximum(f_out, f_in),
                            np.maximum(outer_ratios / f_out, inner_ratios / f_in))
    step_scores = np.maximum.accumulate(np.maximum.reduce([
        dev / np.maximum(_profile_values(profile, horizon), 1e-9)[None, :] / turn_scale,
        heading_step / max(heading_q, 1e-12),
        distance_ratios / fraction_values(distance_profile, horizon)[None, :] / max(distance_q, 1e-12),
        *(() if lateral_step is None else (lateral_step,))]), axis=1)
    left_by_step = np.maximum.accumulate(np.sum(step_scores > joint, axis=0))
    left_by_step[-1] = outside                 # exact already (max and division commute); stated, not assumed
    left_by_step = np.minimum(left_by_step, outside)
    counts = class_counts(np.abs(win.grid_point) < limits.turning_threshold, scores > joint)
    q_straight, q_turning = class_probabilities(counts) if mode_aware else (0.0, 0.0)
    q = max(1.0 - coverage, wilson_bounds(outside, scores.size)[1])
    by_step = per_step_probabilities(left_by_step, scores.size, coverage)
    # the manoeuvre mode's distance band: the steady profile, scaled at the speed band's coverage
    steady_distance = joint * distance_q * fraction_values(distance_profile, horizon) * h * np.cumsum(speed_band)
    manoeuvre_distance = conformal_quantile(np.max(win.distance / steady_distance[None, :], axis=1), speed_coverage)
    scale = turn_scale * joint
    events = sum(_switches(f)[0] for f in flights)
    seconds = sum(_switches(f)[1] for f in flights)
    sv = noise.sigma_velocity if noise is not None else 0.0
    sp = noise.sigma_position if noise is not None else 0.0
    b1, rate, top = profile
    params = FixedWingParameters(
        bank_limit=min(max(limits.bank_limit, bank_q), 85.0),
        roll_rate=max(limits.roll_rate, roll_q),
        turn_rate_band=float(scale * top),
        band_first_step=float(scale * b1),
        band_rate=float(rate),
        velocity_disturbance=float(limits.velocity_disturbance),
        speed_band=float(speed_params[2]),
        speed_band_first_step=float(speed_params[0]),
        speed_band_rate=float(speed_params[1]),
        heading_band_fraction=float(heading_q * outer_profile[2]),
        heading_band_first_fraction=float(heading_q * outer_profile[0]),
        heading_band_rate=float(outer_profile[1]),
        heading_band_in_fraction=float(max(heading_q * inner_profile[2], 1e-9)),
        heading_band_in_first_fraction=float(heading_q * inner_profile[0]),
        heading_band_in_rate=float(inner_profile[1]),
        turning_threshold=float(limits.turning_threshold),
        distance_band_fraction=float(joint * distance_q * distance_profile[2]),
        distance_band_first_fraction=float(joint * distance_q * distance_profile[0]),
        distance_band_rate=float(distance_profile[1]),
        velocity_error=float(noise_k * max(sv, declared_sigma_velocity)),
        position_box=limits.position_box,
        manoeuvre_distance_scale=(speed_from.manoeuvre_distance_scale if speed_from is not None else
                                  float(manoeuvre_distance) if math.isfinite(manoeuvre_distance) else 0.0),
        manoeuvre_probability=float(min(q, 1.0)),
        manoeuvre_probability_straight=float(q_straight),
        manoeuvre_probability_turning=float(q_turning),
        lateral_band=float(joint * lat_q * lat_a) if lateral else 0.0,
        lateral_band_power=float(lat_p) if lateral else 0.0,
        lateral_band_relative=1.0 if lateral == "relative" else 0.0,
        turn_decay=float(limits.turn_decay))
    return Fit(params, bank_q, roll_q, float(dv_q), int(scores.size), outside / max(scores.size, 1),
               events / seconds if seconds else math.nan, sp, sv, counts,
               tuple(int(k) for k in left_by_step), tuple(min(float(v), params.manoeuvre_probability) for v in by_step))


def fit_horizons(flights: list[FlightSteps], grid: np.ndarray, horizon: int, ends: tuple[int, ...],
                 coverage: float, limits: FixedWingParameters, noise=None, noise_k: float = 3.0,
                 declared_sigma_velocity: float = 0.0, lateral: bool | str = False) -> tuple[Fit, list[Fit]]:
    """Per-horizon steady bands: the whole-window fit and one fit per shorter horizon.

    Each shorter horizon ``H`` of ``ends`` (steps, ascending, below ``horizon``) is fitted by :func:`fit` on the
    windows truncated at ``H`` steps (every window with ``H`` future steps), with the whole window's speed band
    (an assumption of both modes, not refitted) and its bank and roll limits (the same flights and coverage give
    the same); the split-conformal scale of its bands then holds a new exchangeable ``H``-step window with
    probability at least ``coverage``.

    Returns
    -------
    (Fit, list of Fit)
        The whole-window fit and the shorter horizons' fits (ascending).
    """
    whole = fit(flights, grid, horizon, coverage, limits, noise, noise_k, declared_sigma_velocity, lateral=lateral)
    parts = [fit(flights, grid, int(n), coverage, limits, noise, noise_k, declared_sigma_velocity,
                 speed_from=whole.parameters, lateral=lateral) for n in ends]
    return whole, parts


def left_own_band(flights: list[FlightSteps], params: list[FixedWingParameters], ends: tuple[int, ...],
                  grid: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Per step ``n``: windows that left *their step's own band* by step ``n``, two ways.

    ``params`` are the steady models per horizon group (``ends``' groups, then the whole window's), as the
    spliced table uses them: the set after step ``m`` is group ``g(m)``'s steady set.  Over the ``horizon``-step
    windows of ``flights``:

    * ``at[n - 1]``: windows outside group ``g(n)``'s steady mode by step ``n`` (the event the at-horizon set
      after step ``n`` needs);
    * ``within[n - 1]``: windows outside group ``g(m)``'s steady mode by step ``m`` for some ``m <= n`` (the event
      the within-horizon question up to step ``n`` needs: staying in every ``g(m)``'s mode up to ``m`` puts every
      position ``x_m``, ``m <= n``, in its set); non-decreasing in ``n``, ``>= at``.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray, int)
        ``at`` and ``within`` ``(horizon,)`` counts, and the number of windows.
    """
    win = _windows(flights, grid, horizon, params[-1].turn_decay)
    h = flights[0].h if flights else 0.4
    bounds = [0, *(int(n) for n in ends), horizon]
    at = np.zeros(horizon, dtype=np.int64)
    within = np.zeros(horizon, dtype=np.int64)
    if win.count == 0:
        return at, within, 0
    left_any = np.zeros(win.count, dtype=bool)
    for (first, stop), p in zip(zip(bounds[:-1], bounds[1:]), params):
        out = ~win.steady(p, h)[:, :stop]              # (W, stop): left group g's mode by step m
        at[first:stop] = out[:, first:stop].sum(axis=0)
        for m in range(first, stop):
            left_any |= out[:, m]
            within[m] = int(left_any.sum())
    return at, within, int(win.count)


def per_step_probabilities(left_by_step, windows: int, coverage: float, floor: bool = False) -> np.ndarray:
    """``(N,)`` per-step manoeuvre probabilities: the Wilson upper bound of ``left_n / windows`` (``floor``: at
    least ``1 - c``, the whole window's conformal figure, as docs/forward-model.md's first plan had it).

    ``left_by_step[n - 1]`` windows (of ``windows``) left the steady mode by step ``n``; the result is made
    non-decreasing in ``n`` (leaving by step ``n`` implies leaving by ``n + 1``, so the counts already are, and the
    Wilson upper bound grows with the count).
    """
    left = np.maximum.accumulate(np.asarray(left_by_step, dtype=np.int64))
    upper = np.array([wilson_bounds(int(k), int(windows))[1] for k in left])
    if floor:
        upper = np.maximum(upper, 1.0 - coverage)
    return np.minimum(np.maximum.accumulate(upper), 1.0)


def held_out_coverage(flights: list[FlightSteps], params: FixedWingParameters, grid: np.ndarray, horizon: int,
                      ) -> dict:
    """Coverage of ``params`` on ``flights``: windows inside the steady mode (turn-rate band, heading band and
    distance band; per horizon) and per-step limits.  ``turn_band_coverage`` counts the turn-rate band alone."""
    win = _windows(flights, grid, horizon, params.turn_decay)
    dev, dspeed = win.turn, win.speed
    h = flights[0].h if flights else 0.4
    m_ = range(1, horizon + 1)
    band = np.array([params.band(n) for n in m_])
    turn_inside = np.cumprod(dev <= band[None, :], axis=1).astype(bool)
    inside = win.steady(params, h)                         # inside up to step n
    n = np.arange(1, horizon + 1)
    # the manoeuvre mode's speed and distance bands (assumptions; the steady ones are in ``inside``)
    allowed = np.array([params.speed_deviation(m) * max(params.manoeuvre_speed_scale, 1.0)
                        + m * math.sqrt(2.0) * params.velocity_disturbance for m in n])
    manoeuvre = FixedWingForwardModel(params, h=h, steady=False)
    flown = np.array([manoeuvre.distance_deviation(m) for m in n])
    speed_ok = np.all(dspeed <= allowed[None, :], axis=1) & np.all(win.distance <= flown[None, :], axis=1)
    bank = np.concatenate([np.abs(f.bank[np.isfinite(f.bank)]) for f in flights])
    roll = np.concatenate([f.roll_rate[np.isfinite(f.roll_rate)] for f in flights])
    full = int(np.sum(inside[:, -1])) if dev.size else 0
    counts = class_counts(np.abs(win.grid_point) < params.turning_threshold, ~inside[:, -1] if dev.size else [])
    return {"windows": int(dev.shape[0]),
            "class_counts": counts,
            "band_coverage_by_step": [float(np.mean(inside[:, m])) if dev.size else math.nan for m in range(horizon)],
            "left_by_step": [int(np.sum(~inside[:, m])) if dev.size else 0 for m in range(horizon)],
            "band_coverage": full / max(dev.shape[0], 1),
            "band_coverage_wilson": wilson_bounds(full, dev.shape[0]),
            "turn_band_coverage": float(np.mean(turn_inside[:, -1])) if dev.size else math.nan,
            "speed_coverage": float(np.mean(speed_ok)) if dev.size else math.nan,
            "bank_coverage": float(np.mean(bank <= math.radians(params.bank_limit))) if bank.size else math.nan,
            "roll_rate_coverage": float(np.mean(roll <= math.radians(params.roll_rate))) if roll.size else math.nan}


def folds_of(n: int, k: int) -> list[list[int]]:
    """Flights ``0..n-1`` dealt round-robin into ``k`` folds (non-empty)."""
    k = max(1, min(k, n))
    return [list(range(i, n, k)) for i in range(k)]

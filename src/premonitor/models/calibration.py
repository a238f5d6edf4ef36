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
is reported too.  The manoeuvre probability is the probability
that a window leaves the band, ``1 - c`` by the conformal guarantee, or the
Wilson upper bound of the fitting flights' exceedance rate if that is larger.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from premonitor.models.fixedwing import GRAVITY, FixedWingParameters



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


def flight_steps(track, h: float, min_speed: float = 3.0, name: str = "") -> FlightSteps:
    """Per-step turn rate, bank, roll rate and velocity change of a track on a uniform ``h`` grid."""
    vx = np.asarray(track.vx, dtype=float)
    vy = np.asarray(track.vy, dtype=float)
    speed = np.hypot(vx, vy)
    psi = np.arctan2(vy, vx)
    slow = ~(speed >= min_speed)
    dpsi = (np.diff(psi) + np.pi) % (2 * np.pi) - np.pi
    omega = dpsi / h
    omega[slow[:-1] | slow[1:]] = np.nan
    v_mid = 0.5 * (speed[:-1] + speed[1:])
    bank = np.arctan(omega * v_mid / GRAVITY)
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
    return FlightSteps(name, omega, speed, bank, roll, change, h)


def window_deviations(steps: FlightSteps, grid: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Per window: ``|Omega_{i0+n-1} - Omega_0|`` ``(W, horizon)`` and the speed change ``|v_{i0+n} - v_{i0}|``."""
    omega = steps.turn_rate
    n_win = omega.size - horizon
    if n_win <= 0:
        return np.zeros((0, horizon)), np.zeros((0, horizon))
    # window i0 = j + 1: Omega_0 from step j (ending at i0), future steps j + 1 .. j + horizon
    idx = np.arange(1, n_win + 1)
    last = omega[idx - 1]
    near = grid[np.argmin(np.abs(grid[None, :] - np.nan_to_num(last)[:, None]), axis=1)]
    future = np.stack([omega[idx + n - 1] for n in range(1, horizon + 1)], axis=1)
    dev = np.abs(future - near[:, None])
    speed = steps.speed
    dspeed = np.stack([np.abs(speed[idx + n] - speed[idx]) for n in range(1, horizon + 1)], axis=1)
    ok = np.isfinite(last) & np.all(np.isfinite(dev), axis=1) & np.all(np.isfinite(dspeed), axis=1)
    return dev[ok], dspeed[ok]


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


def _switches(steps: FlightSteps, threshold_deg: float = 10.0) -> tuple[int, float]:
    """Roll-in / roll-out events (|bank| crossing ``threshold_deg``) and seconds flown."""
    bank = np.abs(np.degrees(steps.bank))
    ok = np.isfinite(bank)
    turning = bank > threshold_deg
    events = int(np.sum(ok[1:] & ok[:-1] & (turning[1:] != turning[:-1])))
    return events, float(np.sum(ok) * steps.h)


def _windows(flights, grid, horizon):
    parts = [window_deviations(f, grid, horizon) for f in flights]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def fit(flights: list[FlightSteps], grid: np.ndarray, horizon: int, coverage: float, limits: FixedWingParameters,
        noise=None, noise_k: float = 3.0, declared_sigma_velocity: float = 0.0) -> Fit:
    """Fit the fixed-wing parameters on ``flights`` (see the module docstring)."""
    bank = np.concatenate([np.abs(f.bank[np.isfinite(f.bank)]) for f in flights])
    roll = np.concatenate([f.roll_rate[np.isfinite(f.roll_rate)] for f in flights])
    bank_q = math.degrees(conformal_quantile(bank, coverage))
    roll_q = math.degrees(conformal_quantile(roll, coverage))
    dev, dspeed = _windows(flights, grid, horizon)
    profile = band_profile(dev, coverage)
    scores = band_scores(dev, profile)
    scale = conformal_quantile(scores, coverage)
    if not math.isfinite(scale):
        raise ValueError(f"too few windows ({scores.size}) for coverage {coverage}")
    n = np.arange(1, horizon + 1)
    dv_q = conformal_quantile(np.max(dspeed / (n * math.sqrt(2.0))[None, :], axis=1), coverage)
    speed_profile = band_profile(dspeed, coverage)
    speed_scale = conformal_quantile(band_scores(dspeed, speed_profile), coverage)
    outside = int(np.sum(scores > scale))
    events = sum(_switches(f)[0] for f in flights)
    seconds = sum(_switches(f)[1] for f in flights)
    sv = noise.sigma_velocity if noise is not None else 0.0
    sp = noise.sigma_position if noise is not None else 0.0
    q = max(1.0 - coverage, wilson_bounds(outside, scores.size)[1])
    b1, rate, top = profile
    params = FixedWingParameters(
        bank_limit=min(max(limits.bank_limit, bank_q), 85.0),
        roll_rate=max(limits.roll_rate, roll_q),
        turn_rate_band=float(scale * top),
        band_first_step=float(scale * b1),
        band_rate=float(rate),
        velocity_disturbance=float(limits.velocity_disturbance),
        speed_band=float(speed_scale * speed_profile[2]),
        speed_band_first_step=float(speed_scale * speed_profile[0]),
        speed_band_rate=float(speed_profile[1]),
        velocity_error=float(noise_k * max(sv, declared_sigma_velocity)),
        position_box=limits.position_box,
        manoeuvre_probability=float(min(q, 1.0)))
    return Fit(params, bank_q, roll_q, float(dv_q), int(scores.size), outside / max(scores.size, 1),
               events / seconds if seconds else math.nan, sp, sv)


def held_out_coverage(flights: list[FlightSteps], params: FixedWingParameters, grid: np.ndarray, horizon: int,
                      ) -> dict:
    """Coverage of ``params`` on ``flights``: windows inside the steady band (per horizon) and per-step limits."""
    dev, dspeed = _windows(flights, grid, horizon)
    band = np.array([params.band(n) for n in range(1, horizon + 1)])
    inside = np.cumprod(dev <= band[None, :], axis=1).astype(bool)       # inside up to step n
    n = np.arange(1, horizon + 1)
    allowed = np.array([params.speed_deviation(m) + m * math.sqrt(2.0) * params.velocity_disturbance for m in n])
    speed_ok = np.all(dspeed <= allowed[None, :], axis=1)
    bank = np.concatenate([np.abs(f.bank[np.isfinite(f.bank)]) for f in flights])
    roll = np.concatenate([f.roll_rate[np.isfinite(f.roll_rate)] for f in flights])
    full = int(np.sum(inside[:, -1])) if dev.size else 0
    return {"windows": int(dev.shape[0]),
            "band_coverage_by_step": [float(np.mean(inside[:, m])) if dev.size else math.nan for m in range(horizon)],
            "band_coverage": full / max(dev.shape[0], 1),
            "band_coverage_wilson": wilson_bounds(full, dev.shape[0]),
            "speed_coverage": float(np.mean(speed_ok)) if dev.size else math.nan,
            "bank_coverage": float(np.mean(bank <= math.radians(params.bank_limit))) if bank.size else math.nan,
            "roll_rate_coverage": float(np.mean(roll <= math.radians(params.roll_rate))) if roll.size else math.nan}


def folds_of(n: int, k: int) -> list[list[int]]:
    """Flights ``0..n-1`` dealt round-robin into ``k`` folds (non-empty)."""
    k = max(1, min(k, n))
    return [list(range(i, n, k)) for i in range(k)]

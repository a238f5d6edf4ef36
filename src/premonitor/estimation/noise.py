"""Measurement noise estimated from a track, and the filter's innovation noise.

A track's white (step-to-step) measurement noise shows in two residuals that
the motion hardly enters (robust standard deviations, 1.4826 x MAD, pooled over
east and north):

* **velocity**: ``e_i = v_i - interp(v_{i-1}, v_{i+1})`` at ``t_i``; for white
  noise ``var e_i = sigma_v^2 (1 + a^2 + (1 - a)^2)``, ``a`` the interpolation
  weight.  Motion enters as ``~ h^2 |v''| / 2`` (0.2 m/s in a 0.4 rad/s turn at
  18 m/s and 0.4 s steps: the median over a flight stays on the straight parts).
* **position**: ``d_i = p_{i+1} - p_i - dt (v_i + v_{i+1}) / 2`` (positions against
  the trapezoid-integrated velocity; the rule's error is ``dt^3 |jerk| / 12``, mm
  here), ``var d_i = 2 sigma_p^2 + dt^2 sigma_v^2 / 2`` for independent noises; and
  third differences of positions on uniform steps (``var = 20 sigma_p^2``), which
  do not assume the velocity is measured independently (IGC velocities are
  differenced positions).  The larger of the two is kept (the conservative side).

These are *short-term* figures: a slowly varying receiver bias (GPS absolute
error, metres) is common to the measurement and the track the monitor is scored
on, and does not show; where obstacles come from another survey, give the
receiver's absolute accuracy instead (track column or ``--sigma-position``).

The grid filter compares a measurement with one model step from the previous
measurement, so its residual carries both measurements' noise and the model's
own error: :func:`innovation_sigmas` and :class:`InnovationGridFilter`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from premonitor.estimation.base import FilterUpdate
from premonitor.estimation.grid import GridBayesFilter

MAD_TO_SIGMA = 1.482602218505602


def _robust_sigma(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    if values.size < 8:
        return math.nan
    return float(MAD_TO_SIGMA * np.median(np.abs(values - np.median(values))))


@dataclass(frozen=True)
class NoiseEstimate:
    """Estimated measurement noise of one or more tracks.

    Attributes
    ----------
    sigma_position : float
        White position noise per axis (m).
    sigma_velocity : float
        White velocity noise per axis (m/s).
    sigma_position_integrated, sigma_position_third_difference : float
        The two position estimates (module docstring); ``sigma_position`` is the larger.
    step : float
        Median time step of the tracks (s).
    samples : int
        Residuals used (velocity).
    """

    sigma_position: float
    sigma_velocity: float
    sigma_position_integrated: float
    sigma_position_third_difference: float
    step: float
    samples: int


def _residuals(track) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.asarray(track.t, dtype=float)
    p = np.stack([track.x, track.y], axis=1).astype(float)
    v = np.stack([track.vx, track.vy], axis=1).astype(float)
    ok = np.isfinite(t) & np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(v), axis=1)
    t, p, v = t[ok], p[ok], v[ok]
    if len(t) < 4:
        return (np.zeros(0),) * 4
    dt = np.diff(t)
    med = float(np.median(dt)) if len(dt) else math.nan
    good = (dt > 0) & (dt <= 3.0 * med)
    # velocity: interpolation residual at the middle row of three
    a = (t[1:-1] - t[:-2]) / np.where(t[2:] > t[:-2], t[2:] - t[:-2], np.nan)
    e = v[1:-1] - (v[:-2] + a[:, None] * (v[2:] - v[:-2]))
    e /= np.sqrt(1 + a ** 2 + (1 - a) ** 2)[:, None]
    e = e[good[:-1] & good[1:]].ravel()
    # position against integrated velocity
    d = p[1:] - p[:-1] - dt[:, None] * 0.5 * (v[1:] + v[:-1])
    d = d[good]
    dd = dt[good]
    # third differences on uniform steps
    uniform = np.abs(dt - med) <= 0.05 * med
    keep = uniform[:-2] & uniform[1:-1] & uniform[2:]
    third = (p[3:] - 3 * p[2:-1] + 3 * p[1:-2] - p[:-3])[keep].ravel()
    return e, d, dd, third


def estimate_noise(tracks) -> NoiseEstimate:
    """Estimate the white position and velocity noise of ``tracks`` (a Track or a list of Tracks).

    Raises ValueError when the tracks have fewer than 8 usable residuals.
    """
    tracks = tracks if isinstance(tracks, (list, tuple)) else [tracks]
    parts = [_residuals(tr) for tr in tracks]
    e = np.concatenate([q[0] for q in parts])
    d = np.concatenate([q[1].reshape(-1, 2) for q in parts]) if parts else np.zeros((0, 2))
    dd = np.concatenate([q[2] for q in parts])
    third = np.concatenate([q[3] for q in parts])
    sigma_v = _robust_sigma(e)
    if not math.isfinite(sigma_v):
        raise ValueError("too few usable rows to estimate the measurement noise (need >= 8 residuals)")
    s_d = _robust_sigma(d.ravel())
    mean_dt2 = float(np.mean(dd ** 2)) if dd.size else math.nan
    integrated = math.sqrt(max(s_d ** 2 - 0.5 * mean_dt2 * sigma_v ** 2, 0.0) / 2.0) if math.isfinite(s_d) else math.nan
    s3 = _robust_sigma(third)
    third_est = s3 / math.sqrt(20.0) if math.isfinite(s3) else math.nan
    candidates = [x for x in (integrated, third_est) if math.isfinite(x)]
    sigma_p = max(candidates) if candidates else math.nan
    steps = np.concatenate([np.diff(np.asarray(tr.t, dtype=float)) for tr in tracks])
    return NoiseEstimate(sigma_position=sigma_p, sigma_velocity=sigma_v, sigma_position_integrated=integrated,
                         sigma_position_third_difference=third_est, step=float(np.median(steps)), samples=int(e.size))


def innovation_sigmas(sigma_position, sigma_velocity, dt: float, model_position: float = 0.0,
                      model_velocity: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Standard deviations of the filter's residual (position, velocity) over a step of ``dt``.

    The residual ``z(t) - f(z(t - dt), u)`` carries the noise of both measurements
    (the earlier one through the model step: position ``+ dt`` times its velocity
    error) and the model's error ``model_*`` (turn rate between grid points, speed
    changes): ``sqrt(2 sp^2 + dt^2 sv^2 + mp^2)`` and ``sqrt(2 sv^2 + mv^2)``.
    """
    sp = np.asarray(sigma_position, dtype=float)
    sv = np.asarray(sigma_velocity, dtype=float)
    return (np.sqrt(2 * sp ** 2 + (dt * sv) ** 2 + model_position ** 2),
            np.sqrt(2 * sv ** 2 + model_velocity ** 2))


class InnovationGridFilter(GridBayesFilter):
    """The grid filter with measurement noise turned into innovation noise (CT state ``x, vx, y, vy``).

    Each measurement's standard deviations are replaced by :func:`innovation_sigmas`
    for the step since the previous accepted measurement, with the model-error
    floors ``model_position`` (m) and ``model_velocity`` (m/s).  Everything else is
    :class:`GridBayesFilter`.
    """

    def __init__(self, model, grid, config=None, model_position: float = 0.0, model_velocity: float = 0.0):
        if tuple(model.state_names) != ("x", "vx", "y", "vy"):
            raise ValueError("InnovationGridFilter needs the CT state (x, vx, y, vy)")
        self.model_position = float(model_position)
        self.model_velocity = float(model_velocity)
        if config is None:
            super().__init__(model, grid)
        else:
            super().__init__(model, grid, config)

    def update(self, t: float, state, noise=None) -> FilterUpdate:
        sigma = np.asarray(self.config.measurement_noise if noise is None else noise, dtype=float)
        anchor = getattr(self, "_anchor_t", None)
        if anchor is not None and math.isfinite(t) and t > anchor and np.all(np.isfinite(sigma)):
            sp, sv = innovation_sigmas(0.5 * (sigma[0] + sigma[2]), 0.5 * (sigma[1] + sigma[3]), t - anchor,
                                       self.model_position, self.model_velocity)
            sigma = np.array([sp, sv, sp, sv])
        return super().update(t, state, sigma)


def model_error_floors(tracks, turn_rates: np.ndarray, noise: NoiseEstimate) -> tuple[float, float]:
    """Model-error floors (position m, velocity m/s) of the CT step at the best grid turn rate.

    Over every consecutive pair of rows the residual of one CT step at the grid
    turn rate that explains the velocity best is taken; its robust standard
    deviation beyond the measurement noise's share (:func:`innovation_sigmas`)
    is the floor.
    """
    from premonitor.models.ct import CoordinatedTurn
    model = CoordinatedTurn()
    tracks = tracks if isinstance(tracks, (list, tuple)) else [tracks]
    res_p, res_v, dts = [], [], []
    for tr in tracks:
        s = model.state_from_track(tr.x, tr.y, tr.vx, tr.vy)
        t = np.asarray(tr.t, dtype=float)
        dt = np.diff(t)
        ok = np.isfinite(dt) & (dt > 0) & np.all(np.isfinite(s[1:]), axis=1) & np.all(np.isfinite(s[:-1]), axis=1)
        for i in np.nonzero(ok)[0]:
            pred = model.step(s[i][None], turn_rates[:, None], dt[i])
            r = s[i + 1][None] - pred
            j = int(np.argmin(r[:, 1] ** 2 + r[:, 3] ** 2))
            res_p.extend((r[j, 0], r[j, 2]))
            res_v.extend((r[j, 1], r[j, 3]))
            dts.append(dt[i])
    if not res_v:
        return 0.0, 0.0
    sp_i, sv_i = innovation_sigmas(noise.sigma_position, noise.sigma_velocity, float(np.median(dts)))
    rp = _robust_sigma(np.asarray(res_p))
    rv = _robust_sigma(np.asarray(res_v))
    return math.sqrt(max(rp ** 2 - float(sp_i) ** 2, 0.0)), math.sqrt(max(rv ** 2 - float(sv_i) ** 2, 0.0))

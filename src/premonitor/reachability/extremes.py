"""Reachable positions of Ex. 5.1's CT forward model pushed to the extremes (a reference, not a bound).

For a fixed turn-drift sequence the position after ``k`` steps is affine in the initial
position, the initial velocity and the velocity disturbances, so its extreme in a direction
``d`` over those boxes is exact: a backward (costate) pass gives each one's coefficient,
and the box corner with the coefficient's sign maximises it.  Over turn-drift sequences
(piecewise constant with values in ``{-1, 0, 1}`` x drift and up to two switches, plus
random ones) the maximum is searched, not guaranteed.  Every returned point is simulated
forward with the model's own step, so it is a truly reachable position: the convex hull of
these points lies inside the true reachable hull (ratios against it are upper bounds of the
true ratios), and a sound set must contain them all.
"""

from __future__ import annotations

import math

import numpy as np

from premonitor.models.base import NUMPY_OPS
from premonitor.models.fixedwing import SPEED_FLOOR


def drift_sequences(steps: int, rng: np.random.Generator, n_two_switch: int = 600, n_random: int = 200) -> np.ndarray:
    """Turn-drift sequences ``(S, steps)`` in units of the drift bound."""
    vals = (-1.0, 0.0, 1.0)
    seqs = [np.full(steps, v) for v in vals]
    for s in range(steps + 1):               # one switch, every position
        for a in vals:
            for b in vals:
                if a != b:
                    seqs.append(np.r_[np.full(s, a), np.full(steps - s, b)])
    for _ in range(n_two_switch):            # two switches, random positions and values
        s1, s2 = np.sort(rng.integers(0, steps + 1, 2))
        a, b, c = rng.choice(vals, 3)
        seqs.append(np.r_[np.full(s1, a), np.full(s2 - s1, b), np.full(steps - s2, c)])
    seqs.append(np.zeros(steps))
    out = np.array(seqs)
    rand = rng.uniform(-1, 1, (n_random, steps))
    rand[: n_random // 2] = np.sign(rand[: n_random // 2])
    return np.concatenate([out, rand])


def ct_extreme_points(fm, speed_low: float, speed_high: float, omega0: float, steps: int, h: float,
                      directions: np.ndarray, drifts: np.ndarray) -> list[np.ndarray]:
    """Per step ``k = 1..steps``: reachable positions ``(S * D, 2)`` extreme in each direction.

    ``fm`` is a :class:`~premonitor.models.ct.CTForwardModel` (or subclass); ``drifts`` come
    from :func:`drift_sequences`; ``directions`` ``(D, 2)`` unit vectors.
    """
    p = fm.parameters
    W, drift = p.velocity_disturbance, p.turn_rate_drift
    lo, hi = fm.initial_box(speed_low, speed_high)
    S, D = drifts.shape[0], directions.shape[0]
    omega = omega0 + drift * np.concatenate([np.zeros((S, 1)), np.cumsum(drifts, axis=1)[:, :-1]], axis=1)  # (S, N)
    a = omega * h
    sin, cos = np.sin(a), np.cos(a)
    hs, hv = h * NUMPY_OPS.sinc(a), h * NUMPY_OPS.versinc(a)
    d = np.broadcast_to(directions[None, :, :], (S, D, 2))
    out = []
    for k in range(1, steps + 1):
        mu = np.zeros((S, D, 2))                       # costate of the velocity after step n
        coef = [None] * k                              # coef[j]: of w_j (added after step j), j < k - 1
        for n in range(k - 1, -1, -1):
            if n < k - 1:
                coef[n] = mu.copy()
            c, s_, a1, a2 = cos[:, n, None], sin[:, n, None], hs[:, n, None], hv[:, n, None]
            # position increment h M v: x += hs vx - hv vy, y += hv vx + hs vy; velocity R(a) v
            mx = a1 * d[..., 0] + a2 * d[..., 1] + c * mu[..., 0] + s_ * mu[..., 1]
            my = -a2 * d[..., 0] + a1 * d[..., 1] - s_ * mu[..., 0] + c * mu[..., 1]
            mu = np.stack([mx, my], axis=-1)
        x = np.where(d[..., 0] > 0, hi[0], lo[0])
        y = np.where(d[..., 1] > 0, hi[2], lo[2])
        vx = np.where(mu[..., 0] > 0, hi[1], lo[1])
        vy = np.where(mu[..., 1] > 0, hi[3], lo[3])
        state = (x, vx, y, vy)
        inputs = (np.broadcast_to(omega[:, 0, None], (S, D)).copy(),)
        for n in range(k):
            if n < k - 1:
                w = W * np.where(coef[n] > 0, 1.0, -1.0)
            else:
                w = np.zeros((S, D, 2))
            dist = (w[..., 0], w[..., 1], np.broadcast_to(drift * drifts[:, n, None], (S, D)))
            state, inputs = fm.forward_step(state, inputs, dist, h, ops=NUMPY_OPS)
        out.append(np.stack([state[0].ravel(), state[2].ravel()], axis=1))
    return out


def fixed_wing_trajectories(fm, speed_low: float, speed_high: float, omega0: float, rng: np.random.Generator, n: int,
                            steps: int = 15, floor_speed: bool = True, return_initial: bool = False):
    """Positions ``(n, steps, 2)`` of adversarial trajectories of a fixed-wing forward model from one cell.

    ``fm`` is a :class:`~premonitor.models.fixedwing.FixedWingForwardModel` (either mode); its ``h`` is the step.

    Every trajectory stays inside what the sets must hold (docs/forward-model.md): per-step turn rates in
    :meth:`FixedWingForwardModel.turn_rate_interval`, the moving speed within the speed band of the carried
    velocity, the summed turn in the heading band and the summed distance in the distance band (steady mode;
    the manoeuvre mode's distance band, if it has one), the velocity disturbance in its box, the initial
    velocity anywhere in the initial box (corners half the time).  Policies: turn rate random, at the top, at
    the bottom, switching between them at a random step (both ways), or aimed at a random direction (the
    support extreme of that direction, with noise); speed change random, at either bound, switching at a random
    step, or by the sign of the cosine to the aimed direction against a random threshold.  The moving speed is
    floored at 0, as in the model (it is the magnitude of the ground velocity; a reversal is a heading change of pi,
    which the turn-rate and heading bounds govern): at slow cells, where the speed band reaches the cell's lowest
    speed, the drawn relative speed change would otherwise reverse the moving velocity.  ``floor_speed=False``
    drops the floor (backward moves: not futures of the model; only to show that the floor matters).  Paths that
    a narrowing band leaves without an allowed step
    are dropped, so fewer than ``n`` may come back.  ``return_initial``: also return the kept paths' initial states
    ``(n', 4)`` (``x, vx, y, vy``, body frame), the same draws.
    """
    p = fm.parameters
    h = fm.h
    low, high = fm.initial_box(speed_low, speed_high)
    corner = rng.uniform(size=n) < 0.5
    vx = np.where(corner, np.where(rng.uniform(size=n) < 0.5, low[1], high[1]), rng.uniform(low[1], high[1], n))
    vy = np.where(corner, np.where(rng.uniform(size=n) < 0.5, low[3], high[3]), rng.uniform(low[3], high[3], n))
    x = rng.uniform(low[0], high[0], n)
    y = rng.uniform(low[2], high[2], n)
    initial = np.stack([x, vx, y, vy], axis=1)
    c0 = np.hypot(vx, vy)
    beta = np.arctan2(vy, vx)
    turn = rng.integers(0, 6, n)                  # random, top, bottom, top->bottom, bottom->top, aimed
    speed = rng.integers(0, 5, n)                 # random, +, -, -->+, by the cosine to the aim
    switch = rng.integers(0, steps + 1, n)
    switch_speed = rng.integers(0, steps + 1, n)
    aim = rng.uniform(-np.pi, np.pi, n)
    tau = rng.uniform(-1.0, 1.0, n)
    noise = np.where(rng.uniform(size=n) < 0.5, 0.0, rng.uniform(0, 0.5, n))
    psi = np.zeros(n)
    flown = np.zeros(n)
    out = np.empty((n, steps, 2))
    v_box = np.full(n, low[1])
    om = np.full(n, omega0)
    valid = np.ones(n, dtype=bool)      # a band that narrows can leave a path no allowed continuation: dropped
    for k in range(steps):
        m = k + 1
        lo, hi = fm.turn_rate_interval(k, v_box, om)
        u = rng.uniform(size=n)
        u = np.where(turn == 1, 1.0, np.where(turn == 2, 0.0, u))
        u = np.where(turn == 3, (k < switch).astype(float), u)
        u = np.where(turn == 4, (k >= switch).astype(float), u)
        rate = lo + u * (hi - lo)
        wanted = np.angle(np.exp(1j * (aim - beta - psi))) / (0.5 * h) + rng.normal(0, 1, n) * noise
        rate = np.where(turn == 5, np.clip(wanted, lo, hi), rate)
        if fm.steady and math.isfinite(p.heading_deviation(m, h)):
            dev_lo, dev_hi = p.heading_interval(m, h, om)
            centre = p.nominal_heading(m, h, omega0)
            rate = np.clip(rate, np.maximum(lo, (centre + dev_lo - psi) / h),
                           np.minimum(hi, (centre + dev_hi - psi) / h))
            rate = np.clip(rate, lo, hi)
            turned_by = psi + rate * h - centre
            valid &= (turned_by >= dev_lo - 1e-12) & (turned_by <= dev_hi + 1e-12)
        # the speed change of the moving velocity: |e| <= a_n |c_0| / v_lo (the model's relative band)
        e_max = fm.speed_deviation(m) * c0 / max(low[1], SPEED_FLOOR) * (1 - 1e-9)
        e = rng.uniform(-1, 1, n) * e_max
        e = np.where(speed == 1, e_max, np.where(speed == 2, -e_max, e))
        e = np.where(speed == 3, np.where(k < switch_speed, -e_max, e_max), e)
        phi = beta + psi + 0.5 * rate * h
        e = np.where(speed == 4, np.where(np.cos(phi - aim) >= tau, e_max, -e_max), e)
        if floor_speed:           # moving speed (1 + e / c0) |c0| >= 0: the model's floor
            e = np.maximum(e, -c0 * (1 - 1e-9))
        E = fm.distance_deviation(m)
        if math.isfinite(E):
            e = np.clip(np.clip(e, (-E * (1 - 1e-9) - flown) / h, (E * (1 - 1e-9) - flown) / h), -e_max, e_max)
            if floor_speed:       # the band's clip raises e or lowers it to >= 0: the floor still holds
                e = np.maximum(e, -c0 * (1 - 1e-9))
            valid &= np.abs(flown + h * e) <= E
        along = e / c0
        ex, ey = vx * (1 + along), vy * (1 + along)
        moved = fm.model.step_components((x, ex, y, ey), (rate,), h)
        turned = fm.model.step_components((x, vx, y, vy), (rate,), h)
        w = rng.choice([-1.0, 1.0], size=(2, n)) * p.velocity_disturbance * np.where(rng.uniform(size=n) < 0.5, 1.0,
                                                                                      rng.uniform(size=n))
        x, vx, y, vy = moved[0], turned[1] + w[0], moved[2], turned[3] + w[1]
        psi = psi + rate * h
        flown = flown + h * e
        out[:, k, 0], out[:, k, 1] = x, y
    if return_initial:
        return out[valid], initial[valid]
    return out[valid]

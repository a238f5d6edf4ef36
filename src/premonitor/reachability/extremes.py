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

import numpy as np

from premonitor.models.base import NUMPY_OPS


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

"""The grid Bayesian filter of paper Section IV.

For grid points ``u_1..u_K`` with prior ``P(u_j)``, a new measurement ``z(t)``
with the previous accepted one ``z(t - dt)``:

1. predict ``f(z(t - dt), u_j, dt)`` with the vehicle model stepped by the actual
   ``dt`` (irregular sampling is fine);
2. ``log L_j = log P(u_j) - 1/2 sum_i ((z_i - f_i) / sigma_i)^2`` (Gaussian
   measurement noise with per-component standard deviations ``sigma``; angle
   components are wrapped to ``(-pi, pi]``), normalised with log-sum-exp;
3. ``prior_next = (1 - epsilon) posterior + epsilon p0``.

Refusals, none of which touch the distribution: a non-finite measurement or
noise value, a measurement whose residual is not finite (overflow from a
garbage value such as 1e308), and a timestamp not after the previous one, are
skipped; a gap
longer than ``max_gap`` resets to ``p0`` and re-anchors; a measurement that no
grid point explains (smallest chi-square above ``mismatch_chi2``) is a model
mismatch: the distribution resets to ``p0`` and the measurement becomes the
new anchor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import logsumexp

from premonitor.estimation.base import FilterEvent, FilterUpdate
from premonitor.models.base import VehicleModel

#: Reason of a measurement skipped because its residual overflowed (garbage such as 1e308, or a tiny sigma).
NONFINITE_RESIDUAL = "non-finite residual (measurement, noise or prediction out of range)"


@dataclass(frozen=True)
class InputGrid:
    """Fixed grid points of the unknown input and the base distribution ``p0``.

    Attributes
    ----------
    points : numpy.ndarray
        ``(K, n_inputs)`` grid points.
    base : numpy.ndarray
        ``(K,)`` base distribution ``p0`` (uniform unless given), sums to 1.
    """

    points: np.ndarray
    base: np.ndarray | None = None

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=float)
        if points.ndim == 1:
            points = points[:, None]
        if points.ndim != 2 or len(points) == 0 or not np.all(np.isfinite(points)):
            raise ValueError("grid points must be a non-empty finite (K, n_inputs) array")
        base = np.full(len(points), 1.0 / len(points)) if self.base is None else np.asarray(self.base, dtype=float)
        if base.shape != (len(points),) or np.any(base < 0) or not np.all(np.isfinite(base)) or base.sum() <= 0:
            raise ValueError("base distribution must be (K,) non-negative with a positive sum")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "base", base / base.sum())

    @classmethod
    def linspace(cls, low: float, high: float, count: int) -> "InputGrid":
        """Uniform 1-D grid of ``count`` points from ``low`` to ``high`` inclusive."""
        if count < 1 or not (math.isfinite(low) and math.isfinite(high)) or low > high:
            raise ValueError("need count >= 1 and finite low <= high")
        return cls(np.linspace(low, high, count)[:, None])

    @classmethod
    def cell_centres(cls, lows, highs, counts) -> "InputGrid":
        """Product grid of cell centres: ``counts[i]`` equal cells over ``[lows[i], highs[i]]``.

        Example 5.2 uses 20 x 20 cells over ``[-0.5, 0.5]^2`` (400 points).
        """
        axes = [low + (np.arange(n) + 0.5) * (high - low) / n for low, high, n in zip(lows, highs, counts)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return cls(np.stack([m.ravel() for m in mesh], axis=-1))

    def __len__(self) -> int:
        return len(self.points)

    def nearest(self, value) -> int:
        """Index of the grid point nearest to ``value``."""
        return int(np.argmin(np.sum((self.points - np.atleast_1d(value)) ** 2, axis=-1)))


@dataclass(frozen=True)
class FilterConfig:
    """Settings of :class:`GridBayesFilter`.

    Attributes
    ----------
    epsilon : float
        Weight of ``p0`` in the transition ``prior = (1 - eps) posterior + eps p0``.
    measurement_noise : tuple of float
        Default per-component standard deviations in model state coordinates
        (CT: x, vx, y, vy).  Overridden per measurement when one is given.
    max_gap : float
        Longest accepted time (s) between measurements; longer gaps reset.
    mismatch_chi2 : float
        A measurement whose smallest squared normalised residual over all grid
        points exceeds this is a model mismatch (default 50: far beyond the
        chi-square 1e-9 quantile for 4 components).
    """

    epsilon: float = 0.3
    measurement_noise: tuple[float, ...] = (1.0, 0.5, 1.0, 0.5)
    max_gap: float = 2.0
    mismatch_chi2: float = 50.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {self.epsilon}")
        if not all(math.isfinite(s) and s > 0 for s in self.measurement_noise):
            raise ValueError("measurement_noise must be positive and finite")
        if not self.max_gap > 0:
            raise ValueError("max_gap must be positive")
        if not self.mismatch_chi2 > 0:
            raise ValueError("mismatch_chi2 must be positive")


@dataclass
class GridBayesFilter:
    """Categorical Bayes filter over a fixed input grid.

    Parameters
    ----------
    model : VehicleModel
    grid : InputGrid
    config : FilterConfig
    """

    model: VehicleModel
    grid: InputGrid
    config: FilterConfig = field(default_factory=FilterConfig)

    def __post_init__(self) -> None:
        if self.grid.points.shape[1] != len(self.model.input_names):
            raise ValueError(f"grid has {self.grid.points.shape[1]} input dimensions, "
                             f"model {self.model.name!r} has {len(self.model.input_names)}")
        if len(self.config.measurement_noise) != len(self.model.state_names):
            raise ValueError(f"measurement_noise needs {len(self.model.state_names)} components "
                             f"{self.model.state_names} for model {self.model.name!r}")
        self.reset()

    def reset(self) -> None:
        """Forget the anchor measurement and return to ``p0``."""
        self._anchor_t: float | None = None
        self._anchor_state: np.ndarray | None = None
        self.posterior = self.grid.base.copy()
        self.prior = self.grid.base.copy()

    def _restart(self, t: float, state: np.ndarray) -> None:
        self.posterior = self.grid.base.copy()
        self.prior = self.grid.base.copy()
        self._anchor_t, self._anchor_state = t, state

    def _result(self, event: FilterEvent, reason: str, **extra) -> FilterUpdate:
        return FilterUpdate(event, reason, self.posterior.copy(), self.prior.copy(), **extra)

    def update(self, t: float, state, noise=None) -> FilterUpdate:
        """Process the measurement ``state`` (model coordinates) taken at time ``t``.

        Parameters
        ----------
        t : float
            Measurement time (s).
        state : array_like
            ``(n_state,)`` measured model state.
        noise : array_like, optional
            ``(n_state,)`` standard deviations for this measurement.

        Returns
        -------
        FilterUpdate
        """
        state = np.asarray(state, dtype=float)
        sigma = np.asarray(self.config.measurement_noise if noise is None else noise, dtype=float)
        if not (math.isfinite(t) and np.all(np.isfinite(state)) and np.all(np.isfinite(sigma)) and np.all(sigma > 0)):
            return self._result(FilterEvent.SKIPPED_NONFINITE, "non-finite time, measurement or noise")
        if self._anchor_t is None:
            self._restart(t, state)
            return self._result(FilterEvent.STARTED, "filter started from its prior")
        dt = t - self._anchor_t
        if dt <= 0:
            what = "repeated" if dt == 0 else "earlier"
            return self._result(FilterEvent.SKIPPED_NOT_LATER, f"{what} timestamp ({dt:+.3f} s)", dt=dt)
        if dt > self.config.max_gap:
            self._restart(t, state)
            return self._result(FilterEvent.RESET_GAP, f"gap of {dt:.3f} s > {self.config.max_gap} s: reset", dt=dt)
        with np.errstate(over="ignore", invalid="ignore"):
            predicted = self.model.step(self._anchor_state[None, :], self.grid.points, dt)
            residual = state[None, :] - predicted
            for i in self.model.angle_components:
                residual[:, i] = (residual[:, i] + np.pi) % (2.0 * np.pi) - np.pi
            chi2 = np.sum((residual / sigma) ** 2, axis=-1)
        if not np.all(np.isfinite(chi2)):  # overflow from garbage: no update, no mismatch reset, no anchor
            return self._result(FilterEvent.SKIPPED_NONFINITE, NONFINITE_RESIDUAL, dt=dt)
        min_chi2 = float(np.min(chi2))
        if not min_chi2 <= self.config.mismatch_chi2:
            self._restart(t, state)
            return self._result(FilterEvent.MODEL_MISMATCH,
                                f"no grid point explains the measurement (min chi2 {min_chi2:.1f} > "
                                f"{self.config.mismatch_chi2}): reset to p0", min_chi2=min_chi2, dt=dt)
        with np.errstate(divide="ignore"):
            log_post = np.log(self.prior) - 0.5 * chi2
        log_post -= logsumexp(log_post)
        posterior = np.exp(log_post)
        posterior /= posterior.sum()
        self.posterior = posterior
        eps = self.config.epsilon
        self.prior = (1.0 - eps) * posterior + eps * self.grid.base
        self._anchor_t, self._anchor_state = t, state
        return self._result(FilterEvent.UPDATED, "", min_chi2=min_chi2, dt=dt)

    def mode(self) -> np.ndarray:
        """Grid point of highest posterior weight."""
        return self.grid.points[int(np.argmax(self.posterior))]

    def mean(self) -> np.ndarray:
        """Posterior mean of the input."""
        return self.posterior @ self.grid.points

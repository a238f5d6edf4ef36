"""What a predictor is.

A predictor answers, for a measured state (model coordinates), grid points of
the input with their posterior weights, a set of obstacles and horizons given in
steps of the forward model: the summed weight of grid points whose predicted
positions meet each obstacle, for two questions:

* ``at_horizon``: the position at ``t0 + N h`` (the paper's question);
* ``within_horizon``: any position at steps ``1..N``.

The reach-table predictor returns upper bounds (sound sets); the sampling
predictor returns Monte-Carlo estimates, which can miss collisions.

A *batch* predictor (the reach table) also answers ``V`` vehicles in one call,
``predict_batch(states, weights, obstacles, at_steps, n_within, measurement_sigma,
rows) -> BatchPrediction``; the single and the fleet monitor both use it, a
single vehicle being a batch of one.  The fleet also passes ``exact_within``
(the within steps it reads) and ``threshold`` (the time to violation's): the
within bounds of the other steps are then upper bounds, computed lazily
(``TablePredictor.predict_batch``).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from premonitor.geometry.obstacles import ObstacleSet


class PredictionStatus(enum.Enum):
    """How a prediction was obtained."""

    OK = "ok"
    ONLINE_FALLBACK = "online_fallback"   # computed online: the table did not cover the state
    UNKNOWN = "unknown"                   # no sound answer available


@dataclass(frozen=True)
class Prediction:
    """Collision-probability figures for each horizon and obstacle.

    Attributes
    ----------
    horizon_steps : tuple of int
    at_horizon : numpy.ndarray
        ``(H, O)`` summed weights (NaN when the status is UNKNOWN).
    within_horizon : numpy.ndarray
        ``(H, O)`` summed weights for "any step up to the horizon".
    status : PredictionStatus
    detail : str
        Why a fallback or UNKNOWN happened.
    """

    horizon_steps: tuple[int, ...]
    at_horizon: np.ndarray
    within_horizon: np.ndarray
    status: PredictionStatus = PredictionStatus.OK
    detail: str = ""

    @classmethod
    def unknown(cls, horizon_steps: tuple[int, ...], n_obstacles: int, detail: str) -> "Prediction":
        nan = np.full((len(horizon_steps), n_obstacles), np.nan)
        return cls(tuple(horizon_steps), nan, nan.copy(), PredictionStatus.UNKNOWN, detail)


#: Status codes of :attr:`BatchPrediction.status` (``P_IDLE``: not asked).
P_OK, P_FALLBACK, P_UNKNOWN, P_IDLE = range(4)


@dataclass(frozen=True)
class BatchPrediction:
    """Bounds of a batch of vehicles (a batch predictor such as :meth:`~premonitor.table.TablePredictor.predict_batch`).

    Attributes
    ----------
    at : numpy.ndarray
        ``(V, Ha, O)`` at-horizon bounds at the asked steps (NaN where no answer).
    within : numpy.ndarray
        ``(V, N, O)`` within-horizon bounds at steps ``1..N`` (NaN where no answer).
    status : numpy.ndarray
        ``(V,)`` int8 codes ``P_OK``, ``P_FALLBACK`` (sets computed online),
        ``P_UNKNOWN``, ``P_IDLE``.
    detail : list of str
        Per vehicle, why a fallback or UNKNOWN happened.
    """

    at: np.ndarray
    within: np.ndarray
    status: np.ndarray
    detail: list


class Predictor(Protocol):
    """Anything that turns (state, weights) into a :class:`Prediction`."""

    name: str
    h: float

    def predict(self, state: np.ndarray, grid_points: np.ndarray, weights: np.ndarray,
                obstacles: ObstacleSet, horizon_steps: tuple[int, ...]) -> Prediction:
        """Predict for measured ``state`` with input ``grid_points`` (K, n) weighted by ``weights`` (K,)."""


def weights_of_hits(weights: np.ndarray, hits: np.ndarray) -> np.ndarray:
    """Sum ``weights`` (K,) over grid points where ``hits`` (..., K, O) is True -> (..., O)."""
    return np.einsum("k,...ko->...o", weights, hits.astype(float))


def predict_for_measurement(predictor: Predictor, state: np.ndarray, grid_points: np.ndarray, weights: np.ndarray,
                            obstacles: ObstacleSet, horizon_steps: tuple[int, ...],
                            measurement_sigma: tuple[float, float] | None = None) -> Prediction:
    """``predictor.predict(...)``, handing ``measurement_sigma`` (sigma_position, sigma_velocity) on to a
    noise-aware predictor (one whose ``accepts_measurement_sigma`` is true) and to no other."""
    if measurement_sigma is not None and getattr(predictor, "accepts_measurement_sigma", False):
        return predictor.predict(state, grid_points, weights, obstacles, horizon_steps,
                                 measurement_sigma=measurement_sigma)
    return predictor.predict(state, grid_points, weights, obstacles, horizon_steps)

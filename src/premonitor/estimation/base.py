"""What an input estimator reports after each measurement.

The estimator keeps a categorical distribution over K fixed grid points of the
unmeasured input.  Each measurement either updates it (Bayes rule, then the
epsilon transition) or is refused for a stated reason; the distribution is never
NaN and never all zeros.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class FilterEvent(enum.Enum):
    """What the filter did with a measurement."""

    UPDATED = "updated"
    STARTED = "started"            # first measurement (or first after a reset): anchor only
    SKIPPED_NONFINITE = "skipped_nonfinite"
    SKIPPED_NOT_LATER = "skipped_not_later"   # repeated or earlier timestamp
    RESET_GAP = "reset_gap"
    MODEL_MISMATCH = "model_mismatch"


@dataclass(frozen=True)
class FilterUpdate:
    """Result of one measurement.

    Attributes
    ----------
    event : FilterEvent
    reason : str
        Human-readable explanation (empty for a plain update).
    posterior : numpy.ndarray
        ``(K,)`` weights to predict with (after Bayes, before the epsilon mix).
    prior : numpy.ndarray
        ``(K,)`` prior for the next measurement (epsilon transition applied).
    min_chi2 : float
        Smallest normalised squared residual over the grid (NaN when no update ran).
    dt : float
        Time since the previous accepted measurement (NaN when none).
    """

    event: FilterEvent
    reason: str
    posterior: np.ndarray
    prior: np.ndarray
    min_chi2: float = float("nan")
    dt: float = float("nan")

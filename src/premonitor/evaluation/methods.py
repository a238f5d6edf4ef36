"""The methods an evaluation scores: a small registry of predictor factories.

A :class:`Method` names a predictor, says how its output is swept into an
operating curve (``kind``) and builds the predictor from a :class:`MethodContext`
(the reach table's predictor, forward model, grid and monitor settings, and,
for fitted methods, calibration data from flights outside the fold being
scored).  Add a method with :func:`register_method`; ``evaluate(methods=...)``
scores any registered names.

Kinds:

* ``probability``: the output is a collision-probability figure; alarm when it
  is >= theta; the curve sweeps theta.
* ``margin``: the predictor has ``clearance()`` (metres from its predicted
  shape to the obstacle); alarm when the clearance is <= the margin; the curve
  sweeps the margin.
* ``conformal``: a margin method whose margin is fitted on other flights at a
  miscoverage ``alpha``; the curve sweeps alpha (refitted per fold).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from premonitor.prediction.baselines import (ConformalTurnPredictor, ConstantTurnPredictor,
                                             ConstantVelocityPredictor, DiscPredictor, conformal_margins)
from premonitor.prediction.sampling import SamplingPredictor

PROBABILITY, MARGIN, CONFORMAL = "probability", "margin", "conformal"


@dataclass(frozen=True)
class MethodContext:
    """What a factory may use to build its predictor.

    Attributes
    ----------
    table_predictor : TablePredictor
        The run's reach-table predictor (its grid is the filter's grid).
    settings : MonitorSettings
        Epsilon, threshold, samples per point, seed.
    baseline_margin : float
        Margin (m) of the fixed-margin baselines at their operating point.
    alpha : float
        Miscoverage of the conformal baseline at its operating point.
    calibration : Calibration or None
        Residuals of the constant-turn path on flights outside the fold being
        scored (None when the method is not fitted).
    """

    table_predictor: object
    settings: object
    baseline_margin: float = 5.0
    alpha: float = 0.05
    calibration: object = None

    @property
    def forward_model(self):
        return self.table_predictor.forward_model

    @property
    def h(self) -> float:
        return self.table_predictor.h


@dataclass(frozen=True)
class Method:
    """A scored method: its name, how its curve is swept, its factory, whether it is fitted on other folds."""

    name: str
    kind: str
    build: Callable[[MethodContext], object]
    fitted: bool = False
    description: str = ""


_REGISTRY: dict[str, Method] = {}

#: the paper's two methods, always scored
PAPER_METHODS = ("reach", "sampling")
#: ``--baselines``
BASELINES = ("cv", "ct", "disc", "ct-conformal")


def register_method(method: Method, replace: bool = False) -> Method:
    """Add ``method`` to the registry (``replace`` to overwrite a name)."""
    if method.kind not in (PROBABILITY, MARGIN, CONFORMAL):
        raise ValueError(f"unknown method kind {method.kind!r}")
    if method.name in _REGISTRY and not replace:
        raise ValueError(f"method {method.name!r} is already registered")
    _REGISTRY[method.name] = method
    return method


def get_method(name: str) -> Method:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r} (registered: {', '.join(sorted(_REGISTRY))})") from None


def registered_methods() -> tuple[str, ...]:
    return tuple(_REGISTRY)


@dataclass
class Calibration:
    """Constant-turn residuals (m) per flight, for split-conformal margins.

    ``at[track][n]``: distance between the constant-turn prediction and the true
    position after ``n`` steps, one value per admissible tick of the flight;
    ``within[track][n]``: the largest such distance over steps ``1..n``.
    """

    at: dict[int, dict[int, np.ndarray]] = field(default_factory=dict)
    within: dict[int, dict[int, np.ndarray]] = field(default_factory=dict)

    def subset(self, tracks) -> "Calibration":
        keep = set(tracks)
        return Calibration({t: v for t, v in self.at.items() if t in keep},
                           {t: v for t, v in self.within.items() if t in keep})

    def pooled(self, which: str = "at") -> dict[int, np.ndarray]:
        src = self.at if which == "at" else self.within
        steps = sorted({n for v in src.values() for n in v})
        return {n: np.concatenate([v[n] for v in src.values() if n in v] or [np.zeros(0)]) for n in steps}

    def rows(self) -> int:
        pooled = self.pooled()
        return int(min((len(v) for v in pooled.values()), default=0))

    def margins(self, alpha: float) -> tuple[dict[int, float], dict[int, float]]:
        return conformal_margins(self.pooled("at"), self.pooled("within"), alpha)


def _reach(ctx: MethodContext):
    return ctx.table_predictor


def _sampling(ctx: MethodContext):
    s = ctx.settings
    return SamplingPredictor(ctx.forward_model, ctx.h, s.samples_per_point, s.seed)


def _cv(ctx: MethodContext):
    return ConstantVelocityPredictor(ctx.forward_model.model, ctx.h, ctx.baseline_margin)


def _ct(ctx: MethodContext):
    return ConstantTurnPredictor(ctx.forward_model.model, ctx.h, ctx.baseline_margin)


def _disc(ctx: MethodContext):
    return DiscPredictor(ctx.forward_model.model, ctx.h, ctx.baseline_margin)


def _conformal(ctx: MethodContext):
    if ctx.calibration is None or ctx.calibration.rows() == 0:
        raise ValueError("ct-conformal needs calibration rows from other flights")
    at, within = ctx.calibration.margins(ctx.alpha)
    return ConformalTurnPredictor(ctx.forward_model.model, ctx.h, margin=at, margin_within=within, alpha=ctx.alpha,
                                  calibration_rows=ctx.calibration.rows())


register_method(Method("reach", PROBABILITY, _reach, description="reach-table upper bound (the paper's monitor)"))
register_method(Method("sampling", PROBABILITY, _sampling, description="Monte-Carlo sampling, 100 per grid point"))
register_method(Method("cv", MARGIN, _cv, description="constant velocity + margin"))
register_method(Method("ct", MARGIN, _ct, description="constant turn rate (posterior mean) + margin"))
register_method(Method("disc", MARGIN, _disc, description="heading-free disc of radius speed x horizon + margin"))
register_method(Method("ct-conformal", CONFORMAL, _conformal, fitted=True,
                       description="constant turn + split-conformal margin fitted on other flights"))

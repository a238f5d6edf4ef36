"""Predictors: from a measured state and input weights to collision-probability bounds."""

from premonitor.prediction.base import Prediction, PredictionStatus, Predictor
from premonitor.prediction.baselines import (ConformalTurnPredictor, ConstantTurnPredictor, ConstantVelocityPredictor,
                                             DiscPredictor, conformal_quantile)
from premonitor.prediction.sampling import SamplingPredictor

__all__ = ["ConformalTurnPredictor", "ConstantTurnPredictor", "ConstantVelocityPredictor", "DiscPredictor",
           "Prediction", "PredictionStatus", "Predictor", "SamplingPredictor", "conformal_quantile"]

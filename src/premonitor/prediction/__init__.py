"""Predictors: from a measured state and input weights to collision-probability bounds."""

from premonitor.prediction.base import Prediction, PredictionStatus, Predictor
from premonitor.prediction.sampling import SamplingPredictor

__all__ = ["Prediction", "PredictionStatus", "Predictor", "SamplingPredictor"]

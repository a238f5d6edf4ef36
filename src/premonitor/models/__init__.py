"""Vehicle models (paper Ex. 2.1, 2.2) and their bounded forward models (Ex. 5.1).

Every model step is written once against a small set of operations (:class:`Ops`):
plain float arrays use :data:`NUMPY_OPS`; the reachability engine passes Taylor-model
arrays with their own ops, so one definition drives simulation and set evaluation.
"""

from premonitor.models.base import NUMPY_OPS, ForwardModel, NumpyOps, Ops, VehicleModel
from premonitor.models.ct import CoordinatedTurn, CTForwardModel, CTForwardParameters
from premonitor.models.dubins import Dubins, DubinsForwardModel, DubinsForwardParameters
from premonitor.models.elementary import sinc, versinc

__all__ = [
    "NUMPY_OPS", "NumpyOps", "Ops", "VehicleModel", "ForwardModel",
    "CoordinatedTurn", "CTForwardModel", "CTForwardParameters",
    "Dubins", "DubinsForwardModel", "DubinsForwardParameters",
    "sinc", "versinc", "get_model", "get_forward_model",
]


def get_model(name: str) -> VehicleModel:
    """Return the vehicle model called ``name`` (``"ct"`` or ``"dubins"``)."""
    if name == "ct":
        return CoordinatedTurn()
    if name == "dubins":
        return Dubins()
    raise ValueError(f"unknown model {name!r} (expected 'ct' or 'dubins')")


def get_forward_model(name: str, parameters=None) -> ForwardModel:
    """Return the forward model for model ``name`` with ``parameters`` (defaults if None)."""
    if name == "ct":
        return CTForwardModel(parameters or CTForwardParameters())
    if name == "dubins":
        return DubinsForwardModel(parameters or DubinsForwardParameters())
    raise ValueError(f"unknown model {name!r} (expected 'ct' or 'dubins')")

"""What a vehicle model and a forward model are.

A :class:`VehicleModel` is a deterministic discrete-time step ``x(t+h) = f(x(t), u, h)``
over a state vector (the measured quantities) and an input vector (the unmeasured
control input the filter estimates).  A :class:`ForwardModel` adds what the
predictor must cover (paper Section V): bounded per-step disturbances on the
state, a bounded per-step drift of the input, and a box of initial states in the
body frame.

Both are written against :class:`Ops`, so the same step evaluates float arrays
(simulation, filtering) and Taylor-model arrays (reachability).  A step function
receives its state and input as tuples of components, each an array of any
(broadcastable) batch shape, and uses only ``+ - *``, multiplication by floats and
the functions of ``ops``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from premonitor.models import elementary


class Ops(Protocol):
    """The elementary functions a model step may use."""

    def sin(self, a): ...
    def cos(self, a): ...
    def sinc(self, a): ...
    def versinc(self, a): ...


@dataclass(frozen=True)
class NumpyOps:
    """:class:`Ops` over float arrays (numpy)."""

    def sin(self, a):
        return np.sin(a)

    def cos(self, a):
        return np.cos(a)

    def sinc(self, a):
        return elementary.sinc(a)

    def versinc(self, a):
        return elementary.versinc(a)


NUMPY_OPS = NumpyOps()


class VehicleModel(Protocol):
    """A discrete-time vehicle model with an unmeasured input."""

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    angle_components: tuple[int, ...]
    """Indices of state components that are angles (residuals are wrapped)."""

    def step_components(self, state: Sequence, inputs: Sequence, h, ops: Ops = NUMPY_OPS) -> tuple:
        """One step on component tuples (the single definition of the dynamics)."""

    def step(self, state: np.ndarray, inputs: np.ndarray, h) -> np.ndarray:
        """One step on arrays: ``state[..., n_state]``, ``inputs[..., n_input]``."""

    def state_from_track(self, x, y, vx, vy) -> np.ndarray:
        """Model state ``[..., n_state]`` from ENU position and velocity."""

    def pose(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position ``[..., 2]``, heading (rad) and speed of model states."""

    def noise_from_track(self, sigma_position, sigma_velocity, speed) -> np.ndarray:
        """Per-component measurement standard deviations in model coordinates."""


def step_arrays(model: VehicleModel, state: np.ndarray, inputs: np.ndarray, h) -> np.ndarray:
    """Apply ``model.step_components`` to stacked arrays (last axis = components)."""
    state = np.asarray(state, dtype=float)
    inputs = np.asarray(inputs, dtype=float)
    out = model.step_components(tuple(np.moveaxis(state, -1, 0)), tuple(np.moveaxis(inputs, -1, 0)), h)
    return np.stack(np.broadcast_arrays(*out), axis=-1)


class ForwardModel(Protocol):
    """The bounded forward model of Section V, defined in the body frame.

    One forward step maps (state, input, disturbance) to (next state, next input):
    the vehicle model's step with the current input, then the state disturbance
    added, then the input drift added.  Disturbances are given as symbols in
    ``[-1, 1]`` scaled by :attr:`disturbance_half_widths`.
    """

    model: VehicleModel
    n_disturbances: int

    def disturbance_half_widths(self) -> np.ndarray:
        """Half widths of the per-step disturbances (state part, then input drift)."""

    def initial_box(self, speed_low: float, speed_high: float) -> tuple[np.ndarray, np.ndarray]:
        """Body-frame box (low, high) of initial states for a speed cell."""

    def forward_step(self, state: Sequence, inputs: Sequence, disturbance: Sequence, h,
                     ops: Ops = NUMPY_OPS) -> tuple[tuple, tuple]:
        """One forward step; ``disturbance`` components are already scaled (physical units)."""

    def position(self, state: Sequence) -> tuple:
        """The (x, y) components of a state tuple."""

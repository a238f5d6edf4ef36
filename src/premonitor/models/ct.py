"""Coordinated-turn model (paper Ex. 2.2) and its forward model (Ex. 5.1).

State ``(x, vx, y, vy)`` in ENU metres and m/s; input the turn rate ``Omega`` in
rad/s, counter-clockwise positive.  The step ``x(t+h) = A(Omega, h) x(t)`` is the
exact solution of the continuous constant-turn ODE ``x' = vx, vx' = -Omega vy,
y' = vy, vy' = Omega vx`` over ``h``.  With ``a = Omega h``::

    x'  = x + h sinc(a) vx - h versinc(a) vy
    vx' =     cos(a) vx    - sin(a) vy
    y'  = y + h versinc(a) vx + h sinc(a) vy
    vy' =     sin(a) vx    + cos(a) vy
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from premonitor import libm
from premonitor.models.base import NUMPY_OPS, Ops, step_arrays


@dataclass(frozen=True)
class CoordinatedTurn:
    """The coordinated-turn vehicle model (state ``x, vx, y, vy``; input ``turn_rate``)."""

    name: str = "ct"
    state_names: tuple[str, ...] = ("x", "vx", "y", "vy")
    input_names: tuple[str, ...] = ("turn_rate",)
    angle_components: tuple[int, ...] = ()

    def step_components(self, state: Sequence, inputs: Sequence, h, ops: Ops = NUMPY_OPS) -> tuple:
        """One exact constant-turn step on component tuples."""
        x, vx, y, vy = state
        (omega,) = inputs
        a = omega * h
        s, c = ops.sin(a), ops.cos(a)
        hs, hv = ops.sinc(a) * h, ops.versinc(a) * h
        return (
            x + hs * vx - hv * vy,
            c * vx - s * vy,
            y + hv * vx + hs * vy,
            s * vx + c * vy,
        )

    def step(self, state: np.ndarray, inputs: np.ndarray, h) -> np.ndarray:
        """One step; ``state[..., 4]``, ``inputs[..., 1]`` broadcast against each other."""
        return step_arrays(self, state, inputs, h)

    def state_from_track(self, x, y, vx, vy) -> np.ndarray:
        """Stack ENU position and velocity into CT states ``[..., 4]``."""
        return np.stack(np.broadcast_arrays(x, vx, y, vy), axis=-1).astype(float)

    def pose(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position ``[..., 2]``, heading (rad, from the velocity) and speed of states ``[..., 4]``."""
        state = np.asarray(state, dtype=float)
        return state[..., [0, 2]], libm.arctan2(state[..., 3], state[..., 1]), np.hypot(state[..., 1], state[..., 3])

    def noise_from_track(self, sigma_position, sigma_velocity, speed=None) -> np.ndarray:
        """Measurement standard deviations ``(x, vx, y, vy)``."""
        return np.stack(np.broadcast_arrays(sigma_position, sigma_velocity, sigma_position, sigma_velocity), axis=-1).astype(float)


@dataclass(frozen=True)
class CTForwardParameters:
    """Bounds of the CT forward model (paper Ex. 5.1 defaults).

    Attributes
    ----------
    velocity_disturbance : float
        Half width (m/s) of the per-step disturbance added to each body-frame
        velocity component after the turn step.
    turn_rate_drift : float
        Half width (rad/s) of the per-step change of the turn rate.
    position_box : float
        Half width (m) of the initial position box (GPS error), both axes.
    lateral_velocity_box : float
        Half width (m/s) of the initial body-frame lateral velocity.
    """

    velocity_disturbance: float = 0.3
    turn_rate_drift: float = 0.045
    position_box: float = 0.1
    lateral_velocity_box: float = 0.1

    def __post_init__(self) -> None:
        for name in ("velocity_disturbance", "turn_rate_drift", "position_box", "lateral_velocity_box"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


@dataclass(frozen=True)
class CTForwardModel:
    """CT forward model in the body frame.

    Step: ``(x, vx, y, vy) <- A(Omega, h) (x, vx, y, vy)``, then ``vx += w1``,
    ``vy += w2`` (body-frame axes) and ``Omega += w3``, with ``|w1|, |w2| <=
    velocity_disturbance`` and ``|w3| <= turn_rate_drift``.  Positions at step k are
    taken after the k-th step.
    """

    parameters: CTForwardParameters = CTForwardParameters()
    model: CoordinatedTurn = CoordinatedTurn()
    n_disturbances: int = 3

    def disturbance_half_widths(self) -> np.ndarray:
        p = self.parameters
        return np.array([p.velocity_disturbance, p.velocity_disturbance, p.turn_rate_drift])

    def initial_box(self, speed_low: float, speed_high: float) -> tuple[np.ndarray, np.ndarray]:
        p = self.parameters
        low = np.array([-p.position_box, speed_low, -p.position_box, -p.lateral_velocity_box])
        high = np.array([p.position_box, speed_high, p.position_box, p.lateral_velocity_box])
        return low, high

    def forward_step(self, state: Sequence, inputs: Sequence, disturbance: Sequence, h,
                     ops: Ops = NUMPY_OPS) -> tuple[tuple, tuple]:
        x, vx, y, vy = self.model.step_components(state, inputs, h, ops)
        w_vx, w_vy, w_omega = disturbance
        (omega,) = inputs
        return (x, vx + w_vx, y, vy + w_vy), (omega + w_omega,)

    def position(self, state: Sequence) -> tuple:
        return state[0], state[2]

    def body_state(self, speed, lateral_velocity=0.0, x=0.0, y=0.0) -> tuple:
        """Body-frame state tuple from speed along +x and a lateral velocity."""
        return (x, speed, y, lateral_velocity)

"""Dubins vehicle model (paper Ex. 2.1) and a forward model for it.

State ``(x, y, v, psi)``: ENU position, speed and heading (rad from +x, CCW);
inputs ``(u_v, u_psi)``: throttle (m/s^2) and steering rate (rad/s)::

    x'   = x + h v cos(psi) + h^2/2 u_v cos(psi)
    y'   = y + h v sin(psi) + h^2/2 u_v sin(psi)
    v'   = v + h u_v
    psi' = psi + h u_psi
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from premonitor import libm
from premonitor.models.base import NUMPY_OPS, Ops, step_arrays


@dataclass(frozen=True)
class Dubins:
    """The Dubins vehicle model (state ``x, y, v, psi``; inputs ``u_v, u_psi``)."""

    name: str = "dubins"
    state_names: tuple[str, ...] = ("x", "y", "v", "psi")
    input_names: tuple[str, ...] = ("u_v", "u_psi")
    angle_components: tuple[int, ...] = (3,)

    def step_components(self, state: Sequence, inputs: Sequence, h, ops: Ops = NUMPY_OPS) -> tuple:
        """One Dubins step on component tuples."""
        x, y, v, psi = state
        u_v, u_psi = inputs
        c, s = ops.cos(psi), ops.sin(psi)
        travel = v * h + u_v * (0.5 * h * h)
        return (x + travel * c, y + travel * s, v + u_v * h, psi + u_psi * h)

    def step(self, state: np.ndarray, inputs: np.ndarray, h) -> np.ndarray:
        """One step; ``state[..., 4]``, ``inputs[..., 2]`` broadcast against each other."""
        return step_arrays(self, state, inputs, h)

    def state_from_track(self, x, y, vx, vy) -> np.ndarray:
        """Dubins states ``[..., 4]`` from ENU position and velocity."""
        x, y, vx, vy = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, vx, vy)))
        return np.stack([x, y, np.hypot(vx, vy), libm.arctan2(vy, vx)], axis=-1)

    def pose(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position ``[..., 2]``, heading and speed of states ``[..., 4]``."""
        state = np.asarray(state, dtype=float)
        return state[..., :2], state[..., 3], state[..., 2]

    def noise_from_track(self, sigma_position, sigma_velocity, speed) -> np.ndarray:
        """Standard deviations ``(x, y, v, psi)``; heading sigma = velocity sigma / speed."""
        sp, sv, v = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (sigma_position, sigma_velocity, speed)))
        return np.stack([sp, sp, sv, sv / np.maximum(v, 0.5)], axis=-1)


@dataclass(frozen=True)
class DubinsForwardParameters:
    """Bounds of the Dubins forward model.

    The paper gives no numbers; these defaults mirror Ex. 5.1 and Ex. 5.2: the
    inputs drift per step by epsilon times their prior range (0.3 x 0.5), the
    initial position box is the GPS box, and small per-step disturbances act on
    speed and heading.

    Attributes
    ----------
    speed_disturbance : float
        Half width (m/s) of the per-step disturbance on the speed.
    heading_disturbance : float
        Half width (rad) of the per-step disturbance on the heading.
    throttle_drift : float
        Half width (m/s^2) of the per-step change of ``u_v``.
    steering_drift : float
        Half width (rad/s) of the per-step change of ``u_psi``.
    position_box : float
        Half width (m) of the initial position box.
    heading_box : float
        Half width (rad) of the initial heading about the body +x axis.
    """

    speed_disturbance: float = 0.05
    heading_disturbance: float = 0.01
    throttle_drift: float = 0.15
    steering_drift: float = 0.15
    position_box: float = 0.1
    heading_box: float = 0.01

    def __post_init__(self) -> None:
        for name in ("speed_disturbance", "heading_disturbance", "throttle_drift", "steering_drift",
                     "position_box", "heading_box"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


@dataclass(frozen=True)
class DubinsForwardModel:
    """Dubins forward model in the body frame.

    Step: the Dubins step with the current inputs, then ``v += w1``, ``psi += w2``,
    ``u_v += w3``, ``u_psi += w4`` with the half widths of the parameters.
    """

    parameters: DubinsForwardParameters = DubinsForwardParameters()
    model: Dubins = Dubins()
    n_disturbances: int = 4

    def disturbance_half_widths(self) -> np.ndarray:
        p = self.parameters
        return np.array([p.speed_disturbance, p.heading_disturbance, p.throttle_drift, p.steering_drift])

    def initial_box(self, speed_low: float, speed_high: float) -> tuple[np.ndarray, np.ndarray]:
        p = self.parameters
        low = np.array([-p.position_box, -p.position_box, speed_low, -p.heading_box])
        high = np.array([p.position_box, p.position_box, speed_high, p.heading_box])
        return low, high

    def forward_step(self, state: Sequence, inputs: Sequence, disturbance: Sequence, h,
                     ops: Ops = NUMPY_OPS) -> tuple[tuple, tuple]:
        x, y, v, psi = self.model.step_components(state, inputs, h, ops)
        w_v, w_psi, d_v, d_psi = disturbance
        u_v, u_psi = inputs
        return (x, y, v + w_v, psi + w_psi), (u_v + d_v, u_psi + d_psi)

    def position(self, state: Sequence) -> tuple:
        return state[0], state[1]

"""Rigid transforms between the world frame and a body frame.

A body frame is given by its origin ``(x0, y0)`` in the world frame and its
heading ``psi`` (rad, CCW from world +x): ``p_world = origin + R(psi) p_body``.
"""

from __future__ import annotations

import numpy as np


def rotate(points: np.ndarray, angle) -> np.ndarray:
    """Rotate ``points[..., 2]`` counter-clockwise by ``angle`` (broadcast over leading axes)."""
    points = np.asarray(points, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    x, y = points[..., 0], points[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def to_body_frame(points: np.ndarray, origin, heading) -> np.ndarray:
    """World points ``[..., 2]`` expressed in the body frame at ``origin`` with ``heading``."""
    return rotate(np.asarray(points, dtype=float) - np.asarray(origin, dtype=float), -np.asarray(heading))


def to_world_frame(points: np.ndarray, origin, heading) -> np.ndarray:
    """Body-frame points ``[..., 2]`` expressed in the world frame."""
    return rotate(points, heading) + np.asarray(origin, dtype=float)

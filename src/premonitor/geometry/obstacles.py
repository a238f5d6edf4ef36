"""Obstacles: closed convex polygons in the world frame (ENU metres).

An axis-aligned box is a convex polygon with four vertices (:func:`box`).  An
:class:`ObstacleSet` stacks obstacles into one padded vertex array so every test
runs over all obstacles at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from premonitor.geometry.predicates import convex_polygon_ccw
from premonitor.geometry.transforms import to_body_frame


@dataclass(frozen=True)
class ConvexPolygon:
    """A closed convex polygon (vertices stored counter-clockwise).

    Parameters
    ----------
    vertices : array_like
        ``(V, 2)`` vertices in either orientation, V >= 3, finite, simple,
        convex, with positive area (see
        :func:`premonitor.geometry.predicates.convex_polygon_ccw`, which
        decides this exactly).  Stored: the exact convex hull, CCW, without
        collinear or repeated vertices.
    name : str
        Label used in outputs.
    """

    vertices: np.ndarray
    name: str = "obstacle"

    def __post_init__(self) -> None:
        # exact orientation and convexity (geometry.predicates): correct at any coordinate magnitude;
        # what is stored is the exact convex hull, counter-clockwise, which the kernels assume
        v = convex_polygon_ccw(self.vertices, self.name)
        object.__setattr__(self, "vertices", v)

    @property
    def centroid(self) -> np.ndarray:
        """Vertex mean (inside the polygon, since it is convex)."""
        return self.vertices.mean(axis=0)


def box(xmin: float, xmax: float, ymin: float, ymax: float, name: str = "box") -> ConvexPolygon:
    """Axis-aligned box ``[xmin, xmax] x [ymin, ymax]`` as a :class:`ConvexPolygon`."""
    if not (xmin < xmax and ymin < ymax):
        raise ValueError(f"obstacle {name!r}: need xmin < xmax and ymin < ymax")
    return ConvexPolygon(np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]]), name)


def square(center_x: float, center_y: float, side: float, name: str = "square") -> ConvexPolygon:
    """Axis-aligned square of side ``side`` centred at ``(center_x, center_y)``."""
    half = side / 2.0
    return box(center_x - half, center_x + half, center_y - half, center_y + half, name)


@dataclass(frozen=True)
class ObstacleSet:
    """Obstacles stacked into a padded ``(O, V, 2)`` vertex array."""

    obstacles: tuple[ConvexPolygon, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "_vertices", self._stack())

    def __len__(self) -> int:
        return len(self.obstacles)

    @property
    def names(self) -> list[str]:
        return [o.name for o in self.obstacles]

    @property
    def vertices(self) -> np.ndarray:
        """``(O, V, 2)`` vertices, shorter polygons padded by repeating their last vertex (read-only)."""
        return self._vertices

    def _stack(self) -> np.ndarray:
        if not self.obstacles:
            return np.zeros((0, 3, 2))
        vmax = max(len(o.vertices) for o in self.obstacles)
        out = np.empty((len(self.obstacles), vmax, 2))
        for i, o in enumerate(self.obstacles):
            n = len(o.vertices)
            out[i, :n] = o.vertices
            out[i, n:] = o.vertices[-1]
        out.flags.writeable = False
        return out

    def in_body_frame(self, origin, heading) -> np.ndarray:
        """Vertices ``(O, V, 2)`` in the body frame at ``origin``/``heading`` (one transform per obstacle)."""
        return to_body_frame(self.vertices, origin, heading)

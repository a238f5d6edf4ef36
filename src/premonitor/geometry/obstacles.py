"""Obstacles: closed convex polygons in the world frame (ENU metres).

An axis-aligned box is a convex polygon with four vertices (:func:`box`).  An
:class:`ObstacleSet` stacks obstacles into one padded vertex array so every test
runs over all obstacles at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from premonitor.geometry.transforms import to_body_frame


@dataclass(frozen=True)
class ConvexPolygon:
    """A closed convex polygon (vertices stored counter-clockwise).

    Parameters
    ----------
    vertices : array_like
        ``(V, 2)`` vertices in either orientation, V >= 3, finite, convex,
        with positive area.
    name : str
        Label used in outputs.
    """

    vertices: np.ndarray
    name: str = "obstacle"

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(f"obstacle {self.name!r}: need at least 3 vertices of 2 coordinates")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"obstacle {self.name!r}: vertices must be finite")
        area2 = np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
        if area2 < 0:
            v = v[::-1]
            area2 = -area2
        if not area2 > 0:
            raise ValueError(f"obstacle {self.name!r}: polygon has zero area")
        e = np.roll(v, -1, axis=0) - v
        cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
        if np.any(cross < -1e-12 * np.max(np.abs(v)) ** 2):
            raise ValueError(f"obstacle {self.name!r}: polygon is not convex (split it into convex parts)")
        object.__setattr__(self, "vertices", np.ascontiguousarray(v))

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

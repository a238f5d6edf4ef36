"""Planar geometry: convex obstacles, exact predicates, frame transforms and vectorised tests.

Closed sets throughout: touching counts as meeting.  Every test is conservative
at floating-point ties: it may say "meets" for a pair that is separated by less
than a few ULP of their coordinates, never "separate" for a pair that meets.
"""

from premonitor.geometry.obstacles import ConvexPolygon, ObstacleSet, box
from premonitor.geometry.predicates import convex_hull_ccw, convex_polygon_ccw, orient2d
from premonitor.geometry.tests import convex_polygons_intersect, points_in_convex_polygons
from premonitor.geometry.transforms import rotate, to_body_frame, to_world_frame

__all__ = [
    "ConvexPolygon", "ObstacleSet", "box",
    "convex_hull_ccw", "convex_polygon_ccw", "orient2d",
    "convex_polygons_intersect", "points_in_convex_polygons",
    "rotate", "to_body_frame", "to_world_frame",
]

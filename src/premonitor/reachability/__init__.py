"""Sound reachability of the forward models (paper Section V).

Batched Taylor models (:mod:`~premonitor.reachability.taylor`) evaluate each
forward model's own step definition; :func:`compute_reach_sets` turns them into
per-step convex polygons of the position and interval hulls of the state;
:func:`interval_reach` is the plain interval-arithmetic baseline.
"""

from premonitor.reachability.engine import (IntervalReachSets, ReachConfig, ReachSets, compute_reach_sets,
                                            interval_reach)
from premonitor.reachability.interval import INTERVAL_OPS, IntervalArray
from premonitor.reachability.taylor import TM_OPS, TaylorModelArray, TaylorOps
from premonitor.reachability.zonotope import points_in_polygons, polygon_area

__all__ = [
    "compute_reach_sets", "interval_reach", "ReachSets", "IntervalReachSets", "ReachConfig",
    "TaylorModelArray", "TaylorOps", "TM_OPS", "IntervalArray", "INTERVAL_OPS",
    "points_in_polygons", "polygon_area",
]

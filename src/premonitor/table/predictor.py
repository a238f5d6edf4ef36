"""Run-time prediction from a reach table (paper Section V-B).

Per measurement: speed and heading from the measured velocity; the speed cell
that contains the speed; the obstacles moved into that body frame (one
transform per obstacle); every stored set of the steps needed tested against
every obstacle (bounding-box prefilter, then an exact half-plane test on the
candidate pairs, conservative at ties); collision bound = sum of the posterior
weights of grid points with a meeting set.

Coverage: the heading is the direction of the measured velocity, so the body-
frame lateral velocity and the position offset of the measurement are zero and
lie inside the table's boxes by construction; what can fall outside is the
speed.  A speed outside the table is computed online with the same engine and
spec (status ``online_fallback``) unless ``online_fallback=False``, in which case
the answer is UNKNOWN.  Non-finite states are UNKNOWN.

Noise-aware tables (:mod:`premonitor.table.noise`): a velocity error beyond the
table's joins the speed cells of an interval, cell by cell up to
``max_union_cells`` cells, in one window of joined cells beyond
(:mod:`premonitor.table.joined`).  :meth:`TablePredictor.predict` answers one
vehicle in one compiled call (:func:`_predict_one`), the same bounds as
:meth:`TablePredictor.predict_batch` bit for bit.

Nested pieces (a fixed-wing table's steady and manoeuvre pieces, a graded
table's levels): the kernel decides them per grid point by bisection, outermost
first (:func:`~premonitor.table.kernels.nested_order`): a piece that meets
implies every outer one meets, one apart that every inner one is apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numba.core.errors import NumbaError

import premonitor.table.kernels as _kernels_module
from premonitor import libm
from premonitor.compiled import sources_fingerprint
from premonitor.geometry.obstacles import ObstacleSet
from premonitor.prediction.base import P_FALLBACK, P_IDLE, P_OK, P_UNKNOWN, BatchPrediction, Prediction, PredictionStatus  # noqa: F401
from premonitor.table.kernels import (GRID_SIZE, edge_counts, lookup_bounds, polygon_directions, prepare_sets,
                                      set_grids, set_inner_polygons, set_lanes, set_supports, set_witnesses,
                                      step_unions, support_directions, table_hits)
from premonitor.table.joined import fewer_vertices, hull_rows, union_boxes, window_of
from premonitor.table.store import ReachTable, load_table


def _compact(verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop repeated consecutive vertices: distinct ones first, the last repeated after; and their count."""
    keep = np.ones(verts.shape[:-1], dtype=bool)
    keep[..., 1:] = np.any(verts[..., 1:, :] != verts[..., :-1, :], axis=-1)
    count = keep.sum(axis=-1)
    if np.all(keep[..., 1:] <= keep[..., :-1]):      # already distinct-then-repeated (the engine's padding)
        return np.ascontiguousarray(verts), count
    order = np.argsort(~keep, axis=-1, kind="stable")
    compact = np.take_along_axis(verts, order[..., None], axis=-2)
    index = np.minimum(np.arange(verts.shape[-2]), count[..., None] - 1)
    return np.ascontiguousarray(np.take_along_axis(compact, index[..., None], axis=-2)), count


def _set_arrays(verts: np.ndarray, hull_low: np.ndarray | None = None, hull_high: np.ndarray | None = None) -> tuple:
    """Half planes, boxes and tolerance scales of sets ``verts[..., V, 2]`` for the kernels.

    Vertices are compacted (:func:`_compact`, the same polygon) and the edge of
    vertex ``i`` runs to vertex ``i + 1`` or, for the last distinct one, back to
    the first; the normals after it are zero, which is where the kernels stop.
    The box is the polygon's bounding box, intersected with the position hull
    ``hull_low/high[..., 2]`` when given (see :mod:`premonitor.table.kernels`).
    """
    verts, count = _compact(np.asarray(verts, dtype=float))
    lead = verts.shape[:-2]
    flat = verts.reshape(-1, *verts.shape[-2:])
    use_hull = hull_low is not None
    lo = np.zeros((flat.shape[0], 2)) if not use_hull else np.ascontiguousarray(hull_low, dtype=float).reshape(-1, 2)
    hi = np.zeros((flat.shape[0], 2)) if not use_hull else np.ascontiguousarray(hull_high, dtype=float).reshape(-1, 2)
    normals, offsets, bbox, scale, nscale = prepare_sets(flat, count.reshape(-1).astype(np.int64), lo, hi, use_hull)
    return (verts, normals.reshape(verts.shape), offsets.reshape(verts.shape[:-1]), bbox.reshape(lead + (4,)),
            scale.reshape(lead), nscale.reshape(lead))


def _quick_answers(set_arrays: tuple, edges: np.ndarray,
                   shape: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's quick-answer lanes (:func:`~premonitor.table.kernels.set_lanes`), support and polygon directions.

    ``set_arrays`` ``(S, R, ...)``, rows ``(step, k, piece)`` of ``shape = (N, K, P)``.
    """
    verts, _, _, bbox, scale, _ = set_arrays
    lead = bbox.shape[:-1]
    flat_verts = verts.reshape(-1, *verts.shape[-2:])
    flat_box = bbox.reshape(-1, 4)
    inner = set_witnesses(flat_verts, edges.reshape(-1), flat_box, scale.reshape(-1)).reshape(lead + (4,))
    polygon_dirs = polygon_directions()
    every = set_supports(flat_verts, flat_box, polygon_dirs)                  # the 16 directions, axes included
    off_axis = np.flatnonzero(np.all(polygon_dirs != 0.0, axis=1))
    directions = np.ascontiguousarray(polygon_dirs[off_axis])                 # = support_directions()
    support = np.ascontiguousarray(every[:, off_axis]).reshape(lead + (directions.shape[0],))
    polygon = set_inner_polygons(flat_verts, edges.reshape(-1), flat_box, scale.reshape(-1), polygon_dirs, every)
    n, k, p = shape
    polygon = polygon.reshape(lead + (polygon_dirs.shape[0],))
    lanes = set_lanes(bbox, scale, set_arrays[5], inner, support, polygon, n, k, p)
    return lanes, directions, polygon_dirs


WINDOWS_KEPT = 16
"""Windows of joined speed cells (:mod:`premonitor.table.joined`) a predictor keeps, least recently used out."""
GRID_SHARE = 1 / 3
"""The lookup grids take at most this share of the bytes of the kernel's other shared arrays."""
GRID_SIZE_RANGE = (8, 128)
"""Fewest and most cells per side of one step's lookup grid (:func:`grid_sizes`)."""


def grid_sizes(extents: np.ndarray, cells: int, low: int = GRID_SIZE_RANGE[0],
               high: int = GRID_SIZE_RANGE[1]) -> np.ndarray:
    """Cells per side of each step's lookup grid: about proportional to the step's set extent ``extents (N,)``.

    The grid cell width is the same at every step (clipped to ``low..high`` cells per side) and as small as
    ``cells`` grid cells in all (the sum of the squared sizes) allow: the large sets of the long horizons get
    the fine grids, where a coarse cell is wider than an obstacle; the small sets of the first steps coarse ones.
    """
    ext = np.nan_to_num(np.asarray(extents, dtype=float), nan=0.0, posinf=0.0)
    n = ext.shape[0]
    top = float(ext.max(initial=0.0))
    if not top > 0.0 or cells <= low * low * n:
        return np.full(n, low if cells <= low * low * n else high, dtype=np.int64)

    def sizes(per_metre: float) -> np.ndarray:
        return np.clip(np.ceil(ext * per_metre), low, high).astype(np.int64)

    lo, hi = 0.0, high / top                # cells per metre: lo fits the budget, hi has every step at its most
    if int(np.sum(sizes(hi) ** 2)) <= cells:
        return sizes(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if int(np.sum(sizes(mid) ** 2)) <= cells:
            lo = mid
        else:
            hi = mid
    return sizes(lo)


def _lookup_grids(set_arrays: tuple, edges: np.ndarray, shape: tuple[int, int, int],
                  size=None) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's lookup grids (:func:`~premonitor.table.kernels.set_grids`) of ``set_arrays`` ``(S, R, ...)``.

    ``size`` (cells per side: one for every step, or ``(N,)`` per step): by default per step (:func:`grid_sizes`), as many grid cells in all as
    :data:`~premonitor.table.kernels.GRID_SIZE` per side at every step would take, or fewer so that the grids take
    at most :data:`GRID_SHARE` of the bytes of the set arrays (the lanes about as many again).
    """
    verts, _, _, bbox, scale, _ = set_arrays
    n, k, p = shape
    if size is None:
        per_cell = verts.shape[0] * p * 2 * (4 if k <= 32 else 8)           # bytes per cell of one step's grid
        budget = GRID_SHARE * 2 * sum(a.nbytes for a in set_arrays)
        cells = int(min(GRID_SIZE * GRID_SIZE * n, budget // per_cell))
        box = bbox.reshape(bbox.shape[0], n, k, p, 4)            # the union box of each grid's sets: its extent
        with np.errstate(invalid="ignore"):
            side = np.maximum(box[..., 2].max(axis=2) - box[..., 0].min(axis=2),
                              box[..., 3].max(axis=2) - box[..., 1].min(axis=2))     # (S, N, P)
        extents = np.max(np.where(np.isfinite(side), side, 0.0), axis=(0, 2), initial=0.0)
        return set_grids(verts, edges, bbox, scale, n, k, p, grid_sizes(extents, cells))
    return set_grids(verts, edges, bbox, scale, n, k, p, np.asarray(size, dtype=np.int64))


def _position_hull(forward_model, hull_low, hull_high):
    """Position part ``[..., 2]`` of state hulls, broadcast over the pieces axis."""
    ix, iy = forward_model.position(tuple(range(hull_low.shape[-1])))
    return hull_low[..., [ix, iy]], hull_high[..., [ix, iy]]


@dataclass
class TablePredictor:
    """Reach-table predictor.

    Parameters
    ----------
    table : ReachTable
    online_fallback : bool
        Compute reach sets online for speeds outside the table (else UNKNOWN).
    max_online_speed : float
        Speeds above this are UNKNOWN even with the fallback (m/s).
    noise_k : float, optional
        Measurement-error multiple: the bound covers every position error within
        ``noise_k sigma_position`` and velocity error within ``noise_k sigma_velocity``
        of the measurement (:mod:`premonitor.table.noise`).  Default: the spec's
        ``noise_k`` (0 for the paper's tables: no noise handling, as the paper).
    sigma_position, sigma_velocity : float
        Standard deviations (m, m/s) used when ``predict`` is given none.
    manoeuvre_probability : float, optional
        Weight of the manoeuvre piece of a fixed-wing table, the same for every grid point (default: the
        spec's: per grid point's class when the spec is mode-aware,
        :meth:`~premonitor.models.fixedwing.FixedWingParameters.manoeuvre_probabilities`).
    max_union_cells : int
        A speed interval (velocity error beyond the table's) of at most this many speed cells is looked up cell by
        cell (the union of their sets); a wider one in one window of joined cells, whose sets are the convex hulls
        of the union (:mod:`premonitor.table.joined`: an upper bound of the cell-by-cell one, looser, at about the
        cost of one cell).  0: always cell by cell.
    """

    table: ReachTable
    online_fallback: bool = True
    max_online_speed: float = 100.0
    name: str = "reach"
    noise_k: float | None = None
    sigma_position: float = 1.0
    sigma_velocity: float = 0.5
    manoeuvre_probability: float | None = None
    max_union_cells: int = 4
    _rows: dict = field(init=False, repr=False)
    _q: np.ndarray = field(init=False, repr=False)   # (K,) manoeuvre-piece weight per grid point
    _q_max: float = field(init=False, repr=False)
    _piece_coef: np.ndarray = field(init=False, repr=False)   # (R K, G) piece weights per unit posterior weight
    accepts_measurement_sigma = True

    def __post_init__(self) -> None:
        spec = self.table.spec
        self.h = spec.h
        self.steps = spec.steps
        self.forward_model = spec.forward_model()
        self.grid_points = self.table.grid_points
        s, k, n, p, v, _ = self.table.vertices.shape
        self._shape = (n, k, p)
        # rows ordered (step, grid point, piece) so the sets of steps 1..m are a prefix
        verts = np.ascontiguousarray(self.table.vertices.transpose(0, 2, 1, 3, 4, 5).reshape(s, n * k * p, v, 2))
        low, high = _position_hull(self.forward_model, self.table.hull_low, self.table.hull_high)  # (S, K, N, 2)
        low = np.repeat(low.transpose(0, 2, 1, 3)[:, :, :, None], p, axis=3).reshape(s, n * k * p, 2)
        high = np.repeat(high.transpose(0, 2, 1, 3)[:, :, :, None], p, axis=3).reshape(s, n * k * p, 2)
        #: per speed cell, the kernel's arrays of every stored set (vertices, half planes, boxes,
        #: tolerance scales), rows ordered (step, grid point, piece); shared with the fleet monitor
        self.set_arrays = _set_arrays(verts, low, high)   # each (S, R, ...)
        self._by_cell = [tuple(a[cell] for a in self.set_arrays) for cell in range(s)]
        self._edges = [float(e) for e in self.table.speed_edges]
        self._edges_array = np.ascontiguousarray(self.table.speed_edges, dtype=float)
        if self.noise_k is None:
            self.noise_k = float(spec.noise_k)
        if not (math.isfinite(self.noise_k) and self.noise_k >= 0):
            raise ValueError("noise_k must be finite and >= 0")
        params = spec.forward_parameters()
        levels = spec.piece_probabilities() if spec.steady_levels else ()   # graded table: q_1 >= ... >= q_L
        if levels and p != len(levels) + 1:
            raise ValueError(f"a graded table of {len(levels)} levels needs {len(levels) + 1} pieces, has {p}")
        if levels and self.manoeuvre_probability not in (None, 0.0):
            raise ValueError("a graded table weights its pieces by its levels' probabilities (or 0: joined)")
        own_q = self.manoeuvre_probability is None          # the spec's probabilities (per step, if it has them)
        if levels and self.manoeuvre_probability is None:
            self.manoeuvre_probability = levels[0]
            self._q = np.full(k, levels[0])
        elif self.manoeuvre_probability is None:
            self.manoeuvre_probability = spec.manoeuvre_probability if p == 2 else 0.0
            # mode-aware specs: the manoeuvre weight of each grid point's class
            by_point = getattr(params, "manoeuvre_probabilities", None)
            self._q = (np.ascontiguousarray(by_point(self.grid_points[:, 0]), dtype=float)
                       if p == 2 and by_point is not None else np.full(k, float(self.manoeuvre_probability)))
        else:
            self._q = np.full(k, float(self.manoeuvre_probability))
        if not np.all((self._q >= 0) & (self._q <= 1)):
            raise ValueError("manoeuvre probabilities must be in [0, 1]")
        self._q_max = float(self._q.max(initial=0.0))
        if self._q_max > 0 and p != 2 and not levels:
            raise ValueError("a manoeuvre probability needs a table with a manoeuvre piece")
        # (R K, G) weight of each grid point's pieces per unit of posterior weight, rows (step, grid point): (1 - q, q),
        # or for a graded table (1 - q_1, q_1 - q_2, ..., q_L) (docs/forward-model.md, "Graded bound"); R = 1 (one
        # weight for every step) or, with the spec's per-step probabilities q_j(n), R = N ("Per-step manoeuvre
        # probability"; only when the predictor was given no probability of its own)
        by_step = spec.piece_probabilities_by_step() if own_q else None       # (N, L) or None
        if self._q_max > 0 and by_step is not None:
            coef = np.concatenate([1.0 - by_step[:, :1], by_step[:, :-1] - by_step[:, 1:], by_step[:, -1:]], axis=1)
            self._piece_coef = np.ascontiguousarray(np.repeat(coef, k, axis=0))
        elif self._q_max > 0 and levels:
            coef = np.array([1.0 - levels[0], *(a - b for a, b in zip(levels, levels[1:])), levels[-1]])
            self._piece_coef = np.ascontiguousarray(np.tile(coef, (k, 1)))
        elif self._q_max > 0:
            self._piece_coef = np.ascontiguousarray(np.stack([1.0 - self._q, self._q], axis=1))
        else:
            self._piece_coef = np.ones((k, 1))
        self.position_box = float(getattr(params, "position_box", 0.0))
        self.velocity_error = float(getattr(params, "velocity_error", 0.0))
        # fixed-wing tables with a manoeuvre mode: piece 1 holds piece 0 (table.build.join_manoeuvre)
        # graded tables: every piece holds the one before (table.build.join_levels)
        self._nested = (p == 2 or bool(levels)) and spec.manoeuvre_forward_model() is not None
        self._unions = step_unions(self.set_arrays[3], self.set_arrays[4], self.set_arrays[5], n, k * p, p)
        self._edges_of = edge_counts(self.set_arrays[1].reshape(-1, v, 2)).reshape(s, n * k * p)
        self._table_args = (*self.set_arrays, self._edges_of, *self._unions,
                            *_quick_answers(self.set_arrays, self._edges_of, (n, k, p)))
        #: the lookup grids (:func:`~premonitor.table.kernels.set_grids`): whole runs of grid points decided at once
        self._grid_args = _lookup_grids(self.set_arrays, self._edges_of, (n, k, p))
        self._steps_arrays: dict[tuple, tuple[np.ndarray, int]] = {}
        self._exact_arrays: dict[tuple, np.ndarray] = {}
        self._aranges: dict[int, np.ndarray] = {}
        self._plans: dict[tuple, tuple] = {}
        #: the fixed arguments of :func:`_predict_one` (the single-vehicle compiled path of :meth:`predict`), or
        #: None where the model's pose is not CoordinatedTurn's (then :meth:`predict` asks :meth:`predict_batch`)
        from premonitor.models.ct import CoordinatedTurn
        q = self._q_max
        self._one = ((*self._table_args, *self._grid_args, k, p, q > 0, q > 0 and self._nested)
                     if type(self.forward_model.model).pose is CoordinatedTurn.pose else None)
        if not (isinstance(self.max_union_cells, (int, np.integer)) and self.max_union_cells >= 0):
            raise ValueError("max_union_cells must be an int >= 0")
        self._max_cells = int(self.max_union_cells)
        self._one_middle = (self.noise_k > 0 or q > 0, float(self.noise_k), self.position_box, self.velocity_error,
                            self._edges_array, float(spec.speed_cell), self.online_fallback,
                            float(self.max_online_speed), self._max_cells)
        self._windows: dict[tuple[int, int], tuple] = {}
        self._windows_built = 0
        #: vertices of a window's sets at most (:func:`~premonitor.table.joined.fewer_vertices`): the table's
        self._window_vertices = int(self.set_arrays[0].shape[2])
        #: kernel counters (:func:`~premonitor.table.kernels.lookup_bounds`), accumulated over calls
        self.counters = np.zeros(7, dtype=np.int64)

    # ------------------------------------------------------------------ helpers
    def _cell_arrays(self, speed: float):
        """Kernel arrays of the speed cell holding ``speed``, or of sets computed online; None if neither."""
        edges = self._edges
        if edges[0] <= speed <= edges[-1]:
            return self._by_cell[self.table.speed_cell(speed)], None
        if not self.online_fallback or not (0.0 <= speed <= self.max_online_speed):
            return None
        arrays, _ = self._online_arrays(speed, speed + self.table.spec.speed_cell)
        return tuple(a[0] for a in arrays), f"speed {speed:.2f} m/s outside the table: reach sets computed online"

    def hits(self, origin, heading, speed: float, obstacles: ObstacleSet, steps: int):
        """``(steps, K, O)`` bool: grid point's set at each step meets each obstacle; or None if not covered."""
        arrays = self._cell_arrays(speed)
        if arrays is None:
            return None, None
        sets, detail = arrays
        n, k, p = self._shape
        out = np.zeros((steps, k, len(obstacles)), dtype=np.bool_)
        table_hits(*sets, steps * k * p, k, p, obstacles.vertices, float(origin[0]), float(origin[1]),
                   float(np.cos(heading)), float(np.sin(heading)), out)
        return out, detail

    def predict(self, state: np.ndarray, grid_points: np.ndarray, weights: np.ndarray,
                obstacles: ObstacleSet, horizon_steps: tuple[int, ...],
                measurement_sigma: tuple[float | None, float | None] | None = None) -> Prediction:
        """Collision-probability upper bounds from the table for one vehicle (:meth:`predict_batch` of one).

        ``measurement_sigma = (sigma_position, sigma_velocity)`` of this measurement
        (m, m/s; None entries take the predictor's defaults); used when ``noise_k > 0``.
        """
        plan = self._plans.get(horizon_steps) if type(horizon_steps) is tuple else None
        if plan is None:
            plan = self._plan(horizon_steps)
        horizon_steps, at_steps, at_array, n_within, at_rows, within_rows = plan
        if grid_points is not self.grid_points and not np.array_equal(grid_points, self.grid_points):
            return Prediction.unknown(horizon_steps, len(obstacles), "filter grid differs from the table's grid")
        if n_within > self.steps:
            return Prediction.unknown(horizon_steps, len(obstacles),
                                      f"horizon of {n_within} steps beyond the table's {self.steps}")
        one = self._one
        if one is not None and len(obstacles):
            # the batch of one in one compiled call (_predict_one): the same kernels on the same values, so the
            # same bounds bit for bit; a measurement it does not settle goes the batch way below
            s = np.ascontiguousarray(state, dtype=float).reshape(1, -1)
            if measurement_sigma is None:
                sp, sv = self.sigma_position, self.sigma_velocity
            else:
                sp, sv = measurement_sigma
                sp = self.sigma_position if sp is None else float(sp)
                sv = self.sigma_velocity if sv is None else float(sv)
            # CoordinatedTurn.pose's heading and speed: the same ufuncs on the same (1,) views
            heading, speed = libm.arctan2(s[..., 3], s[..., 1]), np.hypot(s[..., 1], s[..., 3])
            piece_weights = self._piece_weights(np.asarray(weights, dtype=float)[None])
            n_o = len(obstacles)
            at = np.empty((len(horizon_steps), n_o))
            within = np.empty((len(horizon_steps), n_o))
            prep = np.empty(8)
            world = np.ascontiguousarray(obstacles.vertices, dtype=float)
            try:
                code = _predict_one(*one, world, s, heading, speed, sp, sv, *self._one_middle, piece_weights,
                                    at_array, n_within, at_rows, within_rows, self.counters, at, within, prep)
                if code == 2:             # a wide speed interval: the window of joined cells (else cell by cell)
                    window = self._window_args(*window_of(int(prep[6]), int(prep[7]), len(self._by_cell)))
                    code = 0 if window is None else 1
                    if window is not None:
                        _lookup_one(*window, *one[-4:], world, prep, piece_weights, at_array, n_within, at_rows,
                                    within_rows, self.counters, at, within)
            except (TypeError, NumbaError):   # refused at dispatch (nothing ran): the batch way from now on
                self._one = None
                code = 0
            if code == 1:
                return Prediction(horizon_steps, at, within, PredictionStatus.OK, "")
        sigma = None
        if measurement_sigma is not None:
            sp, sv = measurement_sigma
            sigma = (np.array([self.sigma_position if sp is None else float(sp)]),
                     np.array([self.sigma_velocity if sv is None else float(sv)]))
        out = self.predict_batch(np.asarray(state, dtype=float)[None], np.asarray(weights, dtype=float)[None],
                                 obstacles, at_steps, max(horizon_steps), sigma, exact_within=horizon_steps)
        code = int(out.status[0])
        if code == P_UNKNOWN:
            return Prediction.unknown(horizon_steps, len(obstacles), out.detail[0])
        at = out.at[0][[at_steps.index(n) for n in horizon_steps]]
        within = out.within[0][[n - 1 for n in horizon_steps]]
        status = PredictionStatus.OK if code == P_OK else PredictionStatus.ONLINE_FALLBACK
        return Prediction(horizon_steps, at, within, status, out.detail[0])

    # ------------------------------------------------------------------ the batch
    def predict_batch(self, states: np.ndarray, weights: np.ndarray, obstacles: ObstacleSet,
                      at_steps: tuple[int, ...], n_within: int,
                      measurement_sigma: tuple[np.ndarray, np.ndarray] | None = None,
                      rows: np.ndarray | None = None, exact_within: tuple[int, ...] | None = None,
                      threshold: float | None = None) -> "BatchPrediction":
        """Collision-probability upper bounds for ``V`` vehicles in one kernel call.

        Parameters
        ----------
        states : numpy.ndarray
            ``(V, n_state)`` measured states (model coordinates).
        weights : numpy.ndarray
            ``(V, K)`` posterior weights on the table's grid.
        obstacles : ObstacleSet
        at_steps : tuple of int
            Ascending 1-based steps of the at-horizon question.
        n_within : int
            Steps ``1..n_within`` of the within-horizon question (per step; 0: not asked).
        measurement_sigma : tuple of numpy.ndarray, optional
            ``(sigma_position, sigma_velocity)``, each ``(V,)`` (default: the predictor's).
        rows : numpy.ndarray, optional
            Vehicles to answer (default: all); the others are ``P_IDLE``.
        exact_within : tuple of int, optional
            1-based within steps whose bound the caller reads (horizons, alert
            steps).  Default None: every step's bound exact.  Given, the bounds
            at these steps, the at-steps and step ``n_within`` are exact, and
            every other step's is an upper bound, the next exact step's
            (computed lazily, :func:`~premonitor.table.kernels.lookup_bounds`),
            except where ``threshold`` needs them.
        threshold : float, optional
            theta of the time to violation: with ``exact_within``, the first
            step whose within bound is ``>= theta`` is the one of the exact
            bounds of every step (:func:`premonitor.monitor.alerts.time_to_violation`
            of ``within`` gives the same times).  None: not asked.

        Returns
        -------
        BatchPrediction
        """
        v = states.shape[0]
        n_o = len(obstacles)
        every = rows is None
        rows = self._arange(v) if every else np.asarray(rows, dtype=np.int64)
        status = np.empty(v, dtype=np.int8)
        status.fill(P_IDLE)
        detail = [""] * v
        n_within = int(n_within)
        at = np.empty((v, len(at_steps), n_o))
        at.fill(np.nan)
        within = np.empty((v, n_within, n_o))
        within.fill(np.nan)
        key = at_steps if isinstance(at_steps, tuple) else tuple(int(n) for n in at_steps)
        cached = self._steps_arrays.get(key)
        if cached is None:
            array = np.array(key, dtype=np.int64)
            cached = self._steps_arrays.setdefault(key, (array, int(array.max()) if array.size else 0))
        steps, longest_at = cached
        exact = self._exact_array(exact_within, n_within)
        ttv = np.nan if threshold is None else float(threshold)
        longest = max(longest_at, n_within)
        if longest > self.steps:
            why = f"horizon of {longest} steps beyond the table's {self.steps}"
            status[rows] = P_UNKNOWN
            for r in rows.tolist():
                detail[r] = why
            return BatchPrediction(at, within, status, detail)
        if len(rows) == 0:
            return BatchPrediction(at, within, status, detail)
        s = states if every else states[rows]
        origin, heading, speed = self.forward_model.model.pose(s)
        if measurement_sigma is None:
            sp = np.full(len(rows), float(self.sigma_position))
            sv = np.full(len(rows), float(self.sigma_velocity))
        else:
            sp = np.ascontiguousarray(measurement_sigma[0], dtype=float)
            sv = np.ascontiguousarray(measurement_sigma[1], dtype=float)
            if not every:
                sp, sv = sp[rows], sv[rows]
        params = np.zeros((6, v))
        x0, y0, cs, sn, grow, sine = params
        cells = np.zeros((2, v), dtype=np.int64)
        c0, c1 = cells
        why = np.zeros(len(rows), dtype=np.int64)
        numbers = np.zeros((len(rows), 4))
        n_go = _prepare(rows, np.ascontiguousarray(s), np.ascontiguousarray(origin), np.ascontiguousarray(heading),
                       np.ascontiguousarray(speed), sp, sv,
                       self.noise_k > 0 or self._q_max > 0, float(self.noise_k),
                       self.position_box, self.velocity_error, self._edges_array, float(self.table.spec.speed_cell),
                       self.online_fallback, float(self.max_online_speed), self._max_cells, x0, y0, cs, sn, grow, sine,
                       c0, c1, status, why, numbers)
        if n_go == rows.size:
            go, unsettled = rows, []
        else:
            settled = why == _GO
            go, unsettled = rows[settled], np.flatnonzero(~settled).tolist()
        online = []
        wide: dict[tuple[int, int], list[int]] = {}
        edges = self._edges
        k_noise = float(self.noise_k)
        for j in unsettled:
            r = int(rows[j])
            code = int(why[j])
            if code == _WIDE:
                wide.setdefault(window_of(int(c0[r]), int(c1[r]), len(self._by_cell)), []).append(r)
                continue
            a, b, lo_online, hi_online = numbers[j].tolist()
            if code == _NONFINITE:
                detail[r] = "non-finite state"
            elif code == _BAD_SIGMA:
                detail[r] = "non-finite or negative measurement standard deviation"
            elif code == _NO_HEADING:
                detail[r] = (f"velocity error {a:.2f} m/s ({k_noise:g} sigma) not below the speed "
                             f"{b:.2f} m/s: heading unknown")
            else:
                what = f"speeds [{a:.2f}, {b:.2f}] m/s" if code in (_OUT_RANGE, _ONLINE_RANGE) else \
                    f"speed {a:.2f} m/s"
                if code in (_OUT, _OUT_RANGE):
                    detail[r] = f"{what} outside the table [{edges[0]:g}, {edges[-1]:g}] m/s"
                else:
                    detail[r] = f"{what} outside the table: reach sets computed online"
                    online.append((r, lo_online, hi_online))
        world = np.ascontiguousarray(obstacles.vertices, dtype=float) if n_o else np.zeros((0, 3, 2))
        piece_weights = self._piece_weights(np.ascontiguousarray(weights, dtype=float))
        q = self._q_max
        _, k, p = self._shape
        if go.size > 1:
            # vehicles of one speed cell one after another: their sets stay in cache (answers do not depend on order)
            go = go[np.argsort(c0[go], kind="stable")]
        if go.size and n_o:
            lookup_bounds(*self._table_args, *self._grid_args, k, p, q > 0, q > 0 and self._nested, world, go, c0, c1,
                          x0, y0, cs, sn, grow, sine, piece_weights, steps, int(n_within), exact, ttv, at, within, self.counters)
        if wide and n_o:
            zero = np.zeros(v, dtype=np.int64)
            for window, window_rows in wide.items():
                args = self._window_args(*window)
                if args is None:
                    lookup_bounds(*self._table_args, *self._grid_args, k, p, q > 0, q > 0 and self._nested, world,
                                  np.array(window_rows, dtype=np.int64), c0, c1, x0, y0, cs, sn, grow, sine,
                                  piece_weights, steps, int(n_within), exact, ttv, at, within, self.counters)
                    continue
                lookup_bounds(*args, k, p, q > 0, q > 0 and self._nested, world,
                              np.array(window_rows, dtype=np.int64), zero, zero, x0, y0, cs, sn, grow, sine,
                              piece_weights, steps, int(n_within), exact, ttv, at, within, self.counters)
        for r, lo_online, hi_online in online:
            arrays, unions = self._online_arrays(lo_online, hi_online)
            zero = np.zeros(v, dtype=np.int64)
            if n_o:
                edges_online = edge_counts(arrays[1][0]).reshape(1, -1)
                lookup_bounds(*arrays, edges_online, *unions, *_quick_answers(arrays, edges_online, self._shape),
                              *_lookup_grids(arrays, edges_online, self._shape), k, p, q > 0, q > 0 and self._nested,
                              world, np.array([r], dtype=np.int64), zero, zero, x0, y0, cs, sn, grow, sine,
                              piece_weights, steps, int(n_within), exact, ttv, at, within, self.counters)
        if not n_o:
            done = [r for r in rows.tolist() if status[r] in (P_OK, P_FALLBACK)]
            at[done] = 0.0
            within[done] = 0.0
        return BatchPrediction(at, within, status, detail)

    def _window_args(self, start: int, stop: int) -> tuple | None:
        """``lookup_bounds``' table arguments of the window of joined cells ``start..stop-1`` (built once, kept),
        or None where the cells' sets have a vertex that is not finite (then the lookup goes cell by cell)."""
        args = self._windows.pop((start, stop), None)
        if args is not None:
            self._windows[(start, stop)] = args          # most recently used last
            return args
        verts = hull_rows(self.set_arrays[0], start, stop)
        if verts.shape[0] == 0:          # a vertex not finite (never in a built table): cell by cell
            return None
        verts = fewer_vertices(verts, self._window_vertices)
        low, high = union_boxes(self.set_arrays[3], start, stop)
        n, k, p = self._shape
        arrays = tuple(a[None] for a in _set_arrays(verts, low, high))
        edges_of = edge_counts(arrays[1][0]).reshape(1, -1)
        args = (*arrays, edges_of, *step_unions(arrays[3], arrays[4], arrays[5], n, k * p, p),
                *_quick_answers(arrays, edges_of, self._shape), *_lookup_grids(arrays, edges_of, self._shape))
        if len(self._windows) >= WINDOWS_KEPT:       # the least recently used one goes
            self._windows.pop(next(iter(self._windows)))
        self._windows[(start, stop)] = args
        self._windows_built += 1
        return args

    def _exact_array(self, exact_within, n_within: int) -> np.ndarray:
        """``(n_within,)`` bool: the within steps whose bound must be exact (None: all; kept per question)."""
        key = (None if exact_within is None else tuple(int(n) for n in exact_within), n_within)
        out = self._exact_arrays.get(key)
        if out is None:
            out = np.ones(n_within, dtype=np.bool_)
            if exact_within is not None:
                out[:] = False
                for n in key[0]:
                    if 1 <= n <= n_within:
                        out[n - 1] = True
            if len(self._exact_arrays) < 8:
                self._exact_arrays[key] = out
        return out

    def _plan(self, horizon_steps) -> tuple:
        """``(horizons, at_steps, at_steps array, longest, at rows, within rows)`` of a question (cached)."""
        key = tuple(int(n) for n in horizon_steps)
        plan = self._plans.get(key)
        if plan is None:
            at_steps = tuple(sorted(set(key)))
            plan = (key, at_steps, np.array(at_steps, dtype=np.int64), max(key),
                    np.array([at_steps.index(n) for n in key], dtype=np.int64),
                    np.array([n - 1 for n in key], dtype=np.int64))
            if len(self._plans) < 8:
                self._plans[key] = plan
                if type(horizon_steps) is tuple:
                    self._plans[horizon_steps] = plan
        return plan

    def _arange(self, v: int) -> np.ndarray:
        out = self._aranges.get(v)
        if out is None:
            out = np.arange(v, dtype=np.int64)
            if len(self._aranges) < 8:
                self._aranges[v] = out
        return out

    def _piece_weights(self, weights: np.ndarray) -> np.ndarray:
        """``(V, R K, G)`` weight of each grid point's piece(s) (mode weighting when ``q > 0``), rows (step, grid
        point): ``R = 1`` (every step) or ``N`` (per-step probabilities; the kernel reads row ``step``)."""
        if self._q_max > 0:
            rows = self._piece_coef.shape[0] // weights.shape[1]
            tiled = np.tile(weights, (1, rows)) if rows > 1 else weights
            return np.ascontiguousarray(tiled[:, :, None] * self._piece_coef[None])
        return np.ascontiguousarray(weights[:, :, None])

    # ------------------------------------------------------------------ online sets
    def _online_arrays(self, speed_low: float, speed_high: float):
        """Kernel arrays ``(1, R, ...)`` and unions of sets computed online for one speed interval."""
        from premonitor.reachability import ReachConfig, compute_reach_sets
        from premonitor.table.build import join_levels, join_manoeuvre, steady_sets
        spec = self.table.spec
        k = len(self.grid_points)
        run = lambda fm, steps=spec.steps: compute_reach_sets(  # noqa: E731
            fm, np.full(k, speed_low), np.full(k, speed_high), self.grid_points, steps=steps, h=spec.h,
            degree=spec.degree, split=spec.split, config=ReachConfig(max_generators=spec.max_generators))
        n, _, p = self._shape
        if spec.steady_levels:
            arrays = join_levels([run(fm) for fm in spec.level_forward_models()], run(spec.manoeuvre_forward_model()))
            sets = None
        else:
            sets = steady_sets(spec, run)       # per-horizon bands spliced by step, as the table's
            arrays = {name: sets[name] for name in ("vertices", "hull_low", "hull_high")}
        if sets is not None and p == 2 and spec.manoeuvre_forward_model() is not None:
            arrays = join_manoeuvre(sets, run(spec.manoeuvre_forward_model()))
        verts = arrays["vertices"]                                                  # (K, N, P, V, 2)
        verts = np.ascontiguousarray(verts.transpose(1, 0, 2, 3, 4).reshape(n * k * p, *verts.shape[-2:]))
        low, high = _position_hull(self.forward_model, arrays["hull_low"], arrays["hull_high"])      # (K, N, 2)
        low = np.repeat(low.transpose(1, 0, 2)[:, :, None], p, axis=2).reshape(n * k * p, 2)
        high = np.repeat(high.transpose(1, 0, 2)[:, :, None], p, axis=2).reshape(n * k * p, 2)
        one = tuple(a[None] for a in _set_arrays(verts, low, high))
        return one, step_unions(one[3], one[4], one[5], n, k * p, p)


def load_table_predictor(path, expect_model: str | None = None, h: float | None = None,
                         online_fallback: bool = True, **predictor_options) -> TablePredictor:
    """Load a table (verified, see :func:`~premonitor.table.store.load_table`) as a predictor.

    A table for another model than ``expect_model`` or another step than ``h`` is refused.
    """
    return TablePredictor(load_table(path, expect_model=expect_model, expect_h=h), online_fallback=online_fallback,
                          **predictor_options)


# why codes of _prepare
_GO, _NONFINITE, _BAD_SIGMA, _NO_HEADING, _OUT, _OUT_RANGE, _ONLINE, _ONLINE_RANGE, _WIDE = range(9)


@njit(cache=True, nogil=True)
def _speed_cell(edges, speed):
    """:meth:`ReachTable.speed_cell` (the same arithmetic) for a speed inside the table."""
    n = edges.shape[0]
    i = min(max(int((speed - edges[0]) / (edges[1] - edges[0])), 0), n - 2)
    while i > 0 and speed < edges[i]:
        i -= 1
    while i < n - 2 and speed > edges[i + 1]:
        i += 1
    return i


@njit(cache=True, nogil=True)
def _prepare(rows, s, origin, heading, speed, sp, sv, noisy, k_noise, box, verr, edges, speed_cell,
             online_fallback, max_online, max_cells, x0, y0, cs, sn, grow, sine, c0, c1, status, why, numbers):
    """Per vehicle: body frame, obstacle growth, speed cells, or why not (``numbers``: what the reason quotes).

    ``noisy``: the noise-aware, mode-weighted lookup (``noise_k > 0`` or ``q > 0``): sigmas are checked and a
    speed outside the table is quoted and computed online as the interval ``[v - a, v + a]``.  A speed interval of
    more than ``max_cells`` speed cells (``max_cells > 0``) is P_OK with ``why == _WIDE``: it goes to the lookup in a
    window of joined cells (:mod:`premonitor.table.joined`).  Returns the number of vehicles that go to the lookup
    cell by cell (``why == _GO``).
    """
    n_go = 0
    for j in range(rows.shape[0]):
        r = rows[j]
        finite = True
        for c in range(s.shape[1]):
            if not np.isfinite(s[j, c]):
                finite = False
        if not finite:
            status[r], why[j] = P_UNKNOWN, _NONFINITE
            continue
        v = speed[j]
        low = v
        high = v
        if noisy:
            if not (np.isfinite(sp[j]) and np.isfinite(sv[j]) and sp[j] >= 0 and sv[j] >= 0):
                status[r], why[j] = P_UNKNOWN, _BAD_SIGMA
                continue
            grow[r] = max(k_noise * sp[j] - box, 0.0)
            error = k_noise * sv[j]
            if error > verr:
                if not error < v:
                    status[r], why[j] = P_UNKNOWN, _NO_HEADING
                    numbers[j, 0], numbers[j, 1] = error, v
                    continue
                delta = math.asin(error / v)
                sine[r] = math.sin(min(0.5 * delta * (1 + 1e-12) + 1e-15, 0.5 * math.pi))
                low, high = v - (error - verr), v + (error - verr)
        x0[r], y0[r] = origin[j, 0], origin[j, 1]
        cs[r], sn[r] = math.cos(heading[j]), math.sin(heading[j])
        if edges[0] <= low and high <= edges[-1]:
            c0[r], c1[r] = _speed_cell(edges, low), _speed_cell(edges, high)
            if max_cells > 0 and c1[r] - c0[r] >= max_cells:
                status[r], why[j] = P_OK, _WIDE
                continue
            status[r], why[j] = P_OK, _GO
            n_go += 1
            continue
        ranged = noisy
        if ranged:
            lo_online, hi_online = max(low, 0.0), (high if high > low else high + speed_cell)
            allowed = 0.0 <= v and hi_online <= max_online
            numbers[j, 0], numbers[j, 1] = low, high
        else:
            lo_online, hi_online = v, v + speed_cell
            allowed = 0.0 <= v <= max_online
            numbers[j, 0] = v
        numbers[j, 2], numbers[j, 3] = lo_online, hi_online
        if not online_fallback or not allowed:
            status[r], why[j] = P_UNKNOWN, (_OUT_RANGE if ranged else _OUT)
        else:
            status[r], why[j] = P_FALLBACK, (_ONLINE_RANGE if ranged else _ONLINE)
    return n_go


@njit(cache=True, nogil=True, inline="always")
def _one_row_arrays(state):
    """:meth:`TablePredictor.predict_batch`'s per-call arrays for one row ``state (1, 4)``, as it makes them:
    ``row``, ``status``, ``scratch (6, 1)`` (x0, y0, cos, sin, grow, sine), ``cells (2, 1)``, ``why``,
    ``numbers (1, 4)`` and ``origin (1, 2)`` (CoordinatedTurn.pose's)."""
    row = np.zeros(1, dtype=np.int64)
    status = np.full(1, P_IDLE, dtype=np.int8)
    scratch = np.zeros((6, 1))
    cells = np.zeros((2, 1), dtype=np.int64)
    why = np.zeros(1, dtype=np.int64)
    numbers = np.zeros((1, 4))
    origin = np.empty((1, 2))
    origin[0, 0], origin[0, 1] = state[0, 0], state[0, 2]
    return row, status, scratch, cells, why, numbers, origin


#: :func:`premonitor.compiled.sources_fingerprint` of ``kernels.py``: a closure constant of the cached one-vehicle
#: calls below, which have ``lookup_bounds`` compiled in (numba checks only this file's time stamp).
_KERNEL_SOURCES = sources_fingerprint(_kernels_module)


def _make_predict_one(sources: int):
    """:func:`_predict_one` with ``sources`` (:data:`_KERNEL_SOURCES`) in numba's cache key:
    ``lookup_bounds`` (through :func:`_lookup_rows`) is compiled into it."""

    @njit(cache=True, nogil=True)
    def _predict_one(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes, directions,
                     polygon_dirs, grid_frame, grid, k_count, p_count, additive, nested, world, state, heading, speed, sp,
                     sv, noisy, k_noise, box, verr, speed_edges, speed_cell, online_fallback, max_online, max_cells,
                     piece_weights, at_steps, n_within, at_rows, within_rows, counters, at_out, within_out, prep):
        """:meth:`TablePredictor.predict_batch` of one vehicle in one compiled call, for :meth:`TablePredictor.predict`.

        The same functions on the same values as ``predict_batch`` (``_prepare``, then ``lookup_bounds``), so the same
        bounds bit for bit; ``state (1, 4)``, ``heading``, ``speed`` ``(1,)`` (CoordinatedTurn.pose's), ``sp``/``sv``
        the standard deviations.  Returns 1 with ``at_out``/``within_out (H, O)`` the rows ``at_rows`` of the
        at-horizon bounds at ``at_steps`` and ``within_rows`` of the within bounds of steps ``1..n_within``; 2 for a
        speed interval of more than ``max_cells`` cells, with ``prep (8,)`` = body frame, growth, rotation sine and the
        two cells, for :func:`_lookup_one` on a window of joined cells; 0 (nothing but scratch touched) where
        ``_prepare`` does not settle the measurement (speed outside the table, bad sigma, non-finite state):
        ``predict_batch`` answers it.
        """
        if sources < 0:                        # never: ``sources`` only keys the cache
            return 0
        n_o = world.shape[0]
        row, status, scratch, cells, why, numbers, origin = _one_row_arrays(state)
        sps = np.empty(1)
        svs = np.empty(1)
        sps[0], svs[0] = sp, sv
        n_go = _prepare(row, state, origin, heading, speed, sps, svs, noisy, k_noise, box, verr, speed_edges, speed_cell,
                        online_fallback, max_online, max_cells, scratch[0], scratch[1], scratch[2], scratch[3],
                        scratch[4], scratch[5], cells[0], cells[1], status, why, numbers)
        if why[0] == _WIDE:
            for i in range(6):
                prep[i] = scratch[i, 0]
            prep[6], prep[7] = cells[0, 0], cells[1, 0]
            return 2
        if n_go != 1 or status[0] != P_OK:
            return 0
        _lookup_rows(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes, directions,
                     polygon_dirs, grid_frame, grid, k_count, p_count, additive, nested, world, row, cells[0], cells[1],
                     scratch, piece_weights, at_steps, n_within, at_rows, within_rows, counters, at_out, within_out)
        return 1

    return _predict_one


_predict_one = _make_predict_one(_KERNEL_SOURCES)


def _make_lookup_one(sources: int):
    """:func:`_lookup_one` with ``sources`` (:data:`_KERNEL_SOURCES`) in numba's cache key:
    ``lookup_bounds`` (through :func:`_lookup_rows`) is compiled into it."""

    @njit(cache=True, nogil=True)
    def _lookup_one(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes, directions,
                    polygon_dirs, grid_frame, grid, k_count, p_count, additive, nested, world, prep, piece_weights,
                    at_steps, n_within, at_rows, within_rows, counters, at_out, within_out):
        """The lookup of :func:`_predict_one`'s code 2 in the one cell of a window of joined cells (``prep`` its)."""
        if sources < 0:                        # never: ``sources`` only keys the cache
            return
        row = np.zeros(1, dtype=np.int64)
        scratch = np.empty((6, 1))
        for i in range(6):
            scratch[i, 0] = prep[i]
        zero = np.zeros(1, dtype=np.int64)
        _lookup_rows(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes, directions,
                     polygon_dirs, grid_frame, grid, k_count, p_count, additive, nested, world, row, zero, zero, scratch,
                     piece_weights, at_steps, n_within, at_rows, within_rows, counters, at_out, within_out)

    return _lookup_one


_lookup_one = _make_lookup_one(_KERNEL_SOURCES)


def _make_lookup_rows(sources: int):
    """:func:`_lookup_rows` with ``sources`` (:data:`_KERNEL_SOURCES`) in numba's cache key: ``lookup_bounds``
    is compiled into it."""

    @njit(cache=True, nogil=True)
    def _lookup_rows(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes, directions,
                     polygon_dirs, grid_frame, grid, k_count, p_count, additive, nested, world, row, c0, c1, scratch,
                     piece_weights, at_steps, n_within, at_rows, within_rows, counters, at_out, within_out):
        """``lookup_bounds`` of the one vehicle ``row = [0]``, its rows ``at_rows``/``within_rows`` into the outputs."""
        if sources < 0:                        # never: ``sources`` only keys the cache
            return
        n_o = world.shape[0]
        at = np.empty((1, at_steps.shape[0], n_o))
        at.fill(np.nan)
        within = np.empty((1, n_within, n_o))
        within.fill(np.nan)
        exact = np.zeros(n_within, dtype=np.bool_)       # only the rows read below: lazy within steps
        for i in range(within_rows.shape[0]):
            exact[within_rows[i]] = True
        lookup_bounds(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes,
                      directions, polygon_dirs, grid_frame, grid, k_count, p_count, additive, nested, world, row,
                      c0, c1, scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], scratch[5],
                      piece_weights, at_steps, n_within, exact, np.nan, at, within, counters)
        for i in range(at_rows.shape[0]):
            for o in range(n_o):
                at_out[i, o] = at[0, at_rows[i], o]
                within_out[i, o] = within[0, within_rows[i], o]

    return _lookup_rows


_lookup_rows = _make_lookup_rows(_KERNEL_SOURCES)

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from premonitor.geometry.obstacles import ObstacleSet
from premonitor.prediction.base import Prediction, PredictionStatus
from premonitor.table.kernels import prepare_sets, table_bounds, table_hits
from premonitor.table.noise import cell_range_bounds, grow_obstacles, heading_error, step_unions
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
        Weight of the manoeuvre piece of a fixed-wing table (default: the spec's).
    """

    table: ReachTable
    online_fallback: bool = True
    max_online_speed: float = 100.0
    name: str = "reach"
    noise_k: float | None = None
    sigma_position: float = 1.0
    sigma_velocity: float = 0.5
    manoeuvre_probability: float | None = None
    _rows: dict = field(init=False, repr=False)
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
        if self.noise_k is None:
            self.noise_k = float(spec.noise_k)
        if not (math.isfinite(self.noise_k) and self.noise_k >= 0):
            raise ValueError("noise_k must be finite and >= 0")
        if self.manoeuvre_probability is None:
            self.manoeuvre_probability = spec.manoeuvre_probability if p == 2 else 0.0
        if self.manoeuvre_probability > 0 and p != 2:
            raise ValueError("a manoeuvre probability needs a table with a manoeuvre piece")
        params = spec.forward_parameters()
        self.position_box = float(getattr(params, "position_box", 0.0))
        self.velocity_error = float(getattr(params, "velocity_error", 0.0))
        # fixed-wing tables with a manoeuvre mode: piece 1 holds piece 0 (table.build.join_manoeuvre)
        self._nested = p == 2 and spec.manoeuvre_forward_model() is not None
        self._unions = step_unions(self.set_arrays[3], self.set_arrays[4], self.set_arrays[5], n, k * p, p)

    # ------------------------------------------------------------------ helpers
    def _cell_arrays(self, speed: float):
        edges = self._edges
        if edges[0] <= speed <= edges[-1]:
            return self._by_cell[self.table.speed_cell(speed)], None
        if not self.online_fallback or not (0.0 <= speed <= self.max_online_speed):
            return None
        from premonitor.reachability import ReachConfig, compute_reach_sets
        spec = self.table.spec
        k = len(self.grid_points)
        sets = compute_reach_sets(self.forward_model, np.full(k, speed), np.full(k, speed + spec.speed_cell),
                                  self.grid_points, steps=spec.steps, h=spec.h, degree=spec.degree, split=spec.split,
                                  config=ReachConfig(max_generators=spec.max_generators))
        n, _, p = self._shape
        verts = np.ascontiguousarray(sets.vertices.transpose(1, 0, 2, 3, 4).reshape(n * k * p, *sets.vertices.shape[-2:]))
        low, high = _position_hull(self.forward_model, sets.hull_low, sets.hull_high)              # (K, N, 2)
        low = np.repeat(low.transpose(1, 0, 2)[:, :, None], p, axis=2).reshape(n * k * p, 2)
        high = np.repeat(high.transpose(1, 0, 2)[:, :, None], p, axis=2).reshape(n * k * p, 2)
        return _set_arrays(verts, low, high), f"speed {speed:.2f} m/s outside the table: reach sets computed online"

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
        """Collision-probability upper bounds from the table (see module docstring).

        ``measurement_sigma = (sigma_position, sigma_velocity)`` of this measurement
        (m, m/s; None entries take the predictor's defaults); used when ``noise_k > 0``.
        """
        if self.noise_k > 0 or self.manoeuvre_probability > 0:
            return self._predict_noisy(state, grid_points, weights, obstacles, horizon_steps, measurement_sigma)
        if grid_points is not self.grid_points and not np.array_equal(grid_points, self.grid_points):
            return Prediction.unknown(horizon_steps, len(obstacles), "filter grid differs from the table's grid")
        if max(horizon_steps) > self.steps:
            return Prediction.unknown(horizon_steps, len(obstacles),
                                      f"horizon of {max(horizon_steps)} steps beyond the table's {self.steps}")
        state = np.asarray(state, dtype=float)
        if not np.isfinite(state).all():
            return Prediction.unknown(horizon_steps, len(obstacles), "non-finite state")
        origin, heading, speed = self.forward_model.model.pose(state)
        arrays = self._cell_arrays(float(speed))
        if arrays is None:
            return Prediction.unknown(horizon_steps, len(obstacles),
                                      f"speed {float(speed):.2f} m/s outside the table "
                                      f"[{self.table.speed_edges[0]:g}, {self.table.speed_edges[-1]:g}] m/s")
        sets, detail = arrays
        n, k, p = self._shape
        at = np.empty((len(horizon_steps), len(obstacles)))
        within = np.empty_like(at)
        heading = float(heading)
        table_bounds(*sets, k, p, obstacles.vertices, float(origin[0]), float(origin[1]), math.cos(heading),
                     math.sin(heading), np.ascontiguousarray(weights, dtype=float),
                     np.array(horizon_steps, dtype=np.int64), at, within)
        status = PredictionStatus.OK if detail is None else PredictionStatus.ONLINE_FALLBACK
        return Prediction(tuple(horizon_steps), at, within, status, detail or "")

    # ------------------------------------------------------------------ noise-aware, mode-weighted
    def _online_arrays(self, speed_low: float, speed_high: float):
        """Kernel arrays ``(1, R, ...)`` and unions of sets computed online for one speed interval."""
        from premonitor.reachability import ReachConfig, compute_reach_sets
        from premonitor.table.build import join_manoeuvre
        spec = self.table.spec
        k = len(self.grid_points)
        run = lambda fm: compute_reach_sets(fm, np.full(k, speed_low), np.full(k, speed_high), self.grid_points,  # noqa: E731
                                            steps=spec.steps, h=spec.h, degree=spec.degree, split=spec.split,
                                            config=ReachConfig(max_generators=spec.max_generators))
        sets = run(self.forward_model)
        arrays = {name: getattr(sets, name) for name in ("vertices", "hull_low", "hull_high")}
        n, _, p = self._shape
        if p == 2 and spec.manoeuvre_forward_model() is not None:
            arrays = join_manoeuvre(arrays | {"input_low": sets.input_low, "input_high": sets.input_high},
                                    run(spec.manoeuvre_forward_model()))
        verts = arrays["vertices"]                                                  # (K, N, P, V, 2)
        verts = np.ascontiguousarray(verts.transpose(1, 0, 2, 3, 4).reshape(n * k * p, *verts.shape[-2:]))
        low, high = _position_hull(self.forward_model, arrays["hull_low"], arrays["hull_high"])      # (K, N, 2)
        low = np.repeat(low.transpose(1, 0, 2)[:, :, None], p, axis=2).reshape(n * k * p, 2)
        high = np.repeat(high.transpose(1, 0, 2)[:, :, None], p, axis=2).reshape(n * k * p, 2)
        one = tuple(a[None] for a in _set_arrays(verts, low, high))
        return one, step_unions(one[3], one[4], one[5], n, k * p, p)

    def _predict_noisy(self, state, grid_points, weights, obstacles, horizon_steps, measurement_sigma):
        unknown = lambda why: Prediction.unknown(horizon_steps, len(obstacles), why)  # noqa: E731
        if grid_points is not self.grid_points and not np.array_equal(grid_points, self.grid_points):
            return unknown("filter grid differs from the table's grid")
        if max(horizon_steps) > self.steps:
            return unknown(f"horizon of {max(horizon_steps)} steps beyond the table's {self.steps}")
        state = np.asarray(state, dtype=float)
        if not np.isfinite(state).all():
            return unknown("non-finite state")
        sp, sv = measurement_sigma if measurement_sigma is not None else (None, None)
        sp = self.sigma_position if sp is None else float(sp)
        sv = self.sigma_velocity if sv is None else float(sv)
        if not (math.isfinite(sp) and math.isfinite(sv) and sp >= 0 and sv >= 0):
            return unknown("non-finite or negative measurement standard deviation")
        origin, heading, speed = self.forward_model.model.pose(state)
        speed = float(speed)
        grow = max(self.noise_k * sp - self.position_box, 0.0)
        error = self.noise_k * sv
        low = high = speed
        sine = 0.0
        if error > self.velocity_error:
            delta = heading_error(error, speed)
            if delta is None:
                return unknown(f"velocity error {error:.2f} m/s ({self.noise_k:g} sigma) not below the speed "
                               f"{speed:.2f} m/s: heading unknown")
            sine = math.sin(min(0.5 * delta * (1 + 1e-12) + 1e-15, 0.5 * math.pi))
            low, high = speed - (error - self.velocity_error), speed + (error - self.velocity_error)
        edges = self._edges
        detail = ""
        status = PredictionStatus.OK
        if edges[0] <= low and high <= edges[-1]:
            arrays, unions = self.set_arrays, self._unions
            c0, c1 = self.table.speed_cell(low), self.table.speed_cell(high)
        else:
            lo_online = max(low, 0.0)
            hi_online = high if high > low else high + self.table.spec.speed_cell
            if not self.online_fallback or not (0.0 <= speed and hi_online <= self.max_online_speed):
                return unknown(f"speeds [{low:.2f}, {high:.2f}] m/s outside the table "
                               f"[{edges[0]:g}, {edges[-1]:g}] m/s")
            arrays, unions = self._online_arrays(lo_online, hi_online)
            c0 = c1 = 0
            status = PredictionStatus.ONLINE_FALLBACK
            detail = f"speeds [{low:.2f}, {high:.2f}] m/s outside the table: reach sets computed online"
        x0, y0 = float(origin[0]), float(origin[1])
        world = obstacles.vertices
        if grow > 0 or sine > 0:
            world = grow_obstacles(np.ascontiguousarray(world, dtype=float), x0, y0, grow, sine)
        weights = np.ascontiguousarray(weights, dtype=float)
        q = float(self.manoeuvre_probability)
        n, k, p = self._shape
        if q > 0:
            piece_weights = np.ascontiguousarray(np.stack([(1.0 - q) * weights, q * weights], axis=1))
        else:
            piece_weights = np.ascontiguousarray(weights[:, None])
        at = np.empty((len(horizon_steps), len(obstacles)))
        within = np.empty_like(at)
        cell_range_bounds(*arrays, *unions, int(c0), int(c1), k, p, world, x0, y0, math.cos(float(heading)),
                          math.sin(float(heading)), piece_weights, q > 0, q > 0 and self._nested,
                          np.array(horizon_steps, dtype=np.int64), at, within)
        return Prediction(tuple(horizon_steps), at, within, status, detail)


def load_table_predictor(path, expect_model: str | None = None, h: float | None = None,
                         online_fallback: bool = True, **predictor_options) -> TablePredictor:
    """Load a table (verified, see :func:`~premonitor.table.store.load_table`) as a predictor.

    A table for another model than ``expect_model`` or another step than ``h`` is refused.
    """
    return TablePredictor(load_table(path, expect_model=expect_model, expect_h=h), online_fallback=online_fallback,
                          **predictor_options)

"""The reachability engine (paper Section V): batched Taylor-model reach sets.

Scheme (discrete time, one forward step at a time, all cells of a batch at once):

1. Every component of the initial body-frame box becomes a *full* noise symbol
   (``centre + half_width * s``); the initial input is an exact constant.
2. Each step creates fresh symbols for that step's disturbances: the input-drift
   components (which feed sin/cos and so act nonlinearly) are *full* symbols, the
   state disturbances are *linear* symbols (kept to first order; products are
   bounded into the remainder).  The forward model's own ``forward_step`` is then
   evaluated on Taylor models with :data:`~premonitor.reachability.taylor.TM_OPS`.
3. Output of step ``k``: the position pair is bounded as convex polygons, the
   smaller in area of (a) the zonotope polygon (linear part as a zonotope,
   higher-order part and remainder as a box, generators reduced to a fixed number
   by boxing the smallest) and (b) the support-function polygon of
   :mod:`~premonitor.reachability.support` (half-planes of evenly spaced
   directions bounded on the exact combination ``d . (x, y)`` of the Taylor
   models, clipped by the position box of the Taylor model and the interval
   baseline), optionally on ``split`` sub-intervals of the full symbol whose
   nonlinear terms dominate; the interval hull of every component.
4. Condensation (sound because the forward model is Markov: the future depends
   only on the current joint state/input set): every remainder becomes a fresh
   linear symbol, and when the linear symbols exceed ``max_linear_symbols`` the
   smallest joint generators are boxed into one fresh symbol per component.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from math import comb

import numpy as np
import scipy.sparse as sp

from premonitor.reachability.interval import INTERVAL_OPS, IntervalArray
from premonitor.reachability.taylor import TM_OPS, U, TaylorModelArray, pad_up, structure
from premonitor.reachability.support import halfplane_polygon, reduced_halfplane_polygon, tm_support
from premonitor.reachability.zonotope import polygon_area, reduce_generators, zonotope_vertices


@dataclass(frozen=True)
class ReachConfig:
    """Settings of :func:`compute_reach_sets`.

    Attributes
    ----------
    degree : int
        Taylor-model degree (1, 2 or 3).
    split : int
        Number of sub-intervals of the dominant full symbol when extracting the
        polygons and hulls (``P = split`` pieces per step; 1 = no splitting).
    max_generators : int
        Generators per polygon including the two axis generators of the box
        (``V = 2 max_generators`` vertices).
    max_linear_symbols : int
        Cap on the linear symbols carried between steps (condensation).
    full_disturbances : tuple of int or None
        Disturbance components treated as full symbols; ``None`` = the input
        drifts (the last ``n_inputs`` components).
    chunk_size : int
        Cells per array batch (bounds the memory of the product tables).
    workers : int
        Processes (chunks are spread over them when > 1).
    intersect_interval : bool
        Intersect the hulls with those of :func:`interval_reach` (both are sound,
        so their intersection is; costs little and never loosens).  The position
        box so obtained also clips the support-function polygons.
    support_directions : int
        Directions of the support-function polygon (a multiple of 4, >= 8, capped
        at the largest such number <= V; 0 for the zonotope polygon only).  Each
        set gets the smaller in area of the two polygons (both sound).
    """

    degree: int = 2
    split: int = 1
    max_generators: int = 12
    max_linear_symbols: int = 24
    full_disturbances: tuple[int, ...] | None = None
    chunk_size: int = 700
    workers: int = 1
    intersect_interval: bool = True
    support_directions: int = 24

    def __post_init__(self) -> None:
        if self.degree not in (1, 2, 3):
            raise ValueError(f"degree must be 1, 2 or 3, got {self.degree!r}")
        if int(self.split) != self.split or self.split < 1 or self.split > 64:
            raise ValueError(f"split must be an integer in 1..64, got {self.split!r}")
        if self.max_generators < 3:
            raise ValueError("max_generators must be >= 3")
        if self.max_linear_symbols < 1:
            raise ValueError("max_linear_symbols must be >= 1")
        if self.chunk_size < 1 or self.workers < 1:
            raise ValueError("chunk_size and workers must be >= 1")
        D = self.support_directions
        if D != 0 and (D % 4 or D < 8):
            raise ValueError("support_directions must be 0 or a multiple of 4 >= 8")


@dataclass(frozen=True)
class ReachSets:
    """Reach sets of a batch of cells, steps ``1..N`` (body frame).

    Attributes
    ----------
    vertices : ndarray (B, N, P, V, 2)
        Convex counter-clockwise polygons whose union contains every reachable
        position at each step; padded by repeating the last vertex.
    hull_low, hull_high : ndarray (B, N, n_state)
        Interval hull of the full state at each step.
    input_low, input_high : ndarray (B, N, n_inputs)
        Interval hull of the input after each step (the input used by step k + 1).
    initial_low, initial_high : ndarray (B, n_state)
        The initial boxes used.
    initial_inputs : ndarray (B, n_inputs)
    steps : int
    h : float
    degree : int
    split : int
    model : str
    disturbance_half_widths : ndarray
    """

    vertices: np.ndarray
    hull_low: np.ndarray
    hull_high: np.ndarray
    input_low: np.ndarray
    input_high: np.ndarray
    initial_low: np.ndarray
    initial_high: np.ndarray
    initial_inputs: np.ndarray
    steps: int
    h: float
    degree: int
    split: int
    model: str
    disturbance_half_widths: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class IntervalReachSets:
    """Interval-arithmetic reach sets (the baseline); fields as in :class:`ReachSets`."""

    hull_low: np.ndarray
    hull_high: np.ndarray
    input_low: np.ndarray
    input_high: np.ndarray
    steps: int
    h: float


# --------------------------------------------------------------------------- helpers


def _check_inputs(forward_model, speed_low, speed_high, initial_inputs, steps, h):
    speed_low = np.atleast_1d(np.asarray(speed_low, dtype=float))
    speed_high = np.atleast_1d(np.asarray(speed_high, dtype=float))
    n_in = len(forward_model.model.input_names)
    u0 = np.asarray(initial_inputs, dtype=float)
    if u0.ndim == 1 and n_in == 1 and u0.shape[0] == speed_low.shape[0]:
        u0 = u0[:, None]
    u0 = np.atleast_2d(u0)
    B = max(speed_low.shape[0], speed_high.shape[0], u0.shape[0])
    speed_low = np.broadcast_to(speed_low, (B,))
    speed_high = np.broadcast_to(speed_high, (B,))
    u0 = np.broadcast_to(u0, (B, n_in))
    if not (np.all(np.isfinite(speed_low)) and np.all(np.isfinite(speed_high)) and np.all(np.isfinite(u0))):
        raise ValueError("speeds and inputs must be finite")
    if np.any(speed_low > speed_high):
        raise ValueError("speed_low must be <= speed_high")
    if int(steps) != steps or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    if not np.isfinite(h) or h <= 0:
        raise ValueError(f"h must be finite and > 0, got {h!r}")
    lows, highs = zip(*(forward_model.initial_box(float(a), float(b)) for a, b in zip(speed_low, speed_high)))
    return np.array(lows, dtype=float), np.array(highs, dtype=float), np.array(u0, dtype=float), int(steps)


def _mid_rad(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and a half width with ``[mid - rad, mid + rad]`` containing ``[lo, hi]``."""
    mid = 0.5 * (lo + hi)
    rad = np.maximum(hi - mid, mid - lo)
    rad = np.where(rad > 0, np.nextafter(rad, np.inf), 0.0)
    rad = np.where(hi > lo, rad, 0.0)
    return mid, rad


def _as_tm(v, ref: TaylorModelArray) -> TaylorModelArray:
    if isinstance(v, TaylorModelArray):
        return v.lifted(ref.struct, max(ref.lin.shape[1], v.lin.shape[1]))
    return TaylorModelArray.constant(np.broadcast_to(np.asarray(v, float), (ref.B,)), ref.B, ref.struct.n,
                                     ref.struct.degree, ref.lin.shape[1])


_SUBST_CACHE: dict = {}


def _substitution(st, j: int, m: float, w: float):
    """Sparse matrix ``T`` with ``coef @ T`` = coefficients after ``s_j = m + w s_j'``."""
    key = (st.n, st.degree, j, m, w)
    if key in _SUBST_CACHE:
        return _SUBST_CACHE[key]
    index = {tuple(e): i for i, e in enumerate(st.exps.tolist())}
    rows, cols, vals = [], [], []
    for i, e in enumerate(st.exps.tolist()):
        p = e[j]
        for q in range(p + 1):
            e2 = list(e)
            e2[j] = q
            rows.append(i)
            cols.append(index[tuple(e2)])
            vals.append(comb(p, q) * m ** (p - q) * w ** q)
    T = sp.csr_matrix((vals, (rows, cols)), shape=(st.M, st.M)).T.tocsr()  # (M_out, M_in)
    _SUBST_CACHE[key] = T
    return T


def _substitute(tm: TaylorModelArray, j: int, m: float, w: float) -> TaylorModelArray:
    """Reparametrise symbol ``j`` on ``[m - w, m + w]`` (rounding bounded into the remainder)."""
    st = tm.struct
    T = _substitution(st, j, m, w)
    coef = np.asarray((T @ tm.coef.T).T)
    err = 2 * (st.degree + 6) * U * np.abs(tm.coef).sum(axis=1) * (abs(m) + w + 1e-12) ** st.degree
    return TaylorModelArray(coef, tm.lin, pad_up(tm.rem + err), st)


def _split_symbol(tms: list[TaylorModelArray]) -> int:
    """Full symbol whose nonlinear (degree >= 2) terms weigh most, summed over cells and models."""
    st = tms[0].struct
    nonlin = st.deg >= 2
    weights = np.zeros(st.n)
    for tm in tms:
        w = np.abs(tm.coef[:, nonlin]).sum(axis=0)
        weights += (w[:, None] * (st.exps[nonlin] > 0)).sum(axis=0)
    return int(np.argmax(weights)) if st.n else 0


def _polygon(x: TaylorModelArray, y: TaylorModelArray, max_generators: int) -> np.ndarray:
    """Convex polygon (B, 2 max_generators, 2) enclosing the range of ``(x, y)``."""
    st = x.struct
    ev = st.even
    ho = (st.deg >= 2) & ~ev
    centre, box, gens = [], [], []
    for tm in (x, y):
        c = tm.coef
        centre.append(c[:, 0] + 0.5 * c[:, ev].sum(axis=1))
        box.append(np.abs(c[:, ho]).sum(axis=1) + 0.5 * np.abs(c[:, ev]).sum(axis=1) + tm.rem
                   + 4 * U * (np.abs(c).sum(axis=1) + np.abs(c[:, 0])))
        gens.append(np.concatenate([c[:, st.lin_index], tm.lin], axis=1))
    centre = np.stack(centre, axis=1)
    box = pad_up(np.stack(box, axis=1))
    gens = np.stack(gens, axis=2)
    gens, box = reduce_generators(gens, box, max_generators - 2)
    return zonotope_vertices(centre, gens, box)


def _best_polygon(x: TaylorModelArray, y: TaylorModelArray, max_generators: int, box_lo: np.ndarray,
                  box_hi: np.ndarray, D: int = 24, radius: np.ndarray | None = None,
                  cap: np.ndarray | None = None, candidates: int = 0) -> np.ndarray:
    """The smaller (in area) of two sound polygons of the range of ``(x, y)``.

    1. :func:`_polygon` (zonotope of the linear part plus a box);
    2. the support-function polygon (:mod:`~premonitor.reachability.support`): the
       half-planes ``d_i . p <= h_i`` of ``D`` evenly spaced directions with ``h_i``
       bounded on the exact linear combination ``d_i . (x, y)`` of the two Taylor
       models, intersected with the sound box ``[box_lo, box_hi]``; used only where
       its edge check passed.  With ``radius`` (B,), a sound bound on ``|(x, y)|``,
       every ``h_i`` is also capped by ``radius`` (the disc's support function); with
       ``cap`` (B, D), sound bounds on ``d_i . (x, y)``, by those.
       With ``candidates`` > ``D`` (a multiple of 4), the half-planes are those of ``candidates``
       evenly spaced directions (``cap`` then has that many columns) and each set keeps its own ``<= V``
       of them (:func:`~premonitor.reachability.support.reduced_halfplane_polygon`).
    """
    zono = _polygon(x, y, max_generators)
    V = zono.shape[1]
    D = min(D, V - V % 4)
    if D < 8:
        return zono
    D0 = D
    adaptive = candidates > D
    if adaptive:
        D = candidates
    h = tm_support(x, y, D)
    if radius is not None:   # unit directions: |d| <= 1 + a few ulp
        h = np.minimum(h, (radius * (1 + 1e-12))[:, None])
    if cap is not None and cap.shape[1] == h.shape[1]:
        h = np.minimum(h, cap)
    if adaptive:
        sup, ok = reduced_halfplane_polygon(h, box_lo, box_hi, V)
        stride = _uniform_stride(candidates, D0)
        if stride:   # the uniform polygon of the same bounds (every stride-th line), where it is smaller or the other failed
            uni, ok_u = halfplane_polygon(h[:, ::stride], box_lo, box_hi, V)
            use = ok_u & (~ok | (polygon_area(uni) < polygon_area(sup)))
            sup = np.where(use[:, None, None], uni, sup)
            ok = ok | ok_u
    else:
        sup, ok = halfplane_polygon(h, box_lo, box_hi, V)
    take = ok & (polygon_area(sup) <= polygon_area(zono))
    return np.where(take[:, None, None], sup, zono)


def _uniform_stride(candidates: int, D: int) -> int:
    """``s`` with ``directions(candidates)[::s]`` bit for bit ``directions(D)``, else 0."""
    from premonitor.reachability.support import directions
    if candidates <= D or candidates % D:
        return 0
    s = candidates // D
    return s if np.array_equal(directions(candidates)[::s], directions(D)) else 0


def _condense(tms: list[TaylorModelArray], max_lin: int) -> list[TaylorModelArray]:
    """Turn remainders into linear symbols and cap the linear symbols (see module doc)."""
    n_c = len(tms)
    st = tms[0].struct
    L = max(tm.lin.shape[1] for tm in tms)
    tms = [tm.lifted(st, L) for tm in tms]
    B = tms[0].B
    G = np.stack([tm.lin for tm in tms], axis=2)  # (B, L, n_c)
    box = np.stack([tm.rem for tm in tms], axis=1)  # (B, n_c)
    keep = max_lin - n_c
    if L > keep:
        scale = np.stack([tm.magnitude() for tm in tms], axis=1) + 1e-300
        norm = (np.abs(G) / scale[:, None, :]).sum(axis=2)
        order = np.argsort(-norm, axis=1, kind="stable")
        kept = np.take_along_axis(G, order[:, :keep, None], axis=1)
        dropped = np.take_along_axis(G, order[:, keep:, None], axis=1)
        box = box + np.abs(dropped).sum(axis=1)
        G = kept
    box = pad_up(box)
    diag = np.zeros((B, n_c, n_c))
    diag[:, np.arange(n_c), np.arange(n_c)] = box
    G = np.concatenate([G, diag], axis=1)
    return [TaylorModelArray(tm.coef, np.ascontiguousarray(G[:, :, c]), np.zeros(B), st)
            for c, tm in enumerate(tms)]


def _step_disturbances(forward_model, step: int, low, high, u0, hw):
    """Centres and half widths ``(B, n_dist)`` of the disturbances of step ``step`` (0-based).

    A forward model may bound its disturbances per cell and per step with
    ``step_disturbance_bounds(step, low, high, inputs) -> (centre, half)`` (e.g. a
    bank-limited turn rate that depends on the cell's speed and grid point); the
    others use ``0 +- disturbance_half_widths()`` for every cell and step.
    """
    B = low.shape[0]
    bounds = getattr(forward_model, "step_disturbance_bounds", None)
    if bounds is None:
        return np.zeros((B, hw.shape[0])), np.broadcast_to(hw, (B, hw.shape[0]))
    centre, half = bounds(step, low, high, u0)
    centre = np.broadcast_to(np.asarray(centre, dtype=float), (B, hw.shape[0]))
    half = np.broadcast_to(np.asarray(half, dtype=float), (B, hw.shape[0]))
    if not (np.all(np.isfinite(centre)) and np.all(np.isfinite(half)) and np.all(half >= 0)):
        raise ValueError("step_disturbance_bounds must give finite centres and half widths >= 0")
    return centre, half


# --------------------------------------------------------------------------- Taylor-model engine


def _reach_chunk(forward_model, low, high, u0, steps, h, cfg: ReachConfig):
    B, n_state = low.shape
    n_in = u0.shape[1]
    hw = np.asarray(forward_model.disturbance_half_widths(), dtype=float)
    n_dist = hw.shape[0]
    full_d = cfg.full_disturbances
    if full_d is None:
        full_d = tuple(range(n_dist - n_in, n_dist))
    lin_d = tuple(i for i in range(n_dist) if i not in full_d)
    d = cfg.degree
    S = int(cfg.split)
    V = 2 * cfg.max_generators
    mid, rad = _mid_rad(low, high)
    n_full = n_state
    state = [TaylorModelArray.full_symbol(mid[:, i], rad[:, i], i, B, n_full, d) for i in range(n_state)]
    inputs = [TaylorModelArray.constant(u0[:, i], B, n_full, d) for i in range(n_in)]
    verts = np.empty((B, steps, S, V, 2))
    iv = _interval_hulls(forward_model, low, high, u0, steps, h)[:2] if cfg.intersect_interval else None
    # optional hook: a sound bound on the distance of the position from the origin after each step
    bound = getattr(forward_model, "position_radius", None)
    radius = None if bound is None else [np.asarray(bound(k, low, high), dtype=float) for k in range(steps)]
    # optional hook: sound bounds on d . position for the support directions (axes first in each quarter)
    supporter = getattr(forward_model, "position_support", None)
    D_cap = cfg.support_directions if cfg.support_directions else 4
    # optional attribute: the number of candidate directions each set chooses its polygon's lines from
    candidates = int(getattr(forward_model, "support_candidates", 0) or 0) if cfg.support_directions else 0
    if candidates and (candidates % 4 or candidates <= min(cfg.support_directions, V - V % 4)):
        candidates = 0
    if candidates:
        D_cap = candidates
    # steps where the model bounds only the uniform directions (every stride-th candidate, the same vectors)
    # get the uniform polygon, as without candidates
    stride = _uniform_stride(candidates, min(cfg.support_directions, V - V % 4)) if candidates else 0
    caps = None
    if supporter is not None:
        from premonitor.reachability.support import directions as _directions
        dirs = _directions(max(D_cap, 8)) if D_cap >= 8 else np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
        q = dirs.shape[0] // 4
        batched = getattr(forward_model, "position_support_steps", None)     # all steps in one pass, if offered
        if batched is not None:
            caps = [np.asarray(c, dtype=float) for c in batched(steps, low, high, u0, dirs)]
        else:
            caps = [np.asarray(supporter(k, low, high, u0, dirs), dtype=float) for k in range(steps)]
    hull_lo = np.empty((B, steps, n_state))
    hull_hi = np.empty((B, steps, n_state))
    in_lo = np.empty((B, steps, n_in))
    in_hi = np.empty((B, steps, n_in))
    for k in range(steps):
        first_full = n_full
        n_full += len(full_d)
        st = structure(n_full, d)
        L0 = max(tm.lin.shape[1] for tm in state + inputs)
        L = L0 + len(lin_d)
        state = [tm.lifted(st, L) for tm in state]
        inputs = [tm.lifted(st, L) for tm in inputs]
        dist = [None] * n_dist
        centre, half = _step_disturbances(forward_model, k, low, high, u0, hw)
        for a, i in enumerate(full_d):
            dist[i] = TaylorModelArray.full_symbol(centre[:, i], half[:, i], first_full + a, B, n_full, d, L)
        for a, i in enumerate(lin_d):
            dist[i] = TaylorModelArray.linear_symbol(centre[:, i], half[:, i], L0 + a, B, n_full, d, L)
        new_state, new_inputs = forward_model.forward_step(tuple(state), tuple(inputs), tuple(dist), h, ops=TM_OPS)
        ref = state[0]
        state = [_as_tm(v, ref) for v in new_state]
        inputs = [_as_tm(v, ref) for v in new_inputs]
        L = max(tm.lin.shape[1] for tm in state + inputs)
        state = [tm.lifted(st, L) for tm in state]
        inputs = [tm.lifted(st, L) for tm in inputs]
        # ---- outputs
        px, py = forward_model.position(tuple(state))
        if S == 1:
            pieces = [state + inputs]
        else:
            j = _split_symbol([px, py])
            w = (1.0 / S) * (1 + 1e-12)
            pieces = []
            for i in range(S):
                m = -1.0 + (2 * i + 1) / S
                pieces.append([_substitute(tm, j, m, w) for tm in state + inputs])
        lo_acc = np.full((B, n_state + n_in), np.inf)
        hi_acc = np.full((B, n_state + n_in), -np.inf)
        idx = {id(tm): c for c, tm in enumerate(state)}
        ix, iy = idx[id(px)], idx[id(py)]
        for i, comps in enumerate(pieces):
            ranges = [tm.range() for tm in comps]
            for c, (lo, hi) in enumerate(ranges):
                lo_acc[:, c] = np.minimum(lo_acc[:, c], lo)
                hi_acc[:, c] = np.maximum(hi_acc[:, c], hi)
            box_lo = np.stack([ranges[ix][0], ranges[iy][0]], axis=1)
            box_hi = np.stack([ranges[ix][1], ranges[iy][1]], axis=1)
            if iv is not None:  # both boxes contain the piece's positions
                box_lo = np.maximum(box_lo, iv[0][:, k][:, [ix, iy]])
                box_hi = np.minimum(box_hi, iv[1][:, k][:, [ix, iy]])
            if radius is not None:
                box_lo = np.maximum(box_lo, -radius[k][:, None])
                box_hi = np.minimum(box_hi, radius[k][:, None])
            if caps is not None:     # the axis directions are exact: x <= cap_0, y <= cap_q, -x <= cap_2q, -y <= cap_3q
                c = caps[k]
                box_hi = np.minimum(box_hi, np.stack([c[:, 0], c[:, q]], axis=1))
                box_lo = np.maximum(box_lo, -np.stack([c[:, 2 * q], c[:, 3 * q]], axis=1))
            extra = {}                   # only for forward models with the hooks (keeps the old call as it was)
            if radius is not None:
                extra["radius"] = radius[k]
            if caps is not None:
                extra["cap"] = caps[k]
            if candidates:
                extra["candidates"] = candidates
                if stride and caps is not None:
                    between = np.ones(candidates, dtype=bool)
                    between[::stride] = False
                    if not np.isfinite(caps[k][:, between]).any():
                        extra["cap"] = caps[k][:, ::stride]
                        del extra["candidates"]
            verts[:, k, i] = _best_polygon(comps[ix], comps[iy], cfg.max_generators, box_lo, box_hi,
                                           cfg.support_directions, **extra)
        if radius is not None:
            for c in (ix, iy):
                lo_acc[:, c] = np.maximum(lo_acc[:, c], -radius[k])
                hi_acc[:, c] = np.minimum(hi_acc[:, c], radius[k])
        if caps is not None:
            cap = caps[k]
            hi_acc[:, ix] = np.minimum(hi_acc[:, ix], cap[:, 0])
            hi_acc[:, iy] = np.minimum(hi_acc[:, iy], cap[:, q])
            lo_acc[:, ix] = np.maximum(lo_acc[:, ix], -cap[:, 2 * q])
            lo_acc[:, iy] = np.maximum(lo_acc[:, iy], -cap[:, 3 * q])
        hull_lo[:, k], hull_hi[:, k] = lo_acc[:, :n_state], hi_acc[:, :n_state]
        in_lo[:, k], in_hi[:, k] = lo_acc[:, n_state:], hi_acc[:, n_state:]
        # ---- condensation
        if k + 1 < steps:
            comps = _condense(state + inputs, cfg.max_linear_symbols)
            state, inputs = comps[:n_state], comps[n_state:]
    return verts, hull_lo, hull_hi, in_lo, in_hi


def _run_chunk(args):
    return _reach_chunk(*args)


def compute_reach_sets(forward_model, speed_low, speed_high, initial_inputs, steps: int = 15, h: float = 0.4,
                       degree: int = 2, split: int = 1, config: ReachConfig | None = None) -> ReachSets:
    """Sound reach sets of a batch of cells (speed cell x initial input).

    Parameters
    ----------
    forward_model : ForwardModel
        E.g. :class:`~premonitor.models.ct.CTForwardModel`.
    speed_low, speed_high : array_like (B,)
        Speed cells; the initial box of each cell is
        ``forward_model.initial_box(speed_low[b], speed_high[b])``.
    initial_inputs : array_like (B, n_inputs)
        Initial input of each cell (a grid point of the filter); ``(B,)`` is
        accepted for one-input models.
    steps : int
        Number of forward steps ``N``.
    h : float
        Step length in seconds.
    degree, split : int
        Taylor-model degree and number of pieces per step; override ``config``.
    config : ReachConfig, optional
        Further settings.

    Returns
    -------
    ReachSets
        For every cell and step: polygons containing every reachable position
        and the interval hull of the state, for every initial state in the box
        and every disturbance sequence within the bounds.
    """
    cfg = config or ReachConfig()
    cfg = ReachConfig(degree=int(degree), split=int(split), max_generators=cfg.max_generators,
                      max_linear_symbols=cfg.max_linear_symbols, full_disturbances=cfg.full_disturbances,
                      chunk_size=cfg.chunk_size, workers=cfg.workers,
                      intersect_interval=cfg.intersect_interval, support_directions=cfg.support_directions)
    low, high, u0, steps = _check_inputs(forward_model, speed_low, speed_high, initial_inputs, steps, h)
    h = float(h)
    B = low.shape[0]
    bounds = list(range(0, B, cfg.chunk_size)) + [B]
    jobs = [(forward_model, low[a:b], high[a:b], u0[a:b], steps, h, cfg) for a, b in zip(bounds[:-1], bounds[1:])]
    if cfg.workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=min(cfg.workers, len(jobs), os.cpu_count() or 1)) as ex:
            results = list(ex.map(_run_chunk, jobs))
    else:
        results = [_run_chunk(j) for j in jobs]
    parts = [np.concatenate([r[i] for r in results], axis=0) for i in range(5)]
    if cfg.intersect_interval:
        iv = interval_reach(forward_model, speed_low, speed_high, u0, steps, h)
        parts[1] = np.maximum(parts[1], iv.hull_low)
        parts[2] = np.minimum(parts[2], iv.hull_high)
        parts[3] = np.maximum(parts[3], iv.input_low)
        parts[4] = np.minimum(parts[4], iv.input_high)
    return ReachSets(vertices=parts[0], hull_low=parts[1], hull_high=parts[2], input_low=parts[3],
                     input_high=parts[4], initial_low=low, initial_high=high, initial_inputs=u0, steps=steps,
                     h=h, degree=cfg.degree, split=cfg.split, model=forward_model.model.name,
                     disturbance_half_widths=np.asarray(forward_model.disturbance_half_widths(), dtype=float))


# --------------------------------------------------------------------------- interval baseline


def interval_reach(forward_model, speed_low, speed_high, initial_inputs, steps: int = 15,
                   h: float = 0.4) -> IntervalReachSets:
    """The same forward model evaluated in outward-rounded interval arithmetic.

    Parameters and hull outputs as in :func:`compute_reach_sets`.
    """
    low, high, u0, steps = _check_inputs(forward_model, speed_low, speed_high, initial_inputs, steps, h)
    return IntervalReachSets(*_interval_hulls(forward_model, low, high, u0, steps, h), steps=steps, h=float(h))


def _interval_hulls(forward_model, low, high, u0, steps, h):
    """State and input hulls ``(B, N, .)`` of the interval baseline from initial boxes."""
    B, n_state = low.shape
    n_in = u0.shape[1]
    hw = np.asarray(forward_model.disturbance_half_widths(), dtype=float)
    state = tuple(IntervalArray(low[:, i].copy(), high[:, i].copy()) for i in range(n_state))
    inputs = tuple(IntervalArray(u0[:, i].copy(), u0[:, i].copy()) for i in range(n_in))
    out = [np.empty((B, steps, n_state)), np.empty((B, steps, n_state)),
           np.empty((B, steps, n_in)), np.empty((B, steps, n_in))]
    for k in range(steps):
        if getattr(forward_model, "step_disturbance_bounds", None) is None:
            dist = tuple(IntervalArray(np.full(B, -w), np.full(B, w)) for w in hw)
        else:   # outward: [c - r, c + r] with c, r as stored is what the Taylor models use
            centre, half = _step_disturbances(forward_model, k, low, high, u0, hw)
            dist = tuple(IntervalArray(np.nextafter(centre[:, i] - half[:, i], -np.inf),
                                       np.nextafter(centre[:, i] + half[:, i], np.inf)) for i in range(hw.shape[0]))
        state, inputs = forward_model.forward_step(state, inputs, dist, float(h), ops=INTERVAL_OPS)
        state = tuple(IntervalArray._wrap(v) for v in state)
        inputs = tuple(IntervalArray._wrap(v) for v in inputs)
        for c, iv in enumerate(state):
            out[0][:, k, c] = np.broadcast_to(iv.lo, (B,))
            out[1][:, k, c] = np.broadcast_to(iv.hi, (B,))
        for c, iv in enumerate(inputs):
            out[2][:, k, c] = np.broadcast_to(iv.lo, (B,))
            out[3][:, k, c] = np.broadcast_to(iv.hi, (B,))
    return out

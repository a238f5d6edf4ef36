"""Building a reach table: cells in fixed chunks, on a process pool or a Dask cluster.

Cells are (speed cell, grid point) pairs, grouped into chunks of
:data:`CHUNK_SPEED_CELLS` speed cells x all grid points.  The chunking does not
depend on the number of workers or on the engine, and each chunk is one
deterministic call of :func:`~premonitor.reachability.compute_reach_sets`, so
the table is bitwise identical however it is computed.
"""

from __future__ import annotations

import dataclasses
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from premonitor.table.spec import TableSpec
from premonitor.table.store import ReachTable

CHUNK_SPEED_CELLS = 8


def _chunks(spec: TableSpec) -> list[tuple[int, int]]:
    bounds = list(range(0, spec.speed_cells, CHUNK_SPEED_CELLS)) + [spec.speed_cells]
    return list(zip(bounds[:-1], bounds[1:]))


def compute_chunk(spec_json: str, first: int, stop: int) -> dict[str, np.ndarray]:
    """Reach sets of speed cells ``first:stop`` x all grid points (runs on a worker)."""
    import json
    from premonitor.reachability import ReachConfig, compute_reach_sets
    spec = TableSpec.from_dict(json.loads(spec_json))
    grid = spec.input_grid().points
    edges = spec.speed_edges()
    k = len(grid)
    speeds = np.repeat(np.arange(first, stop), k)
    low, high, points = edges[speeds], edges[speeds + 1], np.tile(grid, (stop - first, 1))

    def run(fm, steps=spec.steps):
        sets = compute_reach_sets(fm, low, high, points, steps=steps, h=spec.h, degree=spec.degree, split=spec.split,
                                  config=ReachConfig(max_generators=spec.max_generators))
        return clip_lateral(sets, fm, low, high, points[:, 0])

    if spec.steady_levels:          # graded table: every level, nested, then the manoeuvre piece
        out = join_levels([run(fm) for fm in spec.level_forward_models()], run(spec.manoeuvre_forward_model()))
        shape = (stop - first, k)
        return {name: a.reshape(shape + a.shape[1:]) for name, a in out.items()}
    out = steady_sets(spec, run)
    if spec.manoeuvre_probability > 0:
        out = join_manoeuvre(out, run(spec.manoeuvre_forward_model()))
    shape = (stop - first, k)
    return {name: a.reshape(shape + a.shape[1:]) for name, a in out.items()}


SET_ARRAYS = ("vertices", "hull_low", "hull_high", "input_low", "input_high")


def steady_sets(spec: TableSpec, run) -> dict[str, np.ndarray]:
    """The steady sets of a one-level table, ``{name: array}`` of :data:`SET_ARRAYS` (``(B, N, ...)``).

    Without per-horizon bands, the sets of ``spec.forward_model()``.  With them (``spec.horizon_steps``), the
    sets after steps ``first + 1 .. stop`` of each horizon group (:meth:`TableSpec.steady_step_groups`) are
    those of the group's own steady model, computed from step 1 with that model's bands at every step up to
    ``stop`` (so a trajectory that stays in the group's bands up to step ``n`` is in the set after step ``n``);
    polygons padded to the largest vertex count by repeating the last vertex (never separates).

    Parameters
    ----------
    spec : TableSpec
    run : callable
        ``run(forward_model, steps)``: the :class:`~premonitor.reachability.ReachSets` of the batch's cells.

    Returns
    -------
    dict of numpy.ndarray
    """
    groups = spec.steady_step_groups()
    if len(groups) == 1:
        sets = run(groups[0][2], spec.steps)
        return {name: getattr(sets, name) for name in SET_ARRAYS}
    parts = [(first, stop, run(fm, stop)) for first, stop, fm in groups]
    vmax = max(p.vertices.shape[-2] for _, _, p in parts)
    out = {}
    for name in SET_ARRAYS:
        pieces = [getattr(p, name)[:, first:stop] for first, stop, p in parts]
        if name == "vertices":
            pieces = [_pad(v, vmax) for v in pieces]
        out[name] = np.ascontiguousarray(np.concatenate(pieces, axis=1))
    return out


def clip_lateral(sets, fm, speed_low: np.ndarray, speed_high: np.ndarray, turn_rate: np.ndarray):
    """``sets`` with each polygon clipped to the steady mode's lateral strip (a model without one: ``sets``).

    Per cell and step ``n``, the polygon ``P`` of the sets is replaced by ``P`` intersected with the strip
    ``lo <= nu . p <= hi`` of :meth:`~premonitor.models.fixedwing.FixedWingForwardModel.lateral_strip` (``radius`` the
    largest vertex norm of ``P``, which bounds every point of the convex ``P``), scaled outward by a relative 1e-9
    about its vertex mean (the clip's rounding).  Every position a steady trajectory can have after step ``n`` lies
    in ``P`` (the engine's set) and in the strip (the band), so in the clipped polygon.  Hulls (boxes) and the
    input bounds are kept (they still contain it).  Polygons padded to the largest vertex count by repeating the
    last vertex.

    Parameters
    ----------
    sets : ReachSets
        From :func:`~premonitor.reachability.compute_reach_sets` (``split = 1``).
    fm : forward model
    speed_low, speed_high, turn_rate : numpy.ndarray
        ``(B,)`` the cells' speed bounds and grid points.

    Returns
    -------
    ReachSets
    """
    params = getattr(fm, "parameters", None)
    if getattr(params, "lateral_band", 0.0) <= 0 or not getattr(fm, "steady", False):
        return sets
    verts = sets.vertices
    if verts.shape[2] != 1:
        raise ValueError("a lateral band needs split = 1")
    B, N = verts.shape[:2]
    out = [[None] * N for _ in range(B)]
    for n in range(N):
        poly = verts[:, n, 0]                                       # (B, V, 2)
        radius = np.sqrt(np.max(np.sum(poly * poly, axis=-1), axis=-1))
        lo, hi = fm.lateral_strip(n + 1, speed_low, speed_high, turn_rate, radius)
        a = n + 1
        if getattr(params, "turn_decay", 0.0) > 0:
            nu = fm.lateral_normal(a, turn_rate)                                  # (B, 2): the nominal path's
        else:
            nu = np.stack([-np.sin(turn_rate * a * fm.h), np.cos(turn_rate * a * fm.h)], axis=-1)   # (B, 2)
        for b in range(B):
            out[b][n] = _clip_strip(poly[b], nu[b], float(lo[b]), float(hi[b]))
    vmax = max(len(p) for row in out for p in row)
    clipped = np.empty((B, N, 1, vmax, 2))
    for b in range(B):
        for n in range(N):
            p = out[b][n]
            clipped[b, n, 0, :len(p)] = p
            clipped[b, n, 0, len(p):] = p[-1]
    return dataclasses.replace(sets, vertices=clipped)


def _clip_strip(poly: np.ndarray, nu: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Convex polygon ``(V, 2)`` (CCW, repeats allowed) clipped to ``lo <= nu . p <= hi``, scaled outward by a
    relative 1e-9 about its vertex mean; the polygon itself where the strip holds it (or where the clip would be
    empty, which a strip holding the steady path never is)."""
    d = poly @ nu
    if d.min() >= lo and d.max() <= hi:
        return poly
    pts = poly
    for sign, bound in ((1.0, hi), (-1.0, -lo)):
        if not np.isfinite(bound):
            continue
        val = sign * (pts @ nu) - bound                    # <= 0 inside
        keep = []
        m = len(pts)
        for i in range(m):
            p, q = pts[i], pts[(i + 1) % m]
            vp, vq = val[i], val[(i + 1) % m]
            if vp <= 0:
                keep.append(p)
            if (vp < 0 < vq) or (vq < 0 < vp):
                keep.append(p + (vp / (vp - vq)) * (q - p))
        if len(keep) < 1:
            return poly
        pts = np.array(keep)
    centre = pts.mean(axis=0)
    return centre + (pts - centre) * (1.0 + 1e-9)


def join_manoeuvre(steady: dict, manoeuvre) -> dict:
    """Two pieces per set: the steady polygon, and a polygon holding both modes' sets.

    Piece 1 is the manoeuvre polygon where it contains every steady vertex with a
    margin, else the convex hull of both polygons' vertices scaled outward by a
    relative 1e-9 about their mean (covers the hull algorithm's rounding).  Hulls
    (boxes) are the union of both modes' hulls, so each piece's box contains it.
    """
    sv = steady["vertices"][:, :, 0]                 # (B, N, V, 2), split = 1
    joined, vmax = _enclosing(sv, manoeuvre.vertices[:, :, 0])
    vmax = max(vmax, sv.shape[-2])        # a clipped steady polygon may have more vertices (clip_lateral)
    out_v = np.empty(sv.shape[:2] + (2, vmax, 2))
    out_v[:, :, 0] = _pad(sv, vmax)
    out_v[:, :, 1] = _pad(joined, vmax)
    return {"vertices": out_v,
            "hull_low": np.minimum(steady["hull_low"], manoeuvre.hull_low),
            "hull_high": np.maximum(steady["hull_high"], manoeuvre.hull_high),
            "input_low": np.minimum(steady["input_low"], manoeuvre.input_low),
            "input_high": np.maximum(steady["input_high"], manoeuvre.input_high)}


def join_levels(levels: list, manoeuvre) -> dict:
    """``L + 1`` nested pieces per set: the steady levels' sets (ascending coverage), then the manoeuvre set.

    Nesting holds by construction: piece 0 is level 1's polygon; piece ``j`` is level ``j + 1``'s polygon
    where it contains every vertex of piece ``j - 1`` with a margin, else the convex hull of both polygons'
    vertices scaled outward (:func:`join_manoeuvre`'s rule, applied level by level); the last piece is the
    manoeuvre polygon joined to the last level's piece the same way.  So every stored piece contains the one
    before, and a set of a lower level that meets an obstacle implies that every higher one does.  Hulls
    (boxes) are the union over all levels and the manoeuvre mode, so each piece's box contains it.  With one
    level this is :func:`join_manoeuvre`.
    """
    if len(levels) == 1:
        first = levels[0]
        return join_manoeuvre({name: getattr(first, name) for name in ("vertices", "hull_low", "hull_high",
                                                                       "input_low", "input_high")}, manoeuvre)
    pieces = [levels[0].vertices[:, :, 0]]          # (B, N, V, 2), split = 1
    for outer in [s.vertices[:, :, 0] for s in levels[1:]] + [manoeuvre.vertices[:, :, 0]]:
        pieces.append(_enclosing(pieces[-1], outer)[0])
    vmax = max(p.shape[-2] for p in pieces)
    out_v = np.stack([_pad(p, vmax) for p in pieces], axis=2)   # (B, N, L + 1, V, 2)
    every = [*levels, manoeuvre]
    return {"vertices": out_v,
            **{name: np.minimum.reduce([getattr(s, name) for s in every]) for name in ("hull_low", "input_low")},
            **{name: np.maximum.reduce([getattr(s, name) for s in every]) for name in ("hull_high", "input_high")}}


def _pad(v: np.ndarray, vmax: int) -> np.ndarray:
    """Polygons ``(..., V, 2)`` padded to ``vmax`` vertices by repeating the last (never separates)."""
    if v.shape[-2] >= vmax:
        return v
    return np.concatenate([v, np.repeat(v[..., -1:, :], vmax - v.shape[-2], axis=-2)], axis=-2)


def _enclosing(sv: np.ndarray, mv: np.ndarray) -> tuple[np.ndarray, int]:
    """Per polygon of ``mv`` ``(B, N, V, 2)``: ``mv`` where it contains every vertex of ``sv`` with a margin,
    else the convex hull of both scaled outward by a relative 1e-9 about the points' mean; ``(B, N, V', 2)``
    padded (repeated last vertex), and ``V'``.  The hulls are computed for all such polygons at once
    (:func:`convex_hulls`: the same vertex sets as a per-polygon Qhull call, about four times faster)."""
    nxt = np.roll(mv, -1, axis=-2)
    normal = np.stack([nxt[..., 1] - mv[..., 1], -(nxt[..., 0] - mv[..., 0])], axis=-1)   # outward for CCW
    offset = np.einsum("...vi,...vi->...v", normal, mv)
    scale = np.abs(np.concatenate([sv, mv], axis=-2)).max(axis=(-2, -1)) + 1.0
    nscale = np.abs(normal).max(axis=(-2, -1)) + 1.0
    side = np.einsum("...ei,...vi->...ve", normal, sv) - offset[..., None, :]               # (B, N, Vs, E)
    degenerate = np.all(normal == 0.0, axis=-1)[..., None, :]
    inside = np.all((side <= -1e-9 * (scale * nscale)[..., None, None]) | degenerate, axis=(-2, -1))
    inside &= ~np.all(degenerate, axis=(-2, -1))       # a polygon of one point holds nothing else
    V = mv.shape[-2]
    where = np.nonzero(~inside)
    if where[0].size == 0:
        return mv.copy(), V
    pts = np.concatenate([sv[where], mv[where]], axis=-2)          # (M, Vs + V, 2)
    hulls, counts = convex_hulls(pts)
    centre = pts.mean(axis=-2, keepdims=True)
    hulls = centre + (hulls - centre) * (1.0 + 1e-9)
    vmax = max(V, int(counts.max()))
    # pad each hull by repeating its last vertex (never separates)
    out_v = _pad(mv, vmax).copy()
    out_v[where] = hulls[:, :vmax]           # rows past a hull's count repeat its last vertex
    return out_v, vmax


def convex_hulls(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex hulls of a batch of planar point sets ``(M, K, 2)``: vertices ``(M, K, 2)`` counter-clockwise
    from the leftmost (then lowest) point, the first ``counts[m]`` rows of each (the rest repeat the last),
    and ``counts`` ``(M,)``.

    Andrew's monotone chain on all sets at once (one pass over the points sorted by x, then y, for the
    lower chain and one back for the upper; a point that does not make a strict left turn is dropped, so
    repeated and collinear points are not vertices).  The vertex sets are Qhull's
    (``scipy.spatial.ConvexHull``; ``tests/test_graded.py`` compares them); a set whose hull has fewer than
    three vertices (all points on a line) goes to Qhull, which refuses it as before.
    """
    pts = np.asarray(points, dtype=float)
    M, K, _ = pts.shape
    order = np.lexsort((pts[..., 1], pts[..., 0]), axis=-1)
    p = np.take_along_axis(pts, order[..., None], axis=1)
    base = np.arange(M) * K

    def chain(px, py):
        sx, sy = np.empty(M * K), np.empty(M * K)
        size = np.zeros(M, dtype=np.intp)
        for i in range(K):
            qx, qy = px[:, i], py[:, i]
            while True:                       # pop while the last two and q make no strict left turn
                can = size >= 2
                if not can.any():
                    break
                ia = base + np.maximum(size - 2, 0)
                ax, ay, bx, by = sx[ia], sy[ia], sx[ia + 1], sy[ia + 1]
                pop = can & ((bx - ax) * (qy - ay) - (by - ay) * (qx - ax) <= 0)
                if not pop.any():
                    break
                size -= pop
            sx[base + size], sy[base + size] = qx, qy
            size += 1
        return sx.reshape(M, K), sy.reshape(M, K), size

    lx, ly, nl = chain(p[..., 0], p[..., 1])
    ux, uy, nu = chain(p[:, ::-1, 0], p[:, ::-1, 1])
    # the lower chain without its last point, then the upper chain without its last point
    counts = nl + nu - 2
    k = np.minimum(np.arange(K)[None, :], np.maximum(counts, 1)[:, None] - 1)
    lower = k < nl[:, None] - 1
    li = np.minimum(k, nl[:, None] - 1)
    ui = np.clip(k - (nl[:, None] - 1), 0, K - 1)
    out = np.stack([np.where(lower, np.take_along_axis(lx, li, axis=1), np.take_along_axis(ux, ui, axis=1)),
                    np.where(lower, np.take_along_axis(ly, li, axis=1), np.take_along_axis(uy, ui, axis=1))], axis=-1)
    if np.any(counts < 3):
        from scipy.spatial import ConvexHull
        for m in np.nonzero(counts < 3)[0]:
            v = ConvexHull(pts[m]).vertices             # raises on a degenerate set, as the per-set path did
            counts[m] = len(v)
            out[m, :len(v)] = pts[m, v]
            out[m, len(v):] = pts[m, v[-1]]
    return out, counts


def precompute(spec: TableSpec, workers: int = 1, scheduler: str | None = None, progress: bool | None = None,
               client=None) -> ReachTable:
    """Compute the reach table of ``spec``.

    Parameters
    ----------
    spec : TableSpec
    workers : int
        Local worker processes (1 = in this process).  Ignored with a scheduler.
    scheduler : str, optional
        Address of a running Dask distributed scheduler (``tcp://host:port``);
        chunks are submitted there.
    progress : bool, optional
        Show a tqdm progress bar (default: only when stderr is a terminal).
    client : dask.distributed.Client, optional
        An existing client (used instead of ``scheduler``).

    Returns
    -------
    ReachTable
    """
    from tqdm import tqdm
    if workers < 1:
        raise ValueError("workers must be >= 1")
    chunks = _chunks(spec)
    spec_json = spec.to_json()
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=len(chunks), desc="reach table", unit="chunk", disable=not show, file=sys.stderr)
    results: list[dict | None] = [None] * len(chunks)
    try:
        if client is not None or scheduler is not None:
            results = _run_dask(spec_json, chunks, scheduler, client, bar)
        elif workers == 1:
            for i, (a, b) in enumerate(chunks):
                results[i] = compute_chunk(spec_json, a, b)
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = [pool.submit(compute_chunk, spec_json, a, b) for a, b in chunks]
                for i, f in enumerate(futures):
                    results[i] = f.result()
                    bar.update()
    finally:
        bar.close()
    return _assemble(spec, results)


def _run_dask(spec_json, chunks, scheduler, client, bar):
    from dask.distributed import Client, as_completed
    own = client is None
    client = client or Client(scheduler)
    try:
        futures = [client.submit(compute_chunk, spec_json, a, b, pure=False) for a, b in chunks]
        index = {f.key: i for i, f in enumerate(futures)}
        results = [None] * len(chunks)
        for future in as_completed(futures):
            results[index[future.key]] = future.result()
            bar.update()
        return results
    finally:
        if own:
            client.close()


def _assemble(spec: TableSpec, results: list[dict]) -> ReachTable:
    vmax = max(r["vertices"].shape[-2] for r in results)
    parts = []
    for r in results:
        v = r["vertices"]
        if v.shape[-2] < vmax:  # pad by repeating the last vertex (never separates)
            pad = np.repeat(v[..., -1:, :], vmax - v.shape[-2], axis=-2)
            v = np.concatenate([v, pad], axis=-2)
        parts.append(v)
    cat = {name: np.concatenate([r[name] for r in results], axis=0)
           for name in ("hull_low", "hull_high", "input_low", "input_high")}
    return ReachTable(spec, np.ascontiguousarray(np.concatenate(parts, axis=0)), grid_points=spec.input_grid().points,
                      speed_edges=spec.speed_edges(), **cat)

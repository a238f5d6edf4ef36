"""Support-function polygons of planar Taylor models, with a sound vertex list.

For ``D`` evenly spaced directions ``d_i`` (angles ``2 pi i / D``, the axes
exactly), :func:`tm_support` bounds ``max d_i . (x, y)`` over the symbol box by
forming the scalar Taylor model ``d_i . (x, y)`` (exact linear combination of the
coefficients, remainders ``|d_i0| r_x + |d_i1| r_y``, rounding charged).  The set
lies in every half-plane ``d_i . p <= h_i`` and in the (sound) position box.

:func:`halfplane_polygon` turns those half-planes into a vertex list.  The
construction (tightening the ``h_i`` towards the support function of
the intersection, dropping edges shorter than ``tau``, intersecting consecutive kept
lines after shifting every line outward by ``mu``) is ordinary floating point;
soundness comes from a final check of every output edge, as
:func:`~premonitor.reachability.zonotope.points_in_polygons` forms it
(``e = w_{t+1} - w_t``, normal ``n = (e_1, -e_0)``), against the sound
half-plane of the line it was built on:

``n . p = lam d_j . p + r . p <= lam h_j + r . w_t + |r|_1 D_t`` for ``p`` in
the box, with ``lam = n . d_j > 0``, ``r = n - lam d_j`` (float error bounded)
and ``D_t >= max_{p in box} |p - w_t|_inf``; so ``n . p <= n . w_t`` holds when
``d_j . w_t - h_j >= |r|_1 D_t / lam`` (evaluated with its rounding charged).
Sets that fail the check, have fewer than 3 kept edges, or a gap of more than
165 degrees between consecutive kept normals are reported as not ``ok``; the
caller falls back to another sound polygon for them.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from premonitor.reachability.taylor import U, TaylorModelArray, pad_up


@lru_cache(maxsize=None)
def directions(D: int) -> np.ndarray:
    """``(D, 2)`` unit directions at angles ``2 pi i / D`` (axes exact; ``D % 4 == 0``)."""
    if D % 4 or D < 8:
        raise ValueError("D must be a multiple of 4 and >= 8")
    ang = 2 * np.pi * np.arange(D) / D
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    q = D // 4
    d[::q] = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    d.setflags(write=False)
    return d


@lru_cache(maxsize=None)
def _tightening(D: int):
    """Index pairs ``(j, k)`` and weights with ``d_i = a d_j + b d_k``, ``a, b > 0``.

    Pairs spanning at most ``D // 3`` steps (120 degrees): the ``h`` of Taylor
    models are support functions of convex sets (sums of ``|g . d|`` terms), so
    lines become redundant only through the box clip at the axes, whose corners
    span 90 degrees.  Where a longer run of redundant lines is missed, the polygon
    of the kept lines fails the convexity/edge check and the caller's fallback is
    used.
    """
    delta = 2 * np.pi / D
    J, K, A, Bw = [], [], [], []
    span = min(D // 3, D // 2 - 1)
    for i in range(D):
        for a in range(1, span):
            for b in range(1, span + 1 - a):
                J.append((i - a) % D)
                K.append((i + b) % D)
                s = np.sin((a + b) * delta)
                A.append(np.sin(b * delta) / s)
                Bw.append(np.sin(a * delta) / s)
    n = len(J) // D
    shape = (D, n)
    return (np.array(J).reshape(shape), np.array(K).reshape(shape), np.array(A).reshape(shape),
            np.array(Bw).reshape(shape))


def tm_support(x: TaylorModelArray, y: TaylorModelArray, D: int) -> np.ndarray:
    """Rigorous upper bounds ``h (B, D)`` of ``d_i . (x, y)`` over the symbol box.

    ``g = a c_x + b c_y`` per monomial (linear symbols included); the bound is
    ``g_0 + sum_even max(g, 0) + sum_other |g| + |a| r_x + |b| r_y`` (even
    monomials range over ``[0, 1]``).  Rounding: each ``g`` errs by ``<= 2u (|a c_x|
    + |b c_y|)``, charged as ``4u (|a| |c_x|_1 + |b| |c_y|_1)``; the sums of
    non-negative terms by ``pad_up``; the final addition by ``2u (|g_0| + R)``.
    Opposite directions share ``|g|``.
    """
    st = x.struct
    L = max(x.lin.shape[1], y.lin.shape[1])
    x, y = x.lifted(st, L), y.lifted(st, L)
    dirs = directions(D)
    half = dirs[: D // 2]  # the others are their negatives
    a, b = half[:, 0], half[:, 1]
    cx = np.concatenate([x.coef, x.lin], axis=1)
    cy = np.concatenate([y.coef, y.lin], axis=1)
    M = st.M
    even = np.zeros(cx.shape[1], dtype=bool)
    even[:M] = st.even
    other = ~even
    other[0] = False
    g = cx[:, None, :] * a[None, :, None]  # (B, D/2, M + L)
    g += cy[:, None, :] * b[None, :, None]  # one rounding per product and one for the sum
    g0 = g[:, :, 0].copy()
    np.abs(g, out=g)
    masks = np.stack([even, other], axis=1).astype(float)
    sums = g @ masks  # (B, D/2, 2): sum_even |g|, sum_other |g|
    ev_abs, oth_abs = sums[..., 0], sums[..., 1]
    ev_sum = a[None] * cx[:, even].sum(axis=1)[:, None] + b[None] * cy[:, even].sum(axis=1)[:, None]
    # sum_even max(g, 0) = (sum g + sum |g|) / 2 for +d, (sum |g| - sum g) / 2 for -d; the linear
    # sum ev_sum is recomputed differently from g, so charge its rounding too (in err below).
    pos_ev = np.maximum(0.5 * (ev_abs + ev_sum), 0.0)
    neg_ev = np.maximum(0.5 * (ev_abs - ev_sum), 0.0)
    ax, ay = np.abs(cx).sum(axis=1), np.abs(cy).sum(axis=1)
    err = (4 + cx.shape[1]) * U * (np.abs(a)[None] * ax[:, None] + np.abs(b)[None] * ay[:, None])
    rem = np.abs(a)[None] * x.rem[:, None] + np.abs(b)[None] * y.rem[:, None]
    R_pos = pad_up(oth_abs + pos_ev + rem + err)
    R_neg = pad_up(oth_abs + neg_ev + rem + err)
    h_pos = g0 + pad_up(R_pos + 2 * U * (np.abs(g0) + R_pos))
    h_neg = -g0 + pad_up(R_neg + 2 * U * (np.abs(g0) + R_neg))
    return np.concatenate([h_pos, h_neg], axis=1)


def _local_frame(h: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray):
    """The common start of :func:`halfplane_polygon` and :func:`reduced_halfplane_polygon`.

    Returns ``(dirs, h, ok, lo, hi, c, sigma)``: the ``D`` directions; ``h`` capped by the box in the four
    axis directions (a copy, 0 where not ``ok``); ``ok`` where every bound is finite; the box (a unit box where
    not ``ok``), its centre ``c``; and the box's scale ``sigma``, of which the outward shift and the edge
    tolerance are fixed fractions.
    """
    D = h.shape[1]
    dirs = directions(D)
    q = D // 4
    h = h.copy()
    h[:, 0] = np.minimum(h[:, 0], box_hi[:, 0])
    h[:, q] = np.minimum(h[:, q], box_hi[:, 1])
    h[:, 2 * q] = np.minimum(h[:, 2 * q], -box_lo[:, 0])
    h[:, 3 * q] = np.minimum(h[:, 3 * q], -box_lo[:, 1])
    ok = np.all(np.isfinite(h), axis=1) & np.all(np.isfinite(box_lo), axis=1) & np.all(np.isfinite(box_hi), axis=1)
    h = np.where(ok[:, None], h, 0.0)
    lo = np.where(ok[:, None], box_lo, -1.0)
    hi = np.where(ok[:, None], box_hi, 1.0)
    c = 0.5 * (lo + hi)
    sigma = np.abs(c).sum(axis=1) + (hi - lo).sum(axis=1) + 1.0
    return dirs, h, ok, lo, hi, c, sigma


def halfplane_polygon(h: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray, V: int):
    """Convex CCW polygon containing ``{p in box: d_i . p <= h_i for all i}``.

    Parameters
    ----------
    h : ndarray (B, D)
        Sound upper bounds of ``d_i . p`` over the set (:func:`directions`).
    box_lo, box_hi : ndarray (B, 2)
        A sound box of the set.
    V : int
        Output vertices (``>= D`` not needed: at most ``min(D, V)`` are used; the
        rest repeat the last vertex).

    Returns
    -------
    verts : ndarray (B, V, 2)
    ok : ndarray (B,) of bool
        Where ``False`` the vertices are meaningless (replace them).
    """
    B, D = h.shape
    if V < D:
        raise ValueError("V must be >= D")
    dirs, h, ok, lo, hi, c, sigma = _local_frame(h, box_lo, box_hi)
    mu = 1e-8 * sigma
    tau = 1e-6 * sigma
    # ---- construction (plain floating point; checked below)
    hl = h - c @ dirs.T + mu[:, None]  # local coordinates, every line shifted outward by mu
    J, K, A, Bw = _tightening(D)
    ht = np.minimum(hl, (A * hl[:, J] + Bw * hl[:, K]).min(axis=2))
    delta = 2 * np.pi / D
    ell = (np.roll(ht, 1, axis=1) + np.roll(ht, -1, axis=1) - 2 * np.cos(delta) * ht) / np.sin(delta)
    kept = ell >= tau[:, None]
    # next kept index (cyclic) after each i
    ar = np.arange(2 * D)
    kept2 = np.concatenate([kept, kept], axis=1)
    cand = np.where(kept2, ar[None], 4 * D)
    nxt = np.minimum.accumulate(cand[:, ::-1], axis=1)[:, ::-1]  # smallest kept index >= t
    nxt = np.concatenate([nxt[:, 1:], np.full((B, 1), 4 * D)], axis=1)[:, :D]  # > i
    gap = nxt - np.arange(D)[None]
    n_kept = kept.sum(axis=1)
    ok &= n_kept >= 3
    ok &= np.all(np.where(kept, gap, 0) <= (11 * D) // 24, axis=1)
    nk = np.where(kept, nxt % D, (np.arange(D)[None] + 1) % D)
    dj = np.broadcast_to(dirs[None], (B, D, 2))
    dk = dirs[nk]
    hj = hl
    hk = np.take_along_axis(hl, nk, axis=1)
    det = dj[..., 0] * dk[..., 1] - dj[..., 1] * dk[..., 0]
    det = np.where(kept & (det > 0), det, 1.0)
    vx = (hj * dk[..., 1] - hk * dj[..., 1]) / det
    vy = (dj[..., 0] * hk - dk[..., 0] * hj) / det
    w = np.stack([vx, vy], axis=2) + c[:, None, :]  # vertex of line i and the next kept line
    # compact: kept vertices first (in angular order), then copies of the last one
    order = np.argsort(~kept, axis=1, kind="stable")
    w = np.take_along_axis(w, order[..., None], axis=1)
    line_of_start = np.take_along_axis(nk, order, axis=1)  # edge from vertex t lies on line nk
    nkk = np.maximum(n_kept, 1)
    idx = np.arange(D)[None]
    last = np.take_along_axis(w, (nkk - 1)[:, None, None].repeat(2, axis=2), axis=1)
    w = np.where((idx >= nkk[:, None])[..., None], last, w)
    if V > D:
        w = np.concatenate([w, np.repeat(last, V - D, axis=1)], axis=1)
    w = np.where(ok[:, None, None], w, 0.0)
    ok &= check_edges(w, line_of_start, nkk, h, lo, hi, 0.5 * tau)
    return w, ok


def check_edges(w: np.ndarray, line_of_start: np.ndarray, n_kept: np.ndarray, h: np.ndarray, lo: np.ndarray,
                hi: np.ndarray, min_length: np.ndarray) -> np.ndarray:
    """Whether every edge half-plane of the polygons ``w`` contains the sound half-plane set.

    ``w (B, V, 2)``: ``n_kept`` distinct vertices, then copies of the last; the edge
    from vertex ``t < n_kept`` (the closing edge for ``t = n_kept - 1``) was built on
    line ``line_of_start[:, t]`` of :func:`directions`; ``h (B, D)`` sound bounds and
    ``[lo, hi] (B, 2)`` a sound box of the set.  Also checks convexity (every turn
    ``>= 0``), finiteness and that real edges are at least ``min_length`` (L1) long.
    See the module docstring for the edge inequality.
    """
    B, V, _ = w.shape
    D = h.shape[1]
    dirs = directions(D)
    e = np.roll(w, -1, axis=1) - w
    n = np.stack([e[..., 1], -e[..., 0]], axis=2)
    zero = np.all(e == 0, axis=2)
    line = np.zeros((B, V), dtype=np.int64)
    line[:, :D] = line_of_start[:, :D]
    close = np.take_along_axis(line_of_start, (n_kept - 1)[:, None], axis=1)
    tV = np.arange(V)[None]
    line = np.where(tV == V - 1, close, line)
    line = np.where((tV >= n_kept[:, None] - 1) & (tV < V - 1), 0, line)
    # the padding copies must be exact copies (zero edges) and the real edges non-zero
    real = tV < n_kept[:, None] - 1
    real |= tV == V - 1
    ok = np.all(zero | real, axis=1) & np.all(~zero | ~real, axis=1)
    dl = dirs[line]  # (B, V, 2)
    hs = np.take_along_axis(h, line, axis=1)
    lam = (n * dl).sum(axis=2)
    r = n - lam[..., None] * dl
    r1 = np.abs(r).sum(axis=2)
    r1 = pad_up(r1 + 4 * U * (np.abs(lam) * np.abs(dl).sum(axis=2) + r1 + np.abs(n).sum(axis=2)))
    Dt = np.maximum.reduce([np.abs(hi[:, None, 0] - w[..., 0]), np.abs(w[..., 0] - lo[:, None, 0]),
                            np.abs(hi[:, None, 1] - w[..., 1]), np.abs(w[..., 1] - lo[:, None, 1])])
    Dt = pad_up(Dt * (1 + 4 * U))
    s = (dl * w).sum(axis=2)
    s_err = 2 * U * (np.abs(dl) * np.abs(w)).sum(axis=2)
    lam_pos = lam > 0
    with np.errstate(all="ignore"):
        need = np.where(lam_pos, r1 * Dt / np.where(lam_pos, lam, 1.0), np.inf) * (1 + 8 * U)
        margin = s - hs - need - s_err
        tol = 8 * U * (np.abs(s) + np.abs(hs) + need + s_err) + 1e-300
        edge_ok = zero | (lam_pos & (margin > tol))
    ok &= np.all(edge_ok, axis=1)
    en = np.roll(e, -1, axis=1)
    turn = e[..., 0] * en[..., 1] - e[..., 1] * en[..., 0]
    length = np.abs(e).sum(axis=2)
    ok &= np.all(turn >= 0, axis=1) & (np.where(zero, np.inf, length).min(axis=1) >= min_length)
    ok &= np.all(np.isfinite(w), axis=(1, 2)) & (n_kept >= 3)
    return ok


@lru_cache(maxsize=None)
def _gap_trig(D: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(g delta, sin(g delta), cos(g delta))`` for ``g = 0 .. D - 1``, ``delta = 2 pi / D`` (read-only)."""
    ang = np.arange(D) * (2 * np.pi / D)
    out = (ang, np.sin(ang), np.cos(ang))
    for a in out:
        a.setflags(write=False)
    return out


def _removal(hl: np.ndarray, rows: np.ndarray, i: np.ndarray, j: np.ndarray, k: np.ndarray, D: int,
             max_gap: int, tau: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Cost of dropping line ``i`` between its kept neighbours ``j`` (before) and ``k`` (after).

    ``ell``, the length of line ``i``'s edge, from the two corner formulas; a line with ``ell < tau``
    (``ell < 0``: redundant, the corner of ``j`` and ``k`` lies inside its half-plane; ``tau > 0``: an edge
    too short to keep) costs ``ell / scale - 1e6`` (dropped first, most redundant first).  Otherwise the area
    added by dropping it, the triangle
    ``ell^2 sin a sin b / (2 sin(a + b))`` (``a``, ``b`` the angles to the neighbours).  ``inf``
    where the neighbours would be more than ``max_gap`` steps apart.
    """
    ang, sin_t, cos_t = _gap_trig(D)        # the angles g * 2 pi / D, their sines and cosines (bit for bit)
    ga = (i - j) % D
    gb = (k - i) % D
    a, b = ang[ga], ang[gb]
    sa, sb = sin_t[ga], sin_t[gb]
    gap = (k - j) % D
    gap = np.where(gap == 0, D, gap)
    hi, hj, hk = hl[rows, i], hl[rows, j], hl[rows, k]
    with np.errstate(all="ignore"):
        ell = (hj - hi * cos_t[ga]) / sa + (hk - hi * cos_t[gb]) / sb
        area = ell * ell * sa * sb / (2 * np.sin(a + b))
    cost = np.where(ell < tau[rows] if np.ndim(tau) else ell < tau, ell / scale[rows] - 1e6,
                    area / (scale[rows] * scale[rows]))
    return np.where(gap <= max_gap, cost, np.inf)


def reduced_halfplane_polygon(h: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray, V: int):
    """Convex CCW polygon with at most ``V`` vertices containing ``{p in box: d_i . p <= h_i}``.

    ``h (B, D)`` on :func:`directions` ``(D)``, ``D`` larger than ``V``: each set keeps its own
    ``<= V`` of the ``D`` lines.  Greedy, per set: redundant lines are dropped first, then, while more
    than ``V`` remain, the line whose dropping adds the least area (the triangle its edge cuts off the
    corner of its neighbours).  Dropping a half-plane only enlarges the polygon, so every kept line is
    still a sound bound; the vertices are the corners of consecutive kept lines (shifted out by ``mu``
    as in :func:`halfplane_polygon`), and the same final edge check (:func:`check_edges`) decides
    soundness.  A set on a thin curved band keeps its lines where the boundary turns fast (the ends)
    and few along its flat sides, where uniform directions would waste them.

    Returns ``(verts (B, V, 2), ok (B,))`` as :func:`halfplane_polygon`.
    """
    B, D = h.shape
    dirs, h, ok, lo, hi, c, sigma = _local_frame(h, box_lo, box_hi)
    mu = 1e-8 * sigma
    tau = 1e-6 * sigma
    hl = h - c @ dirs.T + mu[:, None]
    max_gap = (11 * D) // 24
    ar = np.arange(D)
    prv = np.broadcast_to((ar - 1) % D, (B, D)).copy()
    nxt = np.broadcast_to((ar + 1) % D, (B, D)).copy()
    kept = np.ones((B, D), dtype=bool)
    n_kept = np.full(B, D)
    allr = np.repeat(np.arange(B), D)
    # phase 1: redundant lines (ell < 0), then the cheapest while more than V; phase 2: edges shorter than tau
    cost = None
    for thr, limit in ((0.0, V), (tau, D)):
        if cost is None:
            cost = _removal(hl, allr, np.tile(ar, B), prv.ravel(), nxt.ravel(), D, max_gap, thr, sigma).reshape(B, D)
        else:
            r_k, i_k = np.nonzero(kept)
            cost = np.full((B, D), np.inf)
            cost[r_k, i_k] = _removal(hl, r_k, i_k, prv[r_k, i_k], nxt[r_k, i_k], D, max_gap, thr, sigma)
        active = np.flatnonzero(ok)
        for _ in range(D - 3):
            if active.size == 0:
                break
            # the same rows' argmin either way; without the gather while most sets are still active
            i = np.argmin(cost, axis=1)[active] if 2 * active.size > B else np.argmin(cost[active], axis=1)
            cmin = cost[active, i]
            need = np.isfinite(cmin) & ((n_kept[active] > limit) | (cmin < 0)) & (n_kept[active] > 3)
            active, i = active[need], i[need]
            if active.size == 0:
                break
            j, k = prv[active, i], nxt[active, i]
            nxt[active, j] = k
            prv[active, k] = j
            kept[active, i] = False
            cost[active, i] = np.inf
            n_kept[active] -= 1
            # both neighbours' new costs in one call (elementwise: the same values as two calls)
            both = _removal(hl, np.concatenate([active, active]), np.concatenate([j, k]),
                            np.concatenate([prv[active, j], j]), np.concatenate([k, nxt[active, k]]), D, max_gap,
                            thr, sigma)
            cost[active, j] = both[:active.size]
            cost[active, k] = both[active.size:]
    # every kept line must have a real edge, and at most V of them
    red = np.where(kept, cost, np.inf)
    ok &= (n_kept <= V) & (n_kept >= 3) & ~np.any(red < 0, axis=1)
    nk = nxt
    dj = np.broadcast_to(dirs[None], (B, D, 2))
    dk = dirs[nk]
    hk = np.take_along_axis(hl, nk, axis=1)
    det = dj[..., 0] * dk[..., 1] - dj[..., 1] * dk[..., 0]
    det = np.where(kept & (det > 0), det, 1.0)
    vx = (hl * dk[..., 1] - hk * dj[..., 1]) / det
    vy = (dj[..., 0] * hk - dk[..., 0] * hl) / det
    w = np.stack([vx, vy], axis=2) + c[:, None, :]
    order = np.argsort(~kept, axis=1, kind="stable")[:, :V]
    w = np.take_along_axis(w, order[..., None], axis=1)
    line_of_start = np.take_along_axis(nk, order, axis=1)
    nkk = np.clip(n_kept, 1, V)
    last = np.take_along_axis(w, (nkk - 1)[:, None, None].repeat(2, axis=2), axis=1)
    w = np.where((np.arange(V)[None] >= nkk[:, None])[..., None], last, w)
    w = np.where(ok[:, None, None], w, 0.0)
    ok &= check_edges(w, line_of_start, nkk, h, lo, hi, 0.5 * tau)
    return w, ok

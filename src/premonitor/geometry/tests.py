"""Vectorised containment and intersection tests for convex polygons.

Polygons are vertex arrays ``[..., V, 2]`` in counter-clockwise order; shorter
polygons are padded by repeating a vertex (a zero-length edge never separates,
so padding cannot turn "meets" into "separate").

Ties: a separation is accepted only if the gap exceeds a tolerance of
``64 * eps * scale`` where ``scale`` is the largest coordinate magnitude involved,
which covers the rounding of the projections (a few operations, each within
half an ULP).  This makes both tests conservative: boundary contacts and
rounding-level gaps count as meeting.
"""

from __future__ import annotations

import numpy as np

_TIE = 64.0 * np.finfo(float).eps


def _edge_normals(vertices: np.ndarray) -> np.ndarray:
    """Outward (for CCW order) edge normals ``[..., V, 2]`` (not normalised)."""
    edges = np.roll(vertices, -1, axis=-2) - vertices
    return np.stack([edges[..., 1], -edges[..., 0]], axis=-1)


def points_in_convex_polygons(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Whether each point lies in each convex polygon (closed, tie-inclusive).

    Parameters
    ----------
    points : numpy.ndarray
        Points ``[P..., 2]``.
    vertices : numpy.ndarray
        Polygons ``[O, V, 2]`` in counter-clockwise order.

    Returns
    -------
    numpy.ndarray of bool
        ``[P..., O]``: True where the point is inside or on the boundary.

    Notes
    -----
    Per polygon, a bounding-box prefilter (widened by the tie tolerance) picks
    the candidate points; only those are tested against every edge's half
    plane, so the cost is one pass over the points per polygon.
    """
    points = np.asarray(points, dtype=float)
    vertices = np.asarray(vertices, dtype=float)
    flat = points.reshape(-1, 2)
    px, py = np.ascontiguousarray(flat[:, 0]), np.ascontiguousarray(flat[:, 1])
    out = np.zeros((flat.shape[0], vertices.shape[0]), dtype=bool)
    normals = _edge_normals(vertices)                           # (O, V, 2)
    offsets = np.einsum("ovk,ovk->ov", normals, vertices)       # (O, V)
    for o in range(vertices.shape[0]):
        v = vertices[o]
        scale = np.max(np.abs(v)) + 1.0
        pad = _TIE * 4.0 * scale
        lo, hi = v.min(axis=0) - pad, v.max(axis=0) + pad
        candidates = np.flatnonzero((px >= lo[0]) & (px <= hi[0]) & (py >= lo[1]) & (py <= hi[1]))
        if candidates.size == 0:
            continue
        cx, cy = px[candidates], py[candidates]
        nscale = np.max(np.abs(normals[o])) + 1.0
        tol = _TIE * 4.0 * nscale * (scale + np.maximum(np.abs(cx), np.abs(cy)))
        inside = np.ones(candidates.size, dtype=bool)
        for (nx, ny), c in zip(normals[o], offsets[o]):
            inside &= cx * nx + cy * ny <= c + tol
        out[candidates, o] = inside
    return out.reshape(points.shape[:-1] + (vertices.shape[0],))


def convex_polygons_intersect(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether convex polygons ``a`` and ``b`` meet (separating-axis test).

    Parameters
    ----------
    a : numpy.ndarray
        Polygons ``[..., Va, 2]`` (counter-clockwise or clockwise; only edge
        directions are used).
    b : numpy.ndarray
        Polygons ``[..., Vb, 2]``; the leading axes of ``a`` and ``b`` broadcast.

    Returns
    -------
    numpy.ndarray of bool
        True where the closed polygons meet, or are separated by no more than
        the rounding tolerance (conservative at ties).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    lead = np.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    axes = np.concatenate([np.broadcast_to(_edge_normals(a), lead + a.shape[-2:]),
                           np.broadcast_to(_edge_normals(b), lead + b.shape[-2:])], axis=-2)  # (..., A, 2)
    pa = np.einsum("...ak,...vk->...av", axes, a)                            # (..., A, Va)
    pb = np.einsum("...ak,...vk->...av", axes, b)
    scale = (np.maximum(np.max(np.abs(a), axis=(-2, -1)), np.max(np.abs(b), axis=(-2, -1))) + 1.0)
    scale = scale[..., None] * (np.max(np.abs(axes), axis=-1) + 1.0)          # (..., A)
    tol = _TIE * scale * 4.0
    separated = (pa.max(axis=-1) < pb.min(axis=-1) - tol) | (pb.max(axis=-1) < pa.min(axis=-1) - tol)
    return ~np.any(separated, axis=-1)


def edge_half_planes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward edge normals ``[..., V, 2]`` and offsets ``[..., V]`` (``n_i . v_i``) of CCW polygons."""
    vertices = np.asarray(vertices, dtype=float)
    normals = _edge_normals(vertices)
    return normals, np.einsum("...vk,...vk->...v", normals, vertices)


def polygon_scales(vertices: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per polygon ``max |coordinate| + 1`` and ``max |normal component| + 1`` (tie-tolerance scales)."""
    return np.max(np.abs(vertices), axis=(-2, -1)) + 1.0, np.max(np.abs(normals), axis=(-2, -1)) + 1.0


def tie_tolerance(scale_a, nscale_a, scale_b, nscale_b):
    """Tolerance of a half-plane test between two polygons: ``256 eps x coordinate scale x normal scale``.

    It bounds the rounding of a projection ``n . w`` and of an offset ``n . v``
    (a few operations each), of the rotation that moved an obstacle into the
    body frame (a few ULP of its coordinates) and of the edge normals
    themselves, with a wide margin.
    """
    return _TIE * 4.0 * np.maximum(scale_a, scale_b) * np.maximum(nscale_a, nscale_b)


def meet_by_half_planes(a_vertices: np.ndarray, a_normals: np.ndarray, a_offsets: np.ndarray,
                        b_vertices: np.ndarray, b_normals: np.ndarray, b_offsets: np.ndarray) -> np.ndarray:
    """Pairwise test of CCW convex polygons with precomputed half planes.

    Two disjoint convex polygons always have a separating line through an edge
    of one of them, with the other polygon strictly outside that edge; so the
    pair meets unless, for some edge of either polygon, every vertex of the
    other lies beyond it by more than :func:`tie_tolerance`.  All arguments
    share their leading axes (one row per pair); see :func:`edge_half_planes`.

    Returns
    -------
    numpy.ndarray of bool
        True where the polygons meet (conservative at ties).
    """
    sa, na = polygon_scales(a_vertices, a_normals)
    sb, nb = polygon_scales(b_vertices, b_normals)
    tol = tie_tolerance(sa, na, sb, nb)[..., None]
    proj_b = np.einsum("...vk,...wk->...vw", a_normals, b_vertices).min(axis=-1)
    beyond_a = np.any(proj_b > a_offsets + tol, axis=-1)
    proj_a = np.einsum("...wk,...vk->...wv", b_normals, a_vertices).min(axis=-1)
    beyond_b = np.any(proj_a > b_offsets + tol, axis=-1)
    return ~(beyond_a | beyond_b)

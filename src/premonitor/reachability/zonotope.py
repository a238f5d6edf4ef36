"""Planar zonotopes: sound generator reduction, vertices, point containment.

All functions are batched over a leading axis ``B``.
"""

from __future__ import annotations

import numpy as np

from premonitor import libm
from premonitor.reachability.taylor import pad_up


def reduce_generators(gens: np.ndarray, box: np.ndarray, keep: int) -> tuple[np.ndarray, np.ndarray]:
    """Keep the ``keep`` longest generators, box the rest (Girard's reduction).

    Parameters
    ----------
    gens : ndarray (B, G, 2)
        Generators.
    box : ndarray (B, 2)
        Half widths of an axis-aligned box already in the sum (``>= 0``).
    keep : int
        Number of generators kept.

    Returns
    -------
    gens : ndarray (B, keep, 2)
    box : ndarray (B, 2)
        The box plus the absolute sums of the dropped generators, rounded up.
        Sound: ``sum g_j e_j`` over dropped ``j`` lies in that box.
    """
    B, G, _ = gens.shape
    if G <= keep:
        pad = np.zeros((B, keep - G, 2))
        return np.concatenate([gens, pad], axis=1), box
    norm = np.abs(gens).sum(axis=2)
    order = np.argsort(-norm, axis=1, kind="stable")
    kept = np.take_along_axis(gens, order[:, :keep, None], axis=1)
    dropped = np.take_along_axis(gens, order[:, keep:, None], axis=1)
    return kept, pad_up(box + np.abs(dropped).sum(axis=1))


def zonotope_vertices(centre: np.ndarray, gens: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Counter-clockwise vertices of ``centre + sum g_j [-1,1] + box``, padded outward.

    Parameters
    ----------
    centre : ndarray (B, 2)
    gens : ndarray (B, G, 2)
    box : ndarray (B, 2)
        Axis half widths.

    Returns
    -------
    ndarray (B, 2 (G + 2), 2)
        Convex polygon, counter-clockwise; repeated vertices (zero or parallel
        generators) are moved to the end as copies of the last distinct vertex.
        With ``sigma = |c| + sum |g| + |box| + 1``: generators shorter than
        ``1e-6 sigma`` (L1) are moved into the box, each box half width is raised
        to at least ``1e-6 sigma`` and then enlarged by ``1e-7 sigma``.  So every
        edge is longer than ``2e-6 sigma`` while the vertex sums err by about
        ``1e-14 sigma``: edge directions err by under ``1e-8`` rad and the
        half-plane of every edge (what convex-polygon tests use) still contains
        the exact zonotope.
    """
    B = centre.shape[0]
    scale = np.abs(centre).sum(axis=1) + np.abs(gens).sum(axis=(1, 2)) + np.abs(box).sum(axis=1) + 1.0
    # generators too short to give well-defined edge directions go into the box (sound)
    tau = 1e-6 * scale[:, None]
    tiny = np.abs(gens).sum(axis=2) < tau
    box = box + np.where(tiny[..., None], np.abs(gens), 0.0).sum(axis=1)
    gens = np.where(tiny[..., None], 0.0, gens)
    box = np.maximum(pad_up(box), tau) + 1e-7 * scale[:, None]
    axis = np.zeros((B, 2, 2))
    axis[:, 0, 0] = box[:, 0]
    axis[:, 1, 1] = box[:, 1]
    g = np.concatenate([gens, axis], axis=1)
    # orient every generator into the upper half plane (angle in [0, pi))
    flip = (g[..., 1] < 0) | ((g[..., 1] == 0) & (g[..., 0] < 0))
    g = np.where(flip[..., None], -g, g)
    ang = libm.arctan2(g[..., 1], g[..., 0])
    order = np.argsort(ang, axis=1, kind="stable")
    g = np.take_along_axis(g, order[..., None], axis=1)
    start = centre - g.sum(axis=1)  # lowest vertex (then steps turn counter-clockwise)
    steps = np.concatenate([2 * g, -2 * g], axis=1)
    verts = start[:, None, :] + np.concatenate([np.zeros((B, 1, 2)), np.cumsum(steps, axis=1)[:, :-1]], axis=1)
    # push repeated vertices to the end
    diff = np.abs(np.diff(verts, axis=1, append=verts[:, :1])).sum(axis=2)
    keep = diff > 0
    keep[:, 0] = True
    order = np.argsort(~keep, axis=1, kind="stable")
    verts = np.take_along_axis(verts, order[..., None], axis=1)
    n_keep = keep.sum(axis=1)
    idx = np.arange(verts.shape[1])[None, :]
    last = np.take_along_axis(verts, (n_keep - 1)[:, None, None].repeat(2, axis=2), axis=1)
    verts = np.where((idx >= n_keep[:, None])[..., None], last, verts)
    return verts


def points_in_polygons(vertices: np.ndarray, points: np.ndarray, tol: float = 0.0) -> np.ndarray:
    """Whether each point lies in at least one of the convex polygons.

    Parameters
    ----------
    vertices : ndarray (..., P, V, 2)
        Counter-clockwise convex polygons (repeated vertices allowed).
    points : ndarray (..., Q, 2)
        Points; the leading axes broadcast against those of ``vertices``.
    tol : float
        Slack on the edge test (cross products ``>= -tol * edge length``).

    Returns
    -------
    ndarray (..., Q) of bool
    """
    v = vertices[..., None, :, :, :]  # (..., 1, P, V, 2)
    e = np.roll(vertices, -1, axis=-2) - vertices
    e = e[..., None, :, :, :]
    p = points[..., :, None, None, :]
    cross = e[..., 0] * (p[..., 1] - v[..., 1]) - e[..., 1] * (p[..., 0] - v[..., 0])
    length = np.hypot(e[..., 0], e[..., 1])
    inside = np.all(cross >= -tol * length, axis=-1)
    return np.any(inside, axis=-1)


def polygon_area(vertices: np.ndarray) -> np.ndarray:
    """Shoelace area of polygons ``(..., V, 2)``."""
    x, y = vertices[..., 0], vertices[..., 1]
    return 0.5 * (x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y).sum(axis=-1)

"""Compiled (numba) fleet intersection kernel: vehicles x stored sets x obstacles in one call.

The per-pair test is the single monitor's: this kernel calls the primitives of
:mod:`premonitor.table.kernels` (``body_obstacles``: obstacles moved into each
vehicle's body frame once per obstacle; ``boxes_apart``: the box prefilter
widened by the tie tolerance; ``pair_meets``: the separation certificates)
with the same tolerance expression on the single predictor's own set arrays
(``TablePredictor.set_arrays``), so every (step, grid point, obstacle) verdict is
bit for bit the single monitor's.  What is added is pruning that can only skip
pairs the box prefilter rejects anyway:

1. per vehicle and obstacle, the union box of all sets of the speed cell over
   the steps asked for, widened by the largest tolerance any of those sets
   can have against this obstacle;
2. per step, the union box of the step's sets, widened the same way.

``fl(a + t)`` and ``fl(c * a * b)`` are monotone in their arguments and the
union box contains every set's box, so "apart from the union box by more than
the largest tolerance" implies "every set's own box is apart by more than its
own tolerance", the condition under which the single kernel skips the pair
(this relies on ``boxes_apart`` being a certificate of separation on its own,
which the single kernel's docstring states).  Nothing is pruned by weight: a
grid point's hit counts whatever its weight.

Sums of weights run over grid points in ascending order from 0.0, as
:func:`premonitor.table.kernels.table_bounds` sums them.  One thread
(``parallel=False``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from premonitor.table.kernels import TIE4, body_obstacles, boxes_apart, pair_meets


@njit(cache=True, nogil=True)
def fleet_predict(verts, normals, offsets, bbox, scale, nscale,
                  step_bbox, step_scale, step_nscale, cell_bbox, cell_scale, cell_nscale,
                  k_count, p_count, steps_needed, at_row, h_steps, within,
                  world, vehicles, cells, x0, y0, c, s, weights, prob_at, prob_within, counters):
    """Collision-probability bounds of the listed vehicles (one thread).

    Parameters
    ----------
    verts, normals, offsets, bbox, scale, nscale : numpy.ndarray
        Stored sets per speed cell, rows ``(step, k, piece)``: ``(S, R, V, 2)``,
        ``(S, R, V, 2)``, ``(S, R, V)``, ``(S, R, 4)``, ``(S, R)``, ``(S, R)``.
    step_bbox, step_scale, step_nscale : numpy.ndarray
        Per cell and step, union box ``(S, N, 4)`` and largest scales ``(S, N)`` of its sets.
    cell_bbox, cell_scale, cell_nscale : numpy.ndarray
        Per cell, the same over the steps in ``steps_needed``: ``(S, 4)``, ``(S,)``, ``(S,)``.
    k_count, p_count : int
        Grid points and pieces per step.
    steps_needed : numpy.ndarray
        ``(M,)`` 1-based steps to test, ascending.
    at_row : numpy.ndarray
        ``(H,)`` index into ``steps_needed`` of each horizon's step.
    h_steps : numpy.ndarray
        ``(H,)`` horizon steps (1-based).
    within : bool
        Also fill ``prob_within`` (then ``steps_needed`` must be ``1..max(h_steps)``).
    world : numpy.ndarray
        ``(O, Vo, 2)`` obstacles, world frame.
    vehicles : numpy.ndarray
        ``(n,)`` vehicle rows to predict.
    cells, x0, y0, c, s : numpy.ndarray
        ``(V,)`` speed cell, origin and heading cosine/sine per vehicle row.
    weights : numpy.ndarray
        ``(V, K)`` posterior weights.
    prob_at, prob_within : numpy.ndarray
        ``(V, H, O)`` outputs; rows of the listed vehicles are overwritten.
    counters : numpy.ndarray
        ``(3,)`` int64, incremented: obstacle-vehicle pairs past the cell box,
        step-obstacle pairs past the step box, set-obstacle pairs given the exact test.
    """
    n_o = world.shape[0]
    n_h = h_steps.shape[0]
    n_m = steps_needed.shape[0]
    hit = np.zeros((n_m, k_count), dtype=np.bool_)
    acc_hit = np.zeros(k_count, dtype=np.bool_)
    kp = k_count * p_count
    for j in range(vehicles.shape[0]):
        v = vehicles[j]
        cell = cells[v]
        ob, on, oo, ob_bbox, ob_scale, ob_nscale = body_obstacles(world, x0[v], y0[v], c[v], s[v])
        cverts, cnormals, coffsets = verts[cell], normals[cell], offsets[cell]
        cbbox, cscale, cnscale = bbox[cell], scale[cell], nscale[cell]
        sbox, sscale, snscale = step_bbox[cell], step_scale[cell], step_nscale[cell]
        for o in range(n_o):
            for hh in range(n_h):
                prob_at[v, hh, o] = 0.0
                if within:
                    prob_within[v, hh, o] = 0.0
            tol = TIE4 * max(cell_scale[cell], ob_scale[o]) * max(cell_nscale[cell], ob_nscale[o])
            if boxes_apart(cell_bbox, cell, ob_bbox, o, tol):
                continue
            counters[0] += 1
            any_hit = False
            for m in range(n_m):
                for k in range(k_count):
                    hit[m, k] = False
                st = steps_needed[m] - 1
                tol = TIE4 * max(sscale[st], ob_scale[o]) * max(snscale[st], ob_nscale[o])
                if boxes_apart(sbox, st, ob_bbox, o, tol):
                    continue
                counters[1] += 1
                base = st * kp
                for r in range(base, base + kp):
                    k = (r - base) // p_count
                    if hit[m, k]:
                        continue
                    tol = TIE4 * max(cscale[r], ob_scale[o]) * max(cnscale[r], ob_nscale[o])
                    if boxes_apart(cbbox, r, ob_bbox, o, tol):
                        continue
                    counters[2] += 1
                    if pair_meets(cverts, cnormals, coffsets, cbbox, r, ob, on, oo, o, tol):
                        hit[m, k] = True
                        any_hit = True
            if not any_hit:
                continue
            for hh in range(n_h):
                m = at_row[hh]
                acc = 0.0
                for k in range(k_count):
                    if hit[m, k]:
                        acc += weights[v, k]
                prob_at[v, hh, o] = acc
                if within:
                    for k in range(k_count):
                        acc_hit[k] = False
                    for m in range(n_m):
                        if steps_needed[m] > h_steps[hh]:
                            break
                        for k in range(k_count):
                            acc_hit[k] = acc_hit[k] or hit[m, k]
                    acc = 0.0
                    for k in range(k_count):
                        if acc_hit[k]:
                            acc += weights[v, k]
                    prob_within[v, hh, o] = acc

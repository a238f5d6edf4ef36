"""One vehicle's reach-table tick after the filter, in one compiled call: lookup, bounds, alert step.

:class:`~premonitor.monitor.Monitor` on a :class:`~premonitor.table.TablePredictor`
answers each tick as a batch of one.  Asked through
:meth:`~premonitor.table.TablePredictor.predict_batch` and
:meth:`~premonitor.monitor.alerts.AlertTracker.step`, that is five compiled calls
with some ninety arguments and a few dozen small numpy calls around them, most of
the tick's time on the bundled flight.  :func:`reach_tick` is those same compiled
functions called one after the other from one compiled function:

1. :func:`premonitor.table.predictor._prepare` (body frame, speed cells, obstacle
   growth, or why not);
2. :func:`premonitor.table.kernels.batch_bounds` (the one lookup and intersection
   kernel, which the fleet calls for V vehicles);
3. the finiteness check of the bounds, then
   :func:`premonitor.monitor.alerts._alert_step` (raw levels, time to violation,
   persistence and hold, which the fleet calls for V vehicles);
4. the tick's record arrays (horizon rows, alarms).

Nothing is computed differently: the same kernels on the same values in the same
order, so the records are bit for bit those of the batch-of-one composition
(``tests/test_monitor.py`` compares them on randomized ticks).  A tick the fused
call does not settle (a speed outside the table, online fallback, a non-finite
state or bound) is handed back (code :data:`NOT_SETTLED` or :data:`NONFINITE`) and the
monitor answers it the batch way.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from premonitor.monitor.alerts import _alert_step
from premonitor.prediction.base import P_IDLE, P_OK
from premonitor.table.kernels import batch_bounds
from premonitor.table.predictor import _prepare

#: :func:`reach_tick` codes: the tick is answered (bounds and alert step done); the lookup did not settle it
#: (nothing but the lookup's scratch arrays touched: ask ``predict_batch``); its bounds are not finite (the
#: kernel ran, the alert step did not: an UNKNOWN tick).
SETTLED, NOT_SETTLED, NONFINITE = 0, 1, 2


@njit(cache=True, nogil=True)
def reach_tick(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes, directions,
               polygon_dirs, k_count, p_count, additive, nested, world, piece_coef, mode_weighted,
               state, heading, speed, sp, sv, noisy, k_noise, box, verr, speed_edges, speed_cell, online_fallback,
               max_online, weights, at_steps, n_within, counters, scratch, cells, status, why, numbers, row, origin,
               alert_within, level_steps, threshold, h, history, slot, last, level, t, raise_m, hold, escalate,
               at_rows, within_rows):
    """One vehicle's lookup, bounds and alert step (see the module docstring).

    The table's arrays and flags are :meth:`TablePredictor.predict_batch`'s for ``batch_bounds``;
    ``piece_coef`` its ``(K, G)`` piece coefficients and ``mode_weighted`` ``q > 0``; ``state (1, 4)``,
    ``heading``, ``speed``, ``sp``, ``sv`` ``(1,)`` the vehicle's, as ``_prepare`` takes them; ``weights (1, K)``
    its posterior; ``at_steps``/``n_within`` the questions; ``scratch (6, 1)``, ``cells (2, 1)``, ``status``,
    ``why``, ``numbers (1, 4)``, ``origin (1, 2)`` work arrays, ``row`` ``[0]``.  The alert arguments are
    :meth:`AlertTracker.step`'s (``alert_within``: the raw level reads the within-horizon bounds, else the
    at-horizon ones at ``level_steps``).  ``at_rows``/``within_rows`` pick the horizons of the record.

    Returns ``(code, at (Ha, O), within (N, O), probability (H, O), probability_within (H, O), alarm,
    alarm_within, level (O,), raw (O,), time_to_violation (O,))``; the arrays are fresh (the record keeps
    them) and meaningful for :data:`SETTLED` only (``at``/``within`` for :data:`NONFINITE` too).
    """
    n_o = world.shape[0]
    # predict_batch's per-call arrays, as it makes them for one row
    status[0] = P_IDLE
    scratch[:] = 0.0
    cells[:] = 0
    why[0] = 0
    numbers[:] = 0.0
    origin[0, 0], origin[0, 1] = state[0, 0], state[0, 2]
    at = np.empty((1, at_steps.shape[0], n_o))
    at.fill(np.nan)
    within = np.empty((1, n_within, n_o))
    within.fill(np.nan)
    n_h = at_rows.shape[0]
    empty_h = np.empty((0, n_o))
    empty_b = np.empty((0, n_o), dtype=np.bool_)
    empty_o = np.empty(0, dtype=np.int8)
    if _prepare(row, state, origin, heading, speed, sp, sv, noisy, k_noise, box, verr, speed_edges, speed_cell,
                online_fallback, max_online, scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], scratch[5],
                cells[0], cells[1], status, why, numbers) != 1 or status[0] != P_OK:
        return (NOT_SETTLED, at[0], within[0], empty_h, empty_h, empty_b, empty_b, empty_o, empty_o,
                np.empty(0))
    k = weights.shape[1]
    g = piece_coef.shape[1] if mode_weighted else 1
    piece_weights = np.empty((1, k, g))
    for j in range(k):
        if mode_weighted:
            for c in range(g):
                piece_weights[0, j, c] = weights[0, j] * piece_coef[j, c]
        else:
            piece_weights[0, j, 0] = weights[0, j]
    batch_bounds(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes, directions,
                 polygon_dirs, k_count, p_count, additive, nested, world, row, cells[0], cells[1], scratch[0],
                 scratch[1], scratch[2], scratch[3], scratch[4], scratch[5], piece_weights, at_steps, n_within, at,
                 within, counters)
    for x in at.ravel():
        if not np.isfinite(x):
            return (NONFINITE, at[0], within[0], empty_h, empty_h, empty_b, empty_b, empty_o, empty_o, np.empty(0))
    for x in within.ravel():
        if not np.isfinite(x):
            return (NONFINITE, at[0], within[0], empty_h, empty_h, empty_b, empty_b, empty_o, empty_o, np.empty(0))
    raw = np.zeros((1, n_o), dtype=np.int8)
    ttv = np.empty((1, n_o))
    predicted = np.ones(1, dtype=np.bool_)
    _alert_step(within if alert_within else at, level_steps, threshold, within, ttv, h, history, slot, last, level, t,
                predicted, raw, raise_m, hold, escalate)
    probability = np.empty((n_h, n_o))
    probability_within = np.empty((n_h, n_o))
    alarm = np.empty((n_h, n_o), dtype=np.bool_)
    alarm_within = np.empty((n_h, n_o), dtype=np.bool_)
    for i in range(n_h):
        for o in range(n_o):
            a = at[0, at_rows[i], o]
            w = within[0, within_rows[i], o]
            probability[i, o] = a
            probability_within[i, o] = w
            alarm[i, o] = a >= threshold
            alarm_within[i, o] = w >= threshold
    return (SETTLED, at[0], within[0], probability, probability_within, alarm, alarm_within, level[0].copy(), raw[0],
            ttv[0])

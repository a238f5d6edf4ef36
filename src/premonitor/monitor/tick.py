"""One vehicle's reach-table tick after the filter, in one compiled call: lookup, bounds, alert step.

:class:`~premonitor.monitor.Monitor` on a :class:`~premonitor.table.TablePredictor`
answers each tick as a batch of one.  Asked through
:meth:`~premonitor.table.TablePredictor.predict_batch` and
:meth:`~premonitor.monitor.alerts.AlertTracker.step`, that is three compiled calls
with 77 arguments and a few dozen small numpy calls and allocations around them,
much of the tick's time on the bundled flight.  :func:`reach_tick` is those same
compiled functions called one after the other from one compiled function:

1. :func:`premonitor.table.predictor._prepare` (body frame, speed cells, obstacle
   growth, or why not);
2. :func:`premonitor.table.kernels.lookup_bounds` (the one lookup and intersection
   kernel, which the fleet calls for V vehicles), on the piece weights of
   ``TablePredictor._piece_weights``;
3. the finiteness check of the bounds, then
   :func:`premonitor.monitor.alerts._alert_step` (raw levels, time to violation,
   persistence and hold, which the fleet calls for V vehicles);
4. the tick's record arrays (horizon rows, alarms).

Nothing is computed differently: the same kernels on the same values in the same
order, so the records are bit for bit those of the batch-of-one composition
(``tests/test_monitor_fused.py`` compares them on randomized ticks).  A tick that
``_prepare`` does not settle (a speed outside the table: online fallback or UNKNOWN;
a bad standard deviation; a speed interval wide enough for a window of joined cells,
:mod:`premonitor.table.joined`) comes back as :data:`NOT_SETTLED` with nothing done, and
the monitor asks ``predict_batch``; non-finite bounds come back as :data:`NONFINITE`
(alert step not run), an UNKNOWN tick.
"""

from __future__ import annotations

import numpy as np
from numba import njit

import premonitor.monitor.alerts as _alerts_module
import premonitor.prediction.base as _prediction_module
import premonitor.table.kernels as _kernels_module
import premonitor.table.predictor as _predictor_module
from premonitor.compiled import sources_fingerprint
from premonitor.monitor.alerts import _alert_step
from premonitor.prediction.base import P_OK
from premonitor.table.kernels import lookup_bounds
from premonitor.table.predictor import _one_row_arrays, _prepare

#: :func:`reach_tick` codes: the tick is answered (bounds and alert step done); the lookup did not settle it
#: (nothing but the lookup's scratch arrays touched: ask ``predict_batch``); its bounds are not finite (the
#: kernel ran, the alert step did not: an UNKNOWN tick).
SETTLED, NOT_SETTLED, NONFINITE = 0, 1, 2


def _sources_fingerprint() -> int:
    """:func:`premonitor.compiled.sources_fingerprint` of the modules whose compiled functions and constants
    :func:`reach_tick` uses.

    Numba compiles those functions into ``reach_tick`` and, with ``cache=True``, checks only this file's
    time stamp before loading the cached machine code, so an edit of ``kernels.py`` (a merge, say) would
    leave a stale ``lookup_bounds`` inside it.  The fingerprint is a closure constant of ``reach_tick``, which
    numba's cache key includes: other sources, another cache entry.
    """
    return sources_fingerprint(_kernels_module, _predictor_module, _alerts_module, _prediction_module)


def _make_reach_tick(sources: int):
    """:func:`reach_tick` with ``sources`` (:func:`_sources_fingerprint`) in its cache key."""

    @njit(cache=True, nogil=True)
    def reach_tick(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes,
                   directions, polygon_dirs, grid_frame, grid, k_count, p_count, additive, nested, world, state,
                   heading, speed, sp, sv, noisy, k_noise, box, verr, speed_edges, speed_cell, online_fallback,
                   max_online, max_cells, piece_weights, at_steps, n_within, counters, alert_within, level_steps, threshold, h,
                   history, slot, last, level, t, raise_m, hold, escalate, at_rows, within_rows, values, flags, levels):
        """One vehicle's lookup, bounds and alert step (see the module docstring).

        The table's arrays and flags are :meth:`TablePredictor.predict_batch`'s for ``lookup_bounds``;
        ``state (1, 4)``, ``heading``, ``speed``, ``sp``, ``sv`` ``(1,)`` the vehicle's, as ``_prepare`` takes them;
        ``piece_weights (1, R K, G)`` its posterior's piece weights (``TablePredictor._piece_weights``);
        ``at_steps``/``n_within`` the questions.  The alert arguments are :meth:`AlertTracker.step`'s
        (``alert_within``: the raw level reads the within-horizon bounds, else the at-horizon ones at
        ``level_steps``).  ``at_rows``/``within_rows`` pick the horizons of the record.

        ``values (2H + N + 1, O)``, ``flags (2H, O)`` bool and ``levels (2, O)`` int8 receive the record's arrays:
        the at- and within-horizon probabilities of the ``H`` horizons, the within bounds of the ``N`` steps and
        the time to violation; the alarms of both questions; the reported and raw alert levels.  Returns the code
        (the outputs are written for :data:`SETTLED` only).
        """
        if sources < 0:                        # never: ``sources`` only keys the cache (see _make_reach_tick)
            return NOT_SETTLED
        n_o = world.shape[0]
        # predict_batch's per-call arrays, as it makes them for one row (the origin: CoordinatedTurn.pose's)
        row, status, scratch, cells, why, numbers, origin = _one_row_arrays(state)
        at = np.empty((1, at_steps.shape[0], n_o))
        at.fill(np.nan)
        n_h = at_rows.shape[0]
        within = values[2 * n_h:2 * n_h + n_within].reshape((1, n_within, n_o))     # the record's within_steps
        within.fill(np.nan)
        if _prepare(row, state, origin, heading, speed, sp, sv, noisy, k_noise, box, verr, speed_edges, speed_cell,
                    online_fallback, max_online, max_cells, scratch[0], scratch[1], scratch[2], scratch[3], scratch[4],
                    scratch[5], cells[0], cells[1], status, why, numbers) != 1 or status[0] != P_OK:
            return NOT_SETTLED
        lookup_bounds(verts, normals, offsets, bbox, scale, nscale, edges_of, ubox, uscale, unscale, lanes,
                      directions, polygon_dirs, grid_frame, grid, k_count, p_count, additive, nested, world, row,
                      cells[0], cells[1], scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], scratch[5],
                      piece_weights, at_steps, n_within, np.ones(n_within, dtype=np.bool_), np.nan, at, within,
                      counters)      # every within step's bound exact: the record keeps them (within_steps)
        for x in at.ravel():
            if not np.isfinite(x):
                return NONFINITE
        for x in within.ravel():
            if not np.isfinite(x):
                return NONFINITE
        raw = levels[1:2]
        raw[:] = 0
        ttv = values[2 * n_h + n_within:2 * n_h + n_within + 1]
        predicted = np.ones(1, dtype=np.bool_)
        _alert_step(within if alert_within else at, level_steps, threshold, within, ttv, h, history, slot, last,
                    level, t, predicted, raw, raise_m, hold, escalate)
        levels[0] = level[0]
        for i in range(n_h):
            for o in range(n_o):
                a = at[0, at_rows[i], o]
                w = within[0, within_rows[i], o]
                values[i, o] = a
                values[n_h + i, o] = w
                flags[i, o] = a >= threshold
                flags[n_h + i, o] = w >= threshold
        return SETTLED

    return reach_tick


reach_tick = _make_reach_tick(_sources_fingerprint())

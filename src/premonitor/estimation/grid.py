"""The grid Bayesian filter of paper Section IV.

For grid points ``u_1..u_K`` with prior ``P(u_j)``, a new measurement ``z(t)``
with the previous accepted one ``z(t - dt)``:

1. predict ``f(z(t - dt), u_j, dt)`` with the vehicle model stepped by the actual
   ``dt`` (irregular sampling is fine);
2. ``log L_j = log P(u_j) - 1/2 sum_i ((z_i - f_i) / sigma_i)^2`` (Gaussian
   measurement noise with per-component standard deviations ``sigma``; angle
   components are wrapped to ``(-pi, pi]``), normalised with log-sum-exp;
3. ``prior_next = (1 - epsilon) posterior + epsilon p0``.

Refusals, none of which touch the distribution: a non-finite measurement or
noise value, a measurement whose residual is not finite (overflow from a
garbage value such as 1e308), and a timestamp not after the previous one, are
skipped; a gap
longer than ``max_gap`` resets to ``p0`` and re-anchors; a measurement that no
grid point explains (smallest chi-square above ``mismatch_chi2``) is a model
mismatch: the distribution resets to ``p0`` and the measurement becomes the
new anchor.

Batch first: :class:`BatchGridFilter` holds ``V`` filters (one per vehicle) as
``(V, K)`` arrays and updates any subset of them in one call;
:class:`GridBayesFilter` is a batch of one with the per-measurement API.  For
the CT model the step, the residuals and the chi-square run in one compiled
loop (the step's coefficients ``sin``, ``cos``, ``h sinc``, ``h versinc`` of
``Omega_j dt`` are computed with numpy once per distinct ``dt`` and kept); the
logarithms and exponentials are the C library's (:mod:`premonitor.libm`, the same
bits on every CPU; numpy's own would differ in the last bit with AVX-512), on the
same values in the same order as :func:`scipy.special.logsumexp`, so the posteriors
are bit for bit those of the plain filter with those functions (tested).  Other models step with numpy, one vehicle at a
time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.special import logsumexp

from premonitor import libm
from premonitor.estimation.base import FilterEvent, FilterUpdate
from premonitor.models.base import VehicleModel

#: Reason of a measurement skipped because its residual overflowed (garbage such as 1e308, or a tiny sigma).
NONFINITE_RESIDUAL = "non-finite residual (measurement, noise or prediction out of range)"


@dataclass(frozen=True)
class InputGrid:
    """Fixed grid points of the unknown input and the base distribution ``p0``.

    Attributes
    ----------
    points : numpy.ndarray
        ``(K, n_inputs)`` grid points.
    base : numpy.ndarray
        ``(K,)`` base distribution ``p0`` (uniform unless given), sums to 1.
    """

    points: np.ndarray
    base: np.ndarray | None = None

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=float)
        if points.ndim == 1:
            points = points[:, None]
        if points.ndim != 2 or len(points) == 0 or not np.all(np.isfinite(points)):
            raise ValueError("grid points must be a non-empty finite (K, n_inputs) array")
        base = np.full(len(points), 1.0 / len(points)) if self.base is None else np.asarray(self.base, dtype=float)
        if base.shape != (len(points),) or np.any(base < 0) or not np.all(np.isfinite(base)) or base.sum() <= 0:
            raise ValueError("base distribution must be (K,) non-negative with a positive sum")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "base", base / base.sum())

    @classmethod
    def linspace(cls, low: float, high: float, count: int) -> "InputGrid":
        """Uniform 1-D grid of ``count`` points from ``low`` to ``high`` inclusive."""
        if count < 1 or not (math.isfinite(low) and math.isfinite(high)) or low > high:
            raise ValueError("need count >= 1 and finite low <= high")
        return cls(np.linspace(low, high, count)[:, None])

    @classmethod
    def cell_centres(cls, lows, highs, counts) -> "InputGrid":
        """Product grid of cell centres: ``counts[i]`` equal cells over ``[lows[i], highs[i]]``.

        Example 5.2 uses 20 x 20 cells over ``[-0.5, 0.5]^2`` (400 points).
        """
        axes = [low + (np.arange(n) + 0.5) * (high - low) / n for low, high, n in zip(lows, highs, counts)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return cls(np.stack([m.ravel() for m in mesh], axis=-1))

    def __len__(self) -> int:
        return len(self.points)

    def nearest(self, value) -> int:
        """Index of the grid point nearest to ``value``."""
        return int(np.argmin(np.sum((self.points - np.atleast_1d(value)) ** 2, axis=-1)))


@dataclass(frozen=True)
class FilterConfig:
    """Settings of :class:`GridBayesFilter`.

    Attributes
    ----------
    epsilon : float
        Weight of ``p0`` in the transition ``prior = (1 - eps) posterior + eps p0``.
    measurement_noise : tuple of float
        Default per-component standard deviations in model state coordinates
        (CT: x, vx, y, vy).  Overridden per measurement when one is given.
    max_gap : float
        Longest accepted time (s) between measurements; longer gaps reset.
    mismatch_chi2 : float
        A measurement whose smallest squared normalised residual over all grid
        points exceeds this is a model mismatch (default 50: far beyond the
        chi-square 1e-9 quantile for 4 components).
    """

    epsilon: float = 0.3
    measurement_noise: tuple[float, ...] = (1.0, 0.5, 1.0, 0.5)
    max_gap: float = 2.0
    mismatch_chi2: float = 50.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {self.epsilon}")
        if not all(math.isfinite(s) and s > 0 for s in self.measurement_noise):
            raise ValueError("measurement_noise must be positive and finite")
        if not self.max_gap > 0:
            raise ValueError("max_gap must be positive")
        if not self.mismatch_chi2 > 0:
            raise ValueError("mismatch_chi2 must be positive")



#: Event codes of :class:`BatchGridFilter` (``EV_RESIDUAL``: skipped, the residual overflowed; ``EV_IDLE``: no
#: measurement for that vehicle in this call).
(EV_UPDATED, EV_STARTED, EV_NONFINITE, EV_NOT_LATER, EV_GAP, EV_MISMATCH, EV_RESIDUAL, EV_IDLE) = range(8)

#: Event code -> :class:`FilterEvent` (None for ``EV_IDLE``).
EVENT_OF_CODE: tuple[FilterEvent | None, ...] = (
    FilterEvent.UPDATED, FilterEvent.STARTED, FilterEvent.SKIPPED_NONFINITE, FilterEvent.SKIPPED_NOT_LATER,
    FilterEvent.RESET_GAP, FilterEvent.MODEL_MISMATCH, FilterEvent.SKIPPED_NONFINITE, None)


def event_reason(code: int, dt: float, min_chi2: float, config: FilterConfig) -> str:
    """The reason string of event ``code`` (as :meth:`GridBayesFilter.update` gives it)."""
    if code == EV_NONFINITE:
        return "non-finite time, measurement or noise"
    if code == EV_STARTED:
        return "filter started from its prior"
    if code == EV_NOT_LATER:
        return f"{'repeated' if dt == 0 else 'earlier'} timestamp ({dt:+.3f} s)"
    if code == EV_GAP:
        return f"gap of {dt:.3f} s > {config.max_gap} s: reset"
    if code == EV_MISMATCH:
        return (f"no grid point explains the measurement (min chi2 {min_chi2:.1f} > "
                f"{config.mismatch_chi2}): reset to p0")
    if code == EV_RESIDUAL:
        return NONFINITE_RESIDUAL
    if code == EV_IDLE:
        return "no measurement this tick"
    return ""


@dataclass(frozen=True)
class BatchUpdate:
    """What one :meth:`BatchGridFilter.update` did, per vehicle (``(V,)`` arrays).

    Attributes
    ----------
    event : numpy.ndarray
        int8 event codes (``EV_*``).
    dt : numpy.ndarray
        Time since the vehicle's anchor (NaN where not computed).
    min_chi2 : numpy.ndarray
        Smallest normalised squared residual (NaN where no update ran).
    """

    event: np.ndarray
    dt: np.ndarray
    min_chi2: np.ndarray


@njit(cache=True, nogil=True)
def _row_event(i, t, state, sigma, live, max_gap, dt, anchor_t, has_anchor):
    """Row ``i``'s event before any Bayes step (writes ``dt[i]``); EV_UPDATED is provisional."""
    dt[i] = np.nan
    if not live[i]:
        return EV_IDLE
    ok = np.isfinite(t[i])
    for j in range(state.shape[1]):
        if not (np.isfinite(state[i, j]) and np.isfinite(sigma[i, j]) and sigma[i, j] > 0):
            ok = False
    if not ok:
        return EV_NONFINITE
    if not has_anchor[i]:
        return EV_STARTED
    d = t[i] - anchor_t[i]
    dt[i] = d
    if d <= 0:
        return EV_NOT_LATER
    if d <= max_gap:
        return EV_UPDATED
    return EV_GAP


@njit(cache=True, nogil=True)
def _restart_row(i, t, state, base, posterior, prior, anchor_t, anchor_state, has_anchor):
    """Row ``i`` restarts from ``base`` with this measurement as its anchor."""
    for k in range(base.shape[0]):
        posterior[i, k] = base[k]
        prior[i, k] = base[k]
    anchor_t[i] = t[i]
    for j in range(state.shape[1]):
        anchor_state[i, j] = state[i, j]
    has_anchor[i] = True


@njit(cache=True, nogil=True)
def _classify(t, state, sigma, live, max_gap, base, event, dt, posterior, prior, anchor_t, anchor_state, has_anchor):
    """Events that need no Bayes step (in place; STARTED and GAP restart at once); returns the rows to update."""
    v = t.shape[0]
    rows = np.empty(v, dtype=np.int64)
    n = 0
    for i in range(v):
        code = _row_event(i, t, state, sigma, live, max_gap, dt, anchor_t, has_anchor)
        event[i] = code
        if code == EV_UPDATED:               # provisional: a Bayes step decides
            rows[n] = i
            n += 1
        elif code == EV_STARTED or code == EV_GAP:
            _restart_row(i, t, state, base, posterior, prior, anchor_t, anchor_state, has_anchor)
    return rows[:n]


@njit(cache=True, nogil=True)
def _judge(rows, mc, ok, mismatch_chi2, t, state, base, event, min_chi2, posterior, prior, anchor_t, anchor_state,
           has_anchor):
    """Overflow (skipped) and model mismatch (restart) among ``rows``; returns the indices into ``rows`` to update."""
    keep = np.empty(rows.shape[0], dtype=np.int64)
    n = 0
    for j in range(rows.shape[0]):
        i = rows[j]
        min_chi2[i] = mc[j]
        if not ok[j]:
            event[i] = EV_RESIDUAL
        elif not mc[j] <= mismatch_chi2:
            event[i] = EV_MISMATCH
            _restart_row(i, t, state, base, posterior, prior, anchor_t, anchor_state, has_anchor)
        else:
            keep[n] = j
            n += 1
    return keep[:n]


@njit(cache=True, nogil=True)
def _ct_front(t, state, sigma, live, max_gap, mismatch_chi2, base, coef, which, event, dt, min_chi2, posterior, prior,
              anchor_t, anchor_state, has_anchor, chi2):
    """The CT filter up to Bayes rule in one call: :func:`_classify`, the CT residuals and :func:`_judge` fused.

    ``coef[which[i]]`` are the step coefficients of row ``i``'s ``dt`` (computed by the caller for every row
    that can reach the Bayes step; -1 elsewhere).  The chi-squares of the rows to update are written to
    ``chi2[:n]`` in row order; returns those rows.  The same arithmetic in the same order as the three
    kernels, so the results are theirs bit for bit.
    """
    v = t.shape[0]
    rows = np.empty(v, dtype=np.int64)
    n = 0
    for i in range(v):
        code = _row_event(i, t, state, sigma, live, max_gap, dt, anchor_t, has_anchor)
        event[i] = code
        if code == EV_UPDATED:
            w = which[i]
            if w < 0:
                raise ValueError("no step coefficients for a row to update")
            x, vx, y, vy = anchor_state[i, 0], anchor_state[i, 1], anchor_state[i, 2], anchor_state[i, 3]
            sn, cs, hs, hv = coef[w, 0], coef[w, 1], coef[w, 2], coef[w, 3]
            z0, z1, z2, z3 = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
            s0, s1, s2, s3 = sigma[i, 0], sigma[i, 1], sigma[i, 2], sigma[i, 3]
            out = chi2[n]
            for k in range(chi2.shape[1]):   # no branch: a loop the compiler vectorises (the same divisions)
                q0 = (z0 - (x + hs[k] * vx - hv[k] * vy)) / s0
                q1 = (z1 - (cs[k] * vx - sn[k] * vy)) / s1
                q2 = (z2 - (y + hv[k] * vx + hs[k] * vy)) / s2
                q3 = (z3 - (sn[k] * vx + cs[k] * vy)) / s3
                out[k] = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
            low = np.inf
            finite = True
            for k in range(chi2.shape[1]):
                value = out[k]
                if not np.isfinite(value):
                    finite = False
                elif value < low:
                    low = value
            mc = low if finite else np.nan
            min_chi2[i] = mc
            if not finite:
                event[i] = EV_RESIDUAL
                continue
            if mc <= mismatch_chi2:
                event[i] = EV_UPDATED
                rows[n] = i
                n += 1
                continue
            event[i] = EV_MISMATCH           # restart from p0 with this measurement as the anchor
            _restart_row(i, t, state, base, posterior, prior, anchor_t, anchor_state, has_anchor)
        elif code == EV_STARTED or code == EV_GAP:
            _restart_row(i, t, state, base, posterior, prior, anchor_t, anchor_state, has_anchor)
    return rows[:n]


@njit(cache=True, nogil=True)
def _anchor(rows, t, state, event, anchor_t, anchor_state):
    for i in rows:
        event[i] = EV_UPDATED
        anchor_t[i] = t[i]
        for c in range(state.shape[1]):
            anchor_state[i, c] = state[i, c]


@njit(cache=True, nogil=True)
def _store(rows, post, total, eps, base, posterior, prior, t, state, event, anchor_t, anchor_state):
    """``posterior[rows] = post / total``; ``prior[rows] = (1 - eps) posterior + eps base``; the measurements
    of ``rows`` become their anchors (:func:`_anchor`)."""
    for j in range(rows.shape[0]):
        r = rows[j]
        for k in range(post.shape[1]):
            p = post[j, k] / total[j]
            posterior[r, k] = p
            prior[r, k] = (1.0 - eps) * p + eps * base[k]
    _anchor(rows, t, state, event, anchor_t, anchor_state)


@njit(cache=True, nogil=True)
def _block_sum(a, lo, n):
    """numpy's pairwise summation of ``a[lo:lo + n]`` for ``n <= 128`` (one block: 8 accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    m = n - n % 8
    while i < m:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def _pairwise_sum(a, lo, n):
    """``numpy.add.reduce`` of ``a[lo:lo + n]`` (contiguous float64): numpy's pairwise summation, the same
    additions in the same order (blocks of at most 128 by :func:`_block_sum`; above, the sum of the two halves
    split at a multiple of 8), so the same bits.  The halves are walked with an explicit stack (numba's cache
    of a recursive function is not safe to load)."""
    if n <= 128:
        return _block_sum(a, lo, n)
    los = np.empty(64, dtype=np.int64)
    ns = np.empty(64, dtype=np.int64)
    stage = np.zeros(64, dtype=np.int64)
    left = np.empty(64)
    d = 0
    los[0], ns[0] = lo, n
    value = 0.0                        # the value handed up by the last finished frame
    while True:
        if ns[d] <= 128 or stage[d] == 2:
            value = _block_sum(a, los[d], ns[d]) if ns[d] <= 128 else left[d] + value
            d -= 1
            if d < 0:
                return value
            continue
        n2 = ns[d] // 2
        n2 -= n2 % 8
        if stage[d] == 0:              # the left half first
            stage[d] = 1
            los[d + 1], ns[d + 1], stage[d + 1] = los[d], n2, 0
        else:                          # left done (value): then the right half
            left[d] = value
            stage[d] = 2
            los[d + 1], ns[d + 1], stage[d + 1] = los[d] + n2, ns[d] - n2, 0
        d += 1


@njit(cache=True, nogil=True)
def _c_log(x):
    """:func:`premonitor.libm.log` of one value (the same guards, the C library's ``log``)."""
    if x == 0.0:
        return -math.inf
    if x < 0.0 or x != x:
        return math.nan
    return math.log(x)


@njit(cache=True, nogil=True)
def _c_log1p(x):
    """:func:`premonitor.libm.log1p` of one value."""
    if x == -1.0:
        return -math.inf
    if x < -1.0 or x != x:
        return math.nan
    return math.log1p(x)


@njit(cache=True, nogil=True, error_model="numpy")     # s / m as numpy divides (m = 0 for a NaN row)
def _bayes_rows(rows, chi2, eps, base, posterior, prior, t, state, event, anchor_t, anchor_state, bad):
    """Bayes rule, scipy's logsumexp normaliser and the epsilon mix of ``rows``, one row at a time.

    Row ``j`` of ``chi2`` belongs to ``rows[j]``.  Per row, the same operations on the same values in the
    same order as the numpy passes of scipy's logsumexp they replace (``libm.log`` of the prior,
    ``log_post = log_prior - chi2 / 2``, its maximum ``a``, ``libm.exp`` of ``log_post - a`` (``-inf - a``
    at the maxima, whose count is ``m``), ``add.reduce`` (:func:`_pairwise_sum`), ``log1p(s / m) + log(m) +
    a``, ``libm.exp`` of the normalised row, ``add.reduce``, :func:`_store`), so the same bits, without the
    ``(n, K)`` temporaries.  A row whose
    normaliser is not finite is left untouched and its index ``j`` written to ``bad``; returns their count.
    """
    k = chi2.shape[1]
    log_post = np.empty(k)
    work = np.empty(k)
    nbad = 0
    for j in range(rows.shape[0]):
        r = rows[j]
        top = -np.inf
        for c in range(k):
            value = _c_log(prior[r, c]) - 0.5 * chi2[j, c]
            log_post[c] = value
            if value > top:
                top = value
        count = 0.0
        for c in range(k):
            if log_post[c] == top:
                count += 1.0
                work[c] = math.exp(-np.inf - top)
            else:
                work[c] = math.exp(log_post[c] - top)
        total = _c_log1p(_pairwise_sum(work, 0, k) / count) + _c_log(count) + top
        if not np.isfinite(total):
            bad[nbad] = j
            nbad += 1
            continue
        for c in range(k):
            work[c] = math.exp(log_post[c] - total)
        norm = _pairwise_sum(work, 0, k)
        for c in range(k):
            p = work[c] / norm
            posterior[r, c] = p
            prior[r, c] = (1.0 - eps) * p + eps * base[c]
        event[r] = EV_UPDATED
        anchor_t[r] = t[r]
        for c in range(state.shape[1]):
            anchor_state[r, c] = state[r, c]
    return nbad


_NO_COEF = np.zeros((1, 4, 1))
_ZERO_ROW = np.zeros(1, dtype=np.int64)
# ndarray.sum / .all without their Python wrappers (the same reductions)
_sum, _all = np.add.reduce, np.logical_and.reduce
_MINUS_ROW = np.full(1, -1, dtype=np.int64)


class BatchGridFilter:
    """``V`` grid filters (one per vehicle) on one grid and model, updated together.

    Parameters
    ----------
    model : VehicleModel
    grid : InputGrid
    config : FilterConfig
    vehicles : int
        Number of filters ``V`` (:meth:`grow` adds more).
    innovation : tuple of float, optional
        ``(model_position, model_velocity)``: replace each measurement's
        standard deviations by the innovation's
        (:func:`premonitor.estimation.noise.innovation_sigmas`, CT only), as
        :class:`~premonitor.estimation.noise.InnovationGridFilter` does.

    Attributes
    ----------
    posterior, prior : numpy.ndarray
        ``(V, K)`` weights: the last posterior (before the epsilon mix) and the
        prior of the next measurement.
    anchor_t, anchor_state, has_anchor : numpy.ndarray
        Per vehicle, the last accepted measurement (its time and state).
    """

    _COEF_CACHE = 256

    def __init__(self, model: VehicleModel, grid: InputGrid, config: FilterConfig | None = None, vehicles: int = 1,
                 innovation: tuple[float, float] | None = None) -> None:
        config = FilterConfig() if config is None else config
        if grid.points.shape[1] != len(model.input_names):
            raise ValueError(f"grid has {grid.points.shape[1]} input dimensions, "
                             f"model {model.name!r} has {len(model.input_names)}")
        if len(config.measurement_noise) != len(model.state_names):
            raise ValueError(f"measurement_noise needs {len(model.state_names)} components "
                             f"{model.state_names} for model {model.name!r}")
        if innovation is not None and tuple(model.state_names) != ("x", "vx", "y", "vy"):
            raise ValueError("innovation noise needs the CT state (x, vx, y, vy)")
        from premonitor.models.ct import CoordinatedTurn
        self.model, self.grid, self.config = model, grid, config
        self.innovation = None if innovation is None else (float(innovation[0]), float(innovation[1]))
        self._ct = isinstance(model, CoordinatedTurn)
        self._omega = np.ascontiguousarray(grid.points[:, 0]) if self._ct else None
        self._coef: dict[float, np.ndarray] = {}
        self._coef1: dict[float, np.ndarray] = {}          # (1, 4, K) of one dt, for a batch of one
        self._one: _OneBuffers | None = None               # update_one's work arrays
        n = len(model.state_names)
        k = len(grid)
        self.posterior = np.empty((0, k))
        self.prior = np.empty((0, k))
        self.anchor_t = np.empty(0)
        self.anchor_state = np.empty((0, n))
        self.has_anchor = np.empty(0, dtype=bool)
        self.grow(vehicles)

    @property
    def size(self) -> int:
        """Number of filters ``V``."""
        return len(self.anchor_t)

    def grow(self, extra: int) -> None:
        """Add ``extra`` fresh filters at the end."""
        base = np.tile(self.grid.base, (extra, 1))
        self.posterior = np.concatenate([self.posterior, base])
        self.prior = np.concatenate([self.prior, base.copy()])
        self.anchor_t = np.concatenate([self.anchor_t, np.full(extra, np.nan)])
        self.anchor_state = np.concatenate([self.anchor_state, np.full((extra, self.anchor_state.shape[1]), np.nan)])
        self.has_anchor = np.concatenate([self.has_anchor, np.zeros(extra, dtype=bool)])

    def reset(self, rows=None) -> None:
        """Forget the anchors of ``rows`` (indices or mask; all when None) and return them to ``p0``."""
        rows = slice(None) if rows is None else rows
        self.posterior[rows] = self.grid.base
        self.prior[rows] = self.grid.base
        self.anchor_t[rows] = np.nan
        self.anchor_state[rows] = np.nan
        self.has_anchor[rows] = False

    # ------------------------------------------------------------------ update
    def update(self, t, state, sigma=None, live=None) -> BatchUpdate:
        """Process one measurement per live vehicle.

        Parameters
        ----------
        t : array_like
            ``(V,)`` measurement times (s).
        state : array_like
            ``(V, n_state)`` measured model states.
        sigma : array_like, optional
            ``(V, n_state)`` standard deviations (default: the config's).
        live : array_like of bool, optional
            ``(V,)`` vehicles with a measurement (default: all); the others are
            ``EV_IDLE`` and untouched.

        Returns
        -------
        BatchUpdate
        """
        v = self.size
        n_state = self.anchor_state.shape[1]
        t = np.ascontiguousarray(t, dtype=float).reshape(v)
        state = np.ascontiguousarray(state, dtype=float).reshape(v, n_state)
        if sigma is None:
            sigma = np.empty((v, n_state))
            sigma[:] = self.config.measurement_noise
        else:
            sigma = np.ascontiguousarray(sigma, dtype=float).reshape(v, n_state)
        live = np.ones(v, dtype=np.bool_) if live is None else np.ascontiguousarray(live, dtype=np.bool_).reshape(v)
        if self.innovation is not None:
            sigma = self._innovation_sigma(t, sigma, live)
        event = np.empty(v, dtype=np.int8)
        dt = np.empty(v)
        min_chi2 = np.empty(v)
        min_chi2.fill(np.nan)
        if self._ct:
            coef, which = self._front_coefficients(t, live)
            chi2 = np.empty((v, len(self.grid)))
            rows = _ct_front(t, state, sigma, live, float(self.config.max_gap), float(self.config.mismatch_chi2),
                             self.grid.base, coef, which, event, dt, min_chi2, self.posterior, self.prior,
                             self.anchor_t, self.anchor_state, self.has_anchor, chi2)
            if rows.size:
                self._bayes(rows, chi2[:rows.size], t, state, event)
            return BatchUpdate(event, dt, min_chi2)
        rows = _classify(t, state, sigma, live, float(self.config.max_gap), self.grid.base, event, dt,
                         self.posterior, self.prior, self.anchor_t, self.anchor_state, self.has_anchor)
        if rows.size:
            chi2, mc, ok = self._generic_chi2(rows, dt[rows], state[rows], sigma[rows])
            upd = _judge(rows, mc, ok, float(self.config.mismatch_chi2), t, state, self.grid.base, event, min_chi2,
                         self.posterior, self.prior, self.anchor_t, self.anchor_state, self.has_anchor)
            if upd.size:
                self._bayes(rows[upd], chi2[upd] if upd.size < rows.size else chi2, t, state, event)
        return BatchUpdate(event, dt, min_chi2)

    def _front_coefficients(self, t, live):
        """CT step coefficients for every row that can reach the Bayes step (:func:`_ct_front`): ``(U, 4, K)``
        and each row's index (-1 for the others)."""
        v = t.shape[0]
        max_gap = float(self.config.max_gap)
        if v == 1:                          # a batch of one: Python floats, the same subtraction as the kernel
            d = float(t[0]) - float(self.anchor_t[0])
            if bool(live[0]) and bool(self.has_anchor[0]) and 0.0 < d <= max_gap:
                coef = self._coef1.get(d)
                if coef is None:
                    coef, _ = self._coefficients(np.array([d]))
                    if len(self._coef1) >= self._COEF_CACHE:
                        self._coef1.clear()
                    self._coef1[d] = coef
                return coef, _ZERO_ROW
            return _NO_COEF, _MINUS_ROW
        with np.errstate(invalid="ignore"):
            d = t - self.anchor_t
            use = live & self.has_anchor & (d > 0.0) & (d <= max_gap)
        which = np.full(v, -1, dtype=np.int64)
        if not use.any():
            return _NO_COEF, which
        coef, index = self._coefficients(d[use])
        which[use] = index
        return coef, which

    def _innovation_sigma(self, t, sigma, live):
        from premonitor.estimation.noise import innovation_sigmas
        with np.errstate(invalid="ignore"):
            use = live & self.has_anchor & np.isfinite(t) & (t > self.anchor_t) & np.isfinite(sigma).all(axis=1)
        if not use.any():
            return sigma
        rows = np.flatnonzero(use)
        s = sigma[rows]
        sp, sv = innovation_sigmas(0.5 * (s[:, 0] + s[:, 2]), 0.5 * (s[:, 1] + s[:, 3]),
                                   t[rows] - self.anchor_t[rows], *self.innovation)
        sigma = sigma.copy()
        sigma[rows] = np.stack([sp, sv, sp, sv], axis=1)
        return sigma

    def _coefficients(self, dts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """CT step coefficients ``(U, 4, K)`` (sin, cos, h sinc, h versinc of ``Omega dt``) and each row's index."""
        from premonitor.models.base import NUMPY_OPS
        if dts.size == 1:
            key = float(dts[0])
            coef = self._coef.get(key)
            if coef is None:
                coef = self._coef_for(np.array([key]), NUMPY_OPS)[0]
                self._remember(key, coef)
            return coef[None], np.zeros(1, dtype=np.int64)
        unique, which = np.unique(dts, return_inverse=True)
        missing = [u for u in unique.tolist() if u not in self._coef]
        if missing:
            for u, coef in zip(missing, self._coef_for(np.array(missing), NUMPY_OPS)):
                self._remember(u, coef)
        return np.stack([self._coef[u] for u in unique.tolist()]), which.astype(np.int64)

    def _coef_for(self, dts, ops):
        h = dts[:, None]
        a = self._omega[None, :] * h
        return np.ascontiguousarray(np.stack([ops.sin(a), ops.cos(a), ops.sinc(a) * h, ops.versinc(a) * h], axis=1))

    def _remember(self, key, coef):
        if len(self._coef) >= self._COEF_CACHE:
            self._coef.clear()
        self._coef[key] = coef

    def _generic_chi2(self, rows, dt, state, sigma):
        """Any model: numpy, one vehicle at a time (the step need not broadcast over vehicles)."""
        n, k = len(rows), len(self.grid)
        chi2 = np.empty((n, k))
        mc = np.full(n, np.nan)
        ok = np.zeros(n, dtype=bool)
        for j, r in enumerate(rows):
            with np.errstate(over="ignore", invalid="ignore"):
                predicted = self.model.step(self.anchor_state[r][None, :], self.grid.points, float(dt[j]))
                residual = state[j][None, :] - predicted
                for i in self.model.angle_components:
                    residual[:, i] = (residual[:, i] + np.pi) % (2.0 * np.pi) - np.pi
                chi2[j] = np.sum((residual / sigma[j]) ** 2, axis=-1)
            ok[j] = bool(np.all(np.isfinite(chi2[j])))
            if ok[j]:
                mc[j] = float(np.min(chi2[j]))
        return chi2, mc, ok

    def _bayes(self, rows, chi2, t, state, event) -> np.ndarray:
        """Bayes rule and the epsilon mix for ``rows`` (ascending; row ``j`` of ``chi2`` is ``rows[j]``'s);
        returns the rows updated (all).

        One compiled pass per row (:func:`_bayes_rows`); a row whose normaliser is not finite (which cannot
        happen for a prior with a positive entry and finite chi-squares) gets scipy's own answer (its C99 edge
        cases), as before."""
        rows = rows.astype(np.int64, copy=False)
        bad = np.empty(rows.shape[0], dtype=np.int64)
        eps = float(self.config.epsilon)
        nbad = _bayes_rows(rows, chi2, eps, self.grid.base, self.posterior, self.prior, t, state, event,
                           self.anchor_t, self.anchor_state, bad)
        if nbad:
            bad = bad[:nbad]
            with np.errstate(divide="ignore", invalid="ignore"):       # the values of the C99 edge cases
                log_prior = libm.log(self.prior[rows[bad]])
                log_post = log_prior - 0.5 * chi2[bad]
                log_post -= logsumexp(log_post, axis=-1, keepdims=True)
                post = libm.exp(log_post)
            _store(rows[bad], post, _sum(post, axis=-1), eps, self.grid.base, self.posterior, self.prior, t,
                   state, event, self.anchor_t, self.anchor_state)
        return rows

    # ------------------------------------------------------------------ a batch of one
    def update_one(self, t: float, state: np.ndarray, sigma: np.ndarray) -> tuple[int, float, float]:
        """:meth:`update` of a batch of one CT filter, its work arrays kept between calls.

        ``t`` a float, ``state`` and ``sigma`` ``(1, 4)`` float arrays (read, not kept).  The same kernels
        (:func:`_ct_front`, :meth:`_bayes`) and numpy calls on the same values as :meth:`update`, so the
        same posterior, prior and anchor bit for bit (tested); what it saves is the per-call allocation and
        argument conversion.  Returns ``(event code, dt, min_chi2)`` as Python numbers.
        """
        if self.size != 1 or not self._ct or self.innovation is not None:
            raise ValueError("update_one needs a batch of one CT filter without innovation noise")
        b = self._one
        if b is None:
            b = self._one = _OneBuffers(len(self.grid), state.shape[1])
        b.t[0] = t
        b.min_chi2[0] = np.nan
        coef, which = self._front_coefficients(b.t, b.live)
        rows = _ct_front(b.t, state, sigma, b.live, float(self.config.max_gap), float(self.config.mismatch_chi2),
                         self.grid.base, coef, which, b.event, b.dt, b.min_chi2, self.posterior, self.prior,
                         self.anchor_t, self.anchor_state, self.has_anchor, b.chi2)
        if rows.size:
            self._bayes(rows, b.chi2, b.t, state, b.event)
        return int(b.event[0]), float(b.dt[0]), float(b.min_chi2[0])


class _OneBuffers:
    """Work arrays of :meth:`BatchGridFilter.update_one` (a batch of one, ``K`` grid points)."""

    def __init__(self, k: int, n_state: int) -> None:
        self.t = np.empty(1)
        self.live = np.ones(1, dtype=np.bool_)
        self.event = np.empty(1, dtype=np.int8)
        self.dt = np.empty(1)
        self.min_chi2 = np.empty(1)
        self.chi2 = np.empty((1, k))


class GridBayesFilter:
    """Categorical Bayes filter over a fixed input grid: one vehicle (a :class:`BatchGridFilter` of one).

    Parameters
    ----------
    model : VehicleModel
    grid : InputGrid
    config : FilterConfig
    """

    def __init__(self, model: VehicleModel, grid: InputGrid, config: FilterConfig | None = None) -> None:
        self.model = model
        self.grid = grid
        self.config = FilterConfig() if config is None else config
        self.batch = BatchGridFilter(model, grid, self.config, vehicles=1)

    def __repr__(self) -> str:
        return f"GridBayesFilter(model={self.model!r}, grid={len(self.grid)} points, config={self.config!r})"

    @property
    def posterior(self) -> np.ndarray:
        """``(K,)`` posterior of the last update (before the epsilon mix)."""
        return self.batch.posterior[0]

    @property
    def prior(self) -> np.ndarray:
        """``(K,)`` prior of the next measurement."""
        return self.batch.prior[0]

    @property
    def _anchor_t(self) -> float | None:
        return float(self.batch.anchor_t[0]) if self.batch.has_anchor[0] else None

    @property
    def _anchor_state(self) -> np.ndarray | None:
        return self.batch.anchor_state[0].copy() if self.batch.has_anchor[0] else None

    def reset(self) -> None:
        """Forget the anchor measurement and return to ``p0``."""
        self.batch.reset()

    def update(self, t: float, state, noise=None) -> FilterUpdate:
        """Process the measurement ``state`` (model coordinates) taken at time ``t``.

        Parameters
        ----------
        t : float
            Measurement time (s).
        state : array_like
            ``(n_state,)`` measured model state.
        noise : array_like, optional
            ``(n_state,)`` standard deviations for this measurement.

        Returns
        -------
        FilterUpdate
        """
        state = np.asarray(state, dtype=float).reshape(1, -1)
        if state.shape[1] != self.batch.anchor_state.shape[1]:
            raise ValueError(f"expected a state of {self.batch.anchor_state.shape[1]} components")
        sigma = None if noise is None else np.asarray(noise, dtype=float).reshape(1, -1)
        out = self.batch.update(np.array([t], dtype=float), state, sigma)
        code = int(out.event[0])
        dt, mc = float(out.dt[0]), float(out.min_chi2[0])
        extra = {}
        if code in (EV_NOT_LATER, EV_GAP, EV_RESIDUAL, EV_MISMATCH, EV_UPDATED):
            extra["dt"] = dt
        if code in (EV_MISMATCH, EV_UPDATED):
            extra["min_chi2"] = mc
        return FilterUpdate(EVENT_OF_CODE[code], event_reason(code, dt, mc, self.config),
                            self.batch.posterior[0].copy(), self.batch.prior[0].copy(), **extra)

    def mode(self) -> np.ndarray:
        """Grid point of highest posterior weight."""
        return self.grid.points[int(np.argmax(self.posterior))]

    def mean(self) -> np.ndarray:
        """Posterior mean of the input."""
        return self.posterior @ self.grid.points

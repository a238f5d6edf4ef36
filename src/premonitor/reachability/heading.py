"""Sound support functions of turn-drift heading paths by dynamic programming (issue 11).

A vehicle that moves at unit speed with turn rate ``Omega`` (rad/s), constant over each step
of ``h`` seconds and changed by at most ``drift`` between steps, moves in step ``i`` by
``h sinc(a_i / 2) (cos, sin)(psi_{i-1} + a_i / 2)`` with ``a_i = h Omega_{i-1}`` and heading
``psi_i = psi_{i-1} + a_i`` (the exact constant-turn chord).  For ``r`` steps from turn rate
``Omega`` the value::

    Phi_r(alpha, Omega) = sup over drift sequences of  sum_{i=1..r} h sinc(a_i / 2) cos(alpha + psi_{i-1} + a_i / 2)

is the support function, in the direction at angle ``-alpha``, of the unit-speed positions
reachable in ``r`` steps.  It obeys the dynamic program::

    Phi_r(alpha, Omega) = h sinc(h Omega / 2) cos(alpha + h Omega / 2) + sup_{|u| <= 1} Phi_{r-1}(alpha + h Omega, Omega + drift u)

:class:`TurnDriftSupport` solves it on cells, not points, so every value is an upper bound:
the heading circle is cut into ``alpha_cells`` cells of width ``dA = 2 pi / alpha_cells`` and the turn
rate into rows of width ``dO >= drift / rows_per_drift`` (``rows_per_drift dO >= drift``,
checked in exact rational arithmetic), so that one drift step moves a row onto exactly
``rows_per_drift`` rows either side.  For a cell ``A x O``:

- the reward is bounded over the whole cell (the sinc over the row's turn rates, the cosine
  over ``A + h O / 2``, sup taken exactly, padded by ``1e-13``);
- the successors ``{alpha + h Omega} x {Omega + drift u}`` lie in the alpha cells
  ``i + floor(h o / dA) .. i + 1 + floor(h (o + dO) / dA)`` (margins of ``1e-7`` cells) times
  rows ``k - K .. k + K``; the value is the reward plus the largest successor value;
- rows beyond the table are ``+inf`` (no bound), so a table too small is never unsound;
- every layer adds ``1e-13 + 1e-15 |Phi|`` for the rounding of the sum.

By induction ``Phi_r^cell >= sup over the cell of Phi_r``.  The error is discretisation
only: a heading blur of about ``2 dA + h dO`` per step, i.e. at the defaults
(``alpha_cells`` 8192, 16 rows per drift) ``Phi_15`` is at most about 0.12 m per 1 m/s of
speed above the exact value (measured: ``benchmarks/bench_reach_tightness.py``).

:class:`SplitTurnDriftSupport` splits the paths by the turn rate a few steps before the end, so
that :func:`split_drift_position_support` can bound the terms of the CT model's position jointly
per class (the largest class sum), not each over all paths.

Only the columns (all rows, every layer) at the query angles are kept.  The whole DP costs
about a second per 8192 x 1000 cells and 15 layers; results are cached per process.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache

import numpy as np
from scipy.ndimage import maximum_filter1d

from premonitor import libm

_TWO_PI = 2.0 * math.pi


def sup_cos(phi_lo: np.ndarray, phi_hi: np.ndarray, theta: np.ndarray | float = 0.0) -> np.ndarray:
    """``sup cos(phi - theta)`` over ``phi`` in ``[phi_lo, phi_hi]`` (broadcast), exact up to rounding."""
    width = phi_hi - phi_lo
    t = np.mod(theta - phi_lo, _TWO_PI)
    inside = (width >= _TWO_PI) | (t <= width)
    ends = np.maximum(np.cos(phi_lo - theta), np.cos(phi_hi - theta))
    return np.where(inside, 1.0, ends)


def sup_abs_cos_sin(phi_lo: np.ndarray, phi_hi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``sup |cos(phi - theta)| + |sin(phi - theta)|`` over ``phi`` in ``[phi_lo, phi_hi]``."""
    best = None
    for m in range(4):
        # |c| + |s| of alpha = theta - phi is sqrt 2 max_m cos(alpha - pi/4 - m pi/2) = cos(phi - (theta - pi/4 - m pi/2))
        v = sup_cos(phi_lo, phi_hi, theta - np.pi / 4 - m * np.pi / 2)
        best = v if best is None else np.maximum(best, v)
    return math.sqrt(2.0) * best


def _row_window_max(x: np.ndarray, K: int) -> np.ndarray:
    """``out[k] = max(x[k - K .. k + K])`` along axis 0, ``+inf`` where the window leaves the array."""
    n = x.shape[0]
    pad = np.full((n + 2 * K,) + x.shape[1:], np.inf)
    pad[K:K + n] = x
    span, acc = 1, pad                   # acc[k] = max(pad[k .. k + span - 1])
    while 2 * span <= 2 * K + 1:
        acc = np.maximum(acc[: len(acc) - span], acc[span:])
        span *= 2
    rest = 2 * K + 1 - span              # cover the remaining rows with a second, shifted window
    if rest > 0:
        return np.maximum(acc[:n], acc[rest:rest + n])
    return acc[:n].copy()


def _rows(n_rows: int, half_rows: int, dO: float) -> tuple[np.ndarray, np.ndarray]:
    """Turn-rate rows ``[(k - half_rows) dO, (k - half_rows + 1) dO]``, rounded outward."""
    o_lo = (np.arange(n_rows) - half_rows) * dO
    return np.nextafter(o_lo, -np.inf), np.nextafter(o_lo + dO, np.inf)


def _query_cells(angles: np.ndarray, dA: float, M: int) -> tuple[np.ndarray, np.ndarray]:
    """Heading cells within ``1e-9`` of each angle (two where an angle is on a cell edge)."""
    a = np.mod(angles, _TWO_PI)
    return (np.floor((a - 1e-9) / dA).astype(np.int64) % M, np.floor((a + 1e-9) / dA).astype(np.int64) % M)


def _reward(h: float, M: int, o_lo: np.ndarray, o_hi: np.ndarray) -> np.ndarray:
    """``(rows, M)``: upper bounds of ``h sinc(h Omega / 2) cos(alpha + h Omega / 2)`` over each cell."""
    dA = _TWO_PI / M
    half_lo = np.where((o_lo <= 0) & (o_hi >= 0), 0.0, np.minimum(np.abs(o_lo), np.abs(o_hi))) * (0.5 * h)
    half_hi = np.maximum(np.abs(o_lo), np.abs(o_hi)) * (0.5 * h)
    sinc_max = np.minimum(_sinc(half_lo) + 1e-15, 1.0)[:, None]
    sinc_min = np.maximum(_sinc(half_hi) - 1e-15, 0.0)[:, None]
    a_lo = np.arange(M) * dA
    c_lo = a_lo[None, :] + (0.5 * h * o_lo)[:, None] - 1e-12
    c_hi = a_lo[None, :] + dA + (0.5 * h * o_hi)[:, None] + 1e-12
    cmax = np.minimum(sup_cos(c_lo, c_hi) + 1e-15, 1.0)
    del c_lo, c_hi
    return h * np.where(cmax >= 0, sinc_max * cmax, sinc_min * cmax) + 1e-13


def _run_dp(h: float, M: int, o_lo: np.ndarray, o_hi: np.ndarray, K: int, layers: int,
            q_lo: np.ndarray, q_hi: np.ndarray) -> np.ndarray:
    """The cell dynamic program (module docstring); ``(layers + 1, n_queries, rows)`` values at the query cells."""
    dA = _TWO_PI / M
    n_rows = len(o_lo)
    reward = _reward(h, M, o_lo, o_hi)
    # successor alpha cells of row k: i + s_lo[k] .. i + s_lo[k] + L - 1
    s_lo = np.floor(h * o_lo / dA - 1e-7).astype(np.int64)
    s_hi = 1 + np.floor(h * o_hi / dA + 1e-7).astype(np.int64)
    span = int((s_hi - s_lo).max()) + 1
    start = np.mod(s_lo, M)
    out = np.zeros((layers + 1, len(q_lo), n_rows))
    prev = None
    ext = np.empty((n_rows, 2 * M + span))
    for r in range(1, layers + 1):
        if prev is None:
            cur = reward
        else:
            # rows within (r - 1) K of the table's edge see +inf successors: only the band between is computed
            b0, b1 = (r - 1) * K, n_rows - (r - 1) * K
            cur = np.full_like(reward, np.inf)
            if b1 > b0:
                n_b = b1 - b0
                best = _row_window_max(prev[b0 - K:b1 + K], K)[K:K + n_b]     # rows k - K .. k + K
                e = ext[:n_b]
                e[:, :M] = best
                e[:, M:2 * M] = best
                e[:, 2 * M:] = best[:, :span]
                del best
                win = e[:, : 2 * M].copy()                # win[:, c] = max of best[:, c .. c + span - 1] (mod M)
                for t in range(1, span):
                    np.maximum(win, e[:, t:t + 2 * M], out=win)
                for k in range(b0, b1):                   # row k's successors start at column i + s_lo[k]
                    np.add(reward[k], win[k - b0, start[k]:start[k] + M], out=cur[k])
                band = cur[b0:b1]
                band += 1e-13 + 1e-15 * np.abs(band)
        out[r] = np.maximum(cur[:, q_lo], cur[:, q_hi]).T
        prev = cur
    return out


def _sinc(x: np.ndarray) -> np.ndarray:
    safe = np.where(x == 0, 1.0, x)
    return np.where(x == 0, 1.0, np.sin(safe) / safe)


class TurnDriftSupport:
    """Upper bounds of ``Phi_r(alpha, Omega)`` (module docstring) at chosen angles, every turn-rate row.

    Parameters
    ----------
    h : float
        Step (s).
    drift : float
        Largest change of the turn rate between steps (rad/s), > 0.
    omega_max : float
        The table covers turn rates in ``[-omega_max, omega_max]``; beyond it the bound is ``inf``.
    layers : int
        Largest number of steps ``r``.
    angles : array_like
        Angles ``alpha`` (rad, any real) at which the columns are kept.
    alpha_cells, rows_per_drift : int
        Resolution (heading cells around the circle; turn-rate rows per drift).

    Attributes
    ----------
    columns : ndarray ``(layers + 1, n_angles, n_rows)``
        ``columns[r, j, k] >= sup Phi_r(alpha, Omega)`` over ``alpha`` within ``1e-9`` of
        ``angles[j]`` and ``Omega`` in row ``k`` (``columns[0] = 0``).
    """

    def __init__(self, h: float, drift: float, omega_max: float, layers: int, angles,
                 alpha_cells: int = 8192, rows_per_drift: int = 16) -> None:
        if not (h > 0 and drift > 0 and omega_max >= 0 and layers >= 1):
            raise ValueError("need h > 0, drift > 0, omega_max >= 0, layers >= 1")
        if h * (omega_max + drift) >= math.pi:
            raise ValueError("a step's turn must stay below pi")
        self.h, self.drift, self.layers = float(h), float(drift), int(layers)
        K = int(rows_per_drift)
        dO = float(np.nextafter(drift / K, np.inf))
        while Fraction(dO) * K < Fraction(float(drift)):         # exact: K rows span at least one drift
            dO = float(np.nextafter(dO, np.inf))
        self.K, self.dO = K, dO
        half_rows = int(math.ceil(omega_max / dO)) + 1
        self.k0 = half_rows                                         # row k: [(k - k0) dO, (k - k0 + 1) dO]
        n_rows = 2 * half_rows
        M = int(alpha_cells)
        dA = _TWO_PI / M
        self.M, self.dA = M, dA
        self.angles = np.mod(np.asarray(angles, dtype=float).ravel(), _TWO_PI)
        o_lo, o_hi = _rows(n_rows, half_rows, dO)
        self.omega_low, self.omega_high = o_lo, o_hi
        q_lo, q_hi = _query_cells(self.angles, dA, M)
        cols = _run_dp(h, M, o_lo, o_hi, K, self.layers, q_lo, q_hi)     # (layers + 1, n_angles, rows)
        self.columns = cols

    def rows(self, omega_low: np.ndarray, omega_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows ``(k_lo, k_hi)`` covering ``[omega_low, omega_high]`` (``-1`` / ``n_rows`` where beyond the table)."""
        n = self.columns.shape[2]
        k_lo = np.floor(np.asarray(omega_low, dtype=float) / self.dO - 1e-7).astype(np.int64) + self.k0
        k_hi = np.floor(np.asarray(omega_high, dtype=float) / self.dO + 1e-7).astype(np.int64) + self.k0
        return np.clip(k_lo, -1, n), np.clip(k_hi, -1, n)

    def window_max(self, r: int, half_width: int, angles=slice(None)) -> np.ndarray:
        """``(n_angles, n_rows)``: the largest ``columns[r]`` over rows ``k - half_width .. k + half_width``
        (at the angles ``angles`` indexes, all by default)."""
        c = self.columns[r][angles]
        if half_width <= 0:
            return c
        return maximum_filter1d(c, size=2 * half_width + 1, axis=1, mode="constant", cval=np.inf)


@lru_cache(maxsize=8)
def _cached(h: float, drift: float, omega_max: float, layers: int, angles: bytes,
            alpha_cells: int, rows_per_drift: int) -> TurnDriftSupport:
    return TurnDriftSupport(h, drift, omega_max, layers, np.frombuffer(angles), alpha_cells, rows_per_drift)


def turn_drift_support(h: float, drift: float, omega_max: float, layers: int, angles,
                       alpha_cells: int = 8192, rows_per_drift: int = 16) -> TurnDriftSupport:
    """A :class:`TurnDriftSupport`, cached per process (``omega_max`` rounded up to 0.05 rad/s, ``layers`` to 16)."""
    return _cached(*_key(h, drift, omega_max, layers, angles, alpha_cells, rows_per_drift))


def _key(h, drift, omega_max, layers, angles, alpha_cells, rows_per_drift) -> tuple:
    omega_max = math.ceil(max(omega_max, 0.0) / 0.05 + 1e-9) * 0.05
    layers = max(16, int(math.ceil(layers / 8)) * 8)
    a = np.ascontiguousarray(np.asarray(angles, dtype=float).ravel())
    return float(h), float(drift), float(omega_max), layers, a.tobytes(), int(alpha_cells), int(rows_per_drift)


def drift_position_support(step: int, low: np.ndarray, high: np.ndarray, omega0: np.ndarray,
                           directions: np.ndarray, h: float, drift: float, velocity_disturbance: float,
                           alpha_cells: int = 8192, rows_per_drift: int = 16,
                           subset: np.ndarray | None = None) -> np.ndarray:
    """Sound upper bounds ``(B, D)`` on ``d . position`` after step ``step`` (0-based) of Ex. 5.1's CT model.

    The model: position ``p``, velocity ``v`` (fixed frame), turn rate ``Omega``; each step
    moves ``p`` by the constant-turn chord of ``v`` over ``h``, turns ``v`` by ``h Omega``,
    then adds ``w`` in ``[-W, W]^2`` (fixed frame) to ``v`` and ``drift u``, ``|u| <= 1``, to
    ``Omega``.  ``low``, ``high`` ``(B, 4)``: the initial box of ``(x, vx, y, vy)``;
    ``omega0`` ``(B,)`` the initial turn rates (points); ``directions`` ``(D, 2)`` unit vectors.

    With ``n = step + 1`` steps and ``v_0 = (vx, vy)``, the position is linear in ``p_0``,
    ``v_0`` and the ``w_j`` for each turn sequence::

        d . p_n = d . p_0 + vx A(d) + vy A(d rotated by -pi/2) + sum_{j=1}^{n-1} mu_j . w_j

    where ``A`` is the unit-speed path sum of :class:`TurnDriftSupport` from ``Omega_0``
    (``alpha = -theta``, ``d = (cos theta, sin theta)``), and ``mu_j . w_j <= W |mu_j|_1 =
    W sqrt 2 max_m (a unit-speed path sum from time j at angle pi/4 + m pi/2 - theta)`` with
    ``Omega_j`` anywhere in ``Omega_0 +- j drift``.  Each term is bounded by its own supremum
    over the turn sequences (each term's own heading path stays coupled over time, which the
    sector bound of :mod:`premonitor.models.ctheading` does not; the terms are decoupled from
    each other), and ``vx``, ``vy`` at the box's ends.  The sum is padded by ``1e-9`` of its
    magnitude.  With ``subset`` (indices into ``directions``), only those directions are bounded
    (``(B, len(subset))``), from the program built for all of ``directions`` (one program per process).
    """
    n = int(step) + 1
    d = np.asarray(directions, dtype=float)
    theta = libm.arctan2(d[:, 1], d[:, 0])
    offsets = np.array([0.0, np.pi / 2, -np.pi / 2] + [np.pi / 4 + m * np.pi / 2 for m in range(4)])
    angles = (offsets[None, :] - theta[:, None]).ravel()             # (D * 7,)
    sel = slice(None)
    if subset is not None:
        subset = np.asarray(subset, dtype=np.int64)
        sel = (subset[:, None] * 7 + np.arange(7)[None]).ravel()
        d = d[subset]
    D = len(d)
    omega0 = np.asarray(omega0, dtype=float).ravel()
    W = float(velocity_disturbance)
    key = _key(h, drift, float(np.max(np.abs(omega0))) + (max(n, 16) + 1) * drift, n, angles, alpha_cells,
               rows_per_drift)
    tds = _cached(*key)
    k_lo, k_hi = tds.rows(omega0, omega0)
    n_rows = tds.columns.shape[2]
    inside = (k_lo >= 0) & (k_hi < n_rows)
    k_lo, k_hi = np.clip(k_lo, 0, n_rows - 1), np.clip(k_hi, 0, n_rows - 1)

    def at(values):   # (n_angles, n_rows) -> (B, D, 7), the larger of the two rows of each omega0
        v = np.maximum(values[:, k_lo], values[:, k_hi])           # (n_angles, B)
        return v.T.reshape(-1, D, 7)

    main = at(tds.columns[n][sel])
    A, Bp, Bm = main[..., 0], main[..., 1], main[..., 2]
    vx_lo, vx_hi = low[:, 1:2], high[:, 1:2]
    total = np.maximum(vx_lo * A, vx_hi * A)                          # vx in [vx_lo, vx_hi], vx_lo >= 0
    inside &= low[:, 1] >= 0
    vy_lo, vy_hi = low[:, 3:4], high[:, 3:4]
    cand = []
    for vy in (vy_lo, vy_hi, np.where((vy_lo <= 0) & (vy_hi >= 0), 0.0, vy_lo)):
        cand.append(np.where(vy >= 0, vy * Bp, -vy * Bm))
    vy_part = np.maximum(np.maximum(cand[0], cand[1]), cand[2])
    total = total + vy_part
    scale = np.abs(vx_hi) * np.abs(A) + np.maximum(np.abs(vy_lo), np.abs(vy_hi)) * (np.abs(Bp) + np.abs(Bm))
    if W > 0:
        for j in range(1, n):
            w = at(tds.window_max(n - j, j * tds.K, sel))[..., 3:].max(axis=2)   # (B, D)
            total = total + W * math.sqrt(2.0) * w
            scale = scale + W * math.sqrt(2.0) * np.abs(w)
    px = np.where(d[None, :, 0] > 0, d[None, :, 0] * high[:, 0:1], d[None, :, 0] * low[:, 0:1])
    py = np.where(d[None, :, 1] > 0, d[None, :, 1] * high[:, 2:3], d[None, :, 1] * low[:, 2:3])
    total = total + px + py
    scale = scale + np.abs(px) + np.abs(py) + 1.0
    total = total + 1e-9 * scale
    return np.where(inside[:, None] & np.isfinite(total), total, np.inf)



def _layer(prev: np.ndarray, reward: np.ndarray, start: np.ndarray, span: int, K: int, lo: int, hi: int,
           fill: float) -> np.ndarray:
    """One step of the cell program for rows ``lo .. hi - 1`` (others ``fill``); successor rows beyond the
    table count as ``+inf``.  Same arithmetic and rounding pad as :func:`_run_dp`."""
    n_rows, M = prev.shape
    cur = np.full_like(prev, fill)
    lo, hi = max(lo, 0), min(hi, n_rows)
    if hi <= lo:
        return cur
    n_b = hi - lo
    src = np.full((n_b + 2 * K, M), np.inf)
    a, b = lo - K, hi + K
    src[max(a, 0) - a: min(b, n_rows) - a] = prev[max(a, 0):min(b, n_rows)]
    best = _row_window_max(src, K)[K:K + n_b]
    e = np.concatenate([best, best, best[:, :span]], axis=1)
    win = e[:, : 2 * M].copy()
    for t in range(1, span):
        np.maximum(win, e[:, t:t + 2 * M], out=win)
    for k in range(lo, hi):
        np.add(reward[k], win[k - lo, start[k]:start[k] + M], out=cur[k])
    band = cur[lo:hi]
    band += 1e-13 + 1e-15 * np.abs(np.where(np.isfinite(band), band, 0.0))
    return cur


class SplitTurnDriftSupport:
    """The program of :class:`TurnDriftSupport` split by the turn rate ``split_layers`` steps before the end.

    For each group ``g`` of ``group_rows`` consecutive turn-rate rows (the groups cover every row),
    ``column(g, r)[j, k]`` bounds ``sup Phi_r(alpha, Omega)`` over the paths from ``(alpha, Omega)``
    (``alpha`` within ``1e-9`` of ``angles[j]``, ``Omega`` in row ``k``) whose turn rate ``r - split_layers``
    steps later lies in group ``g`` (``-inf``: no such path), for ``r > split_layers``; ``full`` holds the
    unsplit columns, as :attr:`TurnDriftSupport.columns`.  Layer ``split_layers`` is the unsplit program
    with the rows outside the group set to ``-inf``; the later layers follow the same cell recursion (a path
    of the class passes only through cells whose values bound the class), so by induction every value is an
    upper bound over its class, and the classes of one start cover all its paths.
    """

    def __init__(self, h: float, drift: float, omega_max: float, layers: int, angles, split_layers: int,
                 group_rows: int, alpha_cells: int = 2048, rows_per_drift: int = 4,
                 omega_query: float | None = None) -> None:
        omega_query = omega_max if omega_query is None else float(omega_query)
        if not (h > 0 and drift > 0 and omega_max >= 0 and 1 <= split_layers < layers and group_rows >= 1):
            raise ValueError("need h > 0, drift > 0, omega_max >= 0, 1 <= split_layers < layers, group_rows >= 1")
        if h * (omega_max + drift) >= math.pi:
            raise ValueError("a step's turn must stay below pi")
        K = int(rows_per_drift)
        dO = float(np.nextafter(drift / K, np.inf))
        while Fraction(dO) * K < Fraction(float(drift)):
            dO = float(np.nextafter(dO, np.inf))
        self.h, self.drift, self.layers, self.split_layers, self.K, self.dO = float(h), float(drift), int(layers), \
            int(split_layers), K, dO
        half_rows = int(math.ceil(omega_max / dO)) + 1
        self.k0, n_rows, M = half_rows, 2 * half_rows, int(alpha_cells)
        dA = _TWO_PI / M
        self.angles = np.mod(np.asarray(angles, dtype=float).ravel(), _TWO_PI)
        o_lo, o_hi = _rows(n_rows, half_rows, dO)
        self.omega_low, self.omega_high = o_lo, o_hi
        q_lo, q_hi = _query_cells(self.angles, dA, M)
        reward = _reward(h, M, o_lo, o_hi)
        s_lo = np.floor(h * o_lo / dA - 1e-7).astype(np.int64)
        s_hi = 1 + np.floor(h * o_hi / dA + 1e-7).astype(np.int64)
        span = int((s_hi - s_lo).max()) + 1
        start = np.mod(s_lo, M)

        def at(cur, b0=0, b1=None):      # query columns of rows b0 .. b1 - 1: (n_angles, rows)
            cur = cur[b0:b1]
            return np.maximum(cur[:, q_lo], cur[:, q_hi]).T

        full = np.zeros((self.layers + 1, len(q_lo), n_rows))
        cur = reward
        full[1] = at(cur)
        for r in range(2, self.layers + 1):
            cur = _layer(cur, reward, start, span, K, 0, n_rows, np.inf)
            full[r] = at(cur)
            if r == self.split_layers:
                split = cur
        if self.split_layers == 1:
            split = reward
        self.full = full
        G = int(group_rows)
        self.group_starts = np.arange(0, n_rows, G)
        self.group_ends = np.minimum(self.group_starts + G, n_rows)
        reach_all = (self.layers - self.split_layers) * K
        # group g's values are -inf outside rows [g0 - reach, g1 + reach): only that band is stored
        self.band_starts = np.maximum(self.group_starts - reach_all, 0)
        self.band_ends = np.minimum(self.group_ends + reach_all, n_rows)
        self._bands = []
        # groups no path from |Omega| <= omega_query reaches within layers - split_layers steps are not computed
        # (their columns are +inf: no bound, never unsound)
        limit = omega_query + (self.layers - self.split_layers + 1) * drift
        self.computed = (o_hi[self.group_starts] >= -limit) & (o_lo[self.group_ends - 1] <= limit)
        for g0, g1, b0, b1, c in zip(self.group_starts, self.group_ends, self.band_starts, self.band_ends,
                                     self.computed):
            if not c:
                self._bands.append(None)
                continue
            cur = np.full_like(split, -np.inf)
            cur[g0:g1] = split[g0:g1]
            band = np.empty((self.layers - self.split_layers + 1, len(q_lo), b1 - b0))
            band[0] = at(cur, b0, b1)
            for r in range(self.split_layers + 1, self.layers + 1):
                reach = (r - self.split_layers) * K
                cur = _layer(cur, reward, start, span, K, g0 - reach, g1 + reach, -np.inf)
                band[r - self.split_layers] = at(cur, b0, b1)
            self._bands.append(band)

    def column(self, group: int, r: int, angles=slice(None)) -> np.ndarray:
        """``(n_angles, n_rows)``: the bounds over the paths of class ``group`` after ``r >= split_layers`` steps
        (at the angles ``angles`` indexes, all by default)."""
        if not self.split_layers <= r <= self.layers:
            raise ValueError("r must be in split_layers .. layers")
        n_a = len(self.angles[angles])
        if not self.computed[group]:
            return np.full((n_a, self.full.shape[2]), np.inf)
        out = np.full((n_a, self.full.shape[2]), -np.inf)
        out[:, self.band_starts[group]:self.band_ends[group]] = self._bands[group][r - self.split_layers][angles]
        return out

    def rows(self, omega_low, omega_high):
        """As :meth:`TurnDriftSupport.rows`."""
        n = self.full.shape[2]
        k_lo = np.floor(np.asarray(omega_low, dtype=float) / self.dO - 1e-7).astype(np.int64) + self.k0
        k_hi = np.floor(np.asarray(omega_high, dtype=float) / self.dO + 1e-7).astype(np.int64) + self.k0
        return np.clip(k_lo, -1, n), np.clip(k_hi, -1, n)


@lru_cache(maxsize=6)
def _cached_split(h, drift, omega_max, layers, angles, split_layers, group_rows, alpha_cells, rows_per_drift):
    return SplitTurnDriftSupport(h, drift, omega_max, layers, np.frombuffer(angles), split_layers, group_rows,
                                 alpha_cells, rows_per_drift, omega_query=omega_max - 17 * drift)


def split_drift_position_support(step: int, low: np.ndarray, high: np.ndarray, omega0: np.ndarray,
                                 directions: np.ndarray, h: float, drift: float, velocity_disturbance: float,
                                 split_layers: int = 5, group_rows: int = 4, alpha_cells: int = 2048,
                                 rows_per_drift: int = 4, subset: np.ndarray | None = None) -> np.ndarray:
    """:func:`drift_position_support` with the terms coupled through the turn rate at one time.

    With ``n = step + 1 > split_layers`` steps, the turn sequences are split into classes by the group
    of rows holding ``Omega_t``, ``t = n - split_layers``.  Within a class every term is bounded by its
    supremum over the class (:class:`SplitTurnDriftSupport`): the initial velocity's and the disturbances
    ``w_j``, ``j < t`` (their paths pass time ``t``), by the split columns; ``w_j``, ``j >= t``, by the
    unsplit columns over the rows within ``(j - t) drift`` of the group.  The bound is the largest class
    sum (a sup of sums is at most the largest class's sum of sups), padded like
    :func:`drift_position_support`; ``inf`` where ``n <= split_layers`` or beyond the table.  ``subset``
    as in :func:`drift_position_support`.
    """
    n = int(step) + 1
    d = np.asarray(directions, dtype=float)
    B = len(np.asarray(omega0).ravel())
    cols = np.arange(len(d)) if subset is None else np.asarray(subset, dtype=np.int64)
    if n <= split_layers:
        return np.full((B, len(cols)), np.inf)
    theta = libm.arctan2(d[:, 1], d[:, 0])
    D = len(theta)
    offsets = np.array([0.0, np.pi / 2, -np.pi / 2] + [np.pi / 4 + m * np.pi / 2 for m in range(4)])
    angles = np.ascontiguousarray((offsets[None, :] - theta[:, None]).ravel())
    omega0 = np.asarray(omega0, dtype=float).ravel()
    W = float(velocity_disturbance)
    omega_max = math.ceil((float(np.max(np.abs(omega0))) + 17 * drift) / 0.05 + 1e-9) * 0.05
    layers = max(15, n)
    s = _cached_split(float(h), float(drift), float(omega_max), layers, angles.tobytes(), int(split_layers),
                      int(group_rows), int(alpha_cells), int(rows_per_drift))
    n_rows = s.full.shape[2]
    k_lo, k_hi = s.rows(omega0, omega0)
    inside = (k_lo >= 0) & (k_hi < n_rows) & (low[:, 1] >= 0)
    k_lo, k_hi = np.clip(k_lo, 0, n_rows - 1), np.clip(k_hi, 0, n_rows - 1)
    t = n - int(split_layers)
    K = s.K

    vx_lo, vx_hi = low[:, 1:2], high[:, 1:2]
    vy_lo, vy_hi = low[:, 3:4], high[:, 3:4]
    d = d[cols]
    px = np.where(d[None, :, 0] > 0, d[None, :, 0] * high[:, 0:1], d[None, :, 0] * low[:, 0:1])
    py = np.where(d[None, :, 1] > 0, d[None, :, 1] * high[:, 2:3], d[None, :, 1] * low[:, 2:3])
    best = np.full((B, len(cols)), -np.inf)
    # Omega_0 that can reach group g by time t (|Omega_t - Omega_0| <= t drift; 1e-9 covers the rounding): only
    # those starts have paths in class g, the others are left out of its sum (no path of theirs is in it)
    g_lo = s.omega_low[s.group_starts] - t * drift - 1e-9
    g_hi = s.omega_high[s.group_ends - 1] + t * drift + 1e-9
    for g in range(len(s.group_starts)):
        b = np.flatnonzero((omega0 >= g_lo[g]) & (omega0 <= g_hi[g]))
        if b.size == 0:
            continue

        def at(values):   # (m, n_rows) -> (len(b), m), the larger of the two rows of each omega0 (either bounds it)
            return np.maximum(values[:, k_lo[b]], values[:, k_hi[b]]).T

        main, dist, dist_scale = _class_terms(s, g, n, cols, W)
        A, Bp, Bm = at(main[0]), at(main[1]), at(main[2])
        in_class = A > -np.inf                     # the class has paths from this start
        if not in_class.any():
            continue
        v0, v1, w0, w1 = vx_lo[b], vx_hi[b], vy_lo[b], vy_hi[b]
        with np.errstate(invalid="ignore"):        # -inf classes give nan here; they are masked below
            total = np.maximum(v0 * A, v1 * A)
            cand = [np.where(vy >= 0, vy * Bp, -vy * Bm)
                    for vy in (w0, w1, np.where((w0 <= 0) & (w1 >= 0), 0.0, w0))]
            total = total + np.maximum(np.maximum(cand[0], cand[1]), cand[2])
            scale = np.abs(v1) * _fin(A) + np.maximum(np.abs(w0), np.abs(w1)) * (_fin(Bp) + _fin(Bm))
            total = total + at(dist) + px[b] + py[b]
            scale = scale + at(dist_scale) + np.abs(px[b]) + np.abs(py[b]) + 1.0
            total = total + 1e-9 * scale
        best[b] = np.maximum(best[b], np.where(in_class, total, -np.inf))
    return np.where(inside[:, None] & ~np.isnan(best), best, np.inf)


def _fin(x: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(x), np.abs(x), 0.0)


def _class_terms(s: SplitTurnDriftSupport, g: int, n: int, cols: np.ndarray, W: float):
    """Class ``g``'s cell-independent parts for ``n`` steps (cached on ``s``) in the directions ``cols`` (indices
    into the program's directions, ``D = len(cols)``): the initial velocity's three
    columns ``(3, D, n_rows)`` and the disturbances' summed bound ``W sqrt 2 sum_j`` with its magnitude
    ``(D, n_rows)``, ``w_j``, ``j < t``, over ``Omega_j`` within ``j`` drift of the start row, ``j >= t``
    over the rows within ``(j - t)`` drift of the group (:func:`split_drift_position_support`)."""
    cache = s.__dict__.setdefault("_terms", {})
    key = (g, n, cols.tobytes(), W)
    if key in cache:
        return cache[key]
    D = len(cols)
    sel = (cols[:, None] * 7 + np.arange(7)[None]).ravel()
    n_rows = s.full.shape[2]
    K, t = s.K, n - s.split_layers
    main = s.column(g, n, sel).reshape(D, 7, n_rows)[:, :3].transpose(1, 0, 2).copy()
    dist = np.zeros((D, n_rows))
    dist_scale = np.zeros((D, n_rows))
    if W > 0:
        for j in range(1, n):
            if j < t:
                c = s.column(g, n - j, sel).reshape(D, 7, n_rows)[:, 3:].max(axis=1)     # (D, n_rows)
                w = maximum_filter1d(c, size=2 * j * K + 1, axis=1, mode="constant", cval=np.inf)
            else:
                reach = (j - t) * K
                r0, r1 = s.group_starts[g] - reach, s.group_ends[g] + reach   # rows [r0, r1)
                if r0 < 0 or r1 > n_rows:
                    w = np.full((D, 1), np.inf)
                else:
                    w = s.full[n - j][sel, r0:r1].max(axis=1).reshape(D, 7)[:, 3:].max(axis=1)[:, None]
            with np.errstate(invalid="ignore"):
                dist = dist + W * math.sqrt(2.0) * w
            dist_scale = dist_scale + W * math.sqrt(2.0) * _fin(w)
    cache[key] = (main, dist, dist_scale)
    return cache[key]

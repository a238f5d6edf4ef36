"""Resampling a track onto a uniform time grid.

:func:`resample` linearly interpolates positions, velocities and the per-row
sigmas onto ``t0 + k h``.  Linear interpolation of a standard deviation is an
upper bound on the standard deviation of the interpolated value (the triangle
inequality for standard deviations; equality when the errors of the two
neighbours are fully correlated), so the sigmas stay honest.

Gaps: a grid point is interpolated only when the two source rows around it are
at most ``max_gap`` seconds apart.  Grid points inside a longer gap are *marked*
(``gap="nan"``, the default: the row is kept with NaN values, which the monitor
skips, so the grid stays uniform) or *dropped* (``gap="drop"``: the output time
column then jumps by a multiple of ``h`` across the gap).  Either way the gaps
are listed in ``metadata["gaps"]``.  :func:`split_at_gaps` cuts a track into
gap-free pieces instead.
"""

from __future__ import annotations

import math

import numpy as np

from premonitor.io.errors import InputError
from premonitor.io.track import Track

_COLUMNS = ("x", "y", "vx", "vy")


def _clean(track: Track) -> tuple[np.ndarray, dict[str, np.ndarray | None]]:
    """Finite rows only, sorted by time, first of any repeated time kept."""
    cols = {c: getattr(track, c) for c in _COLUMNS}
    ok = np.isfinite(track.t)
    for c in _COLUMNS:
        ok &= np.isfinite(cols[c])
    t = track.t[ok]
    order = np.argsort(t, kind="stable")
    t = t[order]
    keep = np.ones(len(t), dtype=bool)
    keep[1:] = np.diff(t) > 0
    out = {}
    for c in _COLUMNS + ("sigma_position", "sigma_velocity"):
        a = getattr(track, c)
        out[c] = None if a is None else a[ok][order][keep]
    return t[keep], out


def default_max_gap(t: np.ndarray, h: float) -> float:
    """The default interpolation gap limit: ``max(2 h, 3 * median source step)``.

    Parameters
    ----------
    t : numpy.ndarray
        Source times (sorted).
    h : float
        Target step.

    Returns
    -------
    float
    """
    d = np.diff(t)
    d = d[d > 0]
    med = float(np.median(d)) if len(d) else 0.0
    return max(2.0 * h, 3.0 * med)


def resample(track: Track, h: float, t0: float | None = None, *, max_gap: float | None = None,
             gap: str = "nan") -> Track:
    """Linearly interpolate ``track`` onto the uniform grid ``t0 + k h``.

    Parameters
    ----------
    track : Track
        Source track.  Non-finite rows are ignored, rows are sorted by time and
        only the first row of a repeated time is used.
    h : float
        Grid step in seconds (> 0).
    t0 : float, optional
        First grid time; default the first valid source time.  The grid runs up
        to the last source time.  Grid times are rounded to the nanosecond so
        that e.g. ``3 * 0.4`` is written as ``1.2``.
    max_gap : float, optional
        Never interpolate between source rows further apart than this (s).
        Default :func:`default_max_gap`: ``max(2 h, 3 * median source step)``.
    gap : {"nan", "drop"}
        What to do with grid points inside a longer gap: keep them as NaN rows
        (default; the grid stays uniform) or leave them out.

    Returns
    -------
    Track
        The resampled track; ``metadata`` gains ``resample_h``, ``resample_max_gap``
        and ``gaps`` (list of ``[start, end]`` source times of skipped gaps).

    Raises
    ------
    InputError
        If ``h`` is not positive or the track has fewer than two valid rows.
    """
    source = track.name
    if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
        raise InputError(source, f"resample step must be a positive number of seconds, got {h!r}")
    if gap not in ("nan", "drop"):
        raise ValueError(f"gap must be 'nan' or 'drop', got {gap!r}")
    t, cols = _clean(track)
    if len(t) < 2:
        raise InputError(source, f"cannot resample: {len(t)} valid row(s), need at least 2")
    if max_gap is None:
        max_gap = default_max_gap(t, h)
    start = float(t[0]) if t0 is None else float(t0)
    n = int(math.floor((t[-1] - start) / h + 1e-9)) + 1
    if n < 1:
        raise InputError(source, f"resample start t0={start} is after the last row (t={t[-1]})")
    grid = np.round(start + h * np.arange(n), 9)
    # index of the source interval [t[j], t[j+1]] containing each grid time
    j = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 2)
    inside = (grid >= t[0] - 1e-9) & (grid <= t[-1] + 1e-9)
    exact = np.isclose(grid, t[j], rtol=0, atol=1e-9) | np.isclose(grid, t[j + 1], rtol=0, atol=1e-9)
    span = t[j + 1] - t[j]
    valid = inside & ((span <= max_gap) | exact)
    out = {}
    for c, a in cols.items():
        if a is None:
            out[c] = None
            continue
        v = np.interp(grid, t, a)
        v[~valid] = np.nan
        out[c] = v
    big = np.flatnonzero(np.diff(t) > max_gap)
    gaps = [[float(t[i]), float(t[i + 1])] for i in big]
    if gap == "drop":
        keep = valid
        grid = grid[keep]
        out = {c: (None if a is None else a[keep]) for c, a in out.items()}
    meta = dict(track.metadata)
    meta.update(resample_h=float(h), resample_max_gap=float(max_gap), gaps=gaps,
                resample_method="linear interpolation of x, y, vx, vy and sigmas")
    return Track(grid, out["x"], out["y"], out["vx"], out["vy"], out["sigma_position"],
                 out["sigma_velocity"], name=track.name, metadata=meta)


def split_at_gaps(track: Track, max_gap: float) -> list[Track]:
    """Cut ``track`` into pieces wherever consecutive times differ by more than ``max_gap``.

    Rows with a non-finite time or position are dropped first.

    Parameters
    ----------
    track : Track
    max_gap : float
        Largest allowed step inside a piece (s).

    Returns
    -------
    list of Track
        Gap-free pieces in time order (empty list for an empty track).
    """
    ok = np.isfinite(track.t) & np.isfinite(track.x) & np.isfinite(track.y)
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return []
    t = track.t[idx]
    cuts = np.flatnonzero(np.diff(t) > max_gap) + 1
    pieces = []
    for part in np.split(idx, cuts):
        sub = Track(track.t[part], track.x[part], track.y[part], track.vx[part], track.vy[part],
                    None if track.sigma_position is None else track.sigma_position[part],
                    None if track.sigma_velocity is None else track.sigma_velocity[part],
                    track.name, dict(track.metadata))
        pieces.append(sub)
    return pieces

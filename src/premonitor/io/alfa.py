"""Readers for the CMU AirLab ALFA dataset (Keipour, Mousaei, Scherer, IJRR 2021).

Two layouts are read:

* **Sequence files** (castacks/alfa-dataset-tools processed CSVs), one file per ROS
  topic sharing a prefix such as ``carbonZ_2018-07-18-15-53-31_1_engine_failure``.
  :func:`read_alfa_sequence` uses the GPS fix
  (``<prefix>-mavros-global_position-raw-fix.csv``: ``field.latitude``,
  ``field.longitude``, ``field.position_covariance*``) and the GPS velocity
  (``<prefix>-mavros-global_position-raw-gps_vel.csv``: ENU m/s, East =
  ``field.twist.linear.x``, North = ``field.twist.linear.y``).  ``%time`` is
  nanoseconds since the Unix epoch.  Both topics come from the same MAVLink
  GPS_RAW_INT message, so rows pair exactly on ``field.header.stamp``; without
  that column they pair by nearest ``%time`` within ``max_pair_dt``.
* **Merged flights** (FabioCarosi/FaultDetection_ALFA-Dataset): one CSV per
  flight, all topics forward-filled onto a 20 Hz grid, ``%time`` a wall-clock
  string ``YYYY-mm-dd HH:MM:SS.fff`` (UTC, as the sequence files' epoch times
  show).  Velocity only (``field.twist.linear.x``/``.y``, the autopilot's ENU
  local-position velocity, updating at ~4 Hz): :func:`read_alfa_merged` drops
  the forward-filled repeats and integrates for positions.

Frames: ENU throughout (x east, y north), the ROS/mavros convention.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import numpy as np

from premonitor.io._common import (check_latlon, column, full_sigma, read_csv_table, reference,
                                   require_increasing)
from premonitor.io.errors import InputError
from premonitor.io.geodesy import PROJECTION, geodetic_to_enu
from premonitor.io.track import Track

FIX_SUFFIX = "-mavros-global_position-raw-fix.csv"
VEL_SUFFIX = "-mavros-global_position-raw-gps_vel.csv"
FAILURE_GLOB = "-failure_status-*.csv"

#: GPS velocity standard deviation assumed for ALFA (m/s): u-blox-class receivers
#: quote ~0.05-0.3 m/s speed accuracy; 0.2 m/s sits in that range.
ALFA_SIGMA_VELOCITY = 0.2
#: Used when a fix row carries no covariance (covariance type 0, "unknown").
ALFA_SIGMA_POSITION_FALLBACK = 2.0
#: Merged flights: the velocity is the autopilot's EKF estimate (smooth), and
#: positions come from integrating it, so step-to-step position noise is the
#: integration error plus velocity noise times the step.
ALFA_MERGED_SIGMA_POSITION = 0.3
ALFA_MERGED_SIGMA_VELOCITY = 0.2

_MERGED_TIME_FORMATS = ("%Y-%m-%d %H:%M:%S.%f", "%Y-%m-%d %H:%M:%S")


def find_alfa_sequence(path: str | Path) -> tuple[Path, Path]:
    """Locate the GPS fix and GPS velocity files of an ALFA sequence.

    Parameters
    ----------
    path : str or pathlib.Path
        The sequence directory (it must hold exactly one sequence prefix), or any
        one file of the sequence (``<prefix>-<topic>.csv``); the prefix is the
        file name up to ``-mavros-`` or ``-failure_status-``.

    Returns
    -------
    fix, vel : pathlib.Path
        The ``...-raw-fix.csv`` and ``...-raw-gps_vel.csv`` files.

    Raises
    ------
    InputError
        If no sequence (or more than one in a directory) is found, or the
        velocity file of the prefix is missing.
    """
    path = Path(path)
    source = str(path)
    if path.is_dir():
        fixes = sorted(path.glob("*" + FIX_SUFFIX))
        if not fixes:
            raise InputError(source, f"no ALFA sequence here (no *{FIX_SUFFIX} file)")
        if len(fixes) > 1:
            names = ", ".join(f.name[: -len(FIX_SUFFIX)] for f in fixes)
            raise InputError(source, f"several ALFA sequences ({names}); name one of their files")
        prefix = fixes[0].name[: -len(FIX_SUFFIX)]
        folder = path
    else:
        if not path.exists():
            raise InputError(source, "file not found")
        name = path.name
        cut = [name.find(m) for m in ("-mavros-", "-failure_status-") if m in name]
        if not cut:
            raise InputError(source, "not an ALFA sequence file name (expected '<prefix>-mavros-<topic>.csv')")
        prefix = name[: min(cut)]
        folder = path.parent
    fix = folder / (prefix + FIX_SUFFIX)
    vel = folder / (prefix + VEL_SUFFIX)
    for f, what in ((fix, "GPS fix"), (vel, "GPS velocity")):
        if not f.is_file():
            raise InputError(source, f"ALFA sequence {prefix!r}: {what} file {f.name} not found")
    return fix, vel


def _ns_times(header, rows, name, source) -> np.ndarray:
    k = header.index(name)
    out = np.empty(len(rows), dtype=np.int64)
    for i, (line, f) in enumerate(rows):
        text = f[k].strip()
        try:
            out[i] = int(text)
        except ValueError:
            raise InputError(source, f"column {name!r}: {text!r} is not an integer nanosecond "
                                     "time since the epoch", line) from None
    return out


def _failure_time(fix: Path, t0_ns: int) -> float | None:
    prefix = fix.name[: -len(FIX_SUFFIX)]
    for f in sorted(fix.parent.glob(prefix + FAILURE_GLOB)):
        try:
            header, rows = read_csv_table(f, ("%time",))
            ns = _ns_times(header, rows, "%time", str(f))
        except InputError:
            continue
        return round(float(ns.min() - t0_ns) * 1e-9, 3)
    return None


def read_alfa_sequence(path: str | Path, *, ref: tuple[float, float] | None = None,
                       sigma_velocity: float = ALFA_SIGMA_VELOCITY,
                       max_pair_dt: float = 0.05, timing: str = "regular") -> Track:
    """Read an ALFA sequence's GPS fixes and GPS velocities as one ENU track.

    Parameters
    ----------
    path : str or pathlib.Path
        The sequence directory or any one file of the sequence (see
        :func:`find_alfa_sequence`).
    ref : (lat, lon), optional
        Tangent-plane reference in degrees; default the first valid fix.
    sigma_velocity : float, optional
        Per-row velocity standard deviation to record (m/s).
    max_pair_dt : float, optional
        When pairing by ``%time`` (no common ``field.header.stamp``), the largest
        time difference (s) between a fix and its velocity row.
    timing : {"regular", "stamp"}, optional
        ``"stamp"``: ``t`` from each fix's ``%time``.  ``"regular"`` (default):
        the GPS samples on a regular clock and ``%time`` adds logging latency
        (in the bundled flight: period 0.199998 s, latency jitter 21 ms std,
        96 ms max), so ``t`` is the least-squares line ``a + b k`` through
        ``%time`` over the fix count ``k`` (from ``field.header.seq`` when
        present, so dropped fixes keep their slot).  With it, differenced
        positions match the GPS velocity to 0.11 m/s RMS instead of 2.1 m/s.
        If the fit is poor (residual std over 0.25 or a residual over 0.75
        periods) the stamps are kept and ``metadata["timing"]`` says why.

    Returns
    -------
    Track
        ``t`` in seconds from the first paired fix (its ``%time``), ``x``/``y``
        the fix projected with :func:`~premonitor.io.geodesy.geodetic_to_enu`,
        ``vx``/``vy`` the GPS velocity (East/North).  ``sigma_position`` is
        ``sqrt(max(cov[0], cov[4]))`` of the fix's ``position_covariance``
        (mavros fills it from the receiver's HDOP), or
        ``ALFA_SIGMA_POSITION_FALLBACK`` where the covariance type is 0.
        ``metadata`` holds the reference, the epoch of ``t = 0``
        (``t0_unix_ns``), the files and, when a ``failure_status`` file is
        present, ``failure_time`` (s on the track's clock).

    Raises
    ------
    InputError
        On missing files or columns, non-numbers, truncated rows, fixes without a
        velocity partner, or no usable fix.
    """
    fix_path, vel_path = find_alfa_sequence(path)
    fsrc, vsrc = str(fix_path), str(vel_path)
    fh, frows = read_csv_table(fix_path, ("%time", "field.latitude", "field.longitude"))
    vh, vrows = read_csv_table(vel_path, ("%time", "field.twist.linear.x", "field.twist.linear.y"))
    ft = _ns_times(fh, frows, "%time", fsrc)
    vt = _ns_times(vh, vrows, "%time", vsrc)
    lat = column(fh, frows, "field.latitude", fsrc)
    lon = column(fh, frows, "field.longitude", fsrc)
    flines = [n for n, _ in frows]
    keep = np.ones(len(frows), dtype=bool)
    if "field.status.status" in fh:  # NavSatStatus: -1 = no fix
        keep &= column(fh, frows, "field.status.status", fsrc) >= 0
    keep &= np.isfinite(lat) & np.isfinite(lon)
    if not keep.any():
        raise InputError(fsrc, "no valid GPS fix (all rows have status 'no fix' or no position)")
    check_latlon(lat[keep], lon[keep], fsrc, [n for n, k in zip(flines, keep) if k])
    vx = column(vh, vrows, "field.twist.linear.x", vsrc)
    vy = column(vh, vrows, "field.twist.linear.y", vsrc)
    # pair each fix with a velocity row
    if "field.header.stamp" in fh and "field.header.stamp" in vh:
        fs = _ns_times(fh, frows, "field.header.stamp", fsrc)
        vs = _ns_times(vh, vrows, "field.header.stamp", vsrc)
        lookup = {int(s): i for i, s in enumerate(vs)}
        partner = np.array([lookup.get(int(s), -1) for s in fs])
        how = "field.header.stamp (exact)"
    else:
        order = np.argsort(vt)
        vts = vt[order]
        k = np.clip(np.searchsorted(vts, ft), 1, len(vts) - 1) if len(vts) > 1 else np.zeros(len(ft), int)
        cand = np.stack([k - 1, k]) if len(vts) > 1 else np.stack([k, k])
        d = np.abs(vts[cand] - ft)
        best = cand[np.argmin(d, axis=0), np.arange(len(ft))]
        ok = np.abs(vts[best] - ft) <= max_pair_dt * 1e9
        partner = np.where(ok, order[best], -1)
        how = f"nearest %time within {max_pair_dt} s"
    unpaired = keep & (partner < 0)
    keep &= partner >= 0
    if not keep.any():
        raise InputError(fsrc, f"no GPS fix has a velocity row in {vel_path.name} (paired by {how})")
    idx = np.flatnonzero(keep)
    pidx = partner[idx]
    require_increasing(ft[idx].astype(float), fsrc, [flines[i] for i in idx])
    lat0, lon0 = reference(lat[idx], lon[idx], ref)
    x, y = geodetic_to_enu(lat[idx], lon[idx], lat0, lon0)
    # position sigma from the covariance diagonal
    sig = np.full(len(idx), ALFA_SIGMA_POSITION_FALLBACK)
    if "field.position_covariance0" in fh and "field.position_covariance4" in fh:
        c0 = column(fh, frows, "field.position_covariance0", fsrc, allow_empty=True)[idx]
        c4 = column(fh, frows, "field.position_covariance4", fsrc, allow_empty=True)[idx]
        ctype = (column(fh, frows, "field.position_covariance_type", fsrc, allow_empty=True)[idx]
                 if "field.position_covariance_type" in fh else np.ones(len(idx)))
        cmax = np.fmax(c0, c4)
        good = (ctype > 0) & np.isfinite(cmax) & (cmax > 0)
        sig[good] = np.sqrt(cmax[good])
    t0_ns = int(ft[idx[0]])
    t = (ft[idx] - t0_ns).astype(float) * 1e-9
    if timing not in ("regular", "stamp"):
        raise ValueError(f"timing must be 'regular' or 'stamp', got {timing!r}")
    timing_note = "stamp: %time of each fix"
    if timing == "regular" and len(idx) >= 3:
        if "field.header.seq" in fh:
            k = column(fh, frows, "field.header.seq", fsrc)[idx]
            k = k - k[0]
        else:
            k = np.arange(len(idx), dtype=float)
        if np.all(np.diff(k) > 0):
            b, a = np.polyfit(k, t, 1)
            resid = t - (a + b * k)
            worst = float(np.max(np.abs(resid)))
            if b > 0 and resid.std() <= 0.25 * b and worst <= 0.75 * b:
                t = (a + b * k) - a  # t = 0 at the first fix's clock slot
                t0_ns = int(round(t0_ns + a * 1e9))
                timing_note = (f"regular: least-squares clock a + b*k through %time, period b = {b:.6f} s, "
                               f"%time latency jitter std {resid.std() * 1e3:.1f} ms, max {worst * 1e3:.1f} ms")
            else:
                timing_note = (f"stamp: a regular clock does not fit (max residual {worst:.3f} s "
                               f"for period {b:.3f} s)")
        else:
            timing_note = "stamp: field.header.seq does not increase"
    meta = {
        "source_format": "alfa-sequence",
        "files": [fix_path.name, vel_path.name],
        "frame": "ENU (x east, y north), metres",
        "projection": PROJECTION,
        "ref_lat": lat0, "ref_lon": lon0,
        "t0_unix_ns": t0_ns,
        "pairing": how,
        "timing": timing_note,
        "unpaired_fixes": int(unpaired.sum()),
        "dropped_fixes": int(len(frows) - len(idx)),
        "sigma_position_source": "sqrt of position_covariance diagonal (mavros: HDOP taken as metres)",
        "sigma_velocity_assumed": float(sigma_velocity),
    }
    failure = _failure_time(fix_path, t0_ns)
    if failure is not None:
        meta["failure_time"] = failure
    return Track(t, x, y, vx[pidx], vy[pidx], sig, full_sigma(sigma_velocity, len(idx)),
                 name=fix_path.name[: -len(FIX_SUFFIX)], metadata=meta)


def _parse_wallclock(text: str, source: str, line: int) -> _dt.datetime:
    text = text.strip()
    for fmt in _MERGED_TIME_FORMATS:
        try:
            return _dt.datetime.strptime(text, fmt).replace(tzinfo=_dt.timezone.utc)
        except ValueError:
            continue
    raise InputError(source, f"column '%time': {text!r} is not a time 'YYYY-mm-dd HH:MM:SS.fff'", line)


def drop_repeats(t: np.ndarray, vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
    """Indices of the rows whose ``(vx, vy)`` differs from the previous kept row.

    Forward fill repeats a value bit for bit until the next update, so a
    repeat is an exact equality of both components; a genuine new velocity
    identical in both float components to the last one does not occur in
    practice.  Rows with a NaN component are skipped.

    Parameters
    ----------
    t, vx, vy : numpy.ndarray
        Time and velocity columns (``t`` unused except for shape checks).

    Returns
    -------
    numpy.ndarray
        Integer indices of the first row of each new value.
    """
    if not (len(t) == len(vx) == len(vy)):
        raise ValueError("t, vx, vy must have the same length")
    keep = []
    last = None
    for i in range(len(vx)):
        a, b = vx[i], vy[i]
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        if last is None or a != last[0] or b != last[1]:
            keep.append(i)
            last = (a, b)
    return np.array(keep, dtype=int)


def read_alfa_merged(path: str | Path, *, sigma_position: float = ALFA_MERGED_SIGMA_POSITION,
                     sigma_velocity: float = ALFA_MERGED_SIGMA_VELOCITY) -> Track:
    """Read a merged ALFA flight (velocity only) and integrate it for positions.

    Parameters
    ----------
    path : str or pathlib.Path
        One ``alfa-merged/<category>/<flight>.csv`` file.
    sigma_position, sigma_velocity : float, optional
        Per-row standard deviations to record (m, m/s).

    Returns
    -------
    Track
        One row per velocity *update*: forward-filled repeats (the 20 Hz grid
        repeats each ~4 Hz update) are dropped, see :func:`drop_repeats`.
        ``t`` is seconds from the first update (the 20 Hz tick at which it
        first appears, so up to 50 ms after the true update time).  Positions
        integrate the velocity by the trapezoidal rule from ``(0, 0)``: they are
        dead reckoning, consistent step to step but drifting in absolute terms.
        ``metadata`` holds ``t0_utc`` and the row counts.

    Raises
    ------
    InputError
        On a missing velocity column, unparsable times or numbers, truncated
        rows, or fewer than two velocity updates.
    """
    path = Path(path)
    source = str(path)
    header, rows = read_csv_table(path, ("%time",))
    for name in ("field.twist.linear.x", "field.twist.linear.y"):
        if name not in header:
            raise InputError(source, f"missing column {name!r} (ENU velocity, m/s): not a merged ALFA "
                                     "flight or a file without velocity", 1)
    stamps = [_parse_wallclock(f[header.index("%time")], source, n) for n, f in rows]
    start = stamps[0]
    t = np.array([(s - start).total_seconds() for s in stamps])
    require_increasing(t, source, [n for n, _ in rows])
    vx = column(header, rows, "field.twist.linear.x", source, allow_empty=True)
    vy = column(header, rows, "field.twist.linear.y", source, allow_empty=True)
    idx = drop_repeats(t, vx, vy)
    if len(idx) < 2:
        raise InputError(source, f"only {len(idx)} velocity value(s) in "
                                 "'field.twist.linear.x'/'.y'; need at least 2 to integrate")
    t0 = t[idx[0]]
    tt = t[idx] - t0
    ux, uy = vx[idx], vy[idx]
    dt = np.diff(tt)
    x = np.concatenate([[0.0], np.cumsum(0.5 * dt * (ux[1:] + ux[:-1]))])
    y = np.concatenate([[0.0], np.cumsum(0.5 * dt * (uy[1:] + uy[:-1]))])
    n = len(idx)
    meta = {
        "source_format": "alfa-merged",
        "frame": "ENU (x east, y north), metres; positions integrated from velocity (trapezoid), start (0, 0)",
        "t0_utc": (start + _dt.timedelta(seconds=float(t0))).isoformat(),
        "rows_in_file": len(rows),
        "velocity_updates": n,
        "median_update_interval": float(np.median(dt)),
        "sigma_position_assumed": float(sigma_position),
        "sigma_velocity_assumed": float(sigma_velocity),
    }
    return Track(tt, x, y, ux, uy, full_sigma(sigma_position, n), full_sigma(sigma_velocity, n),
                 name=path.stem, metadata=meta)

"""Reader for IGC flight-recorder files (FAI format; B records are fixes).

A B record is ``B HHMMSS DDMMmmm[NS] DDDMMmmm[EW] V PPPPP GGGGG ...`` (UTC time,
latitude in degrees + thousandths of minutes, longitude likewise, validity
``A`` = 3-D fix / ``V`` = 2-D or no GPS altitude, then pressure and GPS altitude
and optional extensions).  The date comes from the ``HFDTE`` header
(``HFDTEDDMMYY`` or ``HFDTEDATE:DDMMYY,NN``); times that go backwards by more
than 12 h are taken as a midnight rollover.

Velocity is not recorded, so it is differenced from the positions:
``numpy.gradient`` in time, i.e. second-order central differences
``(p[i+1] - p[i-1]) / (t[i+1] - t[i-1])`` (weighted for uneven steps) inside
the track and one-sided differences at the ends and next to gaps.  Differences
are never taken across a gap longer than ``max_gap`` (default 5 x the median
fix interval); a fix with no neighbour on either side gets NaN velocity.

Noise: positions are rounded to 0.001 arc-minute, 1.853 m north-south (and
1.853 cos(lat) m east-west), a uniform error of standard deviation
1.853 / sqrt(12) = 0.53 m, on top of receiver noise (~0.5-0.8 m short-term):
``IGC_SIGMA_POSITION = 1.0`` m.  A central difference over ``2 dt`` of two
independent errors has ``sigma_v = sqrt(2) sigma_p / (2 dt)`` (0.71 m/s at
``dt = 1 s``, 0.24 m/s at 3 s); one-sided ``sqrt(2) sigma_p / dt``.  These
are written per row.
"""

from __future__ import annotations

import datetime as _dt
import re
from pathlib import Path

import numpy as np

from premonitor.io._common import check_latlon, read_text, reference
from premonitor.io.errors import InputError
from premonitor.io.geodesy import PROJECTION, geodetic_to_enu
from premonitor.io.track import Track

IGC_SIGMA_POSITION = 1.0

_B = re.compile(r"^B(\d{2})(\d{2})(\d{2})(\d{2})(\d{5})([NS])(\d{3})(\d{5})([EW])([AV])")
_DATE = re.compile(r"^HFDTE(?:DATE:)?(\d{2})(\d{2})(\d{2})")


def differentiate(t: np.ndarray, p: np.ndarray, max_gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity of ``p(t)`` by central differences, never across a gap.

    Parameters
    ----------
    t, p : numpy.ndarray
        Strictly increasing times and positions.
    max_gap : float
        Segments are split where consecutive times differ by more than this.

    Returns
    -------
    v : numpy.ndarray
        Derivative estimate (NaN for isolated points).
    span : numpy.ndarray
        The time span the difference used at each point (``t[i+1] - t[i-1]``
        inside a segment, ``t[i+1] - t[i]`` at its ends; NaN when isolated).
    """
    v = np.full(len(t), np.nan)
    span = np.full(len(t), np.nan)
    cuts = np.flatnonzero(np.diff(t) > max_gap) + 1
    for seg in np.split(np.arange(len(t)), cuts):
        if len(seg) < 2:
            continue
        ts, ps = t[seg], p[seg]
        v[seg] = np.gradient(ps, ts, edge_order=1)
        sp = np.empty(len(seg))
        sp[1:-1] = ts[2:] - ts[:-2]
        sp[0] = ts[1] - ts[0]
        sp[-1] = ts[-1] - ts[-2]
        span[seg] = sp
    return v, span


def read_igc(path: str | Path, *, ref: tuple[float, float] | None = None,
             sigma_position: float = IGC_SIGMA_POSITION, max_gap: float | None = None) -> Track:
    """Read the B records of an IGC file as an ENU track.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.igc`` file.
    ref : (lat, lon), optional
        Tangent-plane reference in degrees; default the first fix.
    sigma_position : float, optional
        Position standard deviation to record (m); the velocity sigma follows
        from it and the differencing span (see the module notes).
    max_gap : float, optional
        Do not difference across steps longer than this (s); default 5 x the
        median fix interval.

    Returns
    -------
    Track
        ``t`` in seconds from the first fix (``metadata["t0_utc"]`` is its UTC
        time when the file has a date); repeated times keep the first fix.

    Raises
    ------
    InputError
        If the file has no B record, a B record is cut short or malformed, or a
        fix lies outside latitude/longitude range.
    """
    path = Path(path)
    source = str(path)
    text = read_text(path)
    if not text.strip():
        raise InputError(source, "empty file (no IGC records)")
    date = None
    secs, lats, lons, lines = [], [], [], []
    n_invalid = 0
    day = 0
    last = None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if date is None:
            m = _DATE.match(line)
            if m:
                dd, mm, yy = (int(g) for g in m.groups())
                try:
                    date = _dt.date(2000 + yy if yy < 80 else 1900 + yy, mm, dd)
                except ValueError:
                    raise InputError(source, f"bad HFDTE date {line!r}", number) from None
        if not line.startswith("B"):
            continue
        m = _B.match(line)
        if not m:
            what = "truncated" if len(line) < 35 else "malformed"
            raise InputError(source, f"{what} B record {line[:40]!r} (expected "
                                     "'BHHMMSSDDMMmmmNDDDMMmmmEV...')", number)
        hh, mi, ss, latd, latm, ns, lond, lonm, ew, valid = m.groups()
        if int(hh) > 23 or int(mi) > 59 or int(ss) > 60 or int(latm) >= 60000 or int(lonm) >= 60000:
            raise InputError(source, f"B record {line[:35]!r}: time or minutes out of range", number)
        s = int(hh) * 3600 + int(mi) * 60 + int(ss)
        if last is not None and s + day < last - 12 * 3600:
            day += 86400  # midnight rollover
        s += day
        last = s
        lat = int(latd) + int(latm) / 60000.0
        lon = int(lond) + int(lonm) / 60000.0
        secs.append(s)
        lats.append(-lat if ns == "S" else lat)
        lons.append(-lon if ew == "W" else lon)
        lines.append(number)
        n_invalid += valid == "V"
    if not secs:
        raise InputError(source, "no B (fix) records: not an IGC track")
    t_all = np.array(secs, dtype=float)
    # keep the first fix of each time; time must not go backwards
    keep = [0]
    for i in range(1, len(t_all)):
        if t_all[i] > t_all[keep[-1]]:
            keep.append(i)
        elif t_all[i] < t_all[keep[-1]]:
            raise InputError(source, "B record time goes backwards", lines[i])
    k = np.array(keep)
    t_abs = t_all[k]
    lat = np.array(lats)[k]
    lon = np.array(lons)[k]
    check_latlon(lat, lon, source, [lines[i] for i in k])
    lat0, lon0 = reference(lat, lon, ref)
    x, y = geodetic_to_enu(lat, lon, lat0, lon0)
    t = t_abs - t_abs[0]
    steps = np.diff(t)
    gap = max_gap if max_gap is not None else (5.0 * float(np.median(steps)) if len(steps) else 1.0)
    vx, span = differentiate(t, x, gap)
    vy, _ = differentiate(t, y, gap)
    # central: sqrt(2) sp / span; one-sided (ends): sqrt(2) sp / dt (span holds dt there)
    sig_v = np.sqrt(2.0) * sigma_position / span
    meta = {
        "source_format": "igc",
        "frame": "ENU (x east, y north), metres",
        "projection": PROJECTION,
        "ref_lat": lat0, "ref_lon": lon0,
        "fixes": len(secs), "repeated_times_dropped": len(secs) - len(k),
        "fixes_2d_or_invalid": int(n_invalid),
        "velocity": f"numpy.gradient central differences, not across gaps > {gap:g} s",
        "sigma_position_assumed": float(sigma_position),
    }
    if date is not None:
        t0 = _dt.datetime.combine(date, _dt.time(), tzinfo=_dt.timezone.utc) + _dt.timedelta(seconds=float(t_abs[0]))
        meta["t0_utc"] = t0.isoformat()
    return Track(t, x, y, vx, vy, np.full(len(t), float(sigma_position)),
                 np.where(np.isfinite(sig_v), sig_v, np.nan), name=path.stem, metadata=meta)

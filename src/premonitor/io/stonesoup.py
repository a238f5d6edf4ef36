"""Reader for the Stone Soup UAV demo CSV (dstl/Stone-Soup ``docs/demos/UAV_Rot.csv``).

Columns: ``time`` (``YYYY-mm-dd HH:MM:SS``), ``timestamp`` (seconds), ``latitude``,
``longitude`` (degrees), ``altitude (m)``, ``speed``, ``heading``, ``date``,
``groupNb``, ``Vx m/s`` (East) and ``Vy m/s`` (North), at 1 Hz.  The velocity
columns must carry their unit: a file whose velocity columns are named without
``m/s`` is refused rather than guessed.

Noise: the file gives no accuracy; a consumer GNSS fix is assumed,
``STONESOUP_SIGMA_POSITION = 1.5`` m and ``STONESOUP_SIGMA_VELOCITY = 0.3`` m/s.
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

STONESOUP_SIGMA_POSITION = 1.5
STONESOUP_SIGMA_VELOCITY = 0.3

_VX, _VY = "Vx m/s", "Vy m/s"


def read_stonesoup(path: str | Path, *, ref: tuple[float, float] | None = None,
                   sigma_position: float = STONESOUP_SIGMA_POSITION,
                   sigma_velocity: float = STONESOUP_SIGMA_VELOCITY) -> Track:
    """Read the Stone Soup UAV CSV as an ENU track.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    ref : (lat, lon), optional
        Tangent-plane reference in degrees; default the first row.
    sigma_position, sigma_velocity : float, optional
        Per-row standard deviations to record (m, m/s).

    Returns
    -------
    Track
        ``t`` in seconds from the first row (from the ``time`` column when present,
        else ``timestamp``), ``vx``/``vy`` from ``Vx m/s``/``Vy m/s``.

    Raises
    ------
    InputError
        On missing or unit-less columns, non-numbers, truncated rows or time not
        increasing.
    """
    path = Path(path)
    source = str(path)
    header, rows = read_csv_table(path, ("latitude", "longitude"))
    for want, bare in ((_VX, "Vx"), (_VY, "Vy")):
        if want not in header:
            unitless = [h for h in header if h.replace(" ", "").lower() in (bare.lower(), bare.lower() + "()")]
            if unitless:
                raise InputError(source, f"velocity column {unitless[0]!r} has no unit; expected {want!r} "
                                         "(East/North, m/s)", 1)
            raise InputError(source, f"missing column {want!r}", 1)
    lines = [n for n, _ in rows]
    if "time" in header:
        k = header.index("time")
        stamps = []
        for n, f in rows:
            try:
                stamps.append(_dt.datetime.strptime(f[k].strip(), "%Y-%m-%d %H:%M:%S")
                              .replace(tzinfo=_dt.timezone.utc))
            except ValueError:
                raise InputError(source, f"column 'time': {f[k]!r} is not 'YYYY-mm-dd HH:MM:SS'", n) from None
        t_abs = np.array([(s - stamps[0]).total_seconds() for s in stamps])
        t0_text = stamps[0].isoformat()
    elif "timestamp" in header:
        t_abs = column(header, rows, "timestamp", source)
        t0_text = None
    else:
        raise InputError(source, "missing a time column ('time' or 'timestamp')", 1)
    require_increasing(t_abs, source, lines)
    lat = column(header, rows, "latitude", source)
    lon = column(header, rows, "longitude", source)
    check_latlon(lat, lon, source, lines)
    vx = column(header, rows, _VX, source)
    vy = column(header, rows, _VY, source)
    lat0, lon0 = reference(lat, lon, ref)
    x, y = geodetic_to_enu(lat, lon, lat0, lon0)
    n = len(rows)
    meta = {
        "source_format": "stonesoup",
        "frame": "ENU (x east, y north), metres",
        "projection": PROJECTION,
        "ref_lat": lat0, "ref_lon": lon0,
        "sigma_position_assumed": float(sigma_position),
        "sigma_velocity_assumed": float(sigma_velocity),
    }
    if t0_text:
        meta["t0_utc"] = t0_text
    return Track(t_abs - t_abs[0], x, y, vx, vy, full_sigma(sigma_position, n),
                 full_sigma(sigma_velocity, n), name=path.stem, metadata=meta)

"""Reader for MAVLink telemetry logs (``.tlog``).

A tlog is a sequence of records ``[uint64 big-endian microseconds since the
epoch][one packed MAVLink v1 or v2 frame]``, as written by ground stations.
Parsing goes through pymavlink (``mavutil.mavlink_connection(path)``); a
framing pass first checks that the file ends on a frame boundary (pymavlink
silently stops at a cut frame).

Source message: ``LOCAL_POSITION_NED`` (m, m/s, NED) when present, else
``GLOBAL_POSITION_INT`` (``lat``/``lon`` in 1e-7 degrees projected with
:func:`~premonitor.io.geodesy.geodetic_to_enu`; ``vx``/``vy`` in cm/s, NED:
vx north, vy east).  NED to ENU: ``x_enu = y_ned, y_enu = x_ned, vx_enu =
vy_ned, vy_enu = vx_ned``.

Time: ``time_boot_ms`` of the vehicle (the measurement time; the log stamps add
link latency jitter), in seconds from the first row; ``metadata["t0_unix"]`` is
the log stamp of that row.  Only the system id sending the most position
messages is read, and a row whose ``time_boot_ms`` does not exceed the last
kept one (a resend, or a reboot) is dropped.

Noise: MAVLink position messages carry no accuracy; the autopilot's EKF output
is assumed, ``TLOG_SIGMA_POSITION = 0.5`` m, ``TLOG_SIGMA_VELOCITY = 0.2`` m/s.
"""

from __future__ import annotations

import contextlib
import io
from collections import Counter
from pathlib import Path

import numpy as np

from premonitor.io._common import read_bytes, full_sigma
from premonitor.io.errors import InputError
from premonitor.io.geodesy import PROJECTION, geodetic_to_enu
from premonitor.io.track import Track

TLOG_SIGMA_POSITION = 0.5
TLOG_SIGMA_VELOCITY = 0.2
_TYPES = ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT")


def check_tlog_framing(path: Path) -> int:
    """Check that ``path`` is a sequence of ``[8-byte stamp][MAVLink frame]`` records.

    Returns
    -------
    int
        The number of records.

    Raises
    ------
    InputError
        If the file is empty, a record does not start with a MAVLink marker
        (0xFE or 0xFD) after its stamp, or the last record is cut short.
    """
    source = str(path)
    data = read_bytes(path)
    if not data:
        raise InputError(source, "empty file (no tlog records)")
    pos, n, count = 0, len(data), 0
    while pos < n:
        if pos + 10 > n:
            raise InputError(source, f"truncated: record {count} at byte {pos} is cut short "
                                     f"({n - pos} bytes left)")
        stx, length = data[pos + 8], data[pos + 9]
        if stx == 0xFE:
            size = length + 8
        elif stx == 0xFD:
            if pos + 11 > n:
                raise InputError(source, f"truncated: record {count} at byte {pos} is cut short")
            size = length + 12 + (13 if data[pos + 10] & 0x01 else 0)
        else:
            raise InputError(source, f"not a tlog: record {count} at byte {pos} has no MAVLink start "
                                     f"marker after its 8-byte timestamp (found 0x{stx:02X})")
        end = pos + 8 + size
        if end > n:
            raise InputError(source, f"truncated: record {count} at byte {pos} needs {8 + size} bytes, "
                                     f"{n - pos} left")
        pos = end
        count += 1
    return count


def read_tlog(path: str | Path, *, ref: tuple[float, float] | None = None,
              sigma_position: float = TLOG_SIGMA_POSITION,
              sigma_velocity: float = TLOG_SIGMA_VELOCITY, strict: bool = True) -> Track:
    """Read positions and velocities from a MAVLink tlog as an ENU track.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.tlog`` file.
    ref : (lat, lon), optional
        Tangent-plane reference for ``GLOBAL_POSITION_INT`` (degrees); default
        the first fix.
    sigma_position, sigma_velocity : float, optional
        Per-row standard deviations to record.
    strict : bool, optional
        Refuse a truncated or non-MAVLink file (default).

    Returns
    -------
    Track

    Raises
    ------
    InputError
        If the file is empty, truncated, not a tlog, or holds neither message.
    """
    from pymavlink import mavutil

    path = Path(path)
    source = str(path)
    if strict:
        check_tlog_framing(path)
    elif not path.is_file():
        raise InputError(source, "file not found")
    rows: dict[str, list] = {k: [] for k in _TYPES}
    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink):
            conn = mavutil.mavlink_connection(str(path))
            try:
                while True:
                    msg = conn.recv_match(type=list(_TYPES), blocking=False)
                    if msg is None:
                        break
                    rows[msg.get_type()].append(msg)
            finally:
                conn.close()
    except InputError:
        raise
    except Exception as exc:
        raise InputError(source, f"cannot parse MAVLink log: {exc}") from None
    kind = "LOCAL_POSITION_NED" if rows["LOCAL_POSITION_NED"] else "GLOBAL_POSITION_INT"
    msgs = rows[kind]
    if not msgs:
        raise InputError(source, "no LOCAL_POSITION_NED or GLOBAL_POSITION_INT message in the log")
    system = Counter(m.get_srcSystem() for m in msgs).most_common(1)[0][0]
    kept, last = [], -1
    for m in msgs:
        if m.get_srcSystem() != system or m.time_boot_ms <= last:
            continue
        kept.append(m)
        last = m.time_boot_ms
    boot = np.array([m.time_boot_ms for m in kept], dtype=float)
    t = (boot - boot[0]) * 1e-3
    meta = {
        "source_format": "tlog",
        "message": kind,
        "system_id": int(system),
        "t0_unix": float(kept[0]._timestamp),
        "t0_boot_ms": int(boot[0]),
        "rows_dropped": len(msgs) - len(kept),
        "sigma_position_assumed": float(sigma_position),
        "sigma_velocity_assumed": float(sigma_velocity),
    }
    if kind == "LOCAL_POSITION_NED":
        xn = np.array([m.x for m in kept], dtype=float)
        ye = np.array([m.y for m in kept], dtype=float)
        vn = np.array([m.vx for m in kept], dtype=float)
        ve = np.array([m.vy for m in kept], dtype=float)
        x, y = ye, xn
        meta["frame"] = "ENU (x east, y north), metres; from LOCAL_POSITION_NED: x=y_ned, y=x_ned"
    else:
        lat = np.array([m.lat for m in kept], dtype=float) * 1e-7
        lon = np.array([m.lon for m in kept], dtype=float) * 1e-7
        good = (np.abs(lat) <= 90) & (np.abs(lon) <= 180) & ~((lat == 0) & (lon == 0))
        if not good.any():
            raise InputError(source, "GLOBAL_POSITION_INT has no valid lat/lon (all zero or out of range)")
        keep = np.flatnonzero(good)
        kept = [kept[i] for i in keep]
        t, lat, lon = t[keep] - t[keep[0]], lat[keep], lon[keep]
        meta["t0_unix"] = float(kept[0]._timestamp)
        meta["t0_boot_ms"] = int(kept[0].time_boot_ms)
        vn = np.array([m.vx for m in kept], dtype=float) * 0.01
        ve = np.array([m.vy for m in kept], dtype=float) * 0.01
        lat0, lon0 = (float(lat[0]), float(lon[0])) if ref is None else (float(ref[0]), float(ref[1]))
        x, y = geodetic_to_enu(lat, lon, lat0, lon0)
        meta.update(ref_lat=lat0, ref_lon=lon0, projection=PROJECTION,
                    frame="ENU (x east, y north), metres; GLOBAL_POSITION_INT velocity NED cm/s -> ENU m/s")
    n = len(t)
    return Track(t, x, y, ve, vn, full_sigma(sigma_position, n), full_sigma(sigma_velocity, n),
                 name=path.stem, metadata=meta)

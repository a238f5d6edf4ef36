"""Reader for PX4 ULog files (``.ulg``), topic ``vehicle_local_position``.

PX4's local frame is NED (x north, y east, z down) about ``ref_lat``/``ref_lon``.
The project frame is ENU, so

``x_enu = y_ned``, ``y_enu = x_ned``, ``vx_enu = vy_ned``, ``vy_enu = vx_ned``

(a reflection: a clockwise, heading-increasing NED turn becomes a negative,
clockwise ENU turn rate).  Timestamps are microseconds since boot.

Rows with ``xy_valid == 0`` or ``v_xy_valid == 0`` (when those fields exist) are
dropped.  Noise: PX4 logs its own standard deviations ``eph`` (m) and ``evh``
(m/s); they are used per row when present and positive, else
``ULOG_SIGMA_POSITION = 0.5`` m and ``ULOG_SIGMA_VELOCITY = 0.2`` m/s.
"""

from __future__ import annotations

import contextlib
import io
import struct
from pathlib import Path

import numpy as np

from premonitor.io._common import read_bytes
from premonitor.io.errors import InputError
from premonitor.io.track import Track

ULOG_MAGIC = b"ULog\x01\x12\x35"
ULOG_TOPIC = "vehicle_local_position"
ULOG_SIGMA_POSITION = 0.5
ULOG_SIGMA_VELOCITY = 0.2


def check_ulog_framing(path: Path) -> None:
    """Raise :class:`InputError` unless ``path`` is a complete ULog file.

    Walks the message headers (``uint16 size, uint8 type``) after the 16-byte
    file header and checks that the last message ends exactly at the end of
    the file: pyulog silently stops at a cut message, which would hide a
    truncated log.
    """
    source = str(path)
    data = read_bytes(path)
    if not data:
        raise InputError(source, "empty file (not a ULog)")
    if len(data) < 16 or data[:7] != ULOG_MAGIC:
        raise InputError(source, "not a ULog file (bad or short 16-byte header)")
    pos, n = 16, len(data)
    count = 0
    while pos < n:
        if pos + 3 > n:
            raise InputError(source, f"truncated: {n - pos} stray byte(s) after message {count} "
                                     f"at byte {pos}")
        size, mtype = struct.unpack_from("<HB", data, pos)
        if mtype == 0:
            raise InputError(source, f"corrupt message header at byte {pos}")
        end = pos + 3 + size
        if end > n:
            raise InputError(source, f"truncated: message {count} ({chr(mtype)!r}, {size} bytes) at "
                                     f"byte {pos} runs past the end of the file ({n} bytes)")
        pos = end
        count += 1


def read_ulog(path: str | Path, *, topic: str = ULOG_TOPIC, multi_instance: int = 0,
              strict: bool = True) -> Track:
    """Read ``vehicle_local_position`` from a PX4 ULog as an ENU track.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.ulg`` file.
    topic : str, optional
        Topic to read (fields ``timestamp, x, y, vx, vy`` in NED).
    multi_instance : int, optional
        Topic instance.
    strict : bool, optional
        Refuse a truncated file (default).  ``False`` reads the complete
        messages of a log cut short (e.g. by a crash).

    Returns
    -------
    Track
        ``t`` in seconds from the first valid row (``metadata["t0_boot_us"]`` is
        its boot time), ENU per the module notes.

    Raises
    ------
    InputError
        If the file is empty, not a ULog, truncated (with ``strict``), corrupt,
        or lacks the topic or its fields.
    """
    from pyulog import ULog  # imported here: only ULog users pay for it

    path = Path(path)
    source = str(path)
    if strict:
        check_ulog_framing(path)
    elif not path.is_file():
        raise InputError(source, "file not found")
    sink = io.StringIO()  # pyulog prints warnings about corruption; keep them
    try:
        with contextlib.redirect_stdout(sink):
            log = ULog(str(path), [topic])
    except Exception as exc:  # pyulog raises its own and struct/index errors
        raise InputError(source, f"cannot parse ULog: {exc}") from None
    if strict and log.file_corruption:
        raise InputError(source, "corrupt ULog: " + (sink.getvalue().strip().splitlines() or ["pyulog reported corruption"])[0])
    try:
        data = log.get_dataset(topic, multi_instance).data
    except (KeyError, IndexError, ValueError):
        names = sorted({d.name for d in log.data_list})
        raise InputError(source, f"no {topic!r} (instance {multi_instance}) data in the log"
                                 + (f"; topics: {', '.join(names)}" if names else "")) from None
    missing = [f for f in ("timestamp", "x", "y", "vx", "vy") if f not in data]
    if missing:
        raise InputError(source, f"topic {topic!r} lacks field(s) {', '.join(missing)}")
    ts = np.asarray(data["timestamp"], dtype=np.int64)
    keep = np.ones(len(ts), dtype=bool)
    for flag in ("xy_valid", "v_xy_valid"):
        if flag in data:
            keep &= np.asarray(data[flag]) != 0
    if not keep.any():
        raise InputError(source, f"no row of {topic!r} has a valid horizontal position and velocity")
    ts = ts[keep]
    if np.any(np.diff(ts) <= 0):
        order = np.argsort(ts, kind="stable")
        ts = ts[order]
    else:
        order = np.arange(len(ts))

    def col(name):
        return np.asarray(data[name], dtype=float)[keep][order]

    x_ned, y_ned, vx_ned, vy_ned = col("x"), col("y"), col("vx"), col("vy")
    n = len(ts)
    sp = col("eph") if "eph" in data else np.full(n, np.nan)
    sv = col("evh") if "evh" in data else np.full(n, np.nan)
    sp = np.where(np.isfinite(sp) & (sp > 0), sp, ULOG_SIGMA_POSITION)
    sv = np.where(np.isfinite(sv) & (sv > 0), sv, ULOG_SIGMA_VELOCITY)
    meta = {
        "source_format": "ulog",
        "topic": topic,
        "frame": "ENU (x east, y north), metres; from PX4 local NED: x=y_ned, y=x_ned, vx=vy_ned, vy=vx_ned",
        "t0_boot_us": int(ts[0]),
        "rows_dropped_invalid": int((~keep).sum()),
        "sigma_source": "eph/evh per row where logged, else defaults",
    }
    for key in ("ref_lat", "ref_lon"):
        if key in data:
            meta[key] = float(np.asarray(data[key], dtype=float)[keep][order][0])
    return Track((ts - ts[0]).astype(float) * 1e-6, y_ned, x_ned, vy_ned, vx_ned, sp, sv,
                 name=path.stem, metadata=meta)

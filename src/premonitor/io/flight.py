"""One entry point for every flight-log format: :func:`read_flight`.

Format detection (:func:`detect_format`), in order:

1. a directory: an ALFA sequence (holds ``*-mavros-global_position-raw-fix.csv``);
   a CSV named ``<prefix>-mavros-<topic>.csv`` next to ``<prefix>`` 's GPS fix file:
   that ALFA sequence;
2. content: the ULog magic ``ULog\\x01\\x12\\x35``; a MAVLink start marker
   (0xFE/0xFD) right after an 8-byte timestamp (tlog); IGC ``A``/``H``/``B``
   records; for CSV, the header row: ``field.latitude`` or an integer ``%time``
   with ``field.twist.linear.x`` (ALFA sequence file), a wall-clock ``%time`` with
   ``field.twist.linear.x`` (merged ALFA flight), ``latitude``/``longitude`` with
   ``Vx``/``Vy`` columns (Stone Soup), ``t,x,y,vx,vy`` (project track);
3. the suffix when content is inconclusive: ``.ulg``, ``.tlog``, ``.igc``,
   ``.jsonl``/``.ndjson`` (track).

An empty file or one matching nothing raises :class:`InputError`.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path
from typing import Any, Callable

from premonitor.io.alfa import FIX_SUFFIX, read_alfa_merged, read_alfa_sequence
from premonitor.io.errors import InputError
from premonitor.io.igc import read_igc
from premonitor.io.resample import resample as _resample
from premonitor.io.stonesoup import read_stonesoup
from premonitor.io.tlog import read_tlog
from premonitor.io.track import REQUIRED_COLUMNS, Track, read_track
from premonitor.io.ulog import ULOG_MAGIC, read_ulog

FORMATS = ("track", "alfa-sequence", "alfa-merged", "igc", "stonesoup", "ulog", "tlog")

_READERS: dict[str, Callable[..., Track]] = {
    "track": read_track,
    "alfa-sequence": read_alfa_sequence,
    "alfa-merged": read_alfa_merged,
    "igc": read_igc,
    "stonesoup": read_stonesoup,
    "ulog": read_ulog,
    "tlog": read_tlog,
}
#: Keyword arguments each reader accepts besides the path.
_ACCEPTS = {
    "track": set(),
    "alfa-sequence": {"ref", "sigma_velocity", "max_pair_dt", "timing"},
    "alfa-merged": {"sigma_position", "sigma_velocity"},
    "igc": {"ref", "sigma_position", "max_gap"},
    "stonesoup": {"ref", "sigma_position", "sigma_velocity"},
    "ulog": {"topic", "multi_instance", "strict"},
    "tlog": {"ref", "sigma_position", "sigma_velocity", "strict"},
}
_IGC_LINE = re.compile(r"^(A[A-Z0-9]{3}|H[FOP][A-Z]{3}|B\d{6}\d{7}[NS])")


def _sniff_csv_header(head: str) -> str | None:
    lines = [ln for ln in head.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        return None
    try:
        header = [h.strip() for h in next(csv.reader(io.StringIO(lines[0])))]
    except (csv.Error, StopIteration):
        return None
    cols = set(header)
    first = None
    if len(lines) > 1:
        try:
            first = next(csv.reader(io.StringIO(lines[1])))
        except (csv.Error, StopIteration):
            first = None
    if "field.latitude" in cols and "field.longitude" in cols:
        return "alfa-sequence"
    if "%time" in cols and "field.twist.linear.x" in cols:
        value = first[header.index("%time")].strip() if first and len(first) == len(header) else ""
        if value.isdigit():
            return "alfa-sequence"
        if value:
            return "alfa-merged"
        return None
    if {"latitude", "longitude"} <= cols and any(h.split(" ")[0] in ("Vx", "Vy") for h in header):
        return "stonesoup"
    if set(REQUIRED_COLUMNS) <= cols:
        return "track"
    return None


def detect_format(path: str | Path) -> str:
    """Guess the format of ``path`` from its content, then its suffix.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    str
        One of :data:`FORMATS`.

    Raises
    ------
    InputError
        If the path is missing, empty or of no known format.
    """
    path = Path(path)
    source = str(path)
    if path.is_dir():
        if any(path.glob("*" + FIX_SUFFIX)):
            return "alfa-sequence"
        raise InputError(source, "directory holds no ALFA sequence (*-raw-fix.csv); give a file")
    try:
        with path.open("rb") as f:
            head = f.read(8192)
    except FileNotFoundError:
        raise InputError(source, "file not found") from None
    except OSError as exc:
        raise InputError(source, f"cannot read: {exc.strerror or exc}") from None
    if not head:
        raise InputError(source, "empty file")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        for marker in ("-mavros-", "-failure_status-"):
            if marker in path.name:
                prefix = path.name[: path.name.find(marker)]
                if (path.parent / (prefix + FIX_SUFFIX)).is_file():
                    return "alfa-sequence"
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if len(head) >= 10 and head[8] in (0xFE, 0xFD) and suffix not in (".csv", ".igc", ".jsonl", ".ndjson"):
        return "tlog"
    text = head.decode("utf-8", errors="replace")
    if suffix in (".jsonl", ".ndjson"):
        return "track"
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if lines and sum(bool(_IGC_LINE.match(ln)) for ln in lines[:50]) >= min(2, len(lines)) \
            and not any("," in ln for ln in lines[:3]):
        return "igc"
    found = _sniff_csv_header(text)
    if found:
        return found
    by_suffix = {".ulg": "ulog", ".tlog": "tlog", ".igc": "igc"}
    if suffix in by_suffix:
        return by_suffix[suffix]
    raise InputError(source, "cannot tell the format from the content or the suffix; pass one of "
                             + ", ".join(FORMATS))


def read_flight(path: str | Path, format: str = "auto", *, resample: float | None = None,
                **options: Any) -> Track:
    """Read any supported flight log as a :class:`~premonitor.io.track.Track`.

    Parameters
    ----------
    path : str or pathlib.Path
        File (or ALFA sequence directory).
    format : str, optional
        ``"auto"`` (default: :func:`detect_format`) or one of :data:`FORMATS`.
    resample : float, optional
        If given, resample onto a uniform grid with this step (s); see
        :func:`premonitor.io.resample.resample`.
    **options
        Passed to the reader (e.g. ``ref=(lat, lon)``, ``sigma_velocity=0.3``);
        options a reader does not take are ignored, except that an option no
        reader takes raises ``TypeError``.

    Returns
    -------
    Track
        ENU metres and seconds; ``metadata["source_format"]`` names the format.

    Raises
    ------
    InputError
        On any unreadable, malformed, truncated or empty input.
    """
    known = set().union(*_ACCEPTS.values())
    unknown = set(options) - known
    if unknown:
        raise TypeError(f"read_flight got unknown option(s) {', '.join(sorted(unknown))}")
    fmt = detect_format(path) if format == "auto" else format
    if fmt not in _READERS:
        raise InputError(str(path), f"unknown format {format!r}; use auto or one of {', '.join(FORMATS)}")
    kwargs = {k: v for k, v in options.items() if k in _ACCEPTS[fmt] and v is not None}
    track = _READERS[fmt](path, **kwargs)
    if fmt == "track":
        meta = dict(track.metadata)
        meta.setdefault("source_format", "track")
        track = Track(track.t, track.x, track.y, track.vx, track.vy, track.sigma_position,
                      track.sigma_velocity, track.name, meta)
    if resample is not None:
        track = _resample(track, resample)
    return track

"""The project's track format: timestamped ENU position and velocity.

CSV: a header row with columns ``t, x, y, vx, vy`` (seconds, metres, m/s; local
ENU) and optionally ``sigma_position`` and ``sigma_velocity`` (per-row measurement
standard deviations, m and m/s).  Lines starting with ``#`` are comments.
JSON Lines (``.jsonl``): one object per line with the same keys.

Rows are kept as read (no sorting, no dropping): repeated, out-of-order or
non-finite rows are the monitor's business, which reports them per tick.

Reference point: a track projected from geodetic positions records the point
of its ENU plane as comment lines ``# ref_lat: LAT`` and ``# ref_lon: LON``
(degrees; JSON Lines: a first line ``{"#": "reference", "ref_lat": ..,
"ref_lon": ..}``).  :func:`read_track` puts them in ``metadata`` and
:func:`track_reference` returns them, so lon/lat obstacles can be projected
about the same point.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from premonitor.io._common import read_text
from premonitor.io.errors import InputError

REQUIRED_COLUMNS = ("t", "x", "y", "vx", "vy")
OPTIONAL_COLUMNS = ("sigma_position", "sigma_velocity")


@dataclass(frozen=True)
class Track:
    """A sequence of ENU measurements.

    Attributes
    ----------
    t, x, y, vx, vy : numpy.ndarray
        Time (s), position (m) and velocity (m/s), all of shape ``(n,)``.
    sigma_position, sigma_velocity : numpy.ndarray or None
        Optional per-row measurement standard deviations.
    name : str
        Where the track came from (file name or description).
    metadata : dict
        Free-form provenance (source format, reference point, ...).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    sigma_position: np.ndarray | None = None
    sigma_velocity: np.ndarray | None = None
    name: str = "track"
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.t)
        for key in ("t", "x", "y", "vx", "vy", "sigma_position", "sigma_velocity"):
            value = getattr(self, key)
            if value is None:
                continue
            arr = np.asarray(value, dtype=float)
            if arr.shape != (n,):
                raise ValueError(f"track column {key!r} has shape {arr.shape}, expected ({n},)")
            object.__setattr__(self, key, arr)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def speed(self) -> np.ndarray:
        """Ground speed (m/s) of each row."""
        return np.hypot(self.vx, self.vy)

    def slice(self, start: int, stop: int) -> "Track":
        """Rows ``start:stop`` as a new track."""
        sl = slice(start, stop)
        return Track(self.t[sl], self.x[sl], self.y[sl], self.vx[sl], self.vy[sl],
                     None if self.sigma_position is None else self.sigma_position[sl],
                     None if self.sigma_velocity is None else self.sigma_velocity[sl],
                     self.name, dict(self.metadata))


def _parse_float(text: str, source: str, line: int, column: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise InputError(source, f"column {column!r}: {text!r} is not a number", line) from None


def _rows_to_track(rows: list[tuple[int, dict]], source: str, columns: list[str]) -> Track:
    missing = [c for c in REQUIRED_COLUMNS if c not in columns]
    if missing:
        raise InputError(source, f"missing column(s) {', '.join(missing)} (need {', '.join(REQUIRED_COLUMNS)})", 1)
    if not rows:
        raise InputError(source, "no data rows")
    present_optional = [c for c in OPTIONAL_COLUMNS if c in columns]
    data = {c: [] for c in REQUIRED_COLUMNS + tuple(present_optional)}
    for line, row in rows:
        for c in data:
            value = row.get(c)
            if value is None or value == "":
                raise InputError(source, f"column {c!r} is empty", line)
            data[c].append(_parse_float(value, source, line, c))
    for c in present_optional:
        bad = [i for i, s in enumerate(data[c]) if not (math.isfinite(s) and s > 0)]
        if bad:
            raise InputError(source, f"column {c!r} must be a positive finite standard deviation", rows[bad[0]][0])
    return Track(**{c: np.array(v) for c, v in data.items()}, name=str(source))


def track_reference(track: Track) -> tuple[float, float] | None:
    """The ``(lat, lon)`` the track's ENU plane is about, if it records one."""
    lat, lon = track.metadata.get("ref_lat"), track.metadata.get("ref_lon")
    if lat is None or lon is None:
        return None
    return float(lat), float(lon)


def _reference_metadata(pairs, source: str) -> dict:
    """``ref_lat``/``ref_lon`` values (text or numbers) checked as degrees."""
    meta = {}
    for key, value in pairs:
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InputError(source, f"{key} {value!r} is not a number") from None
        limit = 90.0 if key == "ref_lat" else 180.0
        if not (math.isfinite(number) and abs(number) <= limit):
            raise InputError(source, f"{key} {value!r} is not a {'latitude' if limit == 90 else 'longitude'} in degrees")
        meta[key] = number
    if len(meta) == 1:
        raise InputError(source, "the track records only one of ref_lat / ref_lon")
    return meta


def read_track(path: str | Path) -> Track:
    """Read a track from CSV or JSON Lines (by suffix ``.jsonl``/``.ndjson``).

    Parameters
    ----------
    path : str or pathlib.Path
        The file to read.

    Returns
    -------
    Track

    Raises
    ------
    InputError
        If the file is missing, empty, lacks a column or holds a non-number.
        Non-finite numbers (``nan``, ``inf``) are kept: the monitor skips them.
    """
    path = Path(path)
    source = str(path)
    text = read_text(path)
    if path.suffix.lower() in (".jsonl", ".ndjson"):
        rows, columns, meta = [], set(), {}
        for number, raw in enumerate(text.splitlines(), start=1):
            if not raw.strip():
                continue
            try:
                obj = json.loads(raw)
            except json.JSONDecodeError as exc:
                raise InputError(source, f"invalid JSON: {exc.msg}", number) from None
            if not isinstance(obj, dict):
                raise InputError(source, "each line must be a JSON object", number)
            if "#" in obj:          # a metadata line (the reference point)
                meta.update(_reference_metadata([(k, obj[k]) for k in ("ref_lat", "ref_lon") if k in obj], source))
                continue
            columns.update(obj)
            rows.append((number, {k: (None if v is None else str(v)) for k, v in obj.items()}))
        if not rows:
            raise InputError(source, "no data rows")
        track = _rows_to_track(rows, source, sorted(columns))
        track.metadata.update(meta)
        return track
    lines = [(i, raw) for i, raw in enumerate(text.splitlines(), start=1)
             if raw.strip() and not raw.lstrip().startswith("#")]
    if not lines:
        raise InputError(source, "empty file (expected a header t,x,y,vx,vy)")
    reader = csv.reader([raw for _, raw in lines])
    header = [h.strip() for h in next(reader)]
    rows = []
    for (number, _), values in zip(lines[1:], reader):
        if len(values) != len(header):
            raise InputError(source, f"expected {len(header)} fields, found {len(values)}", number)
        rows.append((number, {h: v.strip() for h, v in zip(header, values)}))
    track = _rows_to_track(rows, source, header)
    refs = [tuple(part.strip() for part in raw.lstrip()[1:].split(":", 1)) for raw in text.splitlines()
            if raw.lstrip().startswith("#") and raw.lstrip()[1:].strip().startswith(("ref_lat:", "ref_lon:"))]
    track.metadata.update(_reference_metadata(refs, source))
    return track


def write_track(track: Track, path: str | Path, comment: str | None = None) -> None:
    """Write ``track`` as CSV (or JSON Lines for a ``.jsonl`` suffix).

    Parameters
    ----------
    track : Track
    path : str or pathlib.Path
    comment : str, optional
        Written as ``#`` lines at the top of a CSV (provenance, attribution).
    """
    path = Path(path)
    columns = list(REQUIRED_COLUMNS) + [c for c in OPTIONAL_COLUMNS if getattr(track, c) is not None]
    arrays = [getattr(track, c) for c in columns]
    ref = track_reference(track)
    if path.suffix.lower() in (".jsonl", ".ndjson"):
        with path.open("w", encoding="utf-8") as f:
            if ref is not None:
                f.write(json.dumps({"#": "reference", "ref_lat": ref[0], "ref_lon": ref[1]}) + "\n")
            for i in range(len(track)):
                f.write(json.dumps({c: float(a[i]) for c, a in zip(columns, arrays)}) + "\n")
        return
    if ref is not None and "ref_lat:" not in (comment or ""):
        comment = "\n".join(([comment] if comment else []) + [f"ref_lat: {ref[0]!r}", f"ref_lon: {ref[1]!r}"])
    with path.open("w", encoding="utf-8", newline="") as f:
        if comment:
            for line in comment.splitlines():
                f.write(f"# {line}\n")
        writer = csv.writer(f)
        writer.writerow(columns)
        for i in range(len(track)):
            writer.writerow([repr(float(a[i])) for a in arrays])

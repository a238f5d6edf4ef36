"""The project's track format: timestamped ENU position and velocity.

CSV: a header row with columns ``t, x, y, vx, vy`` (seconds, metres, m/s; local
ENU) and optionally ``sigma_position`` and ``sigma_velocity`` (per-row measurement
standard deviations, m and m/s).  Lines starting with ``#`` are comments.
JSON Lines (``.jsonl``): one object per line with the same keys.

Rows are kept as read (no sorting, no dropping): repeated, out-of-order or
non-finite rows are the monitor's business, which reports them per tick.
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
        rows, columns = [], set()
        for number, raw in enumerate(text.splitlines(), start=1):
            if not raw.strip():
                continue
            try:
                obj = json.loads(raw)
            except json.JSONDecodeError as exc:
                raise InputError(source, f"invalid JSON: {exc.msg}", number) from None
            if not isinstance(obj, dict):
                raise InputError(source, "each line must be a JSON object", number)
            columns.update(obj)
            rows.append((number, {k: (None if v is None else str(v)) for k, v in obj.items()}))
        if not rows:
            raise InputError(source, "no data rows")
        return _rows_to_track(rows, source, sorted(columns))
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
    return _rows_to_track(rows, source, header)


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
    if path.suffix.lower() in (".jsonl", ".ndjson"):
        with path.open("w", encoding="utf-8") as f:
            for i in range(len(track)):
                f.write(json.dumps({c: float(a[i]) for c, a in zip(columns, arrays)}) + "\n")
        return
    with path.open("w", encoding="utf-8", newline="") as f:
        if comment:
            for line in comment.splitlines():
                f.write(f"# {line}\n")
        writer = csv.writer(f)
        writer.writerow(columns)
        for i in range(len(track)):
            writer.writerow([repr(float(a[i])) for a in arrays])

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


#: Rows per chunk of :func:`iter_track_chunks` (memory stays a small multiple of one chunk).
CHUNK_ROWS = 65536


def _parse_float(text: str, source: str, line: int, column: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise InputError(source, f"column {column!r}: {_excerpt(text)} is not a number", line) from None


def _excerpt(text, limit: int = 40) -> str:
    """``repr`` of a field, cut to ``limit`` characters (error messages stay one short line)."""
    text = str(text)
    return repr(text) if len(text) <= limit else f"{text[:limit]!r}... ({len(text)} characters)"


class _Columns:
    """Validated columns of one chunk of rows, turned into a :class:`Track`."""

    def __init__(self, source: str, columns) -> None:
        missing = [c for c in REQUIRED_COLUMNS if c not in columns]
        if missing:
            raise InputError(source, f"missing column(s) {', '.join(missing)} (need {', '.join(REQUIRED_COLUMNS)})", 1)
        self.source = source
        self.names = REQUIRED_COLUMNS + tuple(c for c in OPTIONAL_COLUMNS if c in columns)
        self.data = {c: [] for c in self.names}
        self.rows = 0

    def add(self, line: int, row: dict) -> None:
        values = []
        for c in self.names:
            value = row.get(c)
            if value is None or value == "":
                raise InputError(self.source, f"column {c!r} is empty", line)
            values.append(_parse_float(value, self.source, line, c))
        for c, v in zip(self.names[len(REQUIRED_COLUMNS):], values[len(REQUIRED_COLUMNS):]):
            if not (math.isfinite(v) and v > 0):
                raise InputError(self.source, f"column {c!r} must be a positive finite standard deviation", line)
        for c, v in zip(self.names, values):
            self.data[c].append(v)
        self.rows += 1

    def take(self, metadata: dict | None = None) -> Track:
        track = Track(**{c: np.array(v, dtype=float) for c, v in self.data.items()}, name=self.source,
                      metadata=dict(metadata or {}))
        self.data = {c: [] for c in self.names}
        self.rows = 0
        return track


def _text_lines(path: Path, source: str):
    """``(line_number, text)`` of a UTF-8 file, streamed; InputError naming the file on any read problem."""
    if path.is_dir():
        raise InputError(source, "is a directory, expected a file")
    try:
        f = path.open("rb")
    except FileNotFoundError:
        raise InputError(source, "file not found") from None
    except OSError as exc:
        raise InputError(source, f"cannot read: {exc.strerror or exc}") from None
    with f:
        if b"\x00" in f.peek(4096)[:4096]:
            raise InputError(source, "binary data where a text file was expected")
        number = 0
        try:
            for number, raw in enumerate(f, start=1):
                try:
                    text = raw.decode("utf-8-sig" if number == 1 else "utf-8")
                except UnicodeDecodeError as exc:
                    raise InputError(source, f"not UTF-8 text (byte {exc.start} of the line)", number) from None
                yield number, text.rstrip("\r\n")
        except OSError as exc:
            raise InputError(source, f"cannot read: {exc.strerror or exc}", number + 1) from None


def _csv_chunks(path: Path, source: str, chunk_rows: int):
    current = [0]
    refs = []   # ("ref_lat" | "ref_lon", text) from comment lines, as they stream past

    def texts():
        for n, raw in _text_lines(path, source):
            stripped = raw.lstrip()
            if stripped.startswith("#"):
                comment = stripped[1:].strip()
                if comment.startswith(("ref_lat:", "ref_lon:")):
                    refs.append(tuple(part.strip() for part in comment.split(":", 1)))
                continue
            if raw.strip():
                current[0] = n
                yield raw

    def meta() -> dict:
        return _reference_metadata(refs, source)

    reader = csv.reader(texts())
    columns = None
    try:
        header_fields = next(reader, None)
        if header_fields is None:
            raise InputError(source, "empty file (expected a header t,x,y,vx,vy)")
        header = [h.strip() for h in header_fields]
        columns = _Columns(source, header)
        emitted = False
        try:
            for values in reader:
                if len(values) != len(header):
                    raise InputError(source, f"expected {len(header)} fields, found {len(values)}", current[0])
                columns.add(current[0], {h: v.strip() for h, v in zip(header, values)})
                if columns.rows >= chunk_rows:
                    emitted = True
                    yield columns.take(meta())
        except InputError:
            if columns.rows:  # the good rows before the bad one, then the error
                yield columns.take(meta())
            raise
    except csv.Error as exc:
        if columns is not None and columns.rows:
            yield columns.take(meta())
        if "field larger than field limit" in str(exc):
            raise InputError(source, f"a field is longer than {csv.field_size_limit()} bytes "
                                     "(not a track file?)", current[0]) from None
        raise InputError(source, f"malformed CSV: {exc}", current[0]) from None
    if columns.rows or not emitted:
        if not columns.rows:
            raise InputError(source, "no data rows")
        yield columns.take(meta())


def _jsonl_chunks(path: Path, source: str, chunk_rows: int):
    columns = None
    emitted = False
    meta: dict = {}
    try:
        for number, raw in _text_lines(path, source):
            if not raw.strip():
                continue
            try:
                obj = json.loads(raw)
            except json.JSONDecodeError as exc:
                raise InputError(source, f"invalid JSON: {exc.msg}", number) from None
            except RecursionError:
                raise InputError(source, "invalid JSON: nested too deeply", number) from None
            if not isinstance(obj, dict):
                raise InputError(source, "each line must be a JSON object", number)
            if "#" in obj:          # a metadata line (the reference point)
                meta.update(_reference_metadata([(k, obj[k]) for k in ("ref_lat", "ref_lon") if k in obj], source))
                continue
            if columns is None:
                columns = _Columns(source, obj)
            else:
                extra = [c for c in OPTIONAL_COLUMNS if c in obj and c not in columns.names]
                if extra:
                    raise InputError(source, f"column {extra[0]!r} is not in the first row", number)
            columns.add(number, {k: (None if v is None else str(v)) for k, v in obj.items()})
            if columns.rows >= chunk_rows:
                emitted = True
                yield columns.take(meta)
    except InputError:
        if columns is not None and columns.rows:  # the good rows before the bad one, then the error
            yield columns.take(meta)
        raise
    if columns is None or not (columns.rows or emitted):
        raise InputError(source, "no data rows")
    if columns.rows:
        yield columns.take(meta)


def iter_track_chunks(path: str | Path, chunk_rows: int = CHUNK_ROWS):
    """Read a track in chunks of at most ``chunk_rows`` rows, streaming (bounded memory).

    Same formats and checks as :func:`read_track`; an error in a row is
    raised when the reader gets there, after the rows before it were yielded
    (the last of them as a short chunk), so a caller can keep what it
    computed from them.

    Yields
    ------
    Track
        Consecutive rows; each chunk's ``name`` is the file name.
    """
    path = Path(path)
    if chunk_rows < 1:
        raise ValueError("chunk_rows must be >= 1")
    if path.suffix.lower() in (".jsonl", ".ndjson"):
        yield from _jsonl_chunks(path, str(path), chunk_rows)
    else:
        yield from _csv_chunks(path, str(path), chunk_rows)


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
        If the file is missing, empty, lacks a column, holds a non-number or a
        field longer than the CSV field limit (128 KiB).  Non-finite numbers
        (``nan``, ``inf``) are kept: the monitor skips them.

    See Also
    --------
    iter_track_chunks : the same, streamed in bounded memory.
    """
    chunks = list(iter_track_chunks(path))
    if len(chunks) == 1:
        return chunks[0]
    cols = ["t", "x", "y", "vx", "vy", "sigma_position", "sigma_velocity"]
    joined = {c: None if getattr(chunks[0], c) is None else np.concatenate([getattr(k, c) for k in chunks])
              for c in cols}
    return Track(**joined, name=chunks[0].name, metadata=dict(chunks[-1].metadata))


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

"""Shared helpers for the flight-log readers (not public API)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from premonitor.io.errors import InputError


def read_bytes(path: Path) -> bytes:
    """Whole file as bytes, or an :class:`InputError` naming the file."""
    path = Path(path)
    source = str(path)
    if path.is_dir():
        raise InputError(source, "is a directory, expected a file")
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError(source, "file not found") from None
    except OSError as exc:
        raise InputError(source, f"cannot read: {exc.strerror or exc}") from None


def read_text(path: Path) -> str:
    """Whole file as UTF-8 text, or an :class:`InputError` naming the file."""
    source = str(path)
    data = read_bytes(path)
    if b"\x00" in data[:4096]:
        raise InputError(source, "binary data where a text file was expected")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(source, f"not UTF-8 text (byte {exc.start})") from None


def read_csv_table(path: Path, required: tuple[str, ...] = ()) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header and data rows of a comma-separated file.

    Blank lines and ``#`` comment lines are skipped.  Every data row must have
    as many fields as the header (a shorter last row means a truncated file).

    Returns
    -------
    header : list of str
        Column names, stripped.
    rows : list of (line_number, fields)
    """
    source = str(path)
    text = read_text(path)
    lines = [(i, raw) for i, raw in enumerate(text.splitlines(), start=1)
             if raw.strip() and not raw.lstrip().startswith("#")]
    if not lines:
        raise InputError(source, "empty file (no header row)")
    try:
        parsed = list(csv.reader([raw for _, raw in lines]))
    except csv.Error as exc:
        problem = (f"a field is longer than {csv.field_size_limit()} bytes" if "field larger" in str(exc)
                   else f"malformed CSV: {exc}")
        raise InputError(source, problem) from None
    header = [h.strip() for h in parsed[0]]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(source, f"missing column(s) {', '.join(repr(c) for c in missing)}", lines[0][0])
    rows = []
    for (number, _), fields in zip(lines[1:], parsed[1:]):
        if len(fields) != len(header):
            last = number == lines[-1][0]
            what = "truncated file: last row" if last and len(fields) < len(header) else "row"
            raise InputError(source, f"{what} has {len(fields)} fields, header has {len(header)}", number)
        rows.append((number, fields))
    if not rows:
        raise InputError(source, "no data rows after the header")
    return header, rows


def parse_number(text: str, source: str, line: int, column: str, *, allow_empty: bool = False) -> float:
    """``float(text)`` or an :class:`InputError` naming file, line and column."""
    text = text.strip()
    if text == "":
        if allow_empty:
            return math.nan
        raise InputError(source, f"column {column!r} is empty", line)
    try:
        return float(text)
    except ValueError:
        shown = repr(text) if len(text) <= 40 else f"{text[:40]!r}... ({len(text)} characters)"
        raise InputError(source, f"column {column!r}: {shown} is not a number", line) from None


def column(header: list[str], rows: list[tuple[int, list[str]]], name: str, source: str,
           *, allow_empty: bool = False) -> np.ndarray:
    """One column (the first of that name) as floats."""
    k = header.index(name)
    return np.array([parse_number(f[k], source, n, name, allow_empty=allow_empty) for n, f in rows])


def require_increasing(t: np.ndarray, source: str, lines: list[int] | None = None) -> None:
    """Raise unless ``t`` is strictly increasing (time must move forward)."""
    bad = np.flatnonzero(~(np.diff(t) > 0))
    if len(bad):
        i = int(bad[0]) + 1
        raise InputError(source, f"time does not increase ({t[i - 1]!r} then {t[i]!r})",
                         None if lines is None else lines[i])


def reference(lat: np.ndarray, lon: np.ndarray, ref: tuple[float, float] | None) -> tuple[float, float]:
    """The tangent-plane reference: ``ref`` if given, else the first fix."""
    if ref is not None:
        lat0, lon0 = float(ref[0]), float(ref[1])
        if not (-90 <= lat0 <= 90 and -180 <= lon0 <= 180):
            raise InputError("reference point", f"({lat0}, {lon0}) is not a latitude/longitude in degrees")
        return lat0, lon0
    return float(lat[0]), float(lon[0])


def check_latlon(lat: np.ndarray, lon: np.ndarray, source: str, lines: list[int] | None = None) -> None:
    """Raise if any latitude/longitude is outside its range (e.g. unscaled 1e7 integers)."""
    bad = np.flatnonzero(~((np.abs(lat) <= 90) & (np.abs(lon) <= 180)))
    if len(bad):
        i = int(bad[0])
        raise InputError(source, f"latitude/longitude ({lat[i]}, {lon[i]}) out of range "
                                 "(expected degrees)", None if lines is None else lines[i])


def full_sigma(value: float | np.ndarray, n: int) -> np.ndarray:
    """A per-row sigma column from a scalar or an array."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()

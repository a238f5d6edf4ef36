"""Reach-table files: a documented, self-describing ``.npz``.

Why ``.npz``: it is numpy's own zip of raw ``.npy`` arrays, readable without
pickle (``allow_pickle=False``), with no extra dependency, loads in tens of
milliseconds, and each member carries its dtype and shape.  HDF5 or Zarr would
add a dependency for no gain at this size (tens of MB).

Members (all arrays; ``S`` speed cells, ``K`` grid points, ``N`` steps, ``P``
pieces, ``V`` vertices, ``n`` state components, ``m`` inputs):

==================  =========================  ==========================================
``format``          uint8 bytes                ``b"premonitor-reach-table"``
``format_version``  int64 ()                   :data:`FORMAT_VERSION`
``spec_json``       uint8 bytes                canonical JSON of the :class:`TableSpec`
``vertices``        float64 (S, K, N, P, V, 2) body-frame polygons, CCW, padded by repetition
``hull_low/high``   float64 (S, K, N, n)       interval hull of the state per step
``input_low/high``  float64 (S, K, N, m)       interval hull of the input per step
``grid_points``     float64 (K, m)             the input grid
``speed_edges``     float64 (S + 1,)           speed cell edges
``checksum``        uint8 bytes                SHA-256 hex of everything above
==================  =========================  ==========================================

The checksum covers the format tag, version, spec and every array's dtype,
shape and bytes (C order, little endian), in the order above.  Loading verifies
it, so a flipped byte, a truncated file or an edited spec is refused.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from premonitor.io.errors import InputError
from premonitor.table.spec import TableSpec

FORMAT_TAG = b"premonitor-reach-table"
FORMAT_VERSION = 1
_ARRAYS = ("vertices", "hull_low", "hull_high", "input_low", "input_high", "grid_points", "speed_edges")


@dataclass(frozen=True)
class ReachTable:
    """A loaded (or freshly computed) reach table."""

    spec: TableSpec
    vertices: np.ndarray
    hull_low: np.ndarray
    hull_high: np.ndarray
    input_low: np.ndarray
    input_high: np.ndarray
    grid_points: np.ndarray
    speed_edges: np.ndarray

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in _ARRAYS}

    def checksum(self) -> str:
        """SHA-256 hex digest of the content (see module docstring)."""
        return _checksum(self.spec.to_json(), self.arrays())

    def speed_cell(self, speed: float) -> int | None:
        """Index of the speed cell whose closed interval contains ``speed`` (None if outside)."""
        edges = self.speed_edges
        if not (edges[0] <= speed <= edges[-1]):
            return None
        # arithmetic guess, then corrected against the stored edges (closed cells: an edge speed
        # may use either neighbour, both contain it)
        i = min(max(int((speed - edges[0]) / (edges[1] - edges[0])), 0), len(edges) - 2)
        while i > 0 and speed < edges[i]:
            i -= 1
        while i < len(edges) - 2 and speed > edges[i + 1]:
            i += 1
        return i


def _checksum(spec_json: str, arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    digest.update(FORMAT_TAG)
    digest.update(str(FORMAT_VERSION).encode())
    digest.update(spec_json.encode())
    for name in _ARRAYS:
        a = np.ascontiguousarray(arrays[name], dtype=np.dtype(arrays[name].dtype).newbyteorder("<"))
        digest.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def save_table(table: ReachTable, path: str | Path) -> Path:
    """Write ``table`` to ``path`` (``.npz``; uncompressed, so loading is a plain read)."""
    path = Path(path)
    spec_json = table.spec.to_json()
    arrays = table.arrays()
    checksum = _checksum(spec_json, arrays)
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "wb") as f:
        np.savez(f, format=np.frombuffer(FORMAT_TAG, dtype=np.uint8), format_version=np.int64(FORMAT_VERSION),
                 spec_json=np.frombuffer(spec_json.encode(), dtype=np.uint8),
                 checksum=np.frombuffer(checksum.encode(), dtype=np.uint8), **arrays)
    tmp.replace(path)
    return path


def load_table(path: str | Path, expect_model: str | None = None, expect_h: float | None = None) -> ReachTable:
    """Load and verify a reach table.

    Parameters
    ----------
    path : str or pathlib.Path
    expect_model : str, optional
        Refuse a table for another model.
    expect_h : float, optional
        Refuse a table for another time step.

    Raises
    ------
    InputError
        Missing, truncated or corrupted file, unknown format or version, checksum
        mismatch, or a spec that does not match the expectations.
    """
    source = str(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            members = {name: npz[name] for name in npz.files}
    except FileNotFoundError:
        raise InputError(source, "table file not found") from None
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError, zipfile.LargeZipFile,
            NotImplementedError) as exc:  # NotImplementedError: a corrupted zip header ("zip file version")
        raise InputError(source, f"not a readable reach table (corrupted or truncated): {exc}") from None
    need = {"format", "format_version", "spec_json", "checksum", *_ARRAYS}
    missing = need - set(members)
    if missing:
        raise InputError(source, f"not a premonitor reach table (missing {', '.join(sorted(missing))})")
    if members["format"].tobytes() != FORMAT_TAG:
        raise InputError(source, "not a premonitor reach table (wrong format tag)")
    version = int(members["format_version"])
    if version != FORMAT_VERSION:
        raise InputError(source, f"table format version {version}, this premonitor reads {FORMAT_VERSION}")
    spec_json = members["spec_json"].tobytes().decode("utf-8", errors="replace")
    arrays = {name: members[name] for name in _ARRAYS}
    if _checksum(spec_json, arrays) != members["checksum"].tobytes().decode("ascii", errors="replace"):
        raise InputError(source, "checksum mismatch: the table is corrupted or was modified")
    try:
        spec = TableSpec.from_dict(json.loads(spec_json), source)
    except json.JSONDecodeError as exc:
        raise InputError(source, f"table spec is not valid JSON: {exc}") from None
    if spec.to_json() != spec_json:
        raise InputError(source, "table spec does not round-trip (written by an incompatible premonitor)")
    table = ReachTable(spec, **arrays)
    _check_shapes(table, source)
    if expect_model is not None and spec.model != expect_model:
        raise InputError(source, f"table is for model {spec.model!r}, the monitor uses {expect_model!r}")
    if expect_h is not None and abs(spec.h - expect_h) > 1e-12:
        raise InputError(source, f"table step h = {spec.h} s, the monitor uses h = {expect_h} s")
    return table


def _check_shapes(table: ReachTable, source: str) -> None:
    spec = table.spec
    s, k, n = spec.speed_cells, len(spec.input_grid()), spec.steps
    v = table.vertices
    if v.ndim != 6 or v.shape[:3] != (s, k, n) or v.shape[-1] != 2:
        raise InputError(source, f"vertices shape {v.shape} does not match the spec ({s}, {k}, {n}, P, V, 2)")
    if not np.array_equal(table.grid_points, spec.input_grid().points):
        raise InputError(source, "grid points do not match the spec")
    if not np.allclose(table.speed_edges, spec.speed_edges(), rtol=0, atol=1e-12):
        raise InputError(source, "speed edges do not match the spec")
    if not np.all(np.isfinite(v)):
        raise InputError(source, "table holds non-finite vertices")

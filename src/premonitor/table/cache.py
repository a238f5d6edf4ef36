"""A per-user cache of built-in tables, built on first use.

Location: ``$PREMONITOR_CACHE`` or ``$XDG_CACHE_HOME/premonitor`` or
``~/.cache/premonitor``; the file name carries a hash of the spec and of the
source of everything that decides a table's sets (the reachability engine, the
forward models and the table builder), so a changed preset, engine or model is
rebuilt, and
every load verifies the checksum as usual.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from premonitor.io.errors import InputError
from premonitor.table.build import precompute
from premonitor.table.spec import preset
from premonitor.table.store import load_table, save_table


def cache_dir() -> Path:
    """The cache folder (created if missing)."""
    root = os.environ.get("PREMONITOR_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "premonitor")
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def table_sources() -> list[Path]:
    """The source files that decide a table's sets, sorted.

    The reachability engine, the forward models (a model's bounds feed the
    engine) and the table's builder and spec.
    """
    package = Path(__file__).parent.parent
    return sorted([*(package / "reachability").glob("*.py"), *(package / "models").glob("*.py"),
                   package / "table" / "build.py", package / "table" / "spec.py"])


def _engine_digest() -> bytes:
    """Hash of :func:`table_sources` (names relative to the package, and contents)."""
    package = Path(__file__).parent.parent
    digest = hashlib.sha256()
    for source in table_sources():
        digest.update(str(source.relative_to(package)).encode())
        digest.update(source.read_bytes())
    return digest.digest()


def table_digest(spec) -> str:
    """A short hash of ``spec`` and of :func:`table_sources`: equal digests mean equal tables."""
    return hashlib.sha256(spec.to_json().encode() + _engine_digest()).hexdigest()[:16]


def cached_preset_table(name: str = "paper-ct", workers: int | None = None, log=print) -> Path:
    """Path of the built-in table ``name``, building and caching it if needed."""
    spec = preset(name)
    path = cache_dir() / f"{name}-{table_digest(spec)}.npz"
    if path.exists():
        try:
            load_table(path)
            return path
        except InputError:
            log(f"cached table {path} is unusable: rebuilding")
    log(f"building the {name} reach table ({spec.cells} sets) into {path} ...")
    save_table(precompute(spec, workers=workers or os.cpu_count() or 1), path)
    return path

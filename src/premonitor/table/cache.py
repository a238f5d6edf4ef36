"""A per-user cache of built-in tables, built on first use.

Location: ``$PREMONITOR_CACHE`` or ``$XDG_CACHE_HOME/premonitor`` or
``~/.cache/premonitor``; the file name carries a hash of the spec and of the
reachability engine's source, so a changed preset or engine is rebuilt, and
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


def _engine_digest() -> bytes:
    """Hash of the reachability package's source files (the engine that builds tables)."""
    import premonitor.reachability as engine
    digest = hashlib.sha256()
    for source in sorted(Path(engine.__file__).parent.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    return digest.digest()


def cached_preset_table(name: str = "paper-ct", workers: int | None = None, log=print) -> Path:
    """Path of the built-in table ``name``, building and caching it if needed."""
    spec = preset(name)
    digest = hashlib.sha256(spec.to_json().encode() + _engine_digest()).hexdigest()[:16]
    path = cache_dir() / f"{name}-{digest}.npz"
    if path.exists():
        try:
            load_table(path)
            return path
        except InputError:
            log(f"cached table {path} is unusable: rebuilding")
    log(f"building the {name} reach table ({spec.cells} sets) into {path} ...")
    save_table(precompute(spec, workers=workers or os.cpu_count() or 1), path)
    return path

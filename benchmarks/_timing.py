"""Timing helpers shared by the benchmark scripts (run as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import time
from pathlib import Path

from premonitor.table import precompute, save_table


def timed_precompute(spec, workers: int, path: Path):
    """Precompute ``spec`` on ``workers`` processes and save it to ``path``.

    Returns ``(table, computed_s, with_writing_s, file_bytes)``: wall seconds of the
    computation alone and with the file written.
    """
    started = time.perf_counter()
    table = precompute(spec, workers=workers, progress=False)
    computed = time.perf_counter() - started
    save_table(table, path)
    return table, computed, time.perf_counter() - started, path.stat().st_size

"""Issue 13 item 11: docs/reachability.md states the table's real size and dtype."""

import re
from pathlib import Path

import numpy as np

from premonitor.table import load_table, preset

DOC = Path(__file__).parents[1] / "docs" / "reachability.md"


def _bytes_per_cell(table) -> tuple[int, int]:
    """(bytes of the per-cell arrays per (speed cell, grid point, step), fixed bytes) of a loaded table."""
    s, k, n = table.vertices.shape[:3]
    per = sum(getattr(table, a).nbytes for a in ("vertices", "hull_low", "hull_high", "input_low", "input_high"))
    return per // (s * k * n), table.vertices.shape


def test_table_size_and_dtype_in_the_docs_are_the_real_ones(small_ct_table_path):
    path = small_ct_table_path                 # small-ct, saved once a session (conftest)
    table = load_table(path)
    assert table.vertices.dtype == np.float64
    per_cell, shape = _bytes_per_cell(table)
    # the file is the arrays plus a few hundred bytes of header: the per-cell figure predicts it
    s, k, n = shape[:3]
    assert abs(path.stat().st_size - per_cell * s * k * n) < 20_000
    # paper-ct: same per-set layout, 280 speed cells x 21 grid points x 15 steps
    spec = preset("paper-ct")
    cells = round((spec.speed_max - spec.speed_min) / spec.speed_cell) * spec.inputs[0][3] * spec.steps
    assert spec.max_generators == preset("small-ct").max_generators and spec.split == preset("small-ct").split
    expected_mb = per_cell * cells / 1e6
    text = DOC.read_text()
    stated = [float(m) for m in re.findall(r"\(([\d.]+) MB\) on disk", text)]
    assert stated and abs(stated[0] - expected_mb) < 0.05, (stated, expected_mb)
    assert "float64" in text and "float32\ntable at P = 1 is" not in text

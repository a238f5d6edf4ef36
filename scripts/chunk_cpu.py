"""CPU time of table chunks under two builds of `table/build.py`, alternating, in one process.

Usage: git show d63ffca:src/premonitor/table/build.py > /tmp/build_old.py
       python scripts/chunk_cpu.py /tmp/build_old.py SPEC.toml
Six chunks spread over the speed range are computed by the old module and the current one in turn
(`compute_chunk`, one process, `time.process_time`); prints both totals and their ratio
(docs/results/fixed-wing-lofo-graded/auto/README.md, "Precompute cost").
"""

from __future__ import annotations

import importlib.util
import sys
import time

from premonitor.table import build as current
from premonitor.table.spec import TableSpec


def main() -> None:
    loader = importlib.util.spec_from_file_location("build_old", sys.argv[1])
    old = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(old)
    spec = TableSpec.from_toml(sys.argv[2])
    text = spec.to_json()
    chunks = current._chunks(spec)
    pick = [chunks[round(i * (len(chunks) - 1) / 5)] for i in range(6)]
    old.compute_chunk(text, *pick[0])              # warm-up: imports in both
    current.compute_chunk(text, *pick[0])
    total = {"old": 0.0, "new": 0.0}
    for j, (a, b) in enumerate(pick):
        order = [("old", old), ("new", current)] if j % 2 == 0 else [("new", current), ("old", old)]
        for name, module in order:
            start = time.process_time()
            module.compute_chunk(text, a, b)
            total[name] += time.process_time() - start
    print(f"CPU of {len(pick)} chunks: old {total['old']:.2f} s, new {total['new']:.2f} s, "
          f"ratio new / old {total['new'] / total['old']:.3f}")


if __name__ == "__main__":
    main()

"""Count the in-sample cells higher / not lower than the best baseline in ``insample_diagnosis.py cells`` output.

Usage: python scripts/insample_cell_counts.py CELLS.md...   (one file per fold; prints each and their sum)

Counts the cells FA <= 10, 20, ..., 70 % (the 21 per fold that ``scripts/curve_compare.py`` scores; the FA <= 5 %
column is left out): ``+`` is higher, ``+`` or ``=`` not lower.
"""
from __future__ import annotations

import sys


def counts(path: str) -> tuple[int, int]:
    """``(higher, not lower)`` of one ``cells`` table."""
    higher = not_lower = 0
    for line in open(path):
        if not line.startswith("| ") or "horizon" in line:
            continue
        for cell in line.strip().strip("|").split("|")[2:]:     # drop the horizon and FA <= 5 % columns
            cell = cell.strip()
            higher += cell.startswith("+")
            not_lower += cell.startswith(("+", "="))
    return higher, not_lower


if __name__ == "__main__":
    total = [0, 0]
    for p in sys.argv[1:]:
        h, n = counts(p)
        total[0] += h
        total[1] += n
        print(f"{p}: {h} / {n}")
    print(f"both: {total[0]} / {total[1]}")

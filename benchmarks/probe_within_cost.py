"""Where the within-horizon steps' kernel time goes, on one captured dense tick (prints figures; not a test).

Usage: ``python benchmarks/probe_within_cost.py [--vehicles 10000] [--layout dense] [--repeat 3] [--lazy]``

The tick of :mod:`bench_kernel_grid` (its capture) is given to copies of this checkout's
:mod:`premonitor.table.kernels`, each edited as text and imported from a temporary folder (numba's
cache is written there), alternating, CPU time on one core, both questions asked (every step):

* ``as is``: the kernel unchanged;
* ``no tests between``: at the steps between the at-horizon steps, the grid points that the lookup
  grid leaves undecided are not tested further (taken as apart: wrong bounds, timing only);
* ``no grid between``: at those steps nothing is looked up or tested (all apart);
* ``no within sums``: the within-horizon sums are not formed.

Every within step exact (the kernel's eager mode, as before the lazy within steps), or with ``--lazy``
the captured call's own exact within steps and threshold (the fleet's; docs/fleet.md, "Lazy within steps").

Differences of these times split the kernel's time into the at-horizon steps, the grid lookups and
the tests per set between them, and the sums.  Also per vehicle: grid lookups, grid points asked
and grid points left to the tests per set, at the at-horizon steps and between them; and how many
of the lookups between the at-horizon steps a swept pre-check could skip at best (the union of the
per-step grids' ``meets`` and ``touch`` masks over the steps between two at-horizon steps, which a
swept grid would over-cover).
"""

from __future__ import annotations

import os
import sys

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import importlib.util  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import bench_kernel_grid  # noqa: E402
from premonitor.table import kernels  # noqa: E402

SOURCE = Path(kernels.__file__).read_text()
STILL = "                            if still != np.uint64(0):\n"
WANTED = "wanted = every_point if is_at[step] else (ask[g] if step < n_within else np.uint64(0))"
SUMS = ("                    _within_sums(first_mask, n_within, groups, per_step, k_count, piece_weights, v, o, before, "
        "within,\n                                 exact_step, lazy_within)\n")
FIRST = "            for iv in range(n_iv):\n                swept_done[iv] = False\n"
COUNT = "                            if grid_counts:\n"

VARIANTS = {
    "as is": [],
    "no tests between": [(STILL, "                            if not is_at[step]:\n"
                                 "                                still = np.uint64(0)\n" + STILL)],
    "no grid between": [(WANTED, "wanted = every_point if is_at[step] else np.uint64(0)")],
    "no within sums": [(SUMS, "                    pass\n")],
}
# counts: counters[9 + 5 b + i] (counters[7], [8]: the kernel's time-to-violation rescans, those by the grids alone), b = 0 at the at-horizon steps, 1 between; i: lookups, asked, left to the tests,
# lookups leaving some, lookups a swept pre-check could skip at best
COUNTS = [(FIRST, FIRST + """            swept = np.zeros(last, dtype=np.uint64)
            for s2 in range(last):
                if is_at[s2] or not near[s2, o, 0] or groups != 1:
                    continue
                mm, tt = _grid_masks(grid_frame, grid, lo, hi_cell, s2, 0, p_count, ob, o, n_w, centre_x[o],
                                     centre_y[o], ob_bbox, so)
                a = s2
                while a > 0 and not is_at[a - 1]:
                    a -= 1
                b = s2
                while b + 1 < last and not is_at[b + 1]:
                    b += 1
                for s3 in range(a, b + 1):
                    swept[s3] |= mm | tt
"""), (COUNT, """                            b5 = 9 if is_at[step] else 14
                            counters[b5] += 1
                            counters[b5 + 1] += _bit_count(wanted)
                            counters[b5 + 2] += _bit_count(still)
                            counters[b5 + 3] += still != np.uint64(0)
                            counters[b5 + 4] += (not is_at[step]) and (wanted & swept[step]) == np.uint64(0)
""" + COUNT)]


def variant(name: str, edits: list, folder: Path):
    """A copy of the kernel module with ``edits`` (text replacements), imported from ``folder``."""
    text = SOURCE
    for old, new in edits:
        if text.count(old) != 1:
            raise SystemExit(f"{name}: the kernel's text changed ({old.strip()[:60]!r}); update this probe")
        text = text.replace(old, new)
    path = folder / f"probe_{len(list(folder.iterdir()))}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def call_args(base: list, counters: int = 7, lazy: bool = False) -> list:
    """The captured call's arguments with fresh outputs; every within step exact unless ``lazy`` (the fleet's)."""
    a = list(base) if lazy else bench_kernel_grid._eager(base)
    a[-3] = np.zeros_like(base[-3])
    a[-2] = np.zeros_like(base[-2])
    a[-1] = np.zeros(counters, dtype=np.int64)
    return a


def main() -> None:
    args, base = bench_kernel_grid.captured_tick()
    lazy = "--lazy" in sys.argv
    v = args.vehicles
    folder = Path(tempfile.mkdtemp(prefix="premonitor-probe-within-"))
    print(f"{args.layout} layout, V = {v}, one captured tick, both questions "
          f"({'lazy within steps' if lazy else 'every step exact'}), one core, CPU time, "
          f"best of {args.repeat} (load average {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    counted = variant("counts", COUNTS, folder)
    a = call_args(base, 19, lazy)
    counted.lookup_bounds(*a)
    c = a[-1] / v
    for b, where in ((0, "at the at-horizon steps"), (1, "between them")):
        i = 9 + 5 * b
        print(f"per vehicle {where}: {c[i]:.1f} grid lookups, {c[i + 1]:.1f} grid points asked, {c[i + 2]:.1f} left "
              f"to the tests per set (by {c[i + 3]:.1f} lookups)")
    print(f"a swept pre-check (union of the steps between two at-horizon steps) could skip at best {c[18]:.1f} of "
          f"the {c[14]:.1f} lookups between; exact tests {c[2]:.1f} per vehicle in all; time-to-violation "
          f"intervals scanned again {c[7]:.2f} per vehicle")
    calls = [(name, variant(name, edits, folder).lookup_bounds, call_args(base, 9, lazy))
             for name, edits in VARIANTS.items()]
    for _, f, a in calls:
        f(*a)
    times = {name: [] for name, _, _ in calls}
    for _ in range(args.repeat):
        for name, f, a in calls:
            start = time.thread_time()
            f(*a)
            times[name].append(time.thread_time() - start)
    best = {name: min(t) * 1e3 for name, t in times.items()}
    for name in times:
        print(f"{name:>17}: {best[name]:7.1f} ms")
    whole = best["as is"]
    print(f"split of {whole:.1f} ms: at-horizon steps and the rest {best['no grid between']:.1f} ms, grid lookups "
          f"between {best['no tests between'] - best['no grid between']:.1f} ms, tests per set between "
          f"{whole - best['no tests between']:.1f} ms; within sums {whole - best['no within sums']:.1f} ms")


if __name__ == "__main__":
    main()

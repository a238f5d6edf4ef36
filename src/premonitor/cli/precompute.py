"""``premonitor precompute``: build a reach table."""

from __future__ import annotations

import time

from premonitor.cli.common import positive_int


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "precompute", help="build a reach table from a spec or a preset",
        description="Compute the reach sets of every speed cell x input grid point for steps 1..N and write a "
                    "checksummed table. Presets: paper-ct, paper-ct-tight, alfa-ct, dubins, small-ct, "
                    "px4-fixed-wing, alfa-fixed-wing (an unknown name lists every preset).")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--spec", help="table spec (TOML)")
    source.add_argument("--preset", help="built-in spec name (paper-ct, paper-ct-tight, alfa-ct, dubins, small-ct, "
                                             "px4-fixed-wing, alfa-fixed-wing; an unknown name lists them all)")
    parser.add_argument("--out", required=True, help="table file to write (.npz)")
    parser.add_argument("--workers", type=positive_int, default=None,
                        help="local worker processes (default: all cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler (tcp://host:port)")
    parser.add_argument("--progress", action="store_true", default=None, help="force a progress bar")
    parser.set_defaults(func=run)


def run(args) -> int:
    import os

    from premonitor.table import TableSpec, precompute, preset, save_table
    from premonitor.versions import versions_line
    spec = TableSpec.from_toml(args.spec) if args.spec else preset(args.preset)
    workers = args.workers or (os.cpu_count() or 1)
    started = time.perf_counter()
    table = precompute(spec, workers=workers, scheduler=args.scheduler, progress=args.progress)
    computed = time.perf_counter() - started
    path = save_table(table, args.out)
    total = time.perf_counter() - started
    size = path.stat().st_size
    print(f"precompute: {spec.cells} sets ({spec.speed_cells} speed cells x {len(spec.input_grid())} inputs), "
          f"{spec.steps} steps, degree {spec.degree}: {computed:.2f} s computing, {total:.2f} s with writing "
          f"({1e3 * computed / spec.cells:.2f} ms per set), {size / 1e6:.1f} MB -> {path}")
    print(f"checksum sha256 {table.checksum()}")
    print(f"built with {versions_line()}")
    return 0

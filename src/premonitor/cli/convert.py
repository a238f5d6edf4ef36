"""``premonitor convert``: any supported flight log to the project track format.

Example::

    premonitor convert ../shared/data/alfa-sequence --resample 0.4 -o flight.csv

The output CSV starts with ``#`` comment lines recording the source file, format,
frame, reference point and the rest of the reader's metadata.  The reference
point lines (``# ref_lat: ...``, ``# ref_lon: ...``) are read back by
:func:`premonitor.io.track.read_track`, so lon/lat (GeoJSON) obstacles are
projected about the same point as the track (``docs/obstacles.md``).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from premonitor.cli.common import positive_float
from premonitor.io.errors import InputError
from premonitor.io.flight import FORMATS, read_flight
from premonitor.io.track import Track, track_reference, write_track


def register(subparsers) -> None:
    """Add the ``convert`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(
        "convert", help="convert a flight log to the project track CSV (ENU t,x,y,vx,vy)",
        description="Convert a flight log (ALFA, IGC, Stone Soup, PX4 ULog, MAVLink tlog or a "
                    "track file) to the project track format in local ENU metres.")
    p.add_argument("input", metavar="INPUT", help="flight log file (or ALFA sequence directory)")
    p.add_argument("--format", default="auto", choices=("auto",) + FORMATS,
                   help="input format (default: detect from content and suffix)")
    p.add_argument("--resample", type=positive_float, metavar="H", default=None,
                   help="resample onto a uniform grid with step H seconds (linear interpolation)")
    p.add_argument("--ref", type=float, nargs=2, metavar=("LAT", "LON"), default=None,
                   help="tangent-plane reference point in degrees (default: first fix)")
    p.add_argument("-o", "--output", required=True, metavar="TRACK.csv",
                   help="output track file (.csv, or .jsonl for JSON Lines)")
    p.set_defaults(func=run)


def provenance(track: Track, source: str) -> str:
    """Comment text describing where ``track`` came from."""
    lines = [f"converted by premonitor convert from {source}",
             "columns: t (s), x, y (m, local ENU: x east, y north), vx, vy (m/s), "
             "sigma_position (m), sigma_velocity (m/s)"]
    for key, value in track.metadata.items():
        if key == "gaps" and isinstance(value, list) and len(value) > 5:
            value = f"{len(value)} gaps, first {value[:5]}"
        lines.append(f"{key}: {value if isinstance(value, str) else json.dumps(value)}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Convert ``args.input`` to ``args.output``; returns the exit code."""
    ref = tuple(args.ref) if args.ref is not None else None
    track = read_flight(args.input, args.format, resample=args.resample, ref=ref)
    if len(track) == 0:
        raise InputError(args.input, "no rows to write")
    try:
        write_track(track, args.output, comment=provenance(track, args.input))
    except OSError as exc:
        raise InputError(args.output, f"cannot write: {exc.strerror or exc}") from None
    finite = np.isfinite(track.x)
    d = np.diff(track.t)
    dt = f", dt median {np.median(d):.3f} s (min {d.min():.3f}, max {d.max():.3f})" if len(d) else ""
    print(f"{args.input} -> {args.output}: {len(track)} rows ({int(finite.sum())} with data) from "
          f"{track.metadata.get('source_format', args.format)}, {track.t[-1] - track.t[0]:.1f} s{dt}",
          file=sys.stdout)
    ref = track_reference(track)
    if ref is not None:
        print(f"reference point (recorded in the track; lon/lat obstacles are projected about it): "
              f"lat {ref[0]:.7f}, lon {ref[1]:.7f}", file=sys.stdout)
    return 0

"""``premonitor report``: a replay as one self-contained HTML page to scrub through.

Example::

    premonitor report flight.csv --obstacles site.geojson --table paper-ct.npz --out report.html

The page (no network: data and script inline) shows the track, the obstacles
coloured by alert level and the reach sets of the selected tick shaded by
posterior weight, a slider and a play button over the ticks, per-obstacle
probability and alert-level timelines and the turn-rate posterior over time
(``docs/report.md``).
"""

from __future__ import annotations

import json
import sys

from premonitor.cli.common import add_monitor_arguments, add_obstacle_arguments, load_obstacles, settings_from_args


def register(subparsers) -> None:
    """Add the ``report`` subcommand to ``subparsers``."""
    parser = subparsers.add_parser(
        "report", help="write a replay as one self-contained HTML page",
        description="Replay a track through the monitor and write one HTML page (no network; data and "
                    "script inline): plan view with the reach sets of the selected tick shaded by posterior "
                    "weight, a slider and play button, probability and alert-level timelines per obstacle, "
                    "and the turn-rate posterior over time.")
    parser.add_argument("track", help="track file (.csv or .jsonl)")
    parser.add_argument("--obstacles", required=True,
                        help="obstacle file (.toml in ENU metres, or .geojson in WGS84 lon/lat)")
    add_obstacle_arguments(parser)
    add_monitor_arguments(parser)
    parser.set_defaults(method="reach")
    parser.add_argument("--out", required=True, metavar="HTML", help="page to write, e.g. report.html")
    parser.add_argument("--title", default=None, help="page title (default: the track's file name)")
    parser.set_defaults(func=run)


def run(args) -> int:
    """Replay and write the page; returns the exit code."""
    from premonitor.io.errors import InputError
    from premonitor.io.track import read_track
    from premonitor.monitor.factory import build_monitor
    from premonitor.monitor.monitor import summarize
    from premonitor.report import report_data, write_report

    if args.method == "reach" and args.table is None:
        from premonitor.table.cache import cached_preset_table
        args.table = str(cached_preset_table("paper-ct"))
    settings = settings_from_args(args)
    track = read_track(args.track)
    obstacles = load_obstacles(args, track)
    monitor = build_monitor(obstacles, settings)
    results = monitor.replay(track)
    data = report_data(track, obstacles, monitor, results, title=args.title or f"premonitor replay: {args.track}")
    try:
        path = write_report(args.out, data)
    except OSError as exc:
        raise InputError(args.out, f"cannot write: {exc.strerror or exc}") from None
    summary = summarize(results)
    print(json.dumps(summary), file=sys.stdout)
    print(f"report: {path} ({path.stat().st_size / 1e6:.1f} MB, {len(results)} ticks)", file=sys.stdout)
    return 0

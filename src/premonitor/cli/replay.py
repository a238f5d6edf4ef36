"""``premonitor replay``: run a recorded track through the monitor."""

from __future__ import annotations

import json
import sys

from premonitor.cli.common import add_monitor_arguments, open_output, settings_from_args


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "replay", help="replay a track through the monitor",
        description="Replay a track (CSV or JSON Lines: t,x,y,vx,vy in local ENU metres) through the monitor "
                    "and write one JSON object per tick.")
    parser.add_argument("track", help="track file (.csv or .jsonl)")
    parser.add_argument("--obstacles", required=True, help="obstacle file (.toml or .geojson, ENU metres)")
    add_monitor_arguments(parser)
    parser.add_argument("--jsonl", metavar="OUT", help="write one JSON object per tick to OUT ('-' for stdout)")
    parser.add_argument("--figure", metavar="PNG", help="also draw the replay to this image file")
    parser.set_defaults(func=run)


def run(args) -> int:
    from premonitor.io.obstacles import read_obstacles
    from premonitor.io.track import read_track
    from premonitor.monitor.factory import build_monitor
    from premonitor.monitor.monitor import summarize

    settings = settings_from_args(args)
    track = read_track(args.track)
    obstacles = read_obstacles(args.obstacles)
    monitor = build_monitor(obstacles, settings)
    out = open_output(args.jsonl)
    results = []
    try:
        for i in range(len(track)):
            sp = None if track.sigma_position is None else float(track.sigma_position[i])
            sv = None if track.sigma_velocity is None else float(track.sigma_velocity[i])
            result = monitor.update(track.t[i], track.x[i], track.y[i], track.vx[i], track.vy[i], sp, sv)
            results.append(result)
            if out is not None:
                out.write(json.dumps(result.to_dict()) + "\n")
    finally:
        if out is not None and out is not sys.stdout:
            out.close()
    summary = summarize(results)
    summary.update(unknown_accounting(results))
    report = sys.stderr if args.jsonl == "-" else sys.stdout
    print(json.dumps(summary), file=report)
    if args.figure:
        from premonitor.plotting import plot_replay
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig = plot_replay(track, results, obstacles)
        fig.savefig(args.figure, dpi=120)
        plt.close(fig)
    return 0


def unknown_accounting(results) -> dict:
    """UNKNOWN ticks by reason and the ticks answered by online reach computation (for the CLI summaries)."""
    import collections
    reasons = collections.Counter(r.reason or "no reason given" for r in results if r.status.value == "UNKNOWN")
    fallback = sum(1 for r in results if r.predictor.endswith(":online_fallback"))
    return {"unknown_reasons": dict(reasons), "online_fallback_ticks": fallback}

"""``premonitor replay``: run a recorded track through the monitor.

The track is read in chunks (:func:`premonitor.io.track.iter_track_chunks`) and
each tick's record is written as soon as it is computed, so memory stays
bounded whatever the file's length and a bad row late in a file costs nothing
already computed: the records before it are written, then the error is
reported (exit code 2).  SIGINT and SIGTERM stop the replay after the current
tick with every complete record flushed and the summary printed (exit code 0,
``"stopped_by": "signal"`` in the summary).
"""

from __future__ import annotations

import itertools
import json
import sys

from premonitor.cli.common import (StopSignals, add_monitor_arguments, add_obstacle_arguments, load_obstacles,
                                  open_output, settings_from_args)
from premonitor.io.errors import InputError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "replay", help="replay a track through the monitor",
        description="Replay a track (CSV or JSON Lines: t,x,y,vx,vy in local ENU metres) through the monitor "
                    "and write one JSON object per tick, as it goes. SIGINT or SIGTERM stops it with every "
                    "complete record flushed.")
    parser.add_argument("track", help="track file (.csv or .jsonl)")
    parser.add_argument("--obstacles", required=True,
                        help="obstacle file (.toml in ENU metres, or .geojson in WGS84 lon/lat)")
    add_obstacle_arguments(parser)
    add_monitor_arguments(parser)
    parser.add_argument("--jsonl", metavar="OUT", help="write one JSON object per tick to OUT ('-' for stdout)")
    parser.add_argument("--figure", metavar="PNG",
                        help="also draw the replay to this image file (keeps every tick in memory)")
    parser.set_defaults(func=run)


def tick_record(result) -> str:
    """The JSON line written for one tick (the one place a per-tick record is built)."""
    return json.dumps(result.to_dict())


def run(args) -> int:
    from premonitor.io.track import iter_track_chunks
    from premonitor.monitor.factory import build_monitor
    from premonitor.monitor.monitor import ReplaySummary

    with StopSignals() as signals:
        settings = settings_from_args(args)
        chunks = iter_track_chunks(args.track)
        first = next(chunks)  # a missing file or bad header fails before the output file is created
        obstacles = load_obstacles(args, first)   # lon/lat obstacles about the track's recorded reference
        monitor = build_monitor(obstacles, settings)
        out = open_output(args.jsonl)
        summary = ReplaySummary()
        kept = [] if args.figure else None    # the figure needs every tick; nothing else does
        track_chunks = [] if args.figure else None
        stopped_by_error = None
        try:
            for chunk in itertools.chain([first], chunks):
                if track_chunks is not None:
                    track_chunks.append(chunk)
                for i in range(len(chunk)):
                    if signals.event.is_set():
                        break
                    sp = None if chunk.sigma_position is None else float(chunk.sigma_position[i])
                    sv = None if chunk.sigma_velocity is None else float(chunk.sigma_velocity[i])
                    result = monitor.update(float(chunk.t[i]), float(chunk.x[i]), float(chunk.y[i]),
                                            float(chunk.vx[i]), float(chunk.vy[i]), sp, sv)
                    summary.add(result)
                    if out is not None:
                        out.write(tick_record(result) + "\n")
                    if kept is not None:
                        kept.append(result)
                if signals.event.is_set():
                    break
                if out is not None:
                    out.flush()
        except InputError as exc:   # a bad row later in the file: what was computed is kept and summarised
            stopped_by_error = exc
        finally:
            if out is not None:
                out.close()
    report = summary.as_dict()
    if signals.event.is_set():
        report["stopped_by"] = "signal"
    if stopped_by_error is not None:
        report["stopped_by"] = "input error"
    to = sys.stderr if args.jsonl == "-" or sys.stdout is None else sys.stdout
    print(json.dumps(report), file=to, flush=True)
    if stopped_by_error is not None:
        raise stopped_by_error           # one-line error and exit 2, after the summary of the rows before it
    if args.figure:
        _figure(args.figure, track_chunks, kept, obstacles)
    return 0


def _figure(path, track_chunks, results, obstacles) -> None:
    from premonitor.io.track import Track
    from premonitor.plotting import plot_replay
    import matplotlib
    import numpy as np
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(results)
    cols = {c: None if getattr(track_chunks[0], c) is None else
            np.concatenate([getattr(k, c) for k in track_chunks])[:n]
            for c in ("t", "x", "y", "vx", "vy", "sigma_position", "sigma_velocity")}
    track = Track(**cols, name=track_chunks[0].name)
    fig = plot_replay(track, results, obstacles)
    fig.savefig(path, dpi=120)
    plt.close(fig)

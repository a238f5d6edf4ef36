"""``premonitor live``: monitor MAVLink vehicles over UDP as they fly."""

from __future__ import annotations

import json
import logging
import signal
import sys
import threading

from premonitor.cli.common import add_monitor_arguments, add_obstacle_arguments, open_output, positive_float, positive_int, settings_from_args
from premonitor.io.errors import InputError


def _ref(text: str) -> tuple[float, float]:
    import argparse
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not LAT,LON in degrees") from None
    if not (abs(lat) <= 90 and abs(lon) <= 180):
        raise argparse.ArgumentTypeError(f"{text!r}: latitude must be in [-90, 90], longitude in [-180, 180]")
    return lat, lon


def _system_id(text: str) -> int:
    import argparse
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value <= 255:
        raise argparse.ArgumentTypeError(f"{text!r}: MAVLink system ids are 0..255")
    return value


def register(subparsers) -> None:
    """Add the ``live`` subcommand to ``subparsers``."""
    parser = subparsers.add_parser(
        "live", help="monitor MAVLink vehicles live over UDP",
        description="Listen for MAVLink LOCAL_POSITION_NED (preferred; NED -> ENU) or GLOBAL_POSITION_INT "
                    "(projected about --ref or the first fix) on UDP, run one monitor per system id on the "
                    "vehicle clock and write one JSON object per vehicle per tick. A vehicle with no accepted "
                    "position for --silence-timeout seconds is reported UNKNOWN. Ctrl-C or SIGTERM stops it "
                    "with the output flushed. Listens on loopback only unless --allow-remote is given.")
    parser.add_argument("endpoint", help="udpin:HOST:PORT to listen on, e.g. udpin:127.0.0.1:14550 "
                                         "(port 0: an ephemeral port, printed on stderr)")
    parser.add_argument("--obstacles", required=True,
                        help="obstacle file (.toml in ENU metres, or .geojson in WGS84 lon/lat, projected about "
                             "--ref or the link's first fix)")
    add_obstacle_arguments(parser, ref=False)
    add_monitor_arguments(parser)
    parser.set_defaults(method=None)  # reach when --table is given, else sampling
    parser.add_argument("--jsonl", metavar="OUT", default="-",
                        help="write one JSON object per record to OUT ('-', the default, for stdout)")
    parser.add_argument("--emit", metavar="udpout:HOST:PORT",
                        help="also send MAVLink COLLISION messages for the alert levels to this address "
                             "(on a change of level, refreshed at 1 Hz while an alert stands; docs/live.md)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="allow listening on a non-loopback address (e.g. udpin:0.0.0.0:14550)")
    parser.add_argument("--ref", type=_ref, metavar="LAT,LON",
                        help="tangent-plane reference for GLOBAL_POSITION_INT in degrees "
                             "(default: the first valid fix of any vehicle)")
    parser.add_argument("--source", choices=("auto", "local", "global"), default="auto",
                        help="position message: auto (LOCAL_POSITION_NED preferred, the default), local or global")
    parser.add_argument("--system-id", type=_system_id, action="append", dest="system_ids", metavar="ID",
                        help="only monitor this MAVLink system id (repeatable; default all)")
    parser.add_argument("--silence-timeout", type=positive_float, default=2.0,
                        help="seconds without an accepted position before a vehicle is reported UNKNOWN, "
                             "repeated each period (default 2)")
    parser.add_argument("--reboot-threshold", type=positive_float, default=3.0,
                        help="a vehicle clock going back more than this many seconds is a reboot: "
                             "its monitor is reset (default 3)")
    parser.add_argument("--max-seconds", type=positive_float, help="stop after this many seconds")
    parser.add_argument("--max-messages", type=positive_int, help="stop after this many position messages")
    parser.add_argument("--quiet", action="store_true", help="no log lines on stderr (the summary is still printed)")
    parser.set_defaults(func=run)


def run(args) -> int:
    """Run ``premonitor live`` with parsed ``args``; returns the exit code (0 after a stop)."""
    from premonitor.io.obstacles import is_geodetic_file, read_geojson_lonlat, read_obstacles
    from premonitor.live import JsonlWriter, LiveConfig, LiveMonitor, parse_endpoint
    from premonitor.live.emit import CollisionEmitter

    if args.method is None:
        args.method = "reach" if args.table else "sampling"
    endpoint = parse_endpoint(args.endpoint, allow_remote=args.allow_remote)
    emitter = None if args.emit is None else CollisionEmitter(args.emit)
    settings = settings_from_args(args)
    if is_geodetic_file(args.obstacles, args.obstacle_crs) and args.ref is None:
        # lon/lat obstacles about the live link's origin: the first GLOBAL_POSITION_INT fix. A LOCAL_POSITION_NED
        # frame is about the autopilot's origin, which the link does not give: those fixes cannot meet them
        if args.source == "local":
            raise InputError("--source local", "lon/lat (GeoJSON) obstacles need --ref LAT,LON, the autopilot's "
                                               "local origin, to be placed in a LOCAL_POSITION_NED frame")
        args.source = "global"
        obstacles = read_geojson_lonlat(args.obstacles)
        if not args.quiet:
            print("premonitor live: lon/lat obstacles without --ref: projected about the first GLOBAL_POSITION_INT "
                  "fix; LOCAL_POSITION_NED is not read (--source global)", file=sys.stderr, flush=True)
    else:
        obstacles = read_obstacles(args.obstacles, ref=args.ref, crs=args.obstacle_crs)
    config = LiveConfig(silence_timeout=args.silence_timeout, reboot_threshold=args.reboot_threshold, ref=args.ref,
                        position_source=args.source,
                        system_ids=None if args.system_ids is None else frozenset(args.system_ids))
    try:
        live = LiveMonitor(obstacles, settings, endpoint, config, emitter=emitter)
    except ImportError as exc:
        raise InputError("--method reach", f"the reach table predictor is not available ({exc}); "
                                           f"use --method sampling") from None

    live.open()  # bind before creating the output file: a port in use leaves nothing behind
    logger = logging.getLogger("premonitor.live")
    level = logger.level
    handler = None
    if not args.quiet:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("premonitor live: %(message)s"))
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)
    stop = threading.Event()
    previous = {}
    out = None
    try:
        out = open_output(args.jsonl)
        writer = JsonlWriter(out)
        live.sink = writer
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, lambda signum, frame: stop.set())
        print(f"premonitor live: listening on {live.address_text}", file=sys.stderr, flush=True)
        summary = live.run(stop, max_seconds=args.max_seconds, max_messages=args.max_messages)
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
        live.close()
        if handler is not None:
            logger.removeHandler(handler)
            logger.setLevel(level)
        if out is not None:
            try:
                out.flush()
            finally:
                if out is not sys.stdout:
                    out.close()
    summary["records_written"] = writer.written
    summary["stopped_by"] = "signal" if stop.is_set() else "limit"
    print(json.dumps(summary), file=sys.stderr, flush=True)
    return 0

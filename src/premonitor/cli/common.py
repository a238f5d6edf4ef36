"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import sys
import threading

from premonitor.io.errors import InputError


def parse_horizons(text: str) -> tuple[float, ...]:
    """``"2,4,6"`` -> ``(2.0, 4.0, 6.0)``; InputError on anything else."""
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError("--horizons", f"{text!r} is not a comma-separated list of seconds") from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise InputError("--horizons", f"{text!r}: horizons must be positive and finite")
    return values


def _float_in(text: str, accept, what: str) -> float:
    """``float(text)`` if ``accept(value)``, else argparse.ArgumentTypeError saying it ``must be {what}``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not accept(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be {what}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    return _float_in(text, lambda v: math.isfinite(v) and v > 0, "positive and finite")


def nonneg_float(text: str) -> float:
    """argparse type: a finite float >= 0."""
    return _float_in(text, lambda v: math.isfinite(v) and v >= 0, "finite and >= 0")


def unit_float(text: str) -> float:
    """argparse type: a float in [0, 1]."""
    return _float_in(text, lambda v: 0.0 <= v <= 1.0, "in [0, 1]")


def unit_open_float(text: str) -> float:
    """argparse type: a float in (0, 1)."""
    return _float_in(text, lambda v: 0.0 < v < 1.0, "in (0, 1)")


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


class OutputFile:
    """A text output (a file, or stdout for ``-``) whose write errors name it.

    A full disk or an I/O error becomes an :class:`InputError` naming the file
    (``/dev/full: cannot write: No space left on device``); a closed pipe is
    let through as :class:`BrokenPipeError` for the command line to end
    quietly.  Stdout is flushed, never closed.
    """

    def __init__(self, path: str) -> None:
        self.path = path
        if path == "-":
            if sys.stdout is None:  # started with stdout closed (``>&-``)
                raise InputError("--jsonl -", "standard output is closed; give a file name")
            self.label, self.file = "standard output", sys.stdout
        else:
            self.label = path
            try:
                self.file = open(path, "w", encoding="utf-8")
            except OSError as exc:
                raise InputError(path, f"cannot open for writing: {exc.strerror or exc}") from None

    def _guard(self, call, *args):
        try:
            return call(*args)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise InputError(self.label, f"cannot write: {exc.strerror or exc}") from None

    def write(self, text: str) -> None:
        self._guard(self.file.write, text)

    def flush(self) -> None:
        self._guard(self.file.flush)

    def close(self) -> None:
        """Flush; close unless it is stdout."""
        if self.file is sys.stdout:
            self.flush()
        else:
            self._guard(self.file.close)


def open_output(path: str | None) -> OutputFile | None:
    """``-`` -> stdout, a path -> a file opened for writing, None -> None (see :class:`OutputFile`)."""
    if path is None:
        return None
    return OutputFile(path)


def silence_stdout() -> None:
    """After a closed pipe: point stdout at /dev/null so the interpreter's last flush stays quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, AttributeError, ValueError):
        pass


class StopSignals:
    """SIGINT and SIGTERM set :attr:`event` instead of killing the process (main thread only).

    Use as a context manager; the previous handlers come back on exit.
    """

    def __init__(self) -> None:
        self.event = threading.Event()
        self._previous: dict = {}

    def __enter__(self) -> "StopSignals":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, lambda signum, frame: self.event.set())
        return self

    def __exit__(self, *exc) -> None:
        for sig, old in self._previous.items():
            signal.signal(sig, old)
        self._previous.clear()


#: A number argparse should read as a value, not an option: ``-1``, ``-.5``, ``-1e-12``, ``-inf``.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class ArgumentParser(argparse.ArgumentParser):
    """argparse with negative numbers in scientific notation read as values (``--turn-rate -1e-12``)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER


def add_monitor_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by replay, demo and live."""
    parser.add_argument("--horizons", default="2,4,6", help="prediction horizons in seconds (default 2,4,6)")
    parser.add_argument("--method", choices=("sampling", "reach"), default="sampling",
                        help="predictor: Monte-Carlo sampling or the precomputed reach table")
    parser.add_argument("--table", help="reach table file (for --method reach)")
    parser.add_argument("--epsilon", type=unit_float, default=0.3, help="epsilon transition weight (default 0.3)")
    parser.add_argument("--threshold", type=unit_float, default=0.95, help="alarm threshold (default 0.95)")
    parser.add_argument("--samples", type=positive_int, default=100,
                        help="simulations per grid point for sampling (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the sampler (default 0)")
    parser.add_argument("--sigma-position", type=positive_float, default=1.0,
                        help="GPS position standard deviation in m when the track has none (default 1.0)")
    parser.add_argument("--sigma-velocity", type=positive_float, default=0.5,
                        help="GPS velocity standard deviation in m/s when the track has none (default 0.5)")
    add_alert_arguments(parser)


def add_alert_arguments(parser: argparse.ArgumentParser) -> None:
    """Alert-level options (see premonitor.monitor.alerts)."""
    parser.add_argument("--alert-horizons", metavar="P,C,W", default=None,
                        help="alert horizons in s, longest first: preventive,corrective,warning "
                             "(default: the three shortest --horizons, 6,4,2)")
    parser.add_argument("--alert-question", choices=("within", "at"), default="within",
                        help="bound that sets the alert level: within the horizon (default) or at it")
    parser.add_argument("--alert-persistence", metavar="M/N", default="2/3",
                        help="raise a level when M of the last N predicted ticks reach it (default 2/3)")
    parser.add_argument("--alert-hold", type=float, metavar="S", default=2.0,
                        help="seconds a level is held after its last confirmation before it is lowered (default 2)")
    parser.add_argument("--no-alert-escalation", dest="alert_escalate", action="store_false",
                        help="apply M/N also to a higher level while an alert stands (default: shown at once)")


def alert_config_from_args(args):
    """AlertConfig from parsed :func:`add_alert_arguments` options (InputError on bad values)."""
    from premonitor.monitor.alerts import AlertConfig
    horizons = None if args.alert_horizons is None else parse_horizons(args.alert_horizons)
    try:
        m, n = (int(v) for v in str(args.alert_persistence).split("/"))
    except ValueError:
        raise InputError("--alert-persistence", f"{args.alert_persistence!r} is not M/N, e.g. 2/3") from None
    try:
        return AlertConfig(horizons=horizons, question=args.alert_question, raise_m=m, raise_n=n,
                           hold_s=args.alert_hold, escalate=args.alert_escalate)
    except ValueError as exc:
        raise InputError("alert options", str(exc)) from None


def settings_from_args(args):
    """MonitorSettings from parsed :func:`add_monitor_arguments` options."""
    from premonitor.monitor.factory import MonitorSettings
    return MonitorSettings(method=args.method, horizons=parse_horizons(args.horizons), epsilon=args.epsilon,
                           threshold=args.threshold, samples_per_point=args.samples, seed=args.seed,
                           sigma_position=args.sigma_position, sigma_velocity=args.sigma_velocity, table=args.table,
                           alerts=alert_config_from_args(args))


def add_obstacle_arguments(parser: argparse.ArgumentParser, ref: bool = True) -> None:
    """``--obstacle-crs`` (and ``--ref``) for commands that read an obstacle file."""
    parser.add_argument("--obstacle-crs", choices=("wgs84", "local"), default="wgs84",
                        help="GeoJSON obstacle coordinates: wgs84 longitude/latitude per RFC 7946 (default), "
                             "projected about --ref or the track's reference; or local ENU metres")
    if ref:
        parser.add_argument("--ref", type=parse_ref, metavar="LAT,LON",
                            help="reference point of the ENU plane for lon/lat obstacles "
                                 "(default: the reference the track records)")


def parse_ref(text: str) -> tuple[float, float]:
    """argparse type: ``LAT,LON`` in degrees."""
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not LAT,LON in degrees") from None
    if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
        raise argparse.ArgumentTypeError(f"{text!r}: latitude must be in [-90, 90], longitude in [-180, 180]")
    return lat, lon


def load_obstacles(args, track=None):
    """Obstacles of ``args.obstacles`` in ENU metres, lon/lat projected about ``--ref`` or the track's reference."""
    from premonitor.io.obstacles import is_geodetic_file, read_obstacles
    from premonitor.io.track import track_reference
    ref = getattr(args, "ref", None)
    if ref is None and track is not None and is_geodetic_file(args.obstacles, args.obstacle_crs):
        ref = track_reference(track)
        if ref is None:
            raise InputError(args.obstacles, "GeoJSON obstacles are WGS84 longitude/latitude (RFC 7946), and the "
                                             "track records no reference point: pass --ref LAT,LON (the point "
                                             "its ENU frame is about), or --obstacle-crs local for metres")
    return read_obstacles(args.obstacles, ref=ref, crs=args.obstacle_crs)

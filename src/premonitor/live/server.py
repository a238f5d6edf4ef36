"""The live loop: a UDP socket, MAVLink decoding, one monitor per vehicle.

>>> import threading                                          # doctest: +SKIP
>>> from premonitor.live import LiveMonitor, JsonlWriter
>>> live = LiveMonitor(obstacles, endpoint="udpin:127.0.0.1:14550", sink=print)
>>> stop = threading.Event()
>>> with live:
...     live.run(stop)          # until stop.set() from another thread

The socket is bound by :meth:`LiveMonitor.open` (or ``with``), so a caller can
bind port 0 and read :attr:`LiveMonitor.address` before any traffic.
:meth:`LiveMonitor.process_datagram` and :meth:`LiveMonitor.check_silence` are
the transport-free steps, for a service that owns its own socket.
"""

from __future__ import annotations

import json
import logging
import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO

from premonitor.geometry.obstacles import ObstacleSet
from premonitor.io.errors import InputError
from premonitor.io.obstacles import GeodeticObstacles
from premonitor.live.base import Endpoint, LiveConfig, LiveRecord, parse_endpoint
from premonitor.live.mavlink import DecodeCounts, FrameDecoder, fix_from_message
from premonitor.live.tracker import MonitorFactory, VehicleTracker
from premonitor.monitor.factory import MonitorSettings, build_monitor

log = logging.getLogger("premonitor.live")

Sink = Callable[[LiveRecord], None]


class JsonlWriter:
    """A sink writing one JSON object per record to a text file.

    Parameters
    ----------
    file : text file
        Written to, flushed by :meth:`flush` (the loop flushes after every
        datagram), never closed here.
    """

    def __init__(self, file: IO[str]) -> None:
        self.file = file
        self.written = 0

    def __call__(self, record: LiveRecord) -> None:
        d = record.to_dict()
        try:
            line = json.dumps(d, allow_nan=False)
        except ValueError:  # a non-finite number slipped through: write it as null
            line = json.dumps(_null_nonfinite(d))
        self.file.write(line + "\n")
        self.written += 1

    def flush(self) -> None:
        """Flush the file."""
        self.file.flush()


def _null_nonfinite(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _null_nonfinite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_null_nonfinite(v) for v in value]
    return value


@dataclass
class ReceiveCounts:
    """Counters of the receiving side (see :meth:`LiveMonitor.summary`).

    ``datagrams`` counts datagrams received; ``handled`` those whose records
    :meth:`LiveMonitor.run` has passed to the sink (and flushed).
    """

    datagrams: int = 0
    handled: int = 0
    bytes: int = 0
    receive_errors: int = 0
    position_messages: int = 0
    other_messages: int = 0
    internal_errors: int = 0
    decode: DecodeCounts = field(default_factory=DecodeCounts)

    def as_dict(self) -> dict:
        """The counters as a plain dictionary."""
        d = {k: v for k, v in self.__dict__.items() if k != "decode"}
        d.update(messages=self.decode.messages, bad_frames=self.decode.bad_frames,
                 unknown_frames=self.decode.unknown_frames, garbage_bytes=self.decode.garbage_bytes)
        return d


def default_factory(obstacles: ObstacleSet | GeodeticObstacles, settings: MonitorSettings,
                    ref_of=None) -> MonitorFactory:
    """``factory(system_id) -> Monitor`` from the monitor settings.

    ``obstacles`` may be :class:`~premonitor.io.obstacles.GeodeticObstacles`
    (lon/lat, not yet projected); then ``ref_of()`` gives the reference point
    when a vehicle's monitor is built (the live link's origin).

    A prototype monitor is built at once, so bad settings (a missing table)
    fail here and not at the first message.  A loaded reach table (and its
    input grid) is shared by every vehicle's monitor; a sampling predictor is
    built per vehicle with the same seed, so a vehicle's answers do not depend
    on the others.
    """
    geodetic = isinstance(obstacles, GeodeticObstacles)
    if geodetic and ref_of is None:
        raise ValueError("lon/lat obstacles need ref_of, the live link's reference point")
    # lon/lat obstacles are projected when the first vehicle appears (the link's origin is known then);
    # the prototype, for checking the settings at once, uses them about their own first vertex
    local = obstacles.project((obstacles.rings[0][0, 1], obstacles.rings[0][0, 0])) if geodetic else obstacles
    prototype = build_monitor(local, settings)
    shared = prototype.predictor if settings.method == "reach" else None
    grid = prototype.filter.grid  # the table's grid for reach, the default grid otherwise
    first = [] if geodetic else [prototype]
    projected = {}

    def factory(system_id: int):
        if first:
            return first.pop()
        if not geodetic:
            return build_monitor(obstacles, settings, grid=grid, predictor=shared)
        ref = ref_of()
        if ref is None:
            raise ValueError("lon/lat obstacles cannot be placed in a LOCAL_POSITION_NED frame without --ref")
        if ref not in projected:
            projected[ref] = obstacles.project(ref)
            log.info("obstacles projected about lat %.7f, lon %.7f", *ref)
        return build_monitor(projected[ref], settings, grid=grid, predictor=shared)

    return factory


class LiveMonitor:
    """Monitor MAVLink vehicles live: UDP in, :class:`LiveRecord` objects out.

    Parameters
    ----------
    obstacles : ObstacleSet or None
        Obstacles in the monitor's ENU frame (unused when ``monitor_factory``
        is given).
    settings : MonitorSettings, optional
        How each vehicle's monitor is built.
    endpoint : str or Endpoint, optional
        ``udpin:HOST:PORT`` (default ``udpin:127.0.0.1:14550``); port 0 binds
        an ephemeral port (see :attr:`address`).
    config : LiveConfig, optional
    sink : callable, optional
        ``sink(record)`` for every record; ``sink.flush()`` is called after
        each batch when it exists.  None drops the records (they still count).
    allow_remote : bool, optional
        Allow a non-loopback host in a string ``endpoint``.
    monitor_factory : callable, optional
        ``factory(system_id) -> Monitor``, overriding ``obstacles``/``settings``.
    emitter : CollisionEmitter, optional
        Also sends MAVLink ``COLLISION`` messages for the records' alert levels
        (:mod:`premonitor.live.emit`); :meth:`run` refreshes standing alerts.

    Raises
    ------
    InputError
        For a bad or non-loopback endpoint.
    ValueError, ImportError
        When the monitor cannot be built from ``settings``.
    """

    def __init__(self, obstacles: ObstacleSet | None = None, settings: MonitorSettings = MonitorSettings(),
                 endpoint: str | Endpoint = "udpin:127.0.0.1:14550", config: LiveConfig = LiveConfig(),
                 sink: Sink | None = None, *, allow_remote: bool = False,
                 monitor_factory: MonitorFactory | None = None, emitter=None) -> None:
        self.endpoint = endpoint if isinstance(endpoint, Endpoint) else parse_endpoint(endpoint, allow_remote)
        if monitor_factory is None:
            if obstacles is None:
                raise ValueError("LiveMonitor needs obstacles or a monitor_factory")
            monitor_factory = default_factory(obstacles, settings, ref_of=lambda: self.tracker.ref)
        self.config = config
        self.sink = sink
        self.emitter = emitter
        self.tracker = VehicleTracker(monitor_factory, config)
        self.decoder = FrameDecoder()
        self.counts = ReceiveCounts()
        self._sock: socket.socket | None = None
        self._stop = threading.Event()

    # ---------------------------------------------------------------- socket
    def open(self) -> tuple:
        """Bind the socket (once); returns :attr:`address`.

        Raises
        ------
        InputError
            When the address cannot be bound (port in use, no such address),
            naming the endpoint.
        """
        if self._sock is None:
            sock = socket.socket(self.endpoint.family, socket.SOCK_DGRAM)
            try:
                try:
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.config.receive_buffer)
                except OSError:
                    pass
                sock.bind((self.endpoint.host, self.endpoint.port))
            except OSError as exc:  # e.g. port in use: say which
                sock.close()
                raise InputError(str(self.endpoint), f"cannot listen: {exc.strerror or exc}") from None
            except BaseException:
                sock.close()
                raise
            self._sock = sock
            log.debug("listening on %s", self.address_text)
        return self.address

    @property
    def address(self) -> tuple:
        """The bound ``(host, port)`` (binds if needed)."""
        if self._sock is None:
            self.open()
        return self._sock.getsockname()[:2]

    @property
    def address_text(self) -> str:
        """The bound address as ``udpin:HOST:PORT``."""
        host, port = self.address
        return str(Endpoint(host, port))

    def close(self) -> None:
        """Close the socket (a later :meth:`run` binds again)."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> "LiveMonitor":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------ processing
    def process_datagram(self, data: bytes, now: float | None = None, wall: float | None = None
                         ) -> list[LiveRecord]:
        """Decode one datagram and feed its position messages to the vehicles' monitors.

        Parameters
        ----------
        data : bytes
            One UDP payload (any bytes: garbage is counted, never raised).
        now : float, optional
            Monotonic host time (default :func:`time.monotonic`).
        wall : float, optional
            Unix time of reception (default :func:`time.time`).

        Returns
        -------
        list of LiveRecord
        """
        now = time.monotonic() if now is None else now
        wall = time.time() if wall is None else wall
        self.counts.datagrams += 1
        self.counts.bytes += len(data)
        records: list[LiveRecord] = []
        try:
            messages = self.decoder.decode(data, self.counts.decode)
            for msg in messages:
                fix = fix_from_message(msg)
                if fix is None:
                    self.counts.other_messages += 1
                    continue
                self.counts.position_messages += 1
                records.extend(self.tracker.process(fix, now, wall))
        except Exception:  # never crash on input
            self.counts.internal_errors += 1
            log.exception("internal error while handling a datagram (ignored)")
        return records

    def check_silence(self, now: float | None = None, wall: float | None = None) -> list[LiveRecord]:
        """Watchdog records of silent vehicles (see :class:`VehicleTracker`)."""
        now = time.monotonic() if now is None else now
        wall = time.time() if wall is None else wall
        return self.tracker.check_silence(now, wall)

    def _emit(self, records: list[LiveRecord]) -> None:
        if self.emitter is not None:
            for record in records:
                self.emitter(record)
            self.emitter.refresh()
        if self.sink is None or not records:
            return
        for record in records:
            self.sink(record)
        flush = getattr(self.sink, "flush", None)
        if flush is not None:
            flush()

    # ------------------------------------------------------------------ loop
    def stop(self) -> None:
        """Ask :meth:`run` to return (thread- and signal-safe)."""
        self._stop.set()

    def run(self, stop: threading.Event | None = None, *, max_seconds: float | None = None,
            max_messages: int | None = None) -> dict:
        """Receive and monitor until told to stop.

        Parameters
        ----------
        stop : threading.Event, optional
            Returns soon (within ``config.poll_interval``) after it is set;
            :meth:`stop` works as well.
        max_seconds : float, optional
            Return after this long (host monotonic clock).
        max_messages : int, optional
            Return once this many position messages have been received.

        Returns
        -------
        dict
            :meth:`summary`.
        """
        self.open()
        stops = [self._stop] + ([stop] if stop is not None else [])
        start = time.monotonic()
        end = None if max_seconds is None else start + max_seconds
        poll = self.config.poll_interval
        sock = self._sock
        try:
            while not any(s.is_set() for s in stops):
                now = time.monotonic()
                if end is not None and now >= end:
                    break
                wait = poll
                deadline = self.tracker.next_deadline()
                if deadline is not None:
                    wait = min(wait, deadline - now)
                if end is not None:
                    wait = min(wait, end - now)
                sock.settimeout(max(wait, 1e-3))
                records: list[LiveRecord] = []
                data = None
                try:
                    data, _ = sock.recvfrom(65535)
                except TimeoutError:
                    pass
                except (ConnectionError, InterruptedError):
                    self.counts.receive_errors += 1
                else:
                    records = self.process_datagram(data)
                records.extend(self.check_silence())
                self._emit(records)
                if data is not None:
                    self.counts.handled += 1
                if max_messages is not None and self.counts.position_messages >= max_messages:
                    break
        finally:
            self._stop.clear()  # a later run() starts afresh
            if self.emitter is not None:
                self.emitter.close()
            flush = getattr(self.sink, "flush", None)
            if flush is not None:
                flush()
        return self.summary()

    def summary(self) -> dict:
        """Counters of reception, decoding and every vehicle."""
        endpoint = self.address_text if self._sock is not None else str(self.endpoint)
        extra = {} if self.emitter is None else {"collision_messages_sent": self.emitter.sent}
        return {"endpoint": endpoint, **self.counts.as_dict(), **extra, **self.tracker.summary()}

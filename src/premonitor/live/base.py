"""Plain data of the live input: where to listen, settings, fixes and records.

Frames
------
MAVLink positions are NED.  ``LOCAL_POSITION_NED`` gives metres north (``x``)
and east (``y``) of the autopilot's local origin and m/s ``vx`` (north), ``vy``
(east); ``GLOBAL_POSITION_INT`` gives ``lat``/``lon`` in 1e-7 degrees and
``vx`` (north), ``vy`` (east) in cm/s.  The monitor's world frame is local ENU
(see :mod:`premonitor`), so a fix enters as ``x = east, y = north, vx =
v_east, vy = v_north`` (:meth:`Fix.to_enu`); geodetic fixes are first projected
onto the tangent plane at a reference point with
:func:`premonitor.io.geodesy.geodetic_to_enu`.
"""

from __future__ import annotations

import ipaddress
import math
import socket
from dataclasses import dataclass

from premonitor.io.errors import InputError
from premonitor.io.geodesy import geodetic_to_enu
from premonitor.monitor.base import Status, TickResult

#: Message names the live input reads, in order of preference.
LOCAL_POSITION_NED = "LOCAL_POSITION_NED"
GLOBAL_POSITION_INT = "GLOBAL_POSITION_INT"
POSITION_MESSAGES = (LOCAL_POSITION_NED, GLOBAL_POSITION_INT)
#: ``source`` of records made by the silence watchdog rather than a message.
WATCHDOG = "watchdog"
#: Accepted values of :attr:`LiveConfig.position_source`.
POSITION_SOURCES = ("auto", "local", "global")


@dataclass(frozen=True)
class Endpoint:
    """A UDP address to listen on.

    Attributes
    ----------
    host : str
        IP address literal (``localhost`` is mapped to ``127.0.0.1``).
    port : int
        UDP port, 0 for an ephemeral one chosen by the system.
    """

    host: str
    port: int

    @property
    def family(self) -> int:
        """``socket.AF_INET6`` for an IPv6 host, else ``socket.AF_INET``."""
        return socket.AF_INET6 if ":" in self.host else socket.AF_INET

    @property
    def is_loopback(self) -> bool:
        """True if :attr:`host` is a loopback address."""
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"udpin:{host}:{self.port}"


def parse_endpoint(text: str, allow_remote: bool = False) -> Endpoint:
    """Parse ``udpin:HOST:PORT`` (pymavlink's spelling) into an :class:`Endpoint`.

    Parameters
    ----------
    text : str
        ``udpin:HOST:PORT``; ``udp:`` is accepted as a synonym, IPv6 hosts are
        written in brackets (``udpin:[::1]:14550``), ``localhost`` means
        ``127.0.0.1``.
    allow_remote : bool, optional
        Accept a host that is not a loopback address (``0.0.0.0`` listens on
        every interface).  Off by default: the monitor only listens on
        loopback unless told otherwise.

    Returns
    -------
    Endpoint

    Raises
    ------
    InputError
        On a malformed address, a port outside 0..65535, or a non-loopback
        host without ``allow_remote``.
    """
    source = "endpoint"
    scheme, sep, rest = text.partition(":")
    if not sep or scheme.lower() not in ("udpin", "udp"):
        raise InputError(source, f"{text!r}: expected udpin:HOST:PORT")
    if rest.startswith("["):
        host, close, tail = rest[1:].partition("]")
        if not close or not tail.startswith(":"):
            raise InputError(source, f"{text!r}: expected udpin:[IPV6]:PORT")
        port_text = tail[1:]
    else:
        host, sep, port_text = rest.rpartition(":")
        if not sep or ":" in host:
            raise InputError(source, f"{text!r}: expected udpin:HOST:PORT (bracket IPv6 hosts)")
    if host.lower() == "localhost":
        host = "127.0.0.1"
    try:
        host = str(ipaddress.ip_address(host))
    except ValueError:
        raise InputError(source, f"{text!r}: host must be an IP address or localhost, got {host!r}") from None
    try:
        port = int(port_text)
    except ValueError:
        raise InputError(source, f"{text!r}: port {port_text!r} is not an integer") from None
    if not 0 <= port <= 65535:
        raise InputError(source, f"{text!r}: port {port} outside 0..65535")
    endpoint = Endpoint(host, port)
    if not endpoint.is_loopback and not allow_remote:
        raise InputError(source, f"{text!r}: {host} is not a loopback address; pass --allow-remote "
                                 f"(allow_remote=True) to listen beyond this machine")
    return endpoint


@dataclass(frozen=True)
class LiveConfig:
    """Settings of the live input (the monitor's own settings are separate).

    Attributes
    ----------
    silence_timeout : float
        A vehicle with no accepted position for this long (s, host monotonic
        clock) gets an ``UNKNOWN`` record, repeated every ``silence_timeout``
        while it stays silent (default 2.0).
    reboot_threshold : float
        A ``time_boot_ms`` more than this many seconds before the last accepted
        one is taken as a reboot: the vehicle's monitor is rebuilt (default
        3.0).  Smaller steps back are left to the monitor, which skips them.
    ref : (lat, lon) or None
        Tangent-plane reference for ``GLOBAL_POSITION_INT`` in degrees; None
        takes the first valid fix of any vehicle (shared by all vehicles, so
        they share the obstacles' frame).
    position_source : str
        ``"auto"`` (``LOCAL_POSITION_NED`` preferred, ``GLOBAL_POSITION_INT``
        until a vehicle sends one), ``"local"`` or ``"global"`` (only that
        message).
    system_ids : frozenset of int or None
        Only these MAVLink system ids are monitored (None: all).
    poll_interval : float
        Longest wait for a datagram before the watchdog is checked (s).
    receive_buffer : int
        Requested ``SO_RCVBUF`` of the socket in bytes (the kernel may cap it).
    """

    silence_timeout: float = 2.0
    reboot_threshold: float = 3.0
    ref: tuple[float, float] | None = None
    position_source: str = "auto"
    system_ids: frozenset[int] | None = None
    poll_interval: float = 0.1
    receive_buffer: int = 1 << 20

    def __post_init__(self) -> None:
        if not (math.isfinite(self.silence_timeout) and self.silence_timeout > 0):
            raise ValueError("silence_timeout must be positive and finite")
        if not (math.isfinite(self.reboot_threshold) and self.reboot_threshold > 0):
            raise ValueError("reboot_threshold must be positive and finite")
        if not (math.isfinite(self.poll_interval) and self.poll_interval > 0):
            raise ValueError("poll_interval must be positive and finite")
        if self.position_source not in POSITION_SOURCES:
            raise ValueError(f"position_source must be one of {', '.join(POSITION_SOURCES)}")
        if self.ref is not None:
            lat, lon = (float(v) for v in self.ref)
            if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
                raise ValueError(f"reference point {self.ref!r} is not a valid (lat, lon) in degrees")
            object.__setattr__(self, "ref", (lat, lon))
        if self.system_ids is not None:
            object.__setattr__(self, "system_ids", frozenset(int(s) for s in self.system_ids))


@dataclass(frozen=True)
class Fix:
    """One position message of one vehicle, as sent (NED / geodetic).

    Attributes
    ----------
    system_id, component_id : int
        MAVLink source of the message.
    source : str
        ``LOCAL_POSITION_NED`` or ``GLOBAL_POSITION_INT``.
    time_boot_ms : int
        Vehicle clock (ms since boot).
    north, east : float
        Metres (``LOCAL_POSITION_NED``) or latitude, longitude in degrees
        (``GLOBAL_POSITION_INT``).
    v_north, v_east : float
        Velocity in m/s.
    """

    system_id: int
    component_id: int
    source: str
    time_boot_ms: int
    north: float
    east: float
    v_north: float
    v_east: float

    @property
    def t(self) -> float:
        """Vehicle time in seconds."""
        return self.time_boot_ms / 1000.0

    @property
    def is_geodetic(self) -> bool:
        """True for ``GLOBAL_POSITION_INT`` (``north``/``east`` are lat/lon)."""
        return self.source == GLOBAL_POSITION_INT

    def valid_geodetic(self) -> bool:
        """For a geodetic fix: finite, in range and not the (0, 0) "no fix" value."""
        lat, lon = self.north, self.east
        return (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180
                and not (lat == 0 and lon == 0))

    def to_enu(self, ref: tuple[float, float] | None = None) -> tuple[float, float, float, float]:
        """``(x, y, vx, vy)`` in the monitor's ENU frame.

        Parameters
        ----------
        ref : (lat, lon), optional
            Tangent-plane reference, needed for a geodetic fix.

        Returns
        -------
        x, y, vx, vy : float
            Metres east, north; m/s east, north.
        """
        if self.is_geodetic:
            if ref is None:
                raise ValueError("a GLOBAL_POSITION_INT fix needs a reference point")
            east, north = geodetic_to_enu(self.north, self.east, ref[0], ref[1])
            return float(east), float(north), float(self.v_east), float(self.v_north)
        return float(self.east), float(self.north), float(self.v_east), float(self.v_north)


@dataclass(frozen=True)
class LiveRecord:
    """One output record: a vehicle's tick (or watchdog verdict) with its origin.

    Attributes
    ----------
    system_id : int
        MAVLink system id of the vehicle.
    wall_time : float
        Host time the datagram was received (or the watchdog fired), Unix s.
    source : str
        The message type fed to the monitor, or ``"watchdog"``.
    result : TickResult
        The monitor's answer; a watchdog record is ``UNKNOWN`` with
        ``index = -1`` and ``t = nan``.
    silent_for : float or None
        Watchdog records: seconds since the last accepted position.
    last_t : float or None
        Watchdog records: vehicle time of the last accepted position (s).
    """

    system_id: int
    wall_time: float
    source: str
    result: TickResult
    silent_for: float | None = None
    last_t: float | None = None

    @property
    def status(self) -> Status:
        """Shortcut for ``result.status``."""
        return self.result.status

    def to_dict(self) -> dict:
        """JSON-ready dictionary: :meth:`TickResult.to_dict` plus the origin fields.

        Watchdog records have ``index`` and ``t`` null and carry
        ``silent_for`` and ``last_t``.
        """
        d = self.result.to_dict()
        d["system_id"] = self.system_id
        d["wall_time"] = self.wall_time
        d["source"] = self.source
        if self.source == WATCHDOG:
            d["index"] = None
            d["t"] = None
            d["silent_for"] = self.silent_for
            d["last_t"] = self.last_t
        return d

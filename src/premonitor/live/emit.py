"""MAVLink ``COLLISION`` (id 247) out: alert levels where a ground station already shows them.

:class:`CollisionEmitter` is fed the live records (:class:`~premonitor.live.base.LiveRecord`)
and sends, per vehicle (MAVLink system id) and obstacle, a ``COLLISION`` message

* when the obstacle's reported alert level changes (a change to ``none`` sends
  one message with threat ``NONE`` and action ``NONE``, which clears it), and
* again every ``refresh_s`` (default 1 s) while the level is above ``none``.

Field mapping (documented in ``docs/live.md``):

* header: ``srcSystem`` = the vehicle's system id (the alert is about that
  vehicle), ``srcComponent`` = ``MAV_COMP_ID_OBSTACLE_AVOIDANCE`` (196), one
  sequence counter per system id;
* ``src`` = ``MAV_COLLISION_SRC_ADSB`` (the only source in the enum for a
  threat that is not a MAVLink vehicle), ``id`` = ``OBSTACLE_ID_BASE + i`` with
  ``i`` the obstacle's 0-based position in the obstacle file (the order of
  ``obstacles`` in the JSON records); ``OBSTACLE_ID_BASE`` = 2**24 lies above
  every 24-bit ICAO address, so an obstacle never reads as a real aircraft;
* ``action`` / ``threat_level`` from the level: ``preventive`` -> REPORT / LOW,
  ``corrective`` -> REPORT / HIGH, ``warning`` -> MOVE_HORIZONTALLY / HIGH,
  ``none`` -> NONE / NONE;
* ``time_to_minimum_delta`` = the tick's ``time_to_violation_s`` (s), NaN when
  not known (no step reached the threshold, or no prediction);
* ``horizontal_minimum_delta`` = 0 m when the tick's sets meet the obstacle with
  weight >= theta within the longest horizon (contact cannot be excluded), NaN
  otherwise; ``altitude_minimum_delta`` = NaN (the monitor is planar).

A record without a level (a watchdog record of a silent vehicle) changes
nothing: the last level stands and keeps being refreshed, as the alert logic
never lowers a level on a tick without a prediction.
"""

from __future__ import annotations

import math
import socket
import time
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from premonitor.io.errors import InputError
from premonitor.live.base import Endpoint, LiveRecord, parse_endpoint
from premonitor.monitor.alerts import AlertLevel

#: ``COLLISION.id`` of obstacle ``i`` is ``OBSTACLE_ID_BASE + i`` (above every 24-bit ICAO address).
OBSTACLE_ID_BASE = 1 << 24
#: Header component id of the messages.
COMPONENT_ID = mavlink2.MAV_COMP_ID_OBSTACLE_AVOIDANCE

#: level -> (MAV_COLLISION_ACTION, MAV_COLLISION_THREAT_LEVEL)
LEVEL_TO_MAVLINK = {
    AlertLevel.NONE: (mavlink2.MAV_COLLISION_ACTION_NONE, mavlink2.MAV_COLLISION_THREAT_LEVEL_NONE),
    AlertLevel.PREVENTIVE: (mavlink2.MAV_COLLISION_ACTION_REPORT, mavlink2.MAV_COLLISION_THREAT_LEVEL_LOW),
    AlertLevel.CORRECTIVE: (mavlink2.MAV_COLLISION_ACTION_REPORT, mavlink2.MAV_COLLISION_THREAT_LEVEL_HIGH),
    AlertLevel.WARNING: (mavlink2.MAV_COLLISION_ACTION_MOVE_HORIZONTALLY, mavlink2.MAV_COLLISION_THREAT_LEVEL_HIGH),
}


def parse_emit_endpoint(text: str) -> Endpoint:
    """``udpout:HOST:PORT`` -> :class:`Endpoint` (any host: sending needs no opt-in)."""
    scheme, sep, rest = text.partition(":")
    if not sep or scheme.lower() != "udpout":
        raise InputError("--emit", f"{text!r}: expected udpout:HOST:PORT")
    endpoint = parse_endpoint(f"udpin:{rest}", allow_remote=True)
    if endpoint.port == 0:
        raise InputError("--emit", f"{text!r}: port 0 is not a destination")
    return endpoint


def encode_collision(system_id: int, obstacle_index: int, level: int, time_to_violation: float,
                     horizontal_delta: float, sequence: int = 0) -> bytes:
    """A packed ``COLLISION`` v2 frame for one vehicle and obstacle (see the module docstring)."""
    mav = mavlink2.MAVLink(None, srcSystem=int(system_id), srcComponent=COMPONENT_ID)
    mav.seq = sequence % 256
    action, threat = LEVEL_TO_MAVLINK[AlertLevel(int(level))]
    msg = mav.collision_encode(mavlink2.MAV_COLLISION_SRC_ADSB, OBSTACLE_ID_BASE + int(obstacle_index), action,
                               threat, float(time_to_violation), math.nan, float(horizontal_delta))
    return bytes(msg.pack(mav))


@dataclass
class _Shown:
    level: int = 0
    ttv: float = math.nan
    delta: float = math.nan
    sent_at: float = -math.inf


@dataclass
class CollisionEmitter:
    """Send ``COLLISION`` messages for live records (see the module docstring).

    Parameters
    ----------
    endpoint : str or Endpoint
        ``udpout:HOST:PORT`` destination (a ground station, a MAVLink router).
    refresh_s : float
        Resend period of a standing alert (s, host monotonic clock).
    """

    endpoint: str | Endpoint
    refresh_s: float = 1.0
    sent: int = 0
    _sock: socket.socket | None = field(default=None, init=False, repr=False)
    _shown: dict = field(default_factory=dict, init=False, repr=False)       # (sysid, obstacle) -> _Shown
    _seq: dict = field(default_factory=dict, init=False, repr=False)         # sysid -> sequence

    def __post_init__(self) -> None:
        if isinstance(self.endpoint, str):
            self.endpoint = parse_emit_endpoint(self.endpoint)
        if not (math.isfinite(self.refresh_s) and self.refresh_s > 0):
            raise ValueError("refresh_s must be positive")

    def open(self) -> None:
        """Create the sending socket (once)."""
        if self._sock is None:
            self._sock = socket.socket(self.endpoint.family, socket.SOCK_DGRAM)

    def close(self) -> None:
        """Close the socket."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def _send(self, system_id: int, obstacle: int, shown: _Shown, now: float) -> None:
        seq = self._seq.get(system_id, 0)
        self._seq[system_id] = (seq + 1) % 256
        frame = encode_collision(system_id, obstacle, shown.level, shown.ttv, shown.delta, seq)
        self.open()
        try:
            self._sock.sendto(frame, (self.endpoint.host, self.endpoint.port))
            self.sent += 1
        except OSError:          # an unreachable ground station must not stop the monitor
            pass
        shown.sent_at = now

    def __call__(self, record: LiveRecord, now: float | None = None) -> None:
        """Take one record: send on a change of level (then :meth:`refresh` keeps it up)."""
        result = record.result
        if result.alert is None:
            return
        now = time.monotonic() if now is None else now
        raw = result.alert_raw
        ttv = result.time_to_violation
        for o, level in enumerate(np.asarray(result.alert).tolist()):
            key = (record.system_id, o)
            shown = self._shown.get(key)
            if shown is None:
                shown = self._shown[key] = _Shown()
            if raw is not None:
                shown.ttv = float(ttv[o]) if ttv is not None else math.nan
                shown.delta = 0.0 if math.isfinite(shown.ttv) else math.nan
            if level != shown.level:
                shown.level = int(level)
                self._send(record.system_id, o, shown, now)

    def refresh(self, now: float | None = None) -> None:
        """Resend every standing alert last sent ``refresh_s`` or more ago."""
        now = time.monotonic() if now is None else now
        for (system_id, o), shown in self._shown.items():
            if shown.level > 0 and now - shown.sent_at >= self.refresh_s - 1e-9:
                self._send(system_id, o, shown, now)

    def forget(self, system_id: int) -> None:
        """Drop a vehicle's state (no clearing message)."""
        for key in [k for k in self._shown if k[0] == system_id]:
            del self._shown[key]

"""Live input: MAVLink over UDP into one monitor per vehicle.

:class:`LiveMonitor` listens on ``udpin:HOST:PORT`` (loopback unless told
otherwise), decodes ``LOCAL_POSITION_NED`` (preferred) or
``GLOBAL_POSITION_INT`` with pymavlink, converts NED to the monitor's ENU frame
and feeds a :class:`~premonitor.monitor.Monitor` per MAVLink system id on the
vehicle clock (``time_boot_ms``).  Every tick becomes a :class:`LiveRecord`
(:meth:`TickResult.to_dict` plus ``system_id``, ``wall_time`` and ``source``);
a vehicle that goes silent gets ``UNKNOWN`` watchdog records.  See
``docs/live.md`` and :mod:`premonitor.live.tracker` for the rules.
"""

from premonitor.live.base import (GLOBAL_POSITION_INT, LOCAL_POSITION_NED, WATCHDOG, Endpoint, Fix, LiveConfig,
                                  LiveRecord, parse_endpoint)
from premonitor.live.mavlink import (DecodeCounts, FrameDecoder, encode_global_position_int,
                                     encode_local_position_ned, fix_from_message)
from premonitor.live.server import JsonlWriter, LiveMonitor, default_factory
from premonitor.live.tracker import VehicleTracker

__all__ = ["GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "WATCHDOG", "Endpoint", "Fix", "LiveConfig", "LiveRecord",
           "parse_endpoint", "DecodeCounts", "FrameDecoder", "encode_global_position_int",
           "encode_local_position_ned", "fix_from_message", "JsonlWriter", "LiveMonitor", "default_factory",
           "VehicleTracker"]

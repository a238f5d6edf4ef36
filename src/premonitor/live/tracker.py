"""Per-vehicle bookkeeping of the live input, independent of the transport.

:class:`VehicleTracker` turns :class:`~premonitor.live.base.Fix` objects into
:class:`~premonitor.live.base.LiveRecord` objects, one :class:`Monitor` per
MAVLink system id, and runs the silence watchdog.  Times are passed in, so it
can be driven from any transport (or a test) with any clock:

* ``now`` is a monotonic host clock (s) for the watchdog, immune to wall-clock
  jumps of the host;
* ``wall`` is the Unix time written into the records;
* the monitor runs on the vehicle clock, ``time_boot_ms / 1000``.

Rules, per vehicle:

* **Source.** ``auto``: the first position message type seen is used; a
  ``LOCAL_POSITION_NED`` arriving while ``GLOBAL_POSITION_INT`` is in use
  rebuilds the monitor (the frames differ by the local origin) and from then
  on ``GLOBAL_POSITION_INT`` is ignored.
* **Reboot.** ``time_boot_ms`` more than ``reboot_threshold`` seconds before
  the last accepted one: the monitor is rebuilt and the record says so.
  Smaller steps back (reordering, duplicates) go to the monitor, which answers
  ``SKIPPED``.  Large steps forward are the monitor's gap reset.
* **Silence.** A position is *accepted* when the monitor's status is not
  ``SKIPPED``.  With no accepted position for ``silence_timeout`` seconds, an
  ``UNKNOWN`` record is emitted, and again every ``silence_timeout`` while the
  silence lasts: a silent vehicle is never reported safe.
* **Geodetic fixes** with invalid latitude/longitude (out of range, or the
  0/0 "no fix" value) are dropped and counted; the reference point is the
  configured one or the first valid fix of any vehicle.
* An exception inside the monitor gives an ``UNKNOWN`` record with the reason,
  never a crash.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from premonitor.live.base import (GLOBAL_POSITION_INT, LOCAL_POSITION_NED, WATCHDOG, Fix, LiveConfig,
                                  LiveRecord)
from premonitor.monitor.base import Status, TickResult
from premonitor.monitor.monitor import Monitor

log = logging.getLogger("premonitor.live")

MonitorFactory = Callable[[int], Monitor]
_USED = (Status.OK, Status.RESET, Status.MODEL_MISMATCH)


@dataclass
class TrackerCounts:
    """Counters of :class:`VehicleTracker` (see :meth:`as_dict`)."""

    fixes: int = 0
    filtered: int = 0
    superseded: int = 0
    invalid_fixes: int = 0
    records: int = 0
    watchdog_records: int = 0
    reboots: int = 0
    source_switches: int = 0
    monitor_errors: int = 0

    def as_dict(self) -> dict:
        """The counters as a plain dictionary."""
        return dict(self.__dict__)


@dataclass
class VehicleState:
    """What the tracker keeps about one vehicle.

    Attributes
    ----------
    system_id : int
    monitor : Monitor
    source : str or None
        Message type in use.
    last_boot_ms : int or None
        ``time_boot_ms`` of the last accepted position.
    last_t : float or None
        Vehicle time of the last accepted position (s).
    last_accepted : float or None
        Monotonic host time of the last accepted position.
    first_seen : float
        Monotonic host time of the first message.
    next_watchdog : float
        Monotonic time at which the watchdog fires next unless a position is accepted.
    ticks, alarm_ticks, unknown_ticks, reboots : int
        Counters for the summary.
    """

    system_id: int
    monitor: Monitor
    first_seen: float
    next_watchdog: float
    source: str | None = None
    last_boot_ms: int | None = None
    last_t: float | None = None
    last_accepted: float | None = None
    ticks: int = 0
    alarm_ticks: int = 0
    unknown_ticks: int = 0
    reboots: int = 0
    status_counts: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """Per-vehicle counters as a plain dictionary."""
        return {"source": self.source, "ticks": self.ticks, "alarm_ticks": self.alarm_ticks,
                "unknown_ticks": self.unknown_ticks, "reboots": self.reboots,
                "status_counts": dict(self.status_counts), "last_t": self.last_t}


def _unknown(monitor: Monitor, reason: str, index: int = -1, t: float = math.nan) -> TickResult:
    return TickResult(index=index, t=t, status=Status.UNKNOWN, reason=reason,
                      horizons=tuple(monitor.config.horizons), obstacles=tuple(monitor.obstacles.names),
                      probability=None, probability_within=None, alarm=None, alarm_within=None,
                      input_mode=None, input_mean=None, predictor=getattr(monitor.predictor, "name", "?"))


class VehicleTracker:
    """One monitor per vehicle, source choice, reboot detection and the silence watchdog.

    Parameters
    ----------
    factory : callable
        ``factory(system_id) -> Monitor``, called for a new vehicle and on every
        reset (reboot, source switch).
    config : LiveConfig
    """

    def __init__(self, factory: MonitorFactory, config: LiveConfig = LiveConfig()) -> None:
        self.factory = factory
        self.config = config
        self.ref: tuple[float, float] | None = config.ref
        self.vehicles: dict[int, VehicleState] = {}
        self.counts = TrackerCounts()

    # ------------------------------------------------------------------ fixes
    def process(self, fix: Fix, now: float, wall: float) -> list[LiveRecord]:
        """Feed one fix; returns the records it produced (zero or one).

        Parameters
        ----------
        fix : Fix
        now : float
            Monotonic host time (s).
        wall : float
            Unix time of reception (s).
        """
        self.counts.fixes += 1
        cfg = self.config
        if cfg.system_ids is not None and fix.system_id not in cfg.system_ids:
            self.counts.filtered += 1
            return []
        if (cfg.position_source == "local" and fix.source != LOCAL_POSITION_NED) or \
                (cfg.position_source == "global" and fix.source != GLOBAL_POSITION_INT):
            self.counts.filtered += 1
            return []
        if fix.is_geodetic and not fix.valid_geodetic():
            self.counts.invalid_fixes += 1
            return []
        vehicle = self.vehicles.get(fix.system_id)
        if fix.is_geodetic and self.ref is None and (vehicle is None or vehicle.source != LOCAL_POSITION_NED):
            # before a new vehicle's monitor is built: lon/lat obstacles are projected about this point
            self.ref = (fix.north, fix.east)
            log.info("reference point from the first fix of system %d: lat %.7f, lon %.7f",
                     fix.system_id, *self.ref)
        notes = []
        if vehicle is None:
            vehicle = VehicleState(fix.system_id, self.factory(fix.system_id), first_seen=now,
                                   next_watchdog=now + cfg.silence_timeout)
            self.vehicles[fix.system_id] = vehicle
            log.info("system %d: first %s", fix.system_id, fix.source)
        if vehicle.source is None:
            vehicle.source = fix.source
        elif fix.source != vehicle.source:
            if fix.source == LOCAL_POSITION_NED:
                self._reset(vehicle)
                vehicle.source = LOCAL_POSITION_NED
                self.counts.source_switches += 1
                notes.append("switched from GLOBAL_POSITION_INT to LOCAL_POSITION_NED: monitor reset")
                log.info("system %d: switched to LOCAL_POSITION_NED", fix.system_id)
            else:
                self.counts.superseded += 1
                return []
        if vehicle.last_boot_ms is not None and \
                fix.time_boot_ms < vehicle.last_boot_ms - cfg.reboot_threshold * 1000.0:
            back = (vehicle.last_boot_ms - fix.time_boot_ms) * 1e-3
            self._reset(vehicle)
            vehicle.reboots += 1
            self.counts.reboots += 1
            notes.append(f"vehicle clock went back {back:.1f} s (reboot): monitor reset")
            log.info("system %d: clock went back %.1f s, monitor reset", fix.system_id, back)
        try:
            x, y, vx, vy = fix.to_enu(self.ref)
            result = vehicle.monitor.update(fix.t, x, y, vx, vy)
        except Exception as exc:  # a monitor failure must never read as SAFE
            self.counts.monitor_errors += 1
            log.warning("system %d: monitor failed: %s", fix.system_id, exc)
            result = _unknown(vehicle.monitor, f"monitor failed: {exc}", t=fix.t)
        if notes:
            result = replace(result, reason="; ".join(notes + ([result.reason] if result.reason else [])))
        if result.status in _USED or (result.status is Status.UNKNOWN and result.input_mode is not None):
            # the filter used the measurement (an UNKNOWN prediction after a filter update counts)
            vehicle.last_accepted = now
            vehicle.next_watchdog = now + cfg.silence_timeout
            vehicle.last_boot_ms = fix.time_boot_ms
            vehicle.last_t = fix.t
        return [self._record(vehicle, LiveRecord(fix.system_id, wall, fix.source, result))]

    def _reset(self, vehicle: VehicleState) -> None:
        vehicle.monitor = self.factory(vehicle.system_id)
        vehicle.last_boot_ms = None

    def _record(self, vehicle: VehicleState, record: LiveRecord) -> LiveRecord:
        status = record.result.status
        vehicle.ticks += 1
        vehicle.status_counts[status.value] = vehicle.status_counts.get(status.value, 0) + 1
        if status is Status.UNKNOWN:
            vehicle.unknown_ticks += 1
        if record.result.any_alarm:
            vehicle.alarm_ticks += 1
        self.counts.records += 1
        return record

    # --------------------------------------------------------------- watchdog
    def check_silence(self, now: float, wall: float) -> list[LiveRecord]:
        """Watchdog records for every vehicle silent past its deadline.

        Parameters
        ----------
        now : float
            Monotonic host time (s).
        wall : float
            Unix time (s) written into the records.
        """
        out = []
        timeout = self.config.silence_timeout
        for vehicle in self.vehicles.values():
            if now < vehicle.next_watchdog:
                continue
            since = vehicle.first_seen if vehicle.last_accepted is None else vehicle.last_accepted
            silent_for = now - since
            what = "no accepted position" if vehicle.last_accepted is not None else "no usable position yet"
            result = _unknown(vehicle.monitor, f"{what} for {silent_for:.1f} s (silence timeout {timeout:g} s)")
            out.append(self._record(vehicle, LiveRecord(vehicle.system_id, wall, WATCHDOG, result,
                                                        silent_for=silent_for, last_t=vehicle.last_t)))
            self.counts.watchdog_records += 1
            vehicle.next_watchdog = now + timeout
        return out

    def next_deadline(self) -> float | None:
        """Earliest monotonic time at which :meth:`check_silence` has something to say."""
        return min((v.next_watchdog for v in self.vehicles.values()), default=None)

    def summary(self) -> dict:
        """Counters and per-vehicle summaries."""
        return {**self.counts.as_dict(), "ref": None if self.ref is None else list(self.ref),
                "vehicles": {str(k): v.summary() for k, v in sorted(self.vehicles.items())}}

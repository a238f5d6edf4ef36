"""Fleet monitoring: many vehicles per tick with array operations, and how to split a fleet over workers.

:class:`FleetMonitor` advances V vehicles per tick on the same batch code as
the single :class:`~premonitor.monitor.Monitor` (batch grid filter, one lookup
kernel call for all vehicles, batch alert logic), with the results of V single
monitors (:func:`single_monitor`); :mod:`premonitor.fleet.scaleout` partitions
vehicles by id over workers.  See ``docs/fleet.md``.
"""

from premonitor.fleet.monitor import (IDLE, MODEL_MISMATCH, OK, RESET, SKIPPED, STATUS_OF_CODE, UNKNOWN, FleetConfig,
                                      FleetMonitor, FleetReplay, FleetTick, single_monitor)
from premonitor.fleet.scaleout import partition, replay_partitioned

__all__ = ["FleetConfig", "FleetMonitor", "FleetReplay", "FleetTick", "single_monitor", "partition",
           "replay_partitioned", "OK", "SKIPPED", "RESET", "MODEL_MISMATCH", "UNKNOWN", "IDLE", "STATUS_OF_CODE"]

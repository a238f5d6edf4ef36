"""A monitor's obstacles, predictor, filter and configuration cannot be rebound after construction.

The fused tick compiles the obstacles' vertices at construction: before this guard, ``monitor.obstacles =
new`` with as many obstacles left the old ones in force (bound 0.0 for an obstacle straight ahead: a
silent SAFE), and with another count the compiled tick failed with a numba shape error.
"""

import numpy as np
import pytest

from premonitor.fleet import FleetConfig, FleetMonitor
from premonitor.geometry.obstacles import ObstacleSet, box
from premonitor.monitor import Monitor
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.table import TablePredictor

FAR = ObstacleSet((box(-500, -499, 500, 501, "far"),))
AHEAD = ObstacleSet((box(150, 200, -30, 30, "ahead"),))


def _straight(monitor, ticks=12):
    out = []
    for i in range(ticks):
        t = 0.4 * i
        r = monitor.update(t, 20.0 * t, 0.0, 20.0, 0.0)
        out.append(None if r.probability is None else float(np.max(r.probability)))
    return out


def test_rebinding_a_monitor_field_raises_and_a_new_monitor_sees_the_new_obstacles(small_ct_table):
    predictor = TablePredictor(small_ct_table)
    monitor = build_monitor(FAR, MonitorSettings(), predictor=predictor)
    assert monitor._fused is not None                        # the compiled tick that holds the vertices
    before = _straight(monitor, 6)
    for name, value in (("obstacles", AHEAD), ("obstacles", FAR), ("predictor", predictor),
                        ("filter", monitor.filter), ("config", monitor.config)):
        with pytest.raises(AttributeError, match=f"Monitor.{name} is fixed"):
            setattr(monitor, name, value)
    assert monitor.obstacles is FAR
    # the documented way: a new monitor around the same filter (its posterior kept)
    swapped = Monitor(monitor.filter, monitor.predictor, AHEAD, monitor.config)
    after = [None if r.probability is None else float(np.max(r.probability))
             for r in (swapped.update(0.4 * i, 8.0 * i, 0.0, 20.0, 0.0) for i in range(6, 12))]
    fresh = _straight(build_monitor(AHEAD, MonitorSettings(), predictor=predictor))
    assert max(v for v in before if v is not None) == 0.0
    assert min(after) > 0.5 and min(fresh[6:]) > 0.5         # the obstacle ahead is seen


def test_rebinding_a_fleet_field_raises(small_ct_table):
    fleet = FleetMonitor(small_ct_table, FAR, FleetConfig(), vehicles=2)
    for name, value in (("obstacles", AHEAD), ("table", small_ct_table), ("config", fleet.config)):
        with pytest.raises(AttributeError, match=f"FleetMonitor.{name} is fixed"):
            setattr(fleet, name, value)
    fleet.add(["extra"])                                      # slots still change as documented
    assert len(fleet.ids) == 3

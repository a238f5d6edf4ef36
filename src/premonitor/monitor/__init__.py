"""The runtime monitor: filter + predictor, one tick per measurement."""

from premonitor.monitor.base import Status, TickResult
from premonitor.monitor.monitor import Monitor, MonitorConfig, summarize

__all__ = ["Status", "TickResult", "Monitor", "MonitorConfig", "summarize"]

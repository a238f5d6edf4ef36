"""A replay report: one self-contained HTML page to scrub through a monitored flight.

:func:`report_data` gathers what the page draws from a replay (track, obstacles,
per-tick statuses, probabilities, alert levels, posteriors and, for the reach
predictor, the stored sets of every speed cell the flight used, in the body
frame); :func:`write_report` writes the page with the data and the script
inline (no network, no external file).  ``premonitor report`` and
``premonitor demo --report`` are the command-line entries; ``docs/report.md``
describes the page.
"""

from premonitor.report.page import report_data, write_report

__all__ = ["report_data", "write_report"]

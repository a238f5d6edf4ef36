"""Reading and writing tracks, obstacles and flight logs.

Every reader returns a :class:`~premonitor.io.track.Track` in the world frame
(local ENU metres, seconds) and raises :class:`~premonitor.io.errors.InputError`
naming the file, line and problem on malformed input.  :func:`read_flight`
dispatches on the format (``track``, ``alfa-sequence``, ``alfa-merged``, ``igc``,
``stonesoup``, ``ulog``, ``tlog``); see ``docs/data.md`` for frames and noise.
"""

from premonitor.io.errors import InputError
from premonitor.io.track import Track, read_track, write_track
from premonitor.io.geodesy import geodetic_to_enu
from premonitor.io.resample import resample, split_at_gaps
from premonitor.io.alfa import find_alfa_sequence, read_alfa_merged, read_alfa_sequence
from premonitor.io.igc import read_igc
from premonitor.io.stonesoup import read_stonesoup
from premonitor.io.ulog import read_ulog
from premonitor.io.tlog import read_tlog
from premonitor.io.flight import FORMATS, detect_format, read_flight

__all__ = [
    "InputError", "Track", "read_track", "write_track",
    "geodetic_to_enu", "resample", "split_at_gaps",
    "find_alfa_sequence", "read_alfa_sequence", "read_alfa_merged",
    "read_igc", "read_stonesoup", "read_ulog", "read_tlog",
    "FORMATS", "detect_format", "read_flight",
]

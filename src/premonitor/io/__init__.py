"""Reading and writing tracks, obstacles and flight logs.

Every reader returns a :class:`~premonitor.io.track.Track` in the world frame
(local ENU metres, seconds) and raises :class:`~premonitor.io.errors.InputError`
naming the file, line and problem on malformed input.
"""

from premonitor.io.errors import InputError
from premonitor.io.track import Track, read_track, write_track

__all__ = ["InputError", "Track", "read_track", "write_track"]

"""Numba's on-disk cache and machine code compiled in from other modules.

With ``cache=True`` numba loads a function's cached machine code after checking only the time stamp
and size of the function's own source file.  A compiled function that calls a compiled function of
another module has that callee's code linked into its own cache entry, so an edit of the callee's
module alone (a ``git pull`` into an editable install, a merge) would leave the old callee running
inside the caller.  Numba's cache key does include the values of a function's closure variables:
a caller made by a factory that closes over :func:`sources_fingerprint` of the callees' modules gets
another cache entry whenever one of those sources changes (``premonitor.monitor.tick.reach_tick``,
``premonitor.table.predictor``'s one-vehicle calls; ``tests/test_compiled.py`` finds every cached
compiled function that calls into another module and checks that it is made so).
"""

from __future__ import annotations

import hashlib
from types import ModuleType

__all__ = ["sources_fingerprint"]


def sources_fingerprint(*modules: ModuleType) -> int:
    """A 56-bit hash of the source files of ``modules`` (a module without a readable file: its name).

    Parameters
    ----------
    *modules : module
        The modules whose compiled functions a cached compiled function calls.

    Returns
    -------
    int
        Non-negative; changes when any of the sources changes.
    """
    digest = hashlib.sha256()
    for module in modules:
        try:
            with open(module.__file__, "rb") as source:
                digest.update(source.read())
        except (OSError, TypeError):      # no readable source file: its name
            digest.update(module.__name__.encode())
    return int.from_bytes(digest.digest()[:7], "big")

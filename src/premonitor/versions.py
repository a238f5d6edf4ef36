"""The software a table or an evaluation was computed with.

Reach sets are sound on any platform (every floating-point function is padded by its documented error),
but their last bits depend on the numerical libraries (numpy's SIMD ``sin``/``cos``, for one, can differ by a
few ulp between releases and CPUs). A table rebuilt from the same spec with other versions can then have
another checksum, and an evaluation can move a row between reliability bins. ``precompute`` prints these
versions beside the checksum and ``evaluate`` writes them into ``summary.json``, so that a figure can be rerun
with what made it.
"""

from __future__ import annotations

import importlib.metadata
import platform

#: The distributions whose versions can change a table's bits or an evaluation's rows.
NUMERICAL_PACKAGES = ("premonitor", "numpy", "scipy", "numba", "llvmlite", "shapely")


def software_versions() -> dict[str, str]:
    """Return the Python version, the machine and the versions of :data:`NUMERICAL_PACKAGES`.

    Returns
    -------
    dict of str to str
        ``{"python": ..., "machine": ..., "numpy": ..., ...}``; a package that is not installed is
        ``"not installed"``.
    """
    versions = {"python": platform.python_version(), "machine": f"{platform.system()} {platform.machine()}"}
    for name in NUMERICAL_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def versions_line() -> str:
    """One line of :func:`software_versions`, ``name version`` pairs separated by commas."""
    return ", ".join(f"{name} {version}" for name, version in software_versions().items())

"""The software a table or an evaluation was computed with.

Reach sets are sound on any platform (every floating-point function is padded by its documented error),
but their last bits can depend on the numerical libraries (numpy's loops for some elementary functions, for
one, differ by an ulp between releases and CPUs; ``premonitor.libm`` takes the CPU out for the functions that
mattered). A table rebuilt from the same spec with other versions can then have another checksum, and an
evaluation can move a row between reliability bins. ``precompute`` prints these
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
        ``{"python": ..., "machine": ..., "numpy": ..., ..., "cpu_features": ...}``; a package that is not
        installed is ``"not installed"``; ``cpu_features`` is :func:`numpy_cpu_features`.
    """
    versions = {"python": platform.python_version(), "machine": f"{platform.system()} {platform.machine()}"}
    for name in NUMERICAL_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    versions["cpu_features"] = numpy_cpu_features()
    return versions


def numpy_cpu_features() -> str:
    """The CPU features numpy's dispatched loops may use here, space-separated (``np.show_runtime``'s
    "found" list; ``"unknown"`` where this numpy does not say), e.g. ``"X86_V3 X86_V4 AVX512_ICL"``.

    Numpy's AVX-512 loops are switched off by ``NPY_DISABLE_CPU_FEATURES``, which this reports too."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        return "unknown"
    found = [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]
    return " ".join(found) if found else "none"


def versions_line() -> str:
    """One line of :func:`software_versions`, ``name version`` pairs separated by commas."""
    return ", ".join(f"{name} {version}" for name, version in software_versions().items())

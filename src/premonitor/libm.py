"""Elementary functions that give the same bits on every x86-64 CPU.

numpy picks its loops for ``exp``, ``log``, ``log1p``, ``expm1``, ``arctan2``, ``arctan`` and
``power`` by the CPU it runs on: with AVX-512 they are numpy's own vectorised implementations,
without it they call the C library.  Both are accurate to about one unit in the last place, but
they are not the same function, so the same flight scored on two machines gave bounds that differed
in their last bits, and a few rows moved across a threshold or a reliability bin (measured: the
committed ``docs/results/alfa`` folder is reproduced byte for byte only with numpy's AVX-512 loops
switched off, ``NPY_DISABLE_CPU_FEATURES="AVX512_ICL X86_V4"``; see docs/table.md, "Determinism").

The functions here are numpy ufuncs (broadcasting, ``out=``) compiled by numba around the C
library's scalar functions, which numpy itself calls on CPUs without AVX-512: so every machine with
the same C library computes the bits that numpy computes on a machine without AVX-512.  They are
used where a result that is scored or stored depends on them (the filter's posteriors, headings of
measured velocities, geodetic conversion); the reach-set engine does not need them (its functions
are padded by their error bound and its table is the same with and without AVX-512).

``sin``, ``cos``, ``sqrt`` and ``hypot`` are not here: numpy computes the same bits with and without
AVX-512 for them (checked by ``tests/test_libm.py``).
"""

from __future__ import annotations

import math

import numba as nb

__all__ = ["exp", "log", "log1p", "expm1", "arctan2", "arctan", "power"]

_ONE = ["float64(float64)"]
_TWO = ["float64(float64, float64)"]


@nb.vectorize(_ONE, cache=True)
def _exp(x):  # pragma: no cover - compiled
    """``e ** x`` by the C library's ``exp`` (ufunc)."""
    return math.exp(x)


@nb.vectorize(_ONE, cache=True)
def _log(x):  # pragma: no cover - compiled
    """Natural logarithm by the C library's ``log`` (ufunc; ``log(0) = -inf``, ``log(x < 0) = nan``)."""
    if x == 0.0:
        return -math.inf
    if x < 0.0 or x != x:
        return math.nan
    return math.log(x)


@nb.vectorize(_ONE, cache=True)
def _log1p(x):  # pragma: no cover - compiled
    """``log(1 + x)`` by the C library's ``log1p`` (ufunc)."""
    if x == -1.0:
        return -math.inf
    if x < -1.0 or x != x:
        return math.nan
    return math.log1p(x)


@nb.vectorize(_ONE, cache=True)
def _expm1(x):  # pragma: no cover - compiled
    """``e ** x - 1`` by the C library's ``expm1`` (ufunc)."""
    return math.expm1(x)


@nb.vectorize(_TWO, cache=True)
def _arctan2(y, x):  # pragma: no cover - compiled
    """Angle of ``(x, y)`` in ``[-pi, pi]`` by the C library's ``atan2`` (ufunc)."""
    return math.atan2(y, x)


@nb.vectorize(_ONE, cache=True)
def _arctan(x):  # pragma: no cover - compiled
    """Arc tangent by the C library's ``atan`` (ufunc)."""
    return math.atan(x)


@nb.vectorize(_TWO, cache=True)
def _power(x, y):  # pragma: no cover - compiled
    """``x ** y`` by the C library's ``pow`` (ufunc; float64)."""
    return x ** y


# The plain numpy ufuncs that numba built (no per-call dispatch by numba: about half a microsecond
# less per call on a small array than the DUFunc wrappers; float32 or integer input is cast to float64).
exp = _exp.ufunc
log = _log.ufunc
log1p = _log1p.ufunc
expm1 = _expm1.ufunc
arctan2 = _arctan2.ufunc
arctan = _arctan.ufunc
power = _power.ufunc

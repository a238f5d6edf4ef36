"""Interval arithmetic over float arrays with outward rounding (the baseline).

:class:`IntervalArray` supports ``+ - *`` with intervals, floats and arrays;
every result bound is moved one ulp outward with :func:`numpy.nextafter` (each
bound of ``+``, ``-`` and ``*`` is one correctly rounded operation, so one ulp
suffices).  :data:`INTERVAL_OPS` gives sin, cos, sinc and versinc with their own
pads (numpy's sin/cos are within 4 ulp; the sinc-like float functions within a
few ulp: pad ``1e-15`` absolute plus ``1e-14`` relative).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from premonitor.models import elementary

_INF = np.inf


def _down(x):
    return np.nextafter(x, -_INF)


def _up(x):
    return np.nextafter(x, _INF)


@dataclass(eq=False)
class IntervalArray:
    """Arrays of closed intervals ``[lo, hi]``."""

    lo: np.ndarray
    hi: np.ndarray

    __array_ufunc__ = None

    @staticmethod
    def _wrap(v) -> "IntervalArray":
        if isinstance(v, IntervalArray):
            return v
        a = np.asarray(v, dtype=float)
        return IntervalArray(a, a)

    def __add__(self, other):
        o = self._wrap(other)
        return IntervalArray(_down(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __neg__(self):
        return IntervalArray(-self.hi, -self.lo)

    def __sub__(self, other):
        return self + (-self._wrap(other))

    def __rsub__(self, other):
        return self._wrap(other) + (-self)

    def __mul__(self, other):
        o = self._wrap(other)
        c = np.stack(np.broadcast_arrays(self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi))
        return IntervalArray(_down(c.min(axis=0)), _up(c.max(axis=0)))

    __rmul__ = __mul__


def _pad(lo, hi):
    return lo - (1e-15 + 1e-14 * np.abs(lo)), hi + (1e-15 + 1e-14 * np.abs(hi))


@dataclass(frozen=True)
class IntervalOps:
    """:class:`~premonitor.models.base.Ops` over :class:`IntervalArray`."""

    def sin(self, a):
        return self._periodic(a, np.sin, np.pi / 2)

    def cos(self, a):
        return self._periodic(a, np.cos, 0.0)

    @staticmethod
    def _periodic(a, f, peak):
        """Range of ``sin``/``cos`` (maximum at ``peak + 2 k pi``, minimum at ``peak + pi + 2 k pi``)."""
        a = IntervalArray._wrap(a)
        lo, hi = a.lo, a.hi
        f1, f2 = f(lo), f(hi)
        low, high = np.minimum(f1, f2), np.maximum(f1, f2)
        two_pi = 2 * np.pi
        # does [lo, hi] contain peak + 2 k pi (max) or peak + pi + 2 k pi (min)?  Use a
        # slightly enlarged interval so that rounding in the test errs towards +-1.
        k_max = np.ceil((lo - peak) / two_pi - 1e-9)
        has_max = peak + two_pi * k_max <= hi + 1e-9
        k_min = np.ceil((lo - peak - np.pi) / two_pi - 1e-9)
        has_min = peak + np.pi + two_pi * k_min <= hi + 1e-9
        high = np.where(has_max | (hi - lo >= two_pi), 1.0, high)
        low = np.where(has_min | (hi - lo >= two_pi), -1.0, low)
        low, high = _pad(low, high)
        return IntervalArray(np.maximum(low, -1.0), np.minimum(high, 1.0))

    def sinc(self, a):
        """Even, decreasing in ``|a|`` on ``[0, pi]``; mean-value form (``|sinc'| <= 1/2``) elsewhere."""
        a = IntervalArray._wrap(a)
        lo, hi = a.lo, a.hi
        amax = np.maximum(np.abs(lo), np.abs(hi))
        amin = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
        mono_lo, mono_hi = elementary.sinc(amax), elementary.sinc(amin)
        mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
        mv_lo, mv_hi = elementary.sinc(mid) - 0.5 * rad, elementary.sinc(mid) + 0.5 * rad
        ok = amax <= np.pi
        return IntervalArray(*_pad(np.where(ok, mono_lo, mv_lo), np.where(ok, mono_hi, mv_hi)))

    def versinc(self, a):
        """Increasing on ``[-2, 2]``; mean-value form (``|versinc'| <= 1/2``) elsewhere."""
        a = IntervalArray._wrap(a)
        lo, hi = a.lo, a.hi
        mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
        mv_lo, mv_hi = elementary.versinc(mid) - 0.5 * rad, elementary.versinc(mid) + 0.5 * rad
        ok = (lo >= -2.0) & (hi <= 2.0)
        return IntervalArray(*_pad(np.where(ok, elementary.versinc(lo), mv_lo),
                                   np.where(ok, elementary.versinc(hi), mv_hi)))


INTERVAL_OPS = IntervalOps()

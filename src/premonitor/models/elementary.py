"""Float implementations of the sinc-like terms of the coordinated-turn matrix.

``sinc(a) = sin(a) / a`` and ``versinc(a) = (1 - cos(a)) / a`` have removable
singularities at ``a = 0`` (values 1 and 0).  With ``a = Omega h`` the CT matrix
entries are ``sin(Omega h) / Omega = h sinc(a)`` and ``(1 - cos(Omega h)) / Omega =
h versinc(a)``.

Accuracy: ``versinc`` is evaluated as ``2 sin(a/2)^2 / a``, which has no
cancellation; both functions switch to their Maclaurin series for ``|a| < 1e-3``
where the first omitted term is below ``a^6 / 5040 < 2e-22`` relative.  The
relative error is within a few ULP for all finite ``a`` (tested against mpmath
for ``|a|`` in ``[0, pi]``, both signs, exactly 0 included).
"""

from __future__ import annotations

import numpy as np

_SERIES_BELOW = 1e-3


def sinc(a):
    """Return ``sin(a) / a`` elementwise, 1 at ``a = 0`` (unnormalised sinc).

    Parameters
    ----------
    a : array_like
        Angles in radians, any shape.

    Returns
    -------
    numpy.ndarray or float
    """
    a = np.asarray(a, dtype=float)
    small = np.abs(a) < _SERIES_BELOW
    safe = np.where(small, 1.0, a)
    a2 = a * a
    series = 1.0 - a2 / 6.0 * (1.0 - a2 / 20.0)
    out = np.where(small, series, np.sin(safe) / safe)
    return out[()] if out.ndim == 0 else out


def versinc(a):
    """Return ``(1 - cos(a)) / a`` elementwise, 0 at ``a = 0``.

    Parameters
    ----------
    a : array_like
        Angles in radians, any shape.

    Returns
    -------
    numpy.ndarray or float
    """
    a = np.asarray(a, dtype=float)
    small = np.abs(a) < _SERIES_BELOW
    safe = np.where(small, 1.0, a)
    a2 = a * a
    series = a / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0))
    s = np.sin(safe / 2.0)
    out = np.where(small, series, 2.0 * s * s / safe)
    return out[()] if out.ndim == 0 else out

"""Latitude/longitude to a local East-North tangent plane (WGS-84).

Every reader that sees geodetic positions goes through :func:`geodetic_to_enu`,
so all tracks share one projection: the exact WGS-84 geodetic -> ECEF -> local
ENU rotation about a reference point (not an equirectangular approximation).
Heights default to 0 on both sides (the monitor is planar, and the ground track
is the point at height 0); a point at height ``h`` and distance ``d`` would move
by about ``h * d / R`` horizontally (0.16 m for 100 m at 10 km).  The plane
departs from along-surface distance by about ``d**3 / (6 R**2)`` (4 mm at
10 km, 0.5 m at 50 km), far below GPS noise over the flights handled here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from premonitor import libm

#: WGS-84 semi-major axis (m) and flattening.
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)

PROJECTION = "WGS-84 ECEF -> local ENU tangent plane (exact rotation), heights taken as 0"


def geodetic_to_ecef(lat_deg: ArrayLike, lon_deg: ArrayLike, h: ArrayLike = 0.0
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """WGS-84 geodetic coordinates to Earth-centred Earth-fixed metres.

    Parameters
    ----------
    lat_deg, lon_deg : array_like
        Geodetic latitude and longitude in degrees.
    h : array_like, optional
        Ellipsoidal height in metres (default 0).

    Returns
    -------
    X, Y, Z : numpy.ndarray
        ECEF coordinates in metres.
    """
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    h = np.asarray(h, dtype=float)
    sin_lat = np.sin(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat ** 2)
    X = (n + h) * np.cos(lat) * np.cos(lon)
    Y = (n + h) * np.cos(lat) * np.sin(lon)
    Z = (n * (1.0 - WGS84_E2) + h) * sin_lat
    return X, Y, Z


def geodetic_to_enu(lat_deg: ArrayLike, lon_deg: ArrayLike, lat0: float, lon0: float,
                    h: ArrayLike = 0.0, h0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Project latitude/longitude onto the local tangent plane at ``(lat0, lon0)``.

    Exact WGS-84 projection: both points go to ECEF and the difference is rotated
    into the East-North-Up frame of the reference point; the Up component is
    dropped.  No small-distance approximation is made.

    Parameters
    ----------
    lat_deg, lon_deg : array_like
        Latitudes and longitudes in degrees (same shape).
    lat0, lon0 : float
        Reference point (degrees): the origin of the plane.
    h, h0 : array_like or float, optional
        Ellipsoidal heights of the points and of the reference (default 0).

    Returns
    -------
    east, north : numpy.ndarray
        Metres east and north of the reference point.

    Examples
    --------
    >>> e, n = geodetic_to_enu(0.0, 0.001, 0.0, 0.0)
    >>> round(float(e), 3), round(float(n), 3)
    (111.319, 0.0)
    """
    X, Y, Z = geodetic_to_ecef(lat_deg, lon_deg, h)
    X0, Y0, Z0 = geodetic_to_ecef(lat0, lon0, h0)
    dx, dy, dz = X - X0, Y - Y0, Z - Z0
    phi, lam = np.radians(lat0), np.radians(lon0)
    east = -np.sin(lam) * dx + np.cos(lam) * dy
    north = -np.sin(phi) * np.cos(lam) * dx - np.sin(phi) * np.sin(lam) * dy + np.cos(phi) * dz
    return east, north


def enu_to_geodetic(east: ArrayLike, north: ArrayLike, lat0: float, lon0: float) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`geodetic_to_enu`: tangent-plane metres back to latitude/longitude.

    Returns the latitude and longitude of the point at ellipsoidal height 0
    that :func:`geodetic_to_enu` (heights 0) maps to ``(east, north)``: a point
    of the reference's ENU frame goes to ECEF and to geodetic coordinates
    (Bowring's iteration), and a few fixed-point corrections through the
    forward projection remove the offset of the tangent plane above the
    ellipsoid, so the pair round-trips to well under a millimetre within
    100 km.

    Parameters
    ----------
    east, north : array_like
        Metres east and north of the reference point.
    lat0, lon0 : float
        Reference point (degrees).

    Returns
    -------
    lat_deg, lon_deg : numpy.ndarray
    """
    east, north = (np.asarray(v, dtype=float) for v in (east, north))
    aim_e, aim_n = east, north
    lat, lon = _plane_to_geodetic(aim_e, aim_n, lat0, lon0)
    for _ in range(4):          # move the aim point by what the forward projection misses
        e, n = geodetic_to_enu(lat, lon, lat0, lon0)
        aim_e, aim_n = aim_e + (east - e), aim_n + (north - n)
        lat, lon = _plane_to_geodetic(aim_e, aim_n, lat0, lon0)
    return lat, lon


def _plane_to_geodetic(east, north, lat0, lon0):
    """Latitude/longitude of the tangent-plane point ``(east, north, 0)`` (ECEF, Bowring)."""
    X0, Y0, Z0 = geodetic_to_ecef(lat0, lon0, 0.0)
    phi, lam = np.radians(lat0), np.radians(lon0)
    X = X0 - np.sin(lam) * east - np.sin(phi) * np.cos(lam) * north
    Y = Y0 + np.cos(lam) * east - np.sin(phi) * np.sin(lam) * north
    Z = Z0 + np.cos(phi) * north
    lon = libm.arctan2(Y, X)
    p = np.hypot(X, Y)
    lat = libm.arctan2(Z, p * (1.0 - WGS84_E2))
    for _ in range(6):
        n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - n
        lat = libm.arctan2(Z, p * (1.0 - WGS84_E2 * n / (n + h)))
    return np.degrees(lat), np.degrees(lon)

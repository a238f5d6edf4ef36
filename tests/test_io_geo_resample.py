"""Tangent-plane projection and resampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from premonitor.io import InputError, Track, geodetic_to_enu, resample, split_at_gaps
from premonitor.io.geodesy import WGS84_A, WGS84_E2


def test_enu_known_distances():
    # one milli-degree of longitude on the equator: a * pi / 180 / 1000 = 111.3195 m east
    e, n = geodetic_to_enu(0.0, 0.001, 0.0, 0.0)
    assert float(e) == pytest.approx(WGS84_A * math.pi / 180e3, abs=1e-6) and abs(float(n)) < 1e-9
    # 1 km north along the meridian at 40.59 N (meridional radius of curvature M)
    lat0 = 40.59
    s = math.sin(math.radians(lat0))
    m = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s * s) ** 1.5
    e, n = geodetic_to_enu(lat0 + math.degrees(1000.0 / m), -79.9, lat0, -79.9)
    assert float(n) == pytest.approx(1000.0, abs=2e-3) and abs(float(e)) < 1e-6
    # east at latitude 40.59: prime-vertical radius N cos(lat)
    nv = WGS84_A / math.sqrt(1 - WGS84_E2 * s * s)
    e, n = geodetic_to_enu(lat0, -79.9 + math.degrees(1000.0 / (nv * math.cos(math.radians(lat0)))), lat0, -79.9)
    assert float(e) == pytest.approx(1000.0, abs=2e-3)
    # the parallel bends poleward of the plane's east axis by d^2 tan(lat) / (2 N)
    assert float(n) == pytest.approx((1000.0 ** 2) * math.tan(math.radians(lat0)) / (2 * nv), rel=1e-2)
    # arrays, and the reference point itself maps to the origin
    e, n = geodetic_to_enu(np.array([40.5914601, 40.60]), np.array([-79.8995372, -79.89]), 40.5914601, -79.8995372)
    assert e[0] == 0 and n[0] == 0 and e[1] > 0 and n[1] > 0


def _track(t, x=None):
    t = np.asarray(t, float)
    x = t * 10.0 if x is None else np.asarray(x, float)
    return Track(t, x, -2 * t, np.full(len(t), 10.0), np.full(len(t), -2.0),
                 np.linspace(1.0, 2.0, len(t)), np.full(len(t), 0.2), name="syn")


def test_resample_linear_exact_grid():
    src = _track([0.0, 0.21, 0.39, 0.62, 0.8, 1.01, 1.2])
    out = resample(src, 0.4)
    assert list(out.t) == [0.0, 0.4, 0.8, 1.2]
    np.testing.assert_allclose(out.x, 10 * out.t)
    np.testing.assert_allclose(out.y, -2 * out.t)
    assert out.metadata["resample_h"] == 0.4 and out.metadata["gaps"] == []
    assert np.all((out.sigma_position >= 1.0) & (out.sigma_position <= 2.0))


def test_resample_never_interpolates_across_gap():
    src = _track([0, 0.2, 0.4, 0.6, 3.0, 3.2, 3.4])
    out = resample(src, 0.2)  # default max gap = max(0.4, 3 * 0.2) = 0.6
    inside = (out.t > 0.6) & (out.t < 3.0)
    assert inside.any() and np.all(np.isnan(out.x[inside])) and np.all(np.isfinite(out.x[~inside]))
    assert out.metadata["gaps"] == [[0.6, 3.0]]
    dropped = resample(src, 0.2, gap="drop")
    assert not np.isnan(dropped.x).any() and len(dropped) == int((~inside).sum())
    pieces = split_at_gaps(src, 1.0)
    assert [len(p) for p in pieces] == [4, 3]


def test_resample_t0_and_errors():
    src = _track([0.0, 1.0, 2.0, 3.0])
    out = resample(src, 0.5, t0=0.25, max_gap=2)
    assert out.t[0] == 0.25 and out.x[0] == pytest.approx(2.5)
    with pytest.raises(InputError, match="positive"):
        resample(src, 0.0)
    with pytest.raises(InputError, match="at least 2"):
        resample(_track([0.0]), 0.4)

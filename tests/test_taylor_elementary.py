"""Taylor-model arithmetic and elementary functions against arb balls (python-flint).

For random Taylor models ``a`` (full and linear symbols, a remainder, constants
including exactly 0), the enclosure of ``f(a)`` must contain the arb value of
``f`` at every sampled point: ``|f(a(s, e) + rho) - P_f(s, e)| <= r_f``, with the
polynomials evaluated exactly in arb from their float coefficients.
"""

from __future__ import annotations

import numpy as np
import pytest

flint = pytest.importorskip("flint")
from flint import arb  # noqa: E402

from premonitor.reachability.taylor import TM_OPS, TaylorModelArray, structure  # noqa: E402

N_FULL, N_LIN = 2, 2


def _random_tm(rng, B, degree, centre, spread):
    st = structure(N_FULL, degree)
    coef = rng.normal(size=(B, st.M)) * spread / st.M
    coef[:, 0] = centre
    lin = rng.normal(size=(B, N_LIN)) * spread / 4
    rem = np.abs(rng.normal(size=B)) * spread / 10
    return TaylorModelArray(coef, lin, rem, st)


def _arb_poly(tm, b, s, e):
    st = tm.struct
    total = arb(0)
    for i, ex in enumerate(st.exps):
        term = arb(float(tm.coef[b, i]))
        for j, p in enumerate(ex):
            term *= arb(float(s[j])) ** int(p)
        total += term
    for j in range(tm.lin.shape[1]):
        total += arb(float(tm.lin[b, j])) * arb(float(e[j]))
    return total


def _versinc(x):
    # (1 - cos x)/x = (x/2) sinc(x/2)^2, fine on balls containing 0
    return (x / 2) * (x / 2).sinc() ** 2


ARB_F = {"sin": lambda x: x.sin(), "cos": lambda x: x.cos(), "sinc": lambda x: x.sinc(), "versinc": _versinc}
FLOAT_F = {"sin": np.sin, "cos": np.cos}


def _samples(rng, n):
    pts = rng.uniform(-1, 1, size=(n, N_FULL + N_LIN + 1))
    pts[: n // 2] = np.sign(pts[: n // 2])  # vertices of the symbol box and remainder extremes
    return pts


def _check_contains(a, out, fn, rng, n=40, shrink=1.0):
    bad = 0
    for b in range(a.B):
        for p in _samples(rng, n):
            s, e, r = p[:N_FULL], p[N_FULL:N_FULL + N_LIN], p[-1]
            x = _arb_poly(a, b, s, e) + arb(float(a.rem[b])) * arb(float(r))
            exact = fn(x)
            approx = _arb_poly(out, b, s, e)
            if not (abs(exact - approx) <= arb(float(out.rem[b]) * shrink)):
                bad += 1
    return bad


@pytest.mark.parametrize("name", ["sin", "cos", "sinc", "versinc"])
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_elementary_enclosure(name, degree):
    rng = np.random.default_rng(degree * 10 + len(name))
    for centre, spread in [(0.0, 0.3), (1e-9, 0.05), (0.04, 0.5), (-0.7, 1.0), (2.5, 0.4), (0.0, 2.0)]:
        a = _random_tm(rng, 3, degree, centre, spread)
        out = getattr(TM_OPS, name)(a)
        assert _check_contains(a, out, ARB_F[name], rng) == 0, (name, degree, centre, spread)


def test_elementary_check_can_fail():
    """With the remainder shrunk the same check finds violations."""
    rng = np.random.default_rng(0)
    a = _random_tm(rng, 3, 2, 0.3, 1.5)
    out = TM_OPS.cos(a)
    assert _check_contains(a, out, ARB_F["cos"], rng, shrink=0.2) > 0


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_arithmetic_enclosure(degree):
    rng = np.random.default_rng(degree)
    for _ in range(3):
        a = _random_tm(rng, 3, degree, rng.normal() * 10, 3.0)
        b = _random_tm(rng, 3, degree, rng.normal() * 10, 3.0)
        k = rng.normal(size=3)
        cases = {"mul": (a * b, lambda x, y: x * y), "add": (a + b, lambda x, y: x + y),
                 "sub": (a - b, lambda x, y: x - y), "scale": (a * k + 0.1, None)}
        for name, (out, fn) in cases.items():
            for bb in range(3):
                for p in _samples(rng, 30):
                    q = _samples(rng, 1)[0]
                    s, e = p[:N_FULL], p[N_FULL:N_FULL + N_LIN]
                    xa = _arb_poly(a, bb, s, e) + arb(float(a.rem[bb])) * arb(float(p[-1]))
                    xb = _arb_poly(b, bb, s, e) + arb(float(b.rem[bb])) * arb(float(q[-1]))
                    exact = fn(xa, xb) if fn else xa * arb(float(k[bb])) + arb(0.1)
                    assert abs(exact - _arb_poly(out, bb, s, e)) <= arb(float(out.rem[bb])), (name, degree)


def test_sinc_at_zero_exact_symbol():
    """Omega = 0 exactly with a symmetric spread: sinc(0 + 0.2 s) over s in [-1, 1]."""
    st = structure(1, 3)
    coef = np.zeros((1, st.M))
    coef[0, st.lin_index[0]] = 0.2
    a = TaylorModelArray(coef, np.zeros((1, 0)), np.zeros(1), st)
    for name in ("sinc", "versinc"):
        out = getattr(TM_OPS, name)(a)
        for s in np.linspace(-1, 1, 41):
            x = arb(0.2) * arb(float(s))
            val = ARB_F[name](x)
            assert abs(val - _arb_poly(out, 0, [s], [])) <= arb(float(out.rem[0]))
        assert out.rem[0] < 1e-4  # degree 3: 0.2^4 / 5! / ... is tiny

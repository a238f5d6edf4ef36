"""Vehicle models: CT step against an ODE integration, series accuracy, Dubins equations."""

import mpmath
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from premonitor.models import CoordinatedTurn, Dubins, CTForwardModel, sinc, versinc


def _ct_ode(omega):
    def rhs(t, s):
        x, vx, y, vy = s
        return [vx, -omega * vy, vy, omega * vx]
    return rhs


@pytest.mark.parametrize("omega", [0.0, 1e-9, -1e-6, 0.05, -0.3, 0.7, -2.0, 7.8])
@pytest.mark.parametrize("h", [0.4, 0.1, 1.0])
def test_ct_step_matches_constant_turn_ode(omega, h):
    model = CoordinatedTurn()
    rng = np.random.default_rng(1)
    for state in rng.normal(scale=[50, 20, 50, 20], size=(5, 4)):
        ref = solve_ivp(_ct_ode(omega), (0.0, h), state, rtol=1e-12, atol=1e-12, method="DOP853").y[:, -1]
        got = model.step(state[None], np.array([[omega]]), h)[0]
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)


def test_ct_step_is_vectorised_over_batch_shapes():
    model = CoordinatedTurn()
    states = np.random.default_rng(0).normal(size=(3, 7, 4))
    omegas = np.linspace(-0.5, 0.5, 7)[None, :, None]
    out = model.step(states, omegas, 0.4)
    assert out.shape == (3, 7, 4)
    np.testing.assert_allclose(out[2, 3], model.step(states[2, 3], omegas[0, 3], 0.4))


def test_ct_step_preserves_speed():
    model = CoordinatedTurn()
    s = np.array([0.0, 12.0, 0.0, -5.0])
    out = model.step(s, np.array([0.37]), 0.4)
    assert np.hypot(out[1], out[3]) == pytest.approx(13.0, rel=1e-14)


def _ref(fn, a):
    mpmath.mp.dps = 50
    a = mpmath.mpf(a)
    if a == 0:
        return 1.0 if fn == "sinc" else 0.0
    if fn == "sinc":
        return float(mpmath.sin(a) / a)
    return float(2 * mpmath.sin(a / 2) ** 2 / a)  # exact identity, no cancellation at 50 digits


@pytest.mark.parametrize("fn,impl", [("sinc", sinc), ("versinc", versinc)])
def test_sinc_like_terms_relative_accuracy(fn, impl):
    grid = np.concatenate([[0.0], np.geomspace(1e-300, 1e-3, 60), np.linspace(1e-3, np.pi, 400),
                           [np.nextafter(1e-3, 0), 1e-3, np.nextafter(1e-3, 1)]])
    for a in np.concatenate([grid, -grid]):
        ref = _ref(fn, a)
        got = float(impl(a))
        assert np.isfinite(got)
        if ref == 0.0:
            assert got == 0.0
        else:
            assert abs(got - ref) <= 1e-12 * abs(ref), (fn, a, got, ref)


def test_sinc_like_terms_vectorised_and_exact_at_zero():
    a = np.array([[0.0, -0.0], [1e-20, np.pi]])
    assert sinc(a).shape == (2, 2)
    assert sinc(0.0) == 1.0 and versinc(0.0) == 0.0
    assert versinc(-0.5) == pytest.approx(-versinc(0.5), rel=0, abs=0)


def test_dubins_step_equations_of_example_2_1():
    model = Dubins()
    s = np.array([1.0, 2.0, 3.0, 0.3])
    u = np.array([0.4, -0.2])
    h = 0.5
    out = model.step(s, u, h)
    travel = 3.0 * h + h * h / 2 * 0.4
    np.testing.assert_allclose(out, [1.0 + travel * np.cos(0.3), 2.0 + travel * np.sin(0.3), 3.0 + 0.2, 0.3 - 0.1])


def test_forward_step_adds_disturbance_after_turn():
    fm = CTForwardModel()
    state, inputs = fm.forward_step((0.0, 20.0, 0.0, 0.0), (0.1,), (0.3, -0.3, 0.045), 0.4)
    clean = CoordinatedTurn().step(np.array([0.0, 20.0, 0.0, 0.0]), np.array([0.1]), 0.4)
    np.testing.assert_allclose(state, clean + [0, 0.3, 0, -0.3])
    assert inputs[0] == pytest.approx(0.145)


def test_state_from_track_and_pose_round_trip():
    for model in (CoordinatedTurn(), Dubins()):
        s = model.state_from_track(3.0, 4.0, -6.0, 8.0)
        pos, heading, speed = model.pose(s)
        np.testing.assert_allclose(pos, [3.0, 4.0])
        assert heading == pytest.approx(np.arctan2(8.0, -6.0))
        assert speed == pytest.approx(10.0)

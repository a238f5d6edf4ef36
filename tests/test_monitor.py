"""Monitor: statuses per tick, alarms on a collision course, JSON output."""

import json
import math

import numpy as np
import pytest

from conftest import constant_turn_track
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.monitor import Status
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.prediction.base import Prediction


def _obstacles_on_future(states, index, steps):
    s = states[index + steps]
    return ObstacleSet((square(s[0], s[2], 5.0, "on"), square(s[0] + 300.0, s[2] + 300.0, 5.0, "far")))


def test_alarm_on_obstacle_at_true_future_position_with_sampling():
    track, states = constant_turn_track(0.0, speed=15.0, sigma_position=0.3, sigma_velocity=0.1, steps=40, seed=3)
    obstacles = _obstacles_on_future(states, 30, 5)
    monitor = build_monitor(obstacles, MonitorSettings(sigma_position=0.3, sigma_velocity=0.1))
    results = monitor.replay(track.slice(0, 31))
    last = results[-1]
    assert last.status is Status.OK
    assert last.probability.shape == (3, 2)
    assert last.probability[0, 0] >= 0.95 and last.alarm[0, 0]
    assert last.probability[:, 1].max() == 0.0 and not last.alarm[:, 1].any()
    assert last.input_mode[0] == pytest.approx(0.0, abs=0.03)


def test_statuses_for_first_bad_repeated_and_gap_measurements():
    track, _ = constant_turn_track(0.1, steps=12, sigma_position=0.3, sigma_velocity=0.1)
    monitor = build_monitor(ObstacleSet((square(0, 0, 5, "o"),)), MonitorSettings(samples_per_point=5))
    r0 = monitor.update(track.t[0], track.x[0], track.y[0], track.vx[0], track.vy[0])
    assert r0.status is Status.RESET and r0.probability is not None
    r1 = monitor.update(track.t[1], track.x[1], track.y[1], track.vx[1], track.vy[1])
    assert r1.status is Status.OK
    r = monitor.update(track.t[2], math.nan, track.y[2], track.vx[2], track.vy[2])
    assert r.status is Status.SKIPPED and r.probability is None and r.alarm is None
    r = monitor.update(track.t[1], track.x[2], track.y[2], track.vx[2], track.vy[2])
    assert r.status is Status.SKIPPED and "repeated" in r.reason
    r = monitor.update(track.t[0], track.x[2], track.y[2], track.vx[2], track.vy[2])
    assert r.status is Status.SKIPPED and "earlier" in r.reason
    r = monitor.update(track.t[1] + 10.0, track.x[2], track.y[2], track.vx[2], track.vy[2])
    assert r.status is Status.RESET and "gap" in r.reason
    d = r.to_dict()
    assert json.loads(json.dumps(d))["status"] == "RESET"


class _FailingPredictor:
    name = "broken"
    h = 0.4

    def __init__(self, mode):
        self.mode = mode

    def predict(self, state, grid_points, weights, obstacles, horizon_steps):
        if self.mode == "raise":
            raise RuntimeError("table exploded")
        if self.mode == "nan":
            p = np.full((len(horizon_steps), len(obstacles)), np.nan)
            return Prediction(tuple(horizon_steps), p, p)
        return Prediction.unknown(horizon_steps, len(obstacles), "speed 45.0 m/s outside the table")


@pytest.mark.parametrize("mode,words", [("raise", "table exploded"), ("nan", "non-finite"), ("unknown", "outside")])
def test_predictor_failures_are_unknown_never_safe(mode, words):
    track, _ = constant_turn_track(0.1, steps=3)
    monitor = build_monitor(ObstacleSet((square(0, 0, 5, "o"),)), predictor=_FailingPredictor(mode))
    results = monitor.replay(track)
    assert all(r.status is Status.UNKNOWN for r in results)
    assert all(r.alarm is None and r.probability is None for r in results)
    assert words in results[-1].reason
    assert results[-1].to_dict()["probability"] is None


def test_horizons_must_be_whole_steps():
    with pytest.raises(ValueError, match="whole number"):
        build_monitor(ObstacleSet((square(0, 0, 5, "o"),)), MonitorSettings(horizons=(2.0, 4.1)))


# ------------------------------------------------------------------ the batch filter against plain numpy
def _logsumexp(a):
    """scipy.special.logsumexp of a real vector, its steps (scipy 1.17: the maxima's terms left out and counted)
    with the C library's ``exp``, ``log``, ``log1p`` (premonitor.libm, the filter's functions on every CPU)."""
    from premonitor import libm
    top = np.max(a)
    at_top = a == top
    count = float(np.sum(at_top))
    s = np.sum(libm.exp(np.where(at_top, -np.inf, a - top)))
    s = s / count if s != 0 else s
    return libm.log1p(s) + libm.log(count) + top


def _reference_filter_step(model, points, base, config, prior, anchor_state, t, anchor_t, state, sigma):
    """The grid filter's Bayes step in plain numpy (the implementation before the batch filter, scipy's
    logsumexp in :func:`_logsumexp`'s steps, the C library's ``exp`` and ``log``)."""
    from scipy.special import logsumexp
    from premonitor import libm
    predicted = model.step(anchor_state[None, :], points, t - anchor_t)
    residual = state[None, :] - predicted
    for i in model.angle_components:
        residual[:, i] = (residual[:, i] + np.pi) % (2.0 * np.pi) - np.pi
    chi2 = np.sum((residual / sigma) ** 2, axis=-1)
    if not float(np.min(chi2)) <= config.mismatch_chi2:
        return None, None
    log_post = libm.log(prior) - 0.5 * chi2
    normaliser = _logsumexp(log_post)
    assert abs(normaliser - logsumexp(log_post)) <= 1e-13 * max(1.0, abs(normaliser))   # scipy's, to an ulp or so
    log_post -= normaliser
    posterior = libm.exp(log_post)
    posterior /= posterior.sum()
    return posterior, (1.0 - config.epsilon) * posterior + config.epsilon * base


@pytest.mark.parametrize("model_name", ["ct", "dubins"])
def test_batch_filter_is_the_plain_numpy_filter_bit_for_bit(model_name):
    """Compiled CT step and chi-square, the C library's logs and exps in scipy's order: the same posteriors, bit for bit,
    for every vehicle of a batch, whatever the other vehicles do (irregular steps, noise per measurement)."""
    from premonitor.estimation.grid import EV_UPDATED, BatchGridFilter, FilterConfig, InputGrid
    from premonitor.models import CoordinatedTurn, Dubins
    rng = np.random.default_rng(5)
    if model_name == "ct":
        model, grid = CoordinatedTurn(), InputGrid.linspace(-0.6, 0.6, 21)
        config = FilterConfig(epsilon=0.3, measurement_noise=(1.0, 0.5, 1.0, 0.5))
        state = np.stack([rng.uniform(-50, 50, 6), rng.uniform(8, 20, 6), rng.uniform(-50, 50, 6),
                          rng.uniform(-5, 5, 6)], axis=1)
        inputs, noise = rng.uniform(-0.4, 0.4, (6, 1)), np.array([1.0, 0.5, 1.0, 0.5])
    else:
        model, grid = Dubins(), InputGrid.cell_centres((-0.5, -0.5), (0.5, 0.5), (5, 5))
        config = FilterConfig(epsilon=0.3, measurement_noise=(0.05, 0.05, 0.05, 0.02))
        state = np.stack([rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(0.5, 1.5, 6),
                          rng.uniform(-3, 3, 6)], axis=1)
        inputs, noise = rng.uniform(-0.4, 0.4, (6, 2)), np.array([0.05, 0.05, 0.05, 0.02])
    batch = BatchGridFilter(model, grid, config, vehicles=6)
    prior = np.tile(grid.base, (6, 1))
    anchor_t, anchor_state = np.full(6, np.nan), np.full_like(state, np.nan)
    t = np.zeros(6)
    compared = 0
    for tick in range(40):
        t = t + rng.choice([0.4, 0.4, 0.37, 0.43, 0.1], size=6)
        state = model.step(state, inputs, 0.4) if model_name == "ct" else np.stack(
            [model.step(state[i], inputs[i], 0.4) for i in range(6)])
        z = state + rng.normal(size=state.shape) * noise
        sigma = noise * rng.uniform(0.8, 1.5, size=(6, 1))
        out = batch.update(t, z, sigma)
        for i in range(6):
            if np.isnan(anchor_t[i]):
                anchor_t[i], anchor_state[i] = t[i], z[i]
                continue
            post, nxt = _reference_filter_step(model, grid.points, grid.base, config, prior[i], anchor_state[i],
                                               t[i], anchor_t[i], z[i], sigma[i])
            if post is None:            # mismatch: both restart from p0
                prior[i], anchor_t[i], anchor_state[i] = grid.base, t[i], z[i]
                continue
            assert out.event[i] == EV_UPDATED
            np.testing.assert_array_equal(batch.posterior[i], post)
            np.testing.assert_array_equal(batch.prior[i], nxt)
            prior[i], anchor_t[i], anchor_state[i] = nxt, t[i], z[i]
            compared += 1
    assert compared > 150


def test_tick_record_equals_one_built_by_the_dataclass():
    """The monitor builds predicted ticks without ``TickResult.__init__``: the same fields, in order, same values."""
    import dataclasses
    from premonitor.monitor.base import TickResult
    track, states = constant_turn_track(0.0, speed=15.0, sigma_position=0.3, sigma_velocity=0.1, steps=8, seed=3)
    monitor = build_monitor(_obstacles_on_future(states, 3, 3), MonitorSettings(sigma_position=0.3, sigma_velocity=0.1))
    ok = [r for r in monitor.replay(track.slice(0, 6)) if r.status is Status.OK]
    assert ok
    names = [f.name for f in dataclasses.fields(TickResult)]
    for r in ok:
        assert list(vars(r)) == names
        again = TickResult(**{name: getattr(r, name) for name in names})
        assert vars(again).keys() == vars(r).keys()
        for name in names:
            a, b = getattr(r, name), getattr(again, name)
            assert a is b
        assert r.alert is not None and r.alert_raw is not None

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

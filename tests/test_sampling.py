"""Sampling predictor: hits where trajectories go, weights summed correctly."""

import numpy as np
import pytest

from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.models import CTForwardModel, CTForwardParameters, CoordinatedTurn
from premonitor.prediction import SamplingPredictor


def _still_forward_model():
    return CTForwardModel(CTForwardParameters(velocity_disturbance=0.0, turn_rate_drift=0.0,
                                              position_box=0.0, lateral_velocity_box=0.0))


def test_deterministic_forward_model_hits_exactly_the_predicted_cell():
    fm = _still_forward_model()
    pred = SamplingPredictor(fm, h=0.4, samples_per_point=3)
    grid = np.array([[-0.2], [0.0], [0.2]])
    weights = np.array([0.2, 0.5, 0.3])
    state = np.array([10.0, 0.0, 5.0, 15.0])  # heading north at 15 m/s
    # where the omega = 0.2 run is after 10 steps, computed with the model
    s = state.copy()
    for _ in range(10):
        s = CoordinatedTurn().step(s, np.array([0.2]), 0.4)
    obstacles = ObstacleSet((square(s[0], s[2], 1.0, "target"), square(10.0, 5.0 + 15 * 4.0, 1.0, "straight")))
    p = pred.predict(state, grid, weights, obstacles, (5, 10))
    assert p.at_horizon[1].tolist() == pytest.approx([0.3, 0.5])
    assert p.at_horizon[0].tolist() == pytest.approx([0.0, 0.0])
    assert p.within_horizon[1].tolist() == pytest.approx([0.3, 0.5])


def test_within_horizon_counts_earlier_passes():
    fm = _still_forward_model()
    pred = SamplingPredictor(fm, h=0.4, samples_per_point=1)
    state = np.array([0.0, 10.0, 0.0, 0.0])
    obstacles = ObstacleSet((square(20.0, 0.0, 2.0, "early"),))  # passed at step 5 (t = 2 s)
    p = pred.predict(state, np.array([[0.0]]), np.array([1.0]), obstacles, (5, 10))
    assert p.at_horizon[:, 0].tolist() == [1.0, 0.0]
    assert p.within_horizon[:, 0].tolist() == [1.0, 1.0]


def test_samples_stay_within_forward_model_bounds():
    fm = CTForwardModel()
    pred = SamplingPredictor(fm, h=0.4, samples_per_point=200, seed=3)
    pos = pred.simulate(20.0, np.array([[0.0]]), 15)
    assert pos.shape == (15, 1, 200, 2)
    # straight flight at 20 m/s plus at most 0.3 m/s per step of along-track change
    max_dx = 0.1 + sum(0.4 * (20.0 + 0.3 * k) for k in range(15))
    assert np.all(pos[..., 0] <= max_dx + 1e-9)
    assert pos[-1, 0, :, 0].std() > 1.0  # disturbances do spread the samples


def test_reproducible_with_seed():
    fm = CTForwardModel()
    a = SamplingPredictor(fm, seed=11).simulate(12.0, np.array([[0.1], [0.2]]), 5)
    b = SamplingPredictor(fm, seed=11).simulate(12.0, np.array([[0.1], [0.2]]), 5)
    np.testing.assert_array_equal(a, b)

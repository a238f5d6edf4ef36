"""Grid Bayesian filter: normalisation, convergence, epsilon floor, refusals."""

import numpy as np
import pytest

from conftest import constant_turn_track
from premonitor.estimation import FilterConfig, FilterEvent, GridBayesFilter, InputGrid
from premonitor.models import CoordinatedTurn, Dubins


def _ct_filter(eps=0.3, sigma_p=0.5, sigma_v=0.2, **kw):
    grid = InputGrid.linspace(-0.5, 0.5, 41)
    return GridBayesFilter(CoordinatedTurn(), grid, FilterConfig(epsilon=eps, measurement_noise=(sigma_p, sigma_v) * 2, **kw))


def _feed(filt, track):
    model = filt.model
    out = []
    for i in range(len(track)):
        out.append(filt.update(track.t[i], model.state_from_track(track.x[i], track.y[i], track.vx[i], track.vy[i])))
    return out


@pytest.mark.parametrize("true_rate", [0.0, 0.2, -0.35, 0.125])
def test_posterior_mode_converges_to_true_turn_rate_cell(true_rate):
    track, _ = constant_turn_track(true_rate, sigma_position=0.5, sigma_velocity=0.2, steps=40, seed=7)
    filt = _ct_filter()
    updates = _feed(filt, track)
    assert updates[0].event is FilterEvent.STARTED
    assert all(u.event is FilterEvent.UPDATED for u in updates[1:])
    true_cell = filt.grid.nearest(true_rate)
    modes = [int(np.argmax(u.posterior)) for u in updates[-10:]]
    assert modes.count(true_cell) >= 8, (modes, true_cell)


def test_posterior_sums_to_one_and_eps_floor():
    track, _ = constant_turn_track(0.3, sigma_position=0.5, sigma_velocity=0.2, steps=50, seed=2)
    eps = 0.3
    filt = _ct_filter(eps=eps)
    for u in _feed(filt, track):
        assert abs(u.posterior.sum() - 1.0) <= 1e-12
        assert abs(u.prior.sum() - 1.0) <= 1e-12
        assert np.all(u.prior >= eps / len(filt.grid) * (1 - 1e-12))
        assert np.all(np.isfinite(u.posterior))


def test_skips_nonfinite_and_not_later_timestamps_without_touching_posterior():
    track, _ = constant_turn_track(0.2, sigma_position=0.5, sigma_velocity=0.2, steps=10, seed=1)
    filt = _ct_filter()
    _feed(filt, track.slice(0, 6))
    before = filt.posterior.copy()
    model = filt.model
    s = model.state_from_track(track.x[6], track.y[6], track.vx[6], track.vy[6])
    bad = s.copy(); bad[1] = np.nan
    assert filt.update(track.t[6], bad).event is FilterEvent.SKIPPED_NONFINITE
    assert filt.update(np.inf, s).event is FilterEvent.SKIPPED_NONFINITE
    assert filt.update(track.t[5], s).event is FilterEvent.SKIPPED_NOT_LATER
    assert filt.update(track.t[3], s).event is FilterEvent.SKIPPED_NOT_LATER
    np.testing.assert_array_equal(filt.posterior, before)
    assert filt.update(track.t[6], s).event is FilterEvent.UPDATED


def test_gap_resets_to_prior():
    track, _ = constant_turn_track(0.2, sigma_position=0.5, sigma_velocity=0.2, steps=10, seed=1)
    filt = _ct_filter(max_gap=1.0)
    _feed(filt, track.slice(0, 8))
    assert np.max(filt.posterior) > 2.0 / len(filt.grid)
    s = filt.model.state_from_track(track.x[9], track.y[9], track.vx[9], track.vy[9])
    u = filt.update(track.t[7] + 1.5, s)
    assert u.event is FilterEvent.RESET_GAP
    np.testing.assert_allclose(u.posterior, filt.grid.base)


def test_irregular_steps_use_actual_time_difference():
    """Dropping every other measurement (dt = 0.8 s) still converges to the true rate."""
    track, _ = constant_turn_track(-0.25, sigma_position=0.5, sigma_velocity=0.2, steps=60, seed=4)
    keep = np.r_[0:60:2]
    sub = type(track)(track.t[keep], track.x[keep], track.y[keep], track.vx[keep], track.vy[keep])
    filt = _ct_filter()
    updates = _feed(filt, sub)
    assert updates[-1].dt == pytest.approx(0.8)
    assert int(np.argmax(updates[-1].posterior)) == filt.grid.nearest(-0.25)


def test_model_mismatch_reported_and_posterior_stays_valid():
    track, _ = constant_turn_track(0.1, sigma_position=0.5, sigma_velocity=0.2, steps=8, seed=1)
    filt = _ct_filter()
    _feed(filt, track.slice(0, 7))
    s = filt.model.state_from_track(track.x[7] + 500.0, track.y[7], -track.vx[7], track.vy[7])
    u = filt.update(track.t[7], s)
    assert u.event is FilterEvent.MODEL_MISMATCH
    assert np.all(np.isfinite(u.posterior)) and abs(u.posterior.sum() - 1) < 1e-12
    assert u.min_chi2 > filt.config.mismatch_chi2


def test_dubins_two_dimensional_grid_update():
    grid = InputGrid.cell_centres((-0.5, -0.5), (0.5, 0.5), (20, 20))
    assert len(grid) == 400
    filt = GridBayesFilter(Dubins(), grid, FilterConfig(epsilon=0.3, measurement_noise=(0.05, 0.05, 0.05, 0.02)))
    filt.update(0.0, np.array([0.0, 0.0, 2.0, 1.57]))
    u = filt.update(0.5, np.array([-0.01, 0.81, 1.85, 1.58]))
    assert u.event is FilterEvent.UPDATED
    mean = filt.mean()
    assert mean[0] < 0  # speed dropped from 2 to 1.85 in 0.5 s: throttle about -0.3
    assert abs(u.posterior.sum() - 1) < 1e-12


def test_config_validation():
    with pytest.raises(ValueError):
        FilterConfig(epsilon=1.5)
    with pytest.raises(ValueError):
        FilterConfig(measurement_noise=(1.0, 0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="components"):
        GridBayesFilter(CoordinatedTurn(), InputGrid.linspace(-1, 1, 5), FilterConfig(measurement_noise=(1.0, 1.0)))


@pytest.mark.parametrize("k", [1, 5, 8, 41, 128, 129, 300, 1000])
def test_pairwise_sum_is_numpys_add_reduce_bit_for_bit(k):
    """The compiled Bayes step sums as numpy does (its pairwise order), so the posteriors keep their bits."""
    from premonitor.estimation.grid import _pairwise_sum
    rng = np.random.default_rng(k)
    rows = np.exp(rng.normal(size=(50, k)) * 6.0) * rng.choice([-1.0, 1.0], size=(50, k))
    got = np.array([_pairwise_sum(r, 0, k) for r in rows])
    np.testing.assert_array_equal(got.view(np.int64), np.add.reduce(rows, axis=-1).view(np.int64))


def test_rows_with_a_non_finite_normaliser_get_scipys_answer_and_leave_the_others():
    """A prior with no positive entry (only reachable by writing it) takes scipy's logsumexp path; the other rows
    are those of a batch without it, bit for bit."""
    from scipy.special import logsumexp
    from premonitor import libm
    from premonitor.estimation.grid import EV_UPDATED, BatchGridFilter
    grid = InputGrid.linspace(-0.5, 0.5, 41)
    config = FilterConfig(epsilon=0.1, measurement_noise=(0.5, 0.2, 0.5, 0.2))
    a, b = (BatchGridFilter(CoordinatedTurn(), grid, config, vehicles=4) for _ in range(2))
    state = np.array([[0.0, 15.0, 0.0, 0.0], [5.0, 0.0, 3.0, 12.0], [1.0, 10.0, -2.0, 8.0], [0.0, -14.0, 4.0, 1.0]])
    for f in (a, b):
        f.update(np.zeros(4), state, np.tile([0.5, 0.2, 0.5, 0.2], (4, 1)))
    a.prior[1] = 0.0
    prior1 = a.prior[1].copy()
    nxt = CoordinatedTurn().step(state, np.full((4, 1), 0.1), 0.4)
    out = a.update(np.full(4, 0.4), nxt, np.tile([0.5, 0.2, 0.5, 0.2], (4, 1)))
    b.update(np.full(4, 0.4), nxt, np.tile([0.5, 0.2, 0.5, 0.2], (4, 1)))
    assert (out.event == EV_UPDATED).all()
    for r in (0, 2, 3):
        np.testing.assert_array_equal(a.posterior[r], b.posterior[r])
        np.testing.assert_array_equal(a.prior[r], b.prior[r])
    with np.errstate(divide="ignore", invalid="ignore"):
        chi2 = np.sum(((nxt[1] - CoordinatedTurn().step(state[1][None, :], grid.points, 0.4)) /
                       np.array([0.5, 0.2, 0.5, 0.2])) ** 2, axis=-1)
        log_post = libm.log(prior1) - 0.5 * chi2
        log_post -= logsumexp(log_post)
        post = libm.exp(log_post)
        expected = post / post.sum()
    np.testing.assert_array_equal(a.posterior[1], expected)      # NaN where scipy gives NaN
    assert np.isnan(a.posterior[1]).all()

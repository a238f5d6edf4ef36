"""Noise estimation and forward-model calibration on synthetic flights with known parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from premonitor.estimation.grid import FilterConfig, InputGrid
from premonitor.estimation.noise import InnovationGridFilter, estimate_noise, innovation_sigmas
from premonitor.io.resample import resample
from premonitor.io.track import Track
from premonitor.models.calibration import (conformal_quantile, fit, flight_steps, folds_of, held_out_coverage,
                                           wilson_bounds)
from premonitor.models.ct import CoordinatedTurn
from premonitor.models.fixedwing import GRAVITY, FixedWingParameters


def synthetic_flight(seed: int, seconds: float = 600.0, speed: float = 18.0, bank_max: float = 35.0,
                     roll_rate: float = 30.0, sigma_p: float = 0.0, sigma_v: float = 0.0, dt: float = 0.2):
    """A coordinated-turn flight: straight legs and turns rolled in and out at ``roll_rate`` (deg/s).

    Returns the track sampled every ``dt`` with white noise, and the number of roll-ins and roll-outs.
    """
    rng = np.random.default_rng(seed)
    fine = 0.01
    n = int(seconds / fine)
    target = np.zeros(n)
    i = 0
    switches = 0
    while i < n:
        straight = int(rng.uniform(6, 14) / fine)
        i += straight
        turn = int(rng.uniform(4, 10) / fine)
        target[i:i + turn] = rng.choice([-1, 1]) * rng.uniform(0.6, 1.0) * bank_max
        if i < n:
            switches += 2 if i + turn < n else 1
        i += turn
    bank = np.zeros(n)
    step = roll_rate * fine
    for k in range(1, n):
        bank[k] = bank[k - 1] + np.clip(target[k] - bank[k - 1], -step, step)
    omega = GRAVITY * np.tan(np.radians(bank)) / speed
    psi = np.cumsum(omega) * fine
    vx, vy = speed * np.cos(psi), speed * np.sin(psi)
    x, y = np.cumsum(vx) * fine, np.cumsum(vy) * fine
    every = int(round(dt / fine))
    sel = slice(0, n, every)
    t = np.arange(n)[sel] * fine
    m = t.size
    noisy = lambda a, s: a[sel] + rng.normal(0, s, m) if s > 0 else a[sel]  # noqa: E731
    return Track(t, noisy(x, sigma_p), noisy(y, sigma_p), noisy(vx, sigma_v), noisy(vy, sigma_v),
                 name=f"synthetic-{seed}"), switches


@pytest.mark.parametrize("sigma_p, sigma_v, dt", [(0.3, 0.1, 0.2), (20.0, 2.0, 1.0)])
def test_noise_estimate_recovers_known_sigmas(sigma_p, sigma_v, dt):
    track, _ = synthetic_flight(1, seconds=900, sigma_p=sigma_p, sigma_v=sigma_v, dt=dt)
    est = estimate_noise(track)
    assert est.sigma_velocity == pytest.approx(sigma_v, rel=0.15)
    assert est.sigma_position == pytest.approx(sigma_p, rel=0.15)
    assert est.step == pytest.approx(dt)


def test_noise_estimate_refuses_too_short_a_track():
    track, _ = synthetic_flight(1, seconds=1.0, dt=0.2)
    with pytest.raises(ValueError, match="too few"):
        estimate_noise(track)


def test_innovation_noise_keeps_a_noisy_surveillance_track_out_of_model_mismatch():
    """A 1 s track with 20 m / 2 m/s noise: the default GPS sigmas give mismatch storms, the estimate does not."""
    track, _ = synthetic_flight(2, seconds=400, sigma_p=20.0, sigma_v=2.0, dt=1.0)
    est = estimate_noise(track)
    model = CoordinatedTurn()
    grid = InputGrid.linspace(-0.6, 0.6, 21)
    states = model.state_from_track(track.x, track.y, track.vx, track.vy)
    noise = (est.sigma_position, est.sigma_velocity) * 2
    from premonitor.estimation.grid import GridBayesFilter
    plain = GridBayesFilter(model, grid, FilterConfig(measurement_noise=(1.0, 0.5, 1.0, 0.5)))
    innov = InnovationGridFilter(model, grid, FilterConfig(measurement_noise=noise))
    counts = {"plain": 0, "innovation": 0}
    for name, f in (("plain", plain), ("innovation", innov)):
        for t, s in zip(track.t, states):
            if f.update(float(t), s).event.value == "model_mismatch":
                counts[name] += 1
    assert counts["innovation"] <= 0.005 * len(track.t)
    assert counts["plain"] > 0.2 * len(track.t)
    sp, sv = innovation_sigmas(20.0, 2.0, 1.0)
    assert sp == pytest.approx(math.sqrt(2 * 400 + 4)) and sv == pytest.approx(math.sqrt(8))


def test_conformal_quantile_and_wilson():
    scores = np.arange(1, 100, dtype=float)          # 99 scores
    assert conformal_quantile(scores, 0.9) == 90.0   # ceil(100 * 0.9) = 90th smallest
    assert conformal_quantile(scores, 0.999) == math.inf
    lo, hi = wilson_bounds(5, 100)
    assert lo < 0.05 < hi and hi == pytest.approx(0.1118, abs=1e-3)
    assert folds_of(5, 2) == [[0, 2, 4], [1, 3]]


def test_calibration_recovers_bank_roll_and_switch_rate():
    bank_max, roll_rate = 35.0, 30.0
    flights, switches, seconds = [], 0, 0.0
    for seed in range(6):
        track, s = synthetic_flight(10 + seed, seconds=500, bank_max=bank_max, roll_rate=roll_rate,
                                    sigma_p=0.05, sigma_v=0.02, dt=0.2)
        flights.append(flight_steps(resample(track, 0.4), 0.4))
        switches += s
        seconds += 500
    grid = np.linspace(-0.6, 0.6, 21)
    limits = FixedWingParameters(bank_limit=1.0, roll_rate=1.0, velocity_disturbance=0.0)
    result = fit(flights, grid, 15, 0.999, limits)
    assert result.bank_limit_data == pytest.approx(bank_max, abs=2.0)
    assert result.roll_rate_data == pytest.approx(roll_rate, rel=0.2)
    assert result.switch_rate == pytest.approx(switches / seconds, rel=0.2)
    # the fitted physical limits are the data's (the given limits are smaller)
    assert result.parameters.bank_limit == pytest.approx(result.bank_limit_data)
    # band: turn-rate change within 6 s is at most the full reversal 2 g tan(35 deg) / 18
    top = 2 * GRAVITY * math.tan(math.radians(bank_max)) / 18.0
    assert result.parameters.turn_rate_band <= top * 1.1
    # the first step's band is what the roll rate allows in one step, not the whole reversal
    assert result.parameters.band_first_step < 0.5 * result.parameters.turn_rate_band


def test_held_out_coverage_reaches_the_target_on_new_flights():
    grid = np.linspace(-0.6, 0.6, 21)
    make = lambda seed: flight_steps(resample(synthetic_flight(seed, seconds=500, sigma_p=0.05, sigma_v=0.02)[0],  # noqa: E731
                                              0.4), 0.4)
    train = [make(s) for s in range(20, 26)]
    test = [make(s) for s in range(30, 34)]
    limits = FixedWingParameters(velocity_disturbance=0.0)
    result = fit(train, grid, 15, 0.9, limits)
    cov = held_out_coverage(test, result.parameters, grid, 15)
    assert cov["windows"] > 1000
    assert cov["band_coverage_wilson"][1] >= 0.9                  # consistent with 90 %
    assert cov["band_coverage_by_step"][4] >= cov["band_coverage"]
    # a band fitted at 0.9 misses more than one fitted at 0.99 on the same held-out flights
    tight = fit(train, grid, 15, 0.99, limits)
    assert held_out_coverage(test, tight.parameters, grid, 15)["band_coverage"] > cov["band_coverage"]


def test_calibrate_cli_writes_a_spec_that_precompute_reads(tmp_path, capsys):
    from premonitor.cli.main import main
    from premonitor.io.track import write_track
    from premonitor.table.spec import TableSpec
    paths = []
    for seed in range(3):
        track, _ = synthetic_flight(40 + seed, seconds=300, sigma_p=0.05, sigma_v=0.02, dt=0.2)
        write_track(track, tmp_path / f"flight{seed}.csv")
        paths.append(str(tmp_path / f"flight{seed}.csv"))
    out = tmp_path / "spec.toml"
    assert main(["calibrate", "--data", *paths, "--out", str(out), "--coverage", "0.95", "--folds", "3"]) == 0
    text = capsys.readouterr().out
    assert "held-out" in text and "manoeuvre_probability" in text and "sigma_velocity" in text
    spec = TableSpec.from_toml(out)
    assert spec.forward_kind == "fixed-wing" and spec.noise_k == 3.0 and spec.manoeuvre_probability > 0
    p = spec.forward_parameters()
    assert 0 < p.band_first_step <= p.turn_rate_band and 0 <= p.band_rate < 1
    assert p.heading_band_fraction > 0 and p.heading_band_in_fraction > 0 and p.distance_band_fraction > 0
    assert "heading band" in text and "steady coverage" in text
    assert TableSpec.from_dict(__import__("json").loads(spec.to_json())) == spec
    # a bad coverage is a one-line error with exit status 2
    assert main(["calibrate", "--data", *paths, "--out", str(out), "--coverage", "1.5"]) == 2


def test_heading_and_distance_bands_fitted_below_the_worst_case():
    """On flights whose turn-rate changes do not stay at the band's edge, the cumulative bands are fractions
    of the per-step worst case, the windows they hold are what the steady mode holds, and q counts them."""
    from dataclasses import replace

    from premonitor.models.calibration import Windows, cumulative_ratios, window_deviations
    grid = np.linspace(-0.6, 0.6, 21)
    make = lambda seed: flight_steps(resample(synthetic_flight(seed, seconds=500, sigma_p=0.05, sigma_v=0.02)[0],  # noqa: E731
                                              0.4), 0.4)
    train = [make(s) for s in range(50, 56)]
    test = [make(s) for s in range(60, 63)]
    result = fit(train, grid, 15, 0.9, FixedWingParameters(velocity_disturbance=0.0))
    p = result.parameters
    assert 0 < p.heading_band_fraction < 1 and 0 < p.distance_band_fraction < 1.5
    assert p.heading_band_first_fraction >= p.heading_band_fraction
    # the fitted heading band holds the fitting windows' heading deviations at the coverage (whole windows)
    win = Windows.concatenate([window_deviations(f, grid, 15) for f in train])
    assert np.mean(win.steady(p, 0.4)[:, -1]) >= 0.9
    inside = np.ones(win.count, dtype=bool)
    for n in range(1, 16):
        lo, hi = p.heading_interval(n, 0.4, win.grid_point)
        inside &= (win.heading[:, n - 1] >= lo) & (win.heading[:, n - 1] <= hi)
    assert np.mean(inside) >= 0.9
    # the fraction of the per-step worst case falls from the first step's towards F
    b = np.array([p.band(n) for n in range(1, 16)])
    c = np.array([p.heading_deviation(n, 0.4) for n in range(1, 16)])
    f = c / (0.4 * np.cumsum(b))
    assert f[0] >= f[-1] - 1e-12 and np.all(np.diff(f) <= 1e-12) and f[-1] == pytest.approx(p.heading_band_fraction, rel=0.05)
    # at each step the outer band is above that step's 90 % quantile (the whole-window scale on top)
    outer, inner = win.heading_sides(p.turning_threshold)
    assert np.all(np.quantile(cumulative_ratios(outer, b, 0.4), 0.9, axis=0) <= f * (1 + 1e-9))
    # heading deviation is the summed signed turn-rate deviation (not the sum of its magnitudes)
    assert np.all(np.abs(win.heading) <= 0.4 * np.cumsum(win.turn, axis=1) + 1e-12)
    # shrinking the inner side of the heading band leaves windows out: it is used
    smaller = replace(p, heading_band_in_fraction=0.5 * p.heading_band_in_fraction,
                      heading_band_in_first_fraction=0.5 * p.heading_band_in_first_fraction)
    assert np.mean(win.steady(smaller, 0.4)[:, -1]) < np.mean(win.steady(p, 0.4)[:, -1])
    # steady coverage counts all three bands; q covers what leaves any of them
    cov = held_out_coverage(test, p, grid, 15)
    assert cov["band_coverage"] <= cov["turn_band_coverage"]
    assert cov["band_coverage_wilson"][1] >= 0.9
    assert p.manoeuvre_probability >= 0.1 - 1e-12
    # the speed band (both modes) and the manoeuvre distance band are assumptions fitted at 0.99, not at 0.9:
    # held out, they hold more windows than the steady mode does
    assert p.manoeuvre_speed_scale == 1.0 and p.manoeuvre_distance_scale > 0
    assert cov["speed_coverage"] >= 0.95 and cov["speed_coverage"] > cov["band_coverage"]
    at_09 = replace(p, speed_band=0.8 * p.speed_band, speed_band_first_step=0.8 * p.speed_band_first_step)
    assert held_out_coverage(test, at_09, grid, 15)["speed_coverage"] < cov["speed_coverage"]
    assert result.band_exceedance <= 0.1 + 1e-9


def test_fraction_profile_lies_over_the_per_step_quantiles():
    from premonitor.models.calibration import fraction_profile, fraction_values
    rng = np.random.default_rng(4)
    shape = 0.5 + 0.4 * 0.6 ** np.arange(15)                 # falling, as the data's ratios
    ratios = rng.uniform(0, 1, size=(4000, 1)) * shape[None, :]
    first, rate, top = fraction_profile(ratios, 0.9)
    f = fraction_values((first, rate, top), 15)
    q = np.quantile(ratios, 0.9, axis=0)
    assert np.all(f >= q - 2e-3) and f[0] == pytest.approx(q[0], rel=0.01) and f[-1] == pytest.approx(q[-1], rel=0.01)
    assert 0 < rate < 1 and np.max(f - q) < 0.05              # close above, not a constant at the top
    # rising ratios: the constant largest quantile
    first, rate, top = fraction_profile(ratios[:, ::-1], 0.9)
    assert rate == 0.0 and first == top == pytest.approx(q.max(), rel=0.01)


def test_clopper_pearson_upper_bound():
    from premonitor.models.calibration import clopper_pearson_upper
    # no exceedance in n windows: the closed form 1 - (1 - confidence)^(1 / n)
    assert clopper_pearson_upper(0, 100) == pytest.approx(1 - 0.025 ** (1 / 100), rel=1e-9)
    assert clopper_pearson_upper(5, 5) == 1.0 and clopper_pearson_upper(0, 0) == 1.0
    # above the rate, below Wilson's upper bound plus a little, increasing in the count
    assert 0.05 < clopper_pearson_upper(5, 100) < wilson_bounds(5, 100)[1] + 0.01
    assert clopper_pearson_upper(6, 100) > clopper_pearson_upper(5, 100)


def _class_flight(seed: int, seconds: float = 500.0):
    """Long calm straight legs (rare roll-ins) and short turns that always roll out within 6 s."""
    rng = np.random.default_rng(seed)
    fine, speed = 0.01, 18.0
    n = int(seconds / fine)
    target = np.zeros(n)
    i = 0
    while i < n:
        i += int(rng.uniform(25, 40) / fine)
        turn = int(rng.uniform(3, 6) / fine)
        target[i:i + turn] = rng.choice([-1, 1]) * rng.uniform(25, 35)
        i += turn
    bank = np.zeros(n)
    for k in range(1, n):
        bank[k] = bank[k - 1] + np.clip(target[k] - bank[k - 1], -40 * fine, 40 * fine)
    # the ground speed wanders by about 1 m/s (wind, throttle): a speed band that is not degenerate
    speed = speed + np.sin(2 * np.pi * np.arange(n) * fine / rng.uniform(15, 25) + rng.uniform(0, 6.3))
    omega = GRAVITY * np.tan(np.radians(bank)) / speed
    psi = np.cumsum(omega) * fine
    vx, vy = speed * np.cos(psi), speed * np.sin(psi)
    sel = slice(0, n, 20)
    t = np.arange(n)[sel] * fine
    track = Track(t, (np.cumsum(vx) * fine)[sel], (np.cumsum(vy) * fine)[sel], vx[sel], vy[sel], name=f"c{seed}")
    return flight_steps(resample(track, 0.4), 0.4)


def test_mode_aware_probabilities_per_class_hold_on_new_flights():
    """Per-class manoeuvre probabilities: calm straight legs get a small one, short turns a large one, each
    an upper bound of its class's exceedance on flights the fit did not see (the marginal q is not)."""
    from premonitor.models.calibration import class_counts
    grid = np.linspace(-0.6, 0.6, 21)
    train = [_class_flight(s) for s in range(50, 56)]
    test = [_class_flight(s) for s in range(60, 66)]
    limits = FixedWingParameters(velocity_disturbance=0.0)
    result = fit(train, grid, 15, 0.9, limits, mode_aware=True)
    p = result.parameters
    assert p.mode_aware and not fit(train, grid, 15, 0.9, limits).parameters.mode_aware
    q_s, q_t = p.manoeuvre_probability_straight, p.manoeuvre_probability_turning
    # the split is informative: straight windows leave the steady mode far less often than turning ones
    assert q_s < p.manoeuvre_probability < q_t and q_t > 3 * q_s
    # fitting windows' counts: the bounds lie above the rates
    for (n_class, left), q in zip((result.class_counts["straight"], result.class_counts["turning"]), (q_s, q_t)):
        assert n_class > 100 and left / n_class < q
    cov = held_out_coverage(test, p, grid, 15)
    (n_s, left_s), (n_t, left_t) = cov["class_counts"]["straight"], cov["class_counts"]["turning"]
    assert n_s > 500 and n_t > 100
    assert left_s / n_s <= q_s and left_t / n_t <= q_t
    # the one probability for every grid point does not hold for the turning class
    assert left_t / n_t > p.manoeuvre_probability
    assert class_counts(np.array([True, False, False]), np.array([True, True, False])) == \
        {"straight": (1, 1), "turning": (2, 1)}


def test_calibrate_cli_mode_aware(tmp_path, capsys):
    from premonitor.cli.main import main
    from premonitor.io.track import write_track
    from premonitor.table.spec import TableSpec
    paths = []
    for seed in range(3):
        track, _ = synthetic_flight(40 + seed, seconds=300, sigma_p=0.05, sigma_v=0.02, dt=0.2)
        write_track(track, tmp_path / f"flight{seed}.csv")
        paths.append(str(tmp_path / f"flight{seed}.csv"))
    out, plain = tmp_path / "spec.toml", tmp_path / "plain.toml"
    assert main(["calibrate", "--data", *paths, "--out", str(out), "--coverage", "0.9", "--folds", "3",
                 "--mode-aware"]) == 0
    text = capsys.readouterr().out
    assert "mode-aware manoeuvre probabilities" in text and "held-out windows, 3 folds" in text
    assert main(["calibrate", "--data", *paths, "--out", str(plain), "--coverage", "0.9", "--folds", "3"]) == 0
    p, base = TableSpec.from_toml(out).forward_parameters(), TableSpec.from_toml(plain).forward_parameters()
    assert p.mode_aware and not base.mode_aware
    assert "manoeuvre_probability_straight" not in TableSpec.from_toml(plain).to_json()
    # the same bands; only the manoeuvre weights differ
    assert p.turn_rate_band == base.turn_rate_band and p.manoeuvre_probability == base.manoeuvre_probability
    assert 0 < p.manoeuvre_probability_straight < 1 and 0 < p.manoeuvre_probability_turning < 1


def test_fit_and_check_agree_on_a_constant_speed_flight():
    """A flight at an exactly constant speed: the fitted speed band is floored (not ~1e-19 m/s), so the
    windows the fit counts as steady are the ones the fitted parameters' steady mode holds."""
    from premonitor.models.calibration import MIN_SPEED_BAND
    grid = np.linspace(-0.6, 0.6, 21)
    flights = [flight_steps(resample(synthetic_flight(s, seconds=400)[0], 0.4), 0.4) for s in (70, 71, 72)]
    result = fit(flights, grid, 15, 0.9, FixedWingParameters(velocity_disturbance=0.0))
    assert result.parameters.speed_band >= MIN_SPEED_BAND
    again = held_out_coverage(flights, result.parameters, grid, 15)
    assert again["band_coverage"] == pytest.approx(1.0 - result.band_exceedance, abs=2e-3)


def test_calibrate_cli_turn_rate_grid_is_fitted_and_written_only_when_given(tmp_path, capsys):
    """``--turn-rates COUNT``: the spec's grid has COUNT points and the bands are fitted from the nearest point of
    that grid (a finer grid leaves a smaller first-step deviation); without it the spec is the default one."""
    from premonitor.cli.main import main
    from premonitor.io.track import write_track
    from premonitor.table.spec import TableSpec
    paths = []
    for seed in range(3):
        track, _ = synthetic_flight(60 + seed, seconds=300, sigma_p=0.05, sigma_v=0.02, dt=0.2)
        write_track(track, tmp_path / f"flight{seed}.csv")
        paths.append(str(tmp_path / f"flight{seed}.csv"))
    common = ["calibrate", "--data", *paths, "--coverage", "0.5", "--folds", "3"]
    assert main([*common, "--out", str(tmp_path / "plain.toml")]) == 0
    assert main([*common, "--out", str(tmp_path / "g21.toml"), "--turn-rates", "21"]) == 0
    assert main([*common, "--out", str(tmp_path / "g81.toml"), "--turn-rates", "81"]) == 0
    capsys.readouterr()
    plain, g21, g81 = (TableSpec.from_toml(tmp_path / f) for f in ("plain.toml", "g21.toml", "g81.toml"))
    assert plain.inputs == TableSpec.inputs and g21 == plain            # the default grid: the same spec
    assert g81.inputs == (("turn_rate", -0.6, 0.6, 81),) and len(g81.input_grid().points) == 81
    # the first step's deviation from the nearest grid point is at most half the spacing plus the turn change:
    # on a grid 4 times finer the fitted first-step band is smaller
    assert g81.forward_parameters().band_first_step < plain.forward_parameters().band_first_step
    assert main([*common, "--out", str(tmp_path / "even.toml"), "--turn-rates", "40"]) == 2

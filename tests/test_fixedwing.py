"""Fixed-wing forward model: bank and roll limits, containment, noise-aware lookup, mode weighting."""

from __future__ import annotations

import math

import numpy as np
import pytest

from premonitor.geometry.obstacles import ObstacleSet, box
from premonitor.models.fixedwing import GRAVITY, FixedWingForwardModel, FixedWingParameters
from premonitor.reachability import compute_reach_sets
from premonitor.reachability.zonotope import points_in_polygons
from premonitor.table import TablePredictor
from premonitor.table.noise import grow_obstacles
from premonitor.table.spec import TableSpec

H = 0.4


def test_bank_and_roll_limits_bound_the_turn_rate_interval():
    p = FixedWingParameters(bank_limit=50.0, roll_rate=70.0, turn_rate_band=0.3, velocity_disturbance=0.0)
    steady = FixedWingForwardModel(p, h=H, steady=True)
    free = FixedWingForwardModel(p, h=H, steady=False)
    v = 18.0
    limit = GRAVITY * math.tan(math.radians(50)) / v
    ramp = GRAVITY * (math.tan(math.radians(50)) - math.tan(math.radians(50 - 28))) / v   # 70 deg/s x 0.4 s
    assert p.max_turn_rate(v) == pytest.approx(limit)
    assert p.max_turn_rate_change(v, H) == pytest.approx(ramp)
    lo, hi = free.turn_rate_interval(0, v, 0.0)               # one step: the roll rate
    assert (lo, hi) == (pytest.approx(-ramp), pytest.approx(ramp))
    lo, hi = free.turn_rate_interval(9, v, 0.0)               # ten steps: the bank limit
    assert (lo, hi) == (pytest.approx(-limit), pytest.approx(limit))
    lo, hi = steady.turn_rate_interval(9, v, 0.2)             # the band
    assert (lo, hi) == (pytest.approx(-0.1), pytest.approx(min(0.5, limit)))
    lo, hi = free.turn_rate_interval(0, v, 0.6)               # near the limit: capped above
    assert hi == pytest.approx(limit) and lo == pytest.approx(0.6 - ramp)
    lo, hi = free.turn_rate_interval(3, v, 1.0)               # beyond the limit: may hold or come back
    assert hi == pytest.approx(1.0) and lo < limit
    # a larger bank limit or roll rate widens, a higher speed narrows
    assert FixedWingParameters(bank_limit=60).max_turn_rate(v) > limit
    assert FixedWingParameters(roll_rate=90).max_turn_rate_change(v, H) > ramp
    assert p.max_turn_rate(25.0) < limit


def _simulate(forward: FixedWingForwardModel, v0, lateral, omega0, steps, rng, n):
    """Trajectories (n, steps, 2) with turn-rate sequences at and inside the per-step limits."""
    p = forward.parameters
    x = np.zeros(n); y = np.zeros(n)
    vx = np.full(n, v0, dtype=float); vy = np.full(n, lateral, dtype=float)
    omega = np.full(n, omega0, dtype=float)
    out = np.empty((n, steps, 2))
    pattern = rng.integers(0, 3, size=n)   # 0: random, 1: bang to the top, 2: bang to the bottom
    for k in range(steps):
        lo, hi = forward.turn_rate_interval(k, np.full(n, v0 - 0.05), np.full(n, omega0))
        u = rng.uniform(size=n)
        u = np.where(pattern == 1, 1.0, np.where(pattern == 2, 0.0, u))
        rate = lo + u * (hi - lo)
        # the moving velocity: the carried velocity with its speed changed by at most a_n (at a bound half the time)
        sign = rng.choice([-1.0, 1.0], n)
        mag = sign * forward.speed_deviation(k + 1) * np.where(rng.uniform(size=n) < 0.5, 0.999, rng.uniform(size=n))
        speed = np.hypot(vx, vy)
        ex, ey = vx * (1 + mag / speed), vy * (1 + mag / speed)
        moved = forward.model.step_components((x, ex, y, ey), (rate,), H)
        turned = forward.model.step_components((x, vx, y, vy), (rate,), H)
        w = rng.uniform(-1, 1, size=(2, n)) * p.velocity_disturbance
        x, vx, y, vy = moved[0], turned[1] + w[0], moved[2], turned[3] + w[1]
        out[:, k, 0], out[:, k, 1] = x, y
    return out


@pytest.mark.parametrize("steady", [True, False])
def test_reach_sets_contain_limit_manoeuvres(steady):
    p = FixedWingParameters(turn_rate_band=0.25, velocity_error=0.5, velocity_disturbance=0.1, speed_band=2.0,
                            speed_band_first_step=0.5, speed_band_rate=0.8, manoeuvre_speed_scale=1.5)
    fm = FixedWingForwardModel(p, h=H, steady=steady)
    assert fm.speed_deviation(15) == pytest.approx(p.speed_deviation(15) * (1.0 if steady else 1.5))
    rng = np.random.default_rng(3)
    omegas = np.array([-0.5, 0.0, 0.3])
    sets = compute_reach_sets(fm, np.full(3, 15.0), np.full(3, 15.1), omegas, steps=15, h=H)
    for b, omega0 in enumerate(omegas):
        # true initial speed and lateral velocity anywhere in the box (velocity error 0.5 included)
        for v0, lat in ((15.0 - 0.5 + 0.05, 0.0), (15.1 + 0.5, 0.0), (15.05, 0.5), (15.05, -0.5)):
            traj = _simulate(fm, v0, lat, omega0, 15, rng, 300)
            for k in range(15):
                inside = points_in_polygons(sets.vertices[b, k], traj[:, k])
                assert inside.all(), (steady, omega0, v0, lat, k)


def test_steady_sets_smaller_than_manoeuvre_sets():
    p = FixedWingParameters(turn_rate_band=0.1)
    a = compute_reach_sets(FixedWingForwardModel(p, h=H, steady=True), [15.0], [15.1], [0.0], steps=15, h=H)
    b = compute_reach_sets(FixedWingForwardModel(p, h=H, steady=False), [15.0], [15.1], [0.0], steps=15, h=H)
    wa = a.hull_high[0, -1] - a.hull_low[0, -1]
    wb = b.hull_high[0, -1] - b.hull_low[0, -1]
    assert wa[2] < 0.6 * wb[2]          # lateral (y) spread at 6 s


def test_grow_obstacles_is_the_minkowski_sum_with_a_square():
    obs = ObstacleSet((box(10, 15, -2, 3), box(-30, -20, 40, 44)))
    grown = grow_obstacles(np.ascontiguousarray(obs.vertices), 0.0, 0.0, 2.0, 0.0)
    for o, (x0, x1, y0, y1) in enumerate(((10, 15, -2, 3), (-30, -20, 40, 44))):
        v = grown[o]
        assert v[:, 0].min() == pytest.approx(x0 - 2) and v[:, 0].max() == pytest.approx(x1 + 2)
        assert v[:, 1].min() == pytest.approx(y0 - 2) and v[:, 1].max() == pytest.approx(y1 + 2)
        assert v[:, 0].min() <= x0 - 2 and v[:, 1].max() >= y1 + 2                  # outward
        area = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
        assert area == pytest.approx((x1 - x0 + 4) * (y1 - y0 + 4))                  # CCW, nothing more
    # rotation part: a far obstacle grows by 2 rho sin(delta / 2)
    rot = grow_obstacles(np.ascontiguousarray(obs.vertices), 0.0, 0.0, 0.0, math.sin(0.05))
    rho = math.hypot(15, 3)
    assert rot[0][:, 0].max() == pytest.approx(15 + 2 * rho * math.sin(0.05), rel=1e-9)


def _noisy_oracle(table, sigma_p, sigma_v, seed, trials=60):
    """Simulate a true flight, measure it with errors on the k-sigma boundary, check the bound covers."""
    pred = TablePredictor(table)
    fm = table.spec.forward_model()
    grid = table.grid_points
    rng = np.random.default_rng(seed)
    k = pred.noise_k
    misses = 0
    for _ in range(trials):
        j = int(rng.integers(len(grid)))
        omega0 = float(grid[j, 0])
        v_true = float(rng.uniform(13.5, 16.5))
        traj = _simulate(fm, v_true, 0.0, omega0, 15, rng, 1)[0]
        psi = float(rng.uniform(-math.pi, math.pi))
        c, s = math.cos(psi), math.sin(psi)
        p_true = rng.uniform(-500, 500, size=2)
        world = p_true + traj @ np.array([[c, s], [-s, c]])
        # measurement errors on the boundary of the k-sigma discs
        a, b = rng.uniform(0, 2 * math.pi, size=2)
        p_meas = p_true + k * sigma_p * np.array([math.cos(a), math.sin(a)]) * 0.999
        v_meas = v_true * np.array([c, s]) + k * sigma_v * np.array([math.cos(b), math.sin(b)]) * 0.999
        state = np.array([p_meas[0], v_meas[0], p_meas[1], v_meas[1]])
        weights = np.zeros(len(grid)); weights[j] = 1.0
        obstacles = ObstacleSet(tuple(box(x - 0.01, x + 0.01, y - 0.01, y + 0.01, f"o{n}")
                                      for n, (x, y) in enumerate(world[[4, 9, 14]])))
        result = pred.predict(state, grid, weights, obstacles, (5, 10, 15), measurement_sigma=(sigma_p, sigma_v))
        assert result.status.value in ("ok", "online_fallback")
        # the steady piece is weighted 1 - q; any trajectory inside the steady model must get it
        misses += int(np.any(np.diag(result.at_horizon) < (1 - pred.manoeuvre_probability) - 1e-12))
    return misses


@pytest.mark.parametrize("sigma_p, sigma_v", [(0.3, 0.1), (5.0, 0.15), (20.0, 1.0)])
def test_noise_aware_bound_holds_for_errors_within_k_sigma(small_fixed_wing_table, sigma_p, sigma_v):
    # 0.3 m / 0.1 m/s: inside the table's velocity error; 5 m: obstacles grown; 20 m / 1 m/s: the 3-sigma speed
    # interval leaves the 12-18 m/s table in most trials (51 of 60 computed online over the interval, status
    # online_fallback; the other 9 join speed cells), with the rotation bound in both
    assert _noisy_oracle(small_fixed_wing_table, sigma_p, sigma_v, seed=int(sigma_p * 10)) == 0


def test_without_noise_handling_errors_escape(small_fixed_wing_table):
    """The oracle can fail: the same errors with noise handling off miss the true position."""
    table = small_fixed_wing_table
    pred = TablePredictor(table, noise_k=3.0)
    off = TablePredictor(table, noise_k=1e-9)
    grid = table.grid_points
    weights = np.zeros(len(grid)); weights[2] = 1.0
    state = np.array([0.0, 15.0, 0.0, 0.0])
    # true position 15 m north of the measured one (sigma 5 m, 3 sigma): straight flight at 15 m/s, 2 s
    obstacles = ObstacleSet((box(30 - 0.5, 30 + 0.5, 15 - 0.5, 15 + 0.5),))
    a = pred.predict(state, grid, weights, obstacles, (5,), measurement_sigma=(5.0, 0.1)).at_horizon[0, 0]
    b = off.predict(state, grid, weights, obstacles, (5,), measurement_sigma=(5.0, 0.1)).at_horizon[0, 0]
    assert a >= 1 - pred.manoeuvre_probability and b < 1 - pred.manoeuvre_probability


def test_mode_weighting(small_fixed_wing_table):
    table = small_fixed_wing_table
    q = 0.1
    pred = TablePredictor(table, sigma_position=0.01, sigma_velocity=0.01)
    grid = table.grid_points
    weights = np.zeros(len(grid)); weights[2] = 1.0      # straight flight
    state = np.array([0.0, 15.0, 0.0, 0.0])
    ahead = ObstacleSet((box(89, 91, -1, 1),))           # on the straight path at 6 s: both pieces
    aside = ObstacleSet((box(-40, -38, -1, 1),))         # behind: only a U-turn reaches it, the manoeuvre piece
    far = ObstacleSet((box(400, 402, 0, 2),))
    r = pred.predict(state, grid, weights, ahead, (15,)).at_horizon[0, 0]
    assert r == pytest.approx(1.0)
    r = pred.predict(state, grid, weights, aside, (15,)).at_horizon[0, 0]
    assert r == pytest.approx(q)
    assert pred.predict(state, grid, weights, far, (15,)).at_horizon[0, 0] == 0.0
    # within the horizon: the manoeuvre piece only, at any step up to 6 s
    w = pred.predict(state, grid, weights, aside, (15,)).within_horizon[0, 0]
    assert w == pytest.approx(q)
    # the same table read without mode weighting (pieces joined): the full weight
    joined = TablePredictor(table, manoeuvre_probability=0.0, sigma_position=0.01, sigma_velocity=0.01)
    assert joined.predict(state, grid, weights, aside, (15,)).at_horizon[0, 0] == pytest.approx(1.0)


def test_heading_unknown_when_velocity_error_exceeds_speed(small_fixed_wing_table):
    pred = TablePredictor(small_fixed_wing_table)
    grid = small_fixed_wing_table.grid_points
    res = pred.predict(np.array([0.0, 2.0, 0.0, 0.0]), grid, np.full(len(grid), 1 / len(grid)),
                       ObstacleSet((box(5, 6, 5, 6),)), (5,), measurement_sigma=(1.0, 1.0))
    assert res.status.value == "unknown" and "heading unknown" in res.detail


def test_paper_table_unchanged_by_default():
    from premonitor.table.spec import preset
    assert preset("paper-ct").noise_k == 0.0 and "noise_k" not in preset("paper-ct").to_json()
    assert "forward_kind" not in preset("paper-ct").to_json()


def test_position_support_bounds_simulated_positions():
    from premonitor.reachability.support import directions
    p = FixedWingParameters(turn_rate_band=0.4, band_first_step=0.1, band_rate=0.7, speed_band=2.0,
                            speed_band_first_step=0.3, speed_band_rate=0.8, velocity_disturbance=0.05,
                            velocity_error=0.4, manoeuvre_speed_scale=1.4)
    rng = np.random.default_rng(5)
    d = directions(24)
    for steady in (True, False):
        fm = FixedWingForwardModel(p, h=H, steady=steady)
        low, high = fm.initial_box(14.0, 14.5)
        for omega0 in (-0.3, 0.0, 0.5):
            caps = [fm.position_support(k, low[None], high[None], np.array([[omega0]]), d)[0] for k in range(15)]
            radius = [fm.position_radius(k, low[None], high[None])[0] for k in range(15)]
            for v0, lat in ((14.0 - 0.4 + 0.01, 0.0), (14.5 + 0.4, 0.0), (14.2, 0.39), (14.2, -0.39)):
                traj = _simulate(fm, v0, lat, omega0, 15, rng, 200)
                for k in range(15):
                    assert np.all(traj[:, k] @ d.T <= caps[k][None, :] + 1e-9), (steady, omega0, k)
            assert caps[9].max() < radius[9]                # tighter than the disc somewhere


def test_spec_validation_for_fixed_wing():
    from premonitor.io.errors import InputError
    with pytest.raises(ValueError, match="needs model 'ct'"):
        TableSpec(model="dubins", forward_kind="fixed-wing", inputs=(("u_v", -0.5, 0.5, 2), ("u_psi", -0.5, 0.5, 2)))
    with pytest.raises(ValueError, match="noise_k"):
        TableSpec(noise_k=-1.0)
    with pytest.raises(ValueError, match="split = 1"):
        TableSpec(forward_kind="fixed-wing", split=2, forward=(("manoeuvre_probability", 0.1),))
    with pytest.raises(InputError, match="band_rate"):
        TableSpec.from_dict({"forward_kind": "fixed-wing", "forward": {"band_rate": 1.5}})
    with pytest.raises(ValueError, match="bank_limit"):
        FixedWingParameters(bank_limit=95.0)


def test_factory_uses_innovation_noise_for_noise_aware_tables(small_fixed_wing_table):
    from premonitor.estimation.noise import InnovationGridFilter
    from premonitor.monitor.factory import MonitorSettings, build_monitor
    obstacles = ObstacleSet((box(0, 1, 0, 1),))
    noisy = build_monitor(obstacles, MonitorSettings(), predictor=TablePredictor(small_fixed_wing_table))
    assert isinstance(noisy.filter, InnovationGridFilter)
    plain = build_monitor(obstacles, MonitorSettings(), predictor=TablePredictor(small_fixed_wing_table, noise_k=0.0))
    assert not isinstance(plain.filter, InnovationGridFilter)
    # the monitor hands each measurement's sigmas to the predictor: a larger position sigma raises the bound
    probs = []
    for sigma in (0.05, 6.0):
        mon = build_monitor(ObstacleSet((box(53, 55, 14, 16),)), MonitorSettings(horizons=(2.0,)),
                            predictor=TablePredictor(small_fixed_wing_table))
        for t in range(6):
            tick = mon.update(0.4 * t, 15.0 * 0.4 * t - 6.0, 0.0, 15.0, 0.0, sigma_position=sigma,
                              sigma_velocity=0.05)
        probs.append(float(tick.probability[0, 0]))
    assert probs[0] < 0.5 < probs[1]


# ---------------------------------------------------------------- heading and distance bands (steady mode)
BANDED = FixedWingParameters(turn_rate_band=0.5, band_first_step=0.15, band_rate=0.7, speed_band=3.0,
                             speed_band_first_step=0.6, speed_band_rate=0.8, velocity_disturbance=0.0,
                             velocity_error=0.4, heading_band_fraction=0.5, heading_band_first_fraction=0.8,
                             heading_band_rate=0.7, heading_band_in_fraction=0.25, heading_band_in_first_fraction=0.6,
                             heading_band_in_rate=0.5, distance_band_fraction=0.5, distance_band_first_fraction=0.9,
                             distance_band_rate=0.6)


def _simulate_banded(forward: FixedWingForwardModel, speed_low, v0, lateral, omega0, steps, rng, n):
    """Trajectories (n, steps, 2) inside the per-step intervals, the heading band and the distance band.

    Turn rates and speed changes are drawn at the per-step bounds or inside them and then clipped so
    that the summed turn and the summed distance stay in their bands: the extremes reach both bands.
    """
    p = forward.parameters
    x = np.zeros(n); y = np.zeros(n)
    vx = np.full(n, v0, dtype=float); vy = np.full(n, lateral, dtype=float)
    c0 = math.hypot(v0, lateral)
    psi = np.zeros(n)
    flown = np.zeros(n)                      # h sum (s_m - |c_0|)
    out = np.empty((n, steps, 2))
    turn_pattern = rng.integers(0, 4, size=n)      # random, top, bottom, top then bottom
    speed_pattern = rng.integers(0, 3, size=n)
    for k in range(steps):
        m = k + 1
        lo, hi = forward.turn_rate_interval(k, np.full(n, speed_low), np.full(n, omega0))
        u = rng.uniform(size=n)
        u = np.where(turn_pattern == 1, 1.0, np.where(turn_pattern == 2, 0.0, u))
        u = np.where(turn_pattern == 3, float(k < steps // 2), u)
        rate = lo + u * (hi - lo)
        if forward.steady:
            dev_lo, dev_hi = p.heading_interval(m, H, np.full(n, omega0))
        else:
            dev_lo, dev_hi = np.full(n, -np.inf), np.full(n, np.inf)
        rate = np.clip(rate, np.maximum(lo, (m * H * omega0 + dev_lo - psi) / H),
                       np.minimum(hi, (m * H * omega0 + dev_hi - psi) / H))
        a_m = forward.speed_deviation(m)
        e = rng.uniform(-1, 1, size=n) * a_m
        e = np.where(speed_pattern == 1, a_m, np.where(speed_pattern == 2, -a_m, e))
        E = forward.distance_deviation(m)
        e = np.clip(e, (-E - flown) / H, (E - flown) / H)
        along = e / c0
        ex, ey = vx * (1 + along), vy * (1 + along)
        moved = forward.model.step_components((x, ex, y, ey), (rate,), H)
        turned = forward.model.step_components((x, vx, y, vy), (rate,), H)
        x, vx, y, vy = moved[0], turned[1], moved[2], turned[3]
        psi = psi + rate * H
        flown = flown + H * e
        out[:, k, 0], out[:, k, 1] = x, y
    dev_lo, dev_hi = p.heading_interval(steps, H, np.full(n, omega0)) if forward.steady else (-np.inf, np.inf)
    assert np.all((psi - steps * H * omega0 >= dev_lo - 1e-9) & (psi - steps * H * omega0 <= dev_hi + 1e-9))
    return out


def test_banded_support_holds_and_is_reached():
    """Caps hold every trajectory in the bands, and the bands bite: shrunk caps are violated."""
    from dataclasses import replace

    from premonitor.reachability.support import directions
    d = directions(32)
    fm = FixedWingForwardModel(BANDED, h=H, steady=True)
    unbanded = FixedWingForwardModel(replace(BANDED, heading_band_fraction=0.0, distance_band_fraction=0.0), h=H)
    shrunk_h = FixedWingForwardModel(replace(BANDED, heading_band_fraction=0.4, heading_band_first_fraction=0.65), h=H)
    shrunk_in = FixedWingForwardModel(replace(BANDED, heading_band_in_fraction=0.2,
                                              heading_band_in_first_fraction=0.48), h=H)
    shrunk_d = FixedWingForwardModel(replace(BANDED, distance_band_fraction=0.4, distance_band_first_fraction=0.72), h=H)
    rng = np.random.default_rng(11)
    low, high = fm.initial_box(16.0, 16.1)
    escaped_h = escaped_d = escaped_in = 0
    for omega0 in (-0.3, 0.0, 0.2):
        u0 = np.array([[omega0]])
        caps = [fm.position_support(k, low[None], high[None], u0, d)[0] for k in range(15)]
        loose = [unbanded.position_support(k, low[None], high[None], u0, d)[0] for k in range(15)]
        small_h = [shrunk_h.position_support(k, low[None], high[None], u0, d)[0] for k in range(15)]
        small_d = [shrunk_d.position_support(k, low[None], high[None], u0, d)[0] for k in range(15)]
        small_in = [shrunk_in.position_support(k, low[None], high[None], u0, d)[0] for k in range(15)]
        for v0, lat in ((low[1] + 1e-6, 0.0), (high[1], 0.0), (16.05, 0.39), (16.05, -0.39)):
            traj = _simulate_banded(fm, low[1], v0, lat, omega0, 15, rng, 400)
            for k in range(15):
                proj = traj[:, k] @ d.T
                assert np.all(proj <= caps[k][None, :] + 1e-9), (omega0, v0, lat, k)
                escaped_h += int(np.any(proj > small_h[k][None, :] + 1e-9))
                escaped_d += int(np.any(proj > small_d[k][None, :] + 1e-9))
                escaped_in += int(omega0 != 0 and np.any(proj > small_in[k][None, :] + 1e-9))
        assert caps[14].sum() < 0.9 * loose[14].sum()           # the bands tighten the 6 s set
    assert escaped_h > 0 and escaped_d > 0 and escaped_in > 0


def test_banded_reach_sets_contain_simulated_trajectories():
    fm = FixedWingForwardModel(BANDED, h=H, steady=True)
    rng = np.random.default_rng(12)
    omegas = np.array([-0.4, 0.0, 0.25])
    sets = compute_reach_sets(fm, np.full(3, 15.0), np.full(3, 15.1), omegas, steps=15, h=H)
    low, _ = fm.initial_box(15.0, 15.1)
    for b, omega0 in enumerate(omegas):
        for v0, lat in ((low[1] + 1e-6, 0.0), (15.1 + 0.4, 0.0), (15.05, 0.39), (15.05, -0.39)):
            traj = _simulate_banded(fm, low[1], v0, lat, omega0, 15, rng, 300)
            for k in range(15):
                assert points_in_polygons(sets.vertices[b, k], traj[:, k]).all(), (omega0, v0, lat, k)


def test_bands_only_in_the_steady_mode():
    from premonitor.reachability.support import directions
    d = directions(16)
    free = FixedWingForwardModel(BANDED, h=H, steady=False)
    from dataclasses import replace
    plain = FixedWingForwardModel(replace(BANDED, heading_band_fraction=0.0, distance_band_fraction=0.0), h=H,
                                  steady=False)
    low, high = free.initial_box(15.0, 15.1)
    u0 = np.array([[0.1]])
    for k in (4, 9, 14):
        assert np.array_equal(free.position_support(k, low[None], high[None], u0, d),
                              plain.position_support(k, low[None], high[None], u0, d))
    assert BANDED.heading_deviation(1, H) == pytest.approx(0.8 * H * 0.15)
    assert BANDED.heading_deviation(1, H, inner=True) == pytest.approx(0.6 * H * 0.15)
    # the inner side is towards the turn: positive for a left turn, negative for a right turn, both ways near 0
    lo, hi = BANDED.heading_interval(5, H, np.array([0.3, -0.3, 0.05]))
    outer, inner = BANDED.heading_deviation(5, H), BANDED.heading_deviation(5, H, inner=True)
    assert inner < outer
    assert np.allclose(lo, [-outer, -inner, -outer]) and np.allclose(hi, [inner, outer, outer])
    assert FixedWingParameters().heading_deviation(3, H) == math.inf
    assert FixedWingParameters().distance_deviation(3, H) == math.inf


def test_manoeuvre_speed_and_distance_bands_hold_and_bite():
    """The manoeuvre mode's wider speed band and its distance band: simulated trajectories at their
    edges stay inside the reach sets and the caps, and escape caps with the distance band shrunk."""
    from dataclasses import replace

    from premonitor.reachability.support import directions
    p = replace(BANDED, manoeuvre_speed_scale=1.5, manoeuvre_distance_scale=0.7)
    fm = FixedWingForwardModel(p, h=H, steady=False)
    assert fm.speed_deviation(3) == pytest.approx(1.5 * p.speed_deviation(3))
    assert fm.distance_deviation(3) == pytest.approx(0.7 * 1.5 * p.distance_deviation(3, H))
    assert FixedWingForwardModel(BANDED, h=H, steady=False).distance_deviation(3) == math.inf
    shrunk = FixedWingForwardModel(replace(p, manoeuvre_distance_scale=0.55), h=H, steady=False)
    d = directions(32)
    rng = np.random.default_rng(21)
    omegas = np.array([-0.3, 0.0, 0.2])
    sets = compute_reach_sets(fm, np.full(3, 16.0), np.full(3, 16.1), omegas, steps=15, h=H)
    low, high = fm.initial_box(16.0, 16.1)
    escaped = 0
    for b, omega0 in enumerate(omegas):
        u0 = np.array([[omega0]])
        caps = [fm.position_support(k, low[None], high[None], u0, d)[0] for k in range(15)]
        small = [shrunk.position_support(k, low[None], high[None], u0, d)[0] for k in range(15)]
        for v0, lat in ((low[1] + 1e-6, 0.0), (high[1], 0.0), (16.05, 0.39)):
            traj = _simulate_banded(fm, low[1], v0, lat, omega0, 15, rng, 300)
            for k in range(15):
                proj = traj[:, k] @ d.T
                assert np.all(proj <= caps[k][None, :] + 1e-9), (omega0, v0, k)
                assert points_in_polygons(sets.vertices[b, k], traj[:, k]).all(), (omega0, v0, k)
                escaped += int(np.any(proj > small[k][None, :] + 1e-9))
    assert escaped > 0


def test_mode_aware_manoeuvre_probabilities_per_grid_point():
    p = FixedWingParameters(manoeuvre_probability=0.1, turning_threshold=0.1)
    omega = np.array([-0.2, -0.1, -0.05, 0.0, 0.09, 0.1, 0.4])
    assert not p.mode_aware and np.all(p.manoeuvre_probabilities(omega) == 0.1)
    m = FixedWingParameters(manoeuvre_probability=0.1, manoeuvre_probability_straight=0.02,
                            manoeuvre_probability_turning=0.3, turning_threshold=0.1)
    assert m.mode_aware
    np.testing.assert_array_equal(m.manoeuvre_probabilities(omega), [0.3, 0.3, 0.02, 0.02, 0.02, 0.3, 0.3])
    # no manoeuvre piece: no weight, whatever the classes say
    off = FixedWingParameters(manoeuvre_probability_straight=0.02, manoeuvre_probability_turning=0.3)
    assert np.all(off.manoeuvre_probabilities(omega) == 0.0)
    with pytest.raises(ValueError, match="manoeuvre_probability_turning"):
        FixedWingParameters(manoeuvre_probability_turning=1.5)
    # older specs (no class probabilities) keep their JSON; a mode-aware one round-trips through TOML
    from premonitor.table.spec import spec_to_toml
    plain = TableSpec(forward_kind="fixed-wing", forward=(("manoeuvre_probability", 0.1),))
    assert "manoeuvre_probability_straight" not in plain.to_json()
    spec = TableSpec(forward_kind="fixed-wing", forward=(("manoeuvre_probability", 0.1),
                                                         ("manoeuvre_probability_straight", 0.02),
                                                         ("manoeuvre_probability_turning", 0.3)))
    assert TableSpec.from_dict(__import__("json").loads(spec.to_json())) == spec
    assert TableSpec.from_dict(__import__("tomllib").loads(spec_to_toml(spec))) == spec


def test_mode_aware_weighting_is_per_grid_point_class(small_fixed_wing_table):
    """The bound weights each grid point's manoeuvre piece by its class's probability:
    sum_k w_k [(1 - q_k) S_k + q_k M_k], S_k and M_k read off two uniform-q predictors."""
    import dataclasses
    table = small_fixed_wing_table
    forward = dict(table.spec.forward) | {"manoeuvre_probability_straight": 0.02, "manoeuvre_probability_turning": 0.4}
    aware = dataclasses.replace(table, spec=dataclasses.replace(table.spec, forward=tuple(sorted(forward.items()))))
    pred = TablePredictor(aware, sigma_position=0.01, sigma_velocity=0.01)
    grid = table.grid_points                                  # -0.4, -0.2, 0, 0.2, 0.4 rad/s
    np.testing.assert_allclose(pred._q, [0.4, 0.4, 0.02, 0.4, 0.4])
    state = np.array([0.0, 15.0, 0.0, 0.0])
    obstacles = ObstacleSet((box(-40, -38, -1, 1), box(30, 34, 20, 24), box(60, 64, -30, -26), box(89, 91, -1, 1)))
    steps = (5, 10, 15)
    w = np.array([0.05, 0.15, 0.5, 0.25, 0.05])
    a, b = 0.25, 0.75
    q = np.array([0.4, 0.4, 0.02, 0.4, 0.4])
    expected_at = np.zeros((3, 4))
    expected_within = np.zeros((3, 4))
    for j in range(len(grid)):
        one = np.zeros(len(grid)); one[j] = 1.0
        ra = TablePredictor(table, manoeuvre_probability=a, sigma_position=0.01, sigma_velocity=0.01)
        rb = TablePredictor(table, manoeuvre_probability=b, sigma_position=0.01, sigma_velocity=0.01)
        pa, pb = ra.predict(state, grid, one, obstacles, steps), rb.predict(state, grid, one, obstacles, steps)
        for out, xa, xb in ((expected_at, pa.at_horizon, pb.at_horizon),
                            (expected_within, pa.within_horizon, pb.within_horizon)):
            manoeuvre = xa + (xb - xa) / (b - a) * (1 - a)     # the line through (a, xa), (b, xb) at q = 1
            steady = xa - (xb - xa) / (b - a) * a              # ... at q = 0
            out += w[j] * ((1 - q[j]) * steady + q[j] * manoeuvre)
    got = pred.predict(state, grid, w, obstacles, steps)
    np.testing.assert_allclose(got.at_horizon, expected_at, atol=1e-9)
    np.testing.assert_allclose(got.within_horizon, expected_within, atol=1e-9)
    # the same weights on the straight grid point alone: its class's probability on the manoeuvre-only obstacle
    one = np.zeros(len(grid)); one[2] = 1.0
    assert pred.predict(state, grid, one, ObstacleSet((box(-40, -38, -1, 1),)), (15,)).at_horizon[0, 0] == \
        pytest.approx(0.02)
    # a uniform override still applies to every grid point
    assert TablePredictor(aware, manoeuvre_probability=0.1)._q.tolist() == [0.1] * 5

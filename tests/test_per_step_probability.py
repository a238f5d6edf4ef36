"""Per-step manoeuvre probabilities (issue 10): ``q_j(n)`` per step of a fixed-wing table, calibrated per step,
weighting the pieces of the set after step ``n`` (docs/forward-model.md, "Per-step manoeuvre probability")."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import GRADED_BASE as BASE, GRADED_LEVELS as LEVELS
from premonitor.estimation.grid import FilterConfig, GridBayesFilter, InputGrid
from premonitor.geometry.obstacles import ObstacleSet, box, square
from premonitor.io.errors import InputError
from premonitor.models import CoordinatedTurn
from premonitor.models.calibration import FlightSteps, fit, held_out_coverage, per_step_probabilities, wilson_bounds
from premonitor.models.fixedwing import GRAVITY, FixedWingParameters
from premonitor.monitor import Monitor, MonitorConfig
from premonitor.prediction.base import P_FALLBACK
from premonitor.table import TablePredictor, precompute
from premonitor.table.spec import TableSpec, spec_to_toml

STEPS = BASE["steps"]


def ramp(q: float, steps: int = STEPS) -> tuple[float, ...]:
    """``q (0.2 + 0.8 n / N)``, n = 1..N: non-decreasing, ``q`` at step N, very different rows per step."""
    return tuple(q * (0.2 + 0.8 * n / steps) for n in range(1, steps + 1))


def graded_spec(by_step=()):
    return TableSpec(**BASE, forward=LEVELS[-1], steady_levels=(0.5, 0.7, 0.99), level_forward=tuple(LEVELS[:-1]),
                     manoeuvre_probability_by_step=by_step)


@pytest.fixture(scope="module")
def graded_table():
    return precompute(graded_spec(), workers=1)


def with_by_step(table, rows):
    """The same sets, the spec given per-step probabilities (they do not change the sets)."""
    return dataclasses.replace(table, spec=dataclasses.replace(table.spec, manoeuvre_probability_by_step=rows))


def _single_piece(table, piece: int):
    spec = table.spec
    forward = tuple((k, 0.0 if k == "manoeuvre_probability" else v) for k, v in spec.forward)
    one = dataclasses.replace(spec, steady_levels=(), level_forward=(), forward=forward,
                              manoeuvre_probability_by_step=())
    return dataclasses.replace(table, spec=one, vertices=np.ascontiguousarray(table.vertices[:, :, :, piece:piece + 1]))


# ---------------------------------------------------------------------------------------------------- spec
def test_spec_round_trips_and_older_specs_keep_their_json():
    rows = tuple(ramp(dict(f)["manoeuvre_probability"]) for f in LEVELS)
    spec = graded_spec(rows)
    assert TableSpec.from_dict(json.loads(spec.to_json())) == spec
    import tomllib
    assert TableSpec.from_dict(tomllib.loads(spec_to_toml(spec))) == spec
    plain = graded_spec()
    assert "manoeuvre_probability_by_step" not in plain.to_json()        # written only when set
    assert spec.to_json() != plain.to_json()
    assert spec.piece_probabilities_by_step().shape == (STEPS, 3)
    assert plain.piece_probabilities_by_step() is None
    one = TableSpec(**BASE, forward=LEVELS[-1], manoeuvre_probability_by_step=(ramp(0.05),))
    assert TableSpec.from_dict(json.loads(one.to_json())) == one


def test_committed_specs_keep_their_json():
    """Specs written before the per-step field read back to the same JSON (so their tables keep their checksums)."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    for path in ("fixed-wing-lofo-graded/auto-constrained/coverage-0.99/fold-A/spec.toml",
                 "fixed-wing-lofo/coverage-0.7/fold-A/spec.toml"):
        spec = TableSpec.from_toml(root / path)
        assert "manoeuvre_probability_by_step" not in spec.to_json()
        assert TableSpec.from_dict(json.loads(spec.to_json())).to_json() == spec.to_json()


@pytest.mark.parametrize("rows, match", [
    ((ramp(0.5), ramp(0.2)), "one row per steady level"),
    ((ramp(0.5), ramp(0.2), ramp(0.05)[:-1]), "finite values"),
    ((ramp(0.5)[::-1], ramp(0.2), ramp(0.05)), "non-decreasing in the step"),
    ((ramp(0.5), ramp(0.2), tuple(v * 4.2 for v in ramp(0.05))), "non-increasing across levels"),
    ((ramp(0.5), ramp(0.2), tuple(v * 1.01 for v in ramp(0.05))), "at most each level"),
    ((ramp(0.5), ramp(0.2), (0.0,) + ramp(0.05)[1:]), r"in \(0, 1\]"),
    ((ramp(0.5), ramp(0.2), (float("nan"),) + ramp(0.05)[1:]), "finite"),
])
def test_spec_validation(rows, match):
    with pytest.raises(ValueError, match=match):
        graded_spec(rows)
    with pytest.raises(InputError):
        TableSpec.from_dict({**json.loads(graded_spec().to_json()), "manoeuvre_probability_by_step":
                             [list(r) for r in rows]})


def test_spec_refuses_by_step_without_a_manoeuvre_piece_or_with_mode_aware():
    with pytest.raises(ValueError, match="needs a fixed-wing table"):
        TableSpec(manoeuvre_probability_by_step=(ramp(0.1),))
    mode_aware = LEVELS[-1] + (("manoeuvre_probability_straight", 0.02), ("manoeuvre_probability_turning", 0.1))
    with pytest.raises(ValueError, match="mode-aware"):
        TableSpec(**BASE, forward=mode_aware, manoeuvre_probability_by_step=(ramp(0.05),))


# ---------------------------------------------------------------------------------------------------- bounds
def test_per_step_bound_is_the_formula_of_row_n(graded_table):
    """At step n (and within n): (1 - q_1(n)) A_1 + (q_1(n) - q_2(n)) A_2 + (q_2(n) - q_3(n)) A_3 + q_3(n) A_M.

    The rows differ at every step, so a kernel that read another step's row (or row 0) fails this."""
    rows = tuple(ramp(dict(f)["manoeuvre_probability"]) for f in LEVELS)
    table = with_by_step(graded_table, rows)
    q = np.array(rows).T                                           # (N, L)
    coef = np.concatenate([1 - q[:, :1], q[:, :-1] - q[:, 1:], q[:, -1:]], axis=1)   # (N, 4)
    pred = TablePredictor(table, noise_k=0.0)
    parts = [TablePredictor(_single_piece(table, j), noise_k=0.0) for j in range(4)]
    grid = table.grid_points
    rng = np.random.default_rng(5)
    state = np.array([0.0, 13.0, 0.0, 0.0])
    horizons = tuple(range(1, STEPS + 1))
    checked = 0
    for _ in range(40):
        weights = rng.dirichlet(np.ones(len(grid)))
        x, y = rng.uniform(0, 90), rng.uniform(-45, 45)
        obstacles = ObstacleSet((box(x - 2, x + 2, y - 2, y + 2), box(x - 9, x - 5, -y - 3, -y + 3)))
        got = pred.predict(state, grid, weights, obstacles, horizons)
        a = [p.predict(state, grid, weights, obstacles, horizons) for p in parts]
        want_at = sum(coef[:, j][:, None] * a[j].at_horizon for j in range(4))
        want_within = sum(coef[:, j][:, None] * a[j].within_horizon for j in range(4))
        np.testing.assert_allclose(got.at_horizon, want_at, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.within_horizon, want_within, rtol=0, atol=1e-12)
        # a row misread shows where the inner and outer pieces disagree
        checked += int(np.any(np.abs(a[3].at_horizon - a[0].at_horizon) > 1e-6))
    assert checked > 5


def test_per_step_bound_is_at_most_the_one_weight_bound_and_equal_at_step_n(graded_table):
    rows = tuple(ramp(dict(f)["manoeuvre_probability"]) for f in LEVELS)
    per_step = TablePredictor(with_by_step(graded_table, rows), noise_k=0.0)
    one = TablePredictor(graded_table, noise_k=0.0)
    grid = graded_table.grid_points
    rng = np.random.default_rng(11)
    horizons = tuple(range(1, STEPS + 1))
    lower = 0
    for _ in range(30):
        weights = rng.dirichlet(np.ones(len(grid)))
        x, y = rng.uniform(0, 90), rng.uniform(-45, 45)
        obstacles = ObstacleSet((box(x - 3, x + 3, y - 3, y + 3),))
        state = np.array([0.0, rng.uniform(12.2, 13.8), 0.0, 0.0])
        a = per_step.predict(state, grid, weights, obstacles, horizons)
        b = one.predict(state, grid, weights, obstacles, horizons)
        assert np.all(a.at_horizon <= b.at_horizon + 1e-12) and np.all(a.within_horizon <= b.within_horizon + 1e-12)
        np.testing.assert_allclose(a.at_horizon[-1], b.at_horizon[-1], rtol=0, atol=1e-12)    # row N = whole q
        np.testing.assert_allclose(a.within_horizon[-1], b.within_horizon[-1], rtol=0, atol=1e-12)
        assert np.all(np.diff(a.within_horizon, axis=0) >= -1e-12)     # within bounds still grow with n
        lower += int(np.any(a.at_horizon < b.at_horizon - 1e-6))
    assert lower > 5


def test_predict_batch_and_online_fallback_use_the_per_step_weights(graded_table):
    """Several vehicles in one call (the fleet's path) and a speed outside the table give each vehicle's answer."""
    rows = tuple(ramp(dict(f)["manoeuvre_probability"]) for f in LEVELS)
    pred = TablePredictor(with_by_step(graded_table, rows), noise_k=0.0)
    grid = graded_table.grid_points
    rng = np.random.default_rng(2)
    weights = rng.dirichlet(np.ones(len(grid)), size=4)
    states = np.array([[0.0, 13.0, 0.0, 0.0], [5.0, 12.4, -3.0, 1.0], [0.0, 14.3, 0.0, 0.0], [1.0, -12.9, 2.0, 0.5]])
    obstacles = ObstacleSet((box(30, 36, -4, 4), box(-40, -30, 0, 12), box(10, 20, 15, 25)))
    steps = (2, 5, 8)
    batch = pred.predict_batch(states, weights, obstacles, steps, STEPS)
    for v in range(4):
        one = pred.predict(states[v], grid, weights[v], obstacles, steps)
        np.testing.assert_array_equal(batch.at[v], one.at_horizon)
        np.testing.assert_array_equal(batch.within[v][np.array(steps) - 1], one.within_horizon)
    assert batch.status[2] == P_FALLBACK and "online" in batch.detail[2]     # 14.3 m/s: computed online
    assert np.all(np.isfinite(batch.at)) and np.any(batch.at > 0)


def test_one_level_table_with_per_step_weights_and_the_fused_tick():
    """A one-level table: (1 - q(n), q(n)); the fused single-vehicle tick gives the batch-of-one records."""
    spec = TableSpec(speed_min=12.0, speed_max=18.0, speed_cell=0.5, inputs=(("turn_rate", -0.4, 0.4, 5),),
                     forward_kind="fixed-wing", noise_k=3.0, steps=15,
                     forward=(("turn_rate_band", 0.2), ("velocity_error", 0.45), ("manoeuvre_probability", 0.3),
                              ("speed_band", 1.5), ("speed_band_first_step", 0.4), ("speed_band_rate", 0.8),
                              ("velocity_disturbance", 0.05)),
                     manoeuvre_probability_by_step=(ramp(0.3, 15),))
    table = precompute(spec, workers=1)
    pred = TablePredictor(table)
    assert pred._piece_coef.shape == (15 * 5, 2)
    np.testing.assert_allclose(pred._piece_coef[::5, 1], ramp(0.3, 15))
    rng = np.random.default_rng(4)
    obstacles = ObstacleSet(tuple(square(*rng.uniform(-80, 80, 2), rng.uniform(5, 30), f"o{i}") for i in range(6)))

    def make():
        return Monitor(GridBayesFilter(CoordinatedTurn(), InputGrid(table.grid_points), FilterConfig()),
                       TablePredictor(table), obstacles, MonitorConfig())
    fused, reference = make(), make()
    assert fused._fused is not None
    reference._fused = None
    state = np.array([0.0, 14.0, 0.0, 3.0])
    seen = 0
    for i in range(40):
        state = state + 0.4 * np.array([state[1], 0.0, state[3], 0.0])
        args = (0.4 * (i + 1), state[0] + rng.normal(0, 0.3), state[2] + rng.normal(0, 0.3), state[1], state[3],
                None, None)
        a, b = fused.update(*args), reference.update(*args)
        if a.probability is None:
            assert b.probability is None
            continue
        np.testing.assert_array_equal(a.probability, b.probability)
        np.testing.assert_array_equal(a.probability_within, b.probability_within)
        seen += int(np.any((a.probability > 0) & (a.probability < 1)))
    assert fused._fused is not None and seen > 0


# ---------------------------------------------------------------------------------------------------- calibration
def jump_flight(seed: int, steps: int = 4000, p: float = 0.01, eps: float = 0.004, h: float = 0.4, v: float = 18.0):
    """Per-step quantities of a flight whose turn rate jumps between 0 and 0.3 rad/s with probability ``p`` per
    step; between jumps it alternates by +-``eps`` (the same deviation in every window), the speed by +-0.02 m/s.

    A window then leaves any steady mode fitted at a coverage below ``1 - P(jump by N)`` exactly when the turn
    rate jumps: the probability of leaving by step ``n`` is ``1 - (1 - p)^n``."""
    rng = np.random.default_rng(seed)
    level = np.zeros(steps - 1)
    cur = 0.0
    for i in range(steps - 1):
        if rng.random() < p:
            cur = 0.3 if cur == 0.0 else 0.0
        level[i] = cur
    omega = level + eps * (-1.0) ** np.arange(steps - 1)
    speed = v + 0.02 * (-1.0) ** np.arange(steps)
    bank = np.arctan(omega * v / GRAVITY)
    return FlightSteps(f"jump{seed}", omega, speed, bank, np.abs(np.diff(bank)) / h, np.zeros(steps - 1), h), level


def test_calibration_recovers_known_per_step_leaving_rates():
    grid = np.linspace(-0.6, 0.6, 21)
    p, n_steps = 0.01, 15
    flights = [jump_flight(s, p=p) for s in range(4)]
    result = fit([f for f, _ in flights], grid, n_steps, 0.8, FixedWingParameters(velocity_disturbance=0.0))
    # the count of windows left by step n is the count of windows whose turn rate jumped by then, exactly
    want = np.zeros(n_steps, dtype=int)
    for _, level in flights:
        for i0 in range(1, level.size - n_steps + 1):
            want += np.cumsum(level[i0:i0 + n_steps] != level[i0 - 1]) > 0
    assert np.array_equal(np.array(result.left_by_step), want)
    assert result.left_by_step[-1] == round(result.band_exceedance * result.windows)
    rate = np.array(result.left_by_step) / result.windows
    true = 1.0 - (1.0 - p) ** np.arange(1, n_steps + 1)
    np.testing.assert_allclose(rate, true, atol=0.015)              # recovered within sampling tolerance
    q = np.array(result.probability_by_step)
    assert np.all(np.diff(q) >= 0) and np.all(q >= rate) and np.all(q <= result.parameters.manoeuvre_probability)
    assert np.all(q >= true - 0.005) and np.all(q <= true + 0.03)  # an upper bound of the true rate, close to it
    assert q[4] < 0.5 * q[-1]                                        # 2 s: far below the whole window's
    # the held-out check counts per step the same way (non-decreasing; the last step's is the whole window's)
    cov = held_out_coverage([jump_flight(s, p=p)[0] for s in range(10, 12)], result.parameters, grid, n_steps)
    held = np.array(cov["left_by_step"])
    assert np.all(np.diff(held) >= 0) and held[-1] == round((1 - cov["band_coverage"]) * cov["windows"])
    assert held[0] / cov["windows"] == pytest.approx(p, abs=0.01)


def test_per_step_probabilities_are_wilson_bounds_made_non_decreasing():
    q = per_step_probabilities([3, 5, 4, 9], 100, 0.9)
    assert q[0] == pytest.approx(wilson_bounds(3, 100)[1])
    assert q[2] == q[1] == pytest.approx(wilson_bounds(5, 100)[1])    # counts made non-decreasing
    assert np.all(np.diff(q) >= 0)
    floored = per_step_probabilities([3, 5, 4, 9], 100, 0.9, floor=True)
    assert np.all(floored >= 1 - 0.9) and np.all(floored >= q) and floored[0] == 1 - 0.9


def test_calibrate_cli_per_step_q(tmp_path, capsys):
    """``calibrate --per-step-q``: the spec gets one row per level, validated; without it the spec is unchanged."""
    from premonitor.cli.main import main
    from premonitor.io.track import write_track
    from tests.test_calibration import synthetic_flight
    paths = []
    for seed in range(3):
        track, _ = synthetic_flight(80 + seed, seconds=300, sigma_p=0.05, sigma_v=0.02, dt=0.2)
        write_track(track, tmp_path / f"flight{seed}.csv")
        paths.append(str(tmp_path / f"flight{seed}.csv"))
    out, plain, graded = tmp_path / "spec.toml", tmp_path / "plain.toml", tmp_path / "graded.toml"
    common = ["calibrate", "--data", *paths, "--folds", "3"]
    assert main(common + ["--out", str(plain), "--coverage", "0.9"]) == 0
    assert main(common + ["--out", str(out), "--coverage", "0.9", "--per-step-q"]) == 0
    text = capsys.readouterr().out
    assert "per-step manoeuvre probability q(n) at 2/4/6 s" in text
    a, b = TableSpec.from_toml(out), TableSpec.from_toml(plain)
    assert a.forward == b.forward and not b.manoeuvre_probability_by_step
    rows = np.array(a.manoeuvre_probability_by_step)
    assert rows.shape == (1, 15) and rows[0, -1] <= a.manoeuvre_probability and rows[0, 0] < rows[0, -1]
    assert main(common + ["--out", str(graded), "--levels", "0.7,0.9", "--per-step-q"]) == 0
    g = TableSpec.from_toml(graded)
    assert np.array(g.manoeuvre_probability_by_step).shape == (2, 15)
    assert "per-step manoeuvre probabilities at 2/4/6 s" in capsys.readouterr().out
    assert main(common + ["--out", str(graded), "--per-step-q", "--mode-aware"]) != 0
    assert "do not combine" in capsys.readouterr().err


def test_per_step_probabilities_do_not_change_the_sets(graded_table):
    rows = tuple(ramp(dict(f)["manoeuvre_probability"]) for f in LEVELS)
    again = precompute(graded_spec(rows), workers=1)
    assert np.array_equal(again.vertices, graded_table.vertices)
    assert np.array_equal(again.hull_low, graded_table.hull_low) and np.array_equal(again.hull_high, graded_table.hull_high)
    assert again.checksum() != graded_table.checksum()              # the spec (its weights) is part of the table

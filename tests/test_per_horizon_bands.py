"""Per-horizon steady bands (issue 10): the steady sets up to 2 s / 4 s from bands fitted on windows truncated there,
spliced by step into one table, weighted by the probability of leaving the step's own band (docs/forward-model.md,
"Per-horizon steady bands")."""

from __future__ import annotations

import dataclasses
import json
import tomllib

import numpy as np
import pytest

from premonitor.io.errors import InputError
from premonitor.models.calibration import (FlightSteps, _windows, fit, fit_horizons, left_own_band,
                                           per_step_probabilities)
from premonitor.models.fixedwing import GRAVITY, FixedWingForwardModel, FixedWingParameters
from premonitor.reachability import compute_reach_sets
from premonitor.reachability.extremes import fixed_wing_trajectories
from premonitor.reachability.zonotope import points_in_polygons
from premonitor.table import TablePredictor, precompute
from premonitor.table.spec import TableSpec, spec_to_toml

H, STEPS, ENDS = 0.4, 15, (5, 10)
COMMON = dict(speed_band=2.0, speed_band_first_step=0.5, speed_band_rate=0.8, velocity_disturbance=0.0,
              velocity_error=0.3, manoeuvre_distance_scale=2.0)
# the whole window's bands, and narrower ones fitted (here: given) on 2 s and 4 s windows
WHOLE = FixedWingParameters(**COMMON, turn_rate_band=0.45, band_first_step=0.08, band_rate=0.8,
                            heading_band_fraction=0.7, heading_band_first_fraction=0.95, heading_band_rate=0.85,
                            heading_band_in_fraction=0.45, heading_band_in_first_fraction=0.9, heading_band_in_rate=0.8,
                            distance_band_fraction=0.6, distance_band_first_fraction=0.8, distance_band_rate=0.8,
                            manoeuvre_probability=0.4)
TWO = dataclasses.replace(WHOLE, turn_rate_band=0.2, band_first_step=0.05, heading_band_fraction=0.5,
                          heading_band_first_fraction=0.7, distance_band_fraction=0.4, manoeuvre_probability=0.3)
FOUR = dataclasses.replace(WHOLE, turn_rate_band=0.32, band_first_step=0.06, heading_band_fraction=0.6,
                           manoeuvre_probability=0.35)
Q = tuple(np.round(np.linspace(0.1, 0.4, STEPS), 6))
BASE = dict(speed_min=10.0, speed_max=14.0, speed_cell=1.0, inputs=(("turn_rate", -0.4, 0.4, 5),), steps=STEPS,
            forward_kind="fixed-wing")


def _forward(p: FixedWingParameters) -> tuple:
    return tuple(sorted((k, float(v)) for k, v in dataclasses.asdict(p).items()))


def horizon_spec(**over) -> TableSpec:
    doc = dict(BASE, forward=_forward(WHOLE), horizon_steps=ENDS, horizon_forward=(_forward(TWO), _forward(FOUR)),
               manoeuvre_probability_by_step=(Q,))
    doc.update(over)
    return TableSpec(**doc)


@pytest.fixture(scope="module")
def table():
    return precompute(horizon_spec(), workers=1)


# ---------------------------------------------------------------------------------------------------- spec
def test_spec_round_trips_and_older_specs_keep_their_json():
    spec = horizon_spec()
    assert TableSpec.from_dict(json.loads(spec.to_json())) == spec
    assert TableSpec.from_dict(tomllib.loads(spec_to_toml(spec))) == spec
    plain = TableSpec(**BASE, forward=_forward(WHOLE))
    assert "horizon" not in plain.to_json() and "horizon" not in spec_to_toml(plain)   # written only when set
    assert [m.parameters for _, _, m in spec.steady_step_groups()] == [TWO, FOUR, WHOLE]
    assert [(a, b) for a, b, _ in spec.steady_step_groups()] == [(0, 5), (5, 10), (10, 15)]
    assert [(a, b) for a, b, _ in plain.steady_step_groups()] == [(0, 15)]


def test_committed_specs_keep_their_json():
    """Every committed spec reads back without the new keys (their tables keep their checksums)."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    seen = 0
    for path in sorted(root.rglob("spec.toml")):
        # specs calibrated with --per-horizon-bands (their header says so; e.g. fixed-wing-lofo-lateral's)
        if "per-horizon" in str(path) or "per-horizon steady bands" in path.read_text().splitlines()[0]:
            continue
        spec = TableSpec.from_toml(path)
        assert "horizon_steps" not in spec.to_json() and spec.steady_step_groups()[0][:2] == (0, spec.steps)
        seen += 1
    assert seen > 5


@pytest.mark.parametrize("over, match", [
    (dict(horizon_steps=(10, 5)), "strictly ascending"),
    (dict(horizon_steps=(5, 5)), "strictly ascending"),
    (dict(horizon_steps=(5, 15)), "strictly ascending"),
    (dict(horizon_steps=(0, 10)), "strictly ascending"),
    (dict(horizon_steps=(5,)), "need 1 horizon_forward"),
    (dict(horizon_steps=()), "horizon_forward needs horizon_steps"),
    (dict(manoeuvre_probability_by_step=()), "need manoeuvre_probability_by_step"),
    (dict(horizon_forward=(_forward(dataclasses.replace(TWO, bank_limit=40.0)), _forward(FOUR))), "share"),
    (dict(horizon_forward=(_forward(dataclasses.replace(TWO, speed_band=1.0)), _forward(FOUR))), "share"),
    (dict(horizon_forward=(_forward(dataclasses.replace(TWO, tight_sets=1.0)), _forward(FOUR))), "share"),
    (dict(horizon_forward=((("turn_rate_band", 0.2), ("no_such", 1.0)), _forward(FOUR))), "unknown"),
    (dict(forward=_forward(dataclasses.replace(WHOLE, manoeuvre_probability=0.0))), "manoeuvre probability"),
    (dict(manoeuvre_probability_by_step=(Q[::-1],)), "non-decreasing"),
    (dict(horizon_steps=(5.5, 10)), "integers"),
])
def test_spec_validation(over, match):
    with pytest.raises(ValueError, match=match):
        horizon_spec(**over)


def test_spec_refuses_levels_and_mode_aware():
    inner = _forward(dataclasses.replace(TWO, manoeuvre_probability=0.5))
    with pytest.raises(ValueError, match="steady_levels do not combine"):
        horizon_spec(steady_levels=(0.5, 0.9), level_forward=(inner,),
                     manoeuvre_probability_by_step=(Q, Q))
    aware = dataclasses.replace(WHOLE, manoeuvre_probability_straight=0.1, manoeuvre_probability_turning=0.4)
    with pytest.raises(ValueError, match="mode-aware"):
        horizon_spec(forward=_forward(aware))


@pytest.mark.parametrize("bad", [{"horizon_steps": "5"}, {"horizon_steps": 5}, {"horizon_steps": [5, "x"]},
                                 {"horizon_forward": [{"turn_rate_band": "wide"}, {}]},
                                 {"horizon_forward": 3}, {"horizon_steps": [5, 10], "horizon_forward": [{}]}])
def test_malformed_fields_are_refused_with_a_clear_error(bad, tmp_path):
    """Malformed fields fail safe: an InputError from the loader and a non-zero exit of ``precompute``."""
    doc = {**json.loads(horizon_spec().to_json()), **bad}
    with pytest.raises(InputError, match="invalid table spec"):
        TableSpec.from_dict(doc)
    from premonitor.cli.main import main
    text = spec_to_toml(horizon_spec()).replace("horizon_steps = [5, 10]", "horizon_steps = [10, 5]")
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["precompute", "--spec", str(path), "--out", str(tmp_path / "t.npz")]) != 0
    assert not (tmp_path / "t.npz").exists()


# ---------------------------------------------------------------------------------------------------- sets
def _cells(spec):
    edges = spec.speed_edges()
    grid = spec.input_grid().points
    return edges, grid


def test_sets_are_each_horizons_own_spliced_by_step_and_nested(table):
    """Steps 1-5 hold the 2 s model's steady sets, 6-10 the 4 s model's, 11-15 the whole window's (bit for bit, as
    computed from step 1 with that model alone); piece 1 holds piece 0 at every step; the manoeuvre mode is the
    whole window's."""
    spec = table.spec
    edges, grid = _cells(spec)
    plain = precompute(dataclasses.replace(spec, horizon_steps=(), horizon_forward=(),
                                           manoeuvre_probability_by_step=()), workers=1)
    assert np.array_equal(table.vertices[:, :, 10:], plain.vertices[:, :, 10:])
    for cell in (0, 3):
        for (first, stop, fm) in spec.steady_step_groups():
            own = compute_reach_sets(fm, np.full(len(grid), edges[cell]), np.full(len(grid), edges[cell + 1]), grid,
                                     steps=stop, h=H)
            v = own.vertices[:, first:stop, 0]
            stored = table.vertices[cell, :, first:stop, 0, :v.shape[-2]]
            assert np.array_equal(stored, v)


def test_nesting_holds_at_every_step(table):
    v = table.vertices
    s, k, n = v.shape[:3]
    for a in range(s):
        for b in range(k):
            for m in range(n):
                pts = v[a, b, m, 0] * (1 - 1e-7) + 1e-7 * v[a, b, m, 0].mean(0)      # piece 0's vertices
                inside = points_in_polygons(v[a, b, m, 1][None], pts)
                assert inside.all(), (a, b, m)


@pytest.fixture(scope="module")
def tight_table():
    tight = [_forward(dataclasses.replace(p, tight_sets=2.0)) for p in (TWO, FOUR, WHOLE)]
    return precompute(horizon_spec(forward=tight[-1], horizon_forward=tuple(tight[:-1])), workers=1)


@pytest.mark.parametrize("which", ["default", "tight_sets=2"])
def test_model_trajectories_stay_in_the_spliced_sets(which, table, tight_table):
    """0 violations: each horizon's steady-model trajectories (adversarial, every policy, floored speed) lie in the
    stored steady piece and the stored box at that horizon's steps, and the manoeuvre trajectories in piece 1 at
    every step (default and level-2 tight sets).  The whole window's steady trajectories escape the stored early
    sets (the per-horizon sets are narrower)."""
    table = table if which == "default" else tight_table
    spec = table.spec
    edges, grid = _cells(spec)
    rng = np.random.default_rng(11)
    bad = total = escaped = 0
    manoeuvre = spec.manoeuvre_forward_model()
    whole = FixedWingForwardModel(spec.forward_parameters(), h=H, steady=True)
    for cell in range(spec.speed_cells):
        for j, omega in enumerate(grid[:, 0]):
            lo, hi = edges[cell], edges[cell + 1]
            for first, stop, fm in spec.steady_step_groups():
                traj = fixed_wing_trajectories(fm, lo, hi, omega, rng, 1000, steps=stop)
                for m in range(first, stop):
                    bad += int((~points_in_polygons(table.vertices[cell, j, m, 0][None], traj[:, m])).sum())
                    low, high = table.hull_low[cell, j, m, [0, 2]], table.hull_high[cell, j, m, [0, 2]]
                    bad += int((~np.all((traj[:, m] >= low - 1e-9) & (traj[:, m] <= high + 1e-9), axis=1)).sum())
                total += len(traj)
            traj = fixed_wing_trajectories(manoeuvre, lo, hi, omega, rng, 1000, steps=STEPS)
            for m in range(STEPS):
                bad += int((~points_in_polygons(table.vertices[cell, j, m, 1][None], traj[:, m])).sum())
            total += len(traj)
            traj = fixed_wing_trajectories(whole, lo, hi, omega, rng, 200, steps=5)
            escaped += int((~points_in_polygons(table.vertices[cell, j, 4, 0][None], traj[:, 4])).sum())
    assert bad == 0 and total >= 75_000
    assert escaped > 0


def test_online_fallback_uses_the_spliced_sets(table):
    """A speed cell computed online is the table's own cell, bit for bit (the online path splices the same way)."""
    pred = TablePredictor(table)
    arrays, _ = pred._online_arrays(float(table.spec.speed_edges()[1]), float(table.spec.speed_edges()[2]))
    for online, stored in zip(arrays, pred.set_arrays):
        np.testing.assert_array_equal(online[0], stored[1])


def test_predictor_weights_pieces_by_the_per_step_row(table):
    pred = TablePredictor(table)
    k = len(table.grid_points)
    np.testing.assert_allclose(pred._piece_coef[::k, 1], Q)
    np.testing.assert_allclose(pred._piece_coef[::k, 0], 1 - np.array(Q))


# ---------------------------------------------------------------------------------------------------- calibration
def walk_flight(seed: int, steps: int = 3000, sigma: float = 0.03, h: float = H, v: float = 18.0) -> FlightSteps:
    """Per-step quantities of a flight whose turn rate is a random walk (step sd ``sigma`` rad/s, reflected at
    +-0.5), speed constant with a small alternation: the turn-rate deviation from the grid point grows like
    ``sigma sqrt(n)``, so the band that holds 2 s windows is narrower at step 5 than the one scaled for 6 s."""
    rng = np.random.default_rng(seed)
    omega = np.empty(steps - 1)
    cur = 0.0
    for i in range(steps - 1):
        cur += rng.normal(0, sigma)
        cur = 1.0 - cur if cur > 0.5 else (-1.0 - cur if cur < -0.5 else cur)
        omega[i] = cur
    speed = v + 0.05 * (-1.0) ** np.arange(steps) + rng.normal(0, 0.05, steps)
    bank = np.arctan(omega * v / GRAVITY)
    return FlightSteps(f"walk{seed}", omega, speed, bank, np.abs(np.diff(bank)) / h, np.zeros(steps - 1), h)


def test_calibration_recovers_smaller_early_scales():
    """On flights with a known random-walk turn rate: the 2 s fit's bands at step 5 are clearly below the whole
    window's (and the 4 s fit's at step 10), each holds its own truncated windows of new flights at about the
    coverage, and the speed band is the whole window's (an assumption of both modes, not refitted)."""
    grid = np.linspace(-0.6, 0.6, 21)
    flights = [walk_flight(s) for s in range(3)]
    limits = FixedWingParameters(velocity_disturbance=0.0)
    coverage = 0.8
    whole, (two, four) = fit_horizons(flights, grid, STEPS, ENDS, coverage, limits)
    w, a, b = whole.parameters, two.parameters, four.parameters
    assert a.band(5) < 0.85 * w.band(5) and b.band(10) < 0.95 * w.band(10)
    assert a.heading_deviation(5, H) < 0.95 * w.heading_deviation(5, H)
    assert (a.speed_band, a.speed_band_first_step, a.speed_band_rate) == (w.speed_band, w.speed_band_first_step,
                                                                          w.speed_band_rate)
    assert a.manoeuvre_distance_scale == w.manoeuvre_distance_scale and a.bank_limit == w.bank_limit
    # the own fit is what a plain fit on the truncated windows gives (the same bands, given the speed band)
    again = fit(flights, grid, 5, coverage, limits, speed_from=w)
    assert again.parameters == a
    # coverage on new flights' truncated windows, by each horizon's own bands
    new = [walk_flight(s) for s in range(20, 23)]
    for n, p in ((5, a), (10, b), (STEPS, w)):
        inside = _windows(new, grid, n).steady(p, H)[:, -1]
        assert abs(inside.mean() - coverage) < 0.05, (n, inside.mean())
    # a spec from the fit is valid and builds
    at, within, count = left_own_band(flights, [a, b, w], ENDS, grid, STEPS)
    q = per_step_probabilities(within, count, coverage)
    spec = TableSpec(**dict(BASE, speed_min=17.0, speed_max=19.0), horizon_steps=ENDS,
                     forward=_forward(dataclasses.replace(w, manoeuvre_probability=max(w.manoeuvre_probability,
                                                                                        float(q.max())))),
                     horizon_forward=(_forward(a), _forward(b)), manoeuvre_probability_by_step=(tuple(q),))
    assert spec.horizon_steps == ENDS


def test_left_own_band_counts_each_steps_own_band_and_bounds_new_flights():
    """``at`` is the count outside step n's own band by n, ``within`` the count outside some step m <= n's band by
    m (non-decreasing, >= at), each recomputed here from the bands directly; q(n) from it bounds new flights' rate."""
    grid = np.linspace(-0.6, 0.6, 21)
    flights = [walk_flight(s) for s in range(3)]
    whole, parts = fit_horizons(flights, grid, STEPS, ENDS, 0.8, FixedWingParameters(velocity_disturbance=0.0))
    params = [f.parameters for f in parts] + [whole.parameters]
    at, within, count = left_own_band(flights, params, ENDS, grid, STEPS)
    win = _windows(flights, grid, STEPS)
    assert count == win.count
    inside = [win.steady(p, H) for p in params]
    group = np.searchsorted(np.array([*ENDS, STEPS]), np.arange(1, STEPS + 1))       # g(n), n = 1..N
    want_at = np.array([int((~inside[group[m]][:, m]).sum()) for m in range(STEPS)])
    out = np.stack([~inside[group[m]][:, m] for m in range(STEPS)], axis=1)
    want_within = np.cumsum(np.logical_or.accumulate(out, axis=1), axis=0)[-1]
    assert np.array_equal(at, want_at) and np.array_equal(within, want_within)
    assert np.all(np.diff(within) >= 0) and np.all(within >= at)
    # the per-step figure is the Wilson bound of that count; new flights leave at about the rate (not far above)
    q = per_step_probabilities(within, count, 0.8)
    _, w_new, c_new = left_own_band([walk_flight(s) for s in range(30, 33)], params, ENDS, grid, STEPS)
    assert np.all(w_new / c_new <= q + 0.05)


def test_calibrate_cli_per_horizon_bands(tmp_path, capsys):
    """``calibrate --per-horizon-bands`` writes a spec with the per-horizon fields that precompute builds; the
    plain spec is unchanged; refused combinations and malformed horizons exit non-zero."""
    from premonitor.cli.main import main
    from premonitor.io.track import write_track
    from tests.test_calibration import synthetic_flight
    paths = []
    for seed in range(3):
        track, _ = synthetic_flight(90 + seed, seconds=300, sigma_p=0.05, sigma_v=0.02, dt=0.2)
        write_track(track, tmp_path / f"flight{seed}.csv")
        paths.append(str(tmp_path / f"flight{seed}.csv"))
    out, plain = tmp_path / "spec.toml", tmp_path / "plain.toml"
    common = ["calibrate", "--data", *paths, "--folds", "3", "--coverage", "0.8"]
    assert main(common + ["--out", str(plain)]) == 0
    assert main(common + ["--out", str(out), "--per-horizon-bands"]) == 0
    text = capsys.readouterr().out
    assert "bands fitted on 5-step windows" in text and "per-step manoeuvre probability q(n)" in text
    a, b = TableSpec.from_toml(out), TableSpec.from_toml(plain)
    assert a.horizon_steps == (5, 10) and not b.horizon_steps
    fa, fb = dict(a.forward), dict(b.forward)
    assert {k: v for k, v in fa.items() if k != "manoeuvre_probability"} == \
        {k: v for k, v in fb.items() if k != "manoeuvre_probability"}       # the whole window's bands unchanged
    assert fa["manoeuvre_probability"] >= fb["manoeuvre_probability"]
    q = np.array(a.manoeuvre_probability_by_step[0])
    assert q.shape == (15,) and np.all(np.diff(q) >= 0)
    small = dataclasses.replace(a, speed_min=16.0, speed_max=17.0, speed_cell=0.5)
    assert precompute(small, workers=1).vertices.shape[2] == 15
    for extra in (["--per-horizon-bands", "--levels", "0.5,0.8"], ["--per-horizon-bands", "--per-step-q"],
                  ["--per-horizon-bands", "--band-horizons", "4,2"], ["--per-horizon-bands", "--band-horizons", "6"],
                  ["--per-horizon-bands", "--band-horizons", "1.1"], ["--band-horizons", "2"]):
        assert main(common + ["--out", str(tmp_path / "x.toml"), *extra]) != 0
        err = capsys.readouterr().err
        assert "--per-horizon-bands" in err or "--band-horizons" in err

"""The steady mode about a decaying nominal turn (``turn_decay``): sound sets, the decay bites, calibration follows it."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import BANDED_STEADY
from premonitor.io.track import Track
from premonitor.models.calibration import fit_turn_decay, flight_steps, lateral_offsets, window_deviations
from premonitor.models.fixedwing import FixedWingForwardModel, FixedWingParameters
from premonitor.reachability import compute_reach_sets
from premonitor.reachability.extremes import fixed_wing_trajectories
from premonitor.reachability.zonotope import points_in_polygons, polygon_area
from premonitor.table.build import clip_lateral
from premonitor.table.spec import TableSpec

H = 0.4
STEPS = 15
LATERAL = FixedWingParameters(**BANDED_STEADY, tight_sets=2.0, lateral_band=1.3, lateral_band_power=2.2)
DECAYED = dataclasses.replace(LATERAL, turn_decay=0.15)


def _own_offsets(traj, initial, omega0, decay):
    n, steps = traj.shape[:2]
    state = np.zeros((n * (steps + 1), 4))
    rows = np.arange(n) * (steps + 1)
    state[rows] = initial[:, [0, 2, 1, 3]]
    for k in range(steps):
        state[rows + k + 1, :2] = traj[:, k]
    return lateral_offsets(state, rows, np.full(n, omega0), steps, H, decay)


@pytest.mark.parametrize("speed, omega0", [(4.0, 0.3), (12.0, -0.48), (18.0, 0.0), (18.0, 0.42), (26.0, -0.24)])
def test_decayed_sets_hold_every_steady_trajectory(speed, omega0):
    """0 violations: adversarial steady paths about the decaying nominal turn (turn-rate and heading bands about it,
    offset within the lateral band across it) lie in the clipped polygons; the test sees the sets (shrunk by 3 %
    they lose points) and, at turning cells, the decay (the constant-turn sets of the same bands miss points)."""
    rng = np.random.default_rng(int(speed * 10 + omega0 * 100) + 7)
    fm = FixedWingForwardModel(DECAYED, h=H, steady=True)
    v, o = np.array([speed]), np.array([[omega0]])
    raw = compute_reach_sets(fm, v, v + 0.1, o, steps=STEPS, h=H)
    clipped = clip_lateral(raw, fm, v, v + 0.1, o[:, 0])
    plain_fm = FixedWingForwardModel(LATERAL, h=H, steady=True)
    plain = clip_lateral(compute_reach_sets(plain_fm, v, v + 0.1, o, steps=STEPS, h=H), plain_fm, v, v + 0.1, o[:, 0])
    traj, initial = fixed_wing_trajectories(fm, speed, speed + 0.1, omega0, rng, 5000, return_initial=True)
    offsets = _own_offsets(traj, initial, omega0, DECAYED.turn_decay)
    bands = np.array([DECAYED.lateral_deviation(n, H) for n in range(1, STEPS + 1)])
    kept = bad = lost = escaped = smaller = 0
    for k in range(STEPS):
        smaller += polygon_area(clipped.vertices[0, k, 0]) < 0.99 * polygon_area(raw.vertices[0, k, 0])
        pts = traj[offsets[:, k] <= bands[k], k]
        poly = clipped.vertices[0, k]
        bad += int((~points_in_polygons(poly, pts)).sum())
        centre = poly.mean(axis=-2, keepdims=True)
        lost += int((~points_in_polygons(centre + 0.97 * (poly - centre), pts)).sum())
        escaped += int((~points_in_polygons(plain.vertices[0, k], pts)).sum())
        kept += len(pts)
    assert kept > 4000
    assert bad == 0
    assert lost > 0
    if abs(omega0) >= 0.24:
        assert escaped > 0
    if speed >= 12.0:               # the clip bites (along the nominal path's normal: a wrong one would lose points)
        assert smaller >= 5


def test_no_decay_keeps_the_spec_and_the_sets():
    """``turn_decay`` 0 is the constant turn: the spec's JSON has no such key (older tables keep their checksum) and
    the sets are those of the parameters without it; a decay is written, read back, and moves the sets."""
    base = TableSpec(forward_kind="fixed-wing", forward=tuple(sorted(dataclasses.asdict(LATERAL).items())))
    assert "turn_decay" not in json.loads(base.to_json())["forward"]
    decayed = dataclasses.replace(base, forward=tuple(sorted(dataclasses.asdict(DECAYED).items())))
    doc = json.loads(decayed.to_json())
    assert doc["forward"]["turn_decay"] == 0.15
    assert TableSpec.from_dict(doc) == decayed and decayed.forward_parameters().turn_decay == 0.15
    v, o = np.array([18.0]), np.array([[0.42]])
    a = compute_reach_sets(FixedWingForwardModel(LATERAL, h=H), v, v + 0.1, o, steps=STEPS, h=H).vertices
    b = compute_reach_sets(FixedWingForwardModel(dataclasses.replace(LATERAL, turn_decay=0.0), h=H), v, v + 0.1, o,
                           steps=STEPS, h=H).vertices
    c = compute_reach_sets(FixedWingForwardModel(DECAYED, h=H), v, v + 0.1, o, steps=STEPS, h=H).vertices
    assert np.array_equal(a, b) and not np.allclose(a, c)
    with pytest.raises(ValueError):
        FixedWingParameters(turn_decay=1.0)


def _decaying_track(decay: float, seed: int, episodes: int = 60, length: int = 30, speed: float = 18.0) -> Track:
    """Exact CT steps at 0.4 s: each episode starts at a random turn rate that then decays by ``decay`` per step."""
    rng = np.random.default_rng(seed)
    rates = np.concatenate([rng.uniform(-0.55, 0.55) * (1 - decay) ** np.arange(length) for _ in range(episodes)])
    psi = np.concatenate([[0.0], np.cumsum(rates * H)])
    half = 0.5 * rates * H
    step = speed * H * np.sinc(half / np.pi)
    x = np.concatenate([[0.0], np.cumsum(step * np.cos(psi[:-1] + half))])
    y = np.concatenate([[0.0], np.cumsum(step * np.sin(psi[:-1] + half))])
    t = H * np.arange(len(x))
    return Track(t, x, y, speed * np.cos(psi), speed * np.sin(psi))


def test_calibration_follows_the_nominal_path():
    """On flights whose turn rate decays by a known 0.12 per step, the fitted decay is within 0.03 of it, and the
    windows' turn-rate and lateral deviations from the decayed path are far below those from the constant turn."""
    steps = [flight_steps(_decaying_track(0.12, seed), H) for seed in range(2)]
    grid = np.linspace(-0.6, 0.6, 21)
    decay = fit_turn_decay(steps, grid, STEPS)
    assert abs(decay - 0.12) <= 0.03
    plain = window_deviations(steps[0], grid, STEPS)
    follow = window_deviations(steps[0], grid, STEPS, 0.12)
    assert np.median(follow.turn[:, -1]) < 0.5 * np.median(plain.turn[:, -1])
    assert np.median(follow.lateral[:, -1]) < 0.5 * np.median(plain.lateral[:, -1])


def test_calibrate_cli_turn_decay(tmp_path, capsys):
    """``--turn-decay auto`` fits and writes the decay (every level gets it); a given value is written as is; with
    ``--levels auto`` or out of [0, 1) it is a one-line error, exit status 2."""
    from premonitor.cli.main import main
    from premonitor.io.track import write_track
    paths = []
    for seed in range(2):
        write_track(_decaying_track(0.12, 10 + seed), tmp_path / f"f{seed}.csv")
        paths.append(str(tmp_path / f"f{seed}.csv"))
    common = ["calibrate", "--data", *paths, "--folds", "2", "--coverage", "0.5"]
    assert main([*common, "--turn-decay", "auto", "--levels", "0.3,0.9", "--out", str(tmp_path / "a.toml")]) == 0
    assert "nominal turn: decay" in capsys.readouterr().out
    spec = TableSpec.from_toml(tmp_path / "a.toml")
    assert abs(spec.forward_parameters().turn_decay - 0.12) <= 0.03
    assert all(dict(f)["turn_decay"] == spec.forward_parameters().turn_decay for f in spec.level_forward)
    assert main([*common, "--turn-decay", "0.2", "--out", str(tmp_path / "b.toml")]) == 0
    assert TableSpec.from_toml(tmp_path / "b.toml").forward_parameters().turn_decay == 0.2
    assert main([*common, "--turn-decay", "auto", "--levels", "auto", "--out", str(tmp_path / "c.toml")]) == 2
    assert main([*common, "--turn-decay", "auto", "--per-horizon-bands", "--out", str(tmp_path / "e.toml")]) == 2
    with pytest.raises(SystemExit) as exc:
        main([*common, "--turn-decay", "1.5", "--out", str(tmp_path / "d.toml")])
    assert exc.value.code == 2

"""Steady bands fitted about the filter's grid point (``calibrate --centre filter``, issue 10)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from premonitor.io.track import Track
from premonitor.models.calibration import filter_centres, flight_steps, window_deviations
from premonitor.table.spec import TableSpec

H = 0.4
STEPS = 15
GRID = np.linspace(-0.6, 0.6, 21)


def _turning_track(seed: int, episodes: int = 30, length: int = 30, speed: float = 18.0) -> Track:
    """Exact CT steps at 0.4 s, a random turn rate held for each episode."""
    rng = np.random.default_rng(seed)
    rates = np.concatenate([np.full(length, rng.uniform(-0.5, 0.5)) for _ in range(episodes)])
    psi = np.concatenate([[0.0], np.cumsum(rates * H)])
    half = 0.5 * rates * H
    step = speed * H * np.sinc(half / np.pi)
    x = np.concatenate([[0.0], np.cumsum(step * np.cos(psi[:-1] + half))])
    y = np.concatenate([[0.0], np.cumsum(step * np.sin(psi[:-1] + half))])
    return Track(H * np.arange(len(x)), x, y, speed * np.cos(psi), speed * np.sin(psi))


def test_filter_centres_take_the_most_likely_grid_point():
    post = np.array([[0.1, 0.7, 0.2], [0.5, 0.2, 0.3], [np.nan, np.nan, np.nan], [0.2, 0.3, 0.5]])
    out = filter_centres(post, np.array([-0.3, 0.0, 0.3]))
    assert out[0] == 0.0 and out[1] == -0.3 and out[3] == 0.3
    assert np.isnan(out[2])
    with pytest.raises(ValueError):
        filter_centres(post, np.array([-0.3, 0.3]))


def test_windows_are_measured_from_the_given_centre():
    """The nearest grid point given as the centre reproduces the default windows exactly; a centre one grid step
    off shifts the first step's turn-rate deviation by that step; a NaN centre drops its window."""
    steps = flight_steps(_turning_track(3), H)
    plain = window_deviations(steps, GRID, STEPS)
    n = steps.speed.size
    last = np.r_[np.nan, steps.turn_rate]          # row i0's last step is i0 - 1
    nearest = np.full(n, np.nan)
    ok = np.isfinite(last)
    nearest[ok] = GRID[np.argmin(np.abs(GRID[None, :] - last[ok][:, None]), axis=1)]
    same = window_deviations(dataclasses.replace(steps, centre=nearest), GRID, STEPS)
    for name in ("turn", "speed", "heading", "distance", "grid_point", "lateral"):
        np.testing.assert_array_equal(getattr(same, name), getattr(plain, name))
    step = GRID[1] - GRID[0]
    shifted = window_deviations(dataclasses.replace(steps, centre=nearest + step), GRID, STEPS)
    np.testing.assert_allclose(shifted.grid_point, plain.grid_point + step)
    signed = np.diff(np.c_[np.zeros(plain.count), plain.heading], axis=1)[:, 0] / H   # Omega_{i0} - Omega_0
    np.testing.assert_allclose(shifted.turn[:, 0], np.abs(signed - step), atol=1e-9)
    dropped = nearest.copy()
    dropped[1:40] = np.nan
    fewer = window_deviations(dataclasses.replace(steps, centre=dropped), GRID, STEPS)
    assert fewer.count == plain.count - 39


def test_calibrate_cli_centre_filter(tmp_path, capsys):
    """``--centre filter`` runs the filter, says so and writes a spec that differs from the default's (the filter
    lags each turn entry, so the deviations from its grid point differ); the default writes the same spec as
    ``--centre nearest``; an unknown choice exits with status 2."""
    from premonitor.cli.main import main
    from premonitor.io.track import write_track
    paths = []
    for seed in range(2):
        write_track(_turning_track(20 + seed), tmp_path / f"f{seed}.csv")
        paths.append(str(tmp_path / f"f{seed}.csv"))
    common = ["calibrate", "--data", *paths, "--folds", "2", "--coverage", "0.8"]
    assert main([*common, "--centre", "filter", "--out", str(tmp_path / "f.toml")]) == 0
    assert "window centres: the filter's most likely grid point" in capsys.readouterr().out
    assert main([*common, "--out", str(tmp_path / "d.toml")]) == 0
    assert main([*common, "--centre", "nearest", "--out", str(tmp_path / "n.toml")]) == 0
    assert (tmp_path / "d.toml").read_text() == (tmp_path / "n.toml").read_text()
    filt, default = TableSpec.from_toml(tmp_path / "f.toml"), TableSpec.from_toml(tmp_path / "d.toml")
    assert filt.forward_parameters() != default.forward_parameters()
    with pytest.raises(SystemExit) as exc:
        main([*common, "--centre", "mean", "--out", str(tmp_path / "x.toml")])
    assert exc.value.code == 2

"""Shapes, polygon well-formedness, argument checks and the ``premonitor reach`` CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from premonitor.cli.main import main
from premonitor.models import CTForwardModel, DubinsForwardModel
from premonitor.reachability import ReachConfig, compute_reach_sets, interval_reach, polygon_area


def test_shapes_and_polygons():
    fm = CTForwardModel()
    speed = np.array([0.0, 10.0, 29.9])
    sets = compute_reach_sets(fm, speed, speed + 0.1, np.array([[0.0], [0.3], [-0.3]]), 15, 0.4, degree=2, split=2)
    B, N, P, V, _ = sets.vertices.shape
    assert (B, N, P) == (3, 15, 2) and V == 2 * ReachConfig().max_generators
    assert sets.vertices.dtype == np.float64 and np.all(np.isfinite(sets.vertices))
    assert sets.hull_low.shape == (3, 15, 4) and sets.input_low.shape == (3, 15, 1)
    assert np.all(sets.hull_low <= sets.hull_high)
    v = sets.vertices
    assert np.all(polygon_area(v) > 0)  # counter-clockwise
    # convex: every turn non-negative (zero for the repeated padding vertices)
    e = np.roll(v, -1, axis=-2) - v
    turn = e[..., 0] * np.roll(e, -1, axis=-2)[..., 1] - e[..., 1] * np.roll(e, -1, axis=-2)[..., 0]
    scale = np.abs(e).sum(axis=-1).max(axis=-1, keepdims=True) ** 2
    assert np.all(turn >= -1e-12 * scale)
    # no two consecutive distinct vertices coincide except the trailing padding copies of the last one
    same = np.all(v[..., 1:, :] == v[..., :-1, :], axis=-1)
    first_pad = np.argmax(np.concatenate([same, np.ones(same.shape[:-1] + (1,), bool)], axis=-1), axis=-1)
    idx = np.arange(V - 1)
    assert np.all(same[idx >= first_pad[..., None]] | (idx[None, None, None] < first_pad[..., None])[idx >= first_pad[..., None]])


def test_mixed_batch_matches_single_cells():
    fm = CTForwardModel()
    speed = np.array([5.0, 20.0])
    both = compute_reach_sets(fm, speed, speed + 0.1, np.array([[0.1], [-0.2]]), 10, 0.4)
    one = compute_reach_sets(fm, speed[1:], speed[1:] + 0.1, np.array([[-0.2]]), 10, 0.4)
    np.testing.assert_allclose(both.hull_low[1], one.hull_low[0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(both.hull_high[1], one.hull_high[0], rtol=1e-9, atol=1e-9)


def test_workers_and_chunks_give_same_sets():
    fm = CTForwardModel()
    speed = np.linspace(0, 29, 8)
    u = np.linspace(-0.3, 0.3, 8)[:, None]
    a = compute_reach_sets(fm, speed, speed + 0.1, u, 6, 0.4)
    b = compute_reach_sets(fm, speed, speed + 0.1, u, 6, 0.4, config=ReachConfig(chunk_size=3, workers=2))
    np.testing.assert_allclose(a.vertices, b.vertices, rtol=1e-12, atol=1e-12)


def test_tm_never_looser_than_interval_hull():
    fm = CTForwardModel()
    tm = compute_reach_sets(fm, [20.0], [20.1], [[0.1]], 15, 0.4)
    iv = interval_reach(fm, [20.0], [20.1], [[0.1]], 15, 0.4)
    assert np.all(tm.hull_low >= iv.hull_low) and np.all(tm.hull_high <= iv.hull_high)


@pytest.mark.parametrize("kwargs", [dict(degree=0), dict(degree=4), dict(split=0), dict(steps=0), dict(h=-1.0),
                                    dict(h=float("nan"))])
def test_invalid_arguments(kwargs):
    fm = CTForwardModel()
    args = dict(steps=5, h=0.4, degree=2, split=1)
    args.update(kwargs)
    with pytest.raises(ValueError):
        compute_reach_sets(fm, [1.0], [1.1], [[0.0]], **args)


def test_invalid_cells():
    fm = CTForwardModel()
    with pytest.raises(ValueError):
        compute_reach_sets(fm, [np.nan], [1.0], [[0.0]], 5, 0.4)
    with pytest.raises(ValueError):
        compute_reach_sets(fm, [2.0], [1.0], [[0.0]], 5, 0.4)


def test_dubins_runs():
    fm = DubinsForwardModel()
    sets = compute_reach_sets(fm, [3.0], [3.1], [[0.1, -0.2]], 5, 0.4, degree=3)
    assert sets.vertices.shape[:2] == (1, 5) and sets.input_low.shape == (1, 5, 2)


def test_cli_json(capsys):
    assert main(["reach", "--model", "ct", "--speed", "20", "--turn-rate", "0.1", "--steps", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["steps"]) == 4 and out["parameters"]["disturbance_half_widths"] == [0.3, 0.3, 0.045]
    poly = np.array(out["steps"][3]["polygons"][0])
    assert poly.shape[1] == 2 and polygon_area(poly) > 0


def test_cli_text(capsys):
    assert main(["reach", "--speed", "5", "--steps", "2", "--degree", "1", "--split", "2"]) == 0
    text = capsys.readouterr().out
    assert "step  2" in text and "polygon 1" in text


@pytest.mark.parametrize("argv", [["--speed", "-1"], ["--speed", "nan"], ["--speed", "5", "--degree", "0"],
                                  ["--speed", "5", "--turn-rate", "inf"], ["--speed", "5", "--steps", "0"]])
def test_cli_errors(argv, capsys):
    assert main(["reach", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]

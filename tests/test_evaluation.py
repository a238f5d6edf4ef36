"""The Section VI evaluation protocol (premonitor.evaluation) on small synthetic data."""

import csv
import json
import math

import numpy as np
import pytest

from premonitor.cli.main import main
from premonitor.evaluation.pipeline import evaluate
from premonitor.evaluation.protocol import (CURVED, STRAIGHT, ProtocolConfig, draw_segments, find_candidates,
                                            ground_truth, load_tracks, place_obstacles, prepare_segments)
from premonitor.evaluation.report import TABLE1_COLUMNS
from premonitor.io.errors import InputError
from premonitor.io.track import Track, write_track


@pytest.fixture(scope="module")
def small_table(small_ct_table_path):
    return small_ct_table_path                 # the session's small-ct table (conftest), speeds 5-25 m/s


def path_track(heading_rate, speed=15.0, duration=60.0, dt=0.2, heading0=0.0, name="synthetic"):
    """Track with heading rate ``heading_rate(t)`` (rad/s), constant speed, integrated finely."""
    fine = 0.01
    t = np.arange(0.0, duration + 1e-9, fine)
    psi = heading0 + np.concatenate([[0.0], np.cumsum([heading_rate(s) * fine for s in t[:-1]])])
    vx, vy = speed * np.cos(psi), speed * np.sin(psi)
    x = np.concatenate([[0.0], np.cumsum(vx[:-1] * fine)])
    y = np.concatenate([[0.0], np.cumsum(vy[:-1] * fine)])
    step = int(round(dt / fine))
    sl = slice(None, None, step)
    n = len(t[sl])
    return Track(t[sl], x[sl], y[sl], vx[sl], vy[sl], np.full(n, 0.3), np.full(n, 0.2), name=name)


def straight_then_turn(t):
    return 0.0 if t < 20.0 else 0.25


def write_tracks(tmp_path):
    files = []
    for name, rate in (("straight", lambda t: 0.0), ("turning", straight_then_turn)):
        path = tmp_path / f"{name}.csv"
        write_track(path_track(rate, name=name), path)
        files.append(path)
    return files


# ------------------------------------------------------------------ segments
def test_classification_straight_and_curved(tmp_path):
    cfg = ProtocolConfig()
    tracks = load_tracks(write_tracks(tmp_path))
    assert all(abs(np.diff(t.t) - 0.4).max() < 1e-9 for t in tracks)   # resampled to h
    cands = find_candidates(tracks, cfg)
    straight = [c for c in cands if c.track_index == 0]
    assert straight and all(c.kind == STRAIGHT for c in straight)
    # 8 s history before, 6 s after: first t0 = 8 s, last = 60 - 6 s
    assert min(c.t0 for c in straight) == pytest.approx(8.0) and max(c.t0 for c in straight) == pytest.approx(54.0)
    turning = [c for c in cands if c.track_index == 1]
    for c in turning:
        change = math.degrees(c.heading_change)
        if c.t0 + 6.0 <= 20.0:
            assert c.kind == STRAIGHT and change < 1.0
        elif c.t0 >= 20.0:
            assert c.kind == CURVED and change == pytest.approx(math.degrees(0.25 * 6.0), abs=1.0)
        assert change <= 10.0 or change >= 30.0   # the grey band is not used
    assert any(c.kind == CURVED for c in turning)


def test_segments_skip_gaps_and_nan(tmp_path):
    tr = path_track(lambda t: 0.0, dt=0.4, duration=40.0)
    x = tr.x.copy()
    x[50] = np.nan                                   # t = 20 s
    cfg = ProtocolConfig()
    cands = find_candidates([Track(tr.t, x, tr.y, tr.vx, tr.vy, name="gap")], cfg)
    for c in cands:
        assert not (c.i0 - cfg.history_steps <= 50 <= c.i0 + cfg.max_steps)
    assert cands


def test_draw_is_seeded_and_balanced(tmp_path):
    tracks = load_tracks(write_tracks(tmp_path))
    cands = find_candidates(tracks, ProtocolConfig())
    a = draw_segments(cands, ProtocolConfig(segments=10, seed=3))
    b = draw_segments(cands, ProtocolConfig(segments=10, seed=3))
    c = draw_segments(cands, ProtocolConfig(segments=10, seed=4))
    assert a == b and a != c
    assert sum(s.kind == STRAIGHT for s in a) == 5 and sum(s.kind == CURVED for s in a) == 5
    assert len({(s.track_index, s.i0) for s in a}) == 10   # without replacement
    everything = draw_segments(cands, ProtocolConfig(segments=100000))
    assert len(everything) == len(cands)                   # fewer candidates: all of them


# ------------------------------------------------------------------ obstacles and ground truth
def test_obstacle_distances_and_sides():
    cfg = ProtocolConfig()
    tr = path_track(straight_then_turn, dt=0.4)
    i0 = int(round(22.0 / 0.4))
    sides = np.where(np.arange(21).reshape(3, 7) % 2 == 0, 1.0, -1.0)
    placed = place_obstacles(tr, i0, cfg, sides)
    assert len(placed.obstacles) == 21
    for j, n in enumerate(cfg.horizon_steps):
        ref = np.array([tr.x[i0 + n], tr.y[i0 + n]])
        heading = np.array([tr.vx[i0 + n], tr.vy[i0 + n]]) / np.hypot(tr.vx[i0 + n], tr.vy[i0 + n])
        for k, d in enumerate(cfg.distances):
            c = placed.centres[j, k]
            off = c - ref
            assert np.hypot(*off) == pytest.approx(d, abs=1e-9)
            assert abs(off @ heading) < 1e-9                       # perpendicular to the direction of travel
            if d > 0:
                cross = heading[0] * off[1] - heading[1] * off[0]  # > 0: left
                assert np.sign(cross) == sides[j, k]
            poly = placed.obstacles.obstacles[placed.index(j, k)]
            assert np.ptp(poly.vertices[:, 0]) == pytest.approx(5.0) and np.ptp(poly.vertices[:, 1]) == pytest.approx(5.0)
            assert poly.centroid == pytest.approx(c)
    at, within = ground_truth(tr, i0, cfg, placed)
    assert at[:, 0].all() and not at[:, 1:].any()


def test_ground_truth_comes_from_the_track_not_the_distance():
    """A U-turn of radius 5 m: the obstacle 10 m left of the 6 s position sits on the earlier path."""
    speed, radius = 6.0, 5.0
    rate = speed / radius

    def heading_rate(t):
        return rate if 10.0 <= t < 10.0 + math.pi / rate else 0.0

    tr = path_track(heading_rate, speed=speed, duration=30.0, dt=0.4)
    cfg = ProtocolConfig()
    i0 = int(round(8.0 / 0.4))                 # 12 m before the turn: 6 s later on the way back
    sides = np.ones((3, 7))                    # all on the left
    placed = place_obstacles(tr, i0, cfg, sides)
    at, within = ground_truth(tr, i0, cfg, placed)
    j6, k10 = 2, 1
    assert not at[j6, k10]                     # the 6 s position is 10 m away
    assert within[j6, k10]                     # ... but the path ran through the obstacle on the way
    assert at[:, 0].all() and within[:, 0].all()
    assert not within[:, 2:].any()
    # on the right instead: nothing there
    placed_r = place_obstacles(tr, i0, cfg, -sides)
    _, within_r = ground_truth(tr, i0, cfg, placed_r)
    assert not within_r[j6, k10]


# ------------------------------------------------------------------ end to end
def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_evaluate_writes_outputs_and_is_deterministic(tmp_path, small_table):
    files = write_tracks(tmp_path)
    cfg = ProtocolConfig(segments=6, seed=1)
    s1 = evaluate(files, tmp_path / "a", cfg, table=str(small_table), log=lambda m: None, label="synthetic")
    for name in ("table1.csv", "table1.md", "table2.md", "summary.json", "fig4.png", "fig2.png"):
        assert (tmp_path / "a" / name).stat().st_size > 0
    rows = _read_csv(tmp_path / "a" / "table1.csv")
    assert list(rows[0]) == TABLE1_COLUMNS
    assert len(rows) == 2 * 3 * 2 * 7
    at0 = [r for r in rows if r["question"] == "at_horizon" and float(r["distance_m"]) == 0.0]
    assert all(r["ground_truth"] == "COLLISION" for r in at0)
    paper_row = next(r for r in rows if r["question"] == "at_horizon" and r["horizon_s"] == "4.0"
                     and r["trajectory_type"] == "straight" and float(r["distance_m"]) == 20.0)
    assert float(paper_row["paper_reach_accuracy"]) == 0.66
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["segments_used"] == {"straight": 3, "curved": 3}
    assert summary["t0_status"]["reach"] == {"OK": 6}
    assert summary["monitor"]["epsilon"] == 0.3 and summary["monitor"]["threshold"] == 0.95
    assert summary["monitor"]["samples_per_point"] == 100
    assert summary["software"]["numpy"] == np.__version__          # what made these numbers
    t2 = summary["table2"]
    assert set(t2["prediction_per_horizon"]) == {"2", "4", "6"}
    assert t2["prediction_per_horizon"]["2"]["reach"]["n"] == 6
    assert t2["precompute"]["per_set"][0]["seconds_per_set"] > 0
    # synthetic constant turns inside the model: the reach bound misses no collision at the horizon
    assert all(int(r["reach_fn"]) == 0 for r in at0)
    # same seed, same numbers
    evaluate(files, tmp_path / "b", cfg, table=str(small_table), log=lambda m: None, figures=False)
    assert (tmp_path / "a" / "table1.csv").read_text() == (tmp_path / "b" / "table1.csv").read_text()
    s2 = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s2["segments"] == summary["segments"]
    assert s1["table1"] == s2["table1"]


def test_cli_evaluate(tmp_path, small_table, capsys):
    files = write_tracks(tmp_path)
    code = main(["evaluate", "--data", *map(str, files), "--segments", "4", "--table", str(small_table),
                 "--horizons", "2,4", "--no-figures", "--out", str(tmp_path / "out")])
    assert code == 0
    rows = _read_csv(tmp_path / "out" / "table1.csv")
    assert {r["horizon_s"] for r in rows} == {"2.0", "4.0"}
    assert "false negatives" in capsys.readouterr().out


@pytest.mark.parametrize("case", ["missing", "unreadable", "short", "none", "badhorizon"])
def test_cli_bad_inputs_one_line_error(tmp_path, small_table, capsys, case):
    args = ["evaluate", "--table", str(small_table), "--out", str(tmp_path / "o"), "--data"]
    if case == "missing":
        args.append(str(tmp_path / "nope.csv"))
    elif case == "unreadable":
        p = tmp_path / "junk.csv"
        p.write_text("hello,world\n1,2\n")
        args.append(str(p))
    elif case == "short":
        p = tmp_path / "short.csv"
        write_track(path_track(lambda t: 0.0, duration=10.0), p)
        args.append(str(p))
    elif case == "none":
        d = tmp_path / "empty"
        d.mkdir()
        args.append(str(d))
    else:
        p = tmp_path / "s.csv"
        write_track(path_track(lambda t: 0.0), p)
        args += [str(p), "--horizons", "2.1"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("premonitor evaluate: error:") and "\n" not in err


def test_load_tracks_refuses_nothing():
    with pytest.raises(InputError):
        load_tracks([])


def test_prepare_segments_sides_are_seeded(tmp_path):
    tracks = load_tracks(write_tracks(tmp_path))
    cands = find_candidates(tracks, ProtocolConfig())
    cfg = ProtocolConfig(segments=8, seed=5)
    segs = draw_segments(cands, cfg)
    a = prepare_segments(tracks, segs, cfg)
    b = prepare_segments(tracks, segs, cfg)
    assert all(np.array_equal(x.obstacles.sides, y.obstacles.sides) for x, y in zip(a, b))
    sides = np.concatenate([x.obstacles.sides.ravel() for x in a])
    assert set(np.unique(sides)) == {-1.0, 1.0}


def test_reach_bound_52_is_at_least_the_sampling_estimate():
    from premonitor.evaluation.example52 import reach_bound_52, run_example_52
    result = run_example_52(100, 0)
    bound, verts, weights = reach_bound_52(result)
    left_out = result.posterior[result.posterior < 1e-4].sum()
    assert 0.0 <= bound <= 1.0
    assert bound + left_out >= result.sampling_probability
    assert verts.ndim == 3 and verts.shape[-1] == 2 and len(weights) == len(verts)

"""Command line: replay output, one-line errors with exit code 2, --help everywhere, examples."""

import json
import subprocess
import sys

import pytest

from conftest import constant_turn_track
from premonitor.cli.main import SUBCOMMANDS, main
from premonitor.io.track import write_track


# the command line's main in process (conftest.cli): what a command answers; the robustness script and
# tests/test_reliability_cli.py start real processes for the process itself (signals, pipes, closed outputs)


@pytest.fixture
def files(tmp_path):
    track, states = constant_turn_track(0.0, speed=15.0, steps=30, sigma_position=0.3, sigma_velocity=0.1, seed=2)
    write_track(track, tmp_path / "track.csv")
    s = states[25]
    (tmp_path / "obs.toml").write_text(
        f'[[obstacle]]\nname = "ahead"\ntype = "box"\nxmin = {s[0] - 2.5}\nxmax = {s[0] + 2.5}\n'
        f'ymin = {s[2] - 2.5}\nymax = {s[2] + 2.5}\n'
        '[[obstacle]]\nname = "tri"\ntype = "polygon"\nvertices = [[0, 500], [10, 500], [5, 510]]\n')
    return tmp_path


def test_replay_writes_one_json_object_per_tick(cli, files):
    out = files / "ticks.jsonl"
    proc = cli("replay", str(files / "track.csv"), "--obstacles", str(files / "obs.toml"), "--jsonl", str(out),
                "--samples", "20")
    assert proc.returncode == 0, proc.stderr
    ticks = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(ticks) == 30
    assert ticks[0]["status"] == "RESET" and ticks[1]["status"] == "OK"
    assert ticks[20]["obstacles"] == ["ahead", "tri"] and ticks[20]["horizons"] == [2.0, 4.0, 6.0]
    assert ticks[20]["alarm"][0][0] is True      # 5 steps before reaching "ahead"
    assert not any(a[1] for a in ticks[20]["alarm"])
    summary = json.loads(proc.stdout)
    assert summary["ticks"] == 30


def test_replay_to_stdout_keeps_summary_on_stderr(cli, files):
    proc = cli("replay", str(files / "track.csv"), "--obstacles", str(files / "obs.toml"), "--jsonl", "-",
                "--samples", "5", "--horizons", "2")
    assert proc.returncode == 0
    lines = proc.stdout.splitlines()
    assert len(lines) == 30 and all(json.loads(l)["horizons"] == [2.0] for l in lines)
    assert "status_counts" in proc.stderr


@pytest.mark.parametrize("content,words", [
    ("t,x,y,vx\n0,0,0,1\n", "missing column(s) vy"),
    ("t,x,y,vx,vy\n0,0,0,1,0\n0.4,abc,0,1,0\n", ":3: column 'x'"),
    ("t,x,y,vx,vy\n0,0,0,1\n", ":2: expected 5 fields"),
    ("", "empty file"),
])
def test_bad_track_is_one_line_error_exit_2(cli, files, content, words):
    bad = files / "bad.csv"
    bad.write_text(content)
    proc = cli("replay", str(bad), "--obstacles", str(files / "obs.toml"))
    assert proc.returncode == 2
    assert words in proc.stderr and str(bad) in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


@pytest.mark.parametrize("content,words", [
    ('[[obstacle]]\ntype = "box"\nxmin = 0\nxmax = 1\nymin = 0\n', "needs ymax"),
    ('[[obstacle]]\ntype = "polygon"\nvertices = [[0, 0], [4, 0], [1, 1], [0, 4]]\n', "not convex"),
    ("[[obstacle]\n", "invalid TOML"),
    ('[[obstacle]]\ntype = "box"\nxmin = nan\nxmax = 1\nymin = 0\nymax = 1\n', "finite"),
])
def test_bad_obstacles_are_one_line_errors(cli, files, content, words):
    bad = files / "bad.toml"
    bad.write_text(content)
    proc = cli("replay", str(files / "track.csv"), "--obstacles", str(bad))
    assert proc.returncode == 2 and words in proc.stderr and "Traceback" not in proc.stderr


def test_geojson_obstacles(cli, files):
    (files / "obs.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "g"},
         "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [5, 0], [5, 5], [0, 5], [0, 0]]]}}]}))
    proc = cli("replay", str(files / "track.csv"), "--obstacles", str(files / "obs.geojson"), "--samples", "5",
                "--obstacle-crs", "local", "--jsonl", "-")
    assert proc.returncode == 0 and json.loads(proc.stdout.splitlines()[0])["obstacles"] == ["g"]


def test_bad_horizons_and_missing_table(cli, files):
    proc = cli("replay", str(files / "track.csv"), "--obstacles", str(files / "obs.toml"), "--horizons", "2,x")
    assert proc.returncode == 2 and "--horizons" in proc.stderr
    proc = cli("replay", str(files / "track.csv"), "--obstacles", str(files / "obs.toml"), "--horizons", "2.1")
    assert proc.returncode == 2 and "whole number" in proc.stderr
    proc = cli("replay", str(files / "track.csv"), "--obstacles", str(files / "obs.toml"), "--method", "reach")
    assert proc.returncode == 2 and "--table" in proc.stderr
    proc = cli("replay", str(files / "track.csv"), "--obstacles", str(files / "obs.toml"), "--method", "reach",
                "--table", str(files / "nope.npz"))
    assert proc.returncode == 2 and "not found" in proc.stderr


def test_nan_rows_are_skipped_not_safe(cli, files):
    text = (files / "track.csv").read_text().splitlines()
    header, rows = text[0], text[1:]
    fields = rows[10].split(",")
    fields[1] = "nan"
    rows[10] = ",".join(fields)
    rows.insert(12, rows[11])  # a repeated timestamp
    (files / "holes.csv").write_text("\n".join([header] + rows) + "\n")
    proc = cli("replay", str(files / "holes.csv"), "--obstacles", str(files / "obs.toml"), "--jsonl", "-",
                "--samples", "5")
    ticks = [json.loads(l) for l in proc.stdout.splitlines()]
    assert ticks[10]["status"] == "SKIPPED" and ticks[10]["probability"] is None and ticks[10]["alarm"] is None
    assert ticks[12]["status"] == "SKIPPED" and "repeated" in ticks[12]["reason"]
    assert ticks[11]["status"] == "OK"


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    assert "usage: premonitor" in capsys.readouterr().out


def test_example_dubins_prints_posterior_and_probability(cli, tmp_path):
    proc = cli("example", "dubins", "--figure", str(tmp_path / "fig.png"))
    assert proc.returncode == 0, proc.stderr
    assert "posterior support" in proc.stdout and "sampling probability" in proc.stdout
    prob = float(proc.stdout.split("sampling probability ")[1].split()[0])
    assert 0.0 < prob < 0.2
    assert (tmp_path / "fig.png").stat().st_size > 10_000


def test_demo_replays_the_bundled_flight_on_the_reach_table(tmp_path):
    import os
    env = dict(os.environ, PREMONITOR_CACHE=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-m", "premonitor.cli.main", "demo", "--figure", str(tmp_path / "d.png")],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "331 measurements" in proc.stdout and "predictor reach" in proc.stdout
    rows = [l.split() for l in proc.stdout.splitlines() if l.strip().startswith(("2.0 s", "4.0 s", "6.0 s"))]
    assert len(rows) == 3
    flagged_6s = int(rows[2][2])
    assert flagged_6s == 6  # every on-path obstacle flagged 6 s ahead
    assert (tmp_path / "d.png").stat().st_size > 50_000
    assert list((tmp_path / "cache").glob("paper-ct-*.npz"))


def test_precompute_prints_the_checksum_and_the_versions_that_made_it(tmp_path, capsys):
    """A rebuilt table's checksum can differ under other numerical libraries; the output names them."""
    import numpy as np

    from premonitor.table import load_table
    assert main(["precompute", "--preset", "small-ct", "--out", str(tmp_path / "t.npz"), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert f"checksum sha256 {load_table(tmp_path / 't.npz').checksum()}" in text
    built = next(line for line in text.splitlines() if line.startswith("built with "))
    assert f"numpy {np.__version__}" in built and "python " in built and "scipy " in built

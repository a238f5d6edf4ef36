"""Issue 13 items 3-10: garbage measurements, closed/full outputs, huge fields, streaming, signals, argv."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from premonitor.cli.main import main
from premonitor.estimation.base import FilterEvent
from premonitor.geometry.obstacles import ObstacleSet, box
from premonitor.monitor.base import Status
from premonitor.monitor.factory import MonitorSettings, build_monitor

SRC = str(Path(__file__).parents[1] / "src")
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")]))
CMD = [sys.executable, "-m", "premonitor.cli.main"]
DEADLINE = 60.0


def _track_rows(n=40, speed=15.0):
    return [(0.4 * i, speed * 0.4 * i, 0.0, speed, 0.0) for i in range(n)]


def _write_csv(path: Path, rows) -> Path:
    path.write_text("t,x,y,vx,vy\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    return path


@pytest.fixture
def files(tmp_path):
    _write_csv(tmp_path / "track.csv", _track_rows())
    (tmp_path / "obs.toml").write_text('[[obstacle]]\nname = "wall"\nxmin = 200\nxmax = 210\nymin = -5\nymax = 5\n')
    return tmp_path


def _replay(files, *extra, track="track.csv", **kw):
    return subprocess.run([*CMD, "replay", str(files / track), "--obstacles", str(files / "obs.toml"),
                           "--samples", "5", *extra], capture_output=True, text=True, env=ENV, timeout=300, **kw)


def _replay_here(cli, files, *extra, track="track.csv"):
    """:func:`_replay` through the command line's main in this process (conftest.cli): for what the command
    answers; the process itself (signals, pipes, closed stdout, memory) takes :func:`_replay`."""
    return cli("replay", files / track, "--obstacles", files / "obs.toml", "--samples", "5", *extra)


# ------------------------------------------------------------------ item 3: garbage measurements

@pytest.mark.parametrize("method", ["sampling", "reach"])
@pytest.mark.parametrize("column,value", [("x", 1e308), ("y", -1e308), ("vx", 1e308), ("vy", 1e300),
                                          ("x", 1e9)])
def test_non_physical_measurement_is_never_a_prediction(files, capsys, method, column, value):
    """The CLI's ``replay`` (its ``main``, in this process: the subprocess start adds nothing to this check; the
    robustness script runs such rows through a real subprocess) never predicts from the non-physical rows."""
    rows = [list(r) for r in _track_rows()]
    k = ("t", "x", "y", "vx", "vy").index(column)
    for i in (0, 10, 11, 25):
        rows[i][k] = value
    _write_csv(files / "bad.csv", rows)
    extra = ["--method", method] + (["--table", str(_small_table(files.parent))] if method == "reach" else [])
    code = main(["replay", str(files / "bad.csv"), "--obstacles", str(files / "obs.toml"), "--samples", "5",
                 "--jsonl", "-", *extra])
    out, err = capsys.readouterr()
    assert code == 0, err
    ticks = [json.loads(line) for line in out.splitlines()]
    for i in (0, 10, 11, 25):
        assert ticks[i]["status"] in ("SKIPPED", "UNKNOWN"), ticks[i]
        assert ticks[i]["probability"] is None and ticks[i]["alarm"] is None
        assert "non-physical" in ticks[i]["reason"]
    assert ticks[12]["status"] in ("OK", "RESET") and ticks[30]["status"] == "OK"  # the good rows go on


_TABLE = {}


def _small_table(root: Path) -> Path:
    if "path" not in _TABLE:
        from premonitor.table import precompute, preset, save_table
        path = root / "small-ct-reliability.npz"
        save_table(precompute(preset("small-ct"), workers=1), path)
        _TABLE["path"] = path
    return _TABLE["path"]


def test_non_finite_residual_is_skipped_not_a_model_mismatch():
    obstacles = ObstacleSet((box(200, 210, -5, 5, "wall"),))
    monitor = build_monitor(obstacles, MonitorSettings(samples_per_point=5))
    assert monitor.update(0.0, 0.0, 0.0, 15.0, 0.0).status is Status.RESET
    # a tiny but positive sigma: the residual over it overflows to inf
    result = monitor.update(0.4, 6.0, 0.0, 15.0, 0.0, sigma_position=1e-300, sigma_velocity=1e-300)
    assert result.status is Status.SKIPPED and result.probability is None and "non-finite residual" in result.reason
    update = monitor.filter.update(0.8, np.array([1e308, 15.0, 0.0, 0.0]))
    assert update.event is FilterEvent.SKIPPED_NONFINITE
    assert monitor.update(0.8, 12.0, 0.0, 15.0, 0.0).status is Status.OK  # the anchor was kept


# --------------------------------------------------------------- item 4: stdout closed (>&-)

def test_closed_stdout_is_an_error_not_a_silent_success(files):
    cmd = " ".join([*CMD, "replay", str(files / "track.csv"), "--obstacles", str(files / "obs.toml"),
                    "--samples", "5", "--jsonl", "-"])
    proc = subprocess.run(f"{cmd} >&-", shell=True, capture_output=False, stderr=subprocess.PIPE, text=True,
                          env=ENV, timeout=300)
    assert proc.returncode == 2 and "standard output is closed" in proc.stderr


# --------------------------------------------------------------- item 5: a field over 128 KB

@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_huge_field_is_a_one_line_error(cli, files, suffix):
    if suffix == ".csv":
        (files / "big.csv").write_text("t,x,y,vx,vy\n0,0,0,1,0\n0.4," + "1" * 200_000 + ",0,1,0\n")
    else:
        (files / "big.jsonl").write_text('{"t":0,"x":0,"y":0,"vx":1,"vy":0}\n{"t":0.4,"x":"' + "1" * 200_000
                                         + 'x","y":0,"vx":1,"vy":0}\n')
    proc = cli("replay", files / ("big" + suffix), "--obstacles", files / "obs.toml", "--samples", "5")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"big{suffix}:3" in proc.stderr or f"big{suffix}:2" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and len(proc.stderr) < 500


def test_huge_field_in_a_flight_log_csv_is_an_input_error(tmp_path):
    from premonitor.io._common import read_csv_table
    from premonitor.io.errors import InputError
    (tmp_path / "log.csv").write_text("a,b\n1," + "2" * 200_000 + "\n")
    with pytest.raises(InputError, match="longer than"):
        read_csv_table(tmp_path / "log.csv")


# ------------------------------------------------------- item 6: streaming, records written early

def test_replay_writes_records_before_the_end_of_the_track(files):
    """The track is a FIFO held open: records must appear while the writer still holds it."""
    fifo = files / "live.csv"
    os.mkfifo(fifo)
    out = files / "ticks.jsonl"
    proc = subprocess.Popen([*CMD, "replay", str(fifo), "--obstacles", str(files / "obs.toml"), "--samples", "5",
                             "--jsonl", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV)
    try:
        with open(fifo, "w") as writer:
            writer.write("t,x,y,vx,vy\n")
            # more than one chunk of rows (cheap: NaN rows are skipped), then wait with the file still open
            from premonitor.io.track import CHUNK_ROWS
            rows = [(0.4 * i, 0.0, 0.0, float("nan"), 0.0) for i in range(CHUNK_ROWS + 10)]
            writer.write("".join(f"{t!r},{x!r},{y!r},{vx!r},{vy!r}\n" for t, x, y, vx, vy in rows))
            writer.flush()
            end = time.monotonic() + DEADLINE
            while not (out.exists() and out.stat().st_size > 0):
                assert proc.poll() is None, proc.communicate()
                assert time.monotonic() < end, "no record written while the track was still open"
                time.sleep(0.05)
        assert proc.wait(timeout=DEADLINE) == 0, proc.communicate()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert out.read_text().count("\n") == CHUNK_ROWS + 10


def test_bad_last_row_keeps_the_records_before_it(cli, files):
    rows = _track_rows(30)
    _write_csv(files / "cut.csv", rows)
    with open(files / "cut.csv", "a") as f:
        f.write("12.0,1.0,2.0\n")
    out = files / "ticks.jsonl"
    proc = _replay_here(cli, files, "--jsonl", str(out), track="cut.csv")
    assert proc.returncode == 2 and "cut.csv:32: expected 5 fields, found 3" in proc.stderr
    assert [json.loads(line)["index"] for line in out.read_text().splitlines()] == list(range(30))
    summary = json.loads(proc.stdout)                  # the rows before the bad one are summarised too
    assert summary["ticks"] == 30 and summary["stopped_by"] == "input error"
    assert proc.stderr.count("\n") == 1               # and the error stays one line


def test_chunked_reader_equals_whole_reader(tmp_path):
    from premonitor.io.track import iter_track_chunks, read_track
    rows = [(0.1 * i, np.sin(i), np.cos(i), 1.0 + i, -i) for i in range(1000)]
    path = _write_csv(tmp_path / "t.csv", rows)
    whole = read_track(path)
    chunks = list(iter_track_chunks(path, chunk_rows=97))
    assert [len(c) for c in chunks] == [97] * 10 + [30]
    for j, c in enumerate(("t", "x", "y", "vx", "vy")):
        assert np.array_equal(np.concatenate([getattr(k, c) for k in chunks]), getattr(whole, c))
        assert np.array_equal(getattr(whole, c), np.array([r[j] for r in rows], dtype=float))


# ------------------------------------------------------------------ item 7: errors name the file/port

def test_full_disk_names_the_file(cli, files):
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    proc = _replay_here(cli, files, "--jsonl", "/dev/full")
    assert proc.returncode == 2 and "/dev/full" in proc.stderr and "No space left" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_port_in_use_names_the_port(files, capsys):
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    port = taken.getsockname()[1]
    try:
        code = main(["live", f"udpin:127.0.0.1:{port}", "--obstacles", str(files / "obs.toml"), "--quiet",
                     "--max-seconds", "0.2"])
    finally:
        taken.close()
    err = capsys.readouterr().err
    assert code == 2 and f"127.0.0.1:{port}" in err and "in use" in err


# ----------------------------------------------------------------- item 8: a closed pipe is quiet

def test_replay_into_head_is_quiet(files):
    rows = _track_rows(3000)
    _write_csv(files / "long.csv", rows)
    cmd = " ".join([*CMD, "replay", str(files / "long.csv"), "--obstacles", str(files / "obs.toml"),
                    "--samples", "2", "--horizons", "2", "--jsonl", "-"])
    proc = subprocess.run(["bash", "-c", f"{cmd} | head -1; echo rc=${{PIPESTATUS[0]}} >&2"],
                          capture_output=True, text=True, env=ENV, timeout=300)
    assert json.loads(proc.stdout)["index"] == 0
    err = proc.stderr.strip().splitlines()
    assert err == ["rc=141"], proc.stderr


def test_live_into_head_is_quiet(files):
    from premonitor.live import encode_local_position_ned
    cmd = " ".join([*CMD, "live", "udpin:127.0.0.1:0", "--obstacles", str(files / "obs.toml"),
                    "--samples", "2", "--horizons", "2", "--quiet"])
    proc = subprocess.Popen(["bash", "-c", f"{cmd} | head -1 >/dev/null; echo rc=${{PIPESTATUS[0]}} >&2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        line = proc.stderr.readline()
        assert "listening on udpin:" in line, line
        port = int(line.rsplit(":", 1)[1])
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        end = time.monotonic() + DEADLINE
        i = 0
        while proc.poll() is None and time.monotonic() < end:
            sock.sendto(encode_local_position_ned(1, 400 * i, 0.0, 15.0 * 0.4 * i, 0.0, 15.0, sequence=i % 256),
                        ("127.0.0.1", port))
            i += 1
            time.sleep(0.01)
        sock.close()
        rest = proc.stderr.read()
        assert proc.wait(timeout=DEADLINE) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rest.strip().splitlines()[-1] == "rc=141", rest
    assert "Exception" not in rest and "BrokenPipe" not in rest and "Traceback" not in rest, rest


# --------------------------------------------------------------------------- item 9: SIGTERM

def test_replay_sigterm_flushes_complete_records_and_exits_cleanly(files):
    _write_csv(files / "long.csv", _track_rows(5000))
    out = files / "ticks.jsonl"
    proc = subprocess.Popen([*CMD, "replay", str(files / "long.csv"), "--obstacles", str(files / "obs.toml"),
                             "--samples", "50", "--jsonl", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        end = time.monotonic() + DEADLINE
        while not (out.exists() and out.stat().st_size > 0):
            assert proc.poll() is None and time.monotonic() < end, proc.communicate()
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=DEADLINE)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    summary = json.loads(stdout)
    assert summary["stopped_by"] == "signal"
    text = out.read_text()
    assert text.endswith("\n")
    records = [json.loads(line) for line in text.splitlines()]
    assert 0 < len(records) == summary["ticks"] < 5000
    assert [r["index"] for r in records] == list(range(len(records)))


# ---------------------------------------------------------------------- item 10: -1e-12 parses

@pytest.mark.parametrize("value", ["-1e-12", "-1E-3", "-2.5e+0", "-.5e-1"])
def test_negative_scientific_notation_parses(value, capsys):
    assert main(["reach", "--speed", "10", "--turn-rate", value, "--steps", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["parameters"]["initial_inputs"] == [float(value)]


def test_negative_numbers_in_a_list_parse(capsys):
    assert main(["reach", "--model", "dubins", "--speed", "10", "--inputs", "-1e-3", "-2e-3", "--steps", "1",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["parameters"]["initial_inputs"] == [-1e-3, -2e-3]


# ------------------------------------------------- item 3 in the fleet: the single monitor's answers

def test_fleet_skips_garbage_as_the_single_monitor_does(tmp_path):
    from premonitor.fleet import FleetConfig, FleetMonitor, single_monitor
    from premonitor.table import load_table
    table = load_table(_small_table(tmp_path))
    obstacles = ObstacleSet((box(95, 105, -5, 5, "a"),))
    rows = [(0.0, 0.0, 15.0, 0.0), (6.0, 0.0, 15.0, 0.0), (1e308, 0.0, 15.0, 0.0), (18.0, 0.0, 1e308, 0.0),
            (24.0, -2e8, 15.0, 0.0), (30.0, 0.0, 15.0, 0.0), (36.0, 0.0, 15.0, 0.0), (42.0, 0.0, 15.0, 0.0),
            (48.0, 0.0, 15.0, 0.0)]
    sigmas = {6: (1.0, 1e-300), 7: (1e300, 0.5), 8: (1.0, 1e20)}
    fleet = FleetMonitor(table, obstacles, FleetConfig(), vehicles=1)
    single = single_monitor(table, obstacles, FleetConfig())
    for i, (x, y, vx, vy) in enumerate(rows):
        sp, sv = sigmas.get(i, (1.0, 0.5))
        tick = fleet.update(np.array([0.4 * i]), np.array([x]), np.array([y]), np.array([vx]), np.array([vy]),
                            np.array([sp]), np.array([sv]))
        r = single.update(0.4 * i, x, y, vx, vy, sp, sv)
        assert tick.status_of(0) is r.status and tick.reason(0) == r.reason, (i, tick.reason(0), r.reason)
        if i in (2, 3, 4, 6, 7, 8):
            assert r.status is Status.SKIPPED and r.probability is None, (i, r.status, r.reason)
        else:
            assert r.probability is not None


def test_replay_in_small_chunks_equals_one_chunk_and_draws_the_figure(files, monkeypatch, capsys):
    import premonitor.io.track as track_module
    whole = files / "whole.jsonl"
    assert main(["replay", str(files / "track.csv"), "--obstacles", str(files / "obs.toml"), "--samples", "5",
                 "--jsonl", str(whole)]) == 0
    original = track_module.iter_track_chunks
    monkeypatch.setattr(track_module, "iter_track_chunks", lambda path: original(path, chunk_rows=7))
    chunked = files / "chunked.jsonl"
    assert main(["replay", str(files / "track.csv"), "--obstacles", str(files / "obs.toml"), "--samples", "5",
                 "--jsonl", str(chunked), "--figure", str(files / "f.png")]) == 0
    assert chunked.read_text() == whole.read_text() and whole.read_text().count("\n") == 40
    assert (files / "f.png").stat().st_size > 10_000


# A child's ru_maxrss counts the memory of the process it was forked from (Linux keeps the high-water
# mark across fork and exec), so the replay is forked from a small trampoline, which reports it.
_TRAMPOLINE = """
import os, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.executable, [sys.executable, "-m", "premonitor.cli.main", *sys.argv[1:]])
_, status, usage = os.wait4(pid, 0)
print(usage.ru_maxrss)
sys.exit(os.waitstatus_to_exitcode(status))
"""


def _peak_rss_mb(args) -> float:
    """Peak resident set size (MB) of one ``premonitor`` run."""
    proc = subprocess.run([sys.executable, "-c", _TRAMPOLINE, *args], capture_output=True, text=True, env=ENV,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    return int(proc.stdout.split()[-1]) / 1024


@pytest.mark.slow
def test_replay_memory_does_not_grow_with_the_track(files):
    """100,000 rows take no more memory than 100 (main at 338de84: +100 MB, every row and tick kept)."""
    for name, n in (("short.csv", 100), ("long.csv", 100_000)):
        (files / name).write_text("t,x,y,vx,vy\n" + "".join(f"{0.4 * i!r},nan,0.0,15.0,0.0\n" for i in range(n)))
    common = ["--obstacles", str(files / "obs.toml"), "--jsonl", os.devnull]
    short = _peak_rss_mb(["replay", str(files / "short.csv"), *common])
    long = _peak_rss_mb(["replay", str(files / "long.csv"), *common])
    assert long - short < 40, (short, long)

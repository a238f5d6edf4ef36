"""Replay the bad inputs and faults of issue 13 (and older ones) through the CLI; print a table of outcomes.

Each case makes its files in a temporary directory, runs ``premonitor`` in a
subprocess as a user would, and checks the outcome the project promises: a
one-line error with exit code 2, an explicit SKIPPED/UNKNOWN tick (never a
prediction from garbage), or a quiet, clean stop.  Exit code 1 if any case
does not hold (``tests/test_reliability_robustness.py`` runs this in CI).

    python benchmarks/robustness.py
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))
CLI = [sys.executable, "-m", "premonitor.cli.main"]


@dataclass
class Outcome:
    case: str
    expected: str
    observed: str
    ok: bool


def _run(args, shell=False, timeout=300):
    if shell:
        proc = subprocess.run(["bash", "-c", args], capture_output=True, text=True, env=ENV, timeout=timeout)
    else:
        proc = subprocess.run([*CLI, *args], capture_output=True, text=True, env=ENV, timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def _track(path: Path, rows) -> Path:
    path.write_text("t,x,y,vx,vy\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    return path


def _good_rows(n=30, speed=15.0):
    return [[0.4 * i, speed * 0.4 * i, 0.0, speed, 0.0] for i in range(n)]


def _one_line_error(rc, err, *words):
    lines = err.strip().splitlines()
    ok = rc == 2 and len(lines) == 1 and "Traceback" not in err and all(w in err for w in words)
    return ok, f"exit {rc}: {lines[-1][:110] if lines else '(nothing on stderr)'}"


def _tick_statuses(out, rows):
    ticks = [json.loads(line) for line in out.splitlines()]
    picked = [ticks[i] for i in rows] if len(ticks) > max(rows) else []
    ok = bool(picked) and all(t["status"] in ("SKIPPED", "UNKNOWN") and t["probability"] is None for t in picked)
    shown = ", ".join(f"{t['status']}" for t in picked) or f"{len(ticks)} ticks"
    return ok, f"ticks {rows}: {shown}"


def cases(tmp: Path, table: Path):
    """Yield ``(case, expected, function returning (ok, observed))``."""
    obs = tmp / "obs.toml"
    obs.write_text('[[obstacle]]\nname = "wall"\nxmin = 200\nxmax = 210\nymin = -5\nymax = 5\n')
    good = _track(tmp / "good.csv", _good_rows())
    replay = ["replay", str(good), "--obstacles", str(obs), "--samples", "5"]

    def obstacle_case(text, *words):
        path = tmp / "o.toml"
        path.write_text(text)
        rc, _, err = _run(["replay", str(good), "--obstacles", str(path), "--samples", "5"])
        return _one_line_error(rc, err, *words)

    yield ("dart obstacle at (5e5, 5e6)", "error: not convex",
           lambda: obstacle_case('[[obstacle]]\ntype = "polygon"\nvertices = [[500000,5000000],[500004,5000002],'
                                 '[500000,5000004],[500001,5000002]]\n', "not convex"))
    yield ("pentagram 0,2,4,1,3", "error: self-intersecting",
           lambda: obstacle_case('[[obstacle]]\ntype = "polygon"\nvertices = [[10,0],[-8.09,5.878],[3.09,-9.511],'
                                 '[3.09,9.511],[-8.09,-5.878]]\n', "self-intersecting"))
    yield ("obstacle vertex inf", "error: finite", lambda: obstacle_case(
        '[[obstacle]]\ntype = "polygon"\nvertices = [[0,0],[1,0],[0,inf]]\n', "finite"))
    yield ("obstacle entry not a table", "error", lambda: obstacle_case("obstacle = [1, 2]\n", "expected"))
    yield ("obstacles: random bytes", "error", lambda: obstacle_case("\x00\x01\x02garbage", "o.toml"))

    def garbage_rows(column, value, method):
        rows = _good_rows()
        for i in (5, 6, 20):
            rows[i][column] = value
        path = _track(tmp / "garbage.csv", rows)
        extra = ["--method", method] + (["--table", str(table)] if method == "reach" else [])
        rc, out, err = _run(["replay", str(path), "--obstacles", str(obs), "--samples", "5", "--jsonl", "-", *extra])
        ok, seen = _tick_statuses(out, [5, 6, 20])
        return ok and rc == 0, seen

    for col, name, value in ((1, "x", 1e308), (3, "vx", 1e308), (1, "x", float("nan")), (0, "t", float("nan"))):
        for method in ("sampling", "reach"):
            yield (f"{name} = {value} ({method})", "SKIPPED/UNKNOWN, no prediction",
                   lambda c=col, v=value, m=method: garbage_rows(c, v, m))

    def time_faults():
        rows = _good_rows()
        rows[10][0] = rows[9][0]           # repeated
        rows[15][0] = rows[13][0]          # earlier
        path = _track(tmp / "time.csv", rows)
        rc, out, _ = _run(["replay", str(path), "--obstacles", str(obs), "--samples", "5", "--jsonl", "-"])
        return _tick_statuses(out, [10, 15])

    yield ("repeated / earlier timestamps", "SKIPPED", time_faults)

    def speed_outside_table():
        path = _track(tmp / "fast.csv", _good_rows(speed=80.0))
        rc, out, _ = _run(["replay", str(path), "--obstacles", str(obs), "--method", "reach", "--table", str(table),
                           "--jsonl", "-"])
        ticks = [json.loads(line) for line in out.splitlines()][1:]
        ok = rc == 0 and ticks and all("outside the table" in t["reason"] and "online" in t["predictor"] or
                                       t["status"] in ("UNKNOWN", "SKIPPED") for t in ticks)
        return ok, f"{len(ticks)} ticks: {ticks[0]['predictor'] if ticks else '-'}"

    yield ("speed outside the table (reach)", "sets computed online (or UNKNOWN)", speed_outside_table)

    def track_case(name, content, *words):
        path = tmp / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        rc, _, err = _run(["replay", str(path), "--obstacles", str(obs), "--samples", "5"])
        return _one_line_error(rc, err, *words)

    yield ("track: missing file", "error", lambda: _one_line_error(
        *_run(["replay", str(tmp / "nope.csv"), "--obstacles", str(obs)])[::2], "not found"))
    yield ("track: binary", "error", lambda: track_case("bin.csv", b"\x00\x01\x02" * 100, "binary"))
    yield ("track: empty", "error", lambda: track_case("empty.csv", "", "empty"))
    yield ("track: field over 128 KB", "error, no traceback",
           lambda: track_case("big.csv", "t,x,y,vx,vy\n0," + "1" * 200_000 + ",0,1,0\n", "longer than"))
    yield ("track: not UTF-8", "error at line 2", lambda: track_case(
        "latin.csv", "t,x,y,vx,vy\n0,0,0,1,\xe9\n".encode("latin-1"), "latin.csv:2", "UTF-8"))

    def truncated():
        path = _track(tmp / "cut.csv", _good_rows())
        with open(path, "a") as f:
            f.write("12.0,1.0\n")
        out = tmp / "cut.jsonl"
        rc, _, err = _run(["replay", str(path), "--obstacles", str(obs), "--samples", "5", "--jsonl", str(out)])
        ok, seen = _one_line_error(rc, err, "cut.csv:32")
        kept = out.read_text().count("\n") if out.exists() else 0
        return ok and kept == 30, f"{seen}; {kept} records kept"

    yield ("track: truncated last row", "error at line 32, 30 records kept", truncated)

    def corrupted_table():
        bad = tmp / "bad.npz"
        raw = bytearray(table.read_bytes())
        raw[len(raw) // 2] ^= 0xFF
        bad.write_bytes(bytes(raw))
        return _one_line_error(*_run([*replay, "--method", "reach", "--table", str(bad)])[::2], "bad.npz")

    yield ("corrupted table", "error", corrupted_table)
    yield ("closed stdout (>&-)", "error exit 2",
           lambda: _one_line_error(*_run(" ".join([*CLI, *replay, "--jsonl", "-"]) + " >&-", shell=True)[::2],
                                   "standard output is closed"))
    yield ("--jsonl /dev/full", "error naming /dev/full",
           lambda: _one_line_error(*_run([*replay, "--jsonl", "/dev/full"])[::2], "/dev/full", "No space"))

    def into_head():
        long = _track(tmp / "long.csv", _good_rows(2000))
        cmd = " ".join([*CLI, "replay", str(long), "--obstacles", str(obs), "--samples", "2", "--jsonl", "-"])
        rc, out, err = _run(f"{cmd} | head -1; echo rc=${{PIPESTATUS[0]}} >&2", shell=True)
        return err.strip() == "rc=141" and out.count("\n") == 1, f"stderr {err.strip()!r}"

    yield ("replay | head -1", "quiet, exit 141", into_head)

    def sigterm():
        long = _track(tmp / "long2.csv", _good_rows(4000))
        out = tmp / "term.jsonl"
        proc = subprocess.Popen([*CLI, "replay", str(long), "--obstacles", str(obs), "--samples", "50", "--jsonl",
                                 str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        end = time.monotonic() + 60
        while not (out.exists() and out.stat().st_size) and time.monotonic() < end and proc.poll() is None:
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        stdout, _ = proc.communicate(timeout=60)
        lines = out.read_text().splitlines()
        try:
            summary = json.loads(stdout)
            whole = all(json.loads(line) for line in lines)
        except ValueError:
            return False, f"exit {proc.returncode}, unreadable output"
        ok = proc.returncode == 0 and summary.get("stopped_by") == "signal" and whole and summary["ticks"] == len(lines)
        return ok, f"exit {proc.returncode}, {len(lines)} complete records, stopped_by {summary.get('stopped_by')}"

    yield ("SIGTERM during replay", "exit 0, complete records flushed", sigterm)

    def port_in_use():
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        try:
            rc, _, err = _run(["live", f"udpin:127.0.0.1:{port}", "--obstacles", str(obs), "--max-seconds", "0.2"])
        finally:
            s.close()
        return _one_line_error(rc, err, str(port), "in use")

    yield ("live: port in use", "error naming the port", port_in_use)
    yield ("reach --turn-rate -1e-12", "parses (exit 0)", lambda: (
        (r := _run(["reach", "--speed", "10", "--turn-rate", "-1e-12", "--steps", "1"]))[0] == 0,
        f"exit {r[0]}"))


def main() -> int:
    from premonitor.table import precompute, preset, save_table
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        table = tmp / "small-ct.npz"
        save_table(precompute(preset("small-ct"), workers=1), table)
        outcomes = []
        for case, expected, check in cases(tmp, table):
            try:
                ok, observed = check()
            except Exception as exc:  # the case itself broke: report it, never hide it
                ok, observed = False, f"check failed: {type(exc).__name__}: {exc}"
            outcomes.append(Outcome(case, expected, observed, ok))
    width = max(len(o.case) for o in outcomes)
    ewidth = max(len(o.expected) for o in outcomes)
    print(f"{'case':<{width}}  {'expected':<{ewidth}}  ok    observed")
    for o in outcomes:
        print(f"{o.case:<{width}}  {o.expected:<{ewidth}}  {'ok' if o.ok else 'FAIL':<4}  {o.observed}")
    failed = sum(not o.ok for o in outcomes)
    print(f"{len(outcomes) - failed}/{len(outcomes)} cases hold")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

"""Peak memory of ``premonitor replay`` on a large track (issue 13 item 6: <= 500 MB for 100 MB).

Writes a synthetic constant-turn track of about ``--megabytes`` MB (CSV, full
``repr`` floats), replays it with the reach table and ``--jsonl`` to a sink
that records when the first record arrived, and prints for a small and the
large track: rows, file size, wall time, seconds to the first record, and the
peak resident set size of the replay process (``ru_maxrss`` of that process alone).

    python benchmarks/bench_memory.py --megabytes 100 [--table small-ct.npz]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np


def write_track(path: Path, megabytes: float) -> int:
    """A gently turning 15 m/s track of about ``megabytes`` MB; returns the number of rows."""
    rows = 0
    block = 10_000
    with open(path, "w") as f:
        f.write("t,x,y,vx,vy\n")
        x = y = 0.0
        while f.tell() < megabytes * 1e6:
            t = (rows + np.arange(block)) * 0.4
            psi = 0.3 * np.sin(0.01 * t)
            vx, vy = 15.0 * np.cos(psi), 15.0 * np.sin(psi)
            xs, ys = x + np.cumsum(vx * 0.4), y + np.cumsum(vy * 0.4)
            x, y = float(xs[-1]), float(ys[-1])
            f.write("".join(f"{a!r},{b!r},{c!r},{d!r},{e!r}\n"
                            for a, b, c, d, e in zip(t.tolist(), xs.tolist(), ys.tolist(), vx.tolist(), vy.tolist())))
            rows += block
    return rows


# A child's ru_maxrss counts the memory of the process it was forked from (Linux keeps the high-water
# mark across fork and exec), so the replay is forked from a small trampoline, which reports it on stderr.
_TRAMPOLINE = """
import os, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.executable, [sys.executable, "-m", "premonitor.cli.main", *sys.argv[1:]])
_, status, usage = os.wait4(pid, 0)
print("peak_rss_kib", usage.ru_maxrss, file=sys.stderr)
sys.exit(os.waitstatus_to_exitcode(status))
"""


def replay(track: Path, obstacles: Path, table: Path) -> dict:
    """Run one replay in a child process; wall time, time to the first record, peak RSS (MB)."""
    start = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-c", _TRAMPOLINE, "replay", str(track), "--obstacles",
                             str(obstacles), "--method", "reach", "--table", str(table), "--jsonl", "-"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = {}
    count = [0]

    def drain():
        for line in proc.stdout:
            if not count[0]:
                first["t"] = time.monotonic() - start
            count[0] += 1

    reader = threading.Thread(target=drain)
    reader.start()
    err = proc.stderr.read().decode()
    proc.wait()
    reader.join()
    wall = time.monotonic() - start
    if proc.returncode != 0:
        raise SystemExit(f"replay failed: {err}")
    peak = int(err.split("peak_rss_kib")[-1].split()[0])
    return {"records": count[0], "wall_s": wall, "first_record_s": first.get("t"), "peak_rss_mb": peak / 1024}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=float, default=100.0)
    parser.add_argument("--table", help="reach table (default: the small-ct preset, precomputed here)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        table = Path(args.table) if args.table else tmp / "small-ct.npz"
        if not args.table:
            from premonitor.table import precompute, preset, save_table
            save_table(precompute(preset("small-ct"), workers=1), table)
        obstacles = tmp / "obs.toml"
        obstacles.write_text('[[obstacle]]\nname = "mast"\nxmin = 400\nxmax = 410\nymin = -5\nymax = 5\n')
        print(f"{'track':>10} {'rows':>9} {'MB':>7} {'wall s':>8} {'first record s':>15} {'peak RSS MB':>12}")
        for label, mb in (("small", 1.0), ("large", args.megabytes)):
            track = tmp / f"{label}.csv"
            rows = write_track(track, mb)
            size = os.path.getsize(track) / 1e6
            r = replay(track, obstacles, table)
            assert r["records"] == rows, (r["records"], rows)
            print(f"{label:>10} {rows:>9} {size:>7.1f} {r['wall_s']:>8.1f} {r['first_record_s']:>15.2f} "
                  f"{r['peak_rss_mb']:>12.1f}", flush=True)
            track.unlink()


if __name__ == "__main__":
    main()

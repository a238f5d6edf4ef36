"""The replay report page: its data, the CLI, and the page itself in a real headless Chromium."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from browser import Browser, chromium_or_skip
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.io.obstacles import write_obstacles_toml
from premonitor.io.track import Track
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.report import report_data, write_report
from premonitor.report.page import render

DEMO = Path(__file__).resolve().parents[1] / "src" / "premonitor" / "data" / "alfa_carbonz_2018-07-18-15-53-31.csv"


@pytest.fixture(scope="module")
def reach_table():
    """The cached ``paper-ct`` table (built once per user, about 8 s)."""
    from premonitor.table.cache import cached_preset_table
    return cached_preset_table("paper-ct")


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "premonitor.cli.main", *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


def _page_data(path: Path) -> dict:
    text = path.read_text()
    match = re.search(r'<script type="application/json" id="report-data">(.*?)</script>', text, re.S)
    return json.loads(match.group(1))


def test_report_data_holds_ticks_posteriors_and_sets(reach_table):
    n = 30
    t = np.arange(n) * 0.4
    track = Track(t, 15.0 * t, np.zeros(n), np.full(n, 15.0), np.zeros(n), name="straight")
    obstacles = ObstacleSet((square(120.0, 0.0, 5.0, "ahead"), square(120.0, 80.0, 5.0, "aside")))
    monitor = build_monitor(obstacles, MonitorSettings(method="reach", table=str(reach_table)))
    results = monitor.replay(track)
    data = report_data(track, obstacles, monitor, results)
    ticks = data["ticks"]
    assert len(ticks["t"]) == n and len(data["posterior"]) == n
    assert np.array(ticks["probability"]).shape == (n, 3, 2)
    assert max(a[0] for a in ticks["alert"]) == 3 and max(a[1] for a in ticks["alert"]) < 3
    # every predicted tick points at a stored speed cell whose sets are [horizon][grid point][piece][vertex]
    cells = {c for c in ticks["cell"] if c is not None}
    assert cells and all(str(c) in data["sets"] for c in cells)
    sets = data["sets"][str(next(iter(cells)))]
    assert len(sets) == 3 and len(sets[0]) == len(data["grid"])
    assert all(len(piece) >= 3 for piece in sets[0][0])
    # the 2 s set of the straight-flying grid point contains the 2 s position (30 m ahead, body frame)
    k0 = int(np.argmin(np.abs(data["grid"])))
    xs = [v[0] for piece in sets[0][k0] for v in piece]
    assert min(xs) <= 30.0 <= max(xs)
    html = render(data)
    assert "http://" not in html and "https://" not in html and "<script src" not in html


def _check_page_in_chromium(page: Path, shots: Path, profile: Path) -> dict:
    """Load ``page``, move the slider by mouse and key, play, and check drawing, console and network."""
    browser = Browser(chromium_or_skip(), profile)
    try:
        browser.open(page)
        state = browser.evaluate("({tick: premonitorReport.drawnTick, n: Number(document.getElementById('slider').max)"
                                 " + 1, draws: premonitorReport.draws})")
        assert state["draws"] >= 1 and state["n"] > 10
        first = state["tick"]
        plan_before = browser.evaluate("document.getElementById('plan').toDataURL()")
        # click on the slider's track at 10 % and 90 % of its width: one of them is far from the opening tick
        rect = browser.evaluate("(() => { const r = document.getElementById('slider').getBoundingClientRect();"
                                " return {x: r.left, y: r.top + r.height / 2, w: r.width}; })()")
        target = 0.1 if first > state["n"] / 2 else 0.9
        browser.click(rect["x"] + target * rect["w"], rect["y"])
        moved = browser.evaluate("premonitorReport.drawnTick")
        assert moved != first and abs(moved - target * (state["n"] - 1)) <= 0.1 * state["n"]
        assert browser.evaluate("Number(document.getElementById('slider').value)") == moved
        assert browser.evaluate("document.body.dataset.drawnTick") == str(moved)
        plan_after = browser.evaluate("document.getElementById('plan').toDataURL()")
        assert plan_after != plan_before                      # the plan view was redrawn for the new tick
        label = browser.evaluate("document.getElementById('tick-label').textContent")
        assert label.startswith(f"tick {moved + 1} /")
        # the keyboard moves the focused slider one tick
        browser.key("ArrowLeft" if moved > 0 else "ArrowRight", "ArrowLeft" if moved > 0 else "ArrowRight",
                    37 if moved > 0 else 39)
        stepped = browser.evaluate("premonitorReport.drawnTick")
        assert abs(stepped - moved) == 1
        # play: the drawn tick advances on its own, pause stops it
        browser.evaluate("premonitorReport.select(0); document.getElementById('play').click(); true")
        browser.evaluate("new Promise(r => setTimeout(r, 1200))")
        playing = browser.evaluate("({tick: premonitorReport.drawnTick, on: premonitorReport.playing})")
        assert playing["on"] and playing["tick"] > 0
        browser.evaluate("document.getElementById('play').click(); true")
        assert browser.evaluate("premonitorReport.playing") is False
        # the sets of an alerting tick are drawn: coloured pixels around the vehicle in the plan view
        browser.evaluate(f"premonitorReport.select({first}); true")
        coloured = browser.evaluate(
            "(() => { const c = document.getElementById('plan'); const d = c.getContext('2d')"
            ".getImageData(0, 0, c.width, c.height).data; let n = 0; for (let i = 0; i < d.length; i += 4)"
            " { if (d[i + 3] > 0 && Math.abs(d[i] - d[i + 1]) > 40) n++; } return n; })()")
        assert coloured > 200
        resources = browser.evaluate("performance.getEntriesByType('resource').map(e => e.name)")
        assert resources == [], f"the page loaded {resources}"
        shot = browser.screenshot(shots / f"{page.stem}.png")
        assert shot.stat().st_size > 20_000
        problems = browser.problems()
        assert problems == [], problems
        return {"first": first, "moved": moved, "screenshot": shot}
    finally:
        browser.close()


def _shots_dir(tmp_path: Path) -> Path:
    out = os.environ.get("PREMONITOR_SCREENSHOTS")
    path = Path(out) if out else tmp_path
    path.mkdir(parents=True, exist_ok=True)
    return path


def test_report_cli_page_in_headless_chromium(cli, tmp_path, reach_table):
    chromium_or_skip()
    n = 60
    t = np.arange(n) * 0.4
    heading = 0.15 * t                                           # a steady left turn
    vx, vy = 16.0 * np.cos(heading), 16.0 * np.sin(heading)
    x = np.concatenate([[0.0], np.cumsum(0.4 * 0.5 * (vx[1:] + vx[:-1]))])
    y = np.concatenate([[0.0], np.cumsum(0.4 * 0.5 * (vy[1:] + vy[:-1]))])
    from premonitor.io.track import write_track
    x[12] = np.nan                                               # a SKIPPED tick (null in the page)
    t[20] = t[19]                                                # and a repeated timestamp
    track_path = tmp_path / "turn.csv"
    write_track(Track(t, x, y, vx, vy), track_path)
    obstacles = ObstacleSet((square(x[40], y[40], 5.0, "on_path"), square(x[40] + 60, y[40] - 60, 5.0, "away")))
    obstacle_path = tmp_path / "site.toml"
    write_obstacles_toml(obstacles, obstacle_path)
    out = tmp_path / "report.html"
    proc = cli("report", str(track_path), "--obstacles", str(obstacle_path), "--table", str(reach_table),
                "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = _page_data(out)
    assert [o["name"] for o in data["obstacles"]] == ["on_path", "away"] and len(data["ticks"]["t"]) == n
    assert data["ticks"]["status"][12] == "SKIPPED" and data["ticks"]["status"][20] == "SKIPPED"
    assert data["ticks"]["x"][12] is None and data["posterior"][12] is None
    seen = _check_page_in_chromium(out, _shots_dir(tmp_path), tmp_path / "profile")
    assert data["ticks"]["alert"][seen["first"]][0] == 3        # the page opens on the first warning


@pytest.mark.slow
def test_demo_report_page_in_headless_chromium(tmp_path):
    chromium_or_skip()
    proc = _cli("demo", "--report", str(tmp_path / "demo-report.html"), "--figure", str(tmp_path / "demo.png"),
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "report:" in proc.stdout
    page = tmp_path / "demo-report.html"
    data = _page_data(page)
    assert len(data["ticks"]["t"]) == 331 and len(data["obstacles"]) == 12
    _check_page_in_chromium(page, _shots_dir(tmp_path), tmp_path / "profile")


def test_report_cli_errors(cli, tmp_path):
    proc = cli("report", str(DEMO), "--obstacles", str(tmp_path / "missing.toml"), "--method", "sampling",
                "--out", str(tmp_path / "r.html"))
    assert proc.returncode == 2 and "missing.toml" in proc.stderr and "Traceback" not in proc.stderr


def test_missing_chromium_skips_locally_and_fails_in_ci(monkeypatch):
    import browser
    monkeypatch.setattr(browser.shutil, "which", lambda name: None)
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="chromium is not installed"):
        browser.chromium_or_skip()
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI must run the browser test"):
        browser.chromium_or_skip()

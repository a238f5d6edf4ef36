"""Build the report's data and write the page (see :mod:`premonitor.report`)."""

from __future__ import annotations

import html
import json
import math
from importlib import resources
from pathlib import Path

import numpy as np

from premonitor.monitor.alerts import LEVEL_NAMES
from premonitor.monitor.base import TickResult

#: Body-frame set vertices are rounded to this many decimals (cm) in the page.
SET_DECIMALS = 2


def _round(values, decimals: int):
    """Nested lists of ``values`` rounded; NaN and infinities become None."""
    arr = np.asarray(values, dtype=float)
    out = np.round(arr, decimals).tolist()
    if np.all(np.isfinite(arr)):
        return out

    def clean(v):
        if isinstance(v, list):
            return [clean(x) for x in v]
        return None if not math.isfinite(v) else v
    return clean(out)


def _distinct(poly: np.ndarray) -> np.ndarray:
    """Polygon ``(V, 2)`` without repeated consecutive vertices (the table's padding)."""
    keep = np.ones(len(poly), dtype=bool)
    keep[1:] = np.any(poly[1:] != poly[:-1], axis=1)
    poly = poly[keep]
    if len(poly) > 1 and np.all(poly[0] == poly[-1]):
        poly = poly[:-1]
    return poly


def _cell_sets(table, cell: int, steps) -> list:
    """``[h][k]`` list of body-frame polygons (each a list of pieces) of one speed cell."""
    verts = table.vertices[cell][:, np.asarray(steps) - 1]          # (K, H, P, V, 2)
    out = []
    for hi in range(verts.shape[1]):
        row = []
        for k in range(verts.shape[0]):
            row.append([_round(_distinct(piece), SET_DECIMALS) for piece in verts[k, hi]])
        out.append(row)
    return out


def report_data(track, obstacles, monitor, results: list[TickResult], title: str = "premonitor replay") -> dict:
    """Everything the page draws, as JSON-ready data.

    Parameters
    ----------
    track : Track
        The replayed track (one row per result).
    obstacles : ObstacleSet
    monitor : Monitor
        The monitor that produced ``results`` (its predictor, grid and settings).
    results : list of TickResult
        ``monitor.replay(track)``.
    title : str

    Returns
    -------
    dict
        See ``docs/report.md`` for the keys.
    """
    model = monitor.filter.model
    grid = np.asarray(monitor.filter.grid.points, dtype=float)
    table = getattr(monitor.predictor, "table", None)
    steps = monitor.steps
    n_t, n_o, n_h = len(results), len(obstacles), len(steps)
    states = model.state_from_track(track.x, track.y, track.vx, track.vy)
    origin, heading, speed = model.pose(states)
    cells: dict[int, list] = {}
    tick_cell, posterior = [], []
    probability = np.full((n_t, n_h, n_o), np.nan)
    within = np.full((n_t, n_h, n_o), np.nan)
    alert = np.zeros((n_t, n_o), dtype=int)
    ttv = np.full((n_t, n_o), np.nan)
    for i, r in enumerate(results):
        if r.probability is not None:
            probability[i] = r.probability
            within[i] = r.probability_within
        if r.alert is not None:
            alert[i] = r.alert
        if r.time_to_violation is not None:
            ttv[i] = r.time_to_violation
        posterior.append(None if r.posterior is None else _round(r.posterior, 4))
        cell = None
        if table is not None and r.probability is not None and "online_fallback" not in r.predictor \
                and np.isfinite(speed[i]):
            cell = table.speed_cell(float(speed[i]))
            if cell is not None and cell not in cells:
                cells[cell] = _cell_sets(table, cell, steps)
        tick_cell.append(cell)
    return {
        "title": title,
        "track_name": str(track.name),
        "h": float(monitor.predictor.h),
        "horizons": [float(v) for v in monitor.config.horizons],
        "threshold": float(monitor.config.threshold),
        "levels": list(LEVEL_NAMES),
        "predictor": monitor.predictor.name,
        "obstacles": [{"name": o.name, "vertices": _round(o.vertices, 3)} for o in obstacles.obstacles],
        "track": {"t": _round(track.t, 3), "x": _round(track.x, 3), "y": _round(track.y, 3)},
        "ticks": {
            "t": [r.t if math.isfinite(r.t) else None for r in results],
            "status": [r.status.value for r in results],
            "reason": [r.reason for r in results],
            "x": _round(origin[:, 0], 3), "y": _round(origin[:, 1], 3), "heading": _round(heading, 6),
            "speed": _round(speed, 3),
            "probability": _round(probability, 4), "probability_within": _round(within, 4),
            "alert": alert.tolist(), "time_to_violation": _round(ttv, 2),
            "input_mean": [None if r.input_mean is None else round(r.input_mean[0], 5) for r in results],
            "cell": tick_cell,
        },
        "grid": _round(grid[:, 0], 5),
        "grid_label": "turn rate (rad/s)" if model.name == "ct" else "input 1",
        "posterior": posterior,
        "sets": {str(c): v for c, v in cells.items()},
    }


def _asset(name: str) -> str:
    return (resources.files("premonitor.report") / name).read_text(encoding="utf-8")


def render(data: dict) -> str:
    """The page as one HTML string, data and script inline."""
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    page = _asset("page.html")
    return (page.replace("%%TITLE%%", html.escape(data.get("title", "premonitor replay")))
                .replace("%%STYLE%%", _asset("report.css"))
                .replace("%%DATA%%", payload)
                .replace("%%SCRIPT%%", _asset("report.js")))


def write_report(path: str | Path, data: dict) -> Path:
    """Write the page for ``data`` (:func:`report_data`) to ``path``; returns the path."""
    path = Path(path)
    path.write_text(render(data), encoding="utf-8")
    return path

"""Figures of a replay: the track, obstacles, sampled futures and the turn-rate estimate."""

from __future__ import annotations

import numpy as np


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt
        _, ax = plt.subplots()
    return ax


def plot_track(track, ax=None, **style):
    """Plot a track's positions; returns the Line2D."""
    ax = _axes(ax)
    (line,) = ax.plot(track.x, track.y, **({"color": "tab:blue", "lw": 1.0, "label": "track"} | style))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east x (m)")
    ax.set_ylabel("north y (m)")
    return line


def plot_obstacles(obstacles, ax=None, alarmed=(), **style):
    """Fill each obstacle polygon (red if its name is in ``alarmed``); returns the patches."""
    from matplotlib.patches import Polygon
    ax = _axes(ax)
    patches = []
    for o in obstacles.obstacles:
        colour = "tab:red" if o.name in alarmed else "tab:green"
        patch = Polygon(o.vertices, closed=True, **({"facecolor": colour, "edgecolor": "k", "alpha": 0.7} | style))
        ax.add_patch(patch)
        ax.annotate(o.name, o.centroid, fontsize=7, ha="center", va="bottom")
        patches.append(patch)
    return patches


def plot_samples(positions, horizon_steps=(5, 10, 15), ax=None, weights=None):
    """Scatter world-frame sampled positions ``(N, K, M, 2)`` at the given steps.

    Samples of grid points with weight below 1e-3 are omitted when ``weights`` is given.
    Returns the list of PathCollections.
    """
    ax = _axes(ax)
    keep = slice(None) if weights is None else np.asarray(weights) >= 1e-3
    drawn = []
    for n, colour in zip(horizon_steps, ("tab:orange", "tab:purple", "tab:gray")):
        pts = positions[n - 1][keep].reshape(-1, 2)
        drawn.append(ax.scatter(pts[:, 0], pts[:, 1], s=1, color=colour, alpha=0.3, label=f"samples at step {n}"))
    return drawn


def plot_reach_sets(vertices, weights, ax=None, min_weight: float = 1e-3):
    """Fill reach-set polygons ``vertices (K, H, P, V, 2)`` shaded by posterior ``weights (K,)``.

    Darker = more probable (as the paper's Fig. 4); sets of grid points below
    ``min_weight`` are not drawn.  Returns the patches.
    """
    from matplotlib.patches import Polygon
    ax = _axes(ax)
    weights = np.asarray(weights, dtype=float)
    top = max(float(weights.max()), 1e-12)
    patches = []
    for k in np.argsort(weights):
        if weights[k] < min_weight:
            continue
        grey = str(0.85 - 0.65 * weights[k] / top)
        for polygon in vertices[k].reshape(-1, *vertices.shape[-2:]):
            patch = Polygon(polygon, closed=True, facecolor=grey, edgecolor="0.4", lw=0.3, alpha=0.35)
            ax.add_patch(patch)
            patches.append(patch)
    return patches


def turn_rate_from_track(track) -> tuple[np.ndarray, np.ndarray]:
    """Measured turn rate (rad/s) from successive velocity headings: (midpoint times, rates)."""
    heading = np.unwrap(np.arctan2(track.vy, track.vx))
    dt = np.diff(track.t)
    ok = dt > 0
    return (0.5 * (track.t[1:] + track.t[:-1]))[ok], (np.diff(heading)[ok] / dt[ok])


def plot_turn_rate(results, track=None, ax=None):
    """Posterior mode (and mean) of the turn rate per tick, with the measured rate; returns the lines."""
    ax = _axes(ax)
    t = np.array([r.t for r in results if r.input_mode is not None])
    mode = np.array([r.input_mode[0] for r in results if r.input_mode is not None])
    mean = np.array([r.input_mean[0] for r in results if r.input_mode is not None])
    lines = []
    if track is not None:
        tt, rate = turn_rate_from_track(track)
        lines += ax.plot(tt, rate, color="0.6", lw=0.8, label="from measured heading")
    lines += ax.plot(t, mode, color="tab:blue", lw=1.2, label="posterior mode")
    lines += ax.plot(t, mean, color="tab:orange", lw=0.8, ls="--", label="posterior mean")
    alarm_t = [r.t for r in results if r.any_alarm]
    if alarm_t:
        lines.append(ax.scatter(alarm_t, np.full(len(alarm_t), ax.get_ylim()[1] * 0.95), marker="|",
                                color="tab:red", label="alarm"))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("turn rate (rad/s, left positive)")
    ax.legend(fontsize=7, loc="lower left")
    return lines


def plot_replay(track, results, obstacles, samples=None, sample_weights=None, horizon_steps=(5, 10, 15),
                reach_sets=None):
    """Two-panel figure: map (track, obstacles, optional samples and reach sets) and turn-rate estimate.

    ``reach_sets`` is ``(vertices (K, H, P, V, 2), weights (K,))`` in the world frame.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    fig, (ax_map, ax_rate) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1.1, 1]})
    alarmed = set()
    for r in results:
        if r.alarm is not None:
            alarmed.update(name for name, a in zip(r.obstacles, r.alarm.any(axis=0)) if a)
    if reach_sets is not None:
        plot_reach_sets(*reach_sets, ax=ax_map)
    plot_track(track, ax=ax_map)
    plot_obstacles(obstacles, ax=ax_map, alarmed=alarmed)
    if samples is not None:
        plot_samples(samples, horizon_steps, ax=ax_map, weights=sample_weights)
    ax_map.legend(fontsize=7, loc="best", markerscale=5)
    from pathlib import Path
    ax_map.set_title(f"{Path(track.name).name}: obstacles (red = alarmed), futures at one tick", fontsize=9)
    plot_turn_rate(results, track, ax=ax_rate)
    ax_rate.set_title("turn-rate posterior")
    fig.tight_layout()
    return fig

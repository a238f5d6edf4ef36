"""Figures of an evaluation: operating curves, reliability diagram, gallery of the worst misses and false alarms.

Every ``plot_*`` function takes ``ax=None`` (or ``axes``) and returns what it
drew; :func:`write_evaluation_figures` writes the files of an ``evaluate`` run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_STYLE = {"reach": ("tab:blue", "-"), "sampling": ("tab:orange", "-"), "cv": ("tab:gray", "--"),
          "ct": ("tab:green", "--"), "disc": ("tab:brown", ":"), "ct-conformal": ("tab:red", "-.")}


def _style(method: str):
    return _STYLE.get(method, (None, "-"))


def plot_soc(soc_rows: list[dict], operating_rows: list[dict], horizon: float, ax=None,
             question: str = "at_horizon", paper_theta: float = 0.95):
    """Recall against false-alarm rate of every method at one horizon, operating points marked.

    The reach monitor's point at ``paper_theta`` (the paper's operating point) is a
    large star. Returns the lines and markers drawn.
    """
    import matplotlib.pyplot as plt
    ax = ax or plt.gca()
    drawn = []
    methods = list(dict.fromkeys(r["method"] for r in soc_rows))
    for m in methods:
        rs = sorted((r for r in soc_rows if r["method"] == m and r["horizon_s"] == horizon
                     and r["question"] == question), key=lambda r: (r["false_alarm_rate"], r["recall"]))
        if not rs:
            continue
        color, ls = _style(m)
        line, = ax.plot([r["false_alarm_rate"] for r in rs], [r["recall"] for r in rs], ls, color=color, lw=1.4,
                        label=f"{m} ({rs[0]['parameter_name']} swept)")
        drawn.append(line)
        op = [r for r in operating_rows if r["method"] == m and r["horizon_s"] == horizon and r["question"] == question
              and r["fold"] == "all"]
        if op and op[0]["recall"] is not None and op[0]["false_alarm_rate"] is not None:
            big = m == "reach"
            drawn += ax.plot(op[0]["false_alarm_rate"], op[0]["recall"], "*" if big else "o", color=line.get_color(),
                             ms=14 if big else 7, mec="k", mew=0.6,
                             label=f"reach at theta = {paper_theta:g} (paper's operating point)" if big else None)
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.tick_params(labelsize=9)
    ax.set_xlabel("false-alarm rate (alarms on SAFE rows / SAFE rows)", fontsize=10)
    ax.set_ylabel("recall (alarmed collisions / collisions)", fontsize=10)
    ax.grid(alpha=0.3)
    return drawn


def plot_reliability(rel_rows: list[dict], horizon: float, ax=None, question: str = "at_horizon",
                     methods=("reach", "sampling")):
    """Observed collision frequency per bin of the figure, with the 95 % Wilson lower bound.

    An upper bound must keep the lower bound (the bar's foot) under the bin's
    upper edge (the dashed line). Returns what it drew.
    """
    import matplotlib.pyplot as plt
    ax = ax or plt.gca()
    drawn = [ax.plot([0, 1], [0, 1], "k--", lw=0.8, label="frequency = bin's upper edge")[0]]
    for off, m in enumerate(methods):
        rs = [r for r in rel_rows if r["method"] == m and r["horizon_s"] == horizon and r["question"] == question
              and r["n"]]
        if not rs:
            continue
        color, _ = _style(m)
        x = np.array([r["bin_high"] for r in rs]) + 0.008 * off
        f = np.array([r["frequency"] for r in rs])
        lo = np.array([r["wilson_low"] for r in rs])
        bad = np.array([r["bound_holds"] is False for r in rs])
        drawn.append(ax.errorbar(x, f, yerr=[np.maximum(f - lo, 0.0), np.zeros_like(f)], fmt="o", color=color, ms=4, capsize=2,
                                 label=f"{m}: frequency (bar: Wilson 95 % lower end)"))
        if bad.any():
            drawn += ax.plot(x[bad], f[bad], "x", color="red", ms=10, mew=2)
    ax.set_xlabel("figure's bin (upper edge; 0 = exactly zero)", fontsize=10)
    ax.set_ylabel("observed collision frequency", fontsize=10)
    ax.set_xlim(-0.03, 1.05)
    ax.set_ylim(-0.03, 1.05)
    ax.grid(alpha=0.3)
    return drawn


def _gallery_items(scores, method: str, question: str, want_collision: bool, count: int, miss_distance=None):
    """Rows of the worst cases, one per tick and at most two per flight: missed collisions with the lowest
    figure, or SAFE rows with the highest (ties: the obstacle farthest from the true position,
    ``miss_distance(rows)``, first)."""
    p = scores.probability[method][question]
    truth = scores.truth[question]
    sel = np.flatnonzero(truth if want_collision else ~truth)
    sel = sel[np.isfinite(p[sel])]
    if want_collision:
        order = sel[np.argsort(p[sel], kind="stable")]
    else:
        top = sel[np.argsort(-p[sel], kind="stable")][:2000]
        far = miss_distance(top) if miss_distance is not None else np.zeros(len(top))
        order = top[np.lexsort((-far, -p[top]))]
    out, seen, per_flight = [], set(), {}
    for r in order:
        t, f = int(scores.tick[r]), int(scores.track[r])
        if t in seen or per_flight.get(f, 0) >= 2:
            continue
        seen.add(t)
        per_flight[f] = per_flight.get(f, 0) + 1
        out.append(int(r))
        if len(out) == count:
            break
    return out


def plot_case(ax_track, ax_post, track, i0: int, steps: int, horizon: float, obstacle, posterior, table_predictor,
              figure: float, name: str, miss: bool = True):
    """One gallery panel: track, reach sets shaded by posterior weight, obstacle, true position; posterior bars."""
    from matplotlib.patches import Polygon
    from premonitor.evaluation.figures import track_state, world_reach_sets
    from premonitor.plotting.replay import plot_reach_sets
    state = track_state(table_predictor, track, i0)
    verts = world_reach_sets(table_predictor, state, steps)
    drawn = []
    if verts is not None:
        drawn += plot_reach_sets(verts[:, None], posterior, ax=ax_track, min_weight=1e-4)
    lo, hi = max(0, i0 - 20), min(len(track), i0 + steps + 8)
    drawn += ax_track.plot(track.x[lo:hi], track.y[lo:hi], color="0.5", lw=0.8)
    drawn += ax_track.plot(track.x[i0], track.y[i0], "o", color="tab:blue", ms=6)
    drawn += ax_track.plot(track.x[i0 + steps], track.y[i0 + steps], "D", color="tab:blue", mfc="none", ms=7)
    patch = Polygon(obstacle, closed=True, facecolor="tab:red", edgecolor="k", alpha=0.8)
    ax_track.add_patch(patch)
    drawn.append(patch)
    ax_track.set_aspect("equal", adjustable="datalim")
    ax_track.tick_params(labelsize=7)
    ax_track.set_xlabel("east (m)", fontsize=7)
    ax_track.set_ylabel("north (m)", fontsize=7)
    psi = np.unwrap(np.arctan2(track.vy[i0:i0 + steps + 1], track.vx[i0:i0 + steps + 1]))
    true_rate = (psi[-1] - psi[0]) / (steps * table_predictor.h)
    points = table_predictor.grid_points[:, 0]
    width = float(np.min(np.diff(points))) * 0.8 if len(points) > 1 else 0.05
    drawn.append(ax_post.bar(points, posterior, width=width, color="0.4"))
    drawn.append(ax_post.axvline(true_rate, color="tab:red", lw=1.2))
    ax_post.set_xlabel("turn rate (rad/s); red: true mean over the horizon", fontsize=7)
    ax_post.tick_params(labelsize=7)
    mode = float(points[int(np.argmax(posterior))])
    step = width / 0.8
    if not miss:
        gap = float(np.hypot(*(np.mean(obstacle, axis=0) - [track.x[i0 + steps], track.y[i0 + steps]])))
        why = f"why: the sets of the probable turn rates reach {gap:.0f} m beyond the true position"
    elif abs(mode - true_rate) > 2 * step:
        why = "why: the turn rate changed after t0 (turn entry/exit) faster than the model lets it drift"
    else:
        why = "why: the posterior fits the flight, yet its sets miss the true position"
    ax_track.set_title(f"{Path(name).name[:34]}\nt0 = {track.t[i0]:.1f} s, {horizon:g} s: figure {figure:.2f}; "
                       f"mode {mode:+.2f}, true {true_rate:+.2f} rad/s\n{why}", fontsize=7)
    return drawn


def plot_gallery(path, scores, tick_info, tracks, names, table_predictor, method: str = "reach",
                 misses: bool = True, count: int = 6, question: str = "at_horizon"):
    """The ``count`` worst misses (lowest figure on a collision) or false alarms (highest on SAFE), one file."""
    import matplotlib.pyplot as plt
    def miss_distance(rows):
        out = np.empty(len(rows))
        for n, r in enumerate(rows):
            ti, i0, obstacle, _ = tick_info(int(scores.tick[r]), int(scores.obstacle[r]))
            k = i0 + int(scores.horizon_steps[int(scores.horizon_index[r])])
            out[n] = np.hypot(*(np.mean(obstacle, axis=0) - [tracks[ti].x[k], tracks[ti].y[k]]))
        return out
    items = _gallery_items(scores, method, question, misses, count, miss_distance)
    if not items:
        return None
    cols = min(3, len(items))
    rows = (len(items) + cols - 1) // cols
    fig = plt.figure(figsize=(5.0 * cols, 6.2 * rows))
    grid = fig.add_gridspec(rows * 2, cols, height_ratios=[3.2, 1.0] * rows)
    for n, r in enumerate(items):
        ti, i0, obstacle, posterior = tick_info(int(scores.tick[r]), int(scores.obstacle[r]))
        j = int(scores.horizon_index[r])
        ax_t = fig.add_subplot(grid[2 * (n // cols), n % cols])
        ax_p = fig.add_subplot(grid[2 * (n // cols) + 1, n % cols])
        plot_case(ax_t, ax_p, tracks[ti], i0, int(scores.horizon_steps[j]), scores.horizons[j], obstacle, posterior,
                  table_predictor, float(scores.probability[method][question][r]), names[ti], misses)
    what = "missed collisions (lowest figure on a COLLISION row)" if misses else \
        "false alarms (highest figure on a SAFE row, farthest obstacle first)"
    fig.suptitle(f"{method}: worst {what}. Grey: reach sets shaded by posterior weight; red square: obstacle; "
                 "dot: t0; diamond: true position at the horizon", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return items


def write_evaluation_figures(out: Path, parts: dict, run, stream, tracks, table_predictor, names, theta: float) -> dict:
    """``soc_<h>s.png`` per horizon, ``reliability.png``, ``gallery_misses.png``, ``gallery_false_alarms.png``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from premonitor.evaluation.extended import paper_scores
    figs = {}
    placements = list(parts)
    for horizon in run.config.horizons:
        fig, axes = plt.subplots(1, len(placements), figsize=(6.4 * len(placements), 5.6), squeeze=False)
        for ax, placement in zip(axes[0], placements):
            plot_soc(parts[placement]["soc"], parts[placement]["operating_point"], horizon, ax=ax, paper_theta=theta)
            ax.set_title(f"{placement} placement, {horizon:g} s, at the horizon", fontsize=10)
        axes[0][0].legend(fontsize=7, loc="lower right")
        fig.tight_layout()
        name = f"soc_{horizon:g}s.png"
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        figs[f"soc_{horizon:g}s"] = {"file": name}
    placement = "unselected" if "unselected" in parts else "paper"
    rel = parts[placement]["reliability"]
    H = len(run.config.horizons)
    fig, axes = plt.subplots(1, H, figsize=(5.0 * H, 4.8), squeeze=False)
    for ax, horizon in zip(axes[0], run.config.horizons):
        plot_reliability(rel, horizon, ax=ax)
        ax.set_title(f"{placement} placement, {horizon:g} s: is the figure an upper bound?", fontsize=9)
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(out / "reliability.png", dpi=100)
    plt.close(fig)
    figs["reliability"] = {"file": "reliability.png", "placement": placement}
    if stream is not None:
        scores = stream.scores

        def tick_info(t, o):
            ti, i0 = stream.ticks[t]
            return ti, i0, stream.tick_obstacles[t][o], stream.passes[ti].posterior[i0]
    else:
        scores = _paper_gallery_scores(run, paper_scores(run, {}))

        def tick_info(t, o):
            seg = run.segments[t // 1000]
            j, k = divmod(o, len(run.config.distances))
            obstacle = seg.inputs.obstacles.obstacles.obstacles[seg.inputs.obstacles.index(j, k)].vertices
            return seg.inputs.segment.track_index, seg.inputs.segment.i0, obstacle, seg.posterior
    for misses, name in ((True, "gallery_misses.png"), (False, "gallery_false_alarms.png")):
        items = plot_gallery(out / name, scores, tick_info, tracks, names, table_predictor, "reach", misses)
        if items is not None:
            figs[name[:-4]] = {"file": name, "placement": placement, "rows": len(items)}
    return figs


def _paper_gallery_scores(run, scores):
    """Paper rows with ``tick`` = segment * 1000 and ``obstacle`` = horizon * D + distance (for the gallery)."""
    D = len(run.config.distances)
    scores.obstacle = scores.horizon_index * D + scores.obstacle
    scores.tick = scores.tick * 1000
    return scores

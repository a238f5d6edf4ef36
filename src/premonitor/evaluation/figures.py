"""Fig. 4 and Fig. 2 equivalents of an evaluation run."""

from __future__ import annotations

import numpy as np

from premonitor.evaluation.runner import EvaluationRun, SegmentResult
from premonitor.geometry.transforms import to_world_frame


def pick_figure_segment(run: EvaluationRun) -> SegmentResult | None:
    """The curved segment with the largest heading change whose reach tick succeeded (else any)."""
    ok = [s for s in run.segments if s.status["reach"] == "OK"]
    curved = [s for s in ok if s.inputs.segment.kind == "curved"]
    pool = curved or ok or run.segments
    if not pool:
        return None
    return max(pool, key=lambda s: s.inputs.segment.heading_change)


def world_reach_sets(table_predictor, state, steps: int):
    """World-frame reach sets ``(K, P, V, 2)`` of step ``steps`` from the table cell of ``state``, or None."""
    fm = table_predictor.forward_model
    origin, heading, speed = fm.model.pose(np.asarray(state, dtype=float))
    cell = table_predictor.table.speed_cell(float(speed))
    if cell is None:
        return None
    body = table_predictor.table.vertices[cell, :, steps - 1]       # (K, P, V, 2)
    return to_world_frame(body, origin, float(heading))


def plot_figure4(run: EvaluationRun, tracks, table_predictor, seg: SegmentResult, path) -> None:
    """A segment's track, current position, true future positions, its distance-0 obstacles and the
    reach sets at each horizon shaded by posterior weight (one panel per horizon)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon
    from premonitor.plotting.replay import plot_reach_sets
    cfg = run.config
    s = seg.inputs.segment
    track = tracks[s.track_index]
    i0, hist, nmax = s.i0, cfg.history_steps, cfg.max_steps
    state = track_state(table_predictor, track, i0)
    H = len(cfg.horizons)
    fig, axes = plt.subplots(1, H, figsize=(5.2 * H, 5.2))
    axes = np.atleast_1d(axes)
    for j, (ax, n) in enumerate(zip(axes, cfg.horizon_steps)):
        verts = world_reach_sets(table_predictor, state, n)
        if verts is not None:
            plot_reach_sets(verts[:, None], seg.posterior, ax=ax, min_weight=1e-4)
        ax.plot(track.x[i0 - hist - 5:i0 + nmax + 6], track.y[i0 - hist - 5:i0 + nmax + 6], color="0.6", lw=0.8,
                label="track")
        ax.plot(track.x[i0 - hist:i0], track.y[i0 - hist:i0], ".", color="tab:red", ms=4,
                label="history (filter updates)")
        ax.plot(track.x[i0], track.y[i0], "o", color="tab:blue", ms=8, label="position at t0")
        fut = [m for m in cfg.horizon_steps]
        ax.plot(track.x[[i0 + m for m in fut]], track.y[[i0 + m for m in fut]], "D", color="tab:blue", mfc="none",
                ms=7, label="true positions at t0 + 2, 4, 6 s")
        obstacle = seg.inputs.obstacles.obstacles.obstacles[seg.inputs.obstacles.index(j, 0)]
        ax.add_patch(Polygon(obstacle.vertices, closed=True, facecolor="tab:green", edgecolor="k", alpha=0.8))
        cx, cy = obstacle.centroid
        ax.plot(cx, cy, "x", color="tab:green", ms=10, mew=2, label="obstacle (distance 0)")
        pr, ps = seg.probability["reach"][j, 0], seg.probability["sampling"][j, 0]
        ax.set_title(f"{cfg.horizons[j]:g} s ({n} steps): reach bound {pr:.2f}, sampling {ps:.2f}", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("east x (m)")
        ax.set_ylabel("north y (m)")
    axes[0].legend(fontsize=7, loc="best")
    from pathlib import Path
    fig.suptitle(f"{Path(s.track_name).name}, t0 = {s.t0:.1f} s, {s.kind} "
                 f"({np.degrees(s.heading_change):.0f} deg over {cfg.horizons[-1]:g} s): reach sets shaded by "
                 "posterior weight (darker = more probable)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def track_state(table_predictor, track, i: int) -> np.ndarray:
    return table_predictor.forward_model.model.state_from_track(float(track.x[i]), float(track.y[i]),
                                                                float(track.vx[i]), float(track.vy[i]))


def plot_figure2(path, samples_per_point: int = 100, seed: int = 0) -> dict:
    """Example 5.2 (Dubins): samples vs reach sets at t = 4h; returns the numbers."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from premonitor.evaluation.example52 import plot_example_52, reach_bound_52, run_example_52
    result = run_example_52(samples_per_point, seed)
    bound, verts, weights = reach_bound_52(result)
    fig, (ax_a, ax_b) = plt.subplots(1, 2, figsize=(11, 5.6))
    plot_example_52(result, ax=ax_a, samples=True)
    ax_a.set_title(f"(a) samples at t = 4h shaded by posterior weight: sampling {result.sampling_probability:.3f} "
                   "(paper 0.047)", fontsize=9)
    plot_example_52(result, ax=ax_b, reach_vertices=verts, reach_weights=weights, samples=False)
    ax_b.set_title(f"(b) reach sets at t = 4h shaded by posterior weight: bound {bound:.3f} (paper 0.0862)",
                   fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {"sampling_probability": result.sampling_probability, "reach_bound": bound,
            "paper_sampling": 0.047, "paper_reach_bound": 0.0862, "samples_per_point": samples_per_point,
            "seed": seed}

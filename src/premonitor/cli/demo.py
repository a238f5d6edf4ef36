"""``premonitor demo``: the bundled ALFA flight through the monitor.

The flight: CMU AirLab ALFA, Carbon-Z T-28 fixed-wing UAV, 2018-07-18 (see
``premonitor/data/ATTRIBUTION.md``), GPS every 0.4 s in local ENU metres.

Obstacles (deterministic, derived from the track so anyone can check them):
every 20 s from t = 12 s, a 5 x 5 m square centred on the true position 4 s
later ("on-path", a collision the monitor must warn of) and one 50 m to the
right of the direction of travel at that point ("off-path", a miss).
The summary lists, per on-path obstacle, when the first alarm for it was raised
and when the aircraft reached it (the warning lead time).
"""

from __future__ import annotations

import json
import time
from importlib import resources

import numpy as np

from premonitor.cli.common import add_monitor_arguments, settings_from_args

DEMO_TRACK = "alfa_carbonz_2018-07-18-15-53-31.csv"


def demo_track_path():
    """Path of the bundled demo track inside the installed package."""
    return resources.files("premonitor") / "data" / DEMO_TRACK


def demo_obstacles(track, every: float = 20.0, start: float = 12.0, lead: float = 4.0, offset: float = 50.0):
    """On-path and off-path 5 x 5 m squares along ``track`` (see module docstring)."""
    from premonitor.geometry.obstacles import ObstacleSet, square
    obstacles = []
    t_end = track.t[-1] - lead
    for k, tc in enumerate(np.arange(start, t_end, every)):
        i = int(np.argmin(np.abs(track.t - (tc + lead))))
        heading = np.arctan2(track.vy[i], track.vx[i])
        right = np.array([np.sin(heading), -np.cos(heading)])
        x, y = track.x[i], track.y[i]
        obstacles.append(square(x, y, 5.0, f"on{k}"))
        obstacles.append(square(x + offset * right[0], y + offset * right[1], 5.0, f"off{k}"))
    return ObstacleSet(tuple(obstacles))


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo", help="replay the bundled real ALFA flight through the monitor",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None,
        formatter_class=__import__("argparse").RawDescriptionHelpFormatter)
    add_monitor_arguments(parser)
    parser.set_defaults(method=None)
    parser.add_argument("--figure", default="premonitor-demo.png", help="figure to write (default premonitor-demo.png)")
    parser.add_argument("--jsonl", metavar="OUT", help="also write one JSON object per tick to OUT")
    parser.set_defaults(func=run)


def _reached(track, obstacle) -> float | None:
    from premonitor.geometry.tests import points_in_convex_polygons
    inside = points_in_convex_polygons(np.stack([track.x, track.y], axis=-1), obstacle.vertices[None])[:, 0]
    return float(track.t[np.argmax(inside)]) if inside.any() else None


def run(args) -> int:
    from premonitor.io.track import read_track
    from premonitor.monitor.factory import build_monitor
    from premonitor.monitor.monitor import summarize

    if args.method is None:
        args.method = "sampling"
    settings = settings_from_args(args)
    with resources.as_file(demo_track_path()) as path:
        track = read_track(path)
    obstacles = demo_obstacles(track)
    monitor = build_monitor(obstacles, settings)
    started = time.perf_counter()
    results = monitor.replay(track)
    elapsed = time.perf_counter() - started
    if args.jsonl:
        with open(args.jsonl, "w", encoding="utf-8") as f:
            for r in results:
                f.write(json.dumps(r.to_dict()) + "\n")
    summary = summarize(results)
    print(f"premonitor demo: {len(track)} measurements of the ALFA Carbon-Z flight ({track.t[-1] - track.t[0]:.1f} s), "
          f"{len(obstacles)} obstacles, predictor {monitor.predictor.name}, "
          f"{1e3 * elapsed / max(1, len(results)):.1f} ms per tick")
    print(f"statuses: {summary['status_counts']}")
    print("on-path obstacles (a collision 4 s after placement): first alarm vs arrival")
    names = obstacles.names
    for j, o in enumerate(obstacles.obstacles):
        arrival = _reached(track, o)
        alarms = [r.t for r in results if r.alarm is not None and r.alarm[:, j].any()]
        first = alarms[0] if alarms else None
        if o.name.startswith("on"):
            lead = f"{arrival - first:.1f} s ahead" if (first is not None and arrival is not None) else "no warning"
            arrival_text = "not reached" if arrival is None else f"t={arrival:.1f}"
            first_text = "none" if first is None else f"t={first:.1f}"
            print(f"  {o.name:>5}: first alarm {first_text:>8}, reached {arrival_text:>11}: {lead}")
    off_alarms = sum(1 for j, n in enumerate(names) if n.startswith("off")
                     for r in results if r.alarm is not None and r.alarm[:, j].any())
    print(f"off-path obstacles (50 m to the side): {off_alarms} alarmed ticks in all")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from premonitor.plotting import plot_replay
        samples, weights = _samples_for_figure(monitor, track, results)
        fig = plot_replay(track, results, obstacles, samples=samples, sample_weights=weights,
                          horizon_steps=monitor.steps)
        fig.savefig(args.figure, dpi=120)
        plt.close(fig)
        print(f"figure: {args.figure}")
    except ImportError as exc:  # pragma: no cover
        print(f"no figure ({exc})")
    return 0


def _samples_for_figure(monitor, track, results):
    """World-frame sampled futures at a mid-flight tick in a turn (for the figure)."""
    from premonitor.geometry.transforms import to_world_frame
    from premonitor.prediction.sampling import SamplingPredictor
    candidates = [r for r in results if r.input_mode is not None and r.t > 20 and r.t < track.t[-1] - 10]
    if not candidates:
        return None, None
    pick = max(candidates, key=lambda r: abs(r.input_mean[0]))
    i = pick.index
    model = monitor.filter.model
    state = model.state_from_track(track.x[i], track.y[i], track.vx[i], track.vy[i])
    origin, heading, speed = model.pose(state)
    sampler = monitor.predictor if isinstance(monitor.predictor, SamplingPredictor) else \
        SamplingPredictor(__import__("premonitor.models", fromlist=["get_forward_model"]).get_forward_model(model.name),
                          monitor.predictor.h, 100, 0)
    body = sampler.simulate(float(speed), monitor.filter.grid.points, max(monitor.steps))
    return to_world_frame(body, origin, heading), pick.posterior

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
    parser.set_defaults(method="reach")
    parser.add_argument("--figure", default="premonitor-demo.png", help="figure to write (default premonitor-demo.png)")
    parser.add_argument("--jsonl", metavar="OUT", help="also write one JSON object per tick to OUT")
    parser.set_defaults(func=run)


def run(args) -> int:
    from premonitor.io.track import read_track
    from premonitor.monitor.factory import build_monitor
    from premonitor.monitor.monitor import summarize

    if args.method == "reach" and args.table is None:
        from premonitor.table.cache import cached_preset_table
        args.table = str(cached_preset_table("paper-ct"))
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
          f"{1e3 * elapsed / max(1, len(results)):.2f} ms per tick")
    print(f"statuses: {summary['status_counts']}")
    from premonitor.cli.replay import unknown_accounting
    extra = unknown_accounting(results)
    if extra["unknown_reasons"]:
        print("UNKNOWN ticks (counted as alarms): " + "; ".join(f"{n} x {r}" for r, n in
                                                               extra["unknown_reasons"].items()))
    if extra["online_fallback_ticks"]:
        print(f"{extra['online_fallback_ticks']} tick(s) answered by online reach computation (speed outside the table)")
    names = obstacles.names
    times = np.array([r.t for r in results])
    alarm = np.array([np.zeros((len(monitor.steps), len(names)), bool) if r.alarm is None else r.alarm
                      for r in results])                                            # (ticks, H, O)
    arrivals = _arrivals(track)
    on = [j for j, n in enumerate(names) if n.startswith("on")]
    off = [j for j, n in enumerate(names) if n.startswith("off")]
    print("horizon  on-path obstacles flagged at arrival - horizon   off-path ticks with an alarm")
    missed = []
    for hi, horizon in enumerate(monitor.config.horizons):
        hit = [bool(alarm[int(np.argmin(np.abs(times - (arrivals[names[j]] - horizon)))), hi, j]) for j in on]
        missed += [f"{names[j]} at {horizon:g} s" for j, h in zip(on, hit) if not h]
        print(f"  {horizon:4.1f} s  {sum(hit):>3} of {len(on):<38} {int(alarm[:, hi, off].any(axis=1).sum()):>4} of {len(results)}")
    if missed:
        print(f"not flagged: {', '.join(missed)} (the bound holds for the forward model, which lets the turn rate "
              "change by at most 0.045 rad/s per step; real turn entries and exits can be faster: docs/evaluation.md)")
    leads = []
    for j in on:
        arrival = arrivals[names[j]]
        window = (times >= arrival - max(monitor.config.horizons) - 1e-9) & (times <= arrival) & alarm[:, :, j].any(axis=1)
        leads.append(f"{names[j]} {arrival - times[window].min():.1f} s" if window.any() else f"{names[j]} none")
    print("earliest warning before arrival: " + ", ".join(leads))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from premonitor.plotting import plot_replay
    samples, weights, sets = _futures_for_figure(monitor, track, results)
    fig = plot_replay(track, results, obstacles, samples=samples, sample_weights=weights,
                      horizon_steps=monitor.steps, reach_sets=sets)
    fig.savefig(args.figure, dpi=120)
    plt.close(fig)
    print(f"figure: {args.figure}")
    return 0


def _arrivals(track, every: float = 20.0, start: float = 12.0, lead: float = 4.0) -> dict[str, float]:
    """Arrival time of each on-path obstacle of :func:`demo_obstacles`."""
    out = {}
    for k, tc in enumerate(np.arange(start, track.t[-1] - lead, every)):
        i = int(np.argmin(np.abs(track.t - (tc + lead))))
        out[f"on{k}"] = float(track.t[i])
    return out


def _futures_for_figure(monitor, track, results):
    """At the tick of the strongest estimated turn: sampled futures and, for the reach predictor, its sets."""
    from premonitor.geometry.transforms import to_world_frame
    from premonitor.models import get_forward_model
    from premonitor.prediction.sampling import SamplingPredictor
    candidates = [r for r in results if r.input_mean is not None and 20 < r.t < track.t[-1] - 10]
    if not candidates:
        return None, None, None
    pick = max(candidates, key=lambda r: abs(r.input_mean[0]))
    i = pick.index
    model = monitor.filter.model
    state = model.state_from_track(track.x[i], track.y[i], track.vx[i], track.vy[i])
    origin, heading, speed = model.pose(state)
    sampler = monitor.predictor if isinstance(monitor.predictor, SamplingPredictor) else \
        SamplingPredictor(get_forward_model(model.name), monitor.predictor.h, 100, 0)
    body = sampler.simulate(float(speed), monitor.filter.grid.points, max(monitor.steps))
    sets = None
    table = getattr(monitor.predictor, "table", None)
    if table is not None:
        cell = table.speed_cell(float(speed))
        if cell is not None:
            verts = table.vertices[cell][:, np.asarray(monitor.steps) - 1]          # (K, H, P, V, 2)
            sets = (to_world_frame(verts, origin, heading), pick.posterior)
    return to_world_frame(body, origin, heading), pick.posterior, sets

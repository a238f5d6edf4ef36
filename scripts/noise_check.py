"""Noise check (issue 10): a real flight measured by a clean GPS and by a noisy surveillance sensor.

Usage: python scripts/noise_check.py --table TABLE.npz [--flight ../shared/data/alfa-sequence] [--seed 0]

The flight's own track is the reference ("truth"). Two measured versions are made from it:
``gps``: every 0.4 s with white noise 0.3 m / 0.1 m/s; ``surveillance``: every 1 s with white noise
20 m / 2 m/s, then resampled to the table step (interpolation only lowers the noise's standard
deviation, so the 1 s sigmas stay upper bounds). The noise is estimated from each measured track
(``estimate_noise``, at its own rate), the monitor (noise-aware table, innovation-noise filter) is run
with the estimate, and every tick is scored against the reference: a 1 m square on the true position
2, 4 and 6 s ahead must get an alarm (the set holds) at theta = 0.95. Prints the estimate, the status
counts (MODEL_MISMATCH share) and the share of ticks whose bound reached theta, per horizon, for the
noise-aware lookup and, for contrast, the same table with noise handling off and default sigmas.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses

import numpy as np

from premonitor.estimation.noise import estimate_noise
from premonitor.geometry.obstacles import ObstacleSet, box
from premonitor.io import read_flight, resample
from premonitor.io.track import Track
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.table import TablePredictor, load_table


def measured(truth: Track, step: float, sigma_p: float, sigma_v: float, rng) -> Track:
    t = np.arange(truth.t[0], truth.t[-1], step)
    f = lambda a: np.interp(t, truth.t, a)  # noqa: E731
    n = t.size
    return Track(t, f(truth.x) + rng.normal(0, sigma_p, n), f(truth.y) + rng.normal(0, sigma_p, n),
                 f(truth.vx) + rng.normal(0, sigma_v, n), f(truth.vy) + rng.normal(0, sigma_v, n), name="measured")


def run(table, truth: Track, track: Track, sigma_p: float, sigma_v: float, noise_k: float, filter_noise: str):
    h = table.spec.h
    grid = resample(track, h)
    steps = (5, 10, 15)
    pred = TablePredictor(table, noise_k=noise_k)
    settings = MonitorSettings(sigma_position=sigma_p, sigma_velocity=sigma_v, filter_noise=filter_noise)
    statuses = collections.Counter()
    held = np.zeros(3)
    scored = 0
    base = build_monitor(ObstacleSet((box(0, 1, 0, 1),)), settings, predictor=pred)
    for i in range(len(grid.t)):
        t = float(grid.t[i])
        future = [t + n * h for n in steps]
        if future[-1] > truth.t[-1]:
            break
        if not np.isfinite(grid.x[i]):
            continue
        tx = np.interp(future, truth.t, truth.x)
        ty = np.interp(future, truth.t, truth.y)
        # this tick's obstacles, around the same filter (a Monitor's obstacles are fixed at construction: its
        # compiled tick keeps their vertices, so they are not reassigned)
        monitor = dataclasses.replace(base, obstacles=ObstacleSet(tuple(
            box(x - 0.5, x + 0.5, y - 0.5, y + 0.5, f"h{j}") for j, (x, y) in enumerate(zip(tx, ty)))))
        tick = monitor.update(t, float(grid.x[i]), float(grid.y[i]), float(grid.vx[i]), float(grid.vy[i]))
        statuses[tick.status.value] += 1
        if tick.probability is not None and i >= 20:
            held += np.diag(tick.probability) >= 0.95
            scored += 1
    return statuses, held / max(scored, 1), scored


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--table", required=True)
    parser.add_argument("--flight", default="../shared/data/alfa-merged/no_failure/"
                                            "carbonZ_2018-09-11-14-16-55_no_failure.csv")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    table = load_table(args.table)
    truth = read_flight(args.flight)
    rng = np.random.default_rng(args.seed)
    for name, step, sp, sv in (("gps", 0.4, 0.3, 0.1), ("surveillance", 1.0, 20.0, 2.0)):
        track = measured(truth, step, sp, sv, rng)
        est = estimate_noise(track)
        print(f"{name}: true sigmas {sp} m / {sv} m/s every {step} s; estimated {est.sigma_position:.2f} m / "
              f"{est.sigma_velocity:.2f} m/s")
        for label, k, s_p, s_v, fn in (("noise-aware (k 3, estimate, innovation filter)", 3.0,
                                        est.sigma_position, est.sigma_velocity, "innovation"),
                                       ("noise off (k 0, default sigmas 1 m / 0.5 m/s)", 0.0, 1.0, 0.5,
                                        "measurement")):
            statuses, held, scored = run(table, truth, track, s_p, s_v, k, fn)
            total = sum(statuses.values())
            mm = statuses.get("model_mismatch", 0)
            print(f"  {label}: {total} ticks, MODEL_MISMATCH {mm} ({100 * mm / max(total, 1):.1f} %), "
                  f"UNKNOWN {statuses.get('unknown', 0)}; true position alarmed (theta 0.95) at 2/4/6 s: "
                  + " / ".join(f"{100 * v:.1f} %" for v in held) + f" of {scored} ticks")


if __name__ == "__main__":
    main()

"""``premonitor calibrate``: fit a fixed-wing table spec to flight logs, with held-out coverage."""

from __future__ import annotations

import argparse
import dataclasses as _dataclasses
import math
import sys

from premonitor.cli.common import positive_int


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "calibrate", help="fit the fixed-wing forward model and noise to flight logs; write a table spec",
        description="Estimate the fixed-wing forward model's bounds (bank limit, roll rate, per-step velocity "
                    "change, turn-rate band and ramp, manoeuvre probability) and the measurement noise from "
                    "flights, with split-conformal quantiles at --coverage. Flights are dealt into --folds folds; "
                    "each fold's coverage is measured with the fit on the other folds. The final fit uses all "
                    "flights and is written as a TOML spec that 'premonitor precompute --spec' builds "
                    "(docs/forward-model.md).")
    parser.add_argument("--data", nargs="+", required=True, metavar="FLIGHTS",
                        help="flight files in any supported format (a folder stands for its files; an ALFA "
                             "sequence folder is one flight)")
    parser.add_argument("--format", default="auto", help="input format for every file (default auto)")
    parser.add_argument("--out", required=True, metavar="SPEC.toml", help="spec file to write")
    parser.add_argument("--coverage", type=float, default=0.99,
                        help="coverage of every fitted bound, in (0, 1) (default 0.99)")
    parser.add_argument("--levels", type=_levels, default=None, metavar="C1,C2,...",
                        help="graded table (opt-in): fit a nested steady level at each of these ascending "
                             "coverages in one run (the last replaces --coverage), each with its held-out "
                             "coverage and manoeuvre probability (docs/forward-model.md, 'Graded bound'); 'auto': "
                             "choose --level-count of --level-pool by a surrogate criterion on the --folds inner "
                             "held-out flights of --data only (premonitor.models.levels)")
    parser.add_argument("--level-pool", type=_levels, default=None, metavar="C1,C2,...",
                        help="with --levels auto: candidate coverages (default 0.3,0.5,0.7,0.8,0.9,0.95,0.99)")
    parser.add_argument("--level-count", type=positive_int, default=None,
                        help="with --levels auto: levels per candidate (default 3; each single pool level is "
                             "a candidate too)")
    parser.add_argument("--alarm-threshold", type=float, default=None,
                        help="with --levels auto: the monitor's alarm threshold theta at which the surrogate "
                             "missed-collision rate is constrained (default 0.95)")
    parser.add_argument("--miss-target", type=float, default=None,
                        help="with --levels auto: largest surrogate missed-collision rate at --alarm-threshold "
                             "on the inner held-out windows, at every horizon (default 0.02; 1 switches the "
                             "constraint off); if no candidate meets it, the smallest worst-horizon rate is taken")
    parser.add_argument("--per-step-q", action="store_true",
                        help="per-step manoeuvre probabilities (opt-in): the set after step n weights its pieces by "
                             "q_j(n), the larger of the Wilson upper bounds of the fitting and the held-out windows "
                             "(--folds) that left level j by step n, at most the whole window's q_j "
                             "(docs/forward-model.md, 'Per-step manoeuvre probability'); with --levels auto the "
                             "surrogate uses them too")
    parser.add_argument("--per-horizon-bands", action="store_true",
                        help="per-horizon steady bands (opt-in, one level): the steady sets up to each of "
                             "--band-horizons use bands fitted on windows truncated there (the longest horizon's "
                             "on whole windows), and the set after step n weights its pieces by q(n), the larger "
                             "Wilson upper bound of the fitting and the held-out windows (--folds) that left the "
                             "band of some step m <= n by step m (docs/forward-model.md, 'Per-horizon steady bands')")
    parser.add_argument("--band-horizons", type=_levels, default=None, metavar="T1,T2,...",
                        help="with --per-horizon-bands: the shorter horizons in seconds, ascending, below "
                             "--horizon (default 2,4)")
    parser.add_argument("--lateral-band", nargs="?", const="metres", default=None, choices=("metres", "relative"),
                        help="steady mode with a lateral band: the position's offset across the constant-turn path "
                             "(in metres, or 'relative': per m/s of the initial speed), a fourth band in the one "
                             "conformal scale; the table clips the steady sets to it (docs/forward-model.md, "
                             "'Lateral band')")
    parser.add_argument("--folds", type=positive_int, default=5, help="held-out folds, split by flight (default 5)")
    parser.add_argument("--noise-k", type=float, default=3.0,
                        help="sets hold for measurement errors within this many sigma (default 3)")
    parser.add_argument("--bank-limit", type=float, default=50.0, help="autopilot bank limit, deg (PX4 FW_R_LIM 50)")
    parser.add_argument("--roll-rate", type=float, default=70.0, help="autopilot roll rate, deg/s (PX4 FW_R_RMAX 70)")
    parser.add_argument("--velocity-disturbance", type=float, default=0.0,
                        help="accumulated per-step velocity disturbance, m/s, besides the fitted speed band (default 0)")
    parser.add_argument("--mode-aware", action="store_true",
                        help="per-class manoeuvre probabilities (straight / turning grid points), each a "
                             "Clopper-Pearson upper bound of its class's exceedance on the fitting and the "
                             "held-out windows (default: one probability for every grid point)")
    parser.add_argument("--turn-decay", type=_decay, default=None, metavar="auto|D",
                        help="steady bands about a decaying nominal turn, turn rate Omega_0 (1 - D)^(n - 1) in step n "
                             "(docs/forward-model.md, \"Decaying nominal turn\"): auto fits D by least squares on "
                             "the --data flights' turning windows; not with --levels auto (default: the constant turn)")
    parser.add_argument("--turn-rates", type=positive_int, default=None, metavar="COUNT",
                        help="turn-rate grid points over [-0.6, 0.6] rad/s, odd (default: the spec default, 21): the "
                             "filter's grid and the table's; the bands are fitted from the grid point nearest each "
                             "window's turn rate, so they are fitted for this grid (docs/forward-model.md, \"Turn-rate "
                             "grid\"); written to the spec only when given")
    parser.add_argument("--centre", choices=("nearest", "filter"), default="nearest",
                        help="each window's grid point Omega_0 that the steady bands are fitted about: nearest, the "
                             "grid point nearest the last step's turn rate (default), or filter, the most likely grid "
                             "point of the monitor's filter (default settings, as evaluate runs it) at the window's "
                             "first row (docs/forward-model.md, \"Bands about the filter's grid point\")")
    parser.add_argument("--h", type=float, default=0.4, help="table step, s (default 0.4)")
    parser.add_argument("--horizon", type=float, default=6.0, help="longest horizon, s (default 6)")
    parser.set_defaults(func=run)


def _levels(text: str) -> tuple[float, ...] | str:
    import argparse
    if text.strip().lower() == "auto":
        return "auto"
    try:
        levels = tuple(float(c) for c in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of coverages") from None
    return levels


def _decay(text: str):
    if text == "auto":
        return "auto"
    value = float(text)
    if not (math.isfinite(value) and 0.0 <= value < 1.0):
        raise argparse.ArgumentTypeError(f"{text}: need auto or a decay in [0, 1)")
    return value


def run(args) -> int:
    import numpy as np

    from premonitor.estimation.noise import estimate_noise
    from premonitor.evaluation.pipeline import expand_paths
    from premonitor.evaluation.protocol import load_tracks
    from premonitor.io.errors import InputError
    from premonitor.models.calibration import fit, flight_steps, folds_of, held_out_coverage, per_step_probabilities
    from premonitor.models.fixedwing import FixedWingParameters
    from premonitor.table.spec import TableSpec, write_spec_toml

    if not 0.0 < args.coverage < 1.0:
        raise InputError("--coverage", f"{args.coverage!r} is not in (0, 1)")
    auto = args.levels == "auto"
    if (args.level_pool is not None or args.level_count is not None or args.alarm_threshold is not None
            or args.miss_target is not None) and not auto:
        raise InputError("--level-pool/--level-count/--alarm-threshold/--miss-target", "only with --levels auto")
    if args.alarm_threshold is not None and not (0.0 < args.alarm_threshold <= 1.0):
        raise InputError("--alarm-threshold", f"{args.alarm_threshold}: need a threshold in (0, 1]")
    if args.miss_target is not None and not (args.miss_target >= 0.0):
        raise InputError("--miss-target", f"{args.miss_target}: need a rate >= 0")
    if args.level_pool == "auto" or (args.level_pool is not None and (
            not all(0.0 < c < 1.0 for c in args.level_pool) or len(set(args.level_pool)) != len(args.level_pool))):
        raise InputError("--level-pool", "need distinct coverages in (0, 1)")
    if args.band_horizons is not None and not args.per_horizon_bands:
        raise InputError("--band-horizons", "only with --per-horizon-bands")
    if args.per_horizon_bands and (args.levels is not None or args.mode_aware or args.per_step_q):
        raise InputError("--per-horizon-bands", "does not combine with --levels, --mode-aware or --per-step-q "
                                                "(it carries its own per-step manoeuvre probabilities)")
    if args.per_step_q and args.mode_aware:
        raise InputError("--per-step-q", "per-step and mode-aware manoeuvre probabilities do not combine")
    if auto and args.mode_aware:
        raise InputError("--levels", "graded levels and --mode-aware do not combine")
    if args.levels is not None and not auto and (not all(0.0 < c < 1.0 for c in args.levels)
                                    or any(b <= a for a, b in zip(args.levels, args.levels[1:]))):
        raise InputError("--levels", f"{','.join(map(str, args.levels))}: need ascending coverages in (0, 1)")
    if args.levels is not None and args.mode_aware:
        raise InputError("--levels", "graded levels and --mode-aware do not combine")
    if args.turn_decay is not None and args.per_horizon_bands:
        raise InputError("--turn-decay", "does not combine with --per-horizon-bands (not tested with the spliced sets)")
    if args.turn_decay is not None and auto:
        raise InputError("--turn-decay", "does not combine with --levels auto (the level choice's surrogate boxes are "
                                         "in the constant turn's frame): give the levels")
    if not (args.noise_k >= 0 and math.isfinite(args.noise_k)):
        raise InputError("--noise-k", "must be finite and >= 0")
    steps = round(args.horizon / args.h)
    if steps < 1 or abs(steps * args.h - args.horizon) > 1e-9:
        raise InputError("--horizon", f"{args.horizon} s is not a whole number of {args.h} s steps")
    ends = ()
    if args.per_horizon_bands:
        times = (2.0, 4.0) if args.band_horizons is None else args.band_horizons
        if times == "auto" or not times:
            raise InputError("--band-horizons", "need horizons in seconds, e.g. 2,4")
        ends = tuple(round(t / args.h) for t in times)
        if (any(abs(n * args.h - t) > 1e-9 for n, t in zip(ends, times)) or ends[0] < 1 or ends[-1] >= steps
                or any(b <= a for a, b in zip(ends, ends[1:]))):
            raise InputError("--band-horizons", f"{','.join(map(str, times))}: need ascending whole numbers of "
                                                f"{args.h} s steps below --horizon {args.horizon} s")
    files = expand_paths(args.data)
    tracks = load_tracks(files, args.h, args.format)
    from premonitor.io import read_flight
    # noise from the tracks as recorded: resampling interpolates, which hides white noise
    raw = [read_flight(str(f), format=args.format) for f in files]
    names = [str(f) for f in files]
    flights = [flight_steps(t, args.h, name=n) for t, n in zip(tracks, names)]
    try:
        limits = FixedWingParameters(bank_limit=args.bank_limit, roll_rate=args.roll_rate,
                                     velocity_disturbance=args.velocity_disturbance)
    except ValueError as exc:
        raise InputError("--bank-limit/--roll-rate", str(exc)) from None
    if args.turn_rates is not None and args.turn_rates % 2 == 0:
        raise InputError("--turn-rates", f"{args.turn_rates}: need an odd count (a grid point at 0 rad/s)")
    grid_inputs = {} if args.turn_rates is None else {
        "inputs": ((TableSpec.inputs[0][0], TableSpec.inputs[0][1], TableSpec.inputs[0][2], args.turn_rates),)}
    base = TableSpec(forward_kind="fixed-wing", h=args.h, steps=steps, noise_k=args.noise_k, **grid_inputs)
    grid = base.input_grid().points[:, 0]
    if args.centre == "filter":
        from premonitor.estimation.grid import InputGrid
        from premonitor.evaluation.protocol import ProtocolConfig
        from premonitor.evaluation.stream import run_filter
        from premonitor.models.calibration import filter_centres
        from premonitor.monitor.factory import MonitorSettings
        config = ProtocolConfig(h=args.h)
        settings = MonitorSettings(h=args.h)
        filter_grid = InputGrid(grid)
        flights = [_dataclasses.replace(f, centre=filter_centres(run_filter(t, settings, filter_grid, config).posterior,
                                                                 grid)) for f, t in zip(flights, tracks)]
        print("window centres: the filter's most likely grid point at each window's first row")
    if args.turn_decay is not None:
        from premonitor.models.calibration import fit_turn_decay
        decay = (fit_turn_decay(flights, grid, steps, limits.turning_threshold) if args.turn_decay == "auto"
                 else args.turn_decay)
        limits = _dataclasses.replace(limits, turn_decay=decay)
        how = "least squares on the turning windows of the --data flights" if args.turn_decay == "auto" else "given"
        print(f"nominal turn: decay {decay:g} per step (turn rate Omega_0 x {1 - decay:g}^(n-1); {how})")

    def declared(idx):
        vals = [float(np.nanmedian(tracks[i].sigma_velocity)) for i in idx if tracks[i].sigma_velocity is not None]
        return max(vals) if vals else 0.0

    def one_fit(idx, coverage):
        noise = estimate_noise([raw[i] for i in idx])
        return fit([flights[i] for i in idx], grid, steps, coverage, limits, noise, args.noise_k, declared(idx),
                   mode_aware=args.mode_aware, lateral=args.lateral_band or False)

    folds = folds_of(len(flights), args.folds)
    if auto:
        args.levels = _choose_levels(args, flights, grid, steps, limits)

    def calibrate_level(coverage):
        """Fit at ``coverage`` on all flights, print the folds' held-out coverage; the fitted parameters."""
        held_out = {"straight": [0, 0], "turning": [0, 0]}      # held-out windows per class, and how many left
        held_out_steps = np.zeros(steps, dtype=np.int64)         # held-out windows that left by step n
        held_out_windows = 0
        print(f"{len(flights)} flights, {len(folds)} folds, coverage {coverage}, horizon {steps} x {args.h} s")
        if len(folds) > 1:
            print("fold  flights  band b1/rate/B rad/s  heading/distance  q      held-out windows  "
                  "steady coverage (Wilson 95%)  2s/4s/6s  turn band only  bank  roll  speed + manoeuvre distance (assumed)")
            for j, test in enumerate(folds):
                train = [i for i in range(len(flights)) if i not in test]
                f = one_fit(train, coverage)
                cov = held_out_coverage([flights[i] for i in test], f.parameters, grid, steps)
                held_out_steps += np.asarray(cov["left_by_step"], dtype=np.int64)
                held_out_windows += cov["windows"]
                for name, (n_class, left) in cov["class_counts"].items():
                    held_out[name][0] += n_class
                    held_out[name][1] += left
                lo, hi = cov["band_coverage_wilson"]
                q = f.parameters
                by = cov["band_coverage_by_step"]
                at = "/".join(f"{by[min(m, len(by)) - 1]:.3f}" for m in (5, 10, 15))
                print(f"{j:>4}  {len(test):>7}  {q.band_first_step:.3f}/{q.band_rate:.3f}/{q.turn_rate_band:.3f}  "
                      f"{q.heading_band_fraction:.3f}/{q.distance_band_fraction:.3f}       "
                      f"{q.manoeuvre_probability:.3f}  {cov['windows']:>16}  "
                      f"{cov['band_coverage']:.4f} ({lo:.4f}, {hi:.4f})    {at}  {cov['turn_band_coverage']:.4f}          "
                      f"{cov['bank_coverage']:.4f} "
                      f"{cov['roll_rate_coverage']:.4f} {cov['speed_coverage']:.4f}")
        final = one_fit(list(range(len(flights))), coverage)
        p = final.parameters
        rates = "; ".join(f"{name} {n_class} windows, {left} left ({left / max(n_class, 1):.3f})"
                          for name, (n_class, left) in final.class_counts.items())
        print(f"steady-mode exceedance per class of grid point (fitting windows): {rates}")
        if len(folds) > 1:
            rates = "; ".join(f"{name} {n_class} windows, {left} left ({left / max(n_class, 1):.3f})"
                              for name, (n_class, left) in held_out.items())
            print(f"steady-mode exceedance per class of grid point (held-out windows, {len(folds)} folds): {rates}")
        if args.mode_aware:
            import dataclasses
            from premonitor.models.calibration import class_probabilities
            fitted = class_probabilities(final.class_counts)
            if len(folds) > 1:
                crossed = class_probabilities({k: tuple(v) for k, v in held_out.items()})
                fitted = tuple(max(a, b) for a, b in zip(fitted, crossed))
            p = dataclasses.replace(p, manoeuvre_probability_straight=fitted[0], manoeuvre_probability_turning=fitted[1])
            print(f"mode-aware manoeuvre probabilities (Clopper-Pearson 97.5 % upper bounds, the larger of fitting and "
                  f"held-out windows): straight (|Omega_0| < {p.turning_threshold:.2f} rad/s) {fitted[0]:.4f}, "
                  f"turning {fitted[1]:.4f} (one for every grid point: {p.manoeuvre_probability:.4f})")
        print(f"noise: sigma_position {final.sigma_position:.3f} m, sigma_velocity {final.sigma_velocity:.3f} m/s "
              f"(white, estimated on the recorded tracks); declared sigma_velocity {declared(range(len(flights))):.3f} m/s")
        print(f"data at coverage {coverage}: bank {final.bank_limit_data:.1f} deg, roll rate "
              f"{final.roll_rate_data:.1f} deg/s, speed change {final.velocity_change_data:.3f} m/s per step (/sqrt 2); "
              f"roll-in/roll-out events {final.switch_rate * 60:.2f} per minute")
        if p.lateral_band > 0:
            unit = "m per m/s of the initial speed" if p.lateral_band_relative else "m"
            print(f"lateral band {p.lateral_band:.4g} (n h)^{p.lateral_band_power:.3f} {unit} (at 2/4/6 s: "
                  f"{p.lateral_deviation(min(5, steps), args.h):.4g}/{p.lateral_deviation(min(10, steps), args.h):.4g}/"
                  f"{p.lateral_deviation(steps, args.h):.4g})")
        print(f"fit: bank_limit {p.bank_limit:.1f} deg, roll_rate {p.roll_rate:.1f} deg/s, turn_rate_band "
              f"{p.turn_rate_band:.3f} - ({p.turn_rate_band:.3f} - {p.band_first_step:.3f}) {p.band_rate:.3f}^(n - 1) "
              f"rad/s, speed_band {p.speed_band:.3f} - ({p.speed_band:.3f} - {p.speed_band_first_step:.3f}) "
              f"{p.speed_band_rate:.3f}^(n - 1) m/s, heading band ({p.heading_band_fraction:.3f} + ({p.heading_band_first_fraction:.3f} - "
              f"{p.heading_band_fraction:.3f}) {p.heading_band_rate:.3f}^(n - 1)) x h sum b_m "
              f"(at 2/4/6 s: {p.heading_deviation(min(5, steps), args.h):.3f}/{p.heading_deviation(min(10, steps), args.h):.3f}/"
              f"{p.heading_deviation(steps, args.h):.3f} rad away from a turn), inner side ({p.heading_band_in_fraction:.3f} + "
              f"({p.heading_band_in_first_fraction:.3f} - {p.heading_band_in_fraction:.3f}) {p.heading_band_in_rate:.3f}^(n - 1)) "
              f"x h sum b_m ({p.heading_deviation(min(5, steps), args.h, inner=True):.3f}/"
              f"{p.heading_deviation(min(10, steps), args.h, inner=True):.3f}/{p.heading_deviation(steps, args.h, inner=True):.3f} "
              f"rad towards it; turning from |Omega_0| >= {p.turning_threshold:.2f} rad/s), distance band ({p.distance_band_fraction:.3f} + ({p.distance_band_first_fraction:.3f} - "
              f"{p.distance_band_fraction:.3f}) {p.distance_band_rate:.3f}^(n - 1)) x h sum a_m "
              f"({p.distance_deviation(min(5, steps), args.h):.2f}/{p.distance_deviation(min(10, steps), args.h):.2f}/"
              f"{p.distance_deviation(steps, args.h):.2f} m), "
              f"manoeuvre mode's distance band {p.manoeuvre_distance_scale:.3f} x the steady one, "
              f"velocity_disturbance {p.velocity_disturbance:.3f} m/s, velocity_error {p.velocity_error:.3f} m/s, manoeuvre_probability "
              f"{p.manoeuvre_probability:.4f} ({final.windows} windows, {final.band_exceedance:.4f} not steady)")
        if not args.per_step_q:
            return p, ()
        by_step = np.asarray(final.probability_by_step)
        if held_out_windows:
            by_step = np.maximum(by_step, per_step_probabilities(held_out_steps, held_out_windows, coverage))
        by_step = np.minimum(np.maximum.accumulate(by_step), p.manoeuvre_probability)
        at = [min(m, steps) - 1 for m in (5, 10, 15)]
        held = "/".join(f"{held_out_steps[m] / max(held_out_windows, 1):.3f}" for m in at) if held_out_windows else "-"
        print(f"per-step manoeuvre probability q(n) at 2/4/6 s: {'/'.join(f'{by_step[m]:.4f}' for m in at)} (fitting "
              f"windows left by then {'/'.join(f'{final.left_by_step[m] / max(final.windows, 1):.3f}' for m in at)}, "
              f"held-out {held}; the larger Wilson upper bound, at most q {p.manoeuvre_probability:.4f})")
        return p, tuple(float(v) for v in by_step)

    def calibrate_horizons(coverage):
        """``--per-horizon-bands``: fit per horizon on all flights, print the folds' held-out figures; the whole
        window's parameters (``q`` raised to the largest per-step one), the shorter horizons', and ``q(n)``."""
        import dataclasses
        from premonitor.models.calibration import fit_horizons, left_own_band

        def fit_all(idx):
            noise = estimate_noise([raw[i] for i in idx])
            whole, parts = fit_horizons([flights[i] for i in idx], grid, steps, ends, coverage, limits, noise,
                                        args.noise_k, declared(idx), lateral=args.lateral_band or False)
            return whole, parts, [f.parameters for f in parts] + [whole.parameters]

        at = [min(m, steps) - 1 for m in (5, 10, 15)]
        label = "/".join(f"{(n + 1) * args.h:g}s" for n in at)
        print(f"{len(flights)} flights, {len(folds)} folds, coverage {coverage}, horizon {steps} x {args.h} s, "
              f"per-horizon steady bands up to steps {', '.join(map(str, ends))} and {steps}")
        held_within = np.zeros(steps, dtype=np.int64)
        held_windows = 0
        if len(folds) > 1:
            print(f"fold  flights  held-out windows  in own band at {label}  in every band so far at {label}")
            for j, test in enumerate(folds):
                train = [i for i in range(len(flights)) if i not in test]
                _, _, params = fit_all(train)
                own, within, count = left_own_band([flights[i] for i in test], params, ends, grid, steps)
                held_within += within
                held_windows += count
                print(f"{j:>4}  {len(test):>7}  {count:>16}  "
                      f"{'/'.join(f'{1 - own[m] / max(count, 1):.3f}' for m in at):<22}  "
                      f"{'/'.join(f'{1 - within[m] / max(count, 1):.3f}' for m in at)}")
        whole, parts, params = fit_all(list(range(len(flights))))
        own, within, count = left_own_band(flights, params, ends, grid, steps)
        by_step = per_step_probabilities(within, count, coverage)
        if held_windows:
            by_step = np.maximum(by_step, per_step_probabilities(held_within, held_windows, coverage))
        by_step = np.minimum(np.maximum.accumulate(by_step), 1.0)
        p = whole.parameters
        for n, f in zip([*ends, steps], [*parts, whole]):
            b = f.parameters
            print(f"bands fitted on {n}-step windows ({f.windows} windows, {f.band_exceedance:.4f} not steady): "
                  f"turn-rate band at step {n} {b.band(n):.3f} rad/s (whole-window fit {p.band(n):.3f}), heading "
                  f"{b.heading_deviation(n, args.h):.3f} / {b.heading_deviation(n, args.h, inner=True):.3f} rad "
                  f"(whole {p.heading_deviation(n, args.h):.3f} / {p.heading_deviation(n, args.h, inner=True):.3f}), "
                  f"distance {b.distance_deviation(n, args.h):.2f} m (whole {p.distance_deviation(n, args.h):.2f})"
                  + (f", lateral {b.lateral_deviation(n, args.h):.4g} (whole {p.lateral_deviation(n, args.h):.4g})"
                     if b.lateral_band > 0 else ""))
        held = ("/".join(f"{held_within[m] / held_windows:.3f}" for m in at) if held_windows else "-")
        q = max(p.manoeuvre_probability, float(by_step.max()))
        print(f"per-step manoeuvre probability q(n) at {label}: {'/'.join(f'{by_step[m]:.4f}' for m in at)} (fitting "
              f"windows outside their step's own band by then {'/'.join(f'{own[m] / max(count, 1):.3f}' for m in at)}, "
              f"outside some step's band so far {'/'.join(f'{within[m] / max(count, 1):.3f}' for m in at)}, held-out "
              f"{held}; the larger Wilson upper bound of the last two); manoeuvre_probability {q:.4f} (whole-window "
              f"fit {p.manoeuvre_probability:.4f}; the largest q(n) if larger)")
        p = dataclasses.replace(p, manoeuvre_probability=q)
        inner = tuple(tuple(sorted((k, float(v)) for k, v in vars(f.parameters).items())) for f in parts)
        return p, inner, (tuple(float(v) for v in by_step),)

    horizon_forward = ()
    if args.per_horizon_bands:
        p, horizon_forward, by_step = calibrate_horizons(args.coverage)
        levels, inner = (), ()
    elif args.levels is None:
        p, by_step = calibrate_level(args.coverage)
        levels, inner = (), ()
        by_step = (by_step,) if by_step else ()
    else:
        fitted = []
        for level in args.levels:
            print(f"== steady level at coverage {level} ==")
            fitted.append(calibrate_level(level))
        fitted, rows = [f for f, _ in fitted], [r for _, r in fitted]
        # q_j := max(q_j, ..., q_L): still an upper bound of leaving level j, and the piece weights
        # 1 - q_1, q_1 - q_2, ..., q_L are then >= 0 (docs/forward-model.md, "Graded bound"); per step the same
        import dataclasses
        by_step = ()
        if args.per_step_q:
            rows = np.array(rows)
            by_step = tuple(tuple(float(v) for v in np.max(rows[j:], axis=0)) for j in range(len(rows)))
        q = [f.manoeuvre_probability for f in fitted]
        q = [max(q[j:]) for j in range(len(q))]
        fitted = [dataclasses.replace(f, manoeuvre_probability=v) for f, v in zip(fitted, q)]
        p = fitted[-1]
        levels = tuple(args.levels)
        inner = tuple(tuple(sorted((k, float(v)) for k, v in vars(f).items())) for f in fitted[:-1])
        weights = [1 - q[0], *(a - b for a, b in zip(q, q[1:])), q[-1]]
        print(f"graded levels {', '.join(f'{c:g}' for c in levels)}: manoeuvre probabilities "
              f"{', '.join(f'{v:.4f}' for v in q)} (non-increasing); piece weights "
              f"{', '.join(f'{w:.4f}' for w in weights)}")
        if by_step:
            at = [min(m, steps) - 1 for m in (5, 10, 15)]
            print("per-step manoeuvre probabilities at 2/4/6 s (non-increasing across levels): "
                  + "; ".join(f"{c:g} {'/'.join(f'{row[m]:.4f}' for m in at)}" for c, row in zip(levels, by_step)))
    spec = TableSpec(forward_kind="fixed-wing", h=args.h, steps=steps, noise_k=args.noise_k, **grid_inputs,
                     forward=tuple(sorted((k, float(v)) for k, v in vars(p).items())),
                     steady_levels=levels, level_forward=inner, manoeuvre_probability_by_step=by_step,
                     horizon_steps=ends if horizon_forward else (), horizon_forward=horizon_forward)
    what = f"coverage {args.coverage}" if not levels else f"steady levels {', '.join(f'{c:g}' for c in levels)}"
    if horizon_forward:
        what += f", per-horizon steady bands up to steps {', '.join(map(str, ends))}"
    if auto:
        what += " (chosen by --levels auto on inner held-out flights)"
    write_spec_toml(spec, args.out, header=f"premonitor calibrate: {len(flights)} flights, {what}")
    print(f"spec written to {args.out} ({spec.cells} cells x {len(levels) + 1 if levels else 2} pieces); build it with "
          f"'premonitor precompute --spec {args.out} --out TABLE.npz'", file=sys.stderr)
    return 0


def _choose_levels(args, flights, grid, steps, limits) -> tuple[float, ...]:
    """``--levels auto``: the level set chosen on the inner held-out flights of ``--data`` (printed)."""
    from premonitor.io.errors import InputError
    from premonitor.models.levels import (DEFAULT_COUNT, DEFAULT_MISS_TARGET, DEFAULT_POOL, DEFAULT_THRESHOLD,
                                          FALSE_ALARM_CAP, choose_levels)

    pool = tuple(sorted(args.level_pool)) if args.level_pool is not None else DEFAULT_POOL
    count = args.level_count if args.level_count is not None else DEFAULT_COUNT
    theta = args.alarm_threshold if args.alarm_threshold is not None else DEFAULT_THRESHOLD
    target = args.miss_target if args.miss_target is not None else DEFAULT_MISS_TARGET
    if count > len(pool):
        raise InputError("--level-count", f"{count} levels from a pool of {len(pool)}")
    try:
        choice = choose_levels(flights, grid, steps, limits, pool=pool, count=count, folds=args.folds,
                               threshold=theta, miss_target=target, per_step=args.per_step_q,
                               lateral=args.lateral_band or False)
    except ValueError as exc:
        raise InputError("--levels auto", str(exc)) from None

    def meets(c):
        return round(c.worst_missed, 9) <= target

    ranked = sorted(choice.candidates, key=lambda c: (not meets(c), -round(c.score, 9)))
    unit = ("contiguous time blocks of the one --data flight (no second flight to split by)" if choice.blocks
            else f"inner folds of the {len(flights)} --data flights")
    print(f"== choosing {count} steady levels of {', '.join(f'{c:g}' for c in pool)} (or one) on {choice.folds} "
          f"{unit} ({choice.windows} held-out windows) ==")
    print(f"criterion: mean over 2/4/6 s of the surrogate operating curve's area up to {FALSE_ALARM_CAP:.0%} false "
          f"alarms (normalised), among the candidates whose surrogate missed-collision rate at threshold {theta:g} "
          f"is at most {target:.1%} at every horizon; refused: a level's q refuted by the held-out windows "
          f"(Wilson lower bound above q)")
    print(f"levels              score   2s/4s/6s               q (inner mean)        held-out left         "
          f"refuted  missed at {theta:g} 2s/4s/6s  surrogate recall/FA at {theta:g}")
    best_area = max([c for c in ranked if choice.all_refuted or not c.refuted], key=lambda c: round(c.score, 9))
    shown = ranked[:10] + [c for c in ranked[10:] if c.levels in (choice.levels, best_area.levels)]
    for c in shown:
        print(f"{','.join(f'{v:g}' for v in c.levels):<18}  {c.score:.4f}  "
              f"{'/'.join(f'{v:.3f}' for v in c.per_horizon):<21}  {'/'.join(f'{v:.3f}' for v in c.probabilities):<20}  "
              f"{'/'.join(f'{v:.3f}' for v in c.held_out_left):<20}  {','.join(f'{v:g}' for v in c.refuted) or '-':<7}  "
              f"{'/'.join(f'{v:.3f}' for v in c.missed):<21}  {c.recall_at_threshold:.3f}/{c.false_alarm_at_threshold:.3f}")
    refused = sum(1 for c in choice.candidates if c.refuted)
    note = " (every candidate refused: chosen among all)" if choice.all_refuted else ""
    feasible = sum(1 for c in choice.candidates if meets(c) and (choice.all_refuted or not c.refuted))
    if choice.constraint_met:
        constraint = f"{feasible} meet the missed-collision target"
    else:
        constraint = (f"none meets the missed-collision target {target:.1%} at {theta:g}: the smallest worst-horizon "
                      f"surrogate missed rate is taken")
    print(f"{len(choice.candidates)} candidates, {refused} refused{note}; {constraint}; best area without the "
          f"constraint: {', '.join(f'{v:g}' for v in best_area.levels)} ({best_area.score:.4f}); chosen: "
          f"{', '.join(f'{v:g}' for v in choice.levels)}")
    return choice.levels

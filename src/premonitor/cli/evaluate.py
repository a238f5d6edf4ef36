"""``premonitor evaluate``: the paper's Section VI protocol on any set of flights."""

from __future__ import annotations

import shlex
import sys

from premonitor.cli.common import nonneg_float, parse_horizons, positive_float, positive_int, unit_open_float


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="Table I / Table II evaluation on recorded flights",
        description="Run the paper's evaluation protocol (docs/evaluation.md) on flight files: segments with 8 s of "
                    "history, obstacles at 0-200 m from the true position at each horizon, both predictors "
                    "(reach table and sampling) at eps 0.3, theta 0.95. Writes table1.csv/.md, table2.md, "
                    "fig4.png, fig2.png and summary.json into --out, and beside them reliability.csv, "
                    "operating_point.csv, soc.csv, report.md and their figures; --placement unselected adds "
                    "obstacles placed from what is known at t0 and encounters.csv; --baselines adds cv, ct, "
                    "disc and ct-conformal to every table and curve.")
    parser.add_argument("--data", nargs="+", required=True, metavar="PATH",
                        help="flight files in any supported format (a folder stands for its files; an ALFA "
                             "sequence folder is one flight)")
    parser.add_argument("--format", default="auto", help="input format for every file (default auto)")
    parser.add_argument("--horizons", default="2,4,6", help="prediction horizons in seconds (default 2,4,6)")
    parser.add_argument("--distances", default="0,10,20,50,70,100,200",
                        help="obstacle distances in metres (default 0,10,20,50,70,100,200)")
    parser.add_argument("--segments", type=positive_int, default=200,
                        help="segments in all, half straight and half curved (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the segment draw, sides and sampler (default 0)")
    parser.add_argument("--table", help="reach table file (default: precompute --preset in this run, timed)")
    parser.add_argument("--preset", default="paper-ct", help="table preset to precompute (default paper-ct)")
    parser.add_argument("--workers", type=positive_int, help="precompute worker processes (default: all cores)")
    parser.add_argument("--label", help="name of this data set, written into summary.json")
    parser.add_argument("--no-figures", action="store_true", help="skip every figure")
    parser.add_argument("--placement", choices=("paper", "unselected"), default="paper",
                        help="paper (default): Table I's obstacles on or beside the realised position only; "
                             "unselected: also obstacles placed from what is known at t0 at every admissible tick, "
                             "and encounters (reliability.csv, soc.csv, encounters.csv)")
    parser.add_argument("--baselines", action="store_true",
                        help="also score the baselines: cv, ct, disc (fixed margin) and ct-conformal (margin fitted "
                             "on other flights)")
    parser.add_argument("--methods", default="",
                        help="comma-separated registered methods to score beside reach and sampling")
    parser.add_argument("--folds", type=positive_int,
                        help="K folds of flights: report per fold and pooled; fitted methods are fitted on the other "
                             "folds (default: leave one flight out for fitting, pooled report)")
    parser.add_argument("--baseline-margin", type=nonneg_float, default=5.0,
                        help="margin in m of cv, ct and disc at their operating point (default 5)")
    parser.add_argument("--alpha", type=unit_open_float, default=0.05,
                        help="miscoverage of ct-conformal at its operating point (default 0.05)")
    parser.add_argument("--obstacles-per-horizon", type=positive_int, default=24,
                        help="unselected obstacles per tick and horizon (default 24)")
    parser.add_argument("--sigma-position", type=positive_float, default=1.0,
                        help="GPS position standard deviation in m for rows without one (default 1.0)")
    parser.add_argument("--sigma-velocity", type=positive_float, default=0.5,
                        help="GPS velocity standard deviation in m/s for rows without one (default 0.5)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    parser.set_defaults(func=run)


def _distances(text: str) -> tuple[float, ...]:
    from premonitor.io.errors import InputError
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError("--distances", f"{text!r} is not a comma-separated list of metres") from None
    if not values or any(not (v >= 0 and v < float("inf")) for v in values):
        raise InputError("--distances", f"{text!r}: distances must be finite and >= 0")
    return values


def run(args) -> int:
    from premonitor.evaluation.methods import BASELINES
    from premonitor.evaluation.pipeline import evaluate
    from premonitor.evaluation.protocol import ProtocolConfig
    from premonitor.evaluation.stream import UnselectedConfig
    from premonitor.monitor.factory import MonitorSettings
    config = ProtocolConfig(horizons=parse_horizons(args.horizons), distances=_distances(args.distances),
                            segments=args.segments, seed=args.seed)
    settings = MonitorSettings(epsilon=0.3, threshold=0.95, samples_per_point=100, seed=config.seed,
                               horizons=tuple(config.horizons), h=config.h, sigma_position=args.sigma_position,
                               sigma_velocity=args.sigma_velocity)
    methods = (BASELINES if args.baselines else ()) + tuple(m.strip() for m in args.methods.split(",") if m.strip())
    command = "premonitor " + shlex.join(sys.argv[1:]) if sys.argv and "premonitor" in sys.argv[0] else None
    log = lambda msg: print(msg, file=sys.stderr)  # noqa: E731
    try:
        summary = evaluate(args.data, args.out, config, table=args.table, preset_name=args.preset,
                           workers=args.workers, label=args.label, command=command, figures=not args.no_figures,
                           data_format=args.format, log=log, placement=args.placement, methods=methods,
                           folds=args.folds, settings=settings, baseline_margin=args.baseline_margin,
                           alpha=args.alpha, unselected=UnselectedConfig(per_horizon=args.obstacles_per_horizon))
    except ValueError as exc:
        from premonitor.io.errors import InputError
        raise InputError("evaluate", str(exc)) from None
    reach0 = [r for r in summary["table1"] if r["question"] == "at_horizon"]
    fn = {m: sum(r[f"{m}_fn"] for r in reach0) for m in ("reach", "sampling")}
    fp = {m: sum(r[f"{m}_fp"] for r in reach0) for m in ("reach", "sampling")}
    used = summary["segments_used"]
    print(f"{used['straight']} straight + {used['curved']} curved segments; at-horizon false negatives: reach "
          f"{fn['reach']}, sampling {fn['sampling']}; false positives: reach {fp['reach']}, sampling "
          f"{fp['sampling']}; {summary['timing']['total_s']:.1f} s. Results in {args.out}")
    for method, counts in summary["t0_status"].items():
        unknown = sum(v for k, v in counts.items() if k in ("UNKNOWN", "SKIPPED"))
        if unknown:
            why = "; ".join(f"{n} x {r}" for r, n in summary["t0_unknown_reasons"].get(method, {}).items())
            print(f"{method}: {unknown} t0 tick(s) UNKNOWN (counted as alarms): {why}")
    fb = summary["table2"].get("online_fallback", {}).get("ticks", 0)
    if fb:
        print(f"reach: {fb} t0 tick(s) answered by online reach computation (speed outside the table; timed apart "
              "in table2.md)")
    if "unselected" in summary:
        u = summary["unselected"]
        for method, reasons in u["unknown_reasons"].items():
            n = u["tick_status"].get(method, {}).get("UNKNOWN", 0)
            if n:
                print(f"{method}: {n} unselected tick(s) UNKNOWN: " + "; ".join(f"{c} x {r}" for r, c in
                                                                               reasons.items()))
        ops = [r for r in summary["operating_point"]["unselected"] if r["question"] == "at_horizon"
               and r["fold"] == "all"]
        print(f"unselected placement: {u['ticks']} ticks, {u['rows']} rows; recall / false-alarm rate at the "
              "operating point, per horizon:")
        for method in summary["methods"]:
            cells = ", ".join(f"{r['horizon_s']:g} s {_pct(r['recall'])} / {_pct(r['false_alarm_rate'])}"
                              for r in ops if r["method"] == method)
            print(f"  {method}: {cells}")
    for w in summary.get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    return 0


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f} %"

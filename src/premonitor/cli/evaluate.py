"""``premonitor evaluate``: the paper's Section VI protocol on any set of flights."""

from __future__ import annotations

import shlex
import sys

from premonitor.cli.common import parse_horizons, positive_int


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="Table I / Table II evaluation on recorded flights",
        description="Run the paper's evaluation protocol (docs/evaluation.md) on flight files: segments with 8 s of "
                    "history, obstacles at 0-200 m from the true position at each horizon, both predictors "
                    "(reach table and sampling) at eps 0.3, theta 0.95. Writes table1.csv/.md, table2.md, "
                    "fig4.png, fig2.png and summary.json into --out.")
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
    parser.add_argument("--no-figures", action="store_true", help="skip fig4.png and fig2.png")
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
    from premonitor.evaluation.pipeline import evaluate
    from premonitor.evaluation.protocol import ProtocolConfig
    config = ProtocolConfig(horizons=parse_horizons(args.horizons), distances=_distances(args.distances),
                            segments=args.segments, seed=args.seed)
    command = "premonitor " + shlex.join(sys.argv[1:]) if sys.argv and "premonitor" in sys.argv[0] else None
    log = lambda msg: print(msg, file=sys.stderr)  # noqa: E731
    summary = evaluate(args.data, args.out, config, table=args.table, preset_name=args.preset, workers=args.workers,
                       label=args.label, command=command, figures=not args.no_figures, data_format=args.format,
                       log=log)
    reach0 = [r for r in summary["table1"] if r["question"] == "at_horizon"]
    fn = {m: sum(r[f"{m}_fn"] for r in reach0) for m in ("reach", "sampling")}
    fp = {m: sum(r[f"{m}_fp"] for r in reach0) for m in ("reach", "sampling")}
    used = summary["segments_used"]
    print(f"{used['straight']} straight + {used['curved']} curved segments; at-horizon false negatives: reach "
          f"{fn['reach']}, sampling {fn['sampling']}; false positives: reach {fp['reach']}, sampling "
          f"{fp['sampling']}; {summary['timing']['total_s']:.1f} s. Results in {args.out}")
    return 0

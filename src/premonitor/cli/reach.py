"""``premonitor reach``: one cell's reach sets in the body frame, printed for checking.

Example::

    premonitor reach --model ct --speed 20 --turn-rate 0.1 --steps 15 --degree 2 --json
"""

from __future__ import annotations

import json
import math

import numpy as np

from premonitor.io.errors import InputError


def register(subparsers) -> None:
    """Add the ``reach`` subcommand."""
    p = subparsers.add_parser("reach", help="compute one cell's sound reach sets (body frame)",
                              description="Print each step's enclosing polygons (vertex lists), the full-state "
                                          "interval hull and the forward-model parameters used.")
    p.add_argument("--model", choices=("ct", "dubins"), default="ct")
    p.add_argument("--speed", type=float, required=True, help="lower end of the speed cell (m/s)")
    p.add_argument("--speed-width", type=float, default=0.1, help="width of the speed cell (m/s, default 0.1)")
    p.add_argument("--turn-rate", type=float, default=0.0, help="CT: initial turn rate (rad/s)")
    p.add_argument("--inputs", type=float, nargs="+", default=None,
                   help="initial inputs (overrides --turn-rate; Dubins: u_v u_psi)")
    p.add_argument("--steps", type=int, default=15)
    p.add_argument("--h", type=float, default=0.4, help="step length (s)")
    p.add_argument("--degree", type=int, default=2)
    p.add_argument("--split", type=int, default=1)
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--heading-support", action="store_true",
                   help="CT: cap the sets by heading-sector support bounds (forward_kind ct-heading, issue 11)")
    p.set_defaults(func=run)


def _finite(name, value, minimum=None, strict=False):
    if value is None or not math.isfinite(value):
        raise InputError(name, "must be finite")
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        raise InputError(name, f"must be {'>' if strict else '>='} {minimum}")


def run(args) -> int:
    """Compute and print; returns 0."""
    from premonitor.models import get_forward_model
    from premonitor.reachability import compute_reach_sets

    _finite("--speed", args.speed, 0.0)
    _finite("--speed-width", args.speed_width, 0.0)
    _finite("--h", args.h, 0.0, strict=True)
    if args.degree not in (1, 2, 3):
        raise InputError("--degree", "must be 1, 2 or 3")
    if args.split < 1 or args.split > 64:
        raise InputError("--split", "must be in 1..64")
    if args.steps < 1 or args.steps > 100:
        raise InputError("--steps", "must be in 1..100")
    fm = get_forward_model(args.model)
    if args.heading_support:
        if args.model != "ct":
            raise InputError("--heading-support", "needs --model ct")
        from premonitor.models.ctheading import CTHeadingForwardModel
        fm = CTHeadingForwardModel(fm.parameters, h=args.h)
    n_in = len(fm.model.input_names)
    inputs = args.inputs if args.inputs is not None else [args.turn_rate] * (1 if n_in == 1 else 0)
    if args.inputs is None and n_in != 1:
        inputs = [0.0] * n_in
    if len(inputs) != n_in:
        raise InputError("--inputs", f"model {args.model} needs {n_in} inputs {fm.model.input_names}")
    for v in inputs:
        _finite("--inputs/--turn-rate", v)
    sets = compute_reach_sets(fm, [args.speed], [args.speed + args.speed_width], [inputs], args.steps, args.h,
                              degree=args.degree, split=args.split)
    params = {"model": args.model, "forward_kind": "ct-heading" if args.heading_support else "default", "h": args.h, "degree": args.degree, "split": args.split,
              "initial_low": sets.initial_low[0].tolist(), "initial_high": sets.initial_high[0].tolist(),
              "initial_inputs": list(map(float, inputs)), "state_names": list(fm.model.state_names),
              "input_names": list(fm.model.input_names),
              "disturbance_half_widths": sets.disturbance_half_widths.tolist(),
              "forward_parameters": {k: float(v) for k, v in vars(fm.parameters).items()}}
    steps = []
    for k in range(sets.steps):
        polys = []
        for poly in sets.vertices[0, k]:
            keep = np.ones(len(poly), dtype=bool)
            keep[1:] = np.any(poly[1:] != poly[:-1], axis=1)
            polys.append(poly[keep].tolist())
        steps.append({"step": k + 1, "time": (k + 1) * args.h, "polygons": polys,
                      "hull_low": sets.hull_low[0, k].tolist(), "hull_high": sets.hull_high[0, k].tolist(),
                      "input_low": sets.input_low[0, k].tolist(), "input_high": sets.input_high[0, k].tolist()})
    if args.json:
        print(json.dumps({"parameters": params, "steps": steps}))
        return 0
    print(f"premonitor reach: model {args.model}, body frame (+x = initial heading), h = {args.h} s, "
          f"degree {args.degree}, split {args.split}")
    print(f"initial box {dict(zip(fm.model.state_names, zip(params['initial_low'], params['initial_high'])))}, "
          f"inputs {dict(zip(fm.model.input_names, params['initial_inputs']))}")
    print(f"forward model {params['forward_parameters']}")
    for st in steps:
        hull = ", ".join(f"{n} [{lo:.4f}, {hi:.4f}]" for n, lo, hi in
                         zip(fm.model.state_names, st["hull_low"], st["hull_high"]))
        print(f"step {st['step']:2d} (t = {st['time']:.1f} s): {hull}")
        for i, poly in enumerate(st["polygons"]):
            print(f"  polygon {i}: " + " ".join(f"({x:.4f}, {y:.4f})" for x, y in poly))
    return 0

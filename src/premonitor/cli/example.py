"""``premonitor example dubins``: the paper's Example 5.2."""

from __future__ import annotations

import numpy as np


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "example", help="reproduce a worked example of the paper",
        description="Reproduce a worked example of the paper. 'dubins': Example 5.2 (two measurements, "
                    "400-point grid, sampling probability of an obstacle at t = 4h, Fig. 2).")
    parser.add_argument("name", choices=("dubins",), help="which example")
    parser.add_argument("--samples", type=int, default=100, help="simulations per grid point (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    parser.add_argument("--figure", default="example-dubins.png", help="figure file (default example-dubins.png)")
    parser.set_defaults(func=run)


def run(args) -> int:
    from premonitor.evaluation.example52 import MEASUREMENT_NOISE, OBSTACLE, plot_example_52, run_example_52
    if args.samples < 1:
        raise ValueError("--samples must be >= 1")
    result = run_example_52(args.samples, args.seed)
    w = result.posterior
    support = np.flatnonzero(w >= 1e-3)
    print("Example 5.2 (Dubins): x(0) = [0, 0, 2, 1.57], x(0.5) = [-0.01, 0.81, 1.85, 1.58], "
          f"400 grid points, measurement sigmas {MEASUREMENT_NOISE}")
    print(f"posterior support (weight >= 1e-3): {len(support)} grid points holding {w[support].sum():.4f}")
    u = result.grid.points[support]
    print(f"  u_v in [{u[:, 0].min():+.3f}, {u[:, 0].max():+.3f}], u_psi in [{u[:, 1].min():+.3f}, {u[:, 1].max():+.3f}]")
    mode, mean = result.grid.points[np.argmax(w)], w @ result.grid.points
    print(f"  mode (u_v, u_psi) = ({mode[0]:+.3f}, {mode[1]:+.3f}), mean = ({mean[0]:+.3f}, {mean[1]:+.3f})")
    print(f"obstacle {OBSTACLE} (xmin, xmax, ymin, ymax) at t = 4h: sampling probability "
          f"{result.sampling_probability:.3f} ({args.samples} simulations per grid point, seed {args.seed}; "
          "paper: 0.047 sampling, 0.0862 reach bound)")
    from premonitor.evaluation.example52 import reach_bound_52
    bound, reach_vertices, reach_weights = reach_bound_52(result)
    print(f"reach-set upper bound: {bound:.4f} (sound sets of all 400 grid points)")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax_a, ax_b) = plt.subplots(1, 2, figsize=(11, 5.5))
    plot_example_52(result, ax=ax_a)
    ax_a.set_title(f"(a) simulations: probability {result.sampling_probability:.3f}")
    if reach_vertices is not None:
        plot_example_52(result, ax=ax_b, reach_vertices=reach_vertices, reach_weights=reach_weights, samples=False)
        ax_b.set_title(f"(b) reach sets: upper bound {bound:.3f}")
    fig.tight_layout()
    fig.savefig(args.figure, dpi=120)
    plt.close(fig)
    print(f"figure: {args.figure}")
    return 0

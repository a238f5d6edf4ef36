"""Paper Example 5.2: the Dubins model, two measurements, a 400-point grid.

Measurements ``x(0) = [0, 0, 2, 1.57]`` and ``x(0.5) = [-0.01, 0.81, 1.85, 1.58]``
(x, y, v, psi), ``h = 0.5`` s, a uniform prior over a 20 x 20 grid of cell centres
on ``[-0.5, 0.5]^2`` (u_v, u_psi), epsilon = 0.3.  The paper states no measurement
noise and no obstacle coordinates; we use standard deviations (0.1 m, 0.1 m,
0.05 m/s, 0.01 rad) and the obstacle ``[-0.5, 0.5] x [4.5, 5.1]`` m (ahead of
the vehicle, beyond its most probable position at ``t = 4h``), chosen because it
gives a sampling probability near the paper's 0.047 (0.044 for seeds 0-2; it is
a Monte-Carlo estimate).  The reach bound is higher than the paper's 0.0862
because our Dubins forward-model bounds (``DubinsForwardParameters``; the
paper gives none) let the speed and heading drift further in 4 steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from premonitor.estimation.grid import FilterConfig, GridBayesFilter, InputGrid
from premonitor.geometry.obstacles import ObstacleSet, box
from premonitor.geometry.transforms import to_world_frame
from premonitor.models.dubins import Dubins, DubinsForwardModel
from premonitor.prediction.sampling import SamplingPredictor

MEASUREMENTS = ((0.0, np.array([0.0, 0.0, 2.0, 1.57])), (0.5, np.array([-0.01, 0.81, 1.85, 1.58])))
MEASUREMENT_NOISE = (0.1, 0.1, 0.05, 0.01)
OBSTACLE = (-0.5, 0.5, 4.5, 5.1)
STEPS = 4
H = 0.5


@dataclass(frozen=True)
class Example52Result:
    """Posterior and sampling figures of Example 5.2."""

    grid: InputGrid
    posterior: np.ndarray
    obstacles: ObstacleSet
    sampling_probability: float
    samples_world: np.ndarray   # (STEPS, K, M, 2)
    state: np.ndarray


def run_example_52(samples_per_point: int = 100, seed: int = 0) -> Example52Result:
    """Run the filter over the two measurements and the sampling query."""
    grid = InputGrid.cell_centres((-0.5, -0.5), (0.5, 0.5), (20, 20))
    filt = GridBayesFilter(Dubins(), grid, FilterConfig(epsilon=0.3, measurement_noise=MEASUREMENT_NOISE))
    for t, z in MEASUREMENTS:
        update = filt.update(t, z)
    state = MEASUREMENTS[-1][1]
    obstacles = ObstacleSet((box(*OBSTACLE, name="O"),))
    sampler = SamplingPredictor(DubinsForwardModel(), H, samples_per_point, seed)
    body = sampler.simulate(float(state[2]), grid.points, STEPS)
    world = to_world_frame(body, state[:2], state[3])
    from premonitor.geometry.tests import points_in_convex_polygons
    hit = points_in_convex_polygons(world[STEPS - 1], obstacles.vertices)[..., 0].any(axis=1)
    return Example52Result(grid, update.posterior, obstacles, float(update.posterior @ hit), world, state)


def plot_example_52(result: Example52Result, ax=None, reach_vertices=None, reach_weights=None,
                    samples: bool = True):
    """Fig. 2 equivalent: samples at ``t = 4h`` shaded by posterior weight (a), reach sets if given (b).

    Returns the artists drawn.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon
    if ax is None:
        _, ax = plt.subplots()
    drawn = []
    meas = np.array([z for _, z in MEASUREMENTS])
    drawn += ax.plot(meas[:, 0], meas[:, 1], "b-o", ms=3, label="measurements")
    if samples:
        keep = result.posterior >= 1e-4
        pts = result.samples_world[STEPS - 1][keep]
        shade = np.repeat(result.posterior[keep], pts.shape[1])
        drawn.append(ax.scatter(pts[..., 0].ravel(), pts[..., 1].ravel(), s=2, c=shade, cmap="Greys",
                                vmin=-0.3 * result.posterior.max(), vmax=result.posterior.max(),
                                label="samples at t = 4h"))
    if reach_vertices is not None:
        wmax = max(float(np.max(reach_weights)), 1e-12)
        for verts, w in zip(reach_vertices, reach_weights):
            patch = Polygon(verts, closed=True, facecolor=str(1 - 0.8 * w / wmax), edgecolor="0.3", lw=0.3, alpha=0.5)
            ax.add_patch(patch)
            drawn.append(patch)
    mean = np.einsum("k,kmd->d", result.posterior, result.samples_world[STEPS - 1]) / result.samples_world.shape[2]
    drawn += ax.plot(*mean, "o", mfc="none", mec="r", ms=9, label="mean position after 4 steps")
    xmin, xmax, ymin, ymax = OBSTACLE
    rect = Polygon([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], closed=True, fill=False, ec="k", lw=1.5)
    ax.add_patch(rect)
    drawn.append(rect)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="lower left")
    return drawn


def reach_bound_52(result: Example52Result, min_weight: float = 1e-4, degree: int = 2):
    """Reach-set upper bound of Example 5.2 at ``t = 4h``.

    Sound reach sets of the Dubins forward model (:func:`premonitor.reachability.compute_reach_sets`,
    the measured speed as a point cell) for all 400 grid points; the bound is the summed posterior
    weight of grid points whose step-4 set meets the obstacle.  Only the drawing leaves out the
    sets of grid points below ``min_weight``.

    Returns
    -------
    (float, numpy.ndarray, numpy.ndarray)
        The bound, world-frame polygons ``(M, V, 2)`` of the step-4 sets of grid points with weight
        >= ``min_weight`` and the posterior weight of each polygon's grid point ``(M,)`` (for
        :func:`plot_example_52`).
    """
    from premonitor.geometry.tests import convex_polygons_intersect
    from premonitor.reachability import compute_reach_sets
    state = result.state
    speed = float(state[2])
    k = len(result.grid)
    sets = compute_reach_sets(DubinsForwardModel(), np.full(k, speed), np.full(k, speed), result.grid.points,
                              steps=STEPS, h=H, degree=degree, split=1)
    world = to_world_frame(sets.vertices[:, STEPS - 1], state[:2], state[3])        # (K, P, V, 2)
    obstacle = result.obstacles.vertices[0]
    meets = convex_polygons_intersect(world, obstacle[None, None]).any(axis=1)   # (K,)
    bound = float(result.posterior[meets].sum())
    keep = result.posterior >= min_weight
    pieces = world.shape[1]
    return bound, world[keep].reshape(-1, *world.shape[-2:]), np.repeat(result.posterior[keep], pieces)

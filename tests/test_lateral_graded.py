"""Graded tables with a lateral band at every level (issue 10): each level's clipped piece holds that level's
banded trajectories, the pieces nest, the bound is at least the innermost level's clipped-set figure, and the
level choice's surrogate sees the band."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from premonitor.geometry.obstacles import ObstacleSet, box
from premonitor.models.fixedwing import FixedWingParameters
from premonitor.models.levels import surrogate_boxes
from premonitor.reachability.extremes import fixed_wing_trajectories
from premonitor.reachability.zonotope import points_in_polygons, polygon_area
from premonitor.table import TablePredictor, precompute
from premonitor.table.spec import TableSpec
from premonitor.table.store import ReachTable
from test_lateral_band import BANDED, H, STEPS, _own_offsets

# two steady levels, each with its own lateral band (the outer one wider, as a higher coverage fits it) and
# manoeuvre probability (non-increasing), then the manoeuvre piece
INNER = dataclasses.replace(BANDED, turn_rate_band=0.3, heading_band_fraction=0.6, lateral_band=0.8,
                            lateral_band_power=2.0, manoeuvre_probability=0.4)
OUTER = dataclasses.replace(BANDED, lateral_band=1.6, lateral_band_power=2.0, manoeuvre_probability=0.1)
BASE = dict(speed_min=16.0, speed_max=19.0, speed_cell=1.0, inputs=(("turn_rate", -0.4, 0.4, 5),), steps=STEPS,
            forward_kind="fixed-wing")


def _fw(p: FixedWingParameters) -> tuple:
    return tuple(sorted((k, float(x)) for k, x in dataclasses.asdict(p).items()))


def _spec(inner: FixedWingParameters, outer: FixedWingParameters) -> TableSpec:
    return TableSpec(**BASE, forward=_fw(outer), steady_levels=(0.5, 0.9), level_forward=(_fw(inner),))


@pytest.fixture(scope="module")
def tables():
    plain = lambda p: dataclasses.replace(p, lateral_band=0.0, lateral_band_power=0.0)  # noqa: E731
    return precompute(_spec(INNER, OUTER), workers=1), precompute(_spec(plain(INNER), plain(OUTER)), workers=1)


def _inside(outer, inner):
    return np.all(points_in_polygons(outer[..., None, :, :], inner, tol=0.0), axis=-1)


def test_each_levels_banded_trajectories_lie_in_its_clipped_piece(tables):
    """0 violations: level j's adversarial steady paths whose offset across the constant-turn path is within
    level j's own band after step n lie in stored piece j at step n; manoeuvre paths (no band) in the last
    piece; the pieces nest; the band bites (inner pieces smaller than the same graded spec's without it)."""
    table, plain = tables
    spec = table.spec
    edges, grid = spec.speed_edges(), spec.input_grid().points[:, 0]
    rng = np.random.default_rng(11)
    bad = kept = 0
    models = spec.level_forward_models()
    for cell in range(spec.speed_cells):
        for j, omega in enumerate(grid):
            lo, hi = edges[cell], edges[cell + 1]
            for piece, fm in enumerate(models):
                traj, init = fixed_wing_trajectories(fm, lo, hi, omega, rng, 1500, return_initial=True)
                off = _own_offsets(traj, init, omega)
                for m in range(STEPS):
                    pts = traj[off[:, m] <= fm.parameters.lateral_deviation(m + 1, H), m]
                    bad += int((~points_in_polygons(table.vertices[cell, j, m, piece][None], pts)).sum())
                    kept += len(pts)
            traj = fixed_wing_trajectories(spec.manoeuvre_forward_model(), lo, hi, omega, rng, 500)
            for m in range(STEPS):
                bad += int((~points_in_polygons(table.vertices[cell, j, m, 2][None], traj[:, m])).sum())
    assert bad == 0 and kept > 40_000
    for piece in (1, 2):
        assert np.all(_inside(table.vertices[:, :, :, piece], table.vertices[:, :, :, piece - 1]))
    areas = [(polygon_area(table.vertices[c, j, m, 0]), polygon_area(plain.vertices[c, j, m, 0]))
             for c in range(3) for j in range(5) for m in range(STEPS)]
    assert all(a <= b * (1 + 1e-6) for a, b in areas)
    assert sum(a < 0.95 * b for a, b in areas) > len(areas) // 4


def _inner_piece(table: ReachTable) -> ReachTable:
    """The innermost (clipped) piece alone, as a one-piece table without a manoeuvre mode."""
    one = dataclasses.replace(table.spec, steady_levels=(), level_forward=(),
                              forward=_fw(dataclasses.replace(INNER, manoeuvre_probability=0.0)))
    return dataclasses.replace(table, spec=one, vertices=np.ascontiguousarray(table.vertices[:, :, :, :1]))


def test_graded_lateral_bound_is_at_least_the_inner_clipped_level(tables):
    """With nested pieces the graded bound ``sum_j c_j A_j`` (c_j >= 0, sum 1, A_1 <= A_j) is at least A_1, the
    weight whose innermost clipped set meets the obstacle, and 1 where all of it does; it lies strictly
    between somewhere (the outer levels add to the bound)."""
    table, _ = tables
    pred = TablePredictor(table, noise_k=0.0)
    inner = TablePredictor(_inner_piece(table), noise_k=0.0)
    grid = table.grid_points
    rng = np.random.default_rng(4)
    state = np.array([0.0, 17.5, 0.0, 0.0])
    above = full = 0
    for trial in range(60):
        weights = rng.dirichlet(np.ones(len(grid)) * 0.3)
        x, y = rng.uniform(0, 110), rng.uniform(-40, 40)
        r = 2.0 if trial % 3 else 60.0                    # some obstacles wide enough to meet every set
        obstacles = ObstacleSet((box(x - r, x + r, y - r, y + r),))
        got = pred.predict(state, grid, weights, obstacles, (3, 5, 8, 15))
        a1 = inner.predict(state, grid, weights, obstacles, (3, 5, 8, 15))
        assert np.all(got.at_horizon >= a1.at_horizon - 1e-12)
        assert np.all(got.within_horizon >= a1.within_horizon - 1e-12)
        assert np.all(got.at_horizon[a1.at_horizon >= 1 - 1e-12] >= 1 - 1e-9)
        above += int(np.any(got.at_horizon > a1.at_horizon + 1e-6))
        full += int(np.any(a1.at_horizon >= 1 - 1e-12))
    assert above > 5 and full > 0


def test_surrogate_boxes_are_clipped_to_the_lateral_band():
    """The level choice's surrogate set is the band's strip across the path where the heading box is wider, and
    the unbanded box where it is narrower."""
    from types import SimpleNamespace
    n, steps = 4, STEPS
    win = SimpleNamespace(heading=np.zeros((n, steps)), initial_speed=np.array([16.0, 18.0, 20.0, 30.0]),
                          grid_point=np.array([0.0, 0.1, -0.1, 0.0]), ground_speed=np.full((n, steps), 18.0))
    linear = dataclasses.replace(OUTER, lateral_band=3.0, lateral_band_power=1.0)    # wider than the box early on
    banded = surrogate_boxes(win, linear, H)
    free = surrogate_boxes(win, dataclasses.replace(OUTER, lateral_band=0.0, lateral_band_power=0.0), H)
    band = np.array([linear.lateral_deviation(m, H) for m in range(1, steps + 1)])
    np.testing.assert_array_equal(banded[2], np.maximum(free[2], -band))
    np.testing.assert_array_equal(banded[3], np.minimum(free[3], band))
    np.testing.assert_array_equal(banded[0], free[0])
    assert np.any(banded[3] < free[3]) and np.any(banded[3] == free[3])

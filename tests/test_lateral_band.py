"""The steady mode's lateral band (``lateral_band``): sound clipped sets, the band bites, calibration recovers it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import BANDED_STEADY
from premonitor.io.track import Track
from premonitor.models.calibration import (fit, flight_steps, held_out_coverage, lateral_offsets,
                                           window_deviations)
from premonitor.models.fixedwing import FixedWingForwardModel, FixedWingParameters
from premonitor.reachability import compute_reach_sets
from premonitor.reachability.extremes import fixed_wing_trajectories
from premonitor.reachability.zonotope import points_in_polygons, polygon_area
from premonitor.table.build import _clip_strip, clip_lateral
from premonitor.table.spec import TableSpec

H = 0.4
STEPS = 15
BANDED = FixedWingParameters(**BANDED_STEADY, tight_sets=2.0)
LATERAL = dataclasses.replace(BANDED, lateral_band=1.3, lateral_band_power=2.2)
# relative to the initial speed: about LATERAL's band at 18 m/s
RELATIVE = dataclasses.replace(BANDED, lateral_band=0.072, lateral_band_power=2.2, lateral_band_relative=1.0)


def _own_offsets(traj: np.ndarray, initial: np.ndarray, omega0: float) -> np.ndarray:
    """``(n, N)`` |lateral offset| of each path from the constant-turn path of its own initial state."""
    n, steps = traj.shape[:2]
    state = np.zeros((n * (steps + 1), 4))
    rows = np.arange(n) * (steps + 1)
    state[rows] = initial[:, [0, 2, 1, 3]]                       # (x, y, vx, vy) rows as lateral_offsets reads
    for k in range(steps):
        state[rows + k + 1, :2] = traj[:, k]
    return lateral_offsets(state, rows, np.full(n, omega0), steps, H)


@pytest.mark.parametrize("params", [LATERAL, RELATIVE], ids=["metres", "relative"])
@pytest.mark.parametrize("speed, omega0", [(3.0, 0.0), (8.0, -0.6), (12.0, 0.3), (18.0, 0.0), (18.0, 0.6),
                                           (24.0, -0.24), (29.8, 0.06)])
def test_clipped_sets_hold_every_trajectory_inside_the_lateral_band(speed, omega0, params):
    """0 violations: every adversarial steady path whose offset after step n is within L_n lies in the clipped
    polygon of step n; the clip bites (smaller polygons, from 12 m/s) and the test sees it (the clipped polygons shrunk by
    3 % about their vertex mean lose kept points)."""
    rng = np.random.default_rng(int(speed * 100 + omega0 * 10))
    fm = FixedWingForwardModel(params, h=H, steady=True)
    plain = FixedWingForwardModel(BANDED, h=H, steady=True)
    v, o = np.array([speed]), np.array([[omega0]])
    sets = compute_reach_sets(fm, v, v + 0.1, o, steps=STEPS, h=H)
    assert np.array_equal(sets.vertices, compute_reach_sets(plain, v, v + 0.1, o, steps=STEPS, h=H).vertices)
    clipped = clip_lateral(sets, fm, v, v + 0.1, o[:, 0])
    traj, initial = fixed_wing_trajectories(fm, speed, speed + 0.1, omega0, rng, 6000, return_initial=True)
    offsets = _own_offsets(traj, initial, omega0)
    bands = np.array([params.lateral_deviation(n, H) for n in range(1, STEPS + 1)])[None, :]
    if params.lateral_band_relative:
        bands = bands * np.hypot(initial[:, 1], initial[:, 3])[:, None]       # the path's own initial speed
    kept = bad = lost = 0
    smaller = 0
    for k in range(STEPS):
        inside_band = offsets[:, k] <= bands[:, k]
        pts = traj[inside_band, k]
        poly = clipped.vertices[0, k]                                   # (1, V, 2)
        bad += int((~points_in_polygons(poly, pts)).sum())
        centre = poly.mean(axis=-2, keepdims=True)
        lost += int((~points_in_polygons(centre + 0.97 * (poly - centre), pts)).sum())
        kept += len(pts)
        smaller += polygon_area(poly[0]) < 0.99 * polygon_area(sets.vertices[0, k, 0])
    assert kept > 5000
    assert bad == 0
    assert lost > 0
    if speed >= 12.0:       # slow cells: their sets are narrower than the band (and the heading error widens it)
        assert smaller >= 5


def test_clip_is_the_exact_intersection():
    """The clip of a convex polygon by a strip contains the exact (shapely) intersection and has its area."""
    shapely = pytest.importorskip("shapely.geometry")
    from scipy.spatial import ConvexHull
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(300):
        pts = rng.normal(size=(12, 2)) * 5
        hull = pts[ConvexHull(pts).vertices]
        a = rng.uniform(0, 2 * math.pi)
        nu = np.array([math.cos(a), math.sin(a)])
        lo, hi = sorted(rng.uniform(-6, 6, 2))
        clip = shapely.Polygon(_clip_strip(hull, nu, lo, hi))
        t = np.array([-nu[1], nu[0]])
        strip = shapely.Polygon([lo * nu - 100 * t, hi * nu - 100 * t, hi * nu + 100 * t, lo * nu + 100 * t])
        ref = shapely.Polygon(hull).intersection(strip)
        if ref.is_empty:
            continue
        assert clip.buffer(1e-7).contains(ref)
        assert abs(clip.area - ref.area) <= 1e-6 * max(1.0, ref.area)
        checked += 1
    assert checked > 100


def test_no_lateral_band_leaves_the_sets_and_specs_alone():
    """Without the band the sets are returned as they are, the manoeuvre mode is never clipped, and the
    spec's JSON has no lateral fields (older specs and tables unchanged)."""
    v, o = np.array([18.0]), np.array([[0.3]])
    fm = FixedWingForwardModel(BANDED, h=H, steady=True)
    sets = compute_reach_sets(fm, v, v + 0.1, o, steps=5, h=H)
    assert clip_lateral(sets, fm, v, v + 0.1, o[:, 0]) is sets
    man = FixedWingForwardModel(LATERAL, h=H, steady=False)
    msets = compute_reach_sets(man, v, v + 0.1, o, steps=5, h=H)
    assert clip_lateral(msets, man, v, v + 0.1, o[:, 0]) is msets
    assert man.lateral_strip(3, v, v + 0.1, o[:, 0], np.array([10.0])) is None
    forward = tuple(sorted((k, float(x)) for k, x in dataclasses.asdict(BANDED).items()))
    doc = TableSpec(forward_kind="fixed-wing", forward=forward).to_dict()
    assert "lateral_band" not in doc["forward"] and "lateral_band_power" not in doc["forward"]
    with_band = TableSpec(forward_kind="fixed-wing", forward=tuple(sorted((k, float(x)) for k, x in
                                                                       dataclasses.asdict(LATERAL).items())))
    assert with_band.to_dict()["forward"]["lateral_band"] == 1.3
    with pytest.raises(ValueError):
        FixedWingParameters(lateral_band=1.0, lateral_band_power=0.0)


def _synthetic_track(seed: int, seconds: float = 600.0, noise: float = 0.02) -> Track:
    """A CT flight at 16-20 m/s whose turn rate is a stationary AR(1) process (0.4 s steps, exact CT steps)."""
    rng = np.random.default_rng(seed)
    n = int(seconds / H)
    t = np.arange(n) * H
    om = np.zeros(n)
    for i in range(1, n):
        om[i] = 0.97 * om[i - 1] + rng.normal(0, noise)
    speed = 18.0 + 2.0 * np.sin(t / 40.0)
    psi = np.concatenate([[0.0], np.cumsum(om[:-1] * H)])
    vx, vy = speed * np.cos(psi), speed * np.sin(psi)
    x = np.concatenate([[0.0], np.cumsum(vx[:-1] * H)])
    y = np.concatenate([[0.0], np.cumsum(vy[:-1] * H)])
    return Track(t, x, y, vx, vy, np.full(n, 0.3), np.full(n, 0.2), name=f"synthetic-{seed}")


def test_lateral_offsets_of_an_exact_constant_turn_are_zero():
    """A track flown exactly on the constant-turn path of its first state has offset 0 at every step."""
    omega, v = 0.3, 18.0
    t = np.arange(40) * H
    psi = 0.7 + omega * t
    x = 5.0 + v * (np.sin(psi) - math.sin(0.7)) / omega
    y = -2.0 - v * (np.cos(psi) - math.cos(0.7)) / omega
    state = np.stack([x, y, v * np.cos(psi), v * np.sin(psi)], axis=1)
    off = lateral_offsets(state, np.arange(0, 20), np.full(20, omega), STEPS, H)
    assert np.max(off) < 1e-9
    moved = state.copy()
    moved[5:, :2] += 3.0 * np.stack([-np.sin(psi[5:]), np.cos(psi[5:])], axis=1)   # 3 m across the path
    off = lateral_offsets(moved, np.array([0]), np.array([omega]), STEPS, H)
    assert np.allclose(off[0, 4:], 3.0, atol=1e-6) and np.max(off[0, :4]) < 1e-9


def test_calibrated_lateral_band_holds_its_coverage_on_new_flights():
    """Fitted on synthetic flights, the steady mode with the lateral band holds about ``coverage`` of the
    windows of flights it did not see; the band is part of the steady test (narrower band, fewer steady)."""
    grid = np.linspace(-0.6, 0.6, 21)
    train = [flight_steps(_synthetic_track(s, 900.0), H) for s in range(4)]
    test = [flight_steps(_synthetic_track(s, 900.0), H) for s in range(10, 14)]
    coverage = 0.8
    params = fit(train, grid, STEPS, coverage, FixedWingParameters(velocity_disturbance=0.0), lateral=True).parameters
    assert params.lateral_band > 0 and 0.5 <= params.lateral_band_power <= 3.0
    relative = fit(train, grid, STEPS, coverage, FixedWingParameters(velocity_disturbance=0.0),
                   lateral="relative").parameters
    assert relative.lateral_band_relative == 1.0 and params.lateral_band_relative == 0.0
    assert coverage - 0.05 <= held_out_coverage(test, relative, grid, STEPS)["band_coverage"] <= 1.0
    plain = fit(train, grid, STEPS, coverage, FixedWingParameters(velocity_disturbance=0.0)).parameters
    assert plain.lateral_band == 0.0
    held = held_out_coverage(test, params, grid, STEPS)["band_coverage"]
    assert coverage - 0.05 <= held <= 1.0
    narrow = dataclasses.replace(params, lateral_band=0.5 * params.lateral_band)
    assert held_out_coverage(test, narrow, grid, STEPS)["band_coverage"] < held
    win = window_deviations(test[0], grid, STEPS)
    assert win.lateral is not None and win.lateral.shape == win.turn.shape


def test_stored_per_horizon_table_holds_the_banded_trajectories():
    """A precomputed per-horizon table with a lateral band in every horizon's steady model: each model's
    adversarial trajectories within its lateral band lie in the stored steady piece at that horizon's steps, the
    manoeuvre trajectories (no lateral band) in piece 1 at every step; the stored steady sets are smaller than
    the same spec's without the band."""
    from premonitor.table import precompute
    base = dict(speed_min=16.0, speed_max=19.0, speed_cell=1.0, inputs=(("turn_rate", -0.4, 0.4, 5),), steps=STEPS,
                forward_kind="fixed-wing")

    def spec(params):
        two = dataclasses.replace(params, turn_rate_band=0.4, heading_band_fraction=0.6)
        fw = lambda p: tuple(sorted((k, float(x)) for k, x in dataclasses.asdict(p).items()))  # noqa: E731
        return TableSpec(**base, forward=fw(params), horizon_steps=(5,), horizon_forward=(fw(two),),
                         manoeuvre_probability_by_step=(tuple(np.linspace(0.1, 0.3, STEPS)),))

    table = precompute(spec(dataclasses.replace(LATERAL, lateral_band=1.0, lateral_band_power=2.0)), workers=1)
    plain = precompute(spec(BANDED), workers=1)
    edges, grid = table.spec.speed_edges(), table.spec.input_grid().points[:, 0]
    rng = np.random.default_rng(5)
    bad = kept = 0
    manoeuvre = table.spec.manoeuvre_forward_model()
    for cell in range(table.spec.speed_cells):
        for j, omega in enumerate(grid):
            lo, hi = edges[cell], edges[cell + 1]
            for first, stop, fm in table.spec.steady_step_groups():
                traj, init = fixed_wing_trajectories(fm, lo, hi, omega, rng, 1500, steps=stop, return_initial=True)
                off = _own_offsets(traj, init, omega)
                for m in range(first, stop):
                    pts = traj[off[:, m] <= fm.parameters.lateral_deviation(m + 1, H), m]
                    bad += int((~points_in_polygons(table.vertices[cell, j, m, 0][None], pts)).sum())
                    kept += len(pts)
            traj = fixed_wing_trajectories(manoeuvre, lo, hi, omega, rng, 500, steps=STEPS)
            for m in range(STEPS):
                bad += int((~points_in_polygons(table.vertices[cell, j, m, 1][None], traj[:, m])).sum())
    assert bad == 0 and kept > 20_000
    areas = [(polygon_area(table.vertices[c, j, m, 0]), polygon_area(plain.vertices[c, j, m, 0]))
             for c in range(3) for j in range(5) for m in range(STEPS)]
    assert all(a <= b * (1 + 1e-6) for a, b in areas)
    assert sum(a < 0.95 * b for a, b in areas) > len(areas) // 4

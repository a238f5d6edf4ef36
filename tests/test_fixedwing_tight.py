"""Tighter fixed-wing sets (``tight_sets``): sound against adversarial simulation, never larger, and they bite."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import BANDED_STEADY
from premonitor.models.fixedwing import (SPEED_FLOOR, TIGHT_CANDIDATES, TIGHT_FINE_STEPS, FixedWingForwardModel,
                                         FixedWingParameters)
from premonitor.reachability import compute_reach_sets
from premonitor.reachability.extremes import fixed_wing_trajectories
from premonitor.reachability.support import directions
from premonitor.reachability.zonotope import points_in_polygons, polygon_area
from premonitor.table.spec import TableSpec, preset

H = 0.4
STEPS = 15

# a calibrated-looking steady mode (bands on turn rate, speed, heading both sides, distance) and the ALFA preset
BANDED = FixedWingParameters(**BANDED_STEADY)
ALFA = preset("alfa-fixed-wing").forward_parameters()
PX4 = preset("px4-fixed-wing").forward_parameters()     # no bands, a velocity disturbance: every limit manoeuvre


def _tight(p: FixedWingParameters) -> FixedWingParameters:
    return dataclasses.replace(p, tight_sets=1.0)


def _tight2(p: FixedWingParameters) -> FixedWingParameters:
    return dataclasses.replace(p, tight_sets=2.0)


def _cells(speeds, omegas):
    v = np.repeat(np.asarray(speeds, dtype=float), len(omegas))
    o = np.tile(np.asarray(omegas, dtype=float), len(speeds))
    return v, o


def _containment(params, speeds, omegas, per_cell, seed, shrink=0.0):
    """Violations (points outside the stored-style set: polygon, position box) over both modes, and the count."""
    rng = np.random.default_rng(seed)
    v, o = _cells(speeds, omegas)
    bad = total = 0
    for steady in (True, False):
        fm = FixedWingForwardModel(params, h=H, steady=steady)
        sets = compute_reach_sets(fm, v, v + 0.1, o, steps=STEPS, h=H)
        verts = sets.vertices
        if shrink:
            centre = verts.mean(axis=-2, keepdims=True)
            verts = centre + (1 - shrink) * (verts - centre)
        d = directions(TIGHT_CANDIDATES)
        low, high = map(np.array, zip(*[fm.initial_box(a, a + 0.1) for a in v]))
        caps = fm.position_support_steps(STEPS, low, high, o[:, None], d)       # every cell at once (bit for bit)
        for b in range(len(v)):
            traj = fixed_wing_trajectories(fm, v[b], v[b] + 0.1, o[b], rng, per_cell)
            for k in range(STEPS):
                inside = points_in_polygons(verts[b, k], traj[:, k])
                if not shrink:
                    inside &= np.all(traj[:, k] @ d.T <= caps[k][b][None, :] + 1e-9, axis=1)
                    inside &= np.all((traj[:, k] >= sets.hull_low[b, k, [0, 2]] - 1e-9)
                                     & (traj[:, k] <= sets.hull_high[b, k, [0, 2]] + 1e-9), axis=1)
                bad += int((~inside).sum())
            total += len(traj)
    return bad, total


def _containment_levels(levels, speeds, omegas, per_cell, seed):
    """:func:`_containment` of several tight levels of one model on the same trajectories: violations per level.

    ``tight_sets`` changes the bounds, not the model, so one draw of adversarial trajectories per cell and mode is
    checked against every level's sets (polygon, caps, position box); each level sees all of them."""
    assert len({dataclasses.replace(p, tight_sets=0.0) for p in levels}) == 1      # one model, several levels
    rng = np.random.default_rng(seed)
    v, o = _cells(speeds, omegas)
    bad, total = [0] * len(levels), 0
    d = directions(TIGHT_CANDIDATES)
    for steady in (True, False):
        models = [FixedWingForwardModel(p, h=H, steady=steady) for p in levels]
        sets = [compute_reach_sets(fm, v, v + 0.1, o, steps=STEPS, h=H) for fm in models]
        low, high = map(np.array, zip(*[models[0].initial_box(a, a + 0.1) for a in v]))
        caps = [fm.position_support_steps(STEPS, low, high, o[:, None], d) for fm in models]   # every cell at once
        for b in range(len(v)):
            traj = fixed_wing_trajectories(models[0], v[b], v[b] + 0.1, o[b], rng, per_cell)
            for i, level in enumerate(sets):
                for k in range(STEPS):
                    inside = points_in_polygons(level.vertices[b, k], traj[:, k])
                    inside &= np.all(traj[:, k] @ d.T <= caps[i][k][b][None, :] + 1e-9, axis=1)
                    inside &= np.all((traj[:, k] >= level.hull_low[b, k, [0, 2]] - 1e-9)
                                     & (traj[:, k] <= level.hull_high[b, k, [0, 2]] + 1e-9), axis=1)
                    bad[i] += int((~inside).sum())
            total += len(traj)
    return bad, total


@pytest.mark.parametrize("level", [1, 2])
def test_tight_sets_hold_adversarial_trajectories(level):
    """0 violations (polygon, caps in 96 directions, position box) in >= 10^5 adversarial trajectories (x 15 steps)
    over 69 cells, both modes, three models, slow cells (3 m/s: speed band above the lowest speed) included, for
    ``tight_sets = 1`` and ``2`` (level 2: the exact program over the speed changes, "Tighter sets, level 2")."""
    tight, seed = {1: (_tight, 40), 2: (_tight2, 240)}[level]
    speeds, omegas = (3.0, 9.0, 16.0, 23.0, 29.8), (-0.6, -0.3, 0.0, 0.12, 0.42, 0.6)
    total = 0
    for i, params in enumerate((tight(BANDED), tight(ALFA))):
        bad, n = _containment(params, speeds, omegas, 900, seed=seed + i)
        assert bad == 0, (i, bad)
        total += n
    bad, n = _containment(tight(PX4), speeds[1:4], (-0.6, 0.0, 0.3), 300, seed=seed + 4)
    assert bad == 0
    total += n
    assert total >= 100_000


@pytest.mark.slow
def test_tight_sets_hold_many_more_trajectories():
    """10^6 more adversarial trajectories over a denser grid of cells (grid ends and slow cells included), each
    checked against both tight levels' sets (level 1 and level 2: ``tight_sets`` 1 and 2)."""
    speeds = (2.0, 4.5, 7.0, 11.0, 14.0, 18.0, 21.5, 25.0, 27.5, 29.9)
    omegas = (-0.6, -0.54, -0.36, -0.18, -0.06, 0.0, 0.06, 0.24, 0.48, 0.6)
    total = 0
    for i, params in enumerate((BANDED, ALFA)):
        bad, n = _containment_levels((_tight(params), _tight2(params)), speeds, omegas, 2500, seed=140 + i)
        assert bad == [0, 0], (i, bad)
        total += n
    assert total >= 1_000_000


def test_shrunk_tight_sets_are_escaped():
    """The simulation reaches the sets' edges: the same sets shrunk by 3 % about their vertex mean lose points."""
    bad, _ = _containment(_tight(BANDED), (9.0, 18.0, 26.0), (-0.3, 0.0, 0.42), 600, seed=7, shrink=0.03)
    assert bad > 0


@pytest.mark.parametrize("params", [BANDED, ALFA, PX4], ids=["banded", "alfa", "px4"])
def test_tight_bounds_never_larger(params):
    """The tight caps are at most the default ones in every direction and step, and the tight polygons are never
    larger in area (each set keeps the smallest of the reduced, the uniform and the zonotope polygon)."""
    v, o = _cells((2.5, 8.0, 17.0, 29.8), (-0.6, -0.18, 0.0, 0.3, 0.6))
    d = directions(TIGHT_CANDIDATES)
    for steady in (True, False):
        old = FixedWingForwardModel(params, h=H, steady=steady)
        new = FixedWingForwardModel(_tight(params), h=H, steady=steady)
        assert old.support_candidates == 0 and new.support_candidates == TIGHT_CANDIDATES
        low, high = map(np.array, zip(*[old.initial_box(a, a + 0.1) for a in v]))
        a = old.position_support_steps(STEPS, low, high, o[:, None], d)
        b = new.position_support_steps(STEPS, low, high, o[:, None], d)
        # every cell, slow ones (speed band at or above the lowest speed) included
        slow = np.array([old.speed_deviation(STEPS) >= max(lo, SPEED_FLOOR) for lo in low[:, 1]])
        assert params is PX4 or slow.sum() >= 5
        for k in range(STEPS):
            # from TIGHT_FINE_STEPS on, the tight caps are bounded in the 24 uniform directions only (inf elsewhere)
            cols = slice(None) if k < TIGHT_FINE_STEPS else slice(None, None, TIGHT_CANDIDATES // 24)
            assert np.all(np.isfinite(b[k][:, cols]))
            assert np.all(b[k][:, cols] <= a[k][:, cols])
        s_old = compute_reach_sets(old, v, v + 0.1, o, steps=STEPS, h=H)
        s_new = compute_reach_sets(new, v, v + 0.1, o, steps=STEPS, h=H)
        area_old = polygon_area(s_old.vertices)
        area_new = polygon_area(s_new.vertices)
        assert np.all(area_new <= area_old * (1 + 1e-9) + 1e-9)


def test_tight_bounds_are_tighter_where_the_distance_band_binds():
    """Summation by parts on the cosine bounds themselves: with the distance band binding, the 4 s and 6 s caps of
    straight and turning flight fall by 8 % or more in some directions (the default bound puts the whole distance
    allowance on the best direction's cosine), and within 0.1 % along the track (the distance band decides both there)."""
    d = directions(TIGHT_CANDIDATES)
    old = FixedWingForwardModel(BANDED, h=H)
    new = FixedWingForwardModel(_tight(BANDED), h=H)
    low, high = old.initial_box(18.0, 18.1)
    for omega0 in (0.0, 0.3):
        u0 = np.array([[omega0]])
        a = old.position_support_steps(STEPS, low[None], high[None], u0, d)
        b = new.position_support_steps(STEPS, low[None], high[None], u0, d)
        for k in (9, 14):
            pos = (a[k][0] > 1.0) & np.isfinite(b[k][0])
            assert np.min(b[k][0][pos] / a[k][0][pos]) < 0.92, (omega0, k)
    assert b[14][0][0] == pytest.approx(a[14][0][0], rel=1e-3)


def test_batched_support_equals_per_step_calls():
    """The engine's batched hook gives each step's position_support bit for bit (default and tight)."""
    v, o = _cells((3.0, 15.0, 29.0), (-0.6, 0.0, 0.24))
    d = directions(24)
    for params in (BANDED, _tight(BANDED), PX4):
        for steady in (True, False):
            fm = FixedWingForwardModel(params, h=H, steady=steady)
            low, high = map(np.array, zip(*[fm.initial_box(a, a + 0.1) for a in v]))
            batched = fm.position_support_steps(STEPS, low, high, o[:, None], d)
            for k in (0, 4, 9, 14):
                assert np.array_equal(batched[k], fm.position_support(k, low, high, o[:, None], d))


def test_tight_sets_is_an_opt_in_spec_field():
    spec = TableSpec(forward_kind="fixed-wing", forward=tuple(dataclasses.asdict(BANDED).items()))
    assert "tight_sets" not in spec.to_json()            # default specs (and their tables) unchanged
    tight = TableSpec(forward_kind="fixed-wing", forward=tuple(dataclasses.asdict(_tight(BANDED)).items()))
    assert '"tight_sets": 1.0' in tight.to_json()
    assert TableSpec.from_dict(tight.to_dict()) == tight
    assert tight.forward_model().support_candidates == TIGHT_CANDIDATES
    assert tight.manoeuvre_forward_model().support_candidates == TIGHT_CANDIDATES
    with pytest.raises(ValueError, match="tight_sets"):
        FixedWingParameters(tight_sets=0.5)


def test_floored_speed_is_held_at_slow_cells_and_negative_speeds_escape():
    """The model's moving speed is floored at 0 (the magnitude of the ground velocity; a reversal is the heading's
    business).  At slow cells, where the speed band reaches the cell's lowest speed, both the default sets and the
    tight ones hold every adversarial trajectory with the floor; a simulator that lets the moving speed go negative
    (not a future of the model) escapes the steady ones, so the floor is what these trajectories press against."""
    v, o = _cells((2.0, 3.0, 5.0, 7.0), (-0.6, 0.0, 0.42))
    escaped = {}
    for params in (BANDED, _tight(BANDED)):
        for steady in (True, False):
            fm = FixedWingForwardModel(params, h=H, steady=steady)
            assert all(fm.speed_deviation(STEPS) >= fm.initial_box(a, a + 0.1)[0][1] for a in v)   # all slow
            sets = compute_reach_sets(fm, v, v + 0.1, o, steps=STEPS, h=H)
            for floor in (True, False):
                rng = np.random.default_rng(5)
                bad = n = 0
                for b in range(len(v)):
                    traj = fixed_wing_trajectories(fm, v[b], v[b] + 0.1, o[b], rng, 500, floor_speed=floor)
                    n += len(traj)
                    for k in range(STEPS):
                        bad += int((~points_in_polygons(sets.vertices[b, k], traj[:, k])).sum())
                if floor:
                    assert bad == 0, (params.tight_sets, steady, bad)
                    assert n >= 5000
                else:
                    escaped[(params.tight_sets, steady)] = bad
    assert escaped[(0.0, True)] > 0 and escaped[(1.0, True)] > 0, escaped


def test_default_sets_hold_adversarial_trajectories():
    """The default path (tight_sets 0) is sound for the floored model: 0 violations in >= 10^5 adversarial
    trajectories (x 15 steps) over 30 cells, both modes, slow cells (2-7 m/s, speed band above the lowest speed)
    included."""
    speeds, omegas = (2.0, 4.5, 7.0, 16.0, 29.8), (-0.6, -0.3, 0.0, 0.42, 0.6, 0.12)
    bad, n = _containment(BANDED, speeds, omegas, 1700, seed=60)
    assert bad == 0 and n >= 100_000, (bad, n)


def test_tight_candidates_pass_equals_separate_passes():
    """The tight path's one pass (every candidate for the first TIGHT_FINE_STEPS steps, then every 4th) gives what
    separate passes in the 96 and in the 24 uniform directions give, bit for bit."""
    v, o = _cells((2.0, 6.0, 15.0, 29.0), (-0.6, 0.0, 0.24))
    d96 = directions(TIGHT_CANDIDATES)
    for params in (_tight(BANDED), _tight(PX4)):
        for steady in (True, False):
            fm = FixedWingForwardModel(params, h=H, steady=steady)
            low, high = map(np.array, zip(*[fm.initial_box(a, a + 0.1) for a in v]))
            one = fm.position_support_steps(STEPS, low, high, o[:, None], d96)
            fine = fm.position_support_steps(TIGHT_FINE_STEPS, low, high, o[:, None], d96)
            coarse = fm.position_support_steps(STEPS, low, high, o[:, None], directions(24))
            for k in range(STEPS):
                if k < TIGHT_FINE_STEPS:
                    assert np.array_equal(one[k], fine[k])
                else:
                    assert np.array_equal(one[k][:, ::4], coarse[k])
                    assert np.all(np.isinf(np.delete(one[k], np.s_[::4], axis=1)))


# ---- tight_sets = 2: the exact program over the speed changes (docs/forward-model.md, "Tighter sets, level 2") ----

def test_shrunk_tight2_sets_are_escaped():
    """The same simulation reaches the level-2 sets' edges: shrunk by 2 % about their vertex mean they lose points,
    in both modes."""
    for steady in (True, False):
        rng = np.random.default_rng(9)
        fm = FixedWingForwardModel(_tight2(BANDED), h=H, steady=steady)
        v, o = _cells((9.0, 18.0, 26.0), (-0.3, 0.0, 0.42))
        sets = compute_reach_sets(fm, v, v + 0.1, o, steps=STEPS, h=H)
        centre = sets.vertices.mean(axis=-2, keepdims=True)
        shrunk = centre + 0.98 * (sets.vertices - centre)
        bad = 0
        for b in range(len(v)):
            traj = fixed_wing_trajectories(fm, v[b], v[b] + 0.1, o[b], rng, 300)
            bad += sum(int((~points_in_polygons(shrunk[b, k], traj[:, k])).sum()) for k in (4, 9, 14))
        assert bad > 0, steady


@pytest.mark.parametrize("params", [BANDED, ALFA, PX4], ids=["banded", "alfa", "px4"])
def test_tight2_bounds_never_larger_than_tight1(params):
    """Level 2's caps are at most level 1's in every direction and step (it takes the smaller), and its polygons are
    never larger in area, at every cell (slow cells included) and in both modes."""
    v, o = _cells((2.5, 8.0, 17.0, 29.8), (-0.6, -0.18, 0.0, 0.3, 0.6))
    d = directions(TIGHT_CANDIDATES)
    for steady in (True, False):
        one = FixedWingForwardModel(_tight(params), h=H, steady=steady)
        two = FixedWingForwardModel(_tight2(params), h=H, steady=steady)
        assert two.support_candidates == TIGHT_CANDIDATES
        low, high = map(np.array, zip(*[one.initial_box(a, a + 0.1) for a in v]))
        a = one.position_support_steps(STEPS, low, high, o[:, None], d)
        b = two.position_support_steps(STEPS, low, high, o[:, None], d)
        for k in range(STEPS):
            cols = slice(None) if k < TIGHT_FINE_STEPS else slice(None, None, TIGHT_CANDIDATES // 24)
            assert np.all(np.isfinite(b[k][:, cols]))
            assert np.all(b[k][:, cols] <= a[k][:, cols])
        area_one = polygon_area(compute_reach_sets(one, v, v + 0.1, o, steps=STEPS, h=H).vertices)
        area_two = polygon_area(compute_reach_sets(two, v, v + 0.1, o, steps=STEPS, h=H).vertices)
        assert np.all(area_two <= area_one * (1 + 1e-9) + 1e-9)


def test_tight2_bounds_bite_where_the_lengths_couple():
    """One initial speed for every step and the per-step speed bounds inside the distance band: at 18 m/s the 2 s
    and 4 s steady caps fall below level 1's by 2 % of the set's extent or more in some direction, turning or not."""
    d = directions(TIGHT_CANDIDATES)
    one = FixedWingForwardModel(_tight(BANDED), h=H)
    two = FixedWingForwardModel(_tight2(BANDED), h=H)
    low, high = one.initial_box(18.0, 18.1)
    for omega0 in (-0.6, 0.0, 0.3):
        u0 = np.array([[omega0]])
        a = one.position_support_steps(STEPS, low[None], high[None], u0, d)
        b = two.position_support_steps(STEPS, low[None], high[None], u0, d)
        for k in (4, 9):
            cols = slice(None) if k < TIGHT_FINE_STEPS else slice(None, None, TIGHT_CANDIDATES // 24)
            extent = np.max(a[k][0][cols] + np.roll(a[k][0][cols], a[k][0][cols].size // 2))   # widest width
            assert np.max(a[k][0][cols] - b[k][0][cols]) > 0.02 * extent, (omega0, k)


def test_speed_chain_is_the_linear_program():
    """The chain program (``_SpeedChain``) gives the optimum of the linear program it solves, step by step: max
    sum_n w_n (1 + e_n) over e_n in [-lo_n, hi_n], |e_1 + ... + e_n| <= F_n (random problems, scipy's HiGHS)."""
    from scipy.optimize import linprog

    from premonitor.models.fixedwing import _SpeedChain

    rng = np.random.default_rng(3)
    for trial in range(40):
        N = int(rng.integers(1, 12))
        w = rng.normal(size=(N, 3))
        lo = rng.uniform(0, 1.2, N)
        hi = rng.uniform(0, 1.2, N)
        F = rng.uniform(0, 2.0, N) if trial % 4 else np.full(N, np.inf)
        chain = _SpeedChain(1, 3, N)
        for n in range(N):
            got = chain.add(w[n][None, :], lo[n:n + 1], hi[n:n + 1], F[n:n + 1])[0]
            m = n + 1
            L = np.tril(np.ones((m, m)))
            finite = np.isfinite(F[:m])
            A = np.vstack([L[finite], -L[finite]])
            ub = np.concatenate([F[:m][finite], F[:m][finite]])
            for j in range(3):
                res = linprog(-w[:m, j], A_ub=A if len(ub) else None, b_ub=ub if len(ub) else None,
                              bounds=list(zip(-lo[:m], hi[:m])), method="highs")
                assert res.status == 0
                assert got[j] == pytest.approx(np.sum(w[:m, j]) - res.fun, abs=1e-9), (trial, n, j)


def test_tight2_batched_and_candidate_passes_agree():
    """Level 2's batched hook gives each step's position_support bit for bit, and its one candidates pass what
    separate passes in the 96 and the 24 uniform directions give."""
    v, o = _cells((2.0, 6.0, 15.0, 29.0), (-0.6, 0.0, 0.24))
    d96 = directions(TIGHT_CANDIDATES)
    for params in (_tight2(BANDED), _tight2(PX4)):
        for steady in (True, False):
            fm = FixedWingForwardModel(params, h=H, steady=steady)
            low, high = map(np.array, zip(*[fm.initial_box(a, a + 0.1) for a in v]))
            d24 = directions(24)
            batched = fm.position_support_steps(STEPS, low, high, o[:, None], d24)
            for k in (0, 4, 9, 14):
                assert np.array_equal(batched[k], fm.position_support(k, low, high, o[:, None], d24))
            one = fm.position_support_steps(STEPS, low, high, o[:, None], d96)
            fine = fm.position_support_steps(TIGHT_FINE_STEPS, low, high, o[:, None], d96)
            for k in range(STEPS):
                if k < TIGHT_FINE_STEPS:
                    assert np.array_equal(one[k], fine[k])
                else:
                    assert np.array_equal(one[k][:, ::4], batched[k])


def test_tight2_is_an_opt_in_spec_field():
    spec = TableSpec(forward_kind="fixed-wing", forward=tuple(dataclasses.asdict(_tight2(BANDED)).items()))
    assert '"tight_sets": 2.0' in spec.to_json()
    assert TableSpec.from_dict(spec.to_dict()) == spec
    assert spec.forward_model().support_candidates == TIGHT_CANDIDATES
    with pytest.raises(ValueError, match="tight_sets"):
        FixedWingParameters(tight_sets=3.0)

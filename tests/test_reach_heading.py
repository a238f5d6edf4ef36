"""Heading-sector support bounds (models.ctheading, issue 11): containment against extreme and
random trajectories, shrunk sets fail, tighter than the plain engine, spec key."""

from __future__ import annotations

import numpy as np
import pytest

from premonitor.models import CTForwardModel
from premonitor.models.ctheading import CTHeadingForwardModel, sup_abs_cos_sin, sup_cos
from premonitor.reachability import compute_reach_sets, points_in_polygons, polygon_area
from premonitor.reachability.extremes import ct_extreme_points, drift_sequences
from premonitor.reachability.support import directions
from premonitor.table.spec import TableSpec, preset
from test_reach_sim import simulate

H, STEPS = 0.4, 15
# grid ends, near-zero turn rates and a cell edge of the 0.06 rad/s grid
CELLS = [(2.0, 0.0), (2.0, -0.6), (29.9, 0.6), (29.9, -0.03), (15.0, 0.001), (8.3, 0.33), (20.0, 0.1), (3.0, -0.6)]


def _sets(fm):
    speed = np.array([c[0] for c in CELLS])
    turn = np.array([[c[1]] for c in CELLS])
    return compute_reach_sets(fm, speed, speed + 0.1, turn, STEPS, H, degree=2)


def _extremes(fm, rng):
    dirs = directions(32)
    dr = drift_sequences(STEPS, rng, n_two_switch=150, n_random=60)
    return [ct_extreme_points(fm, v, v + 0.1, om, STEPS, H, dirs, dr) for v, om in CELLS]


@pytest.fixture(scope="module")
def tight():
    fm = CTHeadingForwardModel()
    rng = np.random.default_rng(11)
    return fm, _sets(fm), _extremes(fm, rng)


def _inside(sets, k, pts, scale=1.0):
    """Points in polygon (scaled about its vertex mean by ``scale``) and in the position hull."""
    out = []
    for b, p in enumerate(pts):
        poly = sets.vertices[b, k]
        c = poly.reshape(-1, 2).mean(axis=0)
        poly = c + scale * (poly - c)
        lo = sets.hull_low[b, k, [0, 2]]
        hi = sets.hull_high[b, k, [0, 2]]
        hc, hh = 0.5 * (lo + hi), 0.5 * (hi - lo) * scale
        inbox = np.all((p >= hc - hh) & (p <= hc + hh), axis=1)
        out.append(points_in_polygons(poly, p) & inbox)
    return out


def test_sets_contain_extreme_and_random_trajectories(tight):
    fm, sets, ext = tight
    rng = np.random.default_rng(3)
    pos, _ = simulate(fm, sets.initial_low, sets.initial_high, sets.initial_inputs, STEPS, H, 3000, rng)
    for k in range(STEPS):
        pts = [np.concatenate([ext[b][k], pos[k, b]]) for b in range(len(CELLS))]
        inside = _inside(sets, k, pts)
        bad = sum(int(np.count_nonzero(~i)) for i in inside)
        assert bad == 0, f"step {k + 1}: {bad} reachable positions outside"


@pytest.mark.parametrize("k", [4, 9, 14])
def test_shrunk_sets_fail(tight, k):
    fm, sets, ext = tight
    inside = _inside(sets, k, [e[k] for e in ext], scale=0.97)
    assert sum(int(np.count_nonzero(~i)) for i in inside) > 0


def test_support_bounds_hold_and_are_tight():
    fm = CTHeadingForwardModel()
    rng = np.random.default_rng(5)
    dirs = directions(24)
    dr = drift_sequences(STEPS, rng, n_two_switch=100, n_random=40)
    for v, om in CELLS[:4]:
        low, high = fm.initial_box(v, v + 0.1)
        pts = ct_extreme_points(fm, v, v + 0.1, om, STEPS, H, dirs, dr)
        for k in (4, 9, 14):
            cap = fm.position_support(k, low[None], high[None], np.array([[om]]), dirs)[0]
            reached = (pts[k] @ dirs.T).max(axis=0)
            assert np.all(reached <= cap), (v, om, k)
            # not vacuous: within 60 % of the extent in every direction (slow cells: the disturbances dominate; |Omega0| = 0.6: the sectors wrap)
            extent = reached + (pts[k] @ -dirs.T).max(axis=0)
            assert np.all(cap - reached <= 0.6 * extent), (v, om, k)


def test_sup_helpers_against_dense_sampling():
    rng = np.random.default_rng(1)
    lo = rng.uniform(-4, 4, 200)
    hi = lo + rng.uniform(0, 3, 200)
    th = rng.uniform(-np.pi, np.pi, 200)
    phi = lo[:, None] + (hi - lo)[:, None] * np.linspace(0, 1, 2001)[None, :]
    a = th[:, None] - phi
    assert np.all(np.cos(phi - th[:, None]).max(axis=1) <= sup_cos(lo, hi, th) + 1e-12)
    assert np.all((np.abs(np.cos(a)) + np.abs(np.sin(a))).max(axis=1) <= sup_abs_cos_sin(lo, hi, th) + 1e-12)
    assert np.all(sup_cos(lo, hi, th) - np.cos(phi - th[:, None]).max(axis=1) < 1e-5)


def test_tighter_than_plain_engine_at_6_s(tight):
    fm, sets, _ = tight
    plain = _sets(CTForwardModel())
    a_tight = polygon_area(sets.vertices[:, 14, 0])
    a_plain = polygon_area(plain.vertices[:, 14, 0])
    assert np.all(a_tight <= a_plain * (1 + 1e-9))
    assert np.median(a_tight / a_plain) < 0.5


def test_spec_key_and_paper_ct_json_unchanged():
    tight = preset("paper-ct-tight")
    assert isinstance(tight.forward_model(), CTHeadingForwardModel)
    assert TableSpec.from_dict(tight.to_dict()) == tight
    assert "forward_kind" not in preset("paper-ct").to_dict()
    assert type(preset("paper-ct").forward_model()) is CTForwardModel
    with pytest.raises(Exception):
        TableSpec(model="dubins", forward_kind="ct-heading")


def test_tight_table_round_trip_and_lookup(tmp_path):
    from premonitor.table import TablePredictor, load_table, precompute, save_table
    from premonitor.table.spec import TableSpec as Spec
    spec = Spec(forward_kind="ct-heading", speed_min=14.0, speed_max=15.0, speed_cell=0.5,
                inputs=(("turn_rate", -0.3, 0.3, 3),))
    path = tmp_path / "tight.npz"
    save_table(precompute(spec, workers=1, progress=False), path)
    table = load_table(path)
    assert table.spec == spec and table.spec.to_dict()["forward_kind"] == "ct-heading"
    # the stored sets are the engine's with the hooks, and tighter than the plain spec's at 6 s
    plain = compute_reach_sets(CTForwardModel(), [14.0], [14.5], [[0.0]], 15, 0.4)
    k = int(np.argmin(np.abs(table.grid_points[:, 0])))
    assert polygon_area(table.vertices[0, k, 14, 0]) < 0.6 * polygon_area(plain.vertices[0, 14, 0])
    # the kernel: a straight flight at 14.2 m/s is at x = 85.2 m at 6 s (world frame: origin (100, 50), heading
    # pi / 2), so a small obstacle there meets grid point k's 6 s set; one at body (40, 60) m does not (the plain
    # set reaches it)
    from premonitor.geometry.obstacles import ObstacleSet, square
    obstacles = ObstacleSet((square(100.0, 50.0 + 85.2, 1.0, "ahead"), square(100.0 - 60.0, 50.0 + 40.0, 1.0, "side")))
    hits, _ = TablePredictor(table).hits(np.array([100.0, 50.0]), np.pi / 2, 14.2, obstacles, 15)
    assert hits[14, k, 0] and not hits[14, k, 1]
    assert points_in_polygons(plain.vertices[0, 14], np.array([[40.0, 60.0]])).all()
    # the kernel on the per-set polygons of step 5 (fewer than 24 distinct vertices, padded): tiny obstacles at
    # truly reachable positions of the cell (costate extremes) are all met
    fm = CTHeadingForwardModel()
    rng = np.random.default_rng(4)
    om = float(table.grid_points[k, 0])
    pts = ct_extreme_points(fm, 14.0, 14.5, om, 15, 0.4, directions(32),
                            drift_sequences(15, rng, n_two_switch=20, n_random=10))[4]
    far = np.argsort(-np.linalg.norm(pts - pts.mean(axis=0), axis=1))[:40]       # the boundary-most ones
    squares = tuple(square(100.0 - y, 50.0 + x, 0.02, f"p{i}") for i, (x, y) in enumerate(pts[far]))
    hits, _ = TablePredictor(table).hits(np.array([100.0, 50.0]), np.pi / 2, 14.2, ObstacleSet(squares), 15)
    assert hits[4, k].all()
    out = pts.mean(axis=0) + 3.0 * (pts[far] - pts.mean(axis=0))                 # well outside: not met
    squares = tuple(square(100.0 - y, 50.0 + x, 0.02, f"q{i}") for i, (x, y) in enumerate(out))
    hits, _ = TablePredictor(table).hits(np.array([100.0, 50.0]), np.pi / 2, 14.2, ObstacleSet(squares), 15)
    assert not hits[4, k].any()


def test_per_set_polygons_at_short_horizons(tight):
    """The polygons of steps 1-8 take their lines from 96 candidate directions (``support_candidates``): never larger
    than the uniform 24-gon of the same model, and smaller where the sets are thin and curved (step 5)."""
    fm, sets, _ = tight
    assert fm.support_candidates == 96 and fm.fine_steps == 8
    uniform = _sets(CTHeadingForwardModel(support_candidates=0))
    a_new = polygon_area(sets.vertices[:, :, 0])
    a_uni = polygon_area(uniform.vertices[:, :, 0])
    assert np.all(a_new <= a_uni * (1 + 1e-9))
    ratio = a_new[:, 4] / a_uni[:, 4]
    assert np.median(ratio) < 0.995 and ratio.min() < 0.96
    assert np.array_equal(sets.vertices[:, 8:], uniform.vertices[:, 8:])     # later steps: the uniform polygon
    # at most 24 distinct vertices (the table format), padded by repeating the last
    for b in range(len(CELLS)):
        for k in range(8):
            poly = sets.vertices[b, k, 0]
            n = len(np.unique(poly, axis=0))
            assert 3 <= n <= 24 and np.all(poly[n:] == poly[n - 1])

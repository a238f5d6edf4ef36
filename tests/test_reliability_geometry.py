"""Issue 13 items 1-2: obstacle orientation, convexity and simplicity at any coordinate magnitude.

Every polygon here is tried at the origin, at 5 km and at UTM scale (5e5 E, 5e6 N), where the
shoelace sum and cross products in absolute coordinates used to decide orientation and
convexity wrongly.
"""

import json
from fractions import Fraction

import numpy as np
import pytest

from premonitor.geometry import ConvexPolygon, ObstacleSet, points_in_convex_polygons
from premonitor.table import TablePredictor, TableSpec, precompute, save_table

OFFSETS = [(0.0, 0.0), (5000.0, 5000.0), (500000.0, 5000000.0)]
DART = np.array([[0, 0], [4, 2], [0, 4], [1, 2]], dtype=float)   # reflex vertex at (1, 2)
_ANGLES = np.arange(5) * 2 * np.pi / 5
PENTAGRAM = (np.c_[np.cos(_ANGLES), np.sin(_ANGLES)] * 10.0)[[0, 2, 4, 1, 3]]


def _exact_area2(v) -> Fraction:
    f = [(Fraction(float(x)), Fraction(float(y))) for x, y in v]
    return sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(f, f[1:] + f[:1]))


def _exact_ccw_convex(v) -> bool:
    """Every corner a strict left turn, exactly (a CCW convex polygon with no collinear corners)."""
    n = len(v)
    f = [(Fraction(float(x)), Fraction(float(y))) for x, y in v]
    for i in range(n):
        a, b, c = f[i - 1], f[i], f[(i + 1) % n]
        if (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]) <= 0:
            return False
    return _exact_area2(v) > 0


@pytest.mark.parametrize("offset", OFFSETS)
def test_dart_is_not_convex_at_any_offset(offset):
    with pytest.raises(ValueError, match="not convex"):
        ConvexPolygon(DART + offset, "dart")
    with pytest.raises(ValueError, match="not convex"):
        ConvexPolygon((DART + offset)[::-1], "dart")


@pytest.mark.parametrize("offset", OFFSETS)
def test_pentagram_is_refused_as_self_intersecting(offset):
    with pytest.raises(ValueError, match="self-intersecting"):
        ConvexPolygon(PENTAGRAM + offset, "star")
    # the same corners in order are the convex pentagon
    pentagon = ConvexPolygon(PENTAGRAM[[0, 3, 1, 4, 2]] + offset, "pentagon")
    assert len(pentagon.vertices) == 5 and _exact_ccw_convex(pentagon.vertices)


def test_bow_tie_and_spikes_are_refused():
    with pytest.raises(ValueError, match="self-intersecting"):
        ConvexPolygon([[0, 0], [1, 1], [1, 0], [0, 1]], "bowtie")
    with pytest.raises(ValueError, match="not convex"):  # a zero-width spike out of a square
        ConvexPolygon([[0, 0], [1, 0], [1, 1], [3, 1], [1, 1.0000001], [0, 1]], "spike")


@pytest.mark.parametrize("offset", OFFSETS)
@pytest.mark.parametrize("size", [1e-3, 1e-5, 3e-5 * 1e-2])
def test_tiny_and_thin_obstacles_are_stored_counter_clockwise(offset, size):
    """Thin/small obstacles far from the origin: stored exactly CCW whatever orientation they came in."""
    rng = np.random.default_rng(int(size * 1e9) + int(offset[1]))
    stored = 0
    for _ in range(60):
        c = np.array(offset) + rng.uniform(-10, 10, 2)
        angle = rng.uniform(0, 2 * np.pi)
        u, w = np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle), np.cos(angle)])
        thin = rng.uniform(1e-3, 1)
        corners = [c, c + size * u, c + size * u + thin * size * w, c + thin * size * w]
        v = np.array(corners)
        if rng.random() < 0.5:
            v = v[::-1]
        if _exact_area2(v) == 0:
            continue  # rounded onto a line: refused as zero area
        try:
            p = ConvexPolygon(v)
        except ValueError as exc:
            assert "not convex" in str(exc) or "self-intersecting" in str(exc)  # rounding bent it
            continue
        assert _exact_ccw_convex(p.vertices)
        stored += 1
    assert stored >= 30


def test_collinear_at_utm_scale_is_zero_area():
    base = np.array([500000.0, 5000000.0])
    with pytest.raises(ValueError, match="zero area"):
        ConvexPolygon([base, base + [1.0, 1.0], base + [2.0, 2.0]])


def test_orient2d_is_exact_on_near_collinear_points_far_from_the_origin():
    from premonitor.geometry.predicates import orient2d
    rng = np.random.default_rng(1)
    a = rng.uniform(-1, 1, (2000, 2)) + [500000.0, 5000000.0]
    b = a + rng.uniform(-1, 1, (2000, 2))
    c = a + (b - a) * rng.uniform(-3, 3, (2000, 1))      # nearly on the line ab, rounded off it
    b[:200] = a[:200] + [0.5, 0.25]                        # and some exactly on it
    c[:200] = a[:200] + [-1.0, -0.5]
    got = orient2d(a, b, c)
    exact = []
    for p, q, r in zip(a, b, c):
        ax, ay, bx, by, cx, cy = (Fraction(float(v)) for v in (*p, *q, *r))
        d = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
        exact.append((d > 0) - (d < 0))
    assert got.tolist() == exact
    assert {-1, 0, 1} <= set(exact)


@pytest.mark.parametrize("offset", OFFSETS)
def test_point_test_sees_a_tiny_obstacle_at_any_offset(offset):
    """The sampler's point test on a 1e-4 m obstacle: its centre is inside, stored orientation notwithstanding."""
    rng = np.random.default_rng(7)
    polys = []
    for i in range(40):
        c = np.array(offset) + rng.uniform(-100, 100, 2)
        v = c + rng.uniform(-1, 1) * 0 + np.array([[0, 0], [1e-4, 0], [1e-4, 3e-5], [0, 3e-5]])
        polys.append(ConvexPolygon(v[::-1] if i % 2 else v, f"o{i}"))
    obstacles = ObstacleSet(tuple(polys))
    centres = np.array([p.vertices.mean(axis=0) for p in polys])
    inside = points_in_convex_polygons(centres, obstacles.vertices)
    assert np.all(np.diag(inside))


# ---------------------------------------------------------------------------- the table kernel

@pytest.fixture(scope="module")
def slow_table(tmp_path_factory):
    """A table for 1.5-3 m/s vehicles (the dart scenario flies at 2 m/s)."""
    spec = TableSpec(speed_min=1.5, speed_max=3.0, speed_cell=0.5, steps=15, inputs=(("turn_rate", -0.3, 0.3, 5),))
    path = tmp_path_factory.mktemp("slow-table") / "slow-ct.npz"
    save_table(precompute(spec, workers=1), path)
    return path


@pytest.mark.parametrize("offset", OFFSETS)
def test_table_kernel_meets_tiny_obstacles_ahead_at_any_offset(slow_table, offset):
    """Tiny obstacles on the path 1-5 m ahead of a 2 m/s vehicle: every one meets a 4 s set."""
    from premonitor.table import load_table
    predictor = TablePredictor(load_table(slow_table))
    rng = np.random.default_rng(11)
    origin = np.array(offset) + [3.25, -1.5]
    polys = []
    for i in range(30):
        c = origin + [rng.uniform(4.5, 5.5), rng.uniform(-0.05, 0.05)]
        v = c + np.array([[0, 0], [2e-5, 0], [2e-5, 5e-5], [0, 5e-5]])
        polys.append(ConvexPolygon(v[::-1] if i % 2 else v, f"o{i}"))
    obstacles = ObstacleSet(tuple(polys))
    state = np.array([origin[0], 2.2, origin[1], 0.0])
    weights = np.zeros(len(predictor.grid_points))
    weights[len(weights) // 2] = 1.0                          # turn rate 0
    prediction = predictor.predict(state, predictor.grid_points, weights, obstacles, (10,))
    assert np.all(prediction.within_horizon[0] == 1.0), prediction.within_horizon


# ------------------------------------------------------------------------ end to end: the dart

def _dart_files(tmp_path, offset, obstacles_text):
    t = np.arange(30) * 0.4
    x0, y0 = offset[0] + 0.18 - 2.0 * 6.0, offset[1] + 3.0   # through (0.18, 3) of the dart at t = 6 s
    rows = ["t,x,y,vx,vy"] + [f"{float(ti)!r},{float(x0 + 2.0 * ti)!r},{y0!r},2.0,0.0" for ti in t]
    (tmp_path / "track.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "obs.toml").write_text(obstacles_text)


def _replay(cli, tmp_path, *extra):
    return cli("replay", tmp_path / "track.csv", "--obstacles", tmp_path / "obs.toml", "--jsonl", "-", *extra)


def _toml(polygons):
    return "".join(f'[[obstacle]]\nname = "{name}"\ntype = "polygon"\nvertices = {json.dumps(v.tolist())}\n'
                   for name, v in polygons)


@pytest.mark.parametrize("offset", OFFSETS)
@pytest.mark.parametrize("method", ["reach", "sampling"])
def test_dart_end_to_end(cli, tmp_path, slow_table, offset, method):
    """The dart is refused with a clear error; split in two convex parts it is seen by both predictors."""
    extra = ["--method", method] + (["--table", str(slow_table)] if method == "reach" else ["--samples", "20"])
    _dart_files(tmp_path, offset, _toml([("dart", DART + offset)]))
    proc = _replay(cli, tmp_path, *extra)
    assert proc.returncode == 2 and "not convex" in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stdout == ""
    parts = [("lower", DART[[0, 1, 3]] + offset), ("upper", DART[[3, 1, 2]] + offset)]
    _dart_files(tmp_path, offset, _toml(parts))
    proc = _replay(cli, tmp_path, *extra)
    assert proc.returncode == 0, proc.stderr
    ticks = [json.loads(line) for line in proc.stdout.splitlines()]
    hit = [t for t in ticks if t["probability"] is not None and max(t["probability"][0]) > 0.5]
    assert len(hit) >= 2, [t["probability"] for t in ticks]


@pytest.mark.parametrize("offset", OFFSETS)
def test_fleet_kernel_sees_tiny_obstacles_at_any_offset(slow_table, offset):
    """The fleet kernel on 2e-5 x 5e-5 m obstacles on the path: the single monitor's answers, all hits."""
    from premonitor.fleet import FleetConfig, FleetMonitor, single_monitor
    from premonitor.table import load_table
    table = load_table(slow_table)
    rng = np.random.default_rng(5)
    start = np.array(offset) + [1.25, -0.5]
    polys = []
    for i in range(12):
        c = start + [2.2 * 0.4 * 3 + rng.uniform(4.5, 5.5), rng.uniform(-0.05, 0.05)]
        v = c + np.array([[0, 0], [2e-5, 0], [2e-5, 5e-5], [0, 5e-5]])
        polys.append(ConvexPolygon(v[::-1] if i % 2 else v, f"o{i}"))
    obstacles = ObstacleSet(tuple(polys))
    config = FleetConfig(horizons=(4.0,))
    fleet = FleetMonitor(table, obstacles, config, vehicles=1)
    single = single_monitor(table, obstacles, config)
    for k in range(4):
        x = start[0] + 2.2 * 0.4 * k
        tick = fleet.update(np.array([0.4 * k]), np.array([x]), np.array([start[1]]), np.array([2.2]),
                            np.array([0.0]), np.array([0.05]), np.array([0.02]))
        r = single.update(0.4 * k, x, start[1], 2.2, 0.0, 0.05, 0.02)
        np.testing.assert_array_equal(tick.probability_within[0], r.probability_within)
    assert np.all(r.probability_within[0] > 0.5), r.probability_within

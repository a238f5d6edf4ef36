"""The lookup kernel's quick answers (inner-rectangle witness, support certificate) against exact arithmetic.

Each quick answer must agree with an exact (Fraction) test of the polygons:
a witness says "meets" only where the set and the obstacle share a point, a
support value bounds the set from outside, a lookup grid's ``in`` cell lies
inside its sets and its ``touch`` mask covers every set that meets the cell.
Tampered quick answers (a support value pulled in, a rectangle pushed out, a
grid mask changed) must be caught by the same checks, and the kernel with its
lookup grids gives bit for bit the bounds of the kernel without them.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from premonitor.geometry.predicates import convex_hull_ccw, convex_polygons_meet_exact
from premonitor.table.kernels import (GRID_PAD, LANE_SUPPORT, batch_bounds, edge_counts, lookup_bounds,
                                      polygon_directions, set_grids, set_inner_polygons, set_supports, set_witnesses,
                                      step_unions, support_directions)
from premonitor.table.predictor import _lookup_grids, _quick_answers, _set_arrays, grid_sizes


def random_sets(rng, count, offset=0.0, size=30.0, vertices=24):
    """``count`` CCW convex polygons (the engine's padding: repeated last vertex), ``(count, vertices, 2)``."""
    out = np.empty((count, vertices, 2))
    for i in range(count):
        while True:
            pts = rng.normal(size=(rng.integers(3, 30), 2)) * rng.uniform(0.2, 1.0, 2) * size
            theta = rng.uniform(-np.pi, np.pi)
            rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
            pts = pts @ rot.T + rng.uniform(-size, size, 2) + offset
            hull = convex_hull_ccw(pts)
            if 3 <= len(hull) <= vertices:
                break
        poly = pts[hull]
        out[i, :len(poly)] = poly
        out[i, len(poly):] = poly[-1]
    return out


def fractions(poly):
    return [(Fraction(float(x)), Fraction(float(y))) for x, y in poly]


def exact_inside(p, poly) -> bool:
    """Point ``p`` in the closed CCW convex polygon ``poly`` (Fractions), exactly."""
    n = len(poly)
    for i in range(n):
        (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
        if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) < 0:
            return False
    return True


def read_only(world):
    """``world`` as :attr:`ObstacleSet.vertices` hands obstacles to the kernels: C-contiguous and read-only.  The
    kernels then run in the specialisation the predictor uses (no second compilation of the lookup kernel)."""
    out = np.ascontiguousarray(world, dtype=np.float64).copy()
    out.flags.writeable = False
    return out


def distinct(poly):
    keep = [0] + [i for i in range(1, len(poly)) if np.any(poly[i] != poly[i - 1])]
    return poly[keep]


@pytest.mark.parametrize("offset", [0.0, 5e3, -2e6])
def test_inner_rectangles_lie_inside_their_sets_exactly(offset):
    rng = np.random.default_rng(1)
    verts = random_sets(rng, 60, offset)
    arrays = _set_arrays(verts)
    edges = edge_counts(arrays[1])
    inner = set_witnesses(arrays[0], edges, arrays[3], arrays[4])
    with_witness = 0
    for r in range(len(verts)):
        cx, cy, hw, hh = inner[r]
        if hw <= 0:
            continue
        with_witness += 1
        poly = fractions(distinct(arrays[0][r]))
        for sx in (-1, 1):
            for sy in (-1, 1):
                corner = (Fraction(cx) + sx * Fraction(hw), Fraction(cy) + sy * Fraction(hh))
                assert exact_inside(corner, poly), (r, corner)
                assert Fraction(arrays[3][r, 0]) <= corner[0] <= Fraction(arrays[3][r, 2])
                assert Fraction(arrays[3][r, 1]) <= corner[1] <= Fraction(arrays[3][r, 3])
    assert with_witness >= 50                       # the witness is there for real sets, not switched off


def test_inner_rectangle_respects_the_hull_box_and_degenerate_sets():
    square = np.array([[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]])
    arrays = _set_arrays(square, np.array([[2.0, 2.0]]), np.array([[4.0, 9.0]]))     # box [2, 4] x [2, 9]
    inner = set_witnesses(arrays[0], edge_counts(arrays[1]), arrays[3], arrays[4])[0]
    assert 2.0 <= inner[0] - inner[2] and inner[0] + inner[2] <= 4.0
    assert 2.0 <= inner[1] - inner[3] and inner[1] + inner[3] <= 9.0
    assert inner[2] * inner[3] > 0.8 * 1.0 * 3.5         # most of the box (half sizes 1 x 3.5; aspects 1:4 to 4:1)
    segment = np.array([[[0.0, 0.0], [10.0, 0.0], [10.0, 0.0], [10.0, 0.0]]])
    arrays = _set_arrays(segment)
    assert set_witnesses(arrays[0], edge_counts(arrays[1]), arrays[3], arrays[4])[0, 2] == -1.0
    clockwise = square[:, ::-1].copy()                         # not CCW: no centre is inside every edge
    arrays = _set_arrays(clockwise)
    assert set_witnesses(arrays[0], edge_counts(arrays[1]), arrays[3], arrays[4])[0, 2] == -1.0


def exact_clip(box, directions, offsets):
    """Vertices (Fractions) of ``box & {d . x <= g}`` for every direction, exactly (convex clipping)."""
    x0, y0, x1, y1 = box
    poly = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    for (dx, dy), g in zip(directions, offsets):
        out = []
        for a in range(len(poly)):
            p, q = poly[a], poly[(a + 1) % len(poly)]
            vp, vq = dx * p[0] + dy * p[1] - g, dx * q[0] + dy * q[1] - g
            if vp <= 0:
                out.append(p)
            if (vp < 0 < vq) or (vq < 0 < vp):
                t = vp / (vp - vq)
                out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
        poly = out
        if not poly:
            break
    return poly


@pytest.mark.parametrize("offset", [0.0, 5e3, -2e6])
def test_inner_polygons_lie_inside_their_sets_exactly(offset):
    rng = np.random.default_rng(5)
    verts = random_sets(rng, 40, offset)
    low = verts.min(axis=1) + rng.uniform(0, 3, (40, 2))       # hull boxes that cut some polygons
    high = verts.max(axis=1) - rng.uniform(0, 3, (40, 2))
    arrays = _set_arrays(verts, low, high)
    directions = polygon_directions()
    assert directions.shape == (16, 2) and directions[0].tolist() == [1.0, 0.0] and directions[4].tolist() == [0.0, 1.0]
    polygon = set_inner_polygons(arrays[0], edge_counts(arrays[1]), arrays[3], arrays[4], directions,
                                 set_supports(arrays[0], arrays[3], directions))
    fdirs = [(Fraction(dx), Fraction(dy)) for dx, dy in directions]
    with_polygon = 0
    for r in range(len(verts)):
        if not np.all(np.isfinite(polygon[r])):
            continue
        with_polygon += 1
        big = Fraction(10) ** 12 * (abs(int(offset)) + 1000)
        corners = exact_clip((-big, -big, big, big), fdirs, [Fraction(g) for g in polygon[r]])
        assert len(corners) >= 3
        poly = fractions(distinct(arrays[0][r]))
        box = [Fraction(float(b)) for b in arrays[3][r]]
        for corner in corners:
            assert exact_inside(corner, poly), (r, corner)
            assert box[0] <= corner[0] <= box[2] and box[1] <= corner[1] <= box[3]
        # and it is most of the set: its area is at least half the set's
        area = lambda pts: abs(sum(pts[i][0] * pts[(i + 1) % len(pts)][1] - pts[(i + 1) % len(pts)][0] * pts[i][1]
                                   for i in range(len(pts)))) / 2
        assert area(corners) > Fraction(1, 4) * area(poly)
    assert with_polygon >= 30


@pytest.mark.parametrize("offset", [0.0, 5e5])
def test_support_values_bound_the_set_from_outside_exactly(offset):
    rng = np.random.default_rng(2)
    verts = random_sets(rng, 40, offset)
    low = verts.min(axis=1) + rng.uniform(0, 5, (40, 2))       # hull boxes that cut the polygon
    high = verts.max(axis=1) - rng.uniform(0, 5, (40, 2))
    arrays = _set_arrays(verts, low, high)
    directions = support_directions()
    support = set_supports(arrays[0], arrays[3], directions)
    assert directions.shape == (12, 2) and np.all(np.abs(directions) > 0.1)   # the axes are the box's
    for r in range(len(verts)):
        box = [Fraction(float(b)) for b in arrays[3][r]]
        corners = [(box[0], box[1]), (box[2], box[1]), (box[0], box[3]), (box[2], box[3])]
        for d, (dx, dy) in enumerate(directions):
            fx, fy = Fraction(dx), Fraction(dy)
            poly = max(fx * x + fy * y for x, y in fractions(arrays[0][r]))
            boxed = max(fx * x + fy * y for x, y in corners)
            assert Fraction(support[r, d]) >= min(poly, boxed)
            assert support[r, d] <= float(min(poly, boxed)) + 1e-9 * (abs(offset) + 100)   # and close to it


def kernel_hits(verts, world, lanes=None):
    """``(K, O)`` bool from :func:`batch_bounds`: sets ``verts (K, V, 2)`` (one step, one cell), vehicle at 0 heading 0.

    Grid point ``k`` weighs ``2^-(k+1)``: the at-horizon sum is exact and spells out which sets met.
    """
    k = len(verts)
    arrays = tuple(a[None] for a in _set_arrays(verts))
    edges = edge_counts(arrays[1][0]).reshape(1, -1)
    unions = step_unions(arrays[3], arrays[4], arrays[5], 1, k, 1)
    quick_lanes, directions, polygon_dirs = _quick_answers(arrays, edges, (1, k, 1))
    if lanes is not None:
        quick_lanes = lanes(quick_lanes)
    n_o = world.shape[0]
    zero = np.zeros(1)
    at = np.zeros((1, 1, n_o))
    weights = np.ascontiguousarray((2.0 ** -np.arange(1, k + 1))[None, :, None])
    counters = np.zeros(5, dtype=np.int64)
    batch_bounds(*arrays, edges, *unions, quick_lanes, directions, polygon_dirs, k, 1, False, False, read_only(world),
                 np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), zero, zero,
                 np.ones(1), zero, zero, zero, weights, np.array([1]), 0, np.ones(0, dtype=bool), np.nan, at,
                 np.zeros((1, 0, n_o)), counters)
    hits = np.zeros((k, n_o), dtype=bool)
    for o in range(n_o):
        rest = Fraction(at[0, 0, o])
        for i in range(k):
            if rest >= Fraction(1, 2 ** (i + 1)):
                hits[i, o] = True
                rest -= Fraction(1, 2 ** (i + 1))
        assert rest == 0
    return hits, counters


def obstacles_around(rng, verts, n, offset):
    """Squares and triangles near the sets: some deep inside, some across an edge, some just beyond a vertex."""
    out = []
    for _ in range(n):
        poly = distinct(verts[rng.integers(len(verts))])
        size = rng.choice([0.5, 3.0, 12.0])
        kind = rng.integers(3)
        base = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]) * size
        theta = rng.uniform(-np.pi, np.pi)
        rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
        shape = base @ rot.T
        if kind == 0:                                  # about a point inside the set
            w = rng.dirichlet(np.ones(len(poly)))
            centre = w @ poly
        else:                                          # about a vertex, pushed out along its outward direction
            v = poly[rng.integers(len(poly))]
            out_dir = v - poly.mean(axis=0)
            out_dir /= np.linalg.norm(out_dir)
            centre = v + out_dir * size * rng.choice([0.5, 1.0, 1.5, 2.0])
        out.append(shape + centre)
    return np.array(out)


@pytest.mark.parametrize("offset", [0.0, 3e4])
def test_kernel_with_quick_answers_equals_the_exact_test(offset):
    rng = np.random.default_rng(3)
    checked = 0
    counters = np.zeros(5, dtype=np.int64)
    for trial in range(6):
        verts = random_sets(rng, 12, offset)
        world = obstacles_around(rng, verts, 10, offset)
        hits, c = kernel_hits(verts, world)
        counters += c
        for k in range(len(verts)):
            poly = fractions(distinct(verts[k]))
            for o in range(len(world)):
                exact = convex_polygons_meet_exact(poly, fractions(world[o]))
                assert hits[k, o] == exact, (trial, k, o)
                checked += 1
    assert checked == 6 * 12 * 10
    assert counters[3] > 50 and counters[4] > 10 and counters[2] > 10   # every path was taken


def test_tampered_quick_answers_are_caught():
    """A support value pulled inside the set, or a rectangle pushed outside it, changes the answers."""
    rng = np.random.default_rng(4)
    verts = random_sets(rng, 12)
    world = obstacles_around(rng, verts, 30, 0.0)
    exact = np.array([[convex_polygons_meet_exact(fractions(distinct(verts[k])), fractions(world[o]))
                       for o in range(len(world))] for k in range(len(verts))])
    assert np.array_equal(kernel_hits(verts, world)[0], exact)

    def pulled_in(lanes):
        lanes = lanes.copy()
        lanes[..., LANE_SUPPORT:LANE_SUPPORT + 12, :] -= 5.0   # the set "shrunk" in every stored direction
        return lanes

    def pushed_out(lanes):
        lanes = lanes.copy()
        lanes[..., 8:10, :] += 5.0                     # rectangles larger than their sets
        return lanes

    missed = kernel_hits(verts, world, pulled_in)[0]
    assert np.any(exact & ~missed)                     # a shrunk set misses a meeting obstacle: caught here
    invented = kernel_hits(verts, world, pushed_out)[0]
    assert np.any(invented & ~exact)                   # a rectangle outside its set invents a meeting: caught

    def polygon_out(lanes):
        lanes = lanes.copy()
        lanes[..., LANE_SUPPORT + 12:, :] += 5.0       # inner polygons larger than their sets
        return lanes

    invented = kernel_hits(verts, world, polygon_out)[0]
    assert np.any(invented & ~exact)


def grid_cell(frame, j, i, pad):
    """Exact corners (Fractions, CCW) of grid cell ``(j, i)`` of ``frame`` dilated by ``pad`` widths."""
    x0, y0, wx, wy = (Fraction(float(v)) for v in frame[:4])
    xl, xh = x0 + (i - pad) * wx, x0 + (i + 1 + pad) * wx
    yl, yh = y0 + (j - pad) * wy, y0 + (j + 1 + pad) * wy
    return [(xl, yl), (xh, yl), (xh, yh), (xl, yh)]


@pytest.mark.parametrize("offset", [0.0, 4e3])
def test_grid_cells_lie_inside_and_touch_covers_their_sets_exactly(offset):
    """``in`` cells (dilated by the lookup's 0.01 widths) inside polygon and box; no ``touch`` bit: apart, exactly."""
    rng = np.random.default_rng(6)
    k, size = 14, 12
    verts = random_sets(rng, k, offset, size=20.0)
    low = verts.min(axis=1) + rng.uniform(0, 4, (k, 2))          # hull boxes that cut some polygons
    high = verts.max(axis=1) - rng.uniform(0, 4, (k, 2))
    arrays = tuple(a[None] for a in _set_arrays(verts, low, high))
    edges = edge_counts(arrays[1][0]).reshape(1, -1)
    frame, grid = set_grids(arrays[0], edges, arrays[3], arrays[4], 1, k, 1, size)
    frame, grid = frame[0, 0, 0], grid[0, :size * size].reshape(size, size, 2)
    assert frame[2] > 0 and GRID_PAD >= 0.02
    pad = Fraction(1, 100)
    n_in = n_apart = 0
    for r in range(k):
        poly = fractions(distinct(arrays[0][0, r]))
        box = [Fraction(float(b)) for b in arrays[3][0, r]]
        bit = np.uint64(1) << np.uint64(r)
        for j in range(size):
            for i in range(size):
                cell = grid_cell(frame, j, i, pad)
                if grid[j, i, 0] & bit:
                    n_in += 1
                    assert grid[j, i, 1] & bit                        # in implies touch
                    for corner in cell:
                        assert exact_inside(corner, poly), (r, j, i)
                        assert box[0] <= corner[0] <= box[2] and box[1] <= corner[1] <= box[3]
                elif not grid[j, i, 1] & bit:
                    n_apart += 1
                    if (i + j + r) % 3 == 0:                          # (a third of them: exact tests are slow)
                        assert not convex_polygons_meet_exact(poly, cell), (r, j, i)
        # every vertex's cell has the touch bit
        x0, y0, wx, wy = frame[:4]
        for x, y in distinct(arrays[0][0, r]):
            i, j = int((x - x0) / wx), int((y - y0) / wy)
            assert grid[j, i, 1] & bit
    assert n_in > 100 and n_apart > 300                  # both answers are given for real sets


def test_grids_by_step_are_each_steps_own_grid():
    """Per-step sizes: each step's block of the joined grid is the grid of that step's sets alone (checked above)."""
    rng = np.random.default_rng(9)
    k, sizes = 9, (5, 12, 23)
    sets = np.concatenate([random_sets(rng, k, 0.0, size=10.0 * (n + 1)) for n in range(len(sizes))])
    arrays = tuple(a[None] for a in _set_arrays(sets))
    edges = edge_counts(arrays[1][0]).reshape(1, -1)
    frame, grid = set_grids(arrays[0], edges, arrays[3], arrays[4], len(sizes), k, 1, np.array(sizes))
    assert grid.shape[1] == sum(s * s for s in sizes)
    for n, size in enumerate(sizes):
        rows = slice(n * k, (n + 1) * k)
        own_frame, own = set_grids(arrays[0][:, rows], edges[:, rows], arrays[3][:, rows], arrays[4][:, rows], 1, k,
                                   1, size)
        assert frame[0, n, 0, 8] == size and np.array_equal(frame[0, n, 0, :7], own_frame[0, 0, 0, :7])
        start = int(frame[0, n, 0, 7])
        assert np.array_equal(grid[0, start:start + size * size], own[0, :size * size])
        assert np.any(own[0, :, 0]) and np.any(own[0, :, 1] == 0)


def test_grid_sizes_follow_the_extent_within_the_budget():
    extents = np.array([2.0, 10.0, 60.0, 150.0, 500.0])
    sizes = grid_sizes(extents, 5 * 32 * 32)
    assert np.all(np.diff(sizes) >= 0) and sizes[0] == 8 and sizes[-1] > 64
    assert np.sum(sizes ** 2) <= 5 * 32 * 32 < np.sum((sizes + 1) ** 2)
    big = grid_sizes(extents, 10 ** 7)                              # the longest step at its most, the same width
    assert np.array_equal(big, np.clip(np.ceil(extents * 128 / 500), 8, 128))
    assert np.all(grid_sizes(extents, 100) == 8)                    # a budget below the fewest: the fewest
    assert np.all(grid_sizes(np.zeros(3), 3 * 32 * 32) == 128)      # no extent (no grid is built): any size


def grid_kernel(verts, world, cells=1, steps=1, pieces=1, additive=False, nested=False, c0=0, c1=0, n_within=0,
                edit=None, with_grids=True, size=32, at_steps=None, weights=None, exact=None, threshold=np.nan):
    """``(at, within)`` from :func:`lookup_bounds` (or :func:`batch_bounds`: ``with_grids=False``).

    ``verts (cells, steps * K * pieces, V, 2)``, rows ``(step, k, piece)``; one vehicle at 0, heading 0; grid point
    ``k`` and piece ``p`` weigh ``2^-(k * pieces + p + 1)`` (or ``weights (1, K, G)``); ``at_steps`` (default: every
    step) the 1-based steps of the at-horizon question; ``exact (n_within,)`` bool the within steps whose bound must
    be exact (default: all) and ``threshold`` the time to violation's theta (:func:`lookup_bounds`).
    """
    k = verts.shape[1] // (steps * pieces)
    arrays = _set_arrays(verts)
    edges = edge_counts(arrays[1].reshape(-1, *arrays[1].shape[-2:])).reshape(verts.shape[:2])
    unions = step_unions(arrays[3], arrays[4], arrays[5], steps, k * pieces, pieces)
    quick = _quick_answers(arrays, edges, (steps, k, pieces))
    frame, grid = _lookup_grids(arrays, edges, (steps, k, pieces), size)
    if edit is not None:
        grid = edit(grid.copy())
    groups = pieces if additive else 1
    if weights is None:
        weights = 2.0 ** -np.arange(1, k * groups + 1).reshape(1, k, groups)
    at_steps = np.arange(1, steps + 1) if at_steps is None else np.asarray(at_steps, dtype=np.int64)
    n_o = world.shape[0]
    zero = np.zeros(1)
    at = np.zeros((1, len(at_steps), n_o))
    within = np.zeros((1, n_within, n_o))
    counters = np.zeros(9, dtype=np.int64)
    rest = (k, pieces, additive, nested, read_only(world), np.zeros(1, dtype=np.int64),
            np.array([c0]), np.array([c1]), zero, zero, np.ones(1), zero, zero, zero, np.ascontiguousarray(weights),
            at_steps, n_within, np.ones(n_within, dtype=bool) if exact is None else np.asarray(exact, dtype=bool),
            float(threshold), at, within)
    if with_grids:
        lookup_bounds(*arrays, edges, *unions, *quick, frame, grid, *rest, counters)
    else:
        batch_bounds(*arrays, edges, *unions, *quick, *rest, counters[:5].copy())
    return at, within, counters


def test_kernel_with_grids_equals_the_exact_test_and_the_kernel_without():
    rng = np.random.default_rng(7)
    counters = np.zeros(9, dtype=np.int64)
    for trial in range(6):
        verts = random_sets(rng, 12, 0.0)
        world = obstacles_around(rng, verts, 10, 0.0)
        at, _, c = grid_kernel(verts[None], world, size=8 + 8 * (trial % 3))
        counters += c
        assert np.array_equal(at, grid_kernel(verts[None], world, with_grids=False)[0])
        for o in range(len(world)):
            rest = Fraction(at[0, 0, o])
            for i in range(len(verts)):
                exact = convex_polygons_meet_exact(fractions(distinct(verts[i])), fractions(world[o]))
                assert (rest >= Fraction(1, 2 ** (i + 1))) == exact, (trial, i, o)
                if exact:
                    rest -= Fraction(1, 2 ** (i + 1))
            assert rest == 0
    assert counters[5] > 50 and counters[6] > 50 and counters[2] > 5   # the grid answered both ways; some left


@pytest.mark.parametrize("additive,nested", [(False, False), (True, False), (True, True)])
def test_kernel_with_grids_is_bitwise_the_kernel_without(additive, nested):
    """Speed-cell ranges, pieces (joined, weighted, nested), both questions: the same bounds, bit for bit."""
    rng = np.random.default_rng(8 + additive + 2 * nested)
    cells, steps, k, pieces = 3, 3, 10, 2
    for trial in range(4):
        sets = random_sets(rng, cells * steps * k * pieces, 0.0, size=25.0).reshape(cells, steps * k * pieces, -1, 2)
        sets[..., 0] += np.repeat(np.arange(steps) * 20.0, k * pieces)[None, :, None]   # steps move on
        world = obstacles_around(rng, sets.reshape(-1, *sets.shape[-2:]), 12, 0.0)
        c0, c1 = sorted(rng.integers(0, cells, 2))
        args = dict(cells=cells, steps=steps, pieces=pieces, additive=additive, nested=nested, c0=c0, c1=c1,
                    n_within=steps)
        # grid sizes by step: given, or the load-time default (grid_sizes within the memory budget)
        at, within, c = grid_kernel(sets, world, size=[(8, 20, 40), None][trial % 2], **args)
        at_old, within_old, _ = grid_kernel(sets, world, with_grids=False, **args)
        assert np.array_equal(at, at_old) and np.array_equal(within, within_old), trial
        assert c[5] + c[6] > 0


def nest_pieces(sets, steps, k):
    """Sets ``(1, steps * k * 2, V, 2)`` with piece 1 holding piece 0 (piece 1 the hull of both)."""
    both = sets[0].reshape(steps, k, 2, -1, 2)
    for n in range(steps):
        for j in range(k):
            pts = np.concatenate([distinct(both[n, j, 0]), distinct(both[n, j, 1])])
            hull = pts[convex_hull_ccw(pts)]
            if len(hull) > both.shape[-2]:
                hull = hull[:: -(-len(hull) // both.shape[-2])]
                hull = pts[convex_hull_ccw(np.concatenate([hull, distinct(both[n, j, 0])]))]
            if len(hull) > both.shape[-2]:
                both[n, j, 1] = both[n, j, 0]
                continue
            both[n, j, 1, :len(hull)] = hull
            both[n, j, 1, len(hull):] = hull[-1]
    return both.reshape(1, steps * k * 2, -1, 2)


@pytest.mark.parametrize("additive,nested", [(False, False), (True, False), (True, True)])
def test_within_bounds_are_the_exact_first_meetings_summed_in_order(additive, nested):
    """Within-horizon bounds, steps between the at-steps included, with non-dyadic weights (tiny ones too).

    Every within step exact (eager): ``within[n]`` must be, bit for bit, the float sum over grid points ascending
    (groups ascending) from 0.0 of the weights whose set first meets the obstacle by step ``n`` (exact rational
    test per set), with and without the lookup grids; the at-steps' bounds likewise (groups in test order: the
    outer piece first when nested).  Lazy (``exact_within`` step 4 only, so exact at 2, 4, 5 and 6, with the
    at-steps and the last): that sum at those steps, and at the others the next exact step's (an upper bound).
    """
    rng = np.random.default_rng(21 + additive + 2 * nested)
    steps, k, pieces = 6, 9, 2 if additive else 1
    groups = pieces if additive else 1
    for trial in range(3):
        sets = random_sets(rng, steps * k * pieces, 0.0, size=20.0).reshape(1, steps * k * pieces, -1, 2)
        if nested:
            sets = nest_pieces(sets, steps, k)
        sets[0, :, :, 0] += np.repeat(np.arange(steps) * 8.0, k * pieces)[:, None]       # steps move on
        world = obstacles_around(rng, sets[0], 10, 0.0)
        weights = rng.dirichlet(np.ones(k * groups)).reshape(1, k, groups)
        weights[0, rng.integers(k), 0] = 3e-60
        at_steps = (2, 5)
        args = dict(steps=steps, pieces=pieces, additive=additive, nested=nested, n_within=steps, at_steps=at_steps,
                    weights=weights)
        at, within, c = grid_kernel(sets, world, **args)
        at_old, within_old, _ = grid_kernel(sets, world, with_grids=False, **args)
        assert np.array_equal(at, at_old) and np.array_equal(within, within_old), trial
        exact = np.arange(1, steps + 1) == 4
        at_lazy, within_lazy, _ = grid_kernel(sets, world, exact=exact, **args)
        assert np.array_equal(at_lazy, at), trial
        ends = [2, 2, 4, 4, 5, 6]                           # 1-based: the exact step ending each step's interval
        rows = sets[0].reshape(steps, k, pieces, -1, 2)
        for o in range(len(world)):
            ob = fractions(world[o])
            meets = np.array([[[convex_polygons_meet_exact(fractions(distinct(rows[n, j, p])), ob)
                                for p in range(pieces)] for j in range(k)] for n in range(steps)])
            if not additive:
                meets = meets.any(axis=2, keepdims=True)
            for n in range(steps):
                total = 0.0
                for j in range(k):
                    for g in range(groups):
                        if meets[:n + 1, j, g].any():
                            total += weights[0, j, g]
                assert within[0, n, o] == total, (trial, o, n)
            for n in range(steps):
                total = 0.0
                for j in range(k):
                    for g in range(groups):
                        if meets[:ends[n], j, g].any():
                            total += weights[0, j, g]
                assert within_lazy[0, n, o] == total, (trial, o, n)
            for h, n in enumerate(at_steps):
                total = 0.0
                for j in range(k):
                    for g in (reversed(range(groups)) if nested else range(groups)):
                        if meets[n - 1, j, g]:
                            total += weights[0, j, g]
                assert at[0, h, o] == total, (trial, o, n)
        assert c[5] + c[6] > 0


@pytest.mark.parametrize("additive,nested,per_step", [(False, False, False), (True, False, False), (True, True, False),
                                                     (True, True, True)])
def test_lazy_within_steps_give_the_eager_bounds_where_read(additive, nested, per_step):
    """Lazy within steps (``exact_within``, ``threshold``) against every step exact, on random obstacles.

    The at bounds and the within bounds at the exact steps (an alert step, the at-steps, the last) must be the
    eager ones bit for bit, every other step's the next exact step's eager bound without a threshold and at least
    the eager one with it, and the time to violation of the output (:func:`alerts.time_to_violation`) the eager
    one for thresholds at the eager bounds (ties), one ulp either side of them, between them and above them; with
    per-step weights (the bound not monotone in the step) every step exact.  Times to violation between two exact steps must occur,
    and (without nested pieces, which have no swept pre-check) intervals decided by the lookup grids alone
    (``counters[8]``) and intervals scanned with every test (the rest of ``counters[7]``).
    """
    from premonitor.monitor.alerts import time_to_violation
    rng = np.random.default_rng(31 + additive + 2 * nested + 4 * per_step)
    steps, k, pieces = 9, 9, 2 if additive else 1
    groups = pieces if additive else 1
    at_steps = (3, 7)
    exact = np.arange(1, steps + 1) == 5                 # an alert step that is no at-step
    ends = np.array([3, 3, 3, 5, 5, 7, 7, 9, 9]) - 1     # the exact step ending each step's interval
    between = 0
    scans = np.zeros(9, dtype=np.int64)
    for trial in range(3):
        sets = random_sets(rng, steps * k * pieces, 0.0, size=20.0).reshape(1, steps * k * pieces, -1, 2)
        if nested:
            sets = nest_pieces(sets, steps, k)
        sets[0, :, :, 0] += np.repeat(np.arange(steps) * 3.0, k * pieces)[:, None]       # steps move on, slowly
        world = obstacles_around(rng, sets[0], 12, 0.0)
        rows = steps if per_step else 1
        weights = rng.dirichlet(np.ones(rows * k * groups)).reshape(1, rows * k, groups) * rows
        weights[0, rng.integers(k), 0] = 3e-60
        args = dict(steps=steps, pieces=pieces, additive=additive, nested=nested, n_within=steps, at_steps=at_steps,
                    weights=weights)
        at, within, _ = grid_kernel(sets, world, **args)
        at_lazy, within_lazy, _ = grid_kernel(sets, world, exact=exact, **args)
        assert np.array_equal(at_lazy, at), trial
        assert np.array_equal(within_lazy, within if per_step else within[:, ends]), trial
        values = np.unique(within)
        thetas = np.concatenate([values[values > 0], (values[1:] + values[:-1]) / 2, [values[-1] * 2 + 1]])
        ulps = np.concatenate([np.nextafter(values[values > 0], 0.0), np.nextafter(values[values > 0], np.inf)])
        for theta in np.concatenate([rng.permutation(thetas)[:30], rng.permutation(ulps)[:10]]):
            at_t, within_t, c = grid_kernel(sets, world, exact=exact, threshold=theta, **args)
            scans += c
            assert np.array_equal(at_t, at), (trial, theta)
            assert np.array_equal(within_t[:, np.unique(ends)], within[:, np.unique(ends)]), (trial, theta)
            assert np.all(within_t >= within) or per_step, (trial, theta)
            ttv = time_to_violation(within, 1.0, theta)
            assert np.array_equal(time_to_violation(within_t, 1.0, theta), ttv, equal_nan=True), (trial, theta)
            found = ttv[np.isfinite(ttv)].astype(int) - 1
            between += int(np.count_nonzero(ends[found] != found))
    assert between > 20
    if per_step:
        assert scans[7] == 0
    elif nested:
        assert scans[7] > 0 and scans[8] == 0
    else:
        assert scans[8] > 0 and scans[7] > scans[8], scans[7:]


def test_tampered_grids_are_caught():
    """A touch mask cleared (the grid "apart" everywhere) misses meetings; in masks set everywhere invent them."""
    rng = np.random.default_rng(9)
    verts = random_sets(rng, 12)
    world = obstacles_around(rng, verts, 30, 0.0)
    exact = np.array([[convex_polygons_meet_exact(fractions(distinct(verts[k])), fractions(world[o]))
                       for k in range(len(verts))] for o in range(len(world))])
    truth = (exact * 2.0 ** -np.arange(1, 13)).sum(axis=1)
    assert np.array_equal(grid_kernel(verts[None], world)[0][0, 0], truth)

    def no_touch(grid):
        grid[..., 1] = 0
        grid[..., 0] = 0
        return grid

    def all_in(grid):
        grid[..., 0] = ~np.uint64(0)
        grid[..., 1] = ~np.uint64(0)
        return grid

    assert np.any(grid_kernel(verts[None], world, edit=no_touch)[0][0, 0] < truth)      # missed: caught
    assert np.any(grid_kernel(verts[None], world, edit=all_in)[0][0, 0] > truth)        # invented: caught

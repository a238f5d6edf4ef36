"""Reach table: lookup = direct computation, frames agree, no false negatives in-model, refusals."""

import zipfile

import numpy as np
import pytest

from conftest import constant_turn_track
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.geometry.tests import convex_polygons_intersect, edge_half_planes, meet_by_half_planes
from premonitor.geometry.transforms import to_world_frame
from premonitor.io.errors import InputError
from premonitor.monitor import Status
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.prediction.base import PredictionStatus
from premonitor.reachability import compute_reach_sets
from premonitor.table import TablePredictor, TableSpec, load_table, precompute, preset, save_table
from premonitor.table.kernels import table_hits

TINY = TableSpec(speed_min=10.0, speed_max=15.0, speed_cell=0.5, steps=5, inputs=(("turn_rate", -0.3, 0.3, 3),))


@pytest.fixture(scope="module")
def small_table(small_ct_table_path):
    return small_ct_table_path                 # the session's small-ct table (conftest), speeds 5-25 m/s


def test_lookup_matches_direct_reach_computation(small_table):
    table = load_table(small_table)
    spec = table.spec
    edges = spec.speed_edges()
    for cell, k in [(0, 0), (17, 5), (spec.speed_cells - 1, 10)]:
        u = table.grid_points[k]
        direct = compute_reach_sets(spec.forward_model(), [edges[cell]], [edges[cell + 1]], u[None, :],
                                    steps=spec.steps, h=spec.h, degree=spec.degree, split=spec.split)
        v = direct.vertices[0]
        stored = table.vertices[cell, k]
        # same cell, other batch companions: equal up to the rounding of batched array operations
        np.testing.assert_allclose(stored[..., : v.shape[-2], :], v, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(table.hull_low[cell, k], direct.hull_low[0], rtol=1e-13, atol=1e-12)


def test_world_frame_and_body_frame_verdicts_agree(small_table):
    table = load_table(small_table)
    predictor = TablePredictor(table)
    rng = np.random.default_rng(9)
    checked = disagreements = 0
    for _ in range(20):
        origin = rng.uniform(-500, 500, size=2)
        heading = rng.uniform(-np.pi, np.pi)
        speed = rng.uniform(6, 24)
        centres = origin + rng.uniform(-80, 150, size=(8, 2))
        obstacles = ObstacleSet(tuple(square(cx, cy, rng.uniform(2, 20), f"o{i}") for i, (cx, cy) in enumerate(centres)))
        hits, _ = predictor.hits(origin, heading, speed, obstacles, table.spec.steps)
        cell = table.speed_cell(speed)
        # a stored set is polygon & hull box: it meets an obstacle iff both do (tests/kernels docstring)
        verts = table.vertices[cell]                                              # (K, N, P, V, 2)
        hull_lo, hull_hi = table.hull_low[cell][..., [0, 2]], table.hull_high[cell][..., [0, 2]]   # (K, N, 2)
        lo = np.maximum(verts.min(axis=-2), hull_lo[:, :, None])
        hi = np.minimum(verts.max(axis=-2), hull_hi[:, :, None])
        boxes = np.stack([lo, np.stack([hi[..., 0], lo[..., 1]], -1), hi, np.stack([lo[..., 0], hi[..., 1]], -1)], -2)
        world_sets = to_world_frame(verts, origin, heading)
        world_boxes = to_world_frame(boxes, origin, heading)
        ob = obstacles.vertices[None, None, None]
        ref = (convex_polygons_intersect(world_sets[:, :, :, None], ob) &
               convex_polygons_intersect(world_boxes[:, :, :, None], ob)).any(axis=2).transpose(1, 0, 2)
        polygon_only = convex_polygons_intersect(world_sets[:, :, :, None], ob).any(axis=2).transpose(1, 0, 2)
        assert np.all(polygon_only | ~hits), "the hull box can only remove meetings"
        checked += ref.size
        disagreements += int((hits != ref).sum())
        assert np.all(hits | ~ref), "the table said 'no' where the world-frame test meets"
    assert checked > 10000 and disagreements == 0


def test_numba_kernel_matches_numpy_half_plane_test():
    rng = np.random.default_rng(1)
    angles = np.sort(rng.uniform(0, 2 * np.pi, size=(400, 10)), axis=1)
    radii = rng.uniform(1, 30, size=(400, 1))
    verts = np.stack([np.cos(angles), np.sin(angles)], axis=-1) * radii[..., None] + rng.uniform(-40, 40, size=(400, 1, 2))
    obstacles = ObstacleSet(tuple(square(x, y, s, f"o{i}") for i, (x, y, s) in
                                  enumerate(zip(rng.uniform(-40, 40, 12), rng.uniform(-40, 40, 12), rng.uniform(1, 10, 12)))))
    from premonitor.table.predictor import _set_arrays
    sets = _set_arrays(np.ascontiguousarray(verts))
    out = np.zeros((1, 400, 12), dtype=bool)
    table_hits(*sets, 400, 400, 1, obstacles.vertices, 0.0, 0.0, 1.0, 0.0, out)
    on, oo = edge_half_planes(obstacles.vertices)
    ref = meet_by_half_planes(verts[:, None], *(a[:, None] for a in edge_half_planes(verts)),
                              obstacles.vertices[None], on[None], oo[None])
    assert ref.sum() > 100 and (~ref).sum() > 100
    np.testing.assert_array_equal(out[0], ref)


@pytest.mark.parametrize("turn_rate_fn", [lambda t: 0.0, lambda t: 0.2, lambda t: -0.35,
                                          lambda t: 0.3 * np.sin(0.25 * t), lambda t: -0.1 + 0.05 * t])
def test_no_false_negative_on_true_future_positions(small_table, turn_rate_fn):
    """Turn rates that change by well under the forward model's 0.045 rad/s per step."""
    track, states = constant_turn_track(None, speed=15.0, steps=45, sigma_position=0.05, sigma_velocity=0.02,
                                        seed=5, turn_rate_fn=turn_rate_fn, with_sigmas=False)
    for t0 in (22, 26, 29):
        obstacles = ObstacleSet(tuple(square(states[t0 + n, 0], states[t0 + n, 2], 5.0, f"at{n}") for n in (5, 10, 15)))
        settings = MonitorSettings(method="reach", table=str(small_table), sigma_position=0.5, sigma_velocity=0.2)
        monitor = build_monitor(obstacles, settings)
        result = monitor.replay(track.slice(0, t0 + 1))[-1]
        assert result.status is Status.OK
        assert np.all(np.diag(result.probability) >= 0.95), result.probability
        assert np.all(np.diag(result.alarm))


def test_speed_outside_table_falls_back_online_or_unknown(small_table):
    table = load_table(small_table)
    obstacles = ObstacleSet((square(60.0, 0.0, 5.0, "ahead"),))
    state = np.array([0.0, 30.0, 0.0, 0.0])  # 30 m/s: above the table's 25 m/s
    weights = np.zeros(len(table.grid_points))
    weights[np.argmin(np.abs(table.grid_points[:, 0]))] = 1.0   # all weight on straight flight
    online = TablePredictor(table).predict(state, table.grid_points, weights, obstacles, (5, 10))
    assert online.status is PredictionStatus.ONLINE_FALLBACK and "online" in online.detail
    assert online.at_horizon[:, 0].tolist() == [1.0, 0.0]  # 30 m/s x 2 s = 60 m ahead; at 4 s well past it
    refused = TablePredictor(table, online_fallback=False).predict(state, table.grid_points, weights, obstacles, (5,))
    assert refused.status is PredictionStatus.UNKNOWN and np.all(np.isnan(refused.at_horizon))
    monitor = build_monitor(obstacles, predictor=TablePredictor(table, online_fallback=False),
                            settings=MonitorSettings(horizons=(2.0,)),
                            grid=__import__("premonitor.estimation", fromlist=["InputGrid"]).InputGrid(table.grid_points))
    r = monitor.update(0.0, 0.0, 0.0, 30.0, 0.0)
    assert r.status is Status.UNKNOWN and r.alarm is None and "outside the table" in r.reason


def test_bitwise_identical_for_any_worker_count_and_dask(tmp_path):
    from dask.distributed import Client, LocalCluster
    one = precompute(TINY, workers=1)
    two = precompute(TINY, workers=2)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        via_dask = precompute(TINY, client=client)
    assert one.checksum() == two.checksum() == via_dask.checksum()
    for name, a in one.arrays().items():
        assert np.array_equal(a, via_dask.arrays()[name]), name
    save_table(one, tmp_path / "a.npz")
    save_table(via_dask, tmp_path / "b.npz")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()


def test_corrupted_truncated_and_mismatched_tables_are_refused(tmp_path):
    table = precompute(TINY, workers=1)
    good = save_table(table, tmp_path / "good.npz")
    data = bytearray(good.read_bytes())
    # flip one byte inside the vertices member's data
    with zipfile.ZipFile(good) as z:
        info = z.getinfo("vertices.npy")
    flipped = bytearray(data)
    flipped[info.header_offset + 200] ^= 0x01
    (tmp_path / "flipped.npz").write_bytes(bytes(flipped))
    (tmp_path / "short.npz").write_bytes(bytes(data[: len(data) // 2]))
    (tmp_path / "empty.npz").write_bytes(b"")
    for name in ("flipped.npz", "short.npz", "empty.npz"):
        with pytest.raises(InputError, match="corrupted|truncated|checksum|not a"):
            load_table(tmp_path / name)
    with pytest.raises(InputError, match="model 'ct'"):
        load_table(good, expect_model="dubins")
    with pytest.raises(InputError, match="h = 0.4"):
        load_table(good, expect_h=0.5)
    with pytest.raises(InputError, match="not found"):
        load_table(tmp_path / "missing.npz")
    # a consistent-looking table whose spec was edited: checksum refuses it
    import json
    with np.load(good) as npz:
        members = {k: npz[k] for k in npz.files}
    spec = json.loads(members["spec_json"].tobytes())
    spec["h"] = 0.5
    members["spec_json"] = np.frombuffer(json.dumps(spec, sort_keys=True).encode(), dtype=np.uint8)
    np.savez(tmp_path / "edited.npz", **members)
    with pytest.raises(InputError, match="checksum"):
        load_table(tmp_path / "edited.npz")


def test_monitor_refuses_table_for_another_step(tmp_path):
    path = save_table(precompute(TINY, workers=1), tmp_path / "t.npz")
    with pytest.raises(InputError, match="h = 0.4"):
        build_monitor(ObstacleSet((square(0, 0, 5, "o"),)), MonitorSettings(method="reach", table=str(path), h=0.5,
                                                                            horizons=(2.0,)))


def test_spec_toml_round_trip_and_errors(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text('model = "ct"\nh = 0.4\nsteps = 5\nspeed_min = 10.0\nspeed_max = 15.0\nspeed_cell = 0.5\n'
                    '[inputs]\nturn_rate = { low = -0.3, high = 0.3, count = 3 }\n[forward]\nturn_rate_drift = 0.045\n')
    spec = TableSpec.from_toml(path)
    assert spec.to_json() == TINY.to_json()
    path.write_text('model = "ct"\nspeed_cell = -1\n')
    with pytest.raises(InputError, match="speed_cell"):
        TableSpec.from_toml(path)
    path.write_text('model = "ct"\n[forward]\nwind = 3\n')
    with pytest.raises(InputError, match="wind"):
        TableSpec.from_toml(path)


def test_bounds_kernel_equals_hits_then_weights(small_table):
    """The early-exit bounds kernel gives what the full hit table gives."""
    from premonitor.table.kernels import weighted_bounds
    table = load_table(small_table)
    predictor = TablePredictor(table)
    rng = np.random.default_rng(4)
    for _ in range(30):
        speed = rng.uniform(6, 24)
        heading = rng.uniform(-3, 3)
        state = np.array([10.0, speed * np.cos(heading), -5.0, speed * np.sin(heading)])
        obstacles = ObstacleSet(tuple(square(*(np.array([10.0, -5.0]) + rng.uniform(-120, 120, 2)), 5.0, f"o{i}")
                                      for i in range(6)))
        weights = rng.dirichlet(np.ones(len(table.grid_points)))
        steps = (5, 10, 15)
        p = predictor.predict(state, table.grid_points, weights, obstacles, steps)
        hits, _ = predictor.hits((10.0, -5.0), heading, speed, obstacles, 15)
        at, within = np.empty((3, 6)), np.empty((3, 6))
        weighted_bounds(hits, weights, np.array(steps), at, within)
        np.testing.assert_allclose(p.at_horizon, at, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(p.within_horizon, within, rtol=1e-12, atol=1e-15)


def test_speed_cell_contains_the_speed_at_edges_and_inside():
    table = precompute(TINY, workers=1)
    edges = table.speed_edges
    rng = np.random.default_rng(0)
    speeds = np.concatenate([edges, np.nextafter(edges, -np.inf), np.nextafter(edges, np.inf),
                             rng.uniform(edges[0], edges[-1], 500)])
    for v in speeds:
        cell = table.speed_cell(float(v))
        if not (edges[0] <= v <= edges[-1]):
            assert cell is None
        else:
            assert edges[cell] <= v <= edges[cell + 1], (v, cell)


def test_compaction_keeps_the_polygon():
    from premonitor.table.predictor import _compact
    square_with_dups = np.array([[[0, 0], [1, 0], [1, 0], [1, 1], [0, 1], [0, 1], [0, 1]]], dtype=float)
    padded = np.array([[[0, 0], [1, 0], [1, 1], [0, 1], [0, 1], [0, 1], [0, 1]]], dtype=float)
    for verts in (square_with_dups, padded):
        compact, count = _compact(verts)
        assert count.tolist() == [4]
        np.testing.assert_array_equal(compact[0, :4], [[0, 0], [1, 0], [1, 1], [0, 1]])
        assert np.all(compact[0, 4:] == [0, 1])


@pytest.mark.parametrize("name", ["paper-ct", "dubins", "alfa-ct", "small-ct"])
def test_presets_round_trip_through_the_stored_json(name):
    import json
    spec = preset(name)
    assert TableSpec.from_dict(json.loads(spec.to_json())) == spec


def test_dubins_table_bounds_example_52_from_above():
    """A small Dubins table around Example 5.2's speed: its bound covers the point-speed reach bound."""
    import premonitor.evaluation.example52 as ex
    spec = TableSpec(model="dubins", h=0.5, steps=4, speed_min=1.5, speed_max=2.5, speed_cell=0.25,
                     inputs=(("u_v", -0.5, 0.5, 20), ("u_psi", -0.5, 0.5, 20)), grid="cell_centres")
    table = precompute(spec, workers=2)
    result = ex.run_example_52()
    bound, _, _ = ex.reach_bound_52(result)
    p = TablePredictor(table).predict(result.state, table.grid_points, result.posterior, result.obstacles, (4,))
    assert p.status is PredictionStatus.OK
    assert p.at_horizon[0, 0] >= bound - 1e-12 >= result.sampling_probability - 1e-12


def test_errors_on_worker_processes_reach_the_caller():
    import pickle
    error = pickle.loads(pickle.dumps(InputError("spec.toml", "bad value", 3)))
    assert isinstance(error, InputError) and str(error) == "spec.toml:3: bad value"


def test_table_cache_key_covers_the_forward_models(tmp_path, monkeypatch):
    """A change to a forward model (not only to the engine) must give a new cache name."""
    import premonitor.table.cache as cache
    names = {str(p.relative_to(p.parents[1])) for p in cache.table_sources()}
    assert {"models/fixedwing.py", "models/ctheading.py", "reachability/engine.py",
            "table/build.py"} <= names
    before = cache._engine_digest()
    real_read = type(cache.table_sources()[0]).read_bytes
    monkeypatch.setattr(type(cache.table_sources()[0]), "read_bytes",
                        lambda self: real_read(self) + (b"#" if self.name == "fixedwing.py" else b""))
    assert cache._engine_digest() != before

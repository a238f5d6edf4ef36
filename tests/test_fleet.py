"""Fleet monitor: same results as V single monitors, slots and masks, pruning, partitioning, Dask scale-out."""

import numpy as np
import pytest

from premonitor.fleet import (IDLE, MODEL_MISMATCH, OK, RESET, SKIPPED, UNKNOWN, FleetConfig, FleetMonitor,
                              partition, replay_partitioned, single_monitor)
from premonitor.fleet.scaleout import worker_of
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.models import CoordinatedTurn
from premonitor.monitor import Status
from premonitor.table import load_table


@pytest.fixture(scope="module")
def table_path(small_ct_table_path):
    return small_ct_table_path                 # the session's small-ct table (conftest)


@pytest.fixture(scope="module")
def table(table_path):
    return load_table(table_path)


def _obstacles(rng, n=8):
    return ObstacleSet(tuple(square(*rng.uniform(-150, 150, 2), rng.uniform(3, 20), f"o{i}") for i in range(n)))


def _scenario(v=24, ticks=30, seed=3):
    """(T, V) measurement arrays with every special case in a few vehicles; vehicles 8.. are plain."""
    rng = np.random.default_rng(seed)
    model = CoordinatedTurn()
    heading = rng.uniform(-np.pi, np.pi, v)
    speed = rng.uniform(6, 24, v)
    speed[5] = 30.0                       # always outside the small-ct table (5-25 m/s)
    speed[6] = 20.0                       # leaves the table half way (accelerates below)
    state = np.stack([rng.uniform(-100, 100, v), speed * np.cos(heading), rng.uniform(-100, 100, v),
                      speed * np.sin(heading)], axis=1)
    omega = rng.uniform(-0.45, 0.45, v)
    out = {k: np.empty((ticks, v)) for k in ("t", "x", "y", "vx", "vy", "sp", "sv")}
    for i in range(ticks):
        z = state + rng.normal(size=state.shape) * [0.5, 0.2, 0.5, 0.2]
        t = np.full(v, i * 0.4)
        out["sp"][i], out["sv"][i] = 1.0, 0.5
        if i in (4, 11):
            z[1, 0] = np.nan                      # NaN position
        if i == 12:
            z[1, 3] = np.inf                      # infinite velocity
        if i == 13:
            t[1] = np.nan                         # NaN time
        if i in (6, 7):
            t[2] = 5 * 0.4                        # repeated (6: == anchor 5) ...
        if i == 9:
            t[2] = 7 * 0.4                        # ... and earlier timestamps
        if i >= 10:
            t[3] = i * 0.4 + 3.0                  # a 3 s gap (> max_gap) at tick 10
        if i == 15:
            z[4, 0] += 120.0                      # a jump no turn rate explains: model mismatch
        if i == 17:
            out["sp"][i, 7] = -1.0                # invalid noise
        if i == 18:
            out["sv"][i, 7] = np.nan
        out["t"][i] = t
        out["x"][i], out["vx"][i], out["y"][i], out["vy"][i] = z.T
        state = model.step(state, omega[:, None], 0.4)
        state[6, 1] *= 1.01                      # vehicle 6 accelerates out of the table
        state[6, 3] *= 1.01
    return out


def _compare(tick, results, within=True):
    for i, r in enumerate(results):
        f = tick.tick_result(i)
        assert f.status is r.status, (i, r.status, f.status, r.reason)
        assert f.reason == r.reason and tick.reason(i) == r.reason
        assert f.index == r.index and f.predictor == r.predictor
        assert f.t == r.t or (np.isnan(f.t) and np.isnan(r.t))
        assert f.input_mode == r.input_mode
        if r.input_mean is None:
            assert f.input_mean is None
        else:
            # the single monitor's mean is a BLAS dot product: same value up to summation order
            assert abs(f.input_mean[0] - r.input_mean[0]) <= 1e-12
        if r.probability is None:
            assert f.probability is None and f.alarm is None
            assert np.all(np.isnan(tick.probability[i])) and not tick.alarm[i].any()
            continue
        np.testing.assert_array_equal(f.probability, r.probability)          # bit for bit
        np.testing.assert_array_equal(f.alarm, r.alarm)
        if within:
            np.testing.assert_array_equal(f.probability_within, r.probability_within)
            np.testing.assert_array_equal(f.alarm_within, r.alarm_within)


@pytest.mark.parametrize("questions", [("at", "within"), ("at",)])
def test_fleet_equals_independent_single_monitors(table, questions):
    rng = np.random.default_rng(1)
    obstacles = _obstacles(rng)
    config = FleetConfig(questions=questions)
    data = _scenario()
    ticks, v = data["t"].shape
    fleet = FleetMonitor(table, obstacles, config, vehicles=v)
    singles = [single_monitor(table, obstacles, config) for _ in range(v)]
    seen = {s: 0 for s in Status}
    hit_values = 0
    for i in range(ticks):
        row = {k: a[i] for k, a in data.items()}
        tick = fleet.update(row["t"], row["x"], row["y"], row["vx"], row["vy"], row["sp"], row["sv"])
        results = [m.update(row["t"][j], row["x"][j], row["y"][j], row["vx"][j], row["vy"][j],
                            row["sp"][j], row["sv"][j]) for j, m in enumerate(singles)]
        _compare(tick, results, within="within" in questions)
        for j, r in enumerate(results):
            seen[r.status] += 1
            if r.posterior is not None:
                np.testing.assert_array_equal(fleet.posterior()[j], r.posterior)
            if r.probability is not None:
                hit_values += int(np.sum((r.probability > 0) & (r.probability < 1)))
    assert all(seen[s] > 0 for s in Status), seen
    assert hit_values > 50, "the scenario should exercise fractional bounds"


def test_special_cases_land_where_expected(table):
    obstacles = _obstacles(np.random.default_rng(1))
    data = _scenario()
    fleet = FleetMonitor(table, obstacles, FleetConfig(), vehicles=data["t"].shape[1])
    status = []
    reasons = []
    for i in range(data["t"].shape[0]):
        row = {k: a[i] for k, a in data.items()}
        tick = fleet.update(row["t"], row["x"], row["y"], row["vx"], row["vy"], row["sp"], row["sv"])
        status.append(tick.status.copy())
        reasons.append(tick.reasons())
    status = np.array(status)
    assert (np.delete(status[0], 5) == RESET).all() and reasons[0][0] == "filter started from its prior"
    assert status[4, 1] == SKIPPED and reasons[4][1] == "non-finite time, measurement or noise"
    assert status[6, 2] == SKIPPED and reasons[6][2] == "repeated timestamp (+0.000 s)"
    assert status[9, 2] == SKIPPED and reasons[9][2].startswith("earlier timestamp (-")
    assert status[10, 3] == RESET and reasons[10][3].startswith("gap of 3.400 s > 2.0 s")
    assert status[15, 4] == MODEL_MISMATCH and "no grid point explains" in reasons[15][4]
    assert (status[:, 5] == UNKNOWN).all() and "outside the table [5, 25] m/s" in reasons[3][5]
    assert status[3, 6] == OK and status[-1, 6] == UNKNOWN
    assert status[17, 7] == SKIPPED and status[18, 7] == SKIPPED
    assert (status[1:, 8:] == OK).all()


def test_at_only_answers_equal_full_answers_with_fewer_tests(table):
    obstacles = _obstacles(np.random.default_rng(2))
    data = _scenario(seed=5)
    full = FleetMonitor(table, obstacles, FleetConfig(), vehicles=data["t"].shape[1])
    at = FleetMonitor(table, obstacles, FleetConfig(questions=("at",)), vehicles=data["t"].shape[1])
    for i in range(data["t"].shape[0]):
        args = [data[k][i] for k in ("t", "x", "y", "vx", "vy")]
        a, b = full.update(*args), at.update(*args)
        np.testing.assert_array_equal(a.probability, b.probability)
        np.testing.assert_array_equal(a.status, b.status)
        assert b.probability_within is None and b.alarm_within is None
    assert 0 < at.counters[2] < full.counters[2]


def test_masks_idle_slots_and_add_remove(table):
    obstacles = _obstacles(np.random.default_rng(4))
    data = _scenario(v=12, seed=7)
    fleet = FleetMonitor(table, obstacles, FleetConfig(), vehicles=["a", "b", "c"])
    singles = {vid: single_monitor(table, obstacles) for vid in "abc"}
    assert fleet.size == 3 and fleet.slot("b") == 1
    cols = {"a": 0, "b": 1, "c": 2, "d": 3, "e": 4}
    for i in range(20):
        if i == 8:
            fleet.remove(["b"])
            singles.pop("b")
            assert fleet.add(["d"]).tolist() == [1]          # the free slot is reused, filter fresh
            singles["d"] = single_monitor(table, obstacles)
        if i == 12:
            assert fleet.add(["e"]).tolist() == [3]          # grows
            singles["e"] = single_monitor(table, obstacles)
        mask = np.ones(fleet.size, dtype=bool)
        if i % 3 == 1:
            mask[0] = False                                   # "a" has no measurement this tick
        order = [fleet.ids[s] for s in range(fleet.size)]
        args = {k: np.array([data[k][i, cols[vid]] for vid in order]) for k in ("t", "x", "y", "vx", "vy")}
        tick = fleet.update(args["t"], args["x"], args["y"], args["vx"], args["vy"], mask=mask)
        for slot, vid in enumerate(order):
            if not mask[slot]:
                assert tick.status[slot] == IDLE and tick.tick_result(slot) is None
                assert tick.reason(slot) == "no measurement this tick"
                continue
            r = singles[vid].update(*(float(args[k][slot]) for k in ("t", "x", "y", "vx", "vy")))
            f = tick.tick_result(slot)
            assert f.status is r.status and f.index == r.index and f.reason == r.reason
            if r.probability is not None:
                np.testing.assert_array_equal(f.probability, r.probability)
    with pytest.raises(ValueError):
        fleet.add(["a"])


def test_refusals_at_construction(table):
    obstacles = _obstacles(np.random.default_rng(0))
    with pytest.raises(ValueError, match="beyond the table"):
        FleetMonitor(table, obstacles, FleetConfig(horizons=(8.0,)))
    with pytest.raises(ValueError, match="whole number"):
        FleetMonitor(table, obstacles, FleetConfig(horizons=(1.0,)))
    with pytest.raises(ValueError, match="questions"):
        FleetConfig(questions=("within",))
    fleet = FleetMonitor(table, obstacles, vehicles=2)
    with pytest.raises(ValueError, match="shape"):
        fleet.update(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))


def test_no_obstacles(table):
    fleet = FleetMonitor(table, ObstacleSet(()), vehicles=2)
    tick = fleet.update(0.0, np.zeros(2), np.zeros(2), np.array([10.0, 40.0]), np.zeros(2))
    assert tick.probability.shape == (2, 3, 0) and tick.status.tolist() == [RESET, UNKNOWN]


def test_partition_is_stable_and_complete():
    ids = [f"UAV-{i:05d}" for i in range(1000)] + list(range(200))
    parts = partition(ids, 4)
    assert sorted(map(str, sum(parts, []))) == sorted(map(str, ids))
    assert min(map(len, parts)) > 250                               # roughly even
    assert worker_of("UAV-00042", 4) == worker_of("UAV-00042", 4) == parts.index(
        next(p for p in parts if "UAV-00042" in p))
    import zlib
    assert worker_of("abc", 7) == zlib.crc32(b"abc") % 7           # documented formula, process independent


def test_dask_partitions_equal_one_fleet(table, table_path):
    from dask.distributed import Client, LocalCluster
    obstacles = _obstacles(np.random.default_rng(6))
    data = _scenario(v=16, ticks=12, seed=8)
    ids = [f"v{i}" for i in range(16)]
    config = FleetConfig(questions=("at",))
    args = [data[k] for k in ("t", "x", "y", "vx", "vy")]
    whole = FleetMonitor(table, obstacles, config, vehicles=ids).replay(*args)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        split = replay_partitioned(client, table_path, obstacles, config, ids, *args)
    assert split.ids == ids
    np.testing.assert_array_equal(split.status, whole.status)
    np.testing.assert_array_equal(split.probability, whole.probability)
    np.testing.assert_array_equal(split.alarm, whole.alarm)


@pytest.mark.parametrize("fallback", [False, True])
def test_noise_aware_mode_weighted_fleet_equals_single_monitors(small_fixed_wing_table, fallback):
    """Fixed-wing table (two pieces weighted by q), noise-aware lookup with per-vehicle sigmas, innovation filter
    noise, time to violation, and (with the fallback) sets computed online: the fleet is the single monitors."""
    rng = np.random.default_rng(11)
    obstacles = ObstacleSet(tuple(square(*rng.uniform(-60, 60, 2), rng.uniform(3, 8), f"o{i}") for i in range(6)))
    data = _scenario(v=10, ticks=14, seed=12)
    speed = np.hypot(data["vx"], data["vy"])
    scale = np.clip(speed, 1e-9, None)
    target = np.linspace(12.5, 17.5, 10)
    target[9] = 19.5                                  # beyond the table: online fallback or UNKNOWN
    target[3] = 15.0                                  # its 3 x 1.0 m/s interval inside the 12-18 m/s table (below)
    with np.errstate(invalid="ignore"):               # the scenario's NaN and infinite rows stay so
        for k in ("vx", "vy"):
            data[k] = data[k] / scale * target[None, :]
    data["sv"][:, 2] = 0.3                            # velocity error inside the stored sets
    data["sv"][:, 3] = 1.0                            # beyond them: speed cells joined, rotation bound
    data["sp"][:, 4] = 2.5                            # obstacles grown by the position error
    config = FleetConfig(online_fallback=fallback)
    fleet = FleetMonitor(small_fixed_wing_table, obstacles, config, vehicles=10)
    assert fleet.predictor.noise_k == 3.0 and fleet.predictor.manoeuvre_probability == 0.1
    assert fleet.filter.innovation is not None        # "auto": noise-aware predictor, innovation noise
    predictor = config.predictor(small_fixed_wing_table)
    singles = [single_monitor(small_fixed_wing_table, obstacles, config, predictor) for _ in range(10)]
    labels, fractional, timed = set(), 0, 0
    for i in range(data["t"].shape[0]):
        row = {k: a[i] for k, a in data.items()}
        tick = fleet.update(row["t"], row["x"], row["y"], row["vx"], row["vy"], row["sp"], row["sv"])
        results = [m.update(row["t"][j], row["x"][j], row["y"][j], row["vx"][j], row["vy"][j],
                            row["sp"][j], row["sv"][j]) for j, m in enumerate(singles)]
        _compare(tick, results)
        for j, r in enumerate(results):
            f = tick.tick_result(j)
            labels.add(r.predictor)
            np.testing.assert_array_equal(f.alert, r.alert)
            if r.time_to_violation is None:
                assert f.time_to_violation is None
            else:
                np.testing.assert_array_equal(f.time_to_violation, r.time_to_violation)
                timed += int(np.isfinite(r.time_to_violation).sum())
            if r.probability is not None:
                fractional += int(np.sum((r.probability > 0) & (r.probability < 1)))
                # q-weighted pieces: a bound of 1 - q means the steady set misses, the manoeuvre piece meets
    assert ("reach:online_fallback" in labels) == fallback and ("reach:unknown" in labels) != fallback
    assert fractional > 10 and timed > 0


@pytest.mark.parametrize("questions", [("at", "within"), ("at",)])
def test_shuffled_fleet_gives_each_vehicle_the_same_outputs(table, questions):
    """A vehicle's answers do not depend on the batch: the fleet fed its vehicles in a shuffled slot order gives
    each vehicle the same outputs, bit for bit (``predict_batch`` visits vehicles sorted by speed cell and the
    kernel writes each vehicle's own slot; an answer written to the wrong slot, or one that depended on the
    vehicles visited before it, fails here)."""
    rng = np.random.default_rng(5)
    obstacles = _obstacles(rng)
    config = FleetConfig(questions=questions)
    data = _scenario(v=24, ticks=20, seed=9)
    ticks, v = data["t"].shape
    perm = rng.permutation(v)
    assert np.any(perm != np.arange(v))
    fleets = [FleetMonitor(table, obstacles, config, vehicles=v) for _ in range(2)]
    cells_seen = set()
    fractional = 0
    for i in range(ticks):
        row = {k: a[i] for k, a in data.items()}
        plain = fleets[0].update(row["t"], row["x"], row["y"], row["vx"], row["vy"], row["sp"], row["sv"])
        mixed = fleets[1].update(*(row[k][perm] for k in ("t", "x", "y", "vx", "vy", "sp", "sv")))
        for name in ("t", "index", "status", "reason_code", "dt", "speed", "probability", "probability_within",
                     "alarm", "alarm_within", "input_mode"):
            a, b = getattr(plain, name), getattr(mixed, name)
            if a is None:
                assert b is None
                continue
            np.testing.assert_array_equal(b, a[perm], err_msg=name)                 # bit for bit, NaN where NaN
        # the input mean is a BLAS product over the batch: the same up to summation order
        np.testing.assert_allclose(mixed.input_mean, plain.input_mean[perm], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(fleets[1].posterior(), fleets[0].posterior()[perm])
        ok = np.isfinite(plain.speed) & (plain.status == OK)
        cells_seen.update(np.floor(plain.speed[ok]).astype(int).tolist())
        fractional += int(np.sum((plain.probability > 0) & (plain.probability < 1)))
    assert len(cells_seen) > 5, "the vehicles should span several speed cells (the kernel's visiting order)"
    assert fractional > 20, "the scenario should exercise fractional bounds"

"""The fused reach tick (:mod:`premonitor.monitor.tick`) gives the batch-of-one composition's records bit for bit."""

import dataclasses

import numpy as np
import pytest

from premonitor.estimation.grid import FilterConfig, GridBayesFilter, InputGrid
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.models import CoordinatedTurn
from premonitor.monitor import Monitor, MonitorConfig, Status
from premonitor.monitor.alerts import AlertConfig
from premonitor.monitor.base import TickResult
from premonitor.table import TablePredictor


@pytest.fixture(scope="module")
def table(small_ct_table):
    return small_ct_table                                            # speeds 5-25 m/s (conftest, one a session)


def _pair(table, obstacles, alerts=AlertConfig(), **predictor_options):
    """A monitor on the fused tick and one on the batch-of-one composition (``_fused`` None), same settings."""
    def make():
        predictor = TablePredictor(table, **predictor_options)
        grid = InputGrid(table.grid_points)
        return Monitor(GridBayesFilter(CoordinatedTurn(), grid, FilterConfig()), predictor, obstacles,
                       MonitorConfig(alerts=alerts))
    fused, reference = make(), make()
    assert fused._fused is not None
    reference._fused = None
    return fused, reference


def _ticks(seed, n=160, speeds=(8.0, 22.0)):
    """One vehicle's measurements, randomized, with every kind of bad tick mixed in."""
    rng = np.random.default_rng(seed)
    model = CoordinatedTurn()
    speed, heading = rng.uniform(*speeds), rng.uniform(-np.pi, np.pi)
    state = np.array([[rng.uniform(-50, 50), speed * np.cos(heading), rng.uniform(-50, 50), speed * np.sin(heading)]])
    t, omega, out = 0.0, rng.uniform(-0.4, 0.4), []
    for i in range(n):
        if rng.random() < 0.1:
            omega = rng.uniform(-0.5, 0.5)
        t += 0.4
        z = (state[0] + rng.normal(size=4) * [0.5, 0.2, 0.5, 0.2]).tolist()
        row = dict(t=t, x=z[0], y=z[2], vx=z[1], vy=z[3], sp=None, sv=None)
        kind = rng.integers(0, 24)
        if kind == 0:
            row[rng.choice(["x", "y", "vx", "vy"])] = np.nan          # NaN measurement
        elif kind == 1:
            row["vy"] = np.inf                                          # infinite velocity
        elif kind == 2:
            row["t"] = np.nan                                           # NaN time
        elif kind == 3:
            row["t"] = t - 0.4                                          # repeated timestamp
        elif kind == 4:
            row["t"] = t - 1.2                                          # earlier timestamp
        elif kind == 5:
            t += 3.0                                                    # a gap > max_gap: reset
            row["t"] = t
        elif kind == 6:
            row["x"] += 150.0                                           # a jump no turn rate explains
        elif kind == 7:
            row["sp"], row["sv"] = -1.0, 0.5                            # invalid noise
        elif kind == 8:
            row["sv"] = np.nan
        elif kind == 9:
            row["x"] = 1e9                                              # non-physical position
        elif kind == 10:
            row["vx"], row["vy"] = z[1] * 1.8, z[3] * 1.8               # a speed outside the table
        elif kind == 12:
            row["vx"], row["vy"] = 150.0 * np.cos(heading), 150.0 * np.sin(heading)   # beyond any online sets
        elif kind == 11:
            row["sp"], row["sv"] = 2.0, 0.3                             # other (valid) sigmas
        out.append(row)
        state = model.step(state, np.array([[omega]]), 0.4)
    return out


def _assert_same(a: TickResult, b: TickResult):
    assert list(vars(a)) == list(vars(b)) == [f.name for f in dataclasses.fields(TickResult)]   # fields in order
    for f in dataclasses.fields(TickResult):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(y, np.ndarray) or isinstance(x, np.ndarray):
            assert isinstance(x, np.ndarray) and isinstance(y, np.ndarray), f.name
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            np.testing.assert_array_equal(x, y, err_msg=f.name)          # bit for bit (NaN where NaN)
        elif isinstance(x, tuple) and isinstance(y, tuple):
            assert len(x) == len(y) and all(map(_same, x, y)), (f.name, x, y)
        else:
            assert _same(x, y), (f.name, x, y)


def _same(u, v) -> bool:
    """Equal, or both NaN (of the same type)."""
    return type(u) is type(v) and (u == v or (isinstance(u, float) and u != u and v != v))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")     # the corrupted prior's NaN arithmetic
@pytest.mark.parametrize("case", ["plain", "at-question", "noise-aware", "no-fallback", "fixed-wing"])
def test_fused_tick_equals_the_batch_of_one_composition(table, small_fixed_wing_table, case):
    """Every field of every record, the filter's posterior included, and the kernel counters: bit for bit."""
    rng = np.random.default_rng(7)
    # ten obstacles about the track, and one holding every set (so NaN weights give NaN bounds)
    obstacles = ObstacleSet(tuple(square(*rng.uniform(-120, 120, 2), rng.uniform(5, 30), f"o{i}") for i in range(10))
                            + (square(0.0, 0.0, 5000.0, "everywhere"),))
    options = {"plain": {}, "at-question": {}, "noise-aware": {"noise_k": 2.0},
               "no-fallback": {"online_fallback": False},
               "fixed-wing": {"online_fallback": False}}        # noise_k 3, q = 0.1 from the spec
    if case == "fixed-wing":
        table = small_fixed_wing_table
    alerts = AlertConfig(question="at") if case == "at-question" else AlertConfig(raise_m=1, raise_n=2, hold_s=0.8)
    seen, levels, fractional, unknown = set(), set(), 0, set()
    for seed in range(3):
        fused, reference = _pair(table, obstacles, alerts, **options[case])
        if case == "fixed-wing":
            assert fused.predictor._q_max > 0 and fused.predictor.noise_k > 0
        for i, row in enumerate(_ticks(seed, speeds=(13.0, 17.0) if case == "fixed-wing" else (8.0, 22.0))):
            if i == 120:           # a corrupted filter state: non-finite weights must read UNKNOWN, never SAFE
                fused.filter.batch.prior[:] = np.nan
                reference.filter.batch.prior[:] = np.nan
            args = (row["t"], row["x"], row["y"], row["vx"], row["vy"], row["sp"], row["sv"])
            a, b = fused.update(*args), reference.update(*args)
            _assert_same(a, b)
            seen.add((a.status, a.predictor.split(":")[-1]))
            if a.status is Status.UNKNOWN:
                unknown.add("speed" if a.reason.startswith("speed") else a.reason)
            if a.alert is not None:
                levels |= set(a.alert.tolist())
            if a.probability is not None:
                fractional += int(np.sum((a.probability > 0) & (a.probability < 1)))
        np.testing.assert_array_equal(fused.predictor.counters, reference.predictor.counters)
        assert fused._fused is not None                  # still the fused tick (it never fell back)
    statuses = {s for s, _ in seen}
    assert statuses == set(Status), seen
    assert {"non-finite prediction", "speed"} <= unknown, unknown   # NaN bounds; a speed beyond the table
    assert any(label == "online_fallback" for _, label in seen) == options[case].get("online_fallback", True), seen
    assert fractional > 20 and len(levels) > 1, (fractional, levels)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("epsilon,zero_base", [(0.3, False), (0.0, True)])
def test_update_one_is_update_bit_for_bit(epsilon, zero_base):
    """The filter's batch of one with kept work arrays: events, numbers, posterior, prior and anchor as update's."""
    from premonitor.estimation.grid import EV_MISMATCH, EV_NONFINITE, EV_NOT_LATER, EV_UPDATED, BatchGridFilter
    base = np.linspace(1.0, 2.0, 21)
    if zero_base:
        base[::4] = 0.0                               # log(0) on the prior: the errstate branch
    grid = InputGrid(np.linspace(-0.6, 0.6, 21)[:, None], base)
    one, ref = (BatchGridFilter(CoordinatedTurn(), grid, FilterConfig(epsilon=epsilon)) for _ in range(2))
    events = set()
    for i, row in enumerate(_ticks(5, n=200)):
        if i == 150:                                  # a corrupted prior: the normaliser is not finite
            one.prior[:] = np.nan
            ref.prior[:] = np.nan
        state = np.array([[row["x"], row["vx"], row["y"], row["vy"]]])
        sp, sv = (1.0 if row["sp"] is None else row["sp"]), (0.5 if row["sv"] is None else row["sv"])
        sigma = np.array([[sp, sv, sp, sv]])
        code, dt, min_chi2 = one.update_one(row["t"], state, sigma)
        out = ref.update(np.array([row["t"]]), state, sigma)
        assert code == int(out.event[0])
        assert _same(dt, float(out.dt[0])) and _same(min_chi2, float(out.min_chi2[0]))
        for name in ("posterior", "prior", "anchor_t", "anchor_state", "has_anchor"):
            np.testing.assert_array_equal(getattr(one, name), getattr(ref, name), err_msg=name)
        events.add(code)
    assert {EV_UPDATED, EV_MISMATCH, EV_NONFINITE, EV_NOT_LATER} <= events, events


def test_a_fused_tick_that_does_not_fit_the_kernels_falls_back_loudly(table, monkeypatch):
    """A kernel whose arguments changed under the fused tick (refused at dispatch): a warning, then the batch way,
    the same records."""
    import premonitor.monitor.monitor as monitor_module
    obstacles = ObstacleSet((square(30.0, 0.0, 20.0, "a"), square(-40.0, 10.0, 10.0, "b")))
    fused, reference = _pair(table, obstacles)
    ticks = _ticks(1, n=30)
    for row in ticks[:10]:
        args = (row["t"], row["x"], row["y"], row["vx"], row["vy"], row["sp"], row["sv"])
        _assert_same(fused.update(*args), reference.update(*args))
    assert fused._fused is not None

    def changed(*args):
        raise TypeError("missing a required argument: 'new'")
    monkeypatch.setattr(monitor_module, "reach_tick", changed)
    with pytest.warns(RuntimeWarning, match="fused reach tick does not fit"):
        for row in ticks[10:]:
            args = (row["t"], row["x"], row["y"], row["vx"], row["vy"], row["sp"], row["sv"])
            _assert_same(fused.update(*args), reference.update(*args))
    assert fused._fused is None


def test_reach_tick_cache_key_follows_the_sources_it_compiles_in(tmp_path, monkeypatch):
    """numba checks only tick.py's time stamp before loading reach_tick's cached code; the fingerprint of the
    kernels' sources is a closure constant of reach_tick (in numba's cache key), and an edit changes it."""
    from pathlib import Path
    import premonitor.monitor.tick as tick
    before = tick._sources_fingerprint()
    assert [c.cell_contents for c in tick.reach_tick.py_func.__closure__] == [before]
    edited = tmp_path / "kernels.py"
    edited.write_bytes(Path(tick._kernels_module.__file__).read_bytes() + b"\n# edited\n")
    monkeypatch.setattr(tick._kernels_module, "__file__", str(edited))
    assert tick._sources_fingerprint() != before

"""Alert levels, time to violation, persistence and hold (premonitor.monitor.alerts)."""

import json

import numpy as np
import pytest

from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.monitor.alerts import AlertConfig, AlertTracker, raw_levels, time_to_violation
from premonitor.monitor.factory import MonitorSettings, build_monitor
from test_fleet import _obstacles as _fleet_obstacles, _scenario, table, table_path  # noqa: F401 (fixtures)


def test_raw_levels_pick_the_shortest_horizon_reaching_theta():
    steps = AlertConfig().steps((2.0, 4.0, 6.0), 0.4)
    assert steps.tolist() == [15, 10, 5]
    n = 15
    bounds = np.zeros((4, n, 1))
    bounds[1, 14:] = 0.96          # reaches theta only at 6 s: preventive
    bounds[2, 9:] = 0.96           # at 4 s: corrective
    bounds[3, 4:] = 0.96           # at 2 s: warning
    bounds[0, :] = 0.94            # never
    assert raw_levels(bounds, steps, 0.95)[:, 0].tolist() == [0, 1, 2, 3]
    # fewer horizons give the most urgent levels: (4, 2) s -> corrective, warning
    steps2 = AlertConfig(horizons=(4.0, 2.0)).steps((2.0, 4.0, 6.0), 0.4)
    assert steps2.tolist() == [0, 10, 5]
    assert raw_levels(bounds, steps2, 0.95)[:, 0].tolist() == [0, 0, 2, 3]
    # NaN never reaches theta (the monitor masks unknown ticks itself)
    assert raw_levels(np.full((1, n, 1), np.nan), steps, 0.95).tolist() == [[0]]


def test_time_to_violation_is_the_first_step_reaching_theta():
    within = np.zeros((3, 15, 2))
    within[0, 6:, 0] = 0.99                          # step 7 -> 2.8 s
    within[1, :, 1] = np.linspace(0.1, 0.97, 15)     # first >= 0.95 at the last step
    ttv = time_to_violation(within, 0.4, 0.95)
    assert ttv[0, 0] == pytest.approx(2.8)
    assert ttv[1, 1] == pytest.approx(6.0)
    assert np.isnan(ttv[0, 1]) and np.isnan(ttv[2]).all()


def test_config_is_checked():
    with pytest.raises(ValueError):
        AlertConfig(horizons=(2.0, 4.0))          # not longest first
    with pytest.raises(ValueError):
        AlertConfig(raise_m=3, raise_n=2)
    with pytest.raises(ValueError):
        AlertConfig(hold_s=-1.0)
    with pytest.raises(ValueError):
        AlertConfig(question="maybe")
    with pytest.raises(ValueError):
        AlertConfig(horizons=(8.0, 4.0, 2.0)).resolved((2.0, 4.0, 6.0))
    with pytest.raises(ValueError):
        AlertConfig(horizons=(1.0,)).steps((2.0,), 0.4)   # 2.5 steps


def _run(tracker, raws, dt=0.4, predicted=None):
    out = []
    for i, raw in enumerate(raws):
        p = True if predicted is None else predicted[i]
        out.append(int(tracker.update(np.array([i * dt]), np.array([[raw]], np.int8), np.array([p]))[0, 0]))
    return out


def test_m_of_n_raises_and_hold_lowers():
    tracker = AlertTracker(AlertConfig(raise_m=2, raise_n=3, hold_s=2.0), 1, 1)
    # a single-tick blip is not confirmed; two of three are
    levels = _run(tracker, [3, 0, 0, 0, 3, 0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0])
    assert levels[:4] == [0, 0, 0, 0]
    assert levels[6] == 3                          # 3, 0, 3 in the window
    # confirmed at t = 2.4 (and 2.8: window 0,3,0 has only one): held until 2.4 + 2 s
    assert levels[7:11] == [3, 3, 3, 3]            # t = 2.8 .. 4.0
    assert levels[11] == 0                         # t = 4.4 >= 2.4 + 2.0
    assert max(levels[11:]) == 0


def test_no_persistence_follows_raw_levels():
    tracker = AlertTracker(AlertConfig(raise_m=1, raise_n=1, hold_s=0.0), 1, 1)
    raws = [0, 1, 3, 2, 0, 3, 0]
    assert _run(tracker, raws) == raws


def test_lowering_goes_through_held_levels():
    tracker = AlertTracker(AlertConfig(raise_m=1, raise_n=1, hold_s=1.0), 1, 1)
    levels = _run(tracker, [3, 2, 2, 2, 0, 0, 0, 0], dt=0.5)
    # warning confirmed at t=0, held while less than 1 s old; corrective confirmed up to t=1.5, held to 2.5
    assert levels == [3, 3, 2, 2, 2, 0, 0, 0]


def test_ticks_without_prediction_never_lower():
    tracker = AlertTracker(AlertConfig(raise_m=1, raise_n=1, hold_s=1.0), 1, 1)
    levels = _run(tracker, [2, 0, 0, 0, 0, 0, 0, 0], dt=0.5,
                  predicted=[True, False, False, False, False, True, True, True])
    # unknown ticks at 0.5..2.0 keep corrective and restart its hold; lowered 1 s after the last one
    assert levels == [2, 2, 2, 2, 2, 2, 0, 0]


def test_batch_vehicles_are_independent():
    tracker = AlertTracker(AlertConfig(raise_m=2, raise_n=3, hold_s=0.0), 3, 2)
    raw = np.array([[3, 0], [1, 1], [0, 2]], np.int8)
    for k in range(2):
        out = tracker.update(np.full(3, 0.4 * k), raw, np.array([True, True, False]))
    assert out.tolist() == [[3, 0], [1, 1], [0, 0]]
    tracker.reset(np.array([0]))
    assert tracker.level.tolist() == [[0, 0], [1, 1], [0, 0]]


def _straight_track(n=40, speed=15.0):
    from premonitor.io.track import Track
    t = np.arange(n) * 0.4
    return Track(t, speed * t, np.zeros(n), np.full(n, speed), np.zeros(n))


def test_monitor_reports_alerts_and_time_to_violation():
    # obstacle 60 m ahead on the path of a vehicle at 15 m/s: 4 s away at t = 0
    track = _straight_track()
    obstacles = ObstacleSet((square(60.0, 0.0, 4.0, "ahead"), square(60.0, 200.0, 4.0, "far")))
    settings = MonitorSettings(method="sampling", samples_per_point=10, grid_points=7)
    monitor = build_monitor(obstacles, settings)
    results = monitor.replay(track)
    record = results[3].to_dict()
    assert set(record) >= {"alert", "alert_raw", "time_to_violation_s"}
    assert len(record["alert"]) == 2 and record["alert"][1] == "none"
    for r in results:
        assert r.time_to_violation is not None
        assert np.isnan(r.time_to_violation[1])
        # the within-horizon bounds at the monitor's horizons are rows of the per-step bounds
        assert np.array_equal(r.within_steps[np.array(monitor.steps) - 1], r.probability_within)
        ttv = r.time_to_violation[0]
        if np.isfinite(ttv):
            # the distance left divided by speed is about the time to violation (entry at x = 58)
            assert abs(ttv - (58.0 - 15.0 * r.t) / 15.0) <= 0.8
    raws = [int(r.alert_raw[0]) for r in results]
    assert max(raws) == 3                      # warning before it passes through
    first_warning = next(i for i, v in enumerate(raws) if v == 3)
    # 2 of 3: reported one tick after the first raw warning at the latest, never before it
    shown = [int(r.alert[0]) for r in results]
    assert shown.index(3) in (first_warning, first_warning + 1)
    json.dumps(record)


def test_monitor_skipped_tick_keeps_the_level():
    track = _straight_track(12)
    obstacles = ObstacleSet((square(60.0, 0.0, 4.0, "ahead"),))
    monitor = build_monitor(obstacles, MonitorSettings(method="sampling", samples_per_point=10, grid_points=7))
    results = [monitor.update(track.t[i], track.x[i], track.y[i], track.vx[i], track.vy[i]) for i in range(8)]
    level = int(results[-1].alert[0])
    assert level > 0
    skipped = monitor.update(track.t[7], track.x[7], track.y[7], track.vx[7], track.vy[7])   # repeated timestamp
    assert skipped.status.value == "SKIPPED"
    d = skipped.to_dict()
    assert d["alert_raw"] is None and d["time_to_violation_s"] is None
    assert int(skipped.alert[0]) == level


def test_escalation_of_a_standing_alert_is_immediate():
    raws = [1, 1, 3, 3, 0]
    with_escalation = _run(AlertTracker(AlertConfig(raise_m=2, raise_n=3, hold_s=0.0), 1, 1), raws)
    without = _run(AlertTracker(AlertConfig(raise_m=2, raise_n=3, hold_s=0.0, escalate=False), 1, 1), raws)
    assert with_escalation[:4] == [0, 1, 3, 3]
    assert without[:4] == [0, 1, 1, 3]
    # out of a quiet sky persistence still applies
    assert _run(AlertTracker(AlertConfig(hold_s=0.0), 1, 1), [3, 0, 0])[0] == 0


def _reference_levels(raws, predicted, times, m, n, hold, escalate):
    """The rules of premonitor.monitor.alerts written out for one vehicle and obstacle."""
    window, last, shown, out = [], {1: -np.inf, 2: -np.inf, 3: -np.inf}, 0, []
    for raw, pred, t in zip(raws, predicted, times):
        if pred:
            window = (window + [raw])[-n:]
        kept = 0
        for lv in (1, 2, 3):
            if pred:
                support = sum(r >= lv for r in window) >= m or (escalate and shown > 0 and raw >= lv)
            else:
                support = shown >= lv
            if support:
                last[lv] = max(last[lv], t)
            if support or t - last[lv] < hold:
                kept = lv
        shown = kept
        out.append(shown)
    return out


@pytest.mark.parametrize("m, n, hold, escalate", [(2, 3, 2.0, True), (2, 3, 1.0, False), (1, 1, 0.0, True),
                                                  (3, 5, 0.8, True)])
def test_batch_tracker_matches_the_rules_written_out(m, n, hold, escalate):
    rng = np.random.default_rng(7)
    steps, n_v, n_o = 60, 3, 4
    raws = rng.choice(4, size=(steps, n_v, n_o), p=[0.5, 0.2, 0.15, 0.15]).astype(np.int8)
    predicted = rng.random((steps, n_v)) > 0.15
    times = np.cumsum(rng.choice([0.2, 0.4, 1.0], size=(steps, n_v)), axis=0)
    tracker = AlertTracker(AlertConfig(raise_m=m, raise_n=n, hold_s=hold, escalate=escalate), n_v, n_o)
    got = np.stack([tracker.update(times[k], raws[k], predicted[k]) for k in range(steps)])
    for v in range(n_v):
        for o in range(n_o):
            want = _reference_levels(raws[:, v, o], predicted[:, v], times[:, v], m, n, hold, escalate)
            assert got[:, v, o].tolist() == want


def _fleet_and_singles(fleet, singles, data):
    """Feed ``data`` tick by tick to ``fleet`` and to one single monitor per vehicle; yield (fleet's, single's)."""
    for i in range(data["t"].shape[0]):
        row = {k: a[i] for k, a in data.items()}
        tick = fleet.update(row["t"], row["x"], row["y"], row["vx"], row["vy"], row["sp"], row["sv"])
        for j, m in enumerate(singles):
            r = m.update(row["t"][j], row["x"][j], row["y"][j], row["vx"][j], row["vy"][j], row["sp"][j],
                         row["sv"][j])
            yield tick.tick_result(j), r


def test_fleet_alert_levels_equal_single_monitors(table):
    """The fleet's alert levels are the single monitors' (within question, same persistence)."""
    from premonitor.fleet import FleetConfig, FleetMonitor, single_monitor
    rng = np.random.default_rng(1)
    obstacles = _fleet_obstacles(rng)
    config = FleetConfig()
    data = _scenario(v=12)              # every special vehicle (0-7) and four plain ones; one single monitor each
    v = data["t"].shape[1]
    fleet = FleetMonitor(table, obstacles, config, vehicles=v)
    singles = [single_monitor(table, obstacles, config) for _ in range(v)]
    raised = 0
    for f, r in _fleet_and_singles(fleet, singles, data):
        np.testing.assert_array_equal(f.alert, r.alert)
        if r.alert_raw is None:
            assert f.alert_raw is None
        else:
            np.testing.assert_array_equal(f.alert_raw, r.alert_raw)
        raised += int(np.count_nonzero(r.alert))
    assert raised > 20
    # a removed and re-added vehicle starts with no alert
    fleet.remove([0])
    fleet.add(["new"])
    assert not fleet._alerts.level[fleet.slot("new")].any()
    # alert horizons need not be fleet horizons (the fleet answers every step, as the single monitor), for
    # either question
    for question in ("within", "at"):
        config = FleetConfig(horizons=(2.0, 6.0), alerts=AlertConfig(horizons=(4.0, 2.0), question=question))
        fleet = FleetMonitor(table, obstacles, config, vehicles=v)
        singles = [single_monitor(table, obstacles, config) for _ in range(v)]
        shown = 0
        for f, r in _fleet_and_singles(fleet, singles, data):
            np.testing.assert_array_equal(f.alert, r.alert)
            if r.time_to_violation is not None:
                np.testing.assert_array_equal(f.time_to_violation, r.time_to_violation)
            shown += int(np.count_nonzero(r.alert == 2))
        assert shown > 0, question                       # the 4 s (corrective) level is used


@pytest.mark.parametrize("options, words", [
    (["--alert-persistence", "3/2"], "1 <= M <= N"),
    (["--alert-persistence", "two"], "M/N"),
    (["--alert-hold", "-1"], "hold"),
    (["--alert-horizons", "8,4,2"], "longer than the monitor's longest horizon"),
    (["--alert-horizons", "2,4"], "decreasing"),
])
def test_cli_alert_options_are_checked(tmp_path, capsys, options, words):
    from premonitor.cli.main import main
    track = tmp_path / "t.csv"
    track.write_text("t,x,y,vx,vy\n0,0,0,15,0\n0.4,6,0,15,0\n")
    obstacles = tmp_path / "o.toml"
    obstacles.write_text('[[obstacle]]\nxmin = 50\nxmax = 55\nymin = -2\nymax = 2\n')
    assert main(["replay", str(track), "--obstacles", str(obstacles), "--samples", "5", *options]) == 2
    assert words in capsys.readouterr().err


def test_cli_alert_options_take_effect(tmp_path, capsys):
    from premonitor.cli.main import main
    track = tmp_path / "t.csv"
    track.write_text("t,x,y,vx,vy\n" + "".join(f"{0.4 * i},{6.0 * i},0,15,0\n" for i in range(12)))
    obstacles = tmp_path / "o.toml"
    obstacles.write_text('[[obstacle]]\nxmin = 50\nxmax = 55\nymin = -2\nymax = 2\n')
    out = {}
    for name, options in (("default", []), ("raw", ["--alert-persistence", "1/1", "--alert-hold", "0"]),
                          ("two", ["--alert-horizons", "4,2"])):
        path = tmp_path / f"{name}.jsonl"
        assert main(["replay", str(track), "--obstacles", str(obstacles), "--samples", "10", "--jsonl", str(path),
                     *options]) == 0
        out[name] = [json.loads(line) for line in path.read_text().splitlines()]
    raw = [r["alert"][0] for r in out["raw"]]
    assert raw == [r["alert_raw"][0] for r in out["raw"]]          # 1/1 and no hold: shown = raw
    first_raw = next(i for i, v in enumerate(raw) if v != "none")    # 50 m ahead at 15 m/s
    shown = [r["alert"][0] for r in out["default"]]
    assert shown[:first_raw + 1] == ["none"] * (first_raw + 1)       # 2 of 3: one tick later
    assert shown[first_raw + 1] != "none"
    assert "preventive" not in {r["alert_raw"][0] for r in out["two"]}   # 4 s corrective, 2 s warning only


def test_time_to_violation_is_the_first_step_when_bounds_are_not_monotone():
    """Bounds that cross theta, fall back and cross again: the earliest crossing, as a per-obstacle scan."""
    rng = np.random.default_rng(3)
    within = rng.uniform(size=(40, 15, 7))
    within[rng.uniform(size=within.shape) < 0.05] = np.nan
    ttv = time_to_violation(within, 0.4, 0.9)
    for v in range(40):
        for o in range(7):
            hits = [n for n in range(15) if within[v, n, o] >= 0.9]
            if hits:
                assert ttv[v, o] == (hits[0] + 1) * 0.4
            else:
                assert np.isnan(ttv[v, o])
    assert np.isfinite(ttv).any() and np.isnan(ttv).any()

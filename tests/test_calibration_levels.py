"""``calibrate --levels auto``: the graded table's levels chosen on inner held-out training flights only."""

from __future__ import annotations

import numpy as np
import pytest

from premonitor.io.resample import resample
from premonitor.models.calibration import fit, flight_steps, window_deviations
from premonitor.models.fixedwing import FixedWingParameters
from premonitor.models.levels import choose_levels, obstacle_hits, partial_auc, refuted_levels, surrogate_boxes
from test_calibration import synthetic_flight

GRID = np.linspace(-0.6, 0.6, 21)
LIMITS = FixedWingParameters(velocity_disturbance=0.0)


def _flights(seeds, seconds=300.0, **kw):
    return [flight_steps(resample(synthetic_flight(s, seconds=seconds, sigma_p=0.05, sigma_v=0.02, **kw)[0], 0.4), 0.4,
                         name=f"synthetic-{s}") for s in seeds]


@pytest.fixture(scope="module")
def training():
    return _flights(range(50, 55))


def test_partial_auc_of_known_curves():
    assert partial_auc([1.0, 1.0], [0.0, 0.0]) == pytest.approx(1.0)      # perfect ranking
    assert partial_auc([0.0, 0.0], [1.0, 1.0]) == pytest.approx(0.0)
    assert partial_auc([0.5] * 3, [0.5] * 4) == pytest.approx(0.25)        # all tied: the diagonal, area 1/8 of 1/2
    # scores 1 for half the positives and a quarter of the negatives, else 0:
    # curve (0, 0) -> (0.25, 0.5) -> (1, 1), at 0.5 false alarms recall 2/3
    pos, neg = [1, 1, 0, 0], [1, 0, 0, 0]
    assert partial_auc(pos, neg, cap=0.5) == pytest.approx((0.25 * 0.5 / 2 + 0.25 * (0.5 + 2 / 3) / 2) / 0.5)


def test_refuted_levels():
    # 300 of 1000 held-out windows left a level that claims 0.2 (refuted), 210 of 1000 one that claims 0.2 (not)
    assert refuted_levels((0.8, 0.9), (300, 210), 1000, (0.2, 0.2)) == (0.8,)
    assert refuted_levels((0.5,), (480, ), 1000, (0.5,)) == ()


def test_surrogate_sets_nest_and_hold_a_path_inside_the_bands(training):
    win = window_deviations(training[0], GRID, 15)
    narrow = fit(training, GRID, 15, 0.5, LIMITS).parameters
    wide = fit(training, GRID, 15, 0.95, LIMITS).parameters
    b_n, b_w = surrogate_boxes(win, narrow, 0.4), surrogate_boxes(win, wide, 0.4)
    assert np.all(b_w[0] <= b_n[0] + 1e-9) and np.all(b_w[1] >= b_n[1] - 1e-9)     # along
    assert np.all(b_w[2] <= b_n[2] + 1e-9) and np.all(b_w[3] >= b_n[3] - 1e-9)     # lateral
    pos, neg = obstacle_hits(win, wide, 0.4, [5, 10, 15])
    steady = win.steady(wide, 0.4)
    # a window inside the level's bands has its true position in the surrogate set: its COLLISION obstacle meets it
    for s, n in enumerate([5, 10, 15]):
        assert np.all(pos[s][steady[:, n - 1]])
    # the obstacles 200 m beside the true position at 2 s are out of reach of every steady set
    assert not neg[0].reshape(win.count, 2, 6)[:, :, -1].any()
    assert pos.mean() > neg.mean()


def test_choice_is_deterministic_a_function_of_the_flights_given_and_the_best_admissible(training):
    a = choose_levels(training, GRID, 15, LIMITS, pool=(0.3, 0.5, 0.7, 0.9), count=2, folds=5)
    b = choose_levels(list(training), GRID, 15, LIMITS, pool=(0.9, 0.7, 0.5, 0.3), count=2, folds=5)
    assert a == b and len(a.candidates) == 6 + 4 and a.windows > 500       # six pairs and the four single levels
    admissible = [c for c in a.candidates if not c.refuted] or list(a.candidates)
    within = [c for c in admissible if c.worst_missed <= a.miss_target]
    assert a.constraint_met == bool(within)
    assert a.levels == (max(within, key=lambda c: round(c.score, 9)) if within else
                        min(admissible, key=lambda c: (round(c.worst_missed, 9), -round(c.score, 9)))).levels
    # exchangeable synthetic flights: each level's inner held-out exceedance is near its stated q
    for c in a.candidates:
        for q, left in zip(c.probabilities, c.held_out_left):
            assert abs(q - left) < 0.12
    # the choice depends on the flights it is given (and only on them): other training flights, other scores
    other = choose_levels(_flights(range(70, 75), roll_rate=60.0, bank_max=45.0), GRID, 15, LIMITS,
                          pool=(0.3, 0.5, 0.7, 0.9), count=2, folds=5)
    assert [c.score for c in other.candidates] != [c.score for c in a.candidates]


def test_choose_levels_refuses_bad_arguments(training):
    with pytest.raises(ValueError, match="count"):
        choose_levels(training, GRID, 15, LIMITS, pool=(0.5, 0.9), count=3)
    with pytest.raises(ValueError, match="two inner folds"):
        choose_levels(training[:1], GRID, 15, LIMITS, pool=(0.5, 0.9), count=1, folds=1)


def test_calibrate_cli_levels_auto_writes_the_chosen_levels(tmp_path, capsys):
    from premonitor.cli.main import main
    from premonitor.evaluation.protocol import load_tracks
    from premonitor.io.track import write_track
    from premonitor.table.spec import TableSpec
    paths = []
    for seed in range(4):
        track, _ = synthetic_flight(80 + seed, seconds=300, sigma_p=0.05, sigma_v=0.02, dt=0.2)
        write_track(track, tmp_path / f"flight{seed}.csv")
        paths.append(tmp_path / f"flight{seed}.csv")
    out = tmp_path / "spec.toml"
    args = ["calibrate", "--data", *map(str, paths), "--out", str(out), "--folds", "4", "--levels", "auto",
            "--level-pool", "0.4,0.6,0.8,0.95", "--level-count", "2"]
    assert main(args) == 0
    text = capsys.readouterr().out
    spec = TableSpec.from_toml(out)
    # what the CLI chose is what choose_levels gives on exactly the --data flights
    flights = [flight_steps(t, 0.4, name=str(p)) for t, p in zip(load_tracks(paths, 0.4, "auto"), paths)]
    grid = spec.input_grid().points[:, 0]
    choice = choose_levels(flights, grid, 15, FixedWingParameters(bank_limit=50.0, roll_rate=70.0,
                                                                  velocity_disturbance=0.0),
                           pool=(0.4, 0.6, 0.8, 0.95), count=2, folds=4)
    assert spec.steady_levels == choice.levels and len(spec.steady_levels) == 2
    assert f"chosen: {', '.join(f'{v:g}' for v in choice.levels)}" in text and "criterion" in text
    assert main(args) == 0 and TableSpec.from_toml(out) == spec                 # deterministic
    capsys.readouterr()
    # --level-pool without --levels auto, and a count above the pool, are one-line errors
    assert main(["calibrate", "--data", *map(str, paths), "--out", str(out), "--level-pool", "0.5,0.9"]) == 2
    assert main(args[:-1] + ["5"]) == 2
    # the constraint's options: only with --levels auto, checked, and passed through (a target nothing meets)
    assert main(["calibrate", "--data", *map(str, paths), "--out", str(out), "--miss-target", "0.1"]) == 2
    assert main(args + ["--alarm-threshold", "1.5"]) == 2
    capsys.readouterr()
    assert main(args + ["--miss-target", "0", "--alarm-threshold", "1"]) == 0
    text = capsys.readouterr().out
    strict = choose_levels(flights, grid, 15, FixedWingParameters(bank_limit=50.0, roll_rate=70.0,
                                                                  velocity_disturbance=0.0),
                           pool=(0.4, 0.6, 0.8, 0.95), count=2, folds=4, miss_target=0.0, threshold=1.0)
    assert TableSpec.from_toml(out).steady_levels == strict.levels
    assert ("none meets the missed-collision target" in text) == (not strict.constraint_met)


def test_one_flight_is_split_into_time_blocks(training):
    from premonitor.models.levels import split_flight
    one = training[0]
    blocks = split_flight(one, 4)
    assert len(blocks) == 4 and sum(b.speed.size for b in blocks) == one.speed.size
    assert all(b.turn_rate.size == b.speed.size - 1 and b.roll_rate.size == b.speed.size - 2 for b in blocks)
    assert np.array_equal(np.concatenate([b.speed for b in blocks]), one.speed)
    choice = choose_levels([one], GRID, 15, LIMITS, pool=(0.5, 0.9), count=1, folds=4)
    assert choice.blocks and choice.folds == 4 and choice.levels in ((0.5,), (0.9,))


def test_when_every_candidate_is_refused_the_best_of_all_is_chosen(training, monkeypatch):
    import premonitor.models.levels as levels
    free = choose_levels(training, GRID, 15, LIMITS, pool=(0.3, 0.6, 0.9), count=1, folds=5, miss_target=1.0)
    monkeypatch.setattr(levels, "refuted_levels", lambda lv, *a: tuple(lv))
    refused = choose_levels(training, GRID, 15, LIMITS, pool=(0.3, 0.6, 0.9), count=1, folds=5, miss_target=1.0)
    assert refused.all_refuted and not free.all_refuted
    assert refused.levels == max(refused.candidates, key=lambda c: round(c.score, 9)).levels
    # only the refusal flag changed: the scores are the same
    assert [c.score for c in refused.candidates] == [c.score for c in free.candidates]


def test_missed_rate_at_the_threshold_is_the_bound_below_it(training):
    """A single level's bound is 1 where its set meets the obstacle and q elsewhere: with q below the threshold its
    missed rate is the fraction of COLLISION obstacles its set misses, so wider levels (nested sets) miss fewer;
    at a threshold at or below every q nothing is missed."""
    choice = choose_levels(training, GRID, 15, LIMITS, pool=(0.3, 0.6, 0.9), count=2, folds=5, miss_target=1.0)
    single = {c.levels[0]: c for c in choice.candidates if len(c.levels) == 1}
    assert sorted(single) == [0.3, 0.6, 0.9] and len(choice.candidates) == 3 + 3
    assert all(len(c.missed) == 3 for c in choice.candidates)
    for s in range(3):
        assert single[0.3].missed[s] >= single[0.6].missed[s] >= single[0.9].missed[s]
    assert single[0.3].worst_missed > single[0.9].worst_missed
    # a graded pair alarms at 0.95 only where a piece whose bound reaches 0.95 meets: with q_1 < 0.95 that is its
    # innermost level, so the pair misses what its innermost level alone misses
    pair = next(c for c in choice.candidates if c.levels == (0.3, 0.9))
    assert pair.probabilities[0] < 0.95 and pair.missed == single[0.3].missed
    low = choose_levels(training, GRID, 15, LIMITS, pool=(0.3, 0.6, 0.9), count=2, folds=5, miss_target=1.0,
                        threshold=min(c.probabilities[-1] for c in choice.candidates) * 0.99)
    assert all(c.worst_missed == 0.0 for c in low.candidates)


def test_the_miss_constraint_changes_the_choice(training):
    """Built for it: the best-area candidate misses more than the target, so the constraint moves the choice to the
    best area among those within it; with a target below every candidate, the smallest worst miss is taken."""
    kw = dict(pool=(0.3, 0.6, 0.9), count=2, folds=5)
    free = choose_levels(training, GRID, 15, LIMITS, miss_target=1.0, **kw)
    kept = [c for c in free.candidates if not c.refuted] or list(free.candidates)
    best = max(kept, key=lambda c: round(c.score, 9))
    assert free.levels == best.levels and free.constraint_met
    lowest = min(c.worst_missed for c in kept)
    assert best.worst_missed > lowest                       # the case: the area's choice misses more
    target = (best.worst_missed + lowest) / 2
    held = choose_levels(training, GRID, 15, LIMITS, miss_target=target, **kw)
    within = [c for c in kept if c.worst_missed <= target]
    assert held.constraint_met and held.levels != free.levels
    assert held.levels == max(within, key=lambda c: round(c.score, 9)).levels
    assert [c.score for c in held.candidates] == [c.score for c in free.candidates]      # only the choice moved
    none = choose_levels(training, GRID, 15, LIMITS, miss_target=lowest / 2, **kw) if lowest > 0 else None
    if none is not None:
        assert not none.constraint_met
        assert none.levels == min(kept, key=lambda c: (round(c.worst_missed, 9), -round(c.score, 9))).levels
    # deterministic, and a function of the flights given only
    assert choose_levels(list(training), GRID, 15, LIMITS, miss_target=target, **kw) == held
    with pytest.raises(ValueError, match="threshold"):
        choose_levels(training, GRID, 15, LIMITS, threshold=0.0, **kw)

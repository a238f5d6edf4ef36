"""Scoring of the extended evaluation on small synthetic cases with known answers."""

import math

import numpy as np
import pytest

from premonitor.evaluation.scoring import (ScoreSet, encounter_metrics, operating_point_rows, rates, reliability_rows,
                                           soc_rows, wilson_lower)
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.models.ct import CoordinatedTurn
from premonitor.prediction.baselines import (ConstantTurnPredictor, ConstantVelocityPredictor, DiscPredictor,
                                             conformal_quantile, point_polygon_distance)


def scoreset(truth, prob=None, clearance=None, horizons=(2.0,), folds=None):
    truth = np.asarray(truth, dtype=bool)
    n = len(truth)
    s = ScoreSet(tuple(horizons), np.zeros(n, dtype=int), np.zeros(n, dtype=int),
                 np.zeros(n, dtype=int) if folds is None else np.asarray(folds), np.arange(n), np.zeros(n, dtype=int),
                 np.full(n, "straight", dtype=object), {"at_horizon": truth, "within_horizon": truth},
                 horizon_steps=(5,))
    for name, p in (prob or {}).items():
        s.probability[name] = {"at_horizon": np.asarray(p, float), "within_horizon": np.asarray(p, float)}
    for name, c in (clearance or {}).items():
        s.clearance[name] = {"at_horizon": np.asarray(c, float), "within_horizon": np.asarray(c, float)}
    return s


def test_wilson_lower_known_values():
    assert wilson_lower(0, 10) == 0.0
    assert wilson_lower(5, 10) == pytest.approx(0.2366, abs=1e-4)      # textbook 95 % Wilson interval
    assert wilson_lower(10, 10) == pytest.approx(0.7225, abs=1e-4)
    assert wilson_lower(3, 0) == 0.0


def test_reliability_right_and_wrong_by_construction():
    rng = np.random.default_rng(0)
    truth = rng.random(2000) < 0.3
    right = np.where(truth, 1.0, 0.0)            # a perfect figure: every bin holds
    wrong = np.where(truth, 0.0, 1.0)            # collisions at figure 0: the zero bin is broken
    s = scoreset(truth, {"right": right, "wrong": wrong})
    rows_r = reliability_rows(s, "right")
    assert all(r["bound_holds"] for r in rows_r if r["n"])
    zero = next(r for r in rows_r if r["bin_high"] == 0.0)
    assert zero["n"] == int((~truth).sum()) and zero["collisions"] == 0
    rows_w = reliability_rows(s, "wrong")
    zero_w = next(r for r in rows_w if r["bin_high"] == 0.0)
    assert zero_w["collisions"] == int(truth.sum()) and zero_w["frequency"] == 1.0
    assert zero_w["bound_holds"] is False
    top = next(r for r in rows_w if r["bin_high"] == 1.0)
    assert top["collisions"] == 0 and top["bound_holds"] is True   # an over-estimate is still an upper bound


def test_reliability_calibrated_figure_holds_and_nan_is_left_out():
    rng = np.random.default_rng(1)
    p = rng.random(20000)
    truth = rng.random(20000) < p               # frequency = p exactly in expectation: upper edges hold
    p[:10] = np.nan
    rows = reliability_rows(scoreset(truth, {"m": p}), "m")
    assert sum(r["n"] for r in rows) == 20000 - 10
    assert all(r["bound_holds"] for r in rows if r["n"])


def test_reliability_bins_hold_every_finite_figure_once():
    # a bound summed from posterior weights can come out a rounding above 1 (or, for another
    # method, anywhere above the last edge): it belongs to the last bin, not to none
    truth = np.array([True, False, True, False, True, False])
    p = np.array([1.0, 1.0 + 2.0 ** -52, np.nextafter(1.0, 2.0), 0.97, 0.0, 3.0])
    rows = reliability_rows(scoreset(truth, {"m": p}), "m")
    assert sum(r["n"] for r in rows) == len(p)
    top = next(r for r in rows if r["bin_high"] == 1.0)
    assert top["n"] == 5 and top["collisions"] == 2 and top["bound_holds"] is True
    zero = next(r for r in rows if r["bin_high"] == 0.0)
    assert zero["n"] == 1 and zero["collisions"] == 1 and zero["bound_holds"] is False


def test_rates_and_operating_point_count_unknown_as_alarm():
    truth = [True, True, True, False, False, False, False]
    p = [1.0, 0.5, np.nan, 0.99, 0.0, np.nan, 0.2]
    r = rates(np.array(p) >= 0.95, truth)
    assert r["recall"] == pytest.approx(1 / 3) and r["false_alarm_rate"] == pytest.approx(1 / 4)
    op = operating_point_rows(scoreset(truth, {"m": p}), "m", 0.95)
    at = next(o for o in op if o["question"] == "at_horizon")
    assert at["missed"] == 1 and at["alarmed_collisions"] == 2     # NaN on a collision: alarmed
    assert at["false_alarms"] == 2 and at["unknown"] == 2


def test_soc_probability_curve_known_points():
    truth = [True, True, False, False]
    p = [0.9, 0.4, 0.6, 0.1]
    rows = soc_rows(scoreset(truth, {"m": p}), "m", "probability", "x", extra_params=(0.95,))
    by = {r["parameter"]: (r["recall"], r["false_alarm_rate"]) for r in rows if r["question"] == "at_horizon"}
    assert by[0.0] == (1.0, 1.0)
    assert by[0.4] == (1.0, 0.5)
    assert by[0.6] == (0.5, 0.5)
    assert by[0.9] == (0.5, 0.0)
    assert by[0.95] == (0.0, 0.0)
    assert by[math.inf] == (0.0, 0.0)                # never alarming is a point of every curve
    p_nan = [0.9, np.nan, 0.6, 0.1]                  # ... unless a prediction is missing: that always alarms
    rows = soc_rows(scoreset(truth, {"m": p_nan}), "m", "probability", "x")
    assert {r["parameter"]: r["recall"] for r in rows if r["question"] == "at_horizon"}[math.inf] == 0.5


def test_soc_margin_curve_known_points():
    truth = [True, True, False, False]
    clearance = [0.0, 3.0, 1.0, 30.0]
    rows = soc_rows(scoreset(truth, clearance={"g": clearance}), "g", "margin", "x")
    by = {r["parameter"]: (r["recall"], r["false_alarm_rate"]) for r in rows if r["question"] == "at_horizon"}
    assert by[0.0] == (0.5, 0.0)
    assert by[1.0] == (0.5, 0.5)
    assert by[5.0] == (1.0, 0.5)
    assert by[50.0] == (1.0, 1.0)


def test_soc_conformal_uses_each_folds_margin():
    truth = [True, True, False, False]
    clearance = [2.0, 2.0, 2.0, 2.0]
    folds = [0, 1, 0, 1]

    def margin(fold, alpha):                     # fold 0 wide, fold 1 narrow
        return ({5: 3.0 if fold == 0 else 1.0}, {5: 3.0 if fold == 0 else 1.0})
    rows = soc_rows(scoreset(truth, clearance={"c": clearance}, folds=folds), "c", "conformal", "x",
                    conformal_margin=margin)
    assert all(r["recall"] == 0.5 and r["false_alarm_rate"] == 0.5 for r in rows)


def test_conformal_quantile_finite_sample():
    scores = np.arange(1.0, 20.0)                # n = 19
    assert conformal_quantile(scores, 0.05) == 19.0     # ceil(20 * 0.95) = 19th smallest
    assert conformal_quantile(scores, 0.1) == 18.0
    assert math.isinf(conformal_quantile(scores[:18], 0.05))   # too few rows for the level
    rng = np.random.default_rng(2)
    covered = []
    for _ in range(400):                         # exchangeable: coverage >= 1 - alpha on average
        cal, test = rng.exponential(size=50), rng.exponential()
        covered.append(test <= conformal_quantile(cal, 0.1))
    assert np.mean(covered) >= 0.87


def test_encounter_metrics_known_series():
    h = 0.4
    times = np.arange(10) * h                    # ticks 0..3.6 s, arrival at 4.0 s
    alarms = np.zeros((5, 10), dtype=bool)
    alarms[0, 2:] = True                         # warned 3.2 s ahead
    alarms[1, 8:] = True                         # warned 0.8 s ahead: late
    alarms[2, [1, 2, 5, 6, 9]] = True            # flickers off twice
    # encounter 3: never alarmed (missed); encounter 4: not reached but alarmed (nuisance)
    alarms[4, 4] = True
    m = encounter_metrics(alarms, np.tile(times, (5, 1)), np.full(5, 4.0), np.array([1, 1, 1, 1, 0], bool))
    assert m["encounters"] == 4 and m["missed"] == 1 and m["late"] == 1
    assert m["warning_time_median_s"] == pytest.approx(3.2)          # 3.2, 0.8, 3.6
    assert m["flicker_per_encounter"] == pytest.approx(2 / 4)
    assert m["never_reached"] == 1 and m["nuisance"] == 1 and m["nuisance_rate"] == 1.0


def test_encounter_padding_is_not_an_alarm():
    times = np.array([[0.0, 0.4, np.nan]])
    m = encounter_metrics(np.array([[False, False, True]]), times, np.array([1.0]), np.array([True]))
    assert m["missed"] == 1


# ------------------------------------------------------------------ baselines
def test_point_polygon_distance():
    sq = square(0.0, 0.0, 2.0).vertices[None]
    d = point_polygon_distance(np.array([[0.0, 0.0], [3.0, 0.0], [2.0, 2.0], [1.0, 1.0]]), sq)[:, 0]
    assert d == pytest.approx([0.0, 2.0, math.sqrt(2), 0.0])


def _state(x, y, vx, vy):
    return CoordinatedTurn().state_from_track(x, y, vx, vy)


def test_cv_right_on_a_straight_line_and_wrong_on_a_turn():
    model = CoordinatedTurn()
    cv = ConstantVelocityPredictor(model, 0.4, margin=0.0)
    grid, w = np.zeros((1, 1)), np.ones(1)
    true6 = square(90.0, 0.0, 5.0, "on path")         # 15 m/s east for 6 s
    beside = square(90.0, 10.0, 5.0, "beside")
    p = cv.predict(_state(0, 0, 15, 0), grid, w, ObstacleSet((true6, beside)), (15,))
    assert p.at_horizon[0].tolist() == [1.0, 0.0]
    # a vehicle in a 0.3 rad/s turn is far off the straight line after 6 s: CV misses it
    omega, v, t = 0.3, 15.0, 6.0
    turned = square(v / omega * math.sin(omega * t), v / omega * (1 - math.cos(omega * t)), 5.0)
    assert cv.predict(_state(0, 0, 15, 0), grid, w, ObstacleSet((turned,)), (15,)).at_horizon[0, 0] == 0.0
    ct = ConstantTurnPredictor(model, 0.4, margin=0.0)
    assert ct.predict(_state(0, 0, 15, 0), np.array([[omega]]), w, ObstacleSet((turned,)), (15,)).at_horizon[0, 0] \
        == 1.0
    at, within = ct.clearance(_state(0, 0, 15, 0), np.array([[omega]]), w, ObstacleSet((turned,)), (5, 15))
    assert at[1, 0] == 0.0 and within[1, 0] == 0.0 and at[0, 0] > 0


def test_ct_turn_rate_is_the_posterior_mean_and_margin_per_horizon():
    model = CoordinatedTurn()
    grid = np.array([[-0.2], [0.0], [0.2]])
    ct = ConstantTurnPredictor(model, 0.4, margin={5: 1.0, 10: 50.0})
    assert ct.turn_rate(grid, np.array([0.0, 0.25, 0.75])) == pytest.approx(0.15)
    far = square(0.0, 200.0, 5.0)
    p = ct.predict(_state(0, 0, 15, 0), grid, np.array([0, 1.0, 0]), ObstacleSet((square(30, 40, 5.0),)), (5, 10))
    assert p.at_horizon[:, 0].tolist() == [0.0, 1.0]   # 150 m east at 10 steps; 36 m away from the centre
    assert ct.predict(_state(0, 0, 15, 0), grid, np.array([0, 1.0, 0]), ObstacleSet((far,)), (5,)).at_horizon[0, 0] == 0


def test_disc_is_heading_free():
    disc = DiscPredictor(CoordinatedTurn(), 0.4, margin=0.0)
    behind = square(-25.0, 0.0, 2.0)                   # 24 m behind; 15 m/s x 2 s = 30 m disc
    ahead_far = square(40.0, 0.0, 2.0)
    p = disc.predict(_state(0, 0, 15, 0), np.zeros((1, 1)), np.ones(1), ObstacleSet((behind, ahead_far)), (5,))
    assert p.at_horizon[0].tolist() == [1.0, 0.0] and p.within_horizon[0].tolist() == [1.0, 0.0]


def test_baseline_unknown_on_nonfinite_state():
    cv = ConstantVelocityPredictor(CoordinatedTurn(), 0.4)
    p = cv.predict(_state(0, 0, np.nan, 0), np.zeros((1, 1)), np.ones(1), ObstacleSet((square(0, 0, 1),)), (5,))
    assert p.status.value == "unknown" and np.isnan(p.at_horizon).all()


def test_matched_rows_compare_on_the_same_curve_points():
    from premonitor.evaluation.extended import matched_rows
    op = [{"method": "reach", "horizon_s": 2.0, "question": "at_horizon", "fold": "all", "recall": 0.9,
           "false_alarm_rate": 0.2},
          {"method": "b", "horizon_s": 2.0, "question": "at_horizon", "fold": "all", "recall": 1.0,
           "false_alarm_rate": 0.5}]
    soc = [dict(method="reach", horizon_s=2.0, question="at_horizon", recall=rc, false_alarm_rate=fa)
           for rc, fa in ((0.9, 0.2), (0.95, 0.6), (1.0, 1.0))]
    soc += [dict(method="b", horizon_s=2.0, question="at_horizon", recall=rc, false_alarm_rate=fa)
            for rc, fa in ((0.9, 0.3), (1.0, 0.5))]
    (r,) = matched_rows({"x": {"operating_point": op, "soc": soc}})
    assert r["far_at_reference_recall"] == 0.3            # b at reach's recall 0.9
    assert r["reference_far_at_method_recall"] == 1.0     # reach needs 100 % false alarms to miss nothing
    assert r["method_far_at_full_recall"] == 0.5 and r["reference_far_at_full_recall"] == 1.0

"""The unselected placement, baselines, folds and encounters end to end on synthetic flights with known answers."""

import csv
import json
import math

import numpy as np
import pytest

from premonitor.cli.main import main
from premonitor.evaluation.extended import ENCOUNTER_COLUMNS, RELIABILITY_COLUMNS, SOC_COLUMNS
from premonitor.evaluation.methods import BASELINES, MARGIN, Method, register_method
from premonitor.evaluation.pipeline import assign_folds, evaluate
from premonitor.evaluation.protocol import ProtocolConfig
from premonitor.evaluation.stream import UnselectedConfig
from premonitor.io.errors import InputError
from premonitor.io.track import write_track
from premonitor.prediction.baselines import ConstantVelocityPredictor

from test_evaluation import path_track


@pytest.fixture(scope="module")
def small_table(small_ct_table_path):
    return small_ct_table_path                 # the session's small-ct table (conftest), speeds 5-25 m/s


class Backwards(ConstantVelocityPredictor):
    """Wrong by construction: extrapolates the velocity backwards."""

    def path(self, state, grid_points, weights, steps):
        flipped = np.array(state, dtype=float)
        flipped[[1, 3]] *= -1
        return super().path(flipped, grid_points, weights, steps)


register_method(Method("test-cv-exact", MARGIN, lambda ctx: ConstantVelocityPredictor(
    ctx.forward_model.model, ctx.h, 0.0, name="test-cv-exact")), replace=True)
register_method(Method("test-backwards", MARGIN, lambda ctx: Backwards(
    ctx.forward_model.model, ctx.h, 0.0, name="test-backwards")), replace=True)


def straight_flights(tmp_path):
    files = []
    for k, heading in enumerate((0.3, 2.0)):
        p = tmp_path / f"straight{k}.csv"
        write_track(path_track(lambda t: 0.0, duration=40.0, heading0=heading, name=f"s{k}"), p)
        files.append(p)
    return files


def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_unselected_scoring_right_and_wrong_by_construction(tmp_path, small_table):
    files = straight_flights(tmp_path)
    out = tmp_path / "out"
    summary = evaluate(files, out, ProtocolConfig(segments=4, seed=2), table=str(small_table), log=lambda m: None,
                       placement="unselected", methods=BASELINES + ("test-cv-exact", "test-backwards"), folds=2,
                       unselected=UnselectedConfig(per_horizon=12))
    for name in ("table1.csv", "table1.md", "reliability.csv", "soc.csv", "encounters.csv", "operating_point.csv",
                 "report.md", "summary.json", "soc_2s.png", "soc_6s.png", "reliability.png", "gallery_misses.png",
                 "gallery_false_alarms.png"):
        assert (out / name).stat().st_size > 0, name
    assert list(_csv(out / "reliability.csv")[0]) == RELIABILITY_COLUMNS
    assert list(_csv(out / "soc.csv")[0]) == SOC_COLUMNS
    assert list(_csv(out / "encounters.csv")[0]) == ENCOUNTER_COLUMNS
    ops = [r for r in summary["operating_point"]["unselected"] if r["fold"] == "all"]
    # enough collisions to mean something at every horizon
    assert all(r["collisions"] >= 5 for r in ops if r["method"] == "reach")
    for r in ops:
        if r["method"] == "test-cv-exact":          # a straight flight is exactly its constant-velocity line
            assert r["recall"] == 1.0 and r["false_alarm_rate"] == 0.0
        if r["method"] == "test-backwards" and r["question"] == "at_horizon":
            assert r["recall"] == 0.0
        if r["method"] == "reach":                  # inside the forward model: the bound misses nothing
            assert r["recall"] == 1.0
    rel = [r for r in _csv(out / "reliability.csv") if r["placement"] == "unselected" and r["method"] == "reach"]
    assert all(r["bound_holds"] == "True" for r in rel if int(r["n"]))
    zero_backwards = [r for r in _csv(out / "reliability.csv") if r["method"] == "test-backwards"
                      and r["placement"] == "unselected" and r["bin_high"] == "0.0" and r["question"] == "at_horizon"]
    assert all(r["bound_holds"] == "False" for r in zero_backwards)
    # folds: per-fold rows, each flight in one fold, conformal fitted without the fold (finite margins)
    assert {r["fold"] for r in summary["operating_point"]["unselected"]} == {"all", 0, 1}
    assert sorted(d["fold"] for d in summary["data"]) == [0, 1]
    margins = summary["conformal_margins"]
    # the monitor asks every predictor for every step 1..N: fitted margins must exist at each (no UNKNOWN)
    assert all(set(st) == {"OK"} for st in summary["t0_status"].values()), summary["t0_status"]
    assert set(margins) == {"0", "1"} and all(math.isfinite(v) for m in margins.values()
                                                  for v in m["at_horizon_m"].values())
    u = summary["unselected"]
    assert u["ticks"] > 0 and u["rows"] == u["ticks"] * 3 * 12
    assert {r["horizon_s"] for r in u["encounters"]} == {"any", "2", "4", "6"}
    enc = [r for r in u["encounters"] if r["obstacle"] == "on_path" and r["fold"] == "all" and r["horizon_s"] == "any"]
    exact = next(r for r in enc if r["method"] == "test-cv-exact")
    assert exact["encounters"] > 0 and exact["missed"] == 0
    back = next(r for r in enc if r["method"] == "test-backwards")
    assert back["missed"] == back["encounters"]
    # SOC of the exact predictor passes through (0 false alarms, recall 1) at margin 0
    soc = [r for r in _csv(out / "soc.csv") if r["method"] == "test-cv-exact" and r["placement"] == "unselected"
           and float(r["parameter"]) == 0.0 and r["question"] == "at_horizon"]
    assert soc and all(float(r["recall"]) == 1.0 and float(r["false_alarm_rate"]) == 0.0 for r in soc)
    # track names as given
    assert {s["track"] for s in summary["segments"]} <= {str(f) for f in files}


def test_unselected_is_deterministic(tmp_path, small_table):
    files = straight_flights(tmp_path)
    kw = dict(table=str(small_table), log=lambda m: None, placement="unselected", methods=("cv",), figures=False,
              unselected=UnselectedConfig(per_horizon=4))
    evaluate(files, tmp_path / "a", ProtocolConfig(segments=2), **kw)
    evaluate(files, tmp_path / "b", ProtocolConfig(segments=2), **kw)
    for name in ("reliability.csv", "soc.csv", "encounters.csv", "operating_point.csv"):
        assert (tmp_path / "a" / name).read_text() == (tmp_path / "b" / name).read_text()


def test_default_protocol_unchanged(tmp_path, small_table):
    files = straight_flights(tmp_path)
    s = evaluate(files, tmp_path / "p", ProtocolConfig(segments=2), table=str(small_table), log=lambda m: None,
                 figures=False)
    assert s["placement"] == "paper" and s["methods"] == ["reach", "sampling"] and "unselected" not in s
    assert not (tmp_path / "p" / "encounters.csv").exists()


def test_assign_folds():
    f = assign_folds(5, 2, 0)
    assert sorted(f) == list(range(5)) and set(f.values()) == {0, 1}
    assert assign_folds(5, 2, 0) == f
    assert assign_folds(3, None, 0) == {0: 0, 1: 1, 2: 2}
    with pytest.raises(InputError):
        assign_folds(2, 3, 0)


def test_cli_unselected_and_bad_folds(tmp_path, small_table, capsys):
    files = [str(f) for f in straight_flights(tmp_path)]
    code = main(["evaluate", "--data", *files, "--segments", "2", "--table", str(small_table), "--placement",
                 "unselected", "--baselines", "--folds", "2", "--obstacles-per-horizon", "4", "--no-figures",
                 "--sigma-position", "0.5", "--out", str(tmp_path / "o")])
    assert code == 0
    out = capsys.readouterr().out
    assert "unselected placement" in out and "ct-conformal" in out
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["monitor"]["sigma_position"] == 0.5
    assert main(["evaluate", "--data", *files, "--table", str(small_table), "--folds", "3", "--out",
                 str(tmp_path / "x")]) == 2
    assert "--folds" in capsys.readouterr().err
    assert main(["evaluate", "--data", files[0], "--table", str(small_table), "--methods", "nope", "--out",
                 str(tmp_path / "y")]) == 2

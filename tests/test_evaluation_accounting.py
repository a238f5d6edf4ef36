"""Item 7 of the evaluation issue: UNKNOWN ticks with reasons and online-fallback ticks in the CLI summaries."""

import json

import numpy as np
import pytest

from premonitor.cli.main import main
from premonitor.io.track import Track, write_track


@pytest.fixture(scope="module")
def small_table(small_ct_table_path):
    return small_ct_table_path                 # the session's small-ct table (conftest), speeds 5-25 m/s


def straight(speed, n=12):
    t = np.arange(n) * 0.4
    return Track(t, speed * t, np.zeros(n), np.full(n, speed), np.zeros(n), name=f"v{speed:g}")


@pytest.mark.parametrize("speed, unknown, fallback", [(15.0, 0, 0), (40.0, 0, 12), (120.0, 12, 0)])
def test_replay_summary_counts_unknown_reasons_and_fallback(tmp_path, small_table, capsys, speed, unknown, fallback):
    write_track(straight(speed), tmp_path / "t.csv")
    (tmp_path / "o.toml").write_text('[[obstacle]]\nname = "a"\ntype = "box"\nxmin = 900\nxmax = 905\n'
                                     'ymin = 0\nymax = 5\n')
    assert main(["replay", str(tmp_path / "t.csv"), "--obstacles", str(tmp_path / "o.toml"), "--method", "reach",
                 "--table", str(small_table)]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["status_counts"]["UNKNOWN"] == unknown
    assert sum(summary["unknown_reasons"].values()) == unknown
    if unknown:
        assert all("outside the table" in r for r in summary["unknown_reasons"])
    assert summary["online_fallback_ticks"] == fallback


def _noisy_straight(speed, duration=40.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + 1e-9, 0.4)
    n = len(t)
    return Track(t, speed * t + rng.normal(0, 1.0, n), rng.normal(0, 1.0, n), np.full(n, speed) + rng.normal(0, 0.3, n),
                 rng.normal(0, 0.3, n), name="noisy")


def test_evaluate_times_online_fallback_apart(tmp_path, small_table):
    from premonitor.evaluation.pipeline import evaluate
    from premonitor.evaluation.protocol import ProtocolConfig
    t = np.arange(0.0, 40.0, 0.4)
    fast = Track(t, 30.0 * t, np.zeros(len(t)), np.full(len(t), 30.0), np.zeros(len(t)), name="fast")
    write_track(fast, tmp_path / "fast.csv")
    s = evaluate([tmp_path / "fast.csv"], tmp_path / "o", ProtocolConfig(segments=4), table=str(small_table),
                 log=lambda m: None, figures=False)
    fb = s["table2"]["online_fallback"]
    assert fb["ticks"] == s["segments_used"]["straight"] > 0
    assert s["table2"]["prediction_all_in_one_call"]["reach"]["n"] == 0        # no lookup was timed as one
    assert all(v["reach"]["n"] == 0 for v in s["table2"]["prediction_per_horizon"].values())
    assert all(v["n"] == fb["ticks"] for v in fb["per_horizon"].values())
    assert "Online fallback" in (tmp_path / "o" / "table2.md").read_text()


def test_evaluate_warns_on_model_mismatch(tmp_path, small_table):
    from premonitor.evaluation.pipeline import evaluate
    from premonitor.evaluation.protocol import ProtocolConfig
    from premonitor.monitor.factory import MonitorSettings
    write_track(_noisy_straight(15.0), tmp_path / "n.csv")
    logged = []
    tight = MonitorSettings(epsilon=0.3, threshold=0.95, sigma_position=0.01, sigma_velocity=0.01)
    s = evaluate([tmp_path / "n.csv"], tmp_path / "a", ProtocolConfig(segments=4), table=str(small_table),
                 log=logged.append, figures=False, settings=tight)
    assert s["warnings"] and "MODEL_MISMATCH" in s["warnings"][0] and any("warning" in m for m in logged)
    loose = MonitorSettings(epsilon=0.3, threshold=0.95, sigma_position=1.0, sigma_velocity=0.5)
    s = evaluate([tmp_path / "n.csv"], tmp_path / "b", ProtocolConfig(segments=4), table=str(small_table),
                 log=lambda m: None, figures=False, settings=loose)
    assert s["warnings"] == []


def test_every_reach_prediction_gets_the_rows_sigmas(tmp_path, small_table, monkeypatch):
    """Noise-aware sets need each measurement's sigmas: the monitor's predictions and the Table II
    timing calls alike (a timing call without them would time, and trust, a different computation)."""
    from premonitor.evaluation.pipeline import evaluate
    from premonitor.evaluation.protocol import ProtocolConfig
    from premonitor.table.predictor import TablePredictor
    seen = []
    original = TablePredictor.predict

    def recording(self, *args, measurement_sigma=None, **kwargs):
        seen.append(measurement_sigma)
        return original(self, *args, measurement_sigma=measurement_sigma, **kwargs)

    monkeypatch.setattr(TablePredictor, "predict", recording)
    t = np.arange(0.0, 40.0, 0.4)
    n = len(t)
    track = Track(t, 15.0 * t, np.zeros(n), np.full(n, 15.0), np.zeros(n), np.full(n, 0.7), np.full(n, 0.3),
                  name="sig")
    write_track(track, tmp_path / "sig.csv")
    s = evaluate([tmp_path / "sig.csv"], tmp_path / "o", ProtocolConfig(segments=4), table=str(small_table),
                 log=lambda m: None, figures=False)
    assert s["segments_used"]["straight"] > 0
    assert len(seen) > s["segments_used"]["straight"]                 # monitor calls and timing calls
    assert all(sigma == (0.7, 0.3) for sigma in seen), set(map(str, seen))

"""ALFA, IGC and Stone Soup readers, format detection and ``premonitor convert``."""

from __future__ import annotations

import glob
import math
from pathlib import Path

import numpy as np
import pytest

from premonitor.cli.main import main
from premonitor.io import (InputError, detect_format, find_alfa_sequence, read_alfa_merged,
                           read_alfa_sequence, read_flight, read_igc, read_stonesoup, read_track)
from premonitor.io.alfa import drop_repeats

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SEQ = DATA / "alfa-sequence"
DEMO = Path(__file__).resolve().parents[1] / "src" / "premonitor" / "data" / "alfa_carbonz_2018-07-18-15-53-31.csv"
needs_data = pytest.mark.skipif(not SEQ.is_dir(), reason="../shared/data not present")

FIX_HEADER = ("%time,field.header.seq,field.header.stamp,field.header.frame_id,field.status.status,"
              "field.status.service,field.latitude,field.longitude,field.altitude,"
              + ",".join(f"field.position_covariance{i}" for i in range(9)) + ",field.position_covariance_type")
VEL_HEADER = ("%time,field.header.seq,field.header.stamp,field.header.frame_id,field.twist.linear.x,"
              "field.twist.linear.y,field.twist.linear.z,field.twist.angular.x,field.twist.angular.y,"
              "field.twist.angular.z")


def write_sequence(folder: Path, n=10, prefix="carbonZ_test_1", vel_rows=None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    t0 = 1_531_943_810_000_000_000
    fix, vel = [FIX_HEADER], [VEL_HEADER]
    for k in range(n):
        ns = t0 + k * 200_000_000 + (7_000_000 if k % 3 == 1 else 0)
        stamp = ns - 1000
        lat = 40.0 + k * 2e-5  # north 2.22 m per fix
        cov = "0.25,0,0,0,0.25,0,0,0,1.0,1"
        fix.append(f"{ns},{k},{stamp},base_link,0,1,{lat:.7f},-80.0000000,300.0,{cov}")
        vel.append(f"{ns + 5000},{k},{stamp},map,0.5,11.1,0,0,0,0")
    (folder / f"{prefix}-mavros-global_position-raw-fix.csv").write_text("\n".join(fix) + "\n")
    (folder / f"{prefix}-mavros-global_position-raw-gps_vel.csv").write_text(
        "\n".join(vel if vel_rows is None else vel[: vel_rows + 1]) + "\n")
    (folder / f"{prefix}-failure_status-engines.csv").write_text(f"%time,field.data\n{t0 + 1_500_000_000},1\n")
    (folder / f"{prefix}-mavros-state.csv").write_text("%time,x\n1,2\n")
    return folder


# --- ALFA sequence ---------------------------------------------------------------------------

def test_alfa_sequence_synthetic(tmp_path):
    folder = write_sequence(tmp_path / "seq")
    for target in (folder, folder / "carbonZ_test_1-mavros-state.csv",
                   folder / "carbonZ_test_1-mavros-global_position-raw-gps_vel.csv"):
        assert find_alfa_sequence(target)[0].name.endswith("raw-fix.csv")
        assert detect_format(target) == "alfa-sequence"
    tr = read_alfa_sequence(folder)
    assert len(tr) == 10 and tr.metadata["pairing"].startswith("field.header.stamp")
    assert tr.metadata["timing"].startswith("regular")
    np.testing.assert_allclose(np.diff(tr.t), np.diff(tr.t)[0], atol=1e-9)  # stamp jitter removed
    assert np.diff(tr.t)[0] == pytest.approx(0.2, abs=1e-3)
    np.testing.assert_allclose(tr.y[1], 2e-5 * math.pi / 180 * 6_367_000, rtol=3e-3)
    np.testing.assert_allclose(tr.x, 0, atol=1e-6)
    np.testing.assert_allclose(tr.vx, 0.5) and np.testing.assert_allclose(tr.vy, 11.1)
    np.testing.assert_allclose(tr.sigma_position, 0.5)  # sqrt(0.25)
    assert tr.metadata["ref_lat"] == 40.0 and tr.metadata["failure_time"] == pytest.approx(1.5, abs=0.01)
    st = read_alfa_sequence(folder, timing="stamp")
    assert np.diff(st.t).max() > 0.2 + 5e-3


def test_alfa_sequence_errors(tmp_path):
    with pytest.raises(InputError, match="no ALFA sequence"):
        read_alfa_sequence(tmp_path)
    folder = write_sequence(tmp_path / "a")
    (folder / "carbonZ_test_1-mavros-global_position-raw-gps_vel.csv").unlink()
    with pytest.raises(InputError, match="GPS velocity file"):
        read_alfa_sequence(folder)
    folder = write_sequence(tmp_path / "b")
    fix = folder / "carbonZ_test_1-mavros-global_position-raw-fix.csv"
    fix.write_text(fix.read_text()[:-40])  # cut inside the last row
    with pytest.raises(InputError, match="truncated") as err:
        read_alfa_sequence(folder)
    assert str(fix) in str(err.value) and err.value.line == 11
    fix.write_text(FIX_HEADER + "\n")
    with pytest.raises(InputError, match="no data rows"):
        read_alfa_sequence(folder)
    fix.write_text("")
    with pytest.raises(InputError, match="empty"):
        read_alfa_sequence(folder)
    folder = write_sequence(tmp_path / "c")
    fix = folder / "carbonZ_test_1-mavros-global_position-raw-fix.csv"
    fix.write_text(fix.read_text().replace("40.0000200", "forty"))
    with pytest.raises(InputError, match="'forty' is not a number"):
        read_alfa_sequence(folder)


@needs_data
def test_alfa_sequence_real():
    tr = read_alfa_sequence(SEQ)
    assert len(tr) == 662 and tr.t[-1] == pytest.approx(132.2, abs=0.1)
    assert tr.metadata["failure_time"] == pytest.approx(116.2, abs=0.05)
    assert 10 < np.median(tr.speed) < 22
    # positions and GPS velocities agree on the regular receiver clock
    gx, gy = np.gradient(tr.x, tr.t), np.gradient(tr.y, tr.t)
    assert np.sqrt(np.mean((gx - tr.vx) ** 2 + (gy - tr.vy) ** 2)) < 0.3
    np.testing.assert_allclose(tr.sigma_position, np.clip(tr.sigma_position, 0.55, 0.7))


@needs_data
def test_demo_track_bundled():
    tr = read_track(DEMO)
    assert len(tr) == 331 and tr.t[0] == 0 and tr.t[-1] == pytest.approx(132.0)
    np.testing.assert_allclose(np.diff(tr.t), 0.4, atol=1e-9)
    header = DEMO.read_text().split("\nt,x,y")[0]
    assert "failure_time: 116.2 s" in header and "ALFA" in header and "cite" in header
    full = read_alfa_sequence(SEQ)
    np.testing.assert_allclose(tr.x, full.x[::2], atol=1e-9)
    assert (DEMO.parent / "ATTRIBUTION.md").is_file()


# --- ALFA merged -----------------------------------------------------------------------------

MERGED_HEADER = "%time,field.data,field.twist.linear.x,field.twist.linear.y,delta_x,delta_x"


def test_merged_drops_forward_fill_and_integrates(tmp_path):
    lines = [MERGED_HEADER, "2018-07-18 19:56:50.900,0,,,1,1"]
    values = [(10.0, 0.0), (10.0, 2.0), (12.0, 2.0), (12.0, 2.0)]  # each held 5 ticks (0.25 s)
    tick = 0
    for vx, vy in values:
        for _ in range(5):
            tick += 1
            s = 50.900 + tick * 0.05
            lines.append(f"2018-07-18 19:56:{s:06.3f},0,{vx},{vy},1,1")
    p = tmp_path / "flight.csv"
    p.write_text("\n".join(lines) + "\n")
    assert detect_format(p) == "alfa-merged"
    tr = read_alfa_merged(p)
    # the 4th value equals the 3rd exactly: a forward-fill repeat, dropped with the rest
    assert len(tr) == 3 and tr.metadata["rows_in_file"] == 21
    np.testing.assert_allclose(tr.t, [0.0, 0.25, 0.5])
    np.testing.assert_allclose(tr.vx, [10, 10, 12]) and np.testing.assert_allclose(tr.vy, [0, 2, 2])
    np.testing.assert_allclose(tr.x, [0, 2.5, 2.5 + 0.25 * 11])
    np.testing.assert_allclose(tr.y, [0, 0.25, 0.75])
    assert tr.metadata["t0_utc"].startswith("2018-07-18T19:56:50.95")
    np.testing.assert_array_equal(drop_repeats(np.zeros(5), np.array([1, 1, np.nan, 1, 2.0]),
                                               np.array([0, 0, 0, 0, 0.0])), [0, 4])


def test_merged_errors(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("%time,field.data\n2018-07-18 19:56:50.900,0\n")
    with pytest.raises(InputError, match="field.twist.linear.x"):
        read_alfa_merged(p)
    p.write_text(MERGED_HEADER + "\nyesterday,0,1,1,1,1\n")
    with pytest.raises(InputError, match="not a time"):
        read_alfa_merged(p)
    p.write_text(MERGED_HEADER + "\n2018-07-18 19:56:50.900,0,1,1,1,1\n2018-07-18 19:56:50.950,0,1,1,1,1\n")
    with pytest.raises(InputError, match="only 1 velocity"):
        read_alfa_merged(p)


@needs_data
def test_merged_real_flights():
    files = sorted(glob.glob(str(DATA / "alfa-merged" / "*" / "*.csv")))
    assert len(files) == 45
    for f in files[::9]:
        tr = read_alfa_merged(f)
        rate = len(tr) / tr.t[-1]
        assert 3.5 < rate < 4.5  # ~4 Hz updates under the 20 Hz forward fill
        assert np.all(np.diff(tr.t) > 0) and np.median(tr.speed) > 8
    same = read_alfa_merged(DATA / "alfa-merged/engine/carbonZ_2018-07-18-15-53-31_1_engine_failure.csv")
    assert same.t[-1] == pytest.approx(132, abs=1)


# --- IGC -------------------------------------------------------------------------------------

IGC = """AXXX001 test
HFDTE030416
HFPLTPILOT: test
B1200004612584N01249706EA0098801046
B1200014612581N01249699EA0098701045
B1200014612581N01249699EA0098701045
B1200024612578N01249692EA0098601044
B1200034612575N01249685EA0098501043
"""


def test_igc_synthetic(tmp_path):
    p = tmp_path / "f.igc"
    p.write_text(IGC)
    assert detect_format(p) == "igc"
    tr = read_igc(p)
    assert len(tr) == 4 and tr.metadata["repeated_times_dropped"] == 1
    assert tr.metadata["t0_utc"] == "2016-04-03T12:00:00+00:00"
    lat0 = 46 + 12.584 / 60
    assert tr.metadata["ref_lat"] == pytest.approx(lat0)
    # 0.003 arc-minute south per second: 5.56 m/s south; 0.007' west: 9.0 m/s west at 46.2 N
    np.testing.assert_allclose(tr.vy, -0.003 / 60 * math.pi / 180 * 6_367_500, rtol=5e-3)
    np.testing.assert_allclose(tr.vx, -0.007 / 60 * math.pi / 180 * 6_389_000 * math.cos(math.radians(lat0)),
                               rtol=5e-3)
    # central-difference sigma inside, one-sided at the ends
    np.testing.assert_allclose(tr.sigma_velocity, [math.sqrt(2), math.sqrt(2) / 2, math.sqrt(2) / 2, math.sqrt(2)])


def test_igc_midnight_and_errors(tmp_path):
    p = tmp_path / "m.igc"
    p.write_text("HFDTE010120\nB2359594612584N01249706EA0098801046\nB0000014612581N01249699EA0098701045\n")
    assert list(read_igc(p).t) == [0.0, 2.0]
    p.write_text("HFDTE010120\nB2359594612584N01249706EA0098801046\nB00000146125\n")
    with pytest.raises(InputError, match="truncated B record") as err:
        read_igc(p)
    assert err.value.line == 3
    p.write_text("HFDTE010120\nLXXX only comments\n")
    with pytest.raises(InputError, match="no B"):
        read_igc(p)
    p.write_text("")
    with pytest.raises(InputError, match="empty"):
        read_igc(p)


@needs_data
def test_igc_real():
    tr = read_igc(DATA / "igc" / "napret.igc")
    assert len(tr) == 5380 and np.median(np.diff(tr.t)) == 1.0
    assert 8 < np.median(tr.speed) < 16
    nz = read_igc(DATA / "igc" / "new_zealand.igc")
    assert np.median(np.diff(nz.t)) == 3.0 and 28 < np.median(nz.speed) < 45


# --- Stone Soup ------------------------------------------------------------------------------

SS_HEADER = "time,timestamp,latitude,longitude,altitude (m),speed,heading,date,groupNb,Vx m/s,Vy m/s"


def test_stonesoup_synthetic_and_errors(tmp_path):
    rows = [f"2019-12-09 10:49:{35 + k},{38975 + k},{50.0 + k * 1e-4:.6f},-30.0,700,11.1,0,120919,0,0.0,11.1"
            for k in range(5)]
    p = tmp_path / "uav.csv"
    p.write_text(SS_HEADER + "\n" + "\n".join(rows) + "\n")
    assert detect_format(p) == "stonesoup"
    tr = read_stonesoup(p)
    assert list(tr.t) == [0, 1, 2, 3, 4] and tr.vy[0] == 11.1 and tr.vx[0] == 0
    assert tr.y[1] == pytest.approx(11.13, rel=2e-3) and tr.metadata["t0_utc"].startswith("2019-12-09T10:49:35")
    p.write_text(SS_HEADER.replace("Vx m/s", "Vx").replace("Vy m/s", "Vy") + "\n" + rows[0] + "\n")
    with pytest.raises(InputError, match="no unit") as err:
        read_stonesoup(p)
    assert str(p) in str(err.value)
    p.write_text(SS_HEADER + "\n" + rows[0] + "\n" + rows[1][:30] + "\n")
    with pytest.raises(InputError, match="truncated"):
        read_stonesoup(p)


@needs_data
def test_stonesoup_real():
    tr = read_stonesoup(DATA / "stonesoup" / "UAV_Rot.csv")
    assert len(tr) == 965 and np.all(np.diff(tr.t) == 1.0)
    gx, gy = np.gradient(tr.x, tr.t), np.gradient(tr.y, tr.t)
    assert np.median(np.abs(gx - tr.vx)) < 0.3 and np.median(np.abs(gy - tr.vy)) < 0.3  # East/North


# --- detection, read_flight, CLI ------------------------------------------------------------

def test_detect_unknown_and_empty(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(InputError, match="cannot tell the format"):
        detect_format(p)
    p.write_text("")
    with pytest.raises(InputError, match="empty"):
        read_flight(p)
    with pytest.raises(InputError, match="not found"):
        read_flight(tmp_path / "missing.igc")
    with pytest.raises(TypeError):
        read_flight(p, nonsense=1)


def test_convert_cli(tmp_path, capsys):
    folder = write_sequence(tmp_path / "seq", n=12)
    out = tmp_path / "out.csv"
    assert main(["convert", str(folder), "--resample", "0.4", "-o", str(out)]) == 0
    tr = read_track(out)
    assert len(tr) == 6 and np.allclose(np.diff(tr.t), 0.4)
    text = out.read_text()
    assert "# source_format: alfa-sequence" in text and "ref_lat: 40.0" in text
    igc = tmp_path / "f.igc"
    igc.write_text(IGC)
    assert main(["convert", str(igc), "--format", "igc", "-o", str(tmp_path / "i.jsonl")]) == 0
    assert len(read_track(tmp_path / "i.jsonl")) == 4
    capsys.readouterr()
    bad = tmp_path / "bad.igc"
    bad.write_text("HFDTE010120\nB12000046\n")
    assert main(["convert", str(bad), "-o", str(tmp_path / "b.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and "truncated B record" in err[0]
    assert not (tmp_path / "b.csv").exists()


@needs_data
def test_convert_cli_real(tmp_path, capsys):
    out = tmp_path / "ss.csv"
    assert main(["convert", str(DATA / "stonesoup" / "UAV_Rot.csv"), "--resample", "0.4", "-o", str(out)]) == 0
    tr = read_track(out)
    assert np.allclose(np.diff(tr.t), 0.4) and np.isfinite(tr.x).all()
    assert "UAV_Rot.csv" in capsys.readouterr().out

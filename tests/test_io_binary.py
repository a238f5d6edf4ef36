"""PX4 ULog and MAVLink tlog readers, on small files written here."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from premonitor.io import InputError, detect_format, read_flight, read_tlog, read_ulog
from premonitor.io.geodesy import geodetic_to_enu

ULOG_FORMAT = (b"vehicle_local_position:uint64_t timestamp;float x;float y;float vx;float vy;"
               b"float eph;float evh;bool xy_valid;bool v_xy_valid;")


def ulog_bytes(ts_us, x, y, vx, vy, eph=None, evh=None, valid=None) -> bytes:
    """A minimal valid ULog: header, flag bits, one format, one subscription, data."""
    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", int(ts_us[0])))

    def msg(kind: str, payload: bytes) -> None:
        out.extend(struct.pack("<HB", len(payload), ord(kind)) + payload)

    msg("B", bytes(8) + bytes(8) + bytes(24))
    msg("F", ULOG_FORMAT)
    msg("A", struct.pack("<BH", 0, 7) + b"vehicle_local_position")
    n = len(ts_us)
    eph = np.full(n, 0.8) if eph is None else eph
    evh = np.full(n, 0.15) if evh is None else evh
    valid = np.ones(n, bool) if valid is None else valid
    for i in range(n):
        msg("D", struct.pack("<H", 7) + struct.pack("<Qffffff??", int(ts_us[i]), x[i], y[i], vx[i], vy[i],
                                                    eph[i], evh[i], bool(valid[i]), bool(valid[i])))
    return bytes(out)


def tlog_bytes(kind: str, rows, start_usec: int = 1_600_000_000_000_000, sysid: int = 1) -> bytes:
    """A tlog: ``[8-byte big-endian usec][MAVLink v2 frame]`` per message.

    ``rows`` are ``(time_boot_ms, a, b, va, vb)``: LOCAL_POSITION_NED x/y (m) and
    vx/vy (m/s), or GLOBAL_POSITION_INT lat/lon (1e-7 deg) and vx/vy (cm/s).
    """
    from pymavlink.dialects.v20 import common as mavlink

    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    out = bytearray()
    for boot, a, b, va, vb in rows:
        if kind == "LOCAL_POSITION_NED":
            m = mavlink.MAVLink_local_position_ned_message(int(boot), a, b, 0.0, va, vb, 0.0)
        else:
            m = mavlink.MAVLink_global_position_int_message(int(boot), int(a), int(b), 0, 0,
                                                            int(va), int(vb), 0, 0)
        out += struct.pack(">Q", start_usec + int(boot) * 1000) + m.pack(mav)
    return bytes(out)


def ned_right_turn(n=40, h=0.4, speed=15.0, omega=0.3):
    """A right (clockwise from above) turn in NED: heading psi = omega t increasing."""
    t = np.arange(n) * h
    psi = omega * t
    north = speed / omega * np.sin(psi)
    east = speed / omega * (1 - np.cos(psi))
    vn, ve = speed * np.cos(psi), speed * np.sin(psi)
    return t, north, east, vn, ve


def enu_turn_rate(track) -> float:
    heading = np.unwrap(np.arctan2(track.vy, track.vx))
    return float(np.median(np.diff(heading) / np.diff(track.t)))


def test_ulog_ned_to_enu_and_turn_sign(tmp_path):
    t, north, east, vn, ve = ned_right_turn()
    p = tmp_path / "flight.ulg"
    p.write_bytes(ulog_bytes(1_000_000 + t * 1e6, north, east, vn, ve))
    assert detect_format(p) == "ulog"
    tr = read_flight(p)
    assert tr.metadata["source_format"] == "ulog"
    np.testing.assert_allclose(tr.t, t, atol=1e-6)
    np.testing.assert_allclose(tr.x, east, atol=1e-4)
    np.testing.assert_allclose(tr.y, north, atol=1e-4)
    np.testing.assert_allclose(tr.vx, ve, atol=1e-4)
    np.testing.assert_allclose(tr.vy, vn, atol=1e-4)
    assert enu_turn_rate(tr) == pytest.approx(-0.3, rel=1e-3)  # right turn: negative in ENU
    np.testing.assert_allclose(tr.sigma_position, 0.8, rtol=1e-6)
    np.testing.assert_allclose(tr.sigma_velocity, 0.15, rtol=1e-6)


def test_ulog_drops_invalid_rows(tmp_path):
    t, north, east, vn, ve = ned_right_turn(n=10)
    valid = np.ones(10, bool)
    valid[3] = False
    p = tmp_path / "v.ulg"
    p.write_bytes(ulog_bytes(t * 1e6 + 5, north, east, vn, ve, valid=valid))
    tr = read_ulog(p)
    assert len(tr) == 9 and tr.metadata["rows_dropped_invalid"] == 1


@pytest.mark.parametrize("case", ["empty", "truncated", "garbage", "no_topic"])
def test_ulog_bad_files(tmp_path, case):
    t, north, east, vn, ve = ned_right_turn(n=10)
    good = ulog_bytes(t * 1e6 + 1, north, east, vn, ve)
    p = tmp_path / f"{case}.ulg"
    if case == "empty":
        p.write_bytes(b"")
    elif case == "truncated":
        p.write_bytes(good[:-7])
    elif case == "garbage":
        p.write_bytes(b"hello, not a ulog" * 3)
    else:  # a valid ULog with a different topic only
        p.write_bytes(good.replace(b"vehicle_local_position", b"vehicle_gps_positionXX"))
    with pytest.raises(InputError) as err:
        read_ulog(p)
    assert str(p) in str(err.value)
    want = {"empty": "empty", "truncated": "truncated", "garbage": "not a ULog", "no_topic": "vehicle_local_position"}
    assert want[case] in str(err.value)


def test_ulog_truncated_not_strict_reads_complete_messages(tmp_path):
    t, north, east, vn, ve = ned_right_turn(n=10)
    p = tmp_path / "cut.ulg"
    p.write_bytes(ulog_bytes(t * 1e6 + 1, north, east, vn, ve)[:-7])
    assert len(read_ulog(p, strict=False)) == 9


def test_tlog_local_position_ned(tmp_path):
    t, north, east, vn, ve = ned_right_turn()
    rows = [(1000 + int(round(tt * 1000)), n_, e_, a, b) for tt, n_, e_, a, b in zip(t, north, east, vn, ve)]
    data = tlog_bytes("LOCAL_POSITION_NED", rows)
    p = tmp_path / "flight.tlog"
    p.write_bytes(data + tlog_bytes("LOCAL_POSITION_NED", rows[:3]))  # resends are dropped
    assert detect_format(p) == "tlog"
    tr = read_flight(p)
    assert tr.metadata["message"] == "LOCAL_POSITION_NED"
    assert len(tr) == len(t) and tr.metadata["rows_dropped"] == 3
    np.testing.assert_allclose(tr.t, t, atol=1e-9)
    np.testing.assert_allclose(tr.x, east, atol=1e-4)
    np.testing.assert_allclose(tr.y, north, atol=1e-4)
    np.testing.assert_allclose(tr.vx, ve, atol=1e-4)
    assert enu_turn_rate(tr) == pytest.approx(-0.3, rel=1e-3)
    assert tr.metadata["t0_unix"] == pytest.approx(1_600_000_001.0)


def test_tlog_global_position_int(tmp_path):
    lat0, lon0 = 47.3977419, 8.5455938
    rows = [(k * 200, round((lat0 + 1e-5 * k) * 1e7), round(lon0 * 1e7), 550, -30) for k in range(20)]
    p = tmp_path / "g.tlog"
    p.write_bytes(tlog_bytes("GLOBAL_POSITION_INT", rows))
    tr = read_tlog(p)
    assert tr.metadata["message"] == "GLOBAL_POSITION_INT"
    assert tr.vx[0] == pytest.approx(-0.30) and tr.vy[0] == pytest.approx(5.50)  # NED cm/s -> ENU m/s
    e, n = geodetic_to_enu(rows[-1][1] * 1e-7, rows[-1][2] * 1e-7, rows[0][1] * 1e-7, rows[0][2] * 1e-7)
    assert tr.y[-1] == pytest.approx(float(n)) and tr.y[-1] == pytest.approx(19 * 1.1132, rel=2e-3)
    assert abs(tr.x[-1]) < 1e-6


@pytest.mark.parametrize("case", ["empty", "truncated", "garbage", "no_position"])
def test_tlog_bad_files(tmp_path, case):
    rows = [(k * 100, 0.0, float(k), 0.0, 1.0) for k in range(5)]
    good = tlog_bytes("LOCAL_POSITION_NED", rows)
    p = tmp_path / f"{case}.tlog"
    if case == "empty":
        p.write_bytes(b"")
    elif case == "truncated":
        p.write_bytes(good[:-5])
    elif case == "garbage":
        p.write_bytes(b"\x00" * 8 + b"this is not mavlink at all" * 2)
    else:
        from pymavlink.dialects.v20 import common as mavlink
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        hb = mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 0, 3).pack(mav)
        p.write_bytes(struct.pack(">Q", 1) + hb)
    with pytest.raises(InputError) as err:
        read_tlog(p)
    assert str(p) in str(err.value)
    want = {"empty": "empty", "truncated": "truncated", "garbage": "not a tlog", "no_position": "no LOCAL_POSITION_NED"}
    assert want[case] in str(err.value)

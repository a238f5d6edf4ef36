"""MAVLink COLLISION out (premonitor.live.emit), decoded by a pymavlink receiver on loopback."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from premonitor.io.errors import InputError
from premonitor.live import LOCAL_POSITION_NED, LiveRecord
from premonitor.live.emit import COMPONENT_ID, OBSTACLE_ID_BASE, CollisionEmitter, parse_emit_endpoint
from premonitor.monitor.factory import build_monitor
from test_live import FAST, DEADLINE, _obstacle_file, collision_track, local_frames

MAV = mavutil.mavlink


class MavReceiver:
    """pymavlink ``udpin`` connection on an ephemeral loopback port, collecting COLLISION messages."""

    def __init__(self) -> None:
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="ardupilotmega")
        self.port = self.conn.port.getsockname()[1]
        self.messages = []

    def drain(self, until=None, timeout: float = DEADLINE):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self.conn.recv_match(type="COLLISION", blocking=True, timeout=0.05)
            if msg is not None:
                self.messages.append(msg)
            elif until is None:
                return self.messages
            if until is not None and until(self.messages):
                return self.messages
        if until is not None:
            pytest.fail("timed out waiting for COLLISION messages")
        return self.messages

    def close(self) -> None:
        self.conn.close()


@pytest.fixture
def mav_rx():
    rx = MavReceiver()
    yield rx
    rx.close()


def _records(track, obstacles, system_id=7):
    monitor = build_monitor(obstacles, FAST)
    return [LiveRecord(system_id, 0.0, LOCAL_POSITION_NED, r) for r in monitor.replay(track)]


def test_endpoint_parsing():
    e = parse_emit_endpoint("udpout:127.0.0.1:14551")
    assert (e.host, e.port) == ("127.0.0.1", 14551)
    assert parse_emit_endpoint("udpout:192.168.1.20:14551").host == "192.168.1.20"  # sending needs no opt-in
    for bad in ("udpin:127.0.0.1:14551", "udpout:127.0.0.1:0", "udpout:host", "127.0.0.1:14551"):
        with pytest.raises(InputError):
            parse_emit_endpoint(bad)


def test_sent_on_level_change_and_refreshed_at_1hz(mav_rx):
    track, obstacles = collision_track(0.0)
    records = _records(track, obstacles)
    levels = [int(r.result.alert[0]) for r in records]
    assert max(levels) == 3 and levels[0] == 0
    emitter = CollisionEmitter(f"udpout:127.0.0.1:{mav_rx.port}")
    now = 0.0
    changes = 0
    for k, record in enumerate(records):
        now = 0.4 * k
        emitter(record, now=now)
        emitter.refresh(now=now)
        changes += int(k > 0 and levels[k] != levels[k - 1])
    messages = mav_rx.drain(until=lambda m: len(m) >= emitter.sent)
    emitter.close()
    assert len(messages) == emitter.sent
    # every change of the first obstacle's level gave a message; no message ever for "far"
    ids = {m.id for m in messages}
    assert ids == {OBSTACLE_ID_BASE + 0}
    on = [m for m in messages if m.id == OBSTACLE_ID_BASE]
    threat = {0: MAV.MAV_COLLISION_THREAT_LEVEL_NONE, 1: MAV.MAV_COLLISION_THREAT_LEVEL_LOW,
              2: MAV.MAV_COLLISION_THREAT_LEVEL_HIGH, 3: MAV.MAV_COLLISION_THREAT_LEVEL_HIGH}
    shown = [levels[0]] + [levels[k] for k in range(1, len(levels)) if levels[k] != levels[k - 1]]
    assert on[0].threat_level == threat[shown[1]]      # the first change out of none
    for m in on:
        assert m.src == MAV.MAV_COLLISION_SRC_ADSB
        assert m.get_srcSystem() == 7 and m.get_srcComponent() == COMPONENT_ID
        assert math.isnan(m.altitude_minimum_delta)
    warnings = [m for m in on if m.action == MAV.MAV_COLLISION_ACTION_MOVE_HORIZONTALLY]
    assert warnings and all(m.threat_level == MAV.MAV_COLLISION_THREAT_LEVEL_HIGH for m in warnings)
    # time to minimum delta is the record's time to violation: under the 2 s warning horizon
    assert any(0.0 < m.time_to_minimum_delta <= 2.0 + 1e-6 and m.horizontal_minimum_delta == 0.0 for m in warnings)
    # refresh: while a level stands, one message per second (the 0.4 s ticks give 0, 1.2, 2.4 ... spacing >= 1 s)
    standing = sum(1 for k in range(len(levels)) if levels[k] > 0)
    assert len(on) >= changes
    assert len(on) <= changes + standing          # never more than one per tick
    assert len(on) > changes                      # refreshes did happen
    # the last message of the track is about whatever was shown last
    assert on[-1].threat_level == threat[levels[-1]]


def test_refresh_period_and_silence_keep_the_alert(mav_rx):
    track, obstacles = collision_track(0.0)
    records = _records(track, obstacles)
    k = next(i for i, r in enumerate(records) if r.result.alert[0] > 0)
    emitter = CollisionEmitter(f"udpout:127.0.0.1:{mav_rx.port}")
    emitter(records[k], now=100.0)
    assert emitter.sent == 1
    emitter.refresh(now=100.5)
    assert emitter.sent == 1
    emitter.refresh(now=101.0)
    assert emitter.sent == 2
    # a record without alert levels (a watchdog record) changes nothing; the alert keeps being refreshed
    from dataclasses import replace
    emitter(replace(records[k], result=replace(records[k].result, alert=None)), now=101.2)
    emitter.refresh(now=102.0)
    assert emitter.sent == 3
    # a second vehicle has its own state and its own header system id
    emitter(LiveRecord(9, 0.0, LOCAL_POSITION_NED, records[k].result), now=102.1)
    messages = mav_rx.drain(until=lambda m: len(m) >= 4)
    emitter.close()
    assert [m.get_srcSystem() for m in messages] == [7, 7, 7, 9]
    assert [m.get_seq() for m in messages[:3]] == [0, 1, 2]


def test_live_cli_emits_collision(tmp_path, mav_rx):
    """``premonitor live ... --emit udpout:...`` in a subprocess: position frames in, COLLISION out, real UDP."""
    import os
    import socket
    import subprocess
    import sys
    from pathlib import Path
    track, obstacles = collision_track(0.0)
    obs = _obstacle_file(tmp_path, obstacles)
    frames = local_frames(track, system_id=3)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[1] / "src"),
                                                       os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "premonitor.cli.main", "live", "udpin:127.0.0.1:0",
                             "--obstacles", str(obs), "--method", "sampling", "--samples", "20",
                             "--sigma-position", "0.3", "--sigma-velocity", "0.1", "--jsonl", str(tmp_path / "o.jsonl"),
                             "--emit", f"udpout:127.0.0.1:{mav_rx.port}", "--max-messages", str(len(frames)),
                             "--max-seconds", "25"],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env)
    try:
        port = None
        while port is None:
            line = proc.stderr.readline()
            assert line, "live exited before listening"
            if "listening on udpin:" in line:
                port = int(line.rsplit(":", 1)[1])
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for frame in frames:
            sock.sendto(frame, ("127.0.0.1", port))
            time.sleep(0.005)
        sock.close()
        summary = proc.communicate(timeout=DEADLINE)[1].strip().splitlines()[-1]
        assert proc.returncode == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    import json
    sent = json.loads(summary)["collision_messages_sent"]
    messages = mav_rx.drain(until=lambda m: len(m) >= sent)
    assert sent >= 2 and len(messages) == sent
    assert all(m.get_srcSystem() == 3 and m.get_srcComponent() == COMPONENT_ID and m.id == OBSTACLE_ID_BASE
               for m in messages)
    assert any(m.action == MAV.MAV_COLLISION_ACTION_MOVE_HORIZONTALLY and
               m.threat_level == MAV.MAV_COLLISION_THREAT_LEVEL_HIGH for m in messages)

"""Live MAVLink input: real UDP on 127.0.0.1 (ephemeral ports), sender threads, the CLI under SIGTERM.

Synchronisation never relies on fixed sleeps: senders keep at most a small
window of datagrams ahead of what the receiver has counted, and every wait is a
poll with a generous deadline (the suite must pass on a loaded 2-core machine).
"""

from __future__ import annotations

import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from conftest import constant_turn_track
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.io.errors import InputError
from premonitor.live import (GLOBAL_POSITION_INT, LOCAL_POSITION_NED, WATCHDOG, FrameDecoder, LiveConfig,
                             LiveMonitor, encode_global_position_int, encode_local_position_ned, parse_endpoint)
from premonitor.monitor.base import Status
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.monitor.monitor import Monitor

FAST = MonitorSettings(samples_per_point=20, sigma_position=0.3, sigma_velocity=0.1)
QUIET = LiveConfig(silence_timeout=120.0)  # no watchdog records unless a test wants them
DEADLINE = 30.0


def wait_for(predicate, timeout: float = DEADLINE, what: str = "condition"):
    """Poll ``predicate`` until it is truthy; fail the test after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.005)


def collision_track(turn_rate: float, steps: int = 40, seed: int = 3):
    """A noisy CT track (ENU) and obstacles: "on" at its true position 2 s after tick 30, "far" off it."""
    track, states = constant_turn_track(turn_rate, speed=15.0, sigma_position=0.3, sigma_velocity=0.1,
                                        steps=steps, seed=seed)
    s = states[35]
    obstacles = ObstacleSet((square(s[0], s[2], 5.0, "on"), square(s[0] + 300.0, s[2] + 300.0, 5.0, "far")))
    return track, obstacles


def local_frames(track, system_id: int, north_offset: float = 0.0) -> list[bytes]:
    """LOCAL_POSITION_NED frames of an ENU track: NED x = north = ENU y, NED y = east = ENU x."""
    return [encode_local_position_ned(system_id, int(round(track.t[i] * 1000)), track.y[i] + north_offset,
                                      track.x[i], track.vy[i], track.vx[i], sequence=i)
            for i in range(len(track))]


class Receiver:
    """A :class:`LiveMonitor` on an ephemeral loopback port, run in a thread, collecting records."""

    def __init__(self, obstacles=None, settings: MonitorSettings = FAST, config: LiveConfig = QUIET,
                 monitor_factory=None) -> None:
        self.records = []
        self.live = LiveMonitor(obstacles, settings, "udpin:127.0.0.1:0", config, sink=self.records.append,
                                monitor_factory=monitor_factory)
        self.port = self.live.open()[1]
        self.stop = threading.Event()
        self.summary = None
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sent = 0

    def _run(self) -> None:
        try:
            self.summary = self.live.run(self.stop)
        except BaseException as exc:  # pragma: no cover - reported by the test
            self.error = exc

    def __enter__(self) -> "Receiver":
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(DEADLINE)
        self.sock.close()
        self.live.close()
        assert not self.thread.is_alive(), "the live loop did not stop"
        assert self.error is None, f"the live loop raised {self.error!r}"

    def send(self, datagrams, window: int = 16) -> None:
        """Send from a sender thread, at most ``window`` datagrams ahead; return once all were received."""
        datagrams = list(datagrams)
        counts = self.live.counts
        failure = []

        def replay():
            try:
                for data in datagrams:
                    end = time.monotonic() + DEADLINE
                    while self.sent - counts.handled >= window:
                        if time.monotonic() > end:
                            raise TimeoutError("receiver stopped counting datagrams")
                        time.sleep(0.0005)
                    self.sock.sendto(data, ("127.0.0.1", self.port))
                    self.sent += 1
            except BaseException as exc:
                failure.append(exc)

        sender = threading.Thread(target=replay, daemon=True)
        sender.start()
        sender.join(DEADLINE * 2)
        assert not sender.is_alive() and not failure, f"sender failed: {failure}"
        wait_for(lambda: counts.handled >= self.sent, what="the receiver to handle every datagram")

    def of(self, system_id: int, source: str | None = None):
        return [r for r in list(self.records) if r.system_id == system_id and (source is None or r.source == source)]


# --------------------------------------------------------------------------- endpoints


def test_parse_endpoint_loopback_only_unless_allowed():
    assert parse_endpoint("udpin:127.0.0.1:14550").port == 14550
    assert parse_endpoint("udpin:localhost:0").host == "127.0.0.1"
    assert parse_endpoint("udp:[::1]:14550").host == "::1"
    assert str(parse_endpoint("udpin:127.0.0.2:5")) == "udpin:127.0.0.2:5"
    for bad in ("udpin:0.0.0.0:14550", "udpin:192.168.1.10:14550", "udpin:[::]:14550"):
        with pytest.raises(InputError, match="allow-remote"):
            parse_endpoint(bad)
    assert parse_endpoint("udpin:0.0.0.0:14550", allow_remote=True).host == "0.0.0.0"
    for bad in ("tcp:127.0.0.1:5760", "udpin:127.0.0.1", "udpin:127.0.0.1:x", "udpin:127.0.0.1:70000",
                "udpin:example.com:14550", "127.0.0.1:14550"):
        with pytest.raises(InputError):
            parse_endpoint(bad)


# --------------------------------------------------------------------------- decoding


def test_frame_decoder_resynchronises_after_garbage_and_false_starts():
    good = encode_local_position_ned(3, 1000, 1.0, 2.0, 3.0, 4.0)
    mav = mavlink2.MAVLink(None, srcSystem=4)
    v1 = bytes(mav.global_position_int_encode(2000, 1, 2, 0, 0, 100, 200, 0, 0).pack(mav, force_mavlink1=True))
    flipped = bytearray(good)
    flipped[15] ^= 0x40
    false_start = b"\xfd\x09\x00\x00"  # announces a 21-byte frame that swallows the next frame's start
    data = os.urandom(7).replace(b"\xfd", b"").replace(b"\xfe", b"") + good + false_start + good + \
        bytes(flipped) + v1 + good[:20]
    decoder = FrameDecoder()
    from premonitor.live.mavlink import DecodeCounts
    counts = DecodeCounts()
    msgs = decoder.decode(data, counts)
    assert [m.get_type() for m in msgs] == [LOCAL_POSITION_NED, LOCAL_POSITION_NED, GLOBAL_POSITION_INT]
    assert msgs[2].get_srcSystem() == 4 and msgs[2].vy == 200
    assert counts.messages == 3 and counts.bad_frames + counts.unknown_frames >= 3 and counts.garbage_bytes > 0
    rng = np.random.default_rng(0)
    for _ in range(300):  # random bytes full of start markers: never raises
        decoder.decode(bytes(rng.choice([0xFD, 0xFE, 0x00, 0x1C, 0xFF], size=rng.integers(0, 80))))
    assert decoder.decode(b"") == [] and decoder.decode(good) and decoder.decode(good)[0].x == 1.0


# --------------------------------------------------------------------------- real UDP


@pytest.mark.parametrize("turn_rate", [0.0, 0.2], ids=["straight", "turning"])
def test_track_toward_obstacle_alarms(turn_rate):
    track, obstacles = collision_track(turn_rate)
    with Receiver(obstacles) as rx:
        rx.send(local_frames(track, system_id=1))
    records = rx.of(1)
    assert [r.result.index for r in records] == list(range(len(track)))
    assert [r.status for r in records] == [Status.RESET] + [Status.OK] * (len(track) - 1)
    assert records[30].result.alarm[0, 0]  # 2 s ahead of tick 30 lies "on"
    assert any(r.result.alarm_within[:, 0].any() for r in records[20:30])  # warned earlier at longer horizons
    assert not any(r.result.alarm[:, 1].any() or r.result.alarm_within[:, 1].any() for r in records)
    assert records[-1].result.input_mode[0] == pytest.approx(turn_rate, abs=0.05)
    d = json.loads(json.dumps(records[30].to_dict()))
    assert d["system_id"] == 1 and d["source"] == LOCAL_POSITION_NED and d["status"] == "OK"
    assert d["alarm"][0] == [True, False] and d["obstacles"] == ["on", "far"]
    assert abs(d["wall_time"] - time.time()) < 600
    assert rx.summary["bad_frames"] == 0 and rx.summary["vehicles"]["1"]["ticks"] == len(track)


def test_two_systems_interleaved_get_separate_monitors():
    track1, obstacles = collision_track(0.0)
    track2, _ = constant_turn_track(0.2, speed=15.0, sigma_position=0.3, sigma_velocity=0.1, steps=40, seed=5)
    f1 = local_frames(track1, system_id=1)
    f2 = local_frames(track2, system_id=2, north_offset=800.0)  # far from every obstacle
    with Receiver(obstacles) as rx:
        rx.send([f for pair in zip(f1, f2) for f in pair])
    r1, r2 = rx.of(1), rx.of(2)
    for records in (r1, r2):  # one shared monitor would see 800 m jumps: mismatches, not OK
        assert [r.result.index for r in records] == list(range(40))
        assert [r.status for r in records] == [Status.RESET] + [Status.OK] * 39
    assert any(r.result.any_alarm for r in r1)
    assert not any(r.result.any_alarm or r.result.alarm_within.any() for r in r2)
    assert r1[-1].result.input_mode[0] == pytest.approx(0.0, abs=0.05)
    assert r2[-1].result.input_mode[0] == pytest.approx(0.2, abs=0.05)
    assert set(rx.summary["vehicles"]) == {"1", "2"}


def test_lossy_link_with_duplicates_reordering_and_garbage_still_alarms():
    track, obstacles = collision_track(0.0, steps=45)
    frames = local_frames(track, system_id=9)
    rng = np.random.default_rng(11)
    datagrams, kept = [], []
    for i, frame in enumerate(frames):
        if i > 0 and rng.random() < 0.10:
            continue  # lost
        kept.append(i)
        datagrams.append(frame)
        if rng.random() < 0.15:
            datagrams.append(frame)  # duplicated
        if rng.random() < 0.2:
            datagrams.append(bytes(rng.integers(0, 256, size=rng.integers(1, 120), dtype=np.uint8)))
        if rng.random() < 0.1:
            bad = bytearray(frame)
            bad[rng.integers(10, len(bad))] ^= 0x10
            datagrams.append(bytes(bad))  # bit error: CRC must reject it
        if rng.random() < 0.1:
            datagrams.append(frame[: rng.integers(1, len(frame))])  # cut short
        if rng.random() < 0.1:
            datagrams.append(b"\xfe\xff" + os.urandom(5) + frame)  # false start then a good frame
    for j in range(3, len(datagrams) - 1, 17):  # a few reorderings
        datagrams[j], datagrams[j + 1] = datagrams[j + 1], datagrams[j]
    datagrams.insert(5, b"")
    datagrams.insert(9, b"\xfd" * 300)
    with Receiver(obstacles) as rx:
        rx.send(datagrams)
    records = rx.of(9)
    statuses = {r.status for r in records}
    assert statuses <= {Status.RESET, Status.OK, Status.SKIPPED}, statuses
    assert Status.SKIPPED in statuses  # duplicates and late packets are skipped by the monitor
    assert any(r.result.alarm_within is not None and r.result.alarm_within[:, 0].any() for r in records)
    assert not any(r.result.alarm is not None and r.result.alarm[:, 1].any() for r in records)
    used = [round(r.result.t, 3) for r in records if r.status is not Status.SKIPPED]
    assert used == sorted(set(used)) and set(used) <= {round(track.t[i], 3) for i in kept}
    s = rx.summary
    assert s["bad_frames"] > 5 and s["garbage_bytes"] > 100 and s["internal_errors"] == 0


def test_silent_vehicle_turns_unknown_after_timeout_and_repeats():
    track, obstacles = collision_track(0.0)
    frames = local_frames(track, system_id=5)
    timeout = 0.5
    with Receiver(obstacles, config=LiveConfig(silence_timeout=timeout)) as rx:
        rx.send(frames[:10])
        last = rx.of(5)[-1]
        after = len(rx.records)  # watchdog verdicts from here on (a stalled sender may have caused earlier ones)

        def verdicts():
            return [r for r in rx.records[after:] if r.source == WATCHDOG and r.system_id == 5]

        wait_for(lambda: len(verdicts()) >= 2, what="two watchdog records")
        wd = verdicts()
        rx.send(frames[10:15])
    first, second = wd[0], wd[1]
    for r in (first, second):
        assert r.status is Status.UNKNOWN and r.result.alarm is None and r.result.probability is None
        d = r.to_dict()
        assert d["status"] == "UNKNOWN" and d["alarm"] is None and d["index"] is None and d["t"] is None
        assert d["last_t"] == pytest.approx(track.t[9]) and "no accepted position" in d["reason"]
    assert first.silent_for >= timeout and first.wall_time - last.wall_time >= timeout - 0.05
    assert second.silent_for >= first.silent_for + timeout - 1e-6
    resumed = [r for r in rx.of(5, LOCAL_POSITION_NED) if r.result.index >= 10]
    assert [r.status for r in resumed] == [Status.OK] * 5


def test_ned_to_enu_signs_local_and_global():
    calls = []

    class Spy(Monitor):
        def update(self, t, x, y, vx, vy, sigma_position=None, sigma_velocity=None):
            calls.append((t, x, y, vx, vy))
            return super().update(t, x, y, vx, vy, sigma_position, sigma_velocity)

    obstacles = ObstacleSet((square(0.0, 60.0, 10.0, "north"), square(60.0, 0.0, 10.0, "east")))

    def factory(system_id):
        m = build_monitor(obstacles, FAST)
        return Spy(m.filter, m.predictor, m.obstacles, m.config)

    ref = (47.0, 8.0)
    with Receiver(monitor_factory=factory, config=LiveConfig(silence_timeout=120.0, ref=ref)) as rx:
        rx.send([encode_local_position_ned(1, 500, 10.0, -5.0, 3.0, 4.0)])
        rx.send([encode_global_position_int(2, 700, ref[0] + 1e-4, ref[1], 1.0, -2.0)])
        # system 3 flies north (NED x) at 15 m/s from the origin: only "north" may alarm
        rx.send([encode_local_position_ned(3, 1000 + 400 * k, 6.0 * k, 0.0, 15.0, 0.0) for k in range(8)])
    assert calls[0] == (0.5, -5.0, 10.0, 4.0, 3.0)
    t, x, y, vx, vy = calls[1]
    assert t == 0.7 and x == pytest.approx(0.0, abs=1e-6) and y == pytest.approx(11.12, abs=0.02)
    assert (vx, vy) == pytest.approx((-2.0, 1.0))
    r3 = rx.of(3)
    assert r3[-1].result.alarm_within[0].tolist() == [True, False]  # y 42 -> 72 m within 2 s crosses "north"
    assert not any(r.result.alarm_within[:, 1].any() for r in r3)
    assert rx.of(2)[0].source == GLOBAL_POSITION_INT


# --------------------------------------------------------------------------- rules (deterministic clocks)


def _fixed_live(obstacles, config=QUIET, factory=None):
    return LiveMonitor(obstacles, FAST, "udpin:127.0.0.1:0", config, monitor_factory=factory)


def test_watchdog_timing_on_a_fake_clock_and_duplicates_do_not_feed_it():
    live = _fixed_live(ObstacleSet((square(500, 500, 5, "o"),)), LiveConfig(silence_timeout=2.0))
    frame = encode_local_position_ned(1, 1000, 0.0, 0.0, 0.0, 15.0)
    assert live.process_datagram(frame, now=100.0, wall=1.0)[0].status is Status.RESET
    assert live.check_silence(now=101.9, wall=2.9) == []
    (wd,) = live.check_silence(now=102.0, wall=3.0)
    assert wd.source == WATCHDOG and wd.status is Status.UNKNOWN and wd.silent_for == pytest.approx(2.0)
    assert live.check_silence(now=103.0, wall=4.0) == []
    dup = live.process_datagram(frame, now=103.5, wall=4.5)
    assert dup[0].status is Status.SKIPPED and "repeated" in dup[0].result.reason
    assert len(live.check_silence(now=104.0, wall=5.0)) == 1  # the duplicate did not count as a position
    ok = live.process_datagram(encode_local_position_ned(1, 1400, 0.0, 6.0, 0.0, 15.0), now=104.5, wall=5.5)
    assert ok[0].status is Status.OK  # the monitor runs on the vehicle clock: 0.4 s later, no gap
    assert live.check_silence(now=106.4, wall=7.4) == [] and len(live.check_silence(now=106.5, wall=7.5)) == 1


def test_reboot_resets_and_small_reordering_is_skipped():
    live = _fixed_live(ObstacleSet((square(500, 500, 5, "o"),)))
    fr = lambda ms, east: encode_local_position_ned(2, ms, 0.0, east, 0.0, 15.0)  # noqa: E731
    out = [live.process_datagram(fr(100_000 + 400 * k, 6.0 * k), now=k, wall=k)[0] for k in range(6)]
    assert [r.status for r in out] == [Status.RESET] + [Status.OK] * 5
    late = live.process_datagram(fr(100_000 + 400 * 3, 18.0), now=7, wall=7)[0]
    assert late.status is Status.SKIPPED and "earlier" in late.result.reason
    reboot = live.process_datagram(fr(1_500, 40.0), now=8, wall=8)[0]
    assert reboot.status is Status.RESET and "reboot" in reboot.result.reason and reboot.result.index == 0
    after = live.process_datagram(fr(1_900, 46.0), now=9, wall=9)[0]
    assert after.status is Status.OK and after.result.index == 1
    assert live.summary()["reboots"] == 1


def test_local_preferred_over_global_and_invalid_global_fixes_dropped():
    live = _fixed_live(ObstacleSet((square(500, 500, 5, "o"),)))
    g = lambda ms, lat: encode_global_position_int(4, ms, lat, 8.0, 15.0, 0.0)  # noqa: E731
    assert live.process_datagram(encode_global_position_int(4, 100, 0.0, 0.0, 0.0, 0.0), now=0, wall=0) == []
    assert live.tracker.ref is None and live.summary()["invalid_fixes"] == 1
    first = live.process_datagram(g(400, 47.0), now=1, wall=1)[0]
    assert first.source == GLOBAL_POSITION_INT and live.tracker.ref == (47.0, 8.0)
    switch = live.process_datagram(encode_local_position_ned(4, 800, 6.0, 0.0, 15.0, 0.0), now=2, wall=2)[0]
    assert switch.source == LOCAL_POSITION_NED and switch.status is Status.RESET
    assert "LOCAL_POSITION_NED" in switch.result.reason
    assert live.process_datagram(g(1200, 47.0001), now=3, wall=3) == []  # superseded
    both = encode_local_position_ned(4, 1200, 12.0, 0.0, 15.0, 0.0) + g(1200, 47.0001)
    (rec,) = live.process_datagram(both, now=4, wall=4)
    assert rec.source == LOCAL_POSITION_NED and rec.status is Status.OK
    assert live.summary()["superseded"] == 2 and live.summary()["source_switches"] == 1


def test_monitor_failure_is_unknown_not_a_crash():
    class Broken(Monitor):
        def update(self, *args, **kwargs):
            raise RuntimeError("boom")

    obstacles = ObstacleSet((square(0, 0, 5, "o"),))

    def factory(system_id):
        m = build_monitor(obstacles, FAST)
        return Broken(m.filter, m.predictor, m.obstacles, m.config)

    live = _fixed_live(None, factory=factory)
    (r,) = live.process_datagram(encode_local_position_ned(1, 100, 0, 0, 1, 1), now=0, wall=0)
    assert r.status is Status.UNKNOWN and "boom" in r.result.reason and r.result.alarm is None
    assert len(live.check_silence(now=200.0, wall=200.0)) == 1  # a failing monitor does not keep it "alive"
    assert r.result.t == 0.1


def test_reach_table_is_shared_by_every_vehicle_with_its_grid(tmp_path):
    from premonitor.table import TableSpec, precompute, save_table
    spec = TableSpec(speed_min=10.0, speed_max=15.0, speed_cell=0.5, steps=5, inputs=(("turn_rate", -0.3, 0.3, 3),))
    path = save_table(precompute(spec, workers=1), tmp_path / "tiny.npz")
    settings = MonitorSettings(method="reach", table=str(path), horizons=(2.0,), sigma_position=0.3,
                               sigma_velocity=0.1)
    obstacles = ObstacleSet((square(0.0, 40.0, 10.0, "ahead"),))
    live = LiveMonitor(obstacles, settings, "udpin:127.0.0.1:0", QUIET)
    out = []
    for k in range(6):
        for sysid in (1, 2):  # both fly north at 12 m/s; 2 is 200 m east of 1
            frame = encode_local_position_ned(sysid, 400 * k, 4.8 * k, 200.0 * (sysid - 1), 12.0, 0.0)
            out += live.process_datagram(frame, now=k, wall=k)
    monitors = [live.tracker.vehicles[i].monitor for i in (1, 2)]
    assert monitors[0] is not monitors[1] and monitors[0].predictor is monitors[1].predictor
    assert np.array_equal(monitors[0].filter.grid.points, monitors[1].filter.grid.points)
    assert all(r.result.predictor.startswith("reach") and r.status in (Status.RESET, Status.OK) for r in out)
    assert any(r.result.any_alarm for r in out if r.system_id == 1)
    assert not any(r.result.any_alarm for r in out if r.system_id == 2)


# --------------------------------------------------------------------------- CLI


def _obstacle_file(tmp_path: Path, obstacles: ObstacleSet) -> Path:
    lines = []
    for poly in obstacles.obstacles:
        v = np.asarray(poly.vertices)
        lines += ["[[obstacle]]", f'name = "{poly.name}"', 'type = "box"',
                  f"xmin = {float(v[:, 0].min())!r}", f"xmax = {float(v[:, 0].max())!r}",
                  f"ymin = {float(v[:, 1].min())!r}", f"ymax = {float(v[:, 1].max())!r}", ""]
    path = tmp_path / "obstacles.toml"
    path.write_text("\n".join(lines))
    return path


def test_cli_refuses_remote_bind_and_stops_on_max_seconds(tmp_path, capsys):
    from premonitor.cli.main import main
    _, obstacles = collision_track(0.0)
    obs = _obstacle_file(tmp_path, obstacles)
    assert main(["live", "udpin:0.0.0.0:14550", "--obstacles", str(obs)]) == 2
    assert "--allow-remote" in capsys.readouterr().err
    before = signal.getsignal(signal.SIGTERM)
    out = tmp_path / "out.jsonl"
    assert main(["live", "udpin:127.0.0.1:0", "--obstacles", str(obs), "--method", "sampling", "--samples", "20",
                 "--jsonl", str(out), "--max-seconds", "0.3", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "listening on udpin:127.0.0.1:" in err and json.loads(err.strip().splitlines()[-1])["records"] == 0
    assert out.read_text() == "" and signal.getsignal(signal.SIGTERM) is before


def test_cli_subprocess_sigterm_exits_zero_with_output_flushed(tmp_path):
    track, obstacles = collision_track(0.0)
    obs = _obstacle_file(tmp_path, obstacles)
    out = tmp_path / "live.jsonl"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[1] / "src"),
                                                       os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "premonitor.cli.main", "live", "udpin:127.0.0.1:0",
                             "--obstacles", str(obs), "--method", "sampling", "--samples", "20",
                             "--sigma-position", "0.3", "--sigma-velocity", "0.1", "--jsonl", str(out)],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env)
    lines: queue.Queue = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(line) for line in proc.stderr], daemon=True)
    reader.start()
    try:
        port = None
        end = time.monotonic() + DEADLINE
        while port is None:
            line = lines.get(timeout=max(0.1, end - time.monotonic()))
            if "listening on udpin:" in line:
                port = int(line.rsplit(":", 1)[1])
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        frames = local_frames(track, system_id=1)[:34]

        def count() -> int:
            return out.read_text().count("\n") if out.exists() else 0

        for k, frame in enumerate(frames):  # one at a time, each echoed as a flushed line
            sock.sendto(frame, ("127.0.0.1", port))
            sock.sendto(b"\xfd\x05garbage", ("127.0.0.1", port))
            wait_for(lambda: count() >= k + 1, what=f"record {k} in the output file")
        sock.close()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=DEADLINE) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(DEADLINE)
    err = []
    while not lines.empty():
        err.append(lines.get())
    summary = json.loads(err[-1])
    assert summary["stopped_by"] == "signal" and summary["position_messages"] == len(frames)
    assert summary["bad_frames"] == len(frames)
    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(records) == summary["records_written"] >= len(frames)
    messages = [r for r in records if r["source"] == LOCAL_POSITION_NED]
    assert [r["index"] for r in messages] == list(range(len(frames)))
    assert messages[30]["alarm"][0][0] is True and all(r["system_id"] == 1 for r in records)

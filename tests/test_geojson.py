"""GeoJSON per RFC 7946: lon/lat obstacles projected about a reference, mix-ups refused, references round-trip."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from premonitor.geometry.obstacles import ObstacleSet, box
from premonitor.io.errors import InputError
from premonitor.io.geodesy import enu_to_geodetic, geodetic_to_enu
from premonitor.io.obstacles import (GeodeticObstacles, read_geojson_lonlat, read_obstacles, write_obstacles_geojson,
                                     write_obstacles_toml)
from premonitor.io.track import Track, read_track, track_reference, write_track

REF = (40.4406, -79.9959)     # Pittsburgh, near the ALFA flights


def _feature_collection(rings, **extra):
    return {"type": "FeatureCollection", **extra, "features": [
        {"type": "Feature", "properties": {"name": f"o{i}"}, "geometry": {"type": "Polygon", "coordinates": [ring]}}
        for i, ring in enumerate(rings)]}


def _lonlat_box(xmin, xmax, ymin, ymax, ref=REF):
    """The corners of a local-metre box as an RFC 7946 ring, computed independently of the writer."""
    e = np.array([xmin, xmax, xmax, xmin, xmin])
    n = np.array([ymin, ymin, ymax, ymax, ymin])
    lat, lon = enu_to_geodetic(e, n, *ref)
    return np.column_stack([lon, lat]).tolist()


def test_enu_to_geodetic_inverts_the_projection():
    east = np.array([0.0, 12.5, -3000.0, 25000.0, -80000.0])
    north = np.array([0.0, -7.0, 4500.0, -18000.0, 60000.0])
    lat, lon = enu_to_geodetic(east, north, *REF)
    e2, n2 = geodetic_to_enu(lat, lon, *REF)
    assert np.max(np.abs(e2 - east)) < 1e-6 and np.max(np.abs(n2 - north)) < 1e-6
    # a known value: 0.001 deg of longitude on the equator is 111.319 m
    lat, lon = enu_to_geodetic(111.31949079, 0.0, 0.0, 0.0)
    assert float(lon) == pytest.approx(0.001, abs=1e-9) and float(lat) == pytest.approx(0.0, abs=1e-12)


def test_lonlat_geojson_round_trips_against_a_local_metre_box(tmp_path):
    local = ObstacleSet((box(100.0, 105.0, -20.0, -15.0, "o0"), box(-350.0, -340.0, 800.0, 830.0, "o1")))
    toml = tmp_path / "local.toml"
    write_obstacles_toml(local, toml)
    # an RFC 7946 file written by hand (lon, lat order, closed rings) ...
    by_hand = tmp_path / "site.geojson"
    by_hand.write_text(json.dumps(_feature_collection([_lonlat_box(100, 105, -20, -15),
                                                       _lonlat_box(-350, -340, 800, 830)])))
    # ... and one written by the writer
    written = tmp_path / "written.geojson"
    write_obstacles_geojson(local, written, ref=REF)
    doc = json.loads(written.read_text())
    ring = doc["features"][0]["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1] and -80.0 < ring[0][0] < -79.9 and 40.4 < ring[0][1] < 40.5   # [lon, lat]
    from_toml = read_obstacles(toml)
    for path in (by_hand, written):
        projected = read_obstacles(path, ref=REF)
        assert projected.names == from_toml.names
        for a, b in zip(projected.obstacles, from_toml.obstacles):
            va, vb = np.asarray(a.vertices), np.asarray(b.vertices)
            # same corners (as sets: orientation may differ), to a micrometre
            d = np.abs(va[:, None, :] - vb[None, :, :]).max(axis=2)
            assert d.min(axis=1).max() < 1e-6
    # local-metre GeoJSON only with crs="local"
    local_geojson = tmp_path / "local.geojson"
    write_obstacles_geojson(local, local_geojson)
    again = read_obstacles(local_geojson, crs="local")
    assert np.allclose(again.vertices, from_toml.vertices)


@pytest.mark.parametrize("rings, crs, words", [
    ([[[0, 0], [5, 0], [5, 5], [0, 5], [0, 0]]], "wgs84", "look like metres"),            # 5 "degrees" across
    ([[[400, 0], [405, 0], [405, 5], [400, 5], [400, 0]]], "wgs84", "look like metres"),  # out of range
    ([[[-79.9959, 40.4406], [-79.9958, 40.4406], [-79.9958, 40.4407], [-79.9959, 40.4407]]], "local",
     "look like longitude/latitude"),
])
def test_mixups_are_clear_errors(tmp_path, rings, crs, words):
    path = tmp_path / "o.geojson"
    path.write_text(json.dumps(_feature_collection(rings)))
    with pytest.raises(InputError, match=words):
        read_obstacles(path, ref=REF, crs=crs)


def test_degrees_in_a_toml_file_and_other_errors(tmp_path):
    toml = tmp_path / "deg.toml"
    toml.write_text('[[obstacle]]\nxmin = -79.9959\nxmax = -79.9958\nymin = 40.4406\nymax = 40.4407\n')
    with pytest.raises(InputError, match="look like longitude/latitude"):
        read_obstacles(toml)
    path = tmp_path / "o.geojson"
    path.write_text(json.dumps(_feature_collection([_lonlat_box(0, 5, 0, 5)])))
    with pytest.raises(InputError, match="--ref"):
        read_obstacles(path)                                   # lon/lat needs a reference
    swapped = [[lat, lon] for lon, lat in _lonlat_box(0, 5, 0, 5)]
    path.write_text(json.dumps(_feature_collection([swapped])))
    with pytest.raises(InputError, match="swapped"):
        read_obstacles(path, ref=REF)                           # thousands of km from the reference
    path.write_text(json.dumps(_feature_collection([_lonlat_box(0, 5, 0, 5)],
                                                   crs={"type": "name", "properties": {"name": "EPSG:3857"}})))
    with pytest.raises(InputError, match="EPSG:3857"):
        read_obstacles(path, ref=REF)
    path.write_text(json.dumps(_feature_collection([_lonlat_box(0, 5, 0, 5)],
                                                   crs={"type": "name", "properties": {
                                                       "name": "urn:ogc:def:crs:OGC:1.3:CRS84"}})))
    assert len(read_obstacles(path, ref=REF)) == 1


@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_track_reference_round_trips(tmp_path, suffix):
    n = 5
    track = Track(np.arange(n) * 0.4, np.arange(n) * 6.0, np.zeros(n), np.full(n, 15.0), np.zeros(n),
                  metadata={"ref_lat": REF[0], "ref_lon": REF[1]})
    path = tmp_path / f"t{suffix}"
    write_track(track, path)
    back = read_track(path)
    assert track_reference(back) == REF and len(back) == n
    plain = tmp_path / f"p{suffix}"
    write_track(Track(track.t, track.x, track.y, track.vx, track.vy), plain)
    assert track_reference(read_track(plain)) is None
    bad = tmp_path / "bad.csv"
    bad.write_text("# ref_lat: 140.0\n# ref_lon: 8.0\nt,x,y,vx,vy\n0,0,0,1,0\n")
    with pytest.raises(InputError, match="latitude"):
        read_track(bad)


def _stonesoup_csv(path: Path, lat0=REF[0], lon0=REF[1], n=40, speed=15.0):
    """A Stone Soup style log flying east at ``speed``: lat/lon from the exact inverse projection."""
    lines = ["time,timestamp,latitude,longitude,altitude (m),speed,heading,date,groupNb,Vx m/s,Vy m/s"]
    lat, lon = enu_to_geodetic(speed * np.arange(n), np.zeros(n), lat0, lon0)
    for i in range(n):
        lines.append(f"2019-12-09 10:49:{i:02d},{i}.0,{float(lat[i])!r},{float(lon[i])!r},100.0,{speed},90.0,120919,0,{speed},0.0")
    path.write_text("\n".join(lines) + "\n")


def test_converted_track_and_lonlat_obstacles_meet(cli, tmp_path):
    _cli = cli                          # the command line's main, in process (conftest.cli)
    log = tmp_path / "uav.csv"
    _stonesoup_csv(log)
    track_path = tmp_path / "track.csv"
    proc = _cli("convert", str(log), "--format", "stonesoup", "--resample", "0.4", "-o", str(track_path))
    assert proc.returncode == 0, proc.stderr
    assert track_reference(read_track(track_path)) == pytest.approx(REF, abs=1e-12)
    # the obstacle 300 m east of the first fix, in lon/lat; the same one as a local-metre box
    geo = tmp_path / "site.geojson"
    geo.write_text(json.dumps(_feature_collection([_lonlat_box(297.5, 302.5, -2.5, 2.5)])))
    toml = tmp_path / "site.toml"
    toml.write_text('[[obstacle]]\nname = "o0"\nxmin = 297.5\nxmax = 302.5\nymin = -2.5\nymax = 2.5\n')
    runs = {}
    for name, obstacles in (("geo", geo), ("toml", toml)):
        proc = _cli("replay", str(track_path), "--obstacles", str(obstacles), "--samples", "10", "--jsonl", "-")
        assert proc.returncode == 0, proc.stderr
        runs[name] = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [r["probability"] for r in runs["geo"]] == [r["probability"] for r in runs["toml"]]
    assert any(any(row[0] for row in r["alarm"]) for r in runs["geo"] if r["alarm"])
    # a track without a reference: a clear error naming --ref; with --ref it works
    plain = tmp_path / "plain.csv"
    tr = read_track(track_path)
    write_track(Track(tr.t, tr.x, tr.y, tr.vx, tr.vy), plain)
    proc = _cli("replay", str(plain), "--obstacles", str(geo), "--samples", "5")
    assert proc.returncode == 2 and "--ref" in proc.stderr and "Traceback" not in proc.stderr
    proc = _cli("replay", str(plain), "--obstacles", str(geo), "--samples", "5", "--ref", f"{REF[0]},{REF[1]}")
    assert proc.returncode == 0, proc.stderr
    # metres passed as lon/lat: one line, exit 2
    metres = tmp_path / "metres.geojson"
    metres.write_text(json.dumps(_feature_collection([[[297.5, -2.5], [302.5, -2.5], [302.5, 2.5], [297.5, 2.5]]])))
    proc = _cli("replay", str(track_path), "--obstacles", str(metres), "--samples", "5")
    assert proc.returncode == 2 and "--obstacle-crs local" in proc.stderr


def test_live_projects_lonlat_obstacles_about_the_links_first_fix():
    from premonitor.live import GLOBAL_POSITION_INT, LiveConfig, LiveMonitor, encode_global_position_int
    from premonitor.monitor.factory import MonitorSettings
    lat0, lon0 = REF
    ring = np.array(_lonlat_box(117.5, 122.5, -2.5, 2.5, ref=(lat0, lon0)))[:-1]
    geo = GeodeticObstacles(("o0",), (ring,), "test")
    live = LiveMonitor(geo, MonitorSettings(samples_per_point=10), "udpin:127.0.0.1:0",
                       LiveConfig(position_source="global", silence_timeout=120.0))
    n = 20
    lat, lon = enu_to_geodetic(15.0 * 0.4 * np.arange(n), np.zeros(n), lat0, lon0)
    records = []
    for i in range(n):
        frame = encode_global_position_int(1, int(400 * i), float(lat[i]), float(lon[i]), 0.0, 15.0, sequence=i)
        records += live.process_datagram(frame, now=float(i), wall=0.0)
    assert live.tracker.ref == pytest.approx((lat0, lon0), abs=1e-7)
    assert all(r.source == GLOBAL_POSITION_INT for r in records) and len(records) == n
    # the obstacle is 120 m east of the first fix: 2 s ahead of tick 15 (x = 90 m at 15 m/s)
    assert any(r.result.alarm[0, 0] for r in records[13:17])
    assert not any(r.result.alarm[0, 0] for r in records[:8])
    assert records[15].result.alert[0] == 3


def test_multipolygon_and_antimeridian(tmp_path):
    parts = [[_lonlat_box(0, 5, 0, 5)], [_lonlat_box(20, 30, 0, 5)]]
    path = tmp_path / "multi.geojson"
    path.write_text(json.dumps({"type": "Feature", "properties": {"name": "site"},
                                "geometry": {"type": "MultiPolygon", "coordinates": parts}}))
    obstacles = read_obstacles(path, ref=REF)
    assert obstacles.names == ["site.1", "site.2"]
    assert np.allclose(np.asarray(obstacles.obstacles[1].vertices).min(axis=0), [20, 0], atol=1e-6)
    # a 10 m box astride the antimeridian (Fiji): not 360 degrees wide, and where it should be
    ref = (-16.5, 179.99999)
    ring = _lonlat_box(-5, 5, -5, 5, ref=ref)
    assert max(p[0] for p in ring) > 179.9999 and min(p[0] for p in ring) < -179.9999
    path.write_text(json.dumps(_feature_collection([ring])))
    box_ = read_obstacles(path, ref=ref).obstacles[0]
    assert np.allclose(np.sort(np.asarray(box_.vertices), axis=0)[[0, -1]], [[-5, -5], [5, 5]], atol=1e-6)
    # a non-convex ring is refused after projection
    path.write_text(json.dumps(_feature_collection([[p for p in _lonlat_box(0, 10, 0, 10)[:2]] +
                                                    [_lonlat_box(5, 5, 2, 2)[0]] +
                                                    _lonlat_box(0, 10, 0, 10)[2:]])))
    with pytest.raises(InputError):
        read_obstacles(path, ref=REF)

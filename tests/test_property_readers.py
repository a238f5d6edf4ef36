"""Property-based tests (hypothesis) of the track, obstacle and table readers.

Whatever bytes a reader is given, it returns a valid object or raises
:class:`~premonitor.io.errors.InputError` - never another exception - and what it
returns is what the file says (checked against ``float`` of each field and, for
polygons, exact rational orientation).
"""

from __future__ import annotations

import json
import math
import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from premonitor.io.errors import InputError
from premonitor.io.obstacles import read_obstacles
from premonitor.io.track import REQUIRED_COLUMNS, Track, iter_track_chunks, read_track, write_track

# derandomized: CI runs the same examples every time (a local run with max_examples=1500 explored further)
FAST = settings(max_examples=120, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow,
                                                                         HealthCheck.function_scoped_fixture])

number_tokens = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["1e308", "-1e308", "1e309", "nan", "inf", "-inf", "-0", "0x10", "1_000", " 1.5 ", "",
                     "\"2\"", "1e-400", "9" * 400, "abc", "1,5", "\u0661", "\x00"]),
    st.integers(-10**30, 10**30).map(str))


def _write(tmp: Path, name: str, data: bytes | str) -> Path:
    path = tmp / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8", errors="surrogatepass"))
    return path


@pytest.fixture(scope="module")
def tmp():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


def _read_or_input_error(reader, path):
    try:
        return reader(path)
    except InputError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)
        return None


# ---------------------------------------------------------------------------------------- tracks

@FAST
@given(st.binary(max_size=400), st.sampled_from(["t.csv", "t.jsonl"]))
def test_track_reader_on_random_bytes(tmp, data, name):
    track = _read_or_input_error(read_track, _write(tmp, name, data))
    assert track is None or isinstance(track, Track)


@FAST
@given(st.lists(st.sampled_from(list(REQUIRED_COLUMNS) + ["sigma_position", "extra", "t"]), min_size=1,
                max_size=7),
       st.lists(st.lists(number_tokens, min_size=0, max_size=8), min_size=0, max_size=6))
def test_track_reader_on_random_csv_fields(tmp, header, rows):
    text = ",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows)
    path = _write(tmp, "f.csv", text)
    track = _read_or_input_error(read_track, path)
    if track is None:
        return
    assert len(track) == len(rows) >= 1
    for i, row in enumerate(rows):
        for c in REQUIRED_COLUMNS:
            want = float(row[header.index(c)])
            got = float(getattr(track, c)[i])
            assert got == want or (math.isnan(got) and math.isnan(want))


@FAST
@given(st.lists(st.dictionaries(st.sampled_from(list(REQUIRED_COLUMNS) + ["sigma_velocity", "x"]),
                                st.one_of(st.floats(), st.integers(-10**20, 10**20), st.none(), st.text(max_size=5),
                                          st.booleans()), max_size=6), max_size=5))
def test_track_reader_on_random_json_lines(tmp, objects):
    text = "".join(json.dumps(o) + "\n" for o in objects)
    track = _read_or_input_error(read_track, _write(tmp, "f.jsonl", text))
    if track is not None:
        assert len(track) == len(objects)


finite_or_not = st.floats(allow_nan=True, allow_infinity=True)


@FAST
@given(st.lists(st.tuples(*[finite_or_not] * 5), min_size=1, max_size=30), st.sampled_from([".csv", ".jsonl"]),
       st.integers(1, 7))
def test_track_round_trip_and_chunks(tmp, rows, suffix, chunk):
    arr = np.array(rows, dtype=float)
    track = Track(*arr.T)
    path = tmp / f"rt{suffix}"
    if suffix == ".jsonl" and not np.all(np.isfinite(arr)):
        return  # JSON has no NaN/inf (json.dumps writes them as non-standard tokens that json.loads reads back)
    write_track(track, path)
    back = read_track(path)
    chunks = list(iter_track_chunks(path, chunk_rows=chunk))
    assert sum(len(c) for c in chunks) == len(rows) and all(len(c) <= chunk for c in chunks)
    for c in REQUIRED_COLUMNS:
        np.testing.assert_array_equal(getattr(back, c), getattr(track, c))
        np.testing.assert_array_equal(np.concatenate([getattr(k, c) for k in chunks]), getattr(track, c))


# ------------------------------------------------------------------------------------- obstacles

@FAST
@given(st.binary(max_size=300), st.sampled_from(["o.toml", "o.geojson"]))
def test_obstacle_reader_on_random_bytes(tmp, data, name):
    _read_or_input_error(read_obstacles, _write(tmp, name, data))


toml_values = st.one_of(st.integers(-5, 5), st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=3),
                        st.lists(st.integers(0, 3), max_size=3), st.booleans())


@FAST
@given(st.lists(st.one_of(st.dictionaries(st.sampled_from(["type", "xmin", "xmax", "ymin", "ymax", "vertices", "name"]),
                                          toml_values, max_size=6),
                          st.integers(), st.text(max_size=3)), max_size=3))
def test_obstacle_reader_on_random_structures(tmp, entries):
    doc = {"type": "FeatureCollection",
           "features": [{"geometry": e, "properties": e} if isinstance(e, dict) else e for e in entries]}
    _read_or_input_error(read_obstacles, _write(tmp, "o.geojson", json.dumps(doc)))
    toml = "".join("[[obstacle]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in e.items())
                   for e in entries if isinstance(e, dict))
    _read_or_input_error(read_obstacles, _write(tmp, "o.toml", toml or "obstacle = [1, 2]\n"))


coordinate = st.one_of(st.floats(-1e7, 1e7, allow_nan=False), st.floats(-1.0, 1.0).map(lambda v: 5e6 + v * 1e-3))


@FAST
@given(st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=8))
def test_obstacle_polygons_read_are_exactly_ccw_convex(tmp, vertices):
    path = _write(tmp, "p.toml", f'[[obstacle]]\ntype = "polygon"\nvertices = {json.dumps([list(v) for v in vertices])}\n')
    obstacles = _read_or_input_error(read_obstacles, path)
    if obstacles is None:
        return
    v = [(Fraction(x), Fraction(y)) for x, y in obstacles.obstacles[0].vertices.tolist()]
    n = len(v)
    for i in range(n):
        a, b, c = v[i - 1], v[i], v[(i + 1) % n]
        assert (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]) > 0
    given_pts = {(float(x), float(y)) for x, y in vertices}
    assert {tuple(p) for p in obstacles.obstacles[0].vertices.tolist()} <= given_pts


# ------------------------------------------------------------------------------------------ tables

@pytest.fixture(scope="module")
def table_bytes(tmp):
    from premonitor.table import TableSpec, precompute, save_table
    spec = TableSpec(speed_min=10.0, speed_max=11.0, speed_cell=0.5, steps=2, inputs=(("turn_rate", -0.1, 0.1, 2),))
    path = tmp / "tiny.npz"
    save_table(precompute(spec, workers=1), path)
    return path.read_bytes()


@FAST
@given(st.binary(max_size=300))
def test_table_reader_on_random_bytes(tmp, data):
    from premonitor.table import load_table
    _read_or_input_error(load_table, _write(tmp, "r.npz", data))


@FAST
@given(st.data())
def test_table_reader_on_corrupted_tables(tmp, table_bytes, data):
    from premonitor.table import load_table
    raw = bytearray(table_bytes)
    how = data.draw(st.sampled_from(["flip", "truncate"]))
    if how == "flip":
        for _ in range(data.draw(st.integers(1, 4))):
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] ^= data.draw(st.integers(1, 255))
    else:
        raw = raw[:data.draw(st.integers(0, len(raw) - 1))]
    table = _read_or_input_error(load_table, _write(tmp, "c.npz", bytes(raw)))
    if table is not None:  # a flip in zip padding or metadata can leave the arrays intact: they must be
        good = load_table(_write(tmp, "good.npz", table_bytes))
        np.testing.assert_array_equal(table.vertices, good.vertices)


def test_table_with_an_unsupported_zip_version_is_an_input_error(tmp, table_bytes):
    """Found by the test above: a flipped bit in a zip header's 'version needed' raised NotImplementedError."""
    from premonitor.table import load_table
    raw = bytearray(table_bytes)
    entry = raw.rindex(b"PK\x01\x02", 0, raw.rindex(b"vertices.npy"))  # its central directory entry
    raw[entry + 6:entry + 8] = (109).to_bytes(2, "little")          # version needed: "zip file version 10.9"
    with pytest.raises(InputError, match="not a readable reach table"):
        load_table(_write(tmp, "v.npz", bytes(raw)))

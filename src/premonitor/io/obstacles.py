"""Obstacle files: TOML or GeoJSON, local ENU metres.

TOML::

    [[obstacle]]
    name = "mast"          # optional
    type = "box"
    xmin = 10.0
    xmax = 15.0
    ymin = -2.5
    ymax = 2.5

    [[obstacle]]
    type = "polygon"
    vertices = [[0, 0], [5, 0], [2, 4]]

GeoJSON: a FeatureCollection (or a single Feature / geometry) of ``Polygon``
geometries whose coordinates are local ENU metres (not lon/lat); the first ring
is used and polygons with holes are refused; ``properties.name`` names it.
Polygons must be convex.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np

from premonitor.geometry.obstacles import ConvexPolygon, ObstacleSet, box
from premonitor.io._common import read_text
from premonitor.io.errors import InputError


def _number(value, source: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(source, f"{what} must be a finite number, got {value!r}")
    return float(value)


def _polygon(vertices, name: str, source: str) -> ConvexPolygon:
    if not isinstance(vertices, list) or not all(isinstance(p, list) and len(p) >= 2 for p in vertices):
        raise InputError(source, f"obstacle {name!r}: vertices must be a list of [x, y] pairs")
    pts = [[_number(p[0], source, f"obstacle {name!r} vertex"), _number(p[1], source, f"obstacle {name!r} vertex")]
           for p in vertices]
    if len(pts) > 1 and pts[0] == pts[-1]:
        pts = pts[:-1]  # closed ring
    try:
        return ConvexPolygon(np.array(pts), name)
    except ValueError as exc:
        raise InputError(source, str(exc)) from None


def _from_toml(text: str, source: str) -> list[ConvexPolygon]:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, f"invalid TOML: {exc}") from None
    entries = doc.get("obstacle", doc.get("obstacles"))
    if not isinstance(entries, list) or not entries:
        raise InputError(source, "no [[obstacle]] tables found")
    out = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise InputError(source, f"obstacle {i}: expected a [[obstacle]] table, got {type(entry).__name__}")
        name = str(entry.get("name", f"obstacle{i}"))
        kind = entry.get("type", "box" if "xmin" in entry else "polygon")
        if kind == "box":
            missing = [k for k in ("xmin", "xmax", "ymin", "ymax") if k not in entry]
            if missing:
                raise InputError(source, f"obstacle {name!r}: box needs {', '.join(missing)}")
            try:
                out.append(box(*(_number(entry[k], source, f"obstacle {name!r} {k}")
                                 for k in ("xmin", "xmax", "ymin", "ymax")), name=name))
            except ValueError as exc:
                raise InputError(source, str(exc)) from None
        elif kind == "polygon":
            out.append(_polygon(entry.get("vertices"), name, source))
        else:
            raise InputError(source, f"obstacle {name!r}: unknown type {kind!r} (box or polygon)")
    return out


def _from_geojson(text: str, source: str) -> list[ConvexPolygon]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(source, f"invalid JSON: {exc.msg}", exc.lineno) from None
    if not isinstance(doc, dict):
        raise InputError(source, "GeoJSON must be an object")
    features = doc.get("features") if doc.get("type") == "FeatureCollection" else [doc]
    if not isinstance(features, list) or not features:
        raise InputError(source, "no features")
    out = []
    for i, feature in enumerate(features):
        geometry = feature.get("geometry", feature) if isinstance(feature, dict) else None
        props = (feature.get("properties") or {}) if isinstance(feature, dict) else {}
        props = props if isinstance(props, dict) else {}
        name = str(props.get("name", f"obstacle{i}"))
        if not isinstance(geometry, dict) or geometry.get("type") != "Polygon":
            raise InputError(source, f"feature {i}: only Polygon geometries are supported")
        rings = geometry.get("coordinates")
        if not isinstance(rings, list) or not rings:
            raise InputError(source, f"feature {i}: Polygon has no coordinates")
        if len(rings) > 1:
            raise InputError(source, f"feature {i}: polygons with holes are not supported")
        out.append(_polygon(rings[0], name, source))
    return out


def read_obstacles(path: str | Path) -> ObstacleSet:
    """Read obstacles from a ``.toml`` or ``.geojson``/``.json`` file.

    Raises
    ------
    InputError
        On a missing file, a syntax error, a missing field, a non-finite
        number or a non-convex polygon.
    """
    path = Path(path)
    source = str(path)
    text = read_text(path)
    if path.suffix.lower() in (".geojson", ".json"):
        polygons = _from_geojson(text, source)
    else:
        polygons = _from_toml(text, source)
    names = [p.name for p in polygons]
    if len(set(names)) != len(names):
        raise InputError(source, "obstacle names must be unique")
    return ObstacleSet(tuple(polygons))


def write_obstacles_toml(obstacles: ObstacleSet, path: str | Path) -> None:
    """Write obstacles as TOML polygons (round-trips through :func:`read_obstacles`)."""
    lines = []
    for o in obstacles.obstacles:
        verts = ", ".join(f"[{x!r}, {y!r}]" for x, y in o.vertices.tolist())
        lines += ["[[obstacle]]", f"name = {json.dumps(o.name)}", 'type = "polygon"', f"vertices = [{verts}]", ""]
    Path(path).write_text("\n".join(lines), encoding="utf-8")

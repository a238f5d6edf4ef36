"""Obstacle files: TOML (local ENU metres) or GeoJSON (RFC 7946: WGS84 longitude/latitude).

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

GeoJSON: a FeatureCollection (or a single Feature / geometry) of ``Polygon`` or
``MultiPolygon`` geometries (the parts of a MultiPolygon named ``NAME.1``,
``NAME.2``, ...); polygons with holes are refused; ``properties.name`` names it.
Polygons must be convex.  Per RFC 7946 the positions are ``[longitude,
latitude(, altitude)]`` in WGS84 degrees; they are projected onto the monitor's
ENU plane about a reference point (:func:`premonitor.io.geodesy.geodetic_to_enu`,
the projection every geodetic track reader uses), so obstacles and a track
converted about the same reference meet.  GeoJSON in local ENU metres (not RFC
7946) is read only with ``crs="local"`` (``--obstacle-crs local``).

Mix-ups get a clear error instead of obstacles in the wrong place:

* lon/lat GeoJSON whose numbers are out of the degree ranges, or a polygon
  wider than :data:`MAX_OBSTACLE_DEGREES`, "looks like metres";
* a projected vertex farther than :data:`MAX_REFERENCE_DISTANCE` from the
  reference: wrong reference point, or latitude and longitude swapped;
* local-metre obstacles (TOML or GeoJSON with ``crs="local"``) whose numbers are
  all in the degree ranges and whose polygons are all smaller than
  :data:`MIN_OBSTACLE_METRES` "look like degrees".
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from premonitor.geometry.obstacles import ConvexPolygon, ObstacleSet, box
from premonitor.io._common import read_text
from premonitor.io.errors import InputError
from premonitor.io.geodesy import enu_to_geodetic, geodetic_to_enu

#: Coordinate systems of :func:`read_obstacles`: RFC 7946 lon/lat, or local ENU metres.
OBSTACLE_CRS = ("wgs84", "local")
#: A lon/lat polygon wider than this many degrees (about 55 km) is taken for metres.
MAX_OBSTACLE_DEGREES = 0.5
#: Local-metre polygons all smaller than this (m), with every number in the degree ranges, are taken for degrees.
MIN_OBSTACLE_METRES = 0.05
#: A projected obstacle vertex farther than this (m) from the reference point is an error.
MAX_REFERENCE_DISTANCE = 200e3
_WGS84_NAMES = ("urn:ogc:def:crs:OGC:1.3:CRS84", "urn:ogc:def:crs:OGC::CRS84", "EPSG:4326",
                "urn:ogc:def:crs:EPSG::4326", "WGS84", "CRS84")


def _number(value, source: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(source, f"{what} must be a finite number, got {value!r}")
    return float(value)


def _points(vertices, name: str, source: str) -> list[list[float]]:
    """``[[x, y], ...]`` of a ring (finite numbers; a closing repeat of the first vertex dropped)."""
    if not isinstance(vertices, list) or not all(isinstance(p, list) and len(p) >= 2 for p in vertices):
        raise InputError(source, f"obstacle {name!r}: vertices must be a list of [x, y] pairs")
    pts = [[_number(p[0], source, f"obstacle {name!r} vertex"), _number(p[1], source, f"obstacle {name!r} vertex")]
           for p in vertices]
    if len(pts) > 1 and pts[0] == pts[-1]:
        pts = pts[:-1]  # closed ring
    return pts


def _polygon(vertices, name: str, source: str) -> ConvexPolygon:
    pts = _points(vertices, name, source)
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


def _geojson_rings(text: str, source: str) -> tuple[dict, list[tuple[str, list]]]:
    """The document and ``(name, exterior ring)`` of every Polygon feature."""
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
        kind = geometry.get("type") if isinstance(geometry, dict) else None
        if kind not in ("Polygon", "MultiPolygon"):
            raise InputError(source, f"feature {i}: only Polygon and MultiPolygon geometries are supported")
        parts = [geometry.get("coordinates")] if kind == "Polygon" else geometry.get("coordinates")
        if not isinstance(parts, list) or not parts:
            raise InputError(source, f"feature {i}: {kind} has no coordinates")
        for k, rings in enumerate(parts):      # a MultiPolygon's parts are obstacles NAME.1, NAME.2, ...
            if not isinstance(rings, list) or not rings:
                raise InputError(source, f"feature {i}: {kind} has no coordinates")
            if len(rings) > 1:
                raise InputError(source, f"feature {i}: polygons with holes are not supported")
            out.append((name if kind == "Polygon" else f"{name}.{k + 1}", rings[0]))
    return doc, out


def _from_geojson(text: str, source: str) -> list[ConvexPolygon]:
    """Polygons of a GeoJSON file in local ENU metres (``crs="local"``)."""
    _, rings = _geojson_rings(text, source)
    return [_polygon(ring, name, source) for name, ring in rings]


def _check_not_degrees(polygons: list[ConvexPolygon], source: str) -> None:
    """Refuse local-metre obstacles that look like longitude/latitude degrees."""
    if not polygons:
        return
    verts = np.concatenate([p.vertices for p in polygons])
    in_range = bool(np.all(np.abs(verts[:, 0]) <= 180) and np.all(np.abs(verts[:, 1]) <= 90))
    largest = max(float(np.ptp(p.vertices, axis=0).max()) for p in polygons)
    if in_range and largest < MIN_OBSTACLE_METRES and np.abs(verts).max() > 1.0:
        raise InputError(source, f"coordinates look like longitude/latitude degrees, not metres (largest obstacle "
                                 f"{largest:.2g} m across, e.g. {verts[0].tolist()}): read them as WGS84 GeoJSON "
                                 "(the default, --obstacle-crs wgs84) or convert them to local ENU metres")


@dataclass(frozen=True)
class GeodeticObstacles:
    """Obstacles as read from RFC 7946 GeoJSON, before projection.

    Attributes
    ----------
    names : tuple of str
    rings : tuple of numpy.ndarray
        ``(V, 2)`` exterior rings as ``(longitude, latitude)`` degrees.
    source : str
        File they came from (for messages).
    """

    names: tuple[str, ...]
    rings: tuple[np.ndarray, ...]
    source: str = "obstacles"

    def project(self, ref: tuple[float, float]) -> ObstacleSet:
        """Project onto the ENU plane about ``ref = (lat, lon)`` degrees (InputError on a mix-up)."""
        lat0, lon0 = float(ref[0]), float(ref[1])
        if not (math.isfinite(lat0) and math.isfinite(lon0) and abs(lat0) <= 90 and abs(lon0) <= 180):
            raise InputError(self.source, f"reference point ({lat0}, {lon0}) is not a latitude/longitude in degrees")
        polygons = []
        for name, ring in zip(self.names, self.rings):
            east, north = geodetic_to_enu(ring[:, 1], ring[:, 0], lat0, lon0)
            far = float(np.hypot(east, north).max())
            if far > MAX_REFERENCE_DISTANCE:
                raise InputError(self.source, f"obstacle {name!r} is {far / 1e3:.0f} km from the reference point "
                                              f"({lat0:.6f}, {lon0:.6f}): wrong reference (--ref LAT,LON), or "
                                              "latitude and longitude swapped (GeoJSON is [lon, lat])")
            polygons.append(_polygon(np.column_stack([east, north]).tolist(), name, self.source))
        return ObstacleSet(tuple(polygons))


def read_geojson_lonlat(path: str | Path) -> GeodeticObstacles:
    """Read RFC 7946 GeoJSON polygons as WGS84 ``(lon, lat)`` rings, checked to be degrees.

    Raises
    ------
    InputError
        On a syntax error, a non-Polygon feature, a ``crs`` member naming
        another system, numbers outside the degree ranges or a polygon wider
        than :data:`MAX_OBSTACLE_DEGREES` (metres written as GeoJSON).
    """
    path = Path(path)
    source = str(path)
    doc, rings = _geojson_rings(read_text(path), source)
    crs = doc.get("crs")
    if crs is not None:
        name = str((crs.get("properties") or {}).get("name", crs)) if isinstance(crs, dict) else str(crs)
        if not any(name.upper().endswith(w.upper()) for w in _WGS84_NAMES):
            raise InputError(source, f"'crs' names {name!r}: RFC 7946 GeoJSON is WGS84 longitude/latitude; "
                                     "reproject it, or for local ENU metres pass --obstacle-crs local")
    names, out = [], []
    for name, ring in rings:
        lonlat = np.array(_points(ring, name, source), dtype=float)   # convexity is checked once projected
        bad = ~((np.abs(lonlat[:, 0]) <= 180) & (np.abs(lonlat[:, 1]) <= 90))
        # longitudes relative to the first vertex, so a polygon across the antimeridian is not 360 degrees wide
        relative = np.column_stack([(lonlat[:, 0] - lonlat[0, 0] + 180.0) % 360.0 - 180.0, lonlat[:, 1]])
        extent = float(np.ptp(relative, axis=0).max())
        if bad.any() or extent > MAX_OBSTACLE_DEGREES:
            example = lonlat[int(np.argmax(bad))] if bad.any() else lonlat[0]
            why = "outside longitude/latitude ranges" if bad.any() else f"{extent:g} degrees across"
            raise InputError(source, f"obstacle {name!r}: coordinates look like metres, not WGS84 degrees ({why}, "
                                     f"e.g. {example.tolist()}): RFC 7946 GeoJSON is [longitude, latitude]; for "
                                     "local ENU metres pass --obstacle-crs local")
        names.append(name)
        out.append(np.array(lonlat, dtype=float))
    return GeodeticObstacles(tuple(names), tuple(out), source)


def is_geodetic_file(path: str | Path, crs: str = "wgs84") -> bool:
    """True if ``path`` is read as lon/lat and needs a reference point (GeoJSON with ``crs="wgs84"``)."""
    return Path(path).suffix.lower() in (".geojson", ".json") and crs == "wgs84"


def read_obstacles(path: str | Path, *, ref: tuple[float, float] | None = None, crs: str = "wgs84") -> ObstacleSet:
    """Read obstacles from a ``.toml`` or ``.geojson``/``.json`` file, in ENU metres.

    Parameters
    ----------
    path : str or pathlib.Path
    ref : (lat, lon), optional
        Reference point of the ENU plane for lon/lat GeoJSON (required then).
    crs : {"wgs84", "local"}
        How GeoJSON coordinates are read: RFC 7946 lon/lat (default) or local
        ENU metres.  TOML is always local metres.

    Raises
    ------
    InputError
        On a missing file, a syntax error, a missing field, a non-finite
        number, a non-convex polygon, lon/lat GeoJSON without ``ref``, or
        coordinates that do not look like the system they are read in.
    """
    path = Path(path)
    source = str(path)
    if crs not in OBSTACLE_CRS:
        raise InputError(source, f"unknown obstacle crs {crs!r} ({' or '.join(OBSTACLE_CRS)})")
    if is_geodetic_file(path, crs):
        geo = read_geojson_lonlat(path)
        if ref is None:
            raise InputError(source, "GeoJSON obstacles are WGS84 longitude/latitude (RFC 7946) and need a "
                                     "reference point: --ref LAT,LON, or a track converted from a geodetic log "
                                     "(it records its reference); for local ENU metres pass --obstacle-crs local")
        polygons = list(geo.project(ref).obstacles)
    elif path.suffix.lower() in (".geojson", ".json"):
        polygons = _from_geojson(read_text(path), source)
        _check_not_degrees(polygons, source)
    else:
        polygons = _from_toml(read_text(path), source)
        _check_not_degrees(polygons, source)
    names = [p.name for p in polygons]
    if len(set(names)) != len(names):
        raise InputError(source, "obstacle names must be unique")
    return ObstacleSet(tuple(polygons))


def write_obstacles_geojson(obstacles: ObstacleSet, path: str | Path, ref: tuple[float, float] | None = None) -> None:
    """Write obstacles as GeoJSON: RFC 7946 lon/lat about ``ref``, or local metres when ``ref`` is None.

    Rings are closed and counter-clockwise (RFC 7946's right-hand rule) and
    round-trip through :func:`read_obstacles` with the same ``ref`` (or
    ``crs="local"``).
    """
    features = []
    for o in obstacles.obstacles:
        v = np.asarray(o.vertices, dtype=float)
        x, y = v[:, 0], v[:, 1]
        if 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) < 0:
            v = v[::-1]
        if ref is not None:
            lat, lon = enu_to_geodetic(v[:, 0], v[:, 1], float(ref[0]), float(ref[1]))
            v = np.column_stack([lon, lat])
        ring = v.tolist() + [v[0].tolist()]
        features.append({"type": "Feature", "properties": {"name": o.name},
                         "geometry": {"type": "Polygon", "coordinates": [ring]}})
    Path(path).write_text(json.dumps({"type": "FeatureCollection", "features": features}, indent=1) + "\n",
                          encoding="utf-8")


def write_obstacles_toml(obstacles: ObstacleSet, path: str | Path) -> None:
    """Write obstacles as TOML polygons (round-trips through :func:`read_obstacles`)."""
    lines = []
    for o in obstacles.obstacles:
        verts = ", ".join(f"[{x!r}, {y!r}]" for x, y in o.vertices.tolist())
        lines += ["[[obstacle]]", f"name = {json.dumps(o.name)}", 'type = "polygon"', f"vertices = [{verts}]", ""]
    Path(path).write_text("\n".join(lines), encoding="utf-8")

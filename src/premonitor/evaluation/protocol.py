"""The Section VI evaluation protocol, made precise (see ``docs/evaluation.md``).

Pure functions, no predictor involved:

* :func:`load_tracks` reads any supported flight files and resamples them to
  ``h`` (0.4 s);
* :func:`find_candidates` lists every admissible prediction point ``t0`` of every
  track (8 s of gap-free history before it, the longest horizon after it, speed
  high enough for a heading) and classifies it straight or curved by the true
  heading change over the longest horizon;
* :func:`draw_segments` draws up to ``n`` of each class with a seeded generator;
* :func:`place_obstacles` puts one 5 x 5 m square per (horizon, distance):
  distance 0 centred on the true position at ``t0 + N h``, distance ``d`` moved
  ``d`` metres perpendicular to the true direction of travel there, on a side
  drawn by a seeded generator;
* :func:`ground_truth` decides COLLISION / SAFE from the true track for both
  questions (at ``t0 + N h``; at any step ``1..N``).

"True" positions are the track's own (GPS) measurements, resampled: the data
hold no better reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from premonitor import libm
from premonitor.geometry.obstacles import ObstacleSet, square
from premonitor.geometry.tests import points_in_convex_polygons
from premonitor.io.errors import InputError
from premonitor.io.track import Track

STRAIGHT = "straight"
CURVED = "curved"


@dataclass(frozen=True)
class ProtocolConfig:
    """Every constant of the protocol.

    Attributes
    ----------
    h : float
        Step (s); tracks are resampled to it.
    history : float
        Seconds of history fed to the filter before ``t0`` (8 s = 20 steps).
    horizons : tuple of float
        Horizons (s), each a whole number of steps.
    distances : tuple of float
        Obstacle distances (m) from the true position at ``t0 + N h``.
    obstacle_side : float
        Side of the square obstacles (m).
    segments : int
        Total segments wanted: ``ceil(segments / 2)`` straight and
        ``floor(segments / 2)`` curved, fewer when the data hold fewer.
    straight_max_deg, curved_min_deg : float
        Classification by ``max_n |psi(t0 + n h) - psi(t0)|`` over ``n = 1..N_max``
        (unwrapped velocity heading): straight if <= ``straight_max_deg``, curved
        if >= ``curved_min_deg``; segments in between are not used.
    min_speed : float
        Every row of a segment must have at least this ground speed (m/s), so
        that the heading is defined.
    seed : int
        Seed of the segment draw, the obstacle sides and the sampler.
    """

    h: float = 0.4
    history: float = 8.0
    horizons: tuple[float, ...] = (2.0, 4.0, 6.0)
    distances: tuple[float, ...] = (0.0, 10.0, 20.0, 50.0, 70.0, 100.0, 200.0)
    obstacle_side: float = 5.0
    segments: int = 200
    straight_max_deg: float = 10.0
    curved_min_deg: float = 30.0
    min_speed: float = 3.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.h > 0 and math.isfinite(self.h)):
            raise ValueError("h must be positive")
        if self.segments < 1:
            raise ValueError("segments must be >= 1")
        if not self.horizons or any(not (v > 0 and math.isfinite(v)) for v in self.horizons):
            raise ValueError("horizons must be positive")
        if any(not (d >= 0 and math.isfinite(d)) for d in self.distances) or not self.distances:
            raise ValueError("distances must be finite and >= 0")
        if not 0 <= self.straight_max_deg < self.curved_min_deg:
            raise ValueError("need 0 <= straight_max_deg < curved_min_deg")
        self.history_steps  # validates
        self.horizon_steps

    @property
    def horizon_steps(self) -> tuple[int, ...]:
        return tuple(_whole_steps(v, self.h, "horizon") for v in self.horizons)

    @property
    def history_steps(self) -> int:
        return _whole_steps(self.history, self.h, "history")

    @property
    def max_steps(self) -> int:
        return max(self.horizon_steps)

    def to_dict(self) -> dict:
        return {"h": self.h, "history_s": self.history, "history_steps": self.history_steps,
                "horizons_s": list(self.horizons), "horizon_steps": list(self.horizon_steps),
                "distances_m": list(self.distances), "obstacle_side_m": self.obstacle_side,
                "segments": self.segments, "straight_max_deg": self.straight_max_deg,
                "curved_min_deg": self.curved_min_deg, "min_speed": self.min_speed, "seed": self.seed}


def _whole_steps(seconds: float, h: float, what: str) -> int:
    n = round(seconds / h)
    if n < 1 or abs(n * h - seconds) > 1e-9 * max(1.0, seconds):
        raise InputError(f"--{what}", f"{seconds:g} s is not a whole number of {h:g} s steps")
    return int(n)


@dataclass(frozen=True)
class Segment:
    """One prediction point: track ``track_index``, row ``i0`` of the resampled track."""

    track_index: int
    track_name: str
    i0: int
    t0: float
    kind: str              # STRAIGHT or CURVED
    heading_change: float  # max |psi(t0 + n h) - psi(t0)| over n = 1..N_max (rad)
    speed: float           # ground speed at t0 (m/s)

    def to_dict(self) -> dict:
        return {"track": self.track_name, "track_index": self.track_index, "i0": self.i0, "t0": self.t0,
                "type": self.kind, "heading_change_deg": math.degrees(self.heading_change), "speed": self.speed}


def load_tracks(paths, h: float = 0.4, format: str = "auto") -> list[Track]:
    """Read every flight in ``paths`` (files or ALFA sequence folders) and resample to ``h``.

    Raises :class:`InputError` for no paths, an unreadable file or a track too
    short to resample.
    """
    from premonitor.io.flight import read_flight
    from premonitor.io.resample import resample
    paths = list(paths or ())
    if not paths:
        raise InputError("--data", "no flight files given")
    tracks = []
    for p in paths:
        if not Path(p).exists():
            raise InputError(str(p), "file not found")
        track = read_flight(p, format=format)
        tracks.append(resample(track, h))
    return tracks


def headings(track: Track) -> np.ndarray:
    """Unwrapped velocity heading (rad, CCW from east); NaN where the velocity is not finite."""
    psi = libm.arctan2(track.vy, track.vx)
    out = np.full(len(track), np.nan)
    ok = np.isfinite(psi)
    # unwrap within finite runs only (segments never span a NaN row)
    idx = np.flatnonzero(ok)
    if len(idx):
        runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
        for r in runs:
            out[r] = np.unwrap(psi[r])
    return out


def find_candidates(tracks: list[Track], config: ProtocolConfig = ProtocolConfig()) -> list[Segment]:
    """Every admissible, classified prediction point of every track (in track and time order).

    A row ``i0`` is admissible when rows ``i0 - history_steps .. i0 + N_max`` are
    all finite, exactly ``h`` apart (no gap) and at least ``min_speed`` fast.
    """
    hist, nmax, h = config.history_steps, config.max_steps, config.h
    out = []
    for ti, track in enumerate(tracks):
        n = len(track)
        if n < hist + nmax + 1:
            continue
        finite = np.isfinite(track.t) & np.isfinite(track.x) & np.isfinite(track.y) & \
            np.isfinite(track.vx) & np.isfinite(track.vy)
        speed = np.hypot(track.vx, track.vy)
        good = finite & (np.nan_to_num(speed) >= config.min_speed)
        dt_ok = np.zeros(n, dtype=bool)
        dt_ok[1:] = np.abs(np.diff(track.t) - h) <= 1e-6   # row i joined to row i-1 by one step
        psi = headings(track)
        for i0 in range(hist, n - nmax):
            a, b = i0 - hist, i0 + nmax + 1
            if not good[a:b].all() or not dt_ok[a + 1:b].all():
                continue
            change = float(np.max(np.abs(psi[i0 + 1:b] - psi[i0])))
            deg = math.degrees(change)
            if deg <= config.straight_max_deg:
                kind = STRAIGHT
            elif deg >= config.curved_min_deg:
                kind = CURVED
            else:
                continue
            out.append(Segment(ti, track.name, i0, float(track.t[i0]), kind, change, float(speed[i0])))
    return out


def draw_segments(candidates: list[Segment], config: ProtocolConfig = ProtocolConfig()) -> list[Segment]:
    """Draw ``ceil(segments/2)`` straight and ``floor(segments/2)`` curved candidates without replacement.

    ``numpy.random.default_rng(seed)`` draws the straight set first, then the
    curved one; a class with fewer candidates is taken whole.  Returned straight
    first, each class in (track, time) order.
    """
    rng = np.random.default_rng(config.seed)
    want = {STRAIGHT: (config.segments + 1) // 2, CURVED: config.segments // 2}
    chosen = []
    for kind in (STRAIGHT, CURVED):
        pool = [c for c in candidates if c.kind == kind]
        k = min(want[kind], len(pool))
        if k == 0:
            continue
        pick = np.sort(rng.choice(len(pool), size=k, replace=False))
        chosen += [pool[i] for i in pick]
    return chosen


@dataclass(frozen=True)
class SegmentObstacles:
    """The ``H x D`` obstacles of one segment, flattened horizon-major into one set.

    Obstacle ``j * D + k`` belongs to horizon ``j`` and distance ``k``.
    """

    obstacles: ObstacleSet
    centres: np.ndarray      # (H, D, 2)
    sides: np.ndarray        # (H, D) +1 left of the direction of travel, -1 right
    reference: np.ndarray    # (H, 2) true position at t0 + N h
    direction: np.ndarray    # (H, 2) unit true direction of travel there

    def index(self, j: int, k: int) -> int:
        return j * self.centres.shape[1] + k


def draw_sides(rng: np.random.Generator, n_horizons: int, n_distances: int) -> np.ndarray:
    """``(H, D)`` sides, +1 (left) or -1 (right), one fair draw each."""
    return np.where(rng.random((n_horizons, n_distances)) < 0.5, 1.0, -1.0)


def place_obstacles(track: Track, i0: int, config: ProtocolConfig, sides: np.ndarray) -> SegmentObstacles:
    """Obstacles of the segment at row ``i0`` (see module docstring); ``sides`` is ``(H, D)`` of +-1.

    The direction of travel at ``t0 + N h`` is the measured velocity there; the
    left normal is that direction turned 90 degrees counter-clockwise.  The
    squares are axis-aligned (ENU), side ``obstacle_side``.
    """
    steps, dist = config.horizon_steps, np.asarray(config.distances, dtype=float)
    H, D = len(steps), len(dist)
    sides = np.asarray(sides, dtype=float).reshape(H, D)
    ref = np.array([[track.x[i0 + n], track.y[i0 + n]] for n in steps])
    vel = np.array([[track.vx[i0 + n], track.vy[i0 + n]] for n in steps])
    direction = vel / np.linalg.norm(vel, axis=1, keepdims=True)
    left = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    centres = ref[:, None, :] + (sides * dist[None, :])[..., None] * left[:, None, :]
    polys = [square(centres[j, k, 0], centres[j, k, 1], config.obstacle_side, name=f"h{config.horizons[j]:g}s_d{dist[k]:g}m")
             for j in range(H) for k in range(D)]
    return SegmentObstacles(ObstacleSet(tuple(polys)), centres, sides, ref, direction)


def ground_truth(track: Track, i0: int, config: ProtocolConfig, placed: SegmentObstacles) -> tuple[np.ndarray, np.ndarray]:
    """``(H, D)`` bool ground truth from the true track: (at ``t0 + N h``, at any step ``1..N``).

    Each horizon is checked against its own obstacles only.
    """
    steps = config.horizon_steps
    H, D = placed.centres.shape[:2]
    nmax = max(steps)
    future = np.stack([track.x[i0 + 1:i0 + nmax + 1], track.y[i0 + 1:i0 + nmax + 1]], axis=-1)   # (N, 2)
    inside = points_in_convex_polygons(future, placed.obstacles.vertices).reshape(nmax, H, D)     # (N, H, D)
    at = np.zeros((H, D), dtype=bool)
    within = np.zeros((H, D), dtype=bool)
    for j, n in enumerate(steps):
        at[j] = inside[n - 1, j]
        within[j] = inside[:n, j].any(axis=0)
    return at, within


@dataclass
class SegmentInputs:
    """Everything the runner needs for one segment (built by :func:`prepare_segments`)."""

    segment: Segment
    obstacles: SegmentObstacles
    truth_at: np.ndarray       # (H, D)
    truth_within: np.ndarray   # (H, D)
    extra: dict = field(default_factory=dict)


def prepare_segments(tracks: list[Track], segments: list[Segment], config: ProtocolConfig) -> list[SegmentInputs]:
    """Obstacles (sides from ``default_rng([seed, 1])``, in segment order) and ground truth of each segment."""
    rng = np.random.default_rng([config.seed, 1])
    out = []
    H, D = len(config.horizons), len(config.distances)
    for seg in segments:
        track = tracks[seg.track_index]
        placed = place_obstacles(track, seg.i0, config, draw_sides(rng, H, D))
        at, within = ground_truth(track, seg.i0, config, placed)
        out.append(SegmentInputs(seg, placed, at, within))
    return out

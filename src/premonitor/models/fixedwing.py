"""A manoeuvre-aware fixed-wing forward model over the coordinated-turn dynamics.

The vehicle model is the CT model (:mod:`premonitor.models.ct`, state ``x, vx, y, vy``,
input the turn rate ``Omega``); the filter's grid point ``Omega_0`` is the turn rate
of the step that ended at the measurement.  What changes is the forward model,
i.e. which futures the reach sets must contain (docs/forward-model.md):

* **bank limit** -- a coordinated turn at bank ``phi`` has ``Omega = g tan(phi) / v``,
  so ``|Omega| <= g tan(phi_max) / v``;
* **roll rate** -- the bank changes by at most ``p_max h`` per step, so the turn
  rate of one step differs from the previous step's by at most
  ``R(v) = g (tan(phi_max) - tan(phi_max - p_max h)) / v`` (``tan`` is convex on
  ``[0, pi/2)``, so the largest change of ``tan`` over a bank step lies at the limit);
* **turn-rate band** (the *steady* mode) -- ``|Omega_n - Omega_0| <= b_n = B - (B - b_1) r^(n - 1)``
  for every step ``n`` of the horizon (the band opens from ``b_1`` towards ``B``): the pilot or autopilot holds its turn within ``B``;
  ``B`` is calibrated from flight data (``premonitor calibrate``) to a stated
  coverage.  The *manoeuvre* mode drops the band: any roll-in or roll-out at the
  physical limits;
* **speed band** (calibrated) -- the ground speed that moves the vehicle in step ``n``
  differs from the initial ground speed by at most ``a_n = A - (A - a_1) r_a^(n - 1)``
  (m/s, along the track: the turn-rate bounds already hold the ground-track heading,
  which is where slip and wind show); not accumulated step by step; **floored at 0**: the moving
  speed of step ``n`` lies in ``[max(0, v_lo - a_n), v_hi + a_n]``.  The ground speed is the magnitude
  of the ground velocity, never negative; a reversal of the direction of motion is a heading change
  of pi, which the turn-rate and heading bounds govern.  So at slow cells (``a_n >= v_lo``) a
  "backward move" is not a future of the model.  The engine's step uses the relative change
  ``along_n`` in ``[-a_n / v_lo, a_n / v_lo]`` (it contains the floor, ``along_n = -1``, and the
  absolute band), the support bounds the step length ``L_n >= 0``; the manoeuvre mode's band may be
  ``manoeuvre_speed_scale`` times wider (1 in calibrated specs); the manoeuvre mode may have a distance
  band of its own (``manoeuvre_distance_scale``);
* **heading and distance bands** (steady mode, calibrated) -- the heading turned by step ``n``
  beyond the constant turn, ``psi_n - n h Omega_0``, lies in a band that is a falling fraction of the
  per-step band's worst case ``h (b_1 + ... + b_n)``, with its own profile on the side away from the turn
  and on the side towards it; the distance flown beyond ``n h |c_0|`` lies in a band that is a fraction
  of ``h (a_1 + ... + a_n)``.  They enter through :meth:`FixedWingForwardModel.position_support` only;
* **velocity disturbance** -- optionally, each body-frame velocity component also
  changes by at most ``velocity_disturbance`` per step, accumulated (Ex. 5.1's form);
* **measurement error** -- the initial box holds every true velocity within
  ``velocity_error`` (Euclidean, m/s) of the measured one: speed cell widened by it
  and lateral velocity up to it (so the sets hold for a velocity measured with that
  error, heading error included, with no rotation bound needed).

Step ``n`` (1-based) applies the CT step with the turn rate ``Omega_0 + delta_n``, with
``delta_n`` in ``[-min(b_n, n R), min(b_n, n R)]`` intersected with the bank limit
(``Omega_0 + delta_n`` in ``[-Omega_max, Omega_max]``, widened to include ``Omega_0``
itself for a grid point beyond the limit), where ``R`` and ``Omega_max`` are taken at
the lowest speed the cell can have reached by step ``n`` (the widest bounds).  Each
``delta_n`` is a fresh symbol: the set covers every turn-rate sequence inside these
per-step intervals, in particular every sequence that obeys the roll-rate and bank
limits and the band (it does not use the roll-rate limit *between* steps beyond the
ramp ``n R``, which only loosens).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from premonitor import libm
from premonitor.models.base import NUMPY_OPS, Ops
from premonitor.models.ct import CoordinatedTurn

GRAVITY = 9.80665
"""Standard gravity (m/s^2)."""

SPEED_FLOOR = 0.5
"""Speeds below this (m/s) are taken as this when bounding turn rates (bounds then are huge anyway)."""

TIGHT_CANDIDATES = 96
"""Candidate polygon directions of ``tight_sets`` (every 4th is one of the 24 uniform ones, bit for bit)."""

TIGHT_FINE_STEPS = 8
"""Steps (from the first) whose ``tight_sets`` polygons choose among all candidates; later steps (wide sets, where
the candidates gained < 1 % of area) get the uniform 24-gon of their tight bounds, at a third of the cost."""


@dataclass(frozen=True)
class FixedWingParameters:
    """Physical and calibrated bounds of the fixed-wing forward model.

    Attributes
    ----------
    bank_limit : float
        Largest bank angle (deg); PX4 ``FW_R_LIM`` 50, ArduPlane ``LIM_ROLL_CD`` 45.
    roll_rate : float
        Largest roll rate (deg/s); PX4 ``FW_R_RMAX`` 70.
    turn_rate_band : float
        Steady mode: largest deviation (rad/s) of any step's turn rate from the
        turn rate at the measurement, over the whole horizon (calibrated).
    band_first_step, band_rate : float
        Steady mode: the band opens from ``b_1`` towards ``B`` geometrically,
        ``|Omega_n - Omega_0| <= b_n = B - (B - min(b_1, B)) band_rate^(n - 1)`` (rad/s;
        rate in [0, 1); calibrated; the default ``b_1`` 100 is a constant band ``B``).
    velocity_disturbance : float
        Per-step change (m/s) of each body-frame velocity component, accumulated.
    speed_band, speed_band_first_step, speed_band_rate : float
        Speed band ``a_n = A - (A - min(a_1, A)) rate^(n - 1)`` (m/s), the same form: step ``n``
        moves the vehicle along its (turned) initial velocity with the ground speed changed
        by at most ``a_n``; 0 = none.
    velocity_error : float
        Measurement error (m/s, Euclidean) of the velocity the sets must cover.
    position_box : float
        Half width (m) of the initial position box; larger position errors are
        handled at run time by growing the obstacles (exact, translation invariance).
    heading_band_fraction, heading_band_first_fraction, heading_band_rate : float
        Steady mode: the heading turned by step ``n`` differs from the constant turn at the
        grid point by at most ``c_n = f_n h (b_1 + ... + b_n)``, ``|psi_n - n h Omega_0| <= c_n``, with
        ``f_n = F + (max(f_1, F) - F) rate^(n - 1)`` (``F`` the fraction, ``f_1`` the first step's): a
        cumulative band (turn-rate deviations rarely stay at the band's edge, so the data's heading
        deviations are a fraction of the per-step band's worst case, falling with ``n``; calibrated).
        ``F`` 0 = no heading band.  For a turning grid point (``|Omega_0| >= turning_threshold``)
        this is the *outer* side, away from the turn (roll-out, reversal); the inner side (the turn
        tightened) has its own profile below; a grid point below the threshold gets the larger of the two
        on both sides.
    heading_band_in_fraction, heading_band_in_first_fraction, heading_band_in_rate : float
        The inner side's profile, same form (0: the outer side's, a symmetric band).  The bank limit
        already caps a tightening turn; the data's inner side is about half the outer one.
    turning_threshold : float
        Turn rate (rad/s) from which a grid point counts as *turning* (default 0.1: about 10 deg of
        bank at 18 m/s); below it the grid point is *straight*.
    distance_band_fraction, distance_band_first_fraction, distance_band_rate : float
        Steady mode: the distance flown by step ``n`` differs from ``n h |c_0|`` by at most
        ``E_n = f_n h (a_1 + ... + a_n)`` (``a_m`` the speed band, ``f_n`` of the same form),
        ``|h sum_{m <= n} (s_m - |c_0|)| <= E_n`` with ``s_m = (1 + along_m) |c_0|`` the moving speed of
        step ``m`` and ``|c_0|`` the true initial speed (calibrated).  ``F`` 0 = no distance band.
    manoeuvre_speed_scale : float
        Manoeuvre mode: the speed band times this (>= 1; 1 in calibrated specs, where the speed band is
        fitted at ``max(coverage, 0.99)`` and bounds both modes).
    manoeuvre_distance_scale : float
        Manoeuvre mode: distance band ``E_n`` times ``manoeuvre_speed_scale`` times this (fitted at the
        speed band's coverage, an assumption like that band); 0 = none.
    manoeuvre_probability : float
        Probability, per prediction, that the turn rate leaves the band (or the heading or
        the distance leaves its band) within the table's horizon (calibrated upper bound).  0: steady sets only (one piece per
        set); > 0: every set carries a second piece, the manoeuvre set (band dropped)
        joined with the steady set, weighted by this probability at run time.
    tight_sets : float
        1 (opt-in): tighter sound sets (docs/forward-model.md, "Tighter sets"): the distance-banded support
        bound sums by parts on the per-step cosine bounds themselves (each prefix length in its box), and the
        engine asks the support bounds in :data:`TIGHT_CANDIDATES` directions, each set keeping its own at most
        24 of those half-planes, or the uniform 24-gon or the zonotope where smaller.  2 (opt-in): level 1 and, per
        cell, direction and step, the smaller of its bound and the exact maximum over the relative speed changes with
        one initial speed for every step (:class:`_SpeedChain`; docs/forward-model.md, "Level 2").  0 (the default):
        the sets as before (table bytes unchanged).
    manoeuvre_probability_straight, manoeuvre_probability_turning : float
        Optional *mode-aware* manoeuvre probabilities: the weight of the manoeuvre piece of a grid point
        with ``|Omega_0| < turning_threshold`` (straight) and of one at or beyond it (turning), each an
        upper bound on the probability that a window starting at a grid point of that class leaves the
        steady mode (``premonitor calibrate --mode-aware``: a per-class finite-sample bound).  Both 0
        (the default): every grid point gets ``manoeuvre_probability``.  Used only when
        ``manoeuvre_probability > 0`` (the table has a manoeuvre piece).
    lateral_band, lateral_band_power : float
        Optional *lateral band* of the steady mode (opt-in, ``premonitor calibrate --lateral-band``;
        docs/forward-model.md, "Lateral band"): after step ``n`` the position lies within
        ``L_n = lateral_band (n h)^lateral_band_power`` metres across the constant-turn path of the true
        initial state at the grid point's turn rate (the component normal to that path's heading at step ``n``).
        The table clips each steady polygon to the strip this allows for every initial state of the cell's box
        (:meth:`FixedWingForwardModel.lateral_strip`).  0 (the default): no lateral band (tables unchanged).
    turn_decay : float
        Optional *decaying nominal turn* of the steady mode (opt-in, ``premonitor calibrate --turn-decay``;
        docs/forward-model.md, "Decaying nominal turn"): the steady bands are centred on the turn rate
        ``Omega_0 (1 - turn_decay)^(n - 1)`` in step ``n`` instead of the constant ``Omega_0`` (turn rate band
        ``|Omega_n - Omega_0 (1 - d)^(n - 1)| <= b_n``, heading band about the heading of that path
        (:meth:`nominal_heading`), lateral band across that path); the roll-rate and bank limits stay relative to
        ``Omega_0``.  In ``[0, 1)``; 0 (the default): the constant turn (tables unchanged).
    lateral_band_relative : float
        1: the lateral band is relative to the initial speed, ``s L_n`` metres for a true initial speed ``s``
        (``L_n`` then in seconds, ``premonitor calibrate --lateral-band relative``: an offset across the path grows
        with the speed, so a band in metres holds slow cells loosely and fast ones tightly); 0 (the default): in
        metres.
    """

    bank_limit: float = 50.0
    roll_rate: float = 70.0
    turn_rate_band: float = 0.3
    band_first_step: float = 100.0
    band_rate: float = 0.0
    velocity_disturbance: float = 0.3
    speed_band: float = 0.0
    speed_band_first_step: float = 100.0
    speed_band_rate: float = 0.0
    velocity_error: float = 0.6
    position_box: float = 0.1
    manoeuvre_probability: float = 0.0
    manoeuvre_speed_scale: float = 1.0
    manoeuvre_distance_scale: float = 0.0
    heading_band_fraction: float = 0.0
    heading_band_first_fraction: float = 0.0
    heading_band_rate: float = 0.0
    heading_band_in_fraction: float = 0.0
    heading_band_in_first_fraction: float = 0.0
    heading_band_in_rate: float = 0.0
    turning_threshold: float = 0.1
    distance_band_fraction: float = 0.0
    distance_band_first_fraction: float = 0.0
    distance_band_rate: float = 0.0
    manoeuvre_probability_straight: float = 0.0
    manoeuvre_probability_turning: float = 0.0
    tight_sets: float = 0.0
    lateral_band: float = 0.0
    lateral_band_power: float = 0.0
    lateral_band_relative: float = 0.0
    turn_decay: float = 0.0

    def __post_init__(self) -> None:
        for name in ("band_rate", "speed_band_rate", "heading_band_rate", "distance_band_rate",
                     "heading_band_in_rate"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {getattr(self, name)!r}")
        for name in ("bank_limit", "roll_rate", "turn_rate_band", "velocity_disturbance", "velocity_error",
                     "position_box", "manoeuvre_probability", "band_first_step", "speed_band",
                     "speed_band_first_step", "heading_band_fraction", "distance_band_fraction",
                     "heading_band_first_fraction", "distance_band_first_fraction", "heading_band_in_fraction",
                     "heading_band_in_first_fraction", "turning_threshold", "manoeuvre_speed_scale",
                     "manoeuvre_distance_scale", "lateral_band", "lateral_band_power"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(self.turn_decay) and 0.0 <= self.turn_decay < 1.0):
            raise ValueError(f"turn_decay must be in [0, 1), got {self.turn_decay!r}")
        if self.lateral_band_relative not in (0.0, 1.0):
            raise ValueError(f"lateral_band_relative must be 0 or 1, got {self.lateral_band_relative!r}")
        if self.lateral_band > 0 and not 0.0 < self.lateral_band_power <= 4.0:
            raise ValueError(f"lateral_band_power must be in (0, 4] with a lateral band, got {self.lateral_band_power!r}")
        if self.tight_sets not in (0.0, 1.0, 2.0):
            raise ValueError(f"tight_sets must be 0, 1 or 2, got {self.tight_sets!r}")
        if not 0.0 < self.bank_limit < 89.0:
            raise ValueError(f"bank_limit must be in (0, 89) deg, got {self.bank_limit!r}")
        for name in ("manoeuvre_probability", "manoeuvre_probability_straight", "manoeuvre_probability_turning"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")

    @property
    def mode_aware(self) -> bool:
        """Whether the manoeuvre probability depends on the grid point's class (straight / turning)."""
        return self.manoeuvre_probability_straight > 0 or self.manoeuvre_probability_turning > 0

    def manoeuvre_probabilities(self, turn_rate) -> np.ndarray:
        """Weight of the manoeuvre piece per grid point ``turn_rate`` (rad/s): the class's probability
        (straight below ``turning_threshold``, turning at or beyond it) when :attr:`mode_aware`, else
        ``manoeuvre_probability`` for every grid point; 0 everywhere when the table has no manoeuvre piece."""
        omega0 = np.asarray(turn_rate, dtype=float)
        if self.manoeuvre_probability <= 0:
            return np.zeros(omega0.shape)
        if not self.mode_aware:
            return np.full(omega0.shape, self.manoeuvre_probability)
        return np.where(np.abs(omega0) < self.turning_threshold, self.manoeuvre_probability_straight,
                        self.manoeuvre_probability_turning)

    def speed_deviation(self, n: int) -> float:
        """Speed band ``a_n`` (m/s) of step ``n`` (1-based)."""
        top = self.speed_band
        return top - (top - min(self.speed_band_first_step, top)) * self.speed_band_rate ** (n - 1)

    def band(self, n: int) -> float:
        """Steady-mode band (rad/s) of step ``n`` (1-based)."""
        top = self.turn_rate_band
        return top - (top - min(self.band_first_step, top)) * self.band_rate ** (n - 1)

    def nominal_turn_rate(self, n: int, turn_rate):
        """The steady mode's nominal turn rate of step ``n`` (1-based): ``Omega_0 (1 - turn_decay)^(n - 1)``
        (``Omega_0`` itself without a decay)."""
        if self.turn_decay == 0.0:
            return turn_rate
        return np.asarray(turn_rate, dtype=float) * (1.0 - self.turn_decay) ** (n - 1)

    def nominal_heading(self, n: int, h: float, turn_rate):
        """Heading (rad) turned by the nominal path after step ``n`` (1-based): ``n h Omega_0`` without a decay,
        else ``h Omega_0 sum_{m <= n} (1 - turn_decay)^(m - 1)``."""
        if self.turn_decay == 0.0:
            return n * h * turn_rate
        keep = 1.0 - self.turn_decay
        return h * np.asarray(turn_rate, dtype=float) * ((1.0 - keep ** n) / self.turn_decay)

    def nominal_path(self, n: int, h: float, turn_rate) -> tuple[np.ndarray, np.ndarray]:
        """``(position (..., 2), heading (...))`` after step ``n`` (1-based) of the nominal path at unit initial
        speed from the origin along +x: exact CT steps at the nominal turn rates (a constant turn: the arc)."""
        om = np.asarray(turn_rate, dtype=float)
        pos = np.zeros(om.shape + (2,))
        psi = np.zeros(om.shape)
        for m in range(1, n + 1):
            w = self.nominal_turn_rate(m, om) * np.ones_like(om)
            half = 0.5 * w * h
            length = h * np.sinc(half / np.pi)
            pos[..., 0] += length * np.cos(psi + half)
            pos[..., 1] += length * np.sin(psi + half)
            psi = psi + w * h
        return pos, psi

    def heading_deviation(self, n: int, h: float, inner: bool = False) -> float:
        """Steady-mode heading band ``c_n`` (rad) after step ``n`` (1-based), the outer side or (``inner``)
        the inner side of a turn; ``inf`` without one."""
        top, first, rate = self.heading_band_fraction, self.heading_band_first_fraction, self.heading_band_rate
        if top <= 0:
            return math.inf
        if inner and self.heading_band_in_fraction > 0:
            top, first, rate = self.heading_band_in_fraction, self.heading_band_in_first_fraction, self.heading_band_in_rate
        f = top + (max(first, top) - top) * rate ** (n - 1)
        return f * h * sum(self.band(m) for m in range(1, n + 1))

    def heading_interval(self, n: int, h: float, turn_rate) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``[lo, hi]`` (rad) on ``psi_n - n h Omega_0`` per grid point ``turn_rate`` (steady mode); with a
        ``turn_decay``, on ``psi_n`` minus the nominal path's heading (:meth:`nominal_heading`).

        Outer side away from the turn, inner side towards it; grid points with
        ``|Omega_0| < turning_threshold`` get the larger side both ways.
        """
        omega0 = np.asarray(turn_rate, dtype=float)
        outer = self.heading_deviation(n, h)
        inner = self.heading_deviation(n, h, inner=True)
        both = max(outer, inner)
        turning = np.abs(omega0) >= self.turning_threshold
        lo = np.where(turning, np.where(omega0 > 0, -outer, -inner), -both)
        hi = np.where(turning, np.where(omega0 > 0, inner, outer), both)
        return lo, hi

    def lateral_deviation(self, n: int, h: float) -> float:
        """Steady-mode lateral band ``L_n`` after step ``n`` (1-based): metres, or with ``lateral_band_relative``
        metres per m/s of the initial speed; ``inf`` without one."""
        if self.lateral_band <= 0:
            return math.inf
        return self.lateral_band * (n * h) ** self.lateral_band_power

    def distance_deviation(self, n: int, h: float) -> float:
        """Steady-mode distance band ``E_n`` (m) after step ``n`` (1-based); ``inf`` without one."""
        top = self.distance_band_fraction
        if top <= 0:
            return math.inf
        f = top + (max(self.distance_band_first_fraction, top) - top) * self.distance_band_rate ** (n - 1)
        return f * h * sum(self.speed_deviation(m) for m in range(1, n + 1))

    def max_turn_rate(self, speed) -> np.ndarray:
        """Bank-limited turn rate ``g tan(phi_max) / v`` (rad/s) at ``speed`` (m/s)."""
        v = np.maximum(np.asarray(speed, dtype=float), SPEED_FLOOR)
        return GRAVITY * math.tan(math.radians(self.bank_limit)) / v

    def max_turn_rate_change(self, speed, h: float) -> np.ndarray:
        """Largest change of the turn rate in one step of ``h`` s (rad/s) at ``speed``."""
        v = np.maximum(np.asarray(speed, dtype=float), SPEED_FLOOR)
        phi = math.radians(self.bank_limit)
        dphi = math.radians(self.roll_rate) * h
        return GRAVITY * (math.tan(phi) - math.tan(max(phi - dphi, -phi))) / v


class _SpeedChain:
    """``tight_sets = 2``: the exact maximum of ``sum_n w_n eps_n`` over the relative speed changes, step by step.

    Problem (one per cell and direction): ``eps_n`` in ``[-lo_n, hi_n]`` (the speed band relative to the cell's
    lowest speed, floored at -1), prefix sums ``S_n = eps_1 + ... + eps_n`` in ``[-F_n, F_n]`` (the distance band
    over ``h |c_0|``); ``w_n`` the step's weight (its cosine bound, times the step's lowest sinc where negative).
    The value as a function of ``S_n``, ``V_n(S) = max {sum_{m <= n} w_m eps_m : S_n = S}``, is concave and piecewise
    linear: a left end ``(S, V)`` and one segment per step, slope ``w_m``, length ``lam_m``, in falling slope order.
    A step adds its segment (the hypograph's Minkowski sum with the step's segment) and shifts the left end by
    ``-lo_n``; the band then cuts the domain to ``[-F_n, F_n]``: from the left end off the steepest segments, from
    the right end off the flattest.  The maximum of ``V_n`` is the left value plus the positive segments.  Exact
    arithmetic for the relaxation (the caller adds the rounding margin); each cell's and direction's arithmetic is
    its own (columns can be dropped, :meth:`keep_columns`)."""

    def __init__(self, B: int, D: int, steps: int) -> None:
        self.left = np.zeros((B, D))
        self.value = np.zeros((B, D))
        self.slope = np.zeros((B, D, steps))
        self.length = np.zeros((B, D, steps))
        self.n = 0

    def keep_columns(self, stride: int) -> None:
        """Keep every ``stride``-th direction."""
        self.left = np.ascontiguousarray(self.left[:, ::stride])
        self.value = np.ascontiguousarray(self.value[:, ::stride])
        self.slope = np.ascontiguousarray(self.slope[:, ::stride])
        self.length = np.ascontiguousarray(self.length[:, ::stride])

    def add(self, weight: np.ndarray, lo: np.ndarray, hi: np.ndarray, band: np.ndarray) -> np.ndarray:
        """Add a step (weights ``(B, D)``, ``eps`` in ``[-lo, hi]`` and ``|S| <= band``, each ``(B,)``); returns
        ``W_n + max V_n`` ``(B, D)``: the largest ``sum_{m <= n} w_m (1 + eps_m)``."""
        k = self.n
        self.n += 1
        self.slope[:, :, k] = weight
        self.length[:, :, k] = (hi + lo)[:, None]
        self.left -= lo[:, None]
        self.value -= weight * lo[:, None]
        slope, length = self.slope[:, :, :k + 1], self.length[:, :, :k + 1]
        F = band[:, None]
        cut = np.maximum(-F - self.left, 0.0)                   # off the left end: steepest segments first
        if np.any(cut > 0):
            order = np.argsort(-slope, axis=2, kind="stable")
            lam = np.take_along_axis(length, order, axis=2)
            before = np.cumsum(lam, axis=2) - lam
            gone = np.clip(cut[:, :, None] - before, 0.0, lam)
            self.value += np.sum(gone * np.take_along_axis(slope, order, axis=2), axis=2)
            self.left += cut
            np.put_along_axis(length, order, lam - gone, axis=2)
        cut = np.maximum(self.left + np.sum(length, axis=2) - F, 0.0)   # off the right end: flattest first
        if np.any(cut > 0):
            order = np.argsort(slope, axis=2, kind="stable")
            lam = np.take_along_axis(length, order, axis=2)
            before = np.cumsum(lam, axis=2) - lam
            gone = np.clip(cut[:, :, None] - before, 0.0, lam)
            np.put_along_axis(length, order, lam - gone, axis=2)
        best = self.value + np.sum(length * np.maximum(slope, 0.0), axis=2)
        return np.sum(slope, axis=2) + best


def _outward(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half width whose interval contains ``[lo, hi]`` in floating point."""
    lo = np.nextafter(lo, -np.inf)
    hi = np.nextafter(hi, np.inf)
    mid = 0.5 * (lo + hi)
    rad = np.nextafter(np.maximum(hi - mid, mid - lo), np.inf)
    return mid, rad


@dataclass(frozen=True)
class FixedWingForwardModel:
    """CT dynamics with bank-limited, roll-rate-limited turn rates (module docstring).

    ``steady=False`` gives the manoeuvre mode (no band).  Disturbances: body-frame
    velocity changes ``w1, w2`` and the turn-rate deviation ``delta`` of the step;
    their per-cell, per-step bounds come from :meth:`step_disturbance_bounds`
    (the reachability engine's hook); :meth:`disturbance_half_widths` gives the
    largest ones (for samplers and records).
    """

    parameters: FixedWingParameters = FixedWingParameters()
    h: float = 0.4
    steady: bool = True
    model: CoordinatedTurn = CoordinatedTurn()
    n_disturbances: int = 5

    @property
    def support_candidates(self) -> int:
        """Candidate polygon directions the engine asks the bounds in (0: the uniform ones only); the engine's
        optional attribute (docs/reachability.md, "Per-set polygon directions")."""
        return TIGHT_CANDIDATES if self.parameters.tight_sets else 0

    def speed_deviation(self, n: int) -> float:
        """Speed band (m/s) of step ``n`` (1-based) in this mode (the manoeuvre mode's is scaled up)."""
        a = self.parameters.speed_deviation(n)
        return a if self.steady else a * max(self.parameters.manoeuvre_speed_scale, 1.0)

    def distance_deviation(self, n: int) -> float:
        """Distance band (m) after step ``n`` (1-based) in this mode; ``inf`` without one."""
        p = self.parameters
        if self.steady:
            return p.distance_deviation(n, self.h)
        if p.manoeuvre_distance_scale <= 0:
            return math.inf
        return p.manoeuvre_distance_scale * max(p.manoeuvre_speed_scale, 1.0) * p.distance_deviation(n, self.h)

    def disturbance_half_widths(self) -> np.ndarray:
        """Largest half widths: ``w_vx, w_vy`` (m/s), relative speed and slip deviations, turn-rate deviation."""
        p = self.parameters
        band = 2.0 * float(p.max_turn_rate(SPEED_FLOOR))
        if self.steady:
            band = min(band, p.turn_rate_band)
        rel = self.speed_deviation(10 ** 6) / 10.0    # relative to 10 m/s (for samplers; the engine uses per-cell bounds)
        return np.array([p.velocity_disturbance, p.velocity_disturbance, rel, rel, band])

    def lateral_strip(self, n: int, speed_low, speed_high, turn_rate, radius) -> tuple[np.ndarray, np.ndarray] | None:
        """Bounds ``[lo, hi]`` on ``nu . p`` of every steady position ``p`` after step ``n`` (1-based) that the
        lateral band allows, per cell; ``nu = (-sin(Omega_0 t), cos(Omega_0 t))``, ``t = n h`` (body frame of the
        measurement); None without a lateral band or in the manoeuvre mode.

        A true initial state of the cell's box (:meth:`initial_box`) has position ``p_0`` (``|p_0| <= sqrt(2)``
        ``position_box``) and velocity ``u = s (cos phi, sin phi)`` with ``s`` in ``[s_lo, s_hi]`` and ``|phi| <=
        delta``, ``delta = atan(velocity_error / u_x,min)``.  Its constant-turn path at ``Omega_0`` is at ``p_0 + s
        R(phi) m`` after ``t``, ``m = (sin(Omega_0 t), 1 - cos(Omega_0 t)) / Omega_0``, heading ``phi + Omega_0
        t``; the band says ``|nu_phi . (p - p_0) - s nu_0 . m| <= L_n`` (``nu_phi = R(phi) nu``: rotation commutes
        with ``m``'s map, so the path's lateral offset ``s c``, ``c = nu . m = -(1 - cos(Omega_0 t)) / Omega_0``,
        does not depend on ``phi``).  With ``|nu . p - nu_phi . p| <= 2 sin(delta / 2) |p|`` and ``|p| <= radius``
        (a bound on the set's positions, e.g. its polygon's largest vertex norm),
        ``nu . p`` lies in ``[min(s c) - w, max(s c) + w]``, ``w = L_n + sqrt(2) position_box + 2 sin(delta / 2)
        radius``, widened by a relative 1e-9 (rounding).  With ``lateral_band_relative`` the band is ``s L_n``:
        ``[min_s s (c - L_n) - w', max_s s (c + L_n) + w']``, ``w'`` without ``L_n`` (both ends linear in ``s``, so
        taken at ``s_lo`` or ``s_hi``).  A cell whose box reaches ``u_x <= 0`` (heading unknown)
        or ``delta >= pi / 4`` gets ``(-inf, inf)``.
        """
        p = self.parameters
        if not self.steady or p.lateral_band <= 0:
            return None
        speed_low = np.asarray(speed_low, dtype=float)
        speed_high = np.asarray(speed_high, dtype=float)
        omega = np.asarray(turn_rate, dtype=float)
        radius = np.asarray(radius, dtype=float)
        err = max(p.velocity_error, 0.0)
        ux_lo = np.maximum(speed_low - err, 0.0)
        ux_hi = speed_high + err
        s_lo, s_hi = ux_lo, np.hypot(ux_hi, err)
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = np.where(ux_lo > 0, np.arctan2(err, ux_lo), np.pi)
        t = n * self.h
        if p.turn_decay > 0:
            # the nominal path's offset along its own normal at step n (rotation commutes with the path's map)
            pos, psi = p.nominal_path(n, self.h, omega)
            c = -np.sin(psi) * pos[..., 0] + np.cos(psi) * pos[..., 1]
        else:
            half = 0.5 * omega * t
            tiny = np.abs(omega) < 1e-12
            c = -np.where(tiny, 0.5 * omega * t * t, 2.0 * np.sin(half) ** 2 / np.where(tiny, 1.0, omega))
        band = p.lateral_deviation(n, self.h)
        relative = bool(p.lateral_band_relative)
        width = ((0.0 if relative else band) + math.sqrt(2.0) * p.position_box
                 + 2.0 * np.sin(0.5 * np.minimum(delta, np.pi)) * radius)
        own = band if relative else 0.0              # the band's part that scales with the speed
        lo = np.minimum(s_lo * (c - own), s_hi * (c - own)) - width
        hi = np.maximum(s_lo * (c + own), s_hi * (c + own)) + width
        margin = 1e-9 * (1.0 + radius + np.abs(lo) + np.abs(hi))
        bad = ~(delta < 0.25 * np.pi) | ~np.isfinite(lo) | ~np.isfinite(hi)
        lo = np.where(bad, -np.inf, lo - margin)
        hi = np.where(bad, np.inf, hi + margin)
        return lo, hi

    def lateral_normal(self, n: int, turn_rate) -> np.ndarray:
        """``(..., 2)`` the direction ``nu`` of :meth:`lateral_strip` after step ``n`` (1-based): the normal of the
        nominal path's heading (``(-sin(Omega_0 t), cos(Omega_0 t))`` for the constant turn)."""
        omega = np.asarray(turn_rate, dtype=float)
        if self.parameters.turn_decay > 0:
            psi = self.parameters.nominal_heading(n, self.h, omega)
        else:
            psi = omega * n * self.h
        return np.stack([-np.sin(psi), np.cos(psi)], axis=-1)

    def initial_box(self, speed_low: float, speed_high: float) -> tuple[np.ndarray, np.ndarray]:
        p = self.parameters
        lateral = max(p.velocity_error, 0.0)
        low = np.array([-p.position_box, max(speed_low - p.velocity_error, 0.0), -p.position_box, -lateral])
        high = np.array([p.position_box, speed_high + p.velocity_error, p.position_box, lateral])
        return low, high

    def turn_rate_interval(self, step: int, speed_low, turn_rate) -> tuple[np.ndarray, np.ndarray]:
        """Turn rates ``[lo, hi]`` (rad/s) step ``step`` (0-based) may use, per cell.

        ``speed_low`` is the lowest initial speed of each cell (the initial box's),
        ``turn_rate`` the grid point ``Omega_0``.
        """
        p = self.parameters
        n = step + 1
        # lowest speed reachable by the start of step n: each step changes the speed by <= sqrt(2) w
        v = (np.asarray(speed_low, dtype=float) - (n - 1) * math.sqrt(2.0) * p.velocity_disturbance
             - math.sqrt(2.0) * self.speed_deviation(n))
        ramp = n * p.max_turn_rate_change(v, self.h)
        omega0 = np.asarray(turn_rate, dtype=float)
        limit = p.max_turn_rate(v)
        if self.steady and p.turn_decay > 0:
            # the band about the nominal (decaying) turn rate, the roll-rate ramp and bank limit about Omega_0
            centre = p.nominal_turn_rate(n, omega0)
            band = p.band(n)
            lo = np.maximum(np.maximum(omega0 - ramp, centre - band), np.minimum(-limit, omega0))
            hi = np.minimum(np.minimum(omega0 + ramp, centre + band), np.maximum(limit, omega0))
            # no steady trajectory where the two disagree: the physical interval there (a superset, sound)
            empty = lo > hi
            lo = np.where(empty, np.maximum(omega0 - ramp, np.minimum(-limit, omega0)), lo)
            hi = np.where(empty, np.minimum(omega0 + ramp, np.maximum(limit, omega0)), hi)
            return lo, hi
        if self.steady:
            ramp = np.minimum(ramp, p.band(n))
        lo = np.maximum(omega0 - ramp, np.minimum(-limit, omega0))
        hi = np.minimum(omega0 + ramp, np.maximum(limit, omega0))
        return lo, hi

    def step_disturbance_bounds(self, step: int, low: np.ndarray, high: np.ndarray,
                                inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-cell centres and half widths ``(B, 5)`` of step ``step``'s disturbances.

        ``low``/``high`` are the cells' initial boxes ``(B, 4)``, ``inputs`` the grid
        points ``(B, 1)``.  Intervals are rounded outward.
        """
        p = self.parameters
        B = low.shape[0]
        omega0 = inputs[:, 0]
        lo, hi = self.turn_rate_interval(step, low[:, 1], omega0)
        mid, rad = _outward(lo - omega0, hi - omega0)
        centre = np.zeros((B, 5))
        half = np.empty((B, 5))
        half[:, :2] = p.velocity_disturbance
        # relative deviation: |v| >= the box's lowest speed, so a_n / that covers a deviation of a_n
        rel = self.speed_deviation(step + 1) / np.maximum(low[:, 1], SPEED_FLOOR)
        half[:, 2] = np.nextafter(rel * (1 + 1e-12), np.inf)
        half[:, 3] = 0.0          # the band is along the track: turn-rate bounds hold the ground-track heading
        centre[:, 4] = mid
        half[:, 4] = rad
        return centre, half

    def position_radius(self, step: int, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """Sound bound ``(B,)`` on ``|position|`` after step ``step`` (0-based) from the initial boxes.

        A CT step moves the position by ``h M v_e`` with ``|M| = |sinc(Omega h / 2)| <= 1``,
        ``v_e`` the carried velocity scaled by the speed band (``|v_e| <= |v| (1 + rel)``); the carried ``|v|`` is kept by the turn and grows by at most
        ``sqrt 2 w`` per step from the velocity disturbance.
        """
        p = self.parameters
        corner = np.hypot(np.maximum(np.abs(low[:, 0]), np.abs(high[:, 0])),
                          np.maximum(np.abs(low[:, 2]), np.abs(high[:, 2])))
        speed = np.hypot(np.maximum(np.abs(low[:, 1]), np.abs(high[:, 1])),
                         np.maximum(np.abs(low[:, 3]), np.abs(high[:, 3])))
        n = step + 1
        m = np.arange(1, n + 1)
        carried = speed[:, None] + math.sqrt(2.0) * p.velocity_disturbance * (m - 1)[None, :]      # (B, n)
        rel = np.array([self.speed_deviation(j) for j in m])[None, :] / np.maximum(low[:, 1:2], SPEED_FLOOR)
        radius = corner + self.h * np.sum(carried * (1 + rel), axis=1)
        return radius * (1.0 + 1e-12) + 1e-12

    def position_support(self, step: int, low: np.ndarray, high: np.ndarray, inputs: np.ndarray,
                         directions: np.ndarray) -> np.ndarray:
        """Sound upper bounds ``(B, D)`` on ``d . position`` after step ``step`` (0-based), unit ``d``.

        The position is the initial offset plus one increment per step, of length
        ``L_n = h sinc(a_n / 2) s_n >= 0`` (``s_n = max(0, (1 + along_n) |c_0|)`` the moving speed, floored at 0) in the direction
        ``phi_n = beta + psi_{n-1} + a_n / 2`` (``beta`` the initial velocity's angle in the box,
        ``psi`` the summed turns, ``a_n`` the step's turn), plus the accumulated velocity disturbance
        (magnitude at most ``h (1 + rel) sqrt 2 w (n - 1)``).

        * **Directions.**  ``psi_n`` lies in the sum of the per-step turn intervals, intersected in
          the steady mode with the heading band ``n h Omega_0 + [lo_n, hi_n]`` (:meth:`FixedWingParameters.heading_interval`); ``phi_n - beta`` lies in
          ``psi_{n-1} + a_n / 2``, ``(psi_{n-1} + psi_n) / 2`` and ``psi_n - a_n / 2`` (all three
          intervals hold it).  So ``cos(phi_n - theta) <= u_n``, the largest cosine over that interval.
        * **Per-step bound.**  ``L_n in [r_lo, r_hi]`` independently: the support is at most
          ``sum_n (r_hi u_n if u_n >= 0 else r_lo u_n)``.
        * **Distance band** (steady mode; the manoeuvre mode's, if it has one).  The prefix sums ``T_n = L_1 + ... + L_n`` lie in
          ``[T_min_n, T_max_n]`` (``T_n <= h sum s_m <= n h |c_0| + E_n``, ``T_n`` nondecreasing, ``L_n <= r_hi``;
          ``T_n >= sinc_min (n h |c_0|_min - E_n)`` and ``>= T_min_{n-1} + r_lo``).  Splitting
          ``u = u+ - u-`` and bounding ``u+`` above by its suffix maximum and ``u-`` below by its
          prefix minimum (both nonincreasing), summation by parts gives
          ``sum L_n u_n <= sum_n T_max_n (U_n - U_{n+1}) - sum_n T_min_n (V_n - V_{n+1})``.
          The smaller of the two bounds is used.  The default path uses it only where every step's
          ``rel = a_n / v_lo < 1`` (as it always did: its tables stay byte-identical); ``tight_sets`` at every
          cell (the floor gives ``L_n >= 0`` everywhere) and also sums by parts on ``u`` itself.

        * **Level 2** (``tight_sets = 2``).  With ``w_n = u_n`` where ``u_n >= 0`` and ``sinc_min_n u_n`` elsewhere,
          ``L_n u_n <= h |c_0| (1 + eps_n) w_n`` (``L_n = h sinc s_n``, ``s_n = (1 + eps_n) |c_0| >= 0``), so the support
          is at most ``h max(|c_0|_max X, |c_0|_min X)``, ``X = max sum_n w_n (1 + eps_n)`` over ``eps_n`` in
          ``[-min(rel_n, 1), rel_n]`` with ``|eps_1 + ... + eps_n| <= E_n / (h |c_0|_min)`` (the distance band): one
          initial speed for all steps and every step's own speed bounds inside the band, where the box bounds above
          let each prefix sum take its own speed.  :class:`_SpeedChain` solves that program exactly, step by step;
          the smaller of it and level 1's bound is used from the second step on (the first step's bound is level 1's).

        Both are at most looser than the true set, never smaller.  Also capped by
        :meth:`position_radius`.  ``inf`` where a cell's heading is undefined (lowest speed <= 0) or a
        step turns by pi or more.
        """
        return self._support_steps(step + 1, low, high, inputs, directions)[step]

    def position_support_steps(self, steps: int, low: np.ndarray, high: np.ndarray, inputs: np.ndarray,
                               directions: np.ndarray) -> list[np.ndarray]:
        """:meth:`position_support` for steps ``0 .. steps - 1`` in one pass (the engine's batched hook): the same
        sums in the same order, carried from step to step, so each array equals ``position_support(k, ...)`` bit
        for bit.  With ``tight_sets`` and :data:`TIGHT_CANDIDATES` directions, steps from :data:`TIGHT_FINE_STEPS`
        on are bounded in every 4th direction only (the 24 uniform ones; ``inf`` in the others)."""
        d = np.asarray(directions, dtype=float)
        D = len(d)
        if not (self.parameters.tight_sets and D == TIGHT_CANDIDATES and steps > TIGHT_FINE_STEPS):
            return self._support_steps(steps, low, high, inputs, d)
        # tight sets: steps beyond TIGHT_FINE_STEPS only in the 24 uniform directions (every 4th candidate), the
        # others inf (no cap: the engine builds the uniform polygon there, as without candidates)
        # one pass: every candidate for the first TIGHT_FINE_STEPS steps, then only every stride-th column (each
        # column's arithmetic is its own, so these equal a separate pass in the 24 directions bit for bit)
        stride = D // 24
        out = self._support_steps(steps, low, high, inputs, d, fine_steps=TIGHT_FINE_STEPS, stride=stride)
        for k in range(TIGHT_FINE_STEPS, steps):
            full = np.full((low.shape[0], D), np.inf)
            full[:, ::stride] = out[k]
            out[k] = full
        return out

    def _support_steps(self, steps: int, low: np.ndarray, high: np.ndarray, inputs: np.ndarray,
                       directions: np.ndarray, fine_steps: int | None = None, stride: int = 1) -> list[np.ndarray]:
        """The bounds of :meth:`position_support` for steps ``0 .. steps - 1`` (``steps`` arrays ``(B, D)``); with
        ``fine_steps``, steps from ``fine_steps`` on in every ``stride``-th direction only (``(B, D / stride)``)."""
        p = self.parameters
        tight = bool(p.tight_sets)
        h = self.h
        d = np.asarray(directions, dtype=float)                     # (D, 2)
        theta = libm.arctan2(d[:, 1], d[:, 0])
        B = low.shape[0]
        v_lo = low[:, 1]
        c_max = np.hypot(np.maximum(np.abs(low[:, 1]), np.abs(high[:, 1])),
                         np.maximum(np.abs(low[:, 3]), np.abs(high[:, 3])))
        c_min = np.maximum(v_lo, 0.0)
        ok = v_lo > 0
        safe = np.where(ok, v_lo, 1.0)
        beta_lo = libm.arctan2(low[:, 3], safe)
        beta_hi = libm.arctan2(high[:, 3], safe)
        omega0 = inputs[:, 0]
        total = np.zeros((B, d.shape[0]))
        scale = np.zeros(B)
        psi_lo = np.zeros(B)
        psi_hi = np.zeros(B)
        eps = 1e-12
        banded = math.isfinite(self.distance_deviation(1))
        u_steps, r_hi_steps, r_lo_steps, sinc_steps, dist_steps = [], [], [], [], []
        dev_sum = np.zeros(B)
        positive = np.ones(B, dtype=bool)         # rel < 1 at every step (the default path's guard of the band)
        chain = _SpeedChain(B, d.shape[0], int(steps)) if p.tight_sets >= 2 else None
        # initial offset box (added to every step's sum)
        offset = (np.where(d[None, :, 0] > 0, d[None, :, 0] * high[:, 0:1], d[None, :, 0] * low[:, 0:1]),
                  np.where(d[None, :, 1] > 0, d[None, :, 1] * high[:, 2:3], d[None, :, 1] * low[:, 2:3]))
        offset_scale = np.abs(low[:, [0, 2]]).max(axis=1) + np.abs(high[:, [0, 2]]).max(axis=1)
        out = []
        for k in range(int(steps)):
            n = k + 1
            if k == fine_steps and stride > 1:      # the later steps in every stride-th direction only
                d, theta = d[::stride], theta[::stride]
                total = np.ascontiguousarray(total[:, ::stride])
                offset = tuple(np.ascontiguousarray(o[:, ::stride]) for o in offset)
                u_steps = [np.ascontiguousarray(u[:, ::stride]) for u in u_steps]
                if chain is not None:
                    chain.keep_columns(stride)
            lo, hi = self.turn_rate_interval(k, v_lo, omega0)
            a_lo, a_hi = lo * h, hi * h
            biggest = np.maximum(np.abs(a_lo), np.abs(a_hi))
            ok &= biggest < np.pi
            new_lo, new_hi = psi_lo + a_lo, psi_hi + a_hi
            if self.steady and math.isfinite(p.heading_deviation(n, h)):
                dev_lo, dev_hi = p.heading_interval(n, h, omega0)
                centre = p.nominal_heading(n, h, omega0)
                new_lo = np.maximum(new_lo, centre + dev_lo)
                new_hi = np.minimum(new_hi, centre + dev_hi)
            dir_lo = np.maximum.reduce([psi_lo + 0.5 * a_lo, 0.5 * (psi_lo + new_lo), new_lo - 0.5 * a_hi])
            dir_hi = np.minimum.reduce([psi_hi + 0.5 * a_hi, 0.5 * (psi_hi + new_hi), new_hi - 0.5 * a_lo])
            dir_hi = np.maximum(dir_hi, dir_lo)
            phi_lo = (beta_lo + dir_lo - eps * (1 + np.abs(dir_lo)))[:, None]
            phi_hi = (beta_hi + dir_hi + eps * (1 + np.abs(dir_hi)))[:, None]
            width = phi_hi - phi_lo
            t = np.mod(theta[None, :] - phi_lo, 2 * np.pi)
            inside = (width >= 2 * np.pi) | (t <= width)
            cmax = np.where(inside, 1.0, np.maximum(np.cos(phi_lo - theta[None, :]), np.cos(phi_hi - theta[None, :])))
            half = 0.5 * biggest
            sinc_min = np.where(half > 0, np.sin(np.minimum(half, np.pi)) / np.where(half > 0, half, 1.0), 1.0)
            sinc_min = np.maximum(sinc_min, 0.0)
            rel = self.speed_deviation(n) / np.maximum(v_lo, SPEED_FLOOR)
            positive &= rel < 1
            r_hi = h * (1 + rel) * c_max
            r_lo = np.maximum(h * sinc_min * np.maximum(1 - rel, 0.0) * c_min, 0.0)
            dev = h * (1 + rel) * math.sqrt(2.0) * p.velocity_disturbance * (n - 1)
            dev = np.broadcast_to(dev, (B,))
            term = np.where(cmax >= 0, r_hi[:, None] * cmax, r_lo[:, None] * cmax)
            total += term + dev[:, None]
            scale += r_hi + dev
            dev_sum += dev
            psi_lo, psi_hi = new_lo, new_hi
            if banded:
                u_steps.append(cmax); r_hi_steps.append(r_hi); r_lo_steps.append(r_lo); sinc_steps.append(sinc_min)
                dist_steps.append(np.full(B, self.distance_deviation(n)))
            step_total = total.copy()
            if chain is not None:
                # tight_sets 2: the exact program over the relative speed changes (one initial speed for all steps)
                eps_hi = rel
                eps_lo = np.minimum(rel, 1.0)          # the floor: moving speed (1 + eps) |c_0| >= 0
                # |h |c_0| S_n| <= E_n with |c_0| >= c_min (> 0 where the cell is ok; elsewhere no band: the radius)
                F = (np.where(c_min > 0, self.distance_deviation(n) / (h * np.where(c_min > 0, c_min, 1.0)), np.inf)
                     if banded else np.full(B, np.inf))
                weight = np.where(cmax >= 0, cmax, sinc_min[:, None] * cmax)
                X = chain.add(weight, eps_lo, eps_hi, F)
                chained = h * np.maximum(c_max[:, None] * X, c_min[:, None] * X) * (1 + 1e-12) + dev_sum[:, None]
            if banded:
                banded_total = self._distance_banded_sum(u_steps, r_hi_steps, r_lo_steps, sinc_steps, dist_steps,
                                                         c_min, c_max, tight) + dev_sum[:, None]
                # the default path keeps its old guard (every rel < 1) so its tables stay byte-identical; the bound
                # needs only L_n >= 0, which the floored moving speed gives at every cell
                use = True if tight else positive[:, None]
                step_total = np.where(use, np.minimum(step_total, banded_total), step_total)
            if chain is not None and k >= 1:
                # fmin: a NaN there leaves the tight_sets 1 bound.  From the second step on: one step has no coupling
                # across steps to gain from, and the first step's join polygons (piece 1) moved by last digits
                step_total = np.fmin(step_total, chained)
            step_total += offset[0]
            step_total += offset[1]
            step_scale = scale + offset_scale
            step_total = step_total + 1e-9 * (step_scale[:, None] + 1.0)      # rounding of the cos/sin and the sums
            radius = self.position_radius(k, low, high)
            step_total = np.minimum(step_total, radius[:, None] * (1 + 1e-12))
            out.append(np.where(ok[:, None], step_total, radius[:, None] * (1 + 1e-12)))
        return out

    def _distance_banded_sum(self, u_steps, r_hi_steps, r_lo_steps, sinc_steps, dist_steps, c_min, c_max,
                             exact: bool = False):
        """Upper bound ``(B, D)`` on ``sum_n L_n u_n`` under the distance band (:meth:`position_support`)."""
        h = self.h
        u = np.stack(u_steps)                                     # (N, B, D)
        N = u.shape[0]
        r_hi = np.stack(r_hi_steps)                               # (N, B)
        r_lo = np.stack(r_lo_steps)
        sinc = np.minimum.accumulate(np.stack(sinc_steps), axis=0)   # min over m <= n
        E = np.stack(dist_steps).astype(float)                    # (N, B)
        n = np.arange(1, N + 1, dtype=float)[:, None]
        # T_max: T_n <= P_m for every m >= n (L >= 0), T_n <= T_{n-1} + r_hi_n
        P = n * h * c_max[None, :] + E
        P = np.minimum.accumulate(P[::-1], axis=0)[::-1]
        t_max = np.empty_like(P)
        t_min = np.empty_like(P)
        prev_max = np.zeros_like(c_max)
        prev_min = np.zeros_like(c_max)
        for k in range(N):
            prev_max = np.minimum(P[k], prev_max + r_hi[k])
            prev_min = np.maximum(sinc[k] * np.maximum(n[k] * h * c_min - E[k], 0.0), prev_min + r_lo[k])
            t_max[k], t_min[k] = prev_max, prev_min
        t_max = t_max * (1 + 1e-12)
        t_min = t_min * (1 - 1e-12)
        up = np.maximum.accumulate(np.maximum(u, 0.0)[::-1], axis=0)[::-1]     # suffix max of u+, nonincreasing
        down = np.minimum.accumulate(np.maximum(-u, 0.0), axis=0)             # prefix min of u-, nonincreasing
        zero = np.zeros_like(u[:1])
        d_up = up - np.concatenate([up[1:], zero])                 # >= 0
        d_down = down - np.concatenate([down[1:], zero])           # >= 0
        split = np.sum(t_max[:, :, None] * d_up, axis=0) - np.sum(t_min[:, :, None] * d_down, axis=0)
        if not exact:
            return split
        # summation by parts on u itself: sum L_n u_n = sum_n T_n (u_n - u_{n+1}) (u_{N+1} = 0), each T_n in its box
        step = u - np.concatenate([u[1:], zero])
        whole = np.sum(np.maximum(t_max[:, :, None] * step, t_min[:, :, None] * step), axis=0)
        return np.minimum(split, whole)

    def forward_step(self, state: Sequence, inputs: Sequence, disturbance: Sequence, h,
                     ops: Ops = NUMPY_OPS) -> tuple[tuple, tuple]:
        (omega,) = inputs
        w_vx, w_vy, along, across, delta = disturbance
        x, vx, y, vy = state
        a = (omega + delta) * h
        s, c = ops.sin(a), ops.cos(a)
        hs, hv = ops.sinc(a) * h, ops.versinc(a) * h
        # the velocity that moves the vehicle: the carried velocity scaled by the speed band (``across`` is a
        # lateral deviation kept for other forward models; its bound here is 0)
        ex = vx + along * vx - across * vy
        ey = vy + along * vy + across * vx
        return ((x + hs * ex - hv * ey, c * vx - s * vy + w_vx, y + hv * ex + hs * ey, s * vx + c * vy + w_vy),
                (omega,))

    def position(self, state: Sequence) -> tuple:
        return state[0], state[2]

    def body_state(self, speed, lateral_velocity=0.0, x=0.0, y=0.0) -> tuple:
        """Body-frame state tuple from speed along +x and a lateral velocity."""
        return (x, speed, y, lateral_velocity)

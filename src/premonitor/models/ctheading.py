"""Ex. 5.1's CT forward model with heading-sector and turn-drift support bounds (issue 11).

The dynamics, disturbances and initial box are exactly :class:`CTForwardModel`'s; this
class only adds the reachability engine's ``position_support`` and ``position_radius``
hooks (``docs/reachability.md``), which cap the support-function polygons and the
position hulls.  Taylor models of degree <= 3 in the 14 drift symbols cannot follow
sin/cos over the +-1.1 rad heading spread of step 15; these bounds follow it.
``position_support`` is the smaller of the sector bound derived below
(:meth:`CTHeadingForwardModel.sector_support`, steps taken independently) and the dynamic
program over (heading, turn rate) of :mod:`premonitor.reachability.heading`, which couples
the steps (``drift_program=False`` leaves the sector bound alone), and, with ``split_program``,
that program split by the turn rate 3, 5 or 8 steps before the end (the smallest)
(:func:`premonitor.reachability.heading.split_drift_position_support`), which couples the initial
velocity's term with the disturbances' terms.  With ``support_candidates`` (96) the engine asks for these bounds
in 96 directions and each set keeps its own 24 of them (steps ``1 .. fine_steps``; later steps only in the 24
uniform directions): ``docs/reachability.md``, "Per-set polygon directions".

Derivation (body frame of the measurement, ``R(phi)`` the rotation, ``a_n`` the turn of
step ``n``, ``psi_n = a_1 + ... + a_n``, ``w_j`` the velocity disturbance added after step
``j``, in the box ``[-W, W]^2``).  A CT step moves the position by
``h M(a) v`` with ``M(a) = sinc(a / 2) R(a / 2)`` and turns the velocity by ``R(a)``, so::

    v_{n-1} = R(psi_{n-1}) v_0 + sum_{j<n} R(psi_{n-1} - psi_j) w_j
    p_N     = p_0 + sum_n h sinc(a_n / 2) [ R(psi_{n-1} + a_n / 2) v_0
                                          + sum_{j<n} R(psi_{n-1} - psi_j + a_n / 2) w_j ]

For a unit direction ``d = (cos t, sin t)``, ``d . p_N`` is at most the sum of the
suprema of its terms (taken independently: looser than the true set, never smaller):

- ``d . p_0``: the support of the initial position box;
- ``d . h sinc R(phi) v_0`` with ``|v_0|`` in ``[v_lo, |v|_max]`` and
  ``phi = beta + psi_{n-1} + a_n / 2`` in the interval that the per-step turn-rate
  intervals ``Omega_0 +- (n - 1) drift`` and the initial velocity angle ``beta`` give:
  ``h |v|_max sup cos(phi - t)`` where that sup is >= 0, else ``h sinc_min v_lo sup cos``;
- ``d . h sinc R(phi) w_j`` with ``w_j`` in the box: ``h W sup (|cos(phi - t)| + |sin(phi - t)|)``
  over the interval of ``phi = a_{j+1} + ... + a_{n-1} + a_n / 2``
  (``|c| + |s| = sqrt 2 max_m cos(alpha - pi / 4 - m pi / 2)``).

Every sum is rounded outward by a relative pad of ``1e-9`` of the summed magnitudes.
Where a step's turn could reach pi, or the cell's lowest speed is <= 0 (heading undefined),
the bound is ``inf`` (no cap; the Taylor models and the interval box still bound the set).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from premonitor import libm
from premonitor.models.ct import CTForwardModel
from premonitor.reachability.heading import drift_position_support, split_drift_position_support, sup_abs_cos_sin, sup_cos

__all__ = ["CTHeadingForwardModel", "sup_cos", "sup_abs_cos_sin"]

_PAD = 1e-9


@dataclass(frozen=True)
class CTHeadingForwardModel(CTForwardModel):
    """:class:`CTForwardModel` plus sound heading-sector support bounds (module docstring).

    ``h`` is the step the bounds are computed for (the table's); the engine's ``h`` must equal it.
    ``support_candidates``: directions the engine asks the bounds in, each set keeping its own polygon lines among
    them (0: the engine's uniform directions only); ``fine_steps``: steps bounded in all of them, later steps only
    in ``coarse_directions`` uniform ones (:meth:`position_support_steps`).
    """

    h: float = 0.4
    drift_program: bool = True
    alpha_cells: int = 8192
    rows_per_drift: int = 16
    split_program: bool = True
    split_layers: tuple[int, ...] = (3, 5, 8)
    support_candidates: int = 96
    fine_steps: int = 8
    coarse_directions: int = 24

    def turn_interval(self, step: int, omega0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Turn ``a`` (rad) of step ``step`` (0-based): ``h (Omega_0 +- step drift)``, rounded outward."""
        drift = self.parameters.turn_rate_drift * step
        lo = np.nextafter((omega0 - drift) * self.h, -np.inf)
        hi = np.nextafter((omega0 + drift) * self.h, np.inf)
        lo = np.minimum(lo, np.nextafter((omega0 - drift), -np.inf) * self.h)
        hi = np.maximum(hi, np.nextafter((omega0 + drift), np.inf) * self.h)
        return np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)

    def position_radius(self, step: int, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """Sound bound ``(B,)`` on ``|position|`` after step ``step``: each step moves at most ``h |v|``,
        and ``|v|`` grows by at most ``sqrt 2 W`` per step (a turn keeps it)."""
        W = self.parameters.velocity_disturbance
        corner = np.hypot(np.maximum(np.abs(low[:, 0]), np.abs(high[:, 0])),
                          np.maximum(np.abs(low[:, 2]), np.abs(high[:, 2])))
        speed = np.hypot(np.maximum(np.abs(low[:, 1]), np.abs(high[:, 1])),
                         np.maximum(np.abs(low[:, 3]), np.abs(high[:, 3])))
        n = step + 1
        radius = corner + self.h * (n * speed + math.sqrt(2.0) * W * n * (n - 1) / 2)
        return radius * (1.0 + 1e-12) + 1e-12

    def position_support(self, step: int, low: np.ndarray, high: np.ndarray, inputs: np.ndarray,
                         directions: np.ndarray) -> np.ndarray:
        """Sound upper bounds ``(B, D)`` on ``d . position`` after step ``step`` (0-based), unit ``d``:
        the smallest of the heading-sector bound (:meth:`sector_support`) and, with ``drift_program``, the
        turn-drift dynamic program (:func:`premonitor.reachability.heading.drift_position_support`) and, with
        ``split_program``, its split by the turn rate (:meth:`_split`)."""
        sector = self.sector_support(step, low, high, inputs, directions)
        if not self.drift_program or self.parameters.turn_rate_drift <= 0:
            return sector
        p = self.parameters
        program = drift_position_support(step, low, high, np.asarray(inputs, dtype=float)[:, 0], directions, self.h,
                                         p.turn_rate_drift, p.velocity_disturbance, self.alpha_cells,
                                         self.rows_per_drift)
        return np.minimum(np.minimum(sector, program), self._split(step, low, high, inputs, directions))

    def _split(self, step: int, low: np.ndarray, high: np.ndarray, inputs: np.ndarray,
               directions: np.ndarray, subset: np.ndarray | None = None) -> np.ndarray:
        """The smallest of the programs split by the turn rate ``split_layers`` steps before the end, which couple
        the initial velocity's and the disturbances' terms
        (:func:`premonitor.reachability.heading.split_drift_position_support`); ``inf`` without ``split_program``."""
        p = self.parameters
        omega0 = np.asarray(inputs, dtype=float)[:, 0]
        out = np.full((len(omega0), len(directions) if subset is None else len(subset)), np.inf)
        if self.split_program:
            for layers in self.split_layers:
                out = np.minimum(out, split_drift_position_support(step, low, high, omega0, directions, self.h,
                                                                   p.turn_rate_drift, p.velocity_disturbance,
                                                                   split_layers=int(layers), subset=subset))
        return out

    def sector_support(self, step: int, low: np.ndarray, high: np.ndarray, inputs: np.ndarray,
                       directions: np.ndarray) -> np.ndarray:
        """Heading-sector bounds ``(B, D)`` on ``d . position`` after step ``step`` (0-based; module docstring):
        the last of :meth:`sector_support_steps` over ``step + 1`` steps."""
        return self.sector_support_steps(step + 1, low, high, inputs, directions)[step]

    def sector_support_steps(self, steps: int, low: np.ndarray, high: np.ndarray, inputs: np.ndarray,
                             directions: np.ndarray) -> list[np.ndarray]:
        """:meth:`sector_support` for steps ``0 .. steps - 1`` in one pass (``steps`` arrays ``(B, D)``).

        The same sums in the same order, carried from step to step (each step's terms do not depend
        on the last step), so ``O(steps^2)`` interval pairs instead of ``O(steps^3)``.
        """
        h = self.h
        W = self.parameters.velocity_disturbance
        d = np.asarray(directions, dtype=float)
        theta = libm.arctan2(d[:, 1], d[:, 0])[None, :]
        B = low.shape[0]
        v_lo = low[:, 1]
        ok = v_lo > 0
        safe = np.where(ok, v_lo, 1.0)
        beta_lo = np.nextafter(libm.arctan2(low[:, 3], safe), -np.inf) - 1e-15
        beta_hi = np.nextafter(libm.arctan2(high[:, 3], safe), np.inf) + 1e-15
        c_max = np.hypot(np.maximum(np.abs(low[:, 1]), np.abs(high[:, 1])),
                         np.maximum(np.abs(low[:, 3]), np.abs(high[:, 3])))
        c_min = np.maximum(v_lo, 0.0)
        omega0 = np.asarray(inputs, dtype=float)[:, 0]
        turns = [self.turn_interval(k, omega0) for k in range(steps)]
        sinc_min = []
        for a_lo, a_hi in turns:
            half = 0.5 * np.minimum(np.maximum(np.abs(a_lo), np.abs(a_hi)), np.pi)
            sinc_min.append(np.maximum(np.where(half > 0, np.sin(half) / np.where(half > 0, half, 1.0), 1.0)
                                       * (1 - 1e-12), 0.0)[:, None])
        box = np.where(d[None, :, 0] > 0, d[None, :, 0] * high[:, 0:1], d[None, :, 0] * low[:, 0:1])
        box_y = np.where(d[None, :, 1] > 0, d[None, :, 1] * high[:, 2:3], d[None, :, 1] * low[:, 2:3])
        box_scale = np.abs(low[:, [0, 2]]).max(axis=1) + np.abs(high[:, [0, 2]]).max(axis=1)
        v_total = np.zeros((B, d.shape[0]))
        v_scale = np.zeros(B)
        psi_lo = np.zeros(B)
        psi_hi = np.zeros(B)
        per_step, sx_hi, sx_lo, sy_hi, sy_lo, rot_lo, rot_hi = [], [], [], [], [], [], []
        out = []
        for k in range(steps):
            a_lo, a_hi = turns[k]
            biggest = np.maximum(np.abs(a_lo), np.abs(a_hi))
            ok = ok & (biggest < np.pi)
            phi_lo = (beta_lo + psi_lo + 0.5 * a_lo)[:, None]
            phi_hi = (beta_hi + psi_hi + 0.5 * a_hi)[:, None]
            cmax = sup_cos(phi_lo, phi_hi, theta)
            half = 0.5 * np.minimum(biggest, np.pi)
            sinc_lo = np.where(half > 0, np.sin(half) / np.where(half > 0, half, 1.0), 1.0)
            r_hi = h * c_max
            r_lo = h * np.maximum(sinc_lo * (1 - 1e-12), 0.0) * c_min
            v_total = v_total + np.where(cmax >= 0, r_hi[:, None] * cmax, r_lo[:, None] * cmax)
            v_scale = v_scale + r_hi
            psi_lo = psi_lo + a_lo
            psi_hi = psi_hi + a_hi
            # pairs (j, k), j < k: w_j carried into step k's increment
            for j in range(k):
                lo = (rot_lo[j] + 0.5 * turns[k][0])[:, None]
                hi = (rot_hi[j] + 0.5 * turns[k][1])[:, None]
                per_step[j] = per_step[j] + sup_abs_cos_sin(lo, hi, theta)
                s = sinc_min[k]
                for comp, shift in ((0, 0.0), (1, np.pi / 2)):
                    c_hi = sup_cos(lo, hi, theta - shift)
                    c_lo = -sup_cos(lo, hi, theta - shift + np.pi)
                    p_hi = np.where(c_hi >= 0, c_hi, s * c_hi)
                    p_lo = np.where(c_lo <= 0, c_lo, s * c_lo)
                    if comp == 0:
                        sx_hi[j], sx_lo[j] = sx_hi[j] + p_hi, sx_lo[j] + p_lo
                    else:
                        sy_hi[j], sy_lo[j] = sy_hi[j] + p_hi, sy_lo[j] + p_lo
                rot_lo[j] = rot_lo[j] + turns[k][0]
                rot_hi[j] = rot_hi[j] + turns[k][1]
            total = v_total.copy()
            scale = v_scale.copy()
            for j in range(k):
                joint = np.maximum(np.abs(sx_hi[j]), np.abs(sx_lo[j])) + np.maximum(np.abs(sy_hi[j]), np.abs(sy_lo[j]))
                total += h * W * np.minimum(per_step[j], joint)
                scale += h * W * math.sqrt(2.0) * (k - j) * 2
            total += box
            total += box_y
            scale += box_scale
            total = total + _PAD * (scale[:, None] + 1.0)
            out.append(np.where(ok[:, None], total, np.inf))
            # w_k (added after step k) starts its pairs at step k + 1
            per_step.append(0.0)
            sx_hi.append(0.0)
            sx_lo.append(0.0)
            sy_hi.append(0.0)
            sy_lo.append(0.0)
            rot_lo.append(np.zeros(B))
            rot_hi.append(np.zeros(B))
        return out

    def position_support_steps(self, steps: int, low: np.ndarray, high: np.ndarray, inputs: np.ndarray,
                               directions: np.ndarray) -> list[np.ndarray]:
        """:meth:`position_support` for steps ``0 .. steps - 1`` (the engine's batched hook).

        With more than ``coarse_directions`` directions (a multiple of it), steps from ``fine_steps`` on are
        bounded only in every ``D / coarse_directions``-th direction (the others ``inf``: no cap, the Taylor
        models bound them): the sets are thin at short horizons, where the per-set polygons need the finer
        directions (``support_candidates``), and the later bounds cost ``O(steps^2)`` per direction.
        """
        d = np.asarray(directions, dtype=float)
        D = len(d)
        C = int(self.coarse_directions)
        fine = int(steps)
        if C >= 4 and D > C and D % C == 0 and self.fine_steps < steps:
            fine = max(int(self.fine_steps), 0)
        subset = np.arange(0, D, D // C) if fine < steps else None
        out = self._bounds(fine, low, high, inputs, d, None) if fine else []
        if subset is not None:
            coarse = self._bounds(steps, low, high, inputs, d, subset)
            for k in range(fine, steps):
                full = np.full((low.shape[0], D), np.inf)
                full[:, subset] = coarse[k]
                out.append(full)
        return out

    def _bounds(self, steps: int, low: np.ndarray, high: np.ndarray, inputs: np.ndarray, d: np.ndarray,
                subset: np.ndarray | None) -> list[np.ndarray]:
        """The smallest of the sector, program and split-program bounds, steps ``0 .. steps - 1``, in the directions
        ``d[subset]`` (all without ``subset``); the programs are built for all of ``d`` (one per process)."""
        sector = self.sector_support_steps(steps, low, high, inputs, d if subset is None else d[subset])
        if not self.drift_program or self.parameters.turn_rate_drift <= 0:
            return sector
        p = self.parameters
        omega0 = np.asarray(inputs, dtype=float)[:, 0]
        return [np.minimum(np.minimum(sector[k], drift_position_support(k, low, high, omega0, d, self.h,
                                                                        p.turn_rate_drift, p.velocity_disturbance,
                                                                        self.alpha_cells, self.rows_per_drift,
                                                                        subset=subset)),
                           self._split(k, low, high, inputs, d, subset))
                for k in range(steps)]

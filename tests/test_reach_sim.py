"""Shared simulation helpers for the reachability tests (no tests here; vectorised over cells x trajectories)."""

from __future__ import annotations

import numpy as np

from premonitor.models import NUMPY_OPS


def disturbance_sequences(rng, n_cells, n_traj, steps, n_dist):
    """Symbol sequences in [-1, 1], shape (steps, n_dist, n_cells, n_traj).

    Quarter each: bang-bang (random vertex per step), constant sign per component,
    alternating sign (random phase), uniform interior.
    """
    q = n_traj // 4
    seq = np.empty((steps, n_dist, n_cells, n_traj))
    seq[..., :q] = rng.choice([-1.0, 1.0], size=(steps, n_dist, n_cells, q))
    seq[..., q:2 * q] = rng.choice([-1.0, 1.0], size=(1, n_dist, n_cells, q))
    phase = rng.choice([-1.0, 1.0], size=(1, n_dist, n_cells, q))
    alt = np.where(np.arange(steps)[:, None, None, None] % 2 == 0, 1.0, -1.0)
    seq[..., 2 * q:3 * q] = alt * phase
    seq[..., 3 * q:] = rng.uniform(-1, 1, size=(steps, n_dist, n_cells, n_traj - 3 * q))
    return seq


def initial_states(rng, low, high, n_traj):
    """Initial states (n_state, n_cells, n_traj): box corners for the first half, interior after."""
    n_cells, n_state = low.shape
    u = rng.uniform(0, 1, size=(n_state, n_cells, n_traj))
    half = n_traj // 2
    u[..., :half] = rng.integers(0, 2, size=(n_state, n_cells, half))
    return low.T[:, :, None] + u * (high - low).T[:, :, None]


def simulate(fm, low, high, u0, steps, h, n_traj, rng):
    """Positions (steps, n_cells, n_traj, 2) and states (steps, n_state, n_cells, n_traj)."""
    hw = fm.disturbance_half_widths()
    state = tuple(initial_states(rng, low, high, n_traj))
    inputs = tuple(np.broadcast_to(u0.T[:, :, None], (u0.shape[1], u0.shape[0], n_traj)).copy())
    seq = disturbance_sequences(rng, low.shape[0], n_traj, steps, hw.shape[0]) * hw[None, :, None, None]
    pos, states = [], []
    for k in range(steps):
        state, inputs = fm.forward_step(state, inputs, tuple(seq[k]), h, ops=NUMPY_OPS)
        x, y = fm.position(state)
        pos.append(np.stack([x, y], axis=-1))
        states.append(np.stack(state))
    return np.stack(pos), np.stack(states)

"""Old vs new BatchGridFilter state, bit for bit, on random CT batches with edge cases."""
import sys, hashlib, numpy as np
from premonitor.estimation.grid import BatchGridFilter, FilterConfig, InputGrid
from premonitor.models import CoordinatedTurn
h = hashlib.sha256()
for seed, eps, k, zero_base in [(0, 0.3, 41, False), (1, 0.0, 41, False), (2, 0.05, 21, True), (3, 0.0, 200, True), (4, 1e-3, 7, False)]:
    rng = np.random.default_rng(seed)
    grid = InputGrid.linspace(-0.6, 0.6, k)
    if zero_base:
        b = np.array(grid.base); b[: k // 3] = 0; b /= b.sum()
        grid = InputGrid(grid.points, b)
    v = 500
    f = BatchGridFilter(CoordinatedTurn(), grid, FilterConfig(epsilon=eps), vehicles=v)
    heading = rng.uniform(-np.pi, np.pi, v); sp = rng.uniform(10, 22, v)
    st = np.stack([rng.uniform(0, 200, v), sp*np.cos(heading), rng.uniform(0, 200, v), sp*np.sin(heading)], 1)
    om = rng.uniform(-0.5, 0.5, (v, 1))
    t = np.zeros(v)
    for tick in range(30):
        t = t + rng.choice([0.4, 0.4, 0.37, 0.1, 7.0, 0.0], size=v, p=[.5, .2, .1, .1, .05, .05])
        st = CoordinatedTurn().step(st, om, 0.4)
        z = st + rng.normal(size=st.shape) * [0.5, 0.2, 0.5, 0.2] * rng.choice([1, 1, 1, 20], size=(v, 1))
        z[rng.uniform(size=v) < 0.02, 0] = np.nan
        z[rng.uniform(size=v) < 0.01, 1] = 1e308
        if tick == 10:      # rows whose normaliser is not finite: an all-zero prior
            f.prior[:5] = 0.0
            f.prior[5:8, ::2] = 0.0
        sigma = np.tile([0.5, 0.2, 0.5, 0.2], (v, 1)) * rng.uniform(0.8, 1.5, (v, 1))
        live = rng.uniform(size=v) < 0.9
        with np.errstate(all="ignore"):
            out = f.update(t, z, sigma, live)
        for a in (out.event, out.dt, out.min_chi2, f.posterior, f.prior, f.anchor_t, f.anchor_state, f.has_anchor):
            h.update(np.ascontiguousarray(a).tobytes())
    # a batch of one through update_one
    g = BatchGridFilter(CoordinatedTurn(), grid, FilterConfig(epsilon=eps), vehicles=1)
    for i in range(50):
        r = g.update_one(0.4 * i + (0.03 if i % 7 == 0 else 0.0), z[i % v][None, :].copy(), sigma[i % v][None, :].copy())
        h.update(repr(r).encode()); h.update(g.posterior.tobytes()); h.update(g.prior.tobytes())
print(h.hexdigest())

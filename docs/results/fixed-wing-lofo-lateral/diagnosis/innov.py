"""Diagnostic: what the ALFA tracks support for sigma_velocity (training flights of fold A's spec = fold B)."""
import sys, math, numpy as np
import os; sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from diag import A, B
from premonitor.io import read_flight
from premonitor.evaluation.protocol import load_tracks
from premonitor.estimation.noise import estimate_noise, _robust_sigma
from premonitor.models.ct import CoordinatedTurn
for name, files in (("B (fits fold A)", B), ("A (fits fold B)", A)):
    raw = [read_flight(f) for f in files]
    est = estimate_noise(raw)
    tracks = load_tracks(files, 0.4)
    model = CoordinatedTurn(); grid = np.linspace(-0.6, 0.6, 21)
    rv = []
    for tr in tracks:
        s = model.state_from_track(tr.x, tr.y, tr.vx, tr.vy)
        ok = np.all(np.isfinite(s[1:]), 1) & np.all(np.isfinite(s[:-1]), 1)
        for i in np.nonzero(ok)[0]:
            r = s[i + 1][None] - model.step(s[i][None], grid[:, None], 0.4)
            j = int(np.argmin(r[:, 1] ** 2 + r[:, 3] ** 2)); rv.extend((r[j, 1], r[j, 3]))
    rv = np.array(rv)
    tot = _robust_sigma(rv)
    print(f"{name}: estimate_noise sigma_v {est.sigma_velocity:.3f} m/s, sigma_p {est.sigma_position:.4f} m; "
          f"0.4 s CT-step velocity residual (best of 21 grid turn rates): robust sigma {tot:.3f} m/s, "
          f"|r| q50 {np.quantile(np.abs(rv), .5):.3f} q90 {np.quantile(np.abs(rv), .9):.3f}; "
          f"a white sigma_v of 0.2 would alone give sqrt(2)*0.2 = 0.283 m/s; residual bound on sigma_v: {tot / math.sqrt(2):.3f}")

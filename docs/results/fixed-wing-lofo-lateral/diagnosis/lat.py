import sys, math, numpy as np
import os; sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from diag import A, B
from premonitor.evaluation.protocol import load_tracks
from premonitor.table import load_table
fold = sys.argv[1]   # training flights of the fold's spec: A's spec is fitted on B
tracks = load_tracks(B if fold == "A" else A, 0.4)
grid = np.linspace(-0.6, 0.6, 21); h = 0.4
lat = {5: [], 10: [], 15: []}; alo = {5: [], 10: [], 15: []}
for tr in tracks:
    x, y, vx, vy = tr.x, tr.y, tr.vx, tr.vy
    psi = np.arctan2(vy, vx); sp = np.hypot(vx, vy)
    for i0 in range(1, len(tr) - 15):
        if not (np.all(np.isfinite(x[i0-1:i0+16])) and np.all(sp[i0-1:i0+16] > 3) and np.all(np.abs(np.diff(tr.t[i0-1:i0+16]) - h) < 1e-6)):
            continue
        om = ((psi[i0] - psi[i0-1] + np.pi) % (2*np.pi) - np.pi) / h
        o = grid[np.argmin(np.abs(grid - om))]
        for n in (5, 10, 15):
            T = n * h
            th = psi[i0] + o * T
            if abs(o) > 1e-9:
                px = x[i0] + (vx[i0] * math.sin(o*T) - vy[i0] * (1 - math.cos(o*T))) / o
                py = y[i0] + (vy[i0] * math.sin(o*T) + vx[i0] * (1 - math.cos(o*T))) / o
            else:
                px, py = x[i0] + vx[i0]*T, y[i0] + vy[i0]*T
            ex, ey = x[i0+n] - px, y[i0+n] - py
            lat[n].append(-math.sin(th)*ex + math.cos(th)*ey); alo[n].append(math.cos(th)*ex + math.sin(th)*ey)
for n in (5, 10, 15):
    l = np.abs(lat[n]); a = np.abs(alo[n])
    print(f"step {n}: windows {len(l)} |lateral| q50 {np.quantile(l,.5):.2f} q70 {np.quantile(l,.7):.2f} q85 {np.quantile(l,.85):.2f} q90 {np.quantile(l,.9):.2f} q99 {np.quantile(l,.99):.2f}; |along| q70 {np.quantile(a,.7):.2f} q90 {np.quantile(a,.9):.2f}")
tab = load_table(sys.argv[2])
for v in (15.0, 20.0):
    c = tab.speed_cell(v)
    for k in (10, 15):
        for n in (5, 10, 15):
            P = tab.vertices[c, k, n-1, 0]
            o = tab.grid_points[k, 0]; T = n*h
            # body frame CT prediction from (0,0) heading 0 speed v
            px, py = (v*math.sin(o*T)/o, v*(1-math.cos(o*T))/o) if abs(o) > 1e-9 else (v*T, 0.0)
            th = o*T
            d = P - [px, py]
            la = -math.sin(th)*d[:,0] + math.cos(th)*d[:,1]; al = math.cos(th)*d[:,0] + math.sin(th)*d[:,1]
            print(f"v {v} Om {o:+.2f} step {n}: steady set lateral {la.min():.1f}..{la.max():.1f}  along {al.min():.1f}..{al.max():.1f}")

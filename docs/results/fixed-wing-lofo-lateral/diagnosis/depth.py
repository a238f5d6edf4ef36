"""Diagnostic: penetration depth of each weighted grid point's 2 s steady set into the FA rows' obstacles."""
import sys, json, math, numpy as np
import os; sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ana import load, curve
from diag import A, B
from shapely.geometry import Polygon
from premonitor.evaluation.protocol import ProtocolConfig, load_tracks, find_candidates, draw_segments, prepare_segments
from premonitor.table import load_table
fold, table, js = sys.argv[1], sys.argv[2], sys.argv[3]
r, b, t, d, seg, kind = load(js)
tab = load_table(table)
cfg = ProtocolConfig()
tracks = load_tracks(A if fold == "A" else B, cfg.h)
segs = draw_segments(find_candidates(tracks, cfg), cfg)
prep = prepare_segments(tracks, segs, cfg)
fa, rec, th = curve(b, t, 0.891)
def depth(poly, obs):
    if not poly.intersects(obs): return -poly.distance(obs)
    lo, hi = 0.0, 30.0
    for _ in range(30):
        m = 0.5 * (lo + hi)
        e = poly.buffer(-m)
        if (not e.is_empty) and e.intersects(obs): lo = m
        else: hi = m
    return lo
grow = 0.8
def report(rows_idx, label):
    print(label)
    for i in rows_idx:
        s = seg[i]; k = list([0,10,20,50,70,100,200]).index(d[i])
        x = r[s]; item = prep[s]; tr = tracks[item.segment.track_index]; i0 = item.segment.i0
        vx, vy = tr.vx[i0], tr.vy[i0]; hd = math.atan2(vy, vx); v = math.hypot(vx, vy)
        cell = tab.speed_cell(v)
        ob = np.asarray(item.obstacles.obstacles.obstacles[item.obstacles.index(0, k)].vertices)
        c, sn = math.cos(hd), math.sin(hd)
        rel = ob - [tr.x[i0], tr.y[i0]]
        body = np.stack([c * rel[:, 0] + sn * rel[:, 1], -sn * rel[:, 0] + c * rel[:, 1]], 1)
        obs = Polygon(body).buffer(grow, join_style=2)
        w = np.array(x["w"])
        out = []
        for kk in np.argsort(-w)[:6]:
            poly = Polygon(tab.vertices[cell, kk, 4, 0])
            out.append("w%.1e:%.1fm" % (w[kk], depth(poly, obs)))
        print(f" seg {s} {x['kind']} d{d[i]} v{v:.1f} Om_map {tab.grid_points[np.argmax(w),0]:+.2f} bound 1-{1-b[i]:.1e}", " ".join(out))
al = b >= th
report(np.where(al & ~t)[0], "FA rows (steady set depth into grown obstacle, top-6 weights)")

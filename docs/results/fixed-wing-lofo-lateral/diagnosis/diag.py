"""Diagnostic only: per-row 2 s bounds on the paper placement of one fold, with variants."""
import sys, copy, json, math, time
import numpy as np
from premonitor.evaluation.protocol import ProtocolConfig, load_tracks, find_candidates, draw_segments, prepare_segments
from premonitor.evaluation.runner import _feed_filter
from premonitor.estimation.grid import InputGrid
from premonitor.monitor.factory import MonitorSettings, build_monitor
from premonitor.table import TablePredictor, load_table

D = "../shared/data/alfa-merged/no_failure"
A = [f"{D}/carbonZ_2018-07-18-16-37-39_1_no_failure.csv", f"{D}/carbonZ_2018-09-11-14-16-55_no_failure.csv", f"{D}/carbonZ_2018-09-11-15-05-11_2_no_failure.csv", f"{D}/carbonZ_2018-10-05-14-37-22_1_no_failure.csv", f"{D}/carbonZ_2018-10-05-15-52-12_2_no_failure.csv"]
B = [f"{D}/carbonZ_2018-07-30-16-39-00_3_no_failure.csv", f"{D}/carbonZ_2018-09-11-14-41-38_no_failure.csv", f"{D}/carbonZ_2018-10-05-14-34-20_1_no_failure.csv", f"{D}/carbonZ_2018-10-05-15-52-12_1_no_failure.csv", "../shared/data/alfa-sequence"]


def rows(fold, table_path, noise_k=None, sig=None, fsig=None, horizon=0, per_point=False, settings_kw=None):
    config = ProtocolConfig()
    tracks = load_tracks(A if fold == "A" else B, config.h)
    segs = draw_segments(find_candidates(tracks, config), config)
    prepared = prepare_segments(tracks, segs, config)
    tp = TablePredictor(load_table(table_path), noise_k=noise_k)
    grid = InputGrid(tp.grid_points)
    settings = MonitorSettings(epsilon=0.3, threshold=0.95, samples_per_point=100, seed=config.seed,
                               horizons=tuple(config.horizons), h=config.h, **(settings_kw or {}))
    out = []
    steps = config.horizon_steps
    for item in prepared:
        seg = item.segment
        tr = tracks[seg.track_index]
        base = build_monitor(item.obstacles.obstacles, settings, grid=grid, predictor=tp)
        filt = base.filter
        for i in range(seg.i0 - config.history_steps, seg.i0):
            if fsig is not None:
                x, y, vx, vy = float(tr.x[i]), float(tr.y[i]), float(tr.vx[i]), float(tr.vy[i])
                st = filt.model.state_from_track(x, y, vx, vy)
                filt.update(float(tr.t[i]), st, filt.model.noise_from_track(fsig[0], fsig[1], math.hypot(vx, vy)))
            else:
                _feed_filter(filt, tr, i)
        i0 = seg.i0
        x, y, vx, vy = float(tr.x[i0]), float(tr.y[i0]), float(tr.vx[i0]), float(tr.vy[i0])
        sp = float(tr.sigma_position[i0]) if sig is None else sig[0]
        sv = float(tr.sigma_velocity[i0]) if sig is None else sig[1]
        st = filt.model.state_from_track(x, y, vx, vy)
        from premonitor.monitor.monitor import Monitor
        mon = Monitor(filt, tp, item.obstacles.obstacles, base.config)
        if fsig is None:
            tick = mon.update(float(tr.t[i0]), x, y, vx, vy, sp, sv)
        else:
            tick = mon.update(float(tr.t[i0]), x, y, vx, vy, fsig[0], fsig[1])
        if tick.posterior is None:
            out.append(dict(track=seg.track_index, i0=i0, kind=seg.kind, status=tick.status.value, truth=item.truth_at[horizon].tolist()))
            continue
        w = np.asarray(tick.posterior, dtype=float)
        obs = item.obstacles.obstacles
        n = steps[horizon]
        pr = tp.predict(st, tp.grid_points, w, obs, (n,), measurement_sigma=(sp, sv))
        Dn = len(config.distances)
        b = pr.at_horizon[0, horizon * Dn:(horizon + 1) * Dn]
        rec = dict(track=seg.track_index, i0=i0, kind=seg.kind, speed=math.hypot(vx, vy), sp=sp, sv=sv,
                   bound=b.tolist(), truth=item.truth_at[horizon].tolist(), w=w.tolist())
        if per_point:
            pp = []
            for k in range(len(w)):
                e = np.zeros(len(w)); e[k] = 1.0
                pk = tp.predict(st, tp.grid_points, e, obs, (n,), measurement_sigma=(sp, sv))
                pp.append(pk.at_horizon[0, horizon * Dn:(horizon + 1) * Dn].tolist())
            rec["per_point"] = pp
        out.append(rec)
    return out, tp, config

if __name__ == "__main__":
    pass

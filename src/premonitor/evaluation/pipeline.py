"""``evaluate()``: flights in, Table I / Table II / figures / ``summary.json`` out."""

from __future__ import annotations

import collections
import os
import time
from pathlib import Path

from premonitor.evaluation.protocol import (CURVED, STRAIGHT, ProtocolConfig, draw_segments, find_candidates,
                                            load_tracks, prepare_segments)
from premonitor.evaluation.report import (segment_records, table1_rows, table2_numbers, time_precompute,
                                          write_summary, write_table1, write_table2)
from premonitor.evaluation.runner import METHODS, run_protocol
from premonitor.io.errors import InputError


def expand_paths(paths) -> list[Path]:
    """Files as given; a folder that is not an ALFA sequence stands for its (non-hidden) files, sorted."""
    from premonitor.io.alfa import FIX_SUFFIX
    out = []
    for p in paths or ():
        p = Path(p)
        if p.is_dir() and not any(p.glob("*" + FIX_SUFFIX)):
            files = sorted(f for f in p.iterdir() if f.is_file() and not f.name.startswith("."))
            if not files:
                raise InputError(str(p), "folder holds no files")
            out += files
        else:
            out.append(p)
    return out


def evaluate(paths, out, config: ProtocolConfig = ProtocolConfig(), table: str | None = None,
             preset_name: str = "paper-ct", workers: int | None = None, progress: bool | None = None,
             label: str | None = None, command: str | None = None, figures: bool = True,
             data_format: str = "auto", log=print) -> dict:
    """Run the whole protocol and write every output into ``out``; returns the summary dictionary.

    ``table``: a reach-table file to use; by default the ``preset_name`` table is
    precomputed in this run (its wall time goes into Table II).
    """
    from premonitor.table import TablePredictor, load_table, preset
    started = time.perf_counter()
    files = expand_paths(paths)
    tracks = load_tracks(files, config.h, data_format)
    candidates = find_candidates(tracks, config)
    counts = collections.Counter(c.kind for c in candidates)
    segments = draw_segments(candidates, config)
    if not segments:
        raise InputError(", ".join(str(f) for f in files),
                         f"no usable segment: every track is shorter than {config.history:g} s + "
                         f"{max(config.horizons):g} s of gap-free flight above {config.min_speed:g} m/s, "
                         "or none is straight or curved enough")
    workers = workers or os.cpu_count() or 1
    if table is None:
        spec = preset(preset_name)
        log(f"precomputing the {preset_name} reach table ({spec.cells} sets, {workers} worker(s)) ...")
        reach_table, pre = time_precompute(spec, preset_name, workers, build=True)
    else:
        reach_table = load_table(table, expect_model="ct", expect_h=config.h)
        _, pre = time_precompute(reach_table.spec, str(table), workers, build=False)
    predictor = TablePredictor(reach_table)
    prepared = prepare_segments(tracks, segments, config)
    log(f"{len(tracks)} flight(s), {len(candidates)} candidate segments ({counts[STRAIGHT]} straight, "
        f"{counts[CURVED]} curved); evaluating {len(segments)} ...")
    run = run_protocol(tracks, prepared, predictor, config, progress=progress)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = table1_rows(run)
    write_table1(rows, out)
    t2 = table2_numbers(run, pre)
    write_table2(t2, out)
    figs = {}
    if figures:
        from premonitor.evaluation.figures import pick_figure_segment, plot_figure2, plot_figure4
        seg = pick_figure_segment(run)
        if seg is not None:
            plot_figure4(run, tracks, predictor, seg, out / "fig4.png")
            figs["fig4"] = {"file": "fig4.png", "segment": seg.inputs.segment.to_dict()}
        figs["fig2"] = dict(plot_figure2(out / "fig2.png", seed=config.seed), file="fig2.png")
    status = {m: dict(collections.Counter(s.status[m] for s in run.segments)) for m in METHODS}
    history = collections.Counter()
    for s in run.segments:
        history.update(s.history_events)
    used = collections.Counter(s.inputs.segment.kind for s in run.segments)
    summary = {
        "label": label, "command": command,
        "data": [{"path": str(f), "rows_at_h": len(t), "duration_s": float(t.t[-1] - t.t[0]) if len(t) else 0.0,
                  "format": t.metadata.get("source_format")} for f, t in zip(files, tracks)],
        "protocol": config.to_dict(),
        "monitor": {"epsilon": run.settings.epsilon, "threshold": run.settings.threshold,
                    "samples_per_point": run.settings.samples_per_point, "seed": run.settings.seed,
                    "table": pre["table"], "grid_points": int(len(predictor.grid_points)),
                    "table_speed_range": [float(reach_table.speed_edges[0]), float(reach_table.speed_edges[-1])]},
        "candidates": {STRAIGHT: counts[STRAIGHT], CURVED: counts[CURVED]},
        "segments_used": {STRAIGHT: used[STRAIGHT], CURVED: used[CURVED]},
        "t0_status": status, "history_filter_events": dict(history),
        "table1": rows, "table2": t2, "figures": figs,
        "timing": {"evaluation_loop_s": run.wall_time, "total_s": time.perf_counter() - started},
        "segments": segment_records(run),
    }
    write_summary(out, summary)
    return summary

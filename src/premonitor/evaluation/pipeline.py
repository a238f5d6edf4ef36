"""``evaluate()``: flights in, Table I / Table II / figures / ``summary.json`` out."""

from __future__ import annotations

import collections
import os
import time
from pathlib import Path

import numpy as np

from premonitor.evaluation.protocol import (CURVED, STRAIGHT, ProtocolConfig, draw_segments, find_candidates,
                                            load_tracks, prepare_segments)
from premonitor.evaluation.report import (segment_records, table1_rows, table2_numbers, time_precompute,
                                          write_summary, write_table1, write_table2)
from premonitor.evaluation.runner import METHODS, run_protocol
from premonitor.evaluation.stream import UnselectedConfig
from premonitor.io.errors import InputError
from premonitor.monitor.factory import MonitorSettings
from premonitor.versions import software_versions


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


PLACEMENTS = ("paper", "unselected")
#: share of ticks with MODEL_MISMATCH above which evaluate warns (the noise settings do not fit the data)
MISMATCH_WARN_FRACTION = 0.03


def assign_folds(n_tracks: int, folds: int | None, seed: int) -> dict[int, int]:
    """Flight -> fold: ``folds`` groups of flights (a seeded permutation dealt round-robin);
    ``None``: every flight its own fold (leave-one-flight-out)."""
    if folds is None:
        return {i: i for i in range(n_tracks)}
    if folds < 2:
        raise InputError("--folds", f"need at least 2 folds, got {folds}")
    if folds > n_tracks:
        raise InputError("--folds", f"{folds} folds but only {n_tracks} flight(s): each fold needs a flight")
    perm = np.random.default_rng([seed, 4]).permutation(n_tracks)
    return {int(t): k % folds for k, t in enumerate(perm)}


def evaluate(paths, out, config: ProtocolConfig = ProtocolConfig(), table: str | None = None,
             preset_name: str = "paper-ct", workers: int | None = None, progress: bool | None = None,
             label: str | None = None, command: str | None = None, figures: bool = True,
             data_format: str = "auto", log=print, placement: str = "paper", methods=(),
             folds: int | None = None, settings: MonitorSettings | None = None,
             unselected: UnselectedConfig = UnselectedConfig(), baseline_margin: float = 5.0,
             alpha: float = 0.05) -> dict:
    """Run the whole protocol and write every output into ``out``; returns the summary dictionary.

    ``table``: a reach-table file to use; by default the ``preset_name`` table is
    precomputed in this run (its wall time goes into Table II).
    ``placement``: ``paper`` (Table I only) or ``unselected`` (also the unselected
    obstacles and encounters of :mod:`premonitor.evaluation.stream`).
    ``methods``: registered methods to score beside reach and sampling (e.g.
    :data:`~premonitor.evaluation.methods.BASELINES`).
    ``folds``: K folds of flights, reported per fold and pooled; fitted methods
    are fitted on the other folds (default: leave one flight out, pooled only).
    ``settings``: filter and alarm settings (default: the paper's, with
    ``config.seed``); its sigmas are used for rows without their own.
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
    if placement not in PLACEMENTS:
        raise InputError("--placement", f"{placement!r} is not one of {', '.join(PLACEMENTS)}")
    from premonitor.evaluation.methods import get_method
    extra = tuple(dict.fromkeys(m for m in methods if m not in METHODS))
    for m in extra:
        get_method(m)
    settings = settings or MonitorSettings(epsilon=0.3, threshold=0.95, samples_per_point=100, seed=config.seed,
                                           horizons=tuple(config.horizons), h=config.h)
    fold_of = assign_folds(len(tracks), folds, config.seed)
    fitted = [m for m in extra if get_method(m).fitted]
    if fitted and len(set(fold_of.values())) < 2:
        raise InputError("--data", f"{', '.join(fitted)} is fitted on other flights: give at least 2 flights")
    prepared = prepare_segments(tracks, segments, config)
    log(f"{len(tracks)} flight(s), {len(candidates)} candidate segments ({counts[STRAIGHT]} straight, "
        f"{counts[CURVED]} curved); evaluating {len(segments)} ...")
    context = _Context(tracks, predictor, settings, config, fold_of, baseline_margin, alpha,
                       need_passes=bool(fitted) or placement == "unselected")
    run = run_protocol(tracks, prepared, predictor, config, settings=settings, progress=progress,
                       extra_methods=extra, predictors_for=context.predictor_for)
    stream = None
    if placement == "unselected":
        from premonitor.evaluation.stream import run_stream
        log(f"unselected placement and encounters: {sum(int(p.tick.sum()) for p in context.passes)} ticks ...")
        stream = run_stream(tracks, context.predictor_for, run.methods, config, settings, context.grid, fold_of,
                            unselected, progress=progress, passes=context.passes)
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
    from premonitor.evaluation.extended import (encounters_table, paper_scores, report_markdown, score_placement,
                                                write_extended)
    names = [str(f) for f in files]
    theta = settings.threshold
    conformal = context.conformal_margin if fitted else None
    parts = {"paper": score_placement(paper_scores(run, fold_of), "paper", run.methods, theta, folds is not None,
                                      conformal)}
    enc_rows = None
    if stream is not None:
        parts["unselected"] = score_placement(stream.scores, "unselected", run.methods, theta, folds is not None,
                                              conformal)
        enc_rows = encounters_table(stream.encounters, run.methods, folds is not None)
    write_extended(out, parts, enc_rows)
    fold_ids = sorted(set(fold_of.values())) if folds is not None else ()
    (out / "report.md").write_text(report_markdown(parts, enc_rows, theta, run.methods, fold_ids), encoding="utf-8")
    if figures:
        from premonitor.plotting.evaluation import write_evaluation_figures
        figs.update(write_evaluation_figures(out, parts, run, stream, tracks, predictor, names, theta))
    status = {m: dict(collections.Counter(s.status[m] for s in run.segments)) for m in run.methods}
    reasons = {m: dict(collections.Counter(s.reason[m] for s in run.segments if m in s.reason
                                           and s.status[m] in ("UNKNOWN", "SKIPPED"))) for m in run.methods}
    history = collections.Counter()
    for s in run.segments:
        history.update(s.history_events)
    used = collections.Counter(s.inputs.segment.kind for s in run.segments)
    ticks_fed = sum(history.values()) + len(run.segments)
    mismatch = history.get("model_mismatch", 0) + status["reach"].get("MODEL_MISMATCH", 0)
    warnings = []
    if ticks_fed and mismatch / ticks_fed > MISMATCH_WARN_FRACTION:
        warnings.append(f"MODEL_MISMATCH on {mismatch} of {ticks_fed} filter updates "
                        f"({100 * mismatch / ticks_fed:.1f} %): the measurement noise "
                        f"(--sigma-position {settings.sigma_position:g} m, --sigma-velocity "
                        f"{settings.sigma_velocity:g} m/s where the data carry none) may not fit these data")
        log("warning: " + warnings[-1])
    summary = {
        "label": label, "command": command, "software": software_versions(),
        "data": [{"path": str(f), "rows_at_h": len(t), "duration_s": float(t.t[-1] - t.t[0]) if len(t) else 0.0,
                  "format": t.metadata.get("source_format"), "fold": fold_of[i]}
                 for i, (f, t) in enumerate(zip(files, tracks))],
        "placement": placement, "methods": list(run.methods),
        "folds": {"k": folds, "scheme": "leave one flight out (fitting only, pooled report)" if folds is None else
                  f"{folds} folds of flights (seeded), fitted methods fitted on the other folds"},
        "protocol": config.to_dict(),
        "monitor": {"epsilon": run.settings.epsilon, "threshold": run.settings.threshold,
                    "samples_per_point": run.settings.samples_per_point, "seed": run.settings.seed,
                    "sigma_position": run.settings.sigma_position, "sigma_velocity": run.settings.sigma_velocity,
                    "baseline_margin_m": baseline_margin, "conformal_alpha": alpha,
                    "table": pre["table"], "grid_points": int(len(predictor.grid_points)),
                    "table_speed_range": [float(reach_table.speed_edges[0]), float(reach_table.speed_edges[-1])]},
        "candidates": {STRAIGHT: counts[STRAIGHT], CURVED: counts[CURVED]},
        "segments_used": {STRAIGHT: used[STRAIGHT], CURVED: used[CURVED]},
        "t0_status": status, "t0_unknown_reasons": reasons, "history_filter_events": dict(history),
        "warnings": warnings,
        "table1": rows, "table2": t2, "figures": figs,
        "operating_point": {p: v["operating_point"] for p, v in parts.items()},
        "conformal_margins": context.margin_summary() if fitted else None,
        "timing": {"evaluation_loop_s": run.wall_time, "total_s": time.perf_counter() - started},
        "segments": segment_records(run, names),
    }
    if stream is not None:
        summary["unselected"] = {
            "config": unselected.to_dict(), "ticks": len(stream.ticks), "rows": len(stream.scores),
            "collisions_at_horizon": {f"{h:g}": int(stream.scores.truth["at_horizon"][stream.scores.horizon_index == j]
                                                    .sum()) for j, h in enumerate(config.horizons)},
            "tick_status": stream.status, "unknown_reasons": stream.unknown_reasons,
            "predict_seconds": stream.predict_seconds, "wall_s": stream.wall_time,
            "encounters": enc_rows}
        summary["timing"]["unselected_s"] = stream.wall_time
    summary["timing"]["total_s"] = time.perf_counter() - started
    write_summary(out, summary)
    return summary


class _Context:
    """Builds each method's predictor per flight; fitted ones on the flights outside its fold (cached per fold)."""

    def __init__(self, tracks, table_predictor, settings, config, fold_of, baseline_margin, alpha, need_passes):
        from premonitor.estimation.grid import InputGrid
        from premonitor.evaluation.stream import calibration_residuals, run_filter
        self.table_predictor, self.settings, self.config = table_predictor, settings, config
        self.fold_of, self.baseline_margin, self.alpha = fold_of, baseline_margin, alpha
        self.grid = InputGrid(table_predictor.grid_points)
        self.passes = [run_filter(t, settings, self.grid, config) for t in tracks] if need_passes else None
        self.calibration = calibration_residuals(tracks, self.passes, table_predictor.forward_model.model, self.grid,
                                                 config) if need_passes else None
        self._cache: dict = {}

    def _calibration_for(self, fold):
        return self.calibration.subset([t for t, f in self.fold_of.items() if f != fold])

    def predictor_for(self, method: str, track_index: int):
        from premonitor.evaluation.methods import MethodContext, get_method
        m = get_method(method)
        fold = self.fold_of.get(track_index, 0) if m.fitted else None
        key = (method, fold)
        if key not in self._cache:
            ctx = MethodContext(self.table_predictor, self.settings, self.baseline_margin, self.alpha,
                                self._calibration_for(fold) if m.fitted else None)
            self._cache[key] = m.build(ctx)
        return self._cache[key]

    def conformal_margin(self, fold: int, alpha: float):
        key = ("margins", fold, alpha)
        if key not in self._cache:
            self._cache[key] = self._calibration_for(fold).margins(alpha)
        return self._cache[key]

    def margin_summary(self) -> dict:
        out = {}
        for fold in sorted(set(self.fold_of.values())):
            at, within = self.conformal_margin(fold, self.alpha)
            out[str(fold)] = {"alpha": self.alpha, "calibration_rows": self._calibration_for(fold).rows(),
                              "at_horizon_m": {f"{n * self.config.h:g}": at[n] for n in self.config.horizon_steps},
                              "within_horizon_m": {f"{n * self.config.h:g}": within[n]
                                                   for n in self.config.horizon_steps}}
        return out

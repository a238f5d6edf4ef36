"""What a reach table covers: the :class:`TableSpec`.

Loadable from TOML::

    model = "ct"            # or "dubins"
    h = 0.4                 # s
    steps = 15              # every step 1..steps is stored
    degree = 2
    split = 1
    speed_min = 2.0         # m/s
    speed_max = 30.0
    speed_cell = 0.1
    [inputs]                # one entry per input of the model
    turn_rate = { low = -0.6, high = 0.6, count = 21 }
    [forward]               # forward-model parameters (defaults: the model's)
    velocity_disturbance = 0.3
    turn_rate_drift = 0.045
    position_box = 0.1
    lateral_velocity_box = 0.1

A fixed-wing spec may carry per-step manoeuvre probabilities at top level,
``manoeuvre_probability_by_step = [[q_1(1), ..., q_1(N)], ...]`` (one row per steady
level; :attr:`TableSpec.manoeuvre_probability_by_step`), and per-horizon steady bands,
``horizon_steps = [5, 10]`` with one ``[[horizon_forward]]`` table per entry (:attr:`TableSpec.horizon_steps`).

Input axes are inclusive ``linspace(low, high, count)`` grids; the table's grid
is their product (first input slowest), and the monitor's filter uses exactly
this grid.  ``grid = "cell_centres"`` at top level uses cell centres instead
(Example 5.2's 20 x 20 grid).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from premonitor.estimation.grid import InputGrid
from premonitor.io.errors import InputError
from premonitor.models import CTForwardParameters, DubinsForwardParameters, get_forward_model, get_model
from premonitor.models.ctheading import CTHeadingForwardModel
from premonitor.models.fixedwing import FixedWingForwardModel, FixedWingParameters

_FORWARD_PARAMETERS = {"ct": CTForwardParameters, "dubins": DubinsForwardParameters}
FORWARD_KINDS = ("default", "fixed-wing", "ct-heading")
#: forward parameters written to the spec's JSON only when not 0 (so tables written before them still load)
_WRITTEN_WHEN_SET = ("manoeuvre_probability_straight", "manoeuvre_probability_turning", "tight_sets", "lateral_band",
                     "lateral_band_power", "lateral_band_relative", "turn_decay")
#: the same for a graded table's ``level_forward`` entries: parameters added after graded tables existed
_LEVEL_WRITTEN_WHEN_SET = ("tight_sets", "lateral_band", "lateral_band_power", "lateral_band_relative", "turn_decay")
#: forward parameters that a per-horizon steady model must share with ``forward`` (the assumptions of both modes
#: and the engine's options; only the steady mode's bands and probabilities are fitted per horizon)
HORIZON_SHARED = ("bank_limit", "roll_rate", "velocity_disturbance", "speed_band", "speed_band_first_step",
                  "speed_band_rate", "velocity_error", "position_box", "turning_threshold", "manoeuvre_speed_scale",
                  "manoeuvre_distance_scale", "tight_sets")


@dataclass(frozen=True)
class TableSpec:
    """Everything a reach table depends on.

    Attributes
    ----------
    model : str
        ``"ct"`` or ``"dubins"``.
    h : float
        Step (s).
    steps : int
        Steps stored (1..steps).
    degree, split : int
        Taylor-model degree and pieces per step.
    speed_min, speed_max, speed_cell : float
        Speed range covered (m/s) and cell width.
    inputs : tuple of (name, low, high, count)
        One grid axis per model input.
    forward : tuple of (name, value)
        Forward-model parameters (the model's defaults fill what is missing).
    grid : str
        ``"linspace"`` (inclusive end points) or ``"cell_centres"``.
    max_generators : int
        Zonotope generators per polygon (vertices = 2 x this).
    forward_kind : str
        ``"default"`` (the model's own forward model: Ex. 5.1 for CT) or
        ``"fixed-wing"`` (CT dynamics with bank and roll-rate limits, a calibrated
        turn-rate band and measurement error, :mod:`premonitor.models.fixedwing`;
        ``forward`` then holds :class:`FixedWingParameters`).  Written to the spec
        only when not the default, so older specs keep their JSON.
    noise_k : float
        Run-time measurement-error multiple: the predictor's sets hold for every
        error within ``noise_k`` standard deviations (0 = the paper's behaviour: no
        run-time noise handling).  Only written when non-zero.
    steady_levels : tuple of float
        Graded fixed-wing tables (opt-in): the coverages ``c_1 < ... < c_L`` of ``L`` nested steady
        levels; ``forward`` is the last (widest) level's parameters and ``level_forward`` the others'.
        The table stores ``L + 1`` pieces per set (each level, joined so that every piece holds the one
        before, then the manoeuvre piece), weighted ``1 - q_1, q_1 - q_2, ..., q_L`` (``q_j`` each level's
        ``manoeuvre_probability``, non-increasing; docs/forward-model.md, "Graded bound").  Empty (the
        default): one steady level; written only when set, so older specs keep their JSON.
    level_forward : tuple of forward tuples
        The inner levels' forward parameters (``L - 1`` of them, ascending coverage), each as ``forward``.
    manoeuvre_probability_by_step : tuple of tuple of float
        Optional per-step manoeuvre probabilities (fixed-wing tables with a manoeuvre piece): one row per
        steady level (ascending coverage; one row for a one-level table), ``steps`` values each, ``q_j(n)``
        for the set after step ``n``: non-decreasing in ``n``, each at most the level's
        ``manoeuvre_probability`` (the whole window's), non-increasing across levels at every ``n``, > 0
        (docs/forward-model.md, "Per-step manoeuvre probability").  The sets do not depend on them, only
        the pieces' weights.  Empty (the default): one weight for every step; written only when set, so
        older specs and tables keep their JSON and checksums.
    horizon_steps : tuple of int
        Per-horizon steady bands (opt-in, one-level fixed-wing tables): the last step of each shorter horizon,
        strictly ascending in ``[1, steps)``, e.g. ``(5, 10)`` for 2 s and 4 s at 0.4 s steps.  The steady set
        after step ``n`` is the steady set of ``horizon_forward[g]``'s model, ``g`` the first horizon with
        ``n <= horizon_steps[g]``, and of ``forward``'s beyond the last (each horizon's bands fitted on windows
        truncated at it: ``premonitor calibrate --per-horizon-bands``); the manoeuvre mode is ``forward``'s.
        Needs ``manoeuvre_probability_by_step`` (the probability of leaving the step's own band, not the whole
        window's; docs/forward-model.md, "Per-horizon steady bands").  Empty (the default): one steady model;
        written only when set, so older specs and tables keep their JSON and checksums.
    horizon_forward : tuple of forward tuples
        The shorter horizons' steady parameters, one per ``horizon_steps`` entry, each as ``forward``; the fields
        of :data:`HORIZON_SHARED` must equal ``forward``'s.
    """

    model: str = "ct"
    h: float = 0.4
    steps: int = 15
    degree: int = 2
    split: int = 1
    speed_min: float = 2.0
    speed_max: float = 30.0
    speed_cell: float = 0.1
    inputs: tuple[tuple[str, float, float, int], ...] = (("turn_rate", -0.6, 0.6, 21),)
    forward: tuple[tuple[str, float], ...] = ()
    grid: str = "linspace"
    max_generators: int = 12
    forward_kind: str = "default"
    noise_k: float = 0.0
    steady_levels: tuple[float, ...] = ()
    level_forward: tuple[tuple[tuple[str, float], ...], ...] = ()
    manoeuvre_probability_by_step: tuple[tuple[float, ...], ...] = ()
    horizon_steps: tuple[int, ...] = ()
    horizon_forward: tuple[tuple[tuple[str, float], ...], ...] = ()

    def __post_init__(self) -> None:
        model = get_model(self.model)
        if self.forward_kind not in FORWARD_KINDS:
            raise ValueError(f"forward_kind must be one of {FORWARD_KINDS}, got {self.forward_kind!r}")
        if self.forward_kind == "fixed-wing" and self.model != "ct":
            raise ValueError("forward_kind 'fixed-wing' needs model 'ct'")
        if self.forward_kind == "ct-heading" and self.model != "ct":
            raise ValueError("forward_kind 'ct-heading' needs model 'ct'")
        if not (math.isfinite(self.noise_k) and self.noise_k >= 0):
            raise ValueError("noise_k must be finite and >= 0")
        if self.manoeuvre_probability > 0 and self.split != 1:
            raise ValueError("a table with a manoeuvre mode needs split = 1")
        names = tuple(a[0] for a in self.inputs)
        if names != model.input_names:
            raise ValueError(f"inputs must be {model.input_names} for model {self.model!r}, got {names}")
        for name, low, high, count in self.inputs:
            if not (math.isfinite(low) and math.isfinite(high) and low <= high and int(count) == count and count >= 1):
                raise ValueError(f"input {name!r}: need finite low <= high and an integer count >= 1")
        if not (self.h > 0 and math.isfinite(self.h)):
            raise ValueError("h must be positive")
        if int(self.steps) != self.steps or self.steps < 1:
            raise ValueError("steps must be an integer >= 1")
        if self.degree not in (1, 2, 3):
            raise ValueError("degree must be 1, 2 or 3")
        if not (0 <= self.speed_min < self.speed_max and self.speed_cell > 0):
            raise ValueError("need 0 <= speed_min < speed_max and speed_cell > 0")
        n = (self.speed_max - self.speed_min) / self.speed_cell
        if abs(n - round(n)) > 1e-6:
            raise ValueError("(speed_max - speed_min) must be a whole number of speed cells")
        if self.grid not in ("linspace", "cell_centres"):
            raise ValueError("grid must be 'linspace' or 'cell_centres'")
        known = {f.name for f in dataclasses.fields(self._parameter_class())}
        unknown = [k for k, _ in self.forward if k not in known]
        if unknown:
            raise ValueError(f"unknown forward-model parameter(s) {unknown} for {self.model!r} (known: {sorted(known)})")
        # every forward-model parameter spelled out, so equal tables have equal specs
        full = dataclasses.asdict(self.forward_parameters())   # validates values
        object.__setattr__(self, "forward", tuple(sorted((k, float(v)) for k, v in full.items())))
        self._check_levels(known)
        self._check_horizons(known)
        self._check_by_step()

    def _check_horizons(self, known: set) -> None:
        """Validate (and spell out) the per-horizon steady bands: see ``horizon_steps``."""
        try:
            ends = tuple(int(n) for n in self.horizon_steps)
        except (TypeError, ValueError):
            raise ValueError(f"horizon_steps must be integers, got {self.horizon_steps!r}") from None
        if any(int(n) != n for n in self.horizon_steps):
            raise ValueError(f"horizon_steps must be integers, got {list(self.horizon_steps)}")
        object.__setattr__(self, "horizon_steps", ends)
        if not ends:
            if self.horizon_forward:
                raise ValueError("horizon_forward needs horizon_steps")
            return
        if self.forward_kind != "fixed-wing" or self.manoeuvre_probability <= 0:
            raise ValueError("horizon_steps need a fixed-wing table with a manoeuvre probability")
        if self.steady_levels:
            raise ValueError("horizon_steps and steady_levels do not combine")
        if ends[0] < 1 or ends[-1] >= self.steps or any(b <= a for a, b in zip(ends, ends[1:])):
            raise ValueError(f"horizon_steps must be strictly ascending steps in [1, {self.steps}), got {list(ends)}")
        if len(self.horizon_forward) != len(ends):
            raise ValueError(f"{len(ends)} horizon_steps need {len(ends)} horizon_forward entries, "
                             f"got {len(self.horizon_forward)}")
        if not self.manoeuvre_probability_by_step:
            raise ValueError("horizon_steps need manoeuvre_probability_by_step (the probability of leaving each "
                             "step's own band)")
        whole = dict(self.forward)
        inner = []
        for forward in self.horizon_forward:
            unknown = [k for k, _ in forward if k not in known]
            if unknown:
                raise ValueError(f"unknown forward-model parameter(s) {unknown} in horizon_forward")
            full = dataclasses.asdict(FixedWingParameters(**dict(forward)))
            differ = [k for k in HORIZON_SHARED if full[k] != whole[k]]
            if differ:
                raise ValueError(f"horizon_forward must share {differ} with forward (assumptions of both modes)")
            if FixedWingParameters(**full).mode_aware:
                raise ValueError("horizon_forward and mode-aware manoeuvre probabilities do not combine")
            inner.append(tuple(sorted((k, float(v)) for k, v in full.items())))
        object.__setattr__(self, "horizon_forward", tuple(inner))
        if self.forward_parameters().mode_aware:
            raise ValueError("horizon_steps and mode-aware manoeuvre probabilities do not combine")

    def _check_by_step(self) -> None:
        """Validate (and spell out) ``manoeuvre_probability_by_step``."""
        rows = tuple(tuple(float(v) for v in row) for row in self.manoeuvre_probability_by_step)
        object.__setattr__(self, "manoeuvre_probability_by_step", rows)
        if not rows:
            return
        if self.forward_kind != "fixed-wing" or self.manoeuvre_probability <= 0:
            raise ValueError("manoeuvre_probability_by_step needs a fixed-wing table with a manoeuvre probability")
        params = self.level_parameters()
        if any(p.mode_aware for p in params):
            raise ValueError("manoeuvre_probability_by_step and mode-aware manoeuvre probabilities do not combine")
        if len(rows) != len(params):
            raise ValueError(f"manoeuvre_probability_by_step needs one row per steady level ({len(params)}), "
                             f"got {len(rows)}")
        if any(len(row) != self.steps for row in rows):
            raise ValueError(f"manoeuvre_probability_by_step rows need {self.steps} finite values each")
        q = np.array(rows, dtype=float)
        if not np.all(np.isfinite(q)):
            raise ValueError(f"manoeuvre_probability_by_step rows need {self.steps} finite values each")
        if not np.all((q > 0) & (q <= 1)):
            raise ValueError("manoeuvre_probability_by_step values must be in (0, 1]")
        if np.any(np.diff(q, axis=1) < 0):
            raise ValueError("manoeuvre_probability_by_step must be non-decreasing in the step")
        if np.any(np.diff(q, axis=0) > 0):
            raise ValueError("manoeuvre_probability_by_step must be non-increasing across levels at every step")
        whole = np.array([p.manoeuvre_probability for p in params])
        if np.any(q > whole[:, None]):
            raise ValueError("manoeuvre_probability_by_step must be at most each level's manoeuvre_probability")

    def _check_levels(self, known: set) -> None:
        """Validate (and spell out) the graded levels: see ``steady_levels``."""
        levels = tuple(float(c) for c in self.steady_levels)
        object.__setattr__(self, "steady_levels", levels)
        if not levels:
            if self.level_forward:
                raise ValueError("level_forward needs steady_levels")
            return
        if self.forward_kind != "fixed-wing":
            raise ValueError("steady_levels need forward_kind 'fixed-wing'")
        if not all(0.0 < c < 1.0 for c in levels) or any(b <= a for a, b in zip(levels, levels[1:])):
            raise ValueError(f"steady_levels must be ascending coverages in (0, 1), got {list(levels)}")
        if len(self.level_forward) != len(levels) - 1:
            raise ValueError(f"{len(levels)} steady levels need {len(levels) - 1} level_forward entries, "
                             f"got {len(self.level_forward)}")
        inner = []
        for forward in self.level_forward:
            unknown = [k for k, _ in forward if k not in known]
            if unknown:
                raise ValueError(f"unknown forward-model parameter(s) {unknown} in level_forward")
            full = dataclasses.asdict(FixedWingParameters(**dict(forward)))
            inner.append(tuple(sorted((k, float(v)) for k, v in full.items())))
        object.__setattr__(self, "level_forward", tuple(inner))
        params = self.level_parameters()
        if any(p.mode_aware for p in params):
            raise ValueError("steady_levels and mode-aware manoeuvre probabilities do not combine")
        q = [p.manoeuvre_probability for p in params]
        if not all(v > 0 for v in q) or any(b > a for a, b in zip(q, q[1:])):
            raise ValueError(f"the levels' manoeuvre probabilities must be > 0 and non-increasing, got {q}")

    # ------------------------------------------------------------------ derived
    def _parameter_class(self):
        return FixedWingParameters if self.forward_kind == "fixed-wing" else _FORWARD_PARAMETERS[self.model]

    def forward_parameters(self):
        """The forward-model parameter dataclass."""
        return self._parameter_class()(**dict(self.forward))

    def forward_model(self):
        """The forward model the table was computed for (the steady mode for a fixed-wing table)."""
        if self.forward_kind == "fixed-wing":
            return FixedWingForwardModel(self.forward_parameters(), h=self.h, steady=True)
        if self.forward_kind == "ct-heading":   # Ex. 5.1 plus heading-sector support bounds (issue 11)
            return CTHeadingForwardModel(self.forward_parameters(), h=self.h)
        return get_forward_model(self.model, self.forward_parameters())

    def level_parameters(self) -> list:
        """The steady levels' :class:`FixedWingParameters`, ascending coverage (one: ``forward``'s)."""
        return [FixedWingParameters(**dict(f)) for f in self.level_forward] + [self.forward_parameters()]

    def piece_probabilities(self) -> tuple[float, ...]:
        """The manoeuvre probabilities ``q_1 >= ... >= q_L`` of the steady levels (empty: no manoeuvre piece)."""
        if self.manoeuvre_probability <= 0:
            return ()
        return tuple(p.manoeuvre_probability for p in self.level_parameters())

    def piece_probabilities_by_step(self) -> np.ndarray | None:
        """``(steps, L)`` per-step manoeuvre probabilities ``q_j(n)`` (row ``n - 1``), or None (one per level)."""
        if not self.manoeuvre_probability_by_step or self.manoeuvre_probability <= 0:
            return None
        return np.array(self.manoeuvre_probability_by_step, dtype=float).T.copy()

    def horizon_parameters(self) -> list:
        """The steady model's :class:`FixedWingParameters` per horizon: ``horizon_forward``'s, then ``forward``'s."""
        return [FixedWingParameters(**dict(f)) for f in self.horizon_forward] + [self.forward_parameters()]

    def steady_step_groups(self) -> list[tuple[int, int, object]]:
        """``(first, stop, forward model)`` per horizon: the steady sets after steps ``first + 1 .. stop`` are that
        model's (one group, ``forward``'s model, without per-horizon bands)."""
        if not self.horizon_steps:
            return [(0, self.steps, self.forward_model())]
        bounds = [0, *self.horizon_steps, self.steps]
        models = [FixedWingForwardModel(p, h=self.h, steady=True) for p in self.horizon_parameters()]
        return [(a, b, m) for a, b, m in zip(bounds[:-1], bounds[1:], models)]

    def level_forward_models(self) -> list:
        """The steady level's forward models, ascending coverage (fixed-wing tables)."""
        return [FixedWingForwardModel(p, h=self.h, steady=True) for p in self.level_parameters()]

    @property
    def manoeuvre_probability(self) -> float:
        """Weight of the manoeuvre piece (0 when the table has none)."""
        return float(dict(self.forward).get("manoeuvre_probability", 0.0)) if self.forward_kind == "fixed-wing" else 0.0

    def manoeuvre_forward_model(self):
        """The manoeuvre mode (band dropped) of a fixed-wing table, or None."""
        if self.forward_kind != "fixed-wing":
            return None
        return FixedWingForwardModel(self.forward_parameters(), h=self.h, steady=False)

    @property
    def speed_cells(self) -> int:
        return int(round((self.speed_max - self.speed_min) / self.speed_cell))

    def speed_edges(self) -> np.ndarray:
        """``(S + 1,)`` speed cell edges."""
        return self.speed_min + np.arange(self.speed_cells + 1) * self.speed_cell

    def input_grid(self) -> InputGrid:
        """The input grid (product of the axes, first input slowest)."""
        if self.grid == "linspace":
            axes = [np.linspace(low, high, int(count)) for _, low, high, count in self.inputs]
            mesh = np.meshgrid(*axes, indexing="ij")
            return InputGrid(np.stack([m.ravel() for m in mesh], axis=-1))
        return InputGrid.cell_centres([a[1] for a in self.inputs], [a[2] for a in self.inputs],
                                      [int(a[3]) for a in self.inputs])

    @property
    def cells(self) -> int:
        return self.speed_cells * len(self.input_grid())

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict:
        full = dataclasses.asdict(self.forward_parameters())
        for name in _WRITTEN_WHEN_SET:      # added later: left out at their default, so older tables round-trip
            if full.get(name) == 0.0:
                del full[name]
        doc = {"model": self.model, "h": self.h, "steps": self.steps, "degree": self.degree, "split": self.split,
                "speed_min": self.speed_min, "speed_max": self.speed_max, "speed_cell": self.speed_cell,
                "inputs": [{"name": n, "low": lo, "high": hi, "count": int(c)} for n, lo, hi, c in self.inputs],
                "forward": full, "grid": self.grid, "max_generators": self.max_generators}
        if self.forward_kind != "default":
            doc["forward_kind"] = self.forward_kind
        if self.noise_k:
            doc["noise_k"] = self.noise_k
        if self.steady_levels:          # graded tables only: older specs keep their JSON
            doc["steady_levels"] = list(self.steady_levels)
            doc["level_forward"] = [{k: v for k, v in f if not (k in _LEVEL_WRITTEN_WHEN_SET and v == 0.0)}
                                    for f in self.level_forward]
        if self.manoeuvre_probability_by_step:   # per-step probabilities only: older specs keep their JSON
            doc["manoeuvre_probability_by_step"] = [list(row) for row in self.manoeuvre_probability_by_step]
        if self.horizon_steps:      # per-horizon steady bands only: older specs keep their JSON
            doc["horizon_steps"] = list(self.horizon_steps)
            doc["horizon_forward"] = [{k: v for k, v in f if not (k in _WRITTEN_WHEN_SET and v == 0.0)}
                                      for f in self.horizon_forward]
        return doc

    def to_json(self) -> str:
        """Canonical JSON (sorted keys) of the full spec, forward defaults filled in."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, doc: dict, source: str = "spec") -> "TableSpec":
        try:
            model = doc.get("model", "ct")
            inputs_doc = doc.get("inputs")
            if inputs_doc is None:
                inputs = TableSpec.inputs if model == "ct" else DUBINS_INPUTS
            elif isinstance(inputs_doc, dict):   # TOML: [inputs] table, in the model's input order
                inputs = tuple((name, float(v["low"]), float(v["high"]), int(v["count"])) for name, v in inputs_doc.items())
            else:                                # JSON: an ordered list
                inputs = tuple((v["name"], float(v["low"]), float(v["high"]), int(v["count"])) for v in inputs_doc)
            forward = tuple(sorted((str(k), float(v)) for k, v in (doc.get("forward") or {}).items()))
            scalars = {k: doc[k] for k in ("h", "steps", "degree", "split", "speed_min", "speed_max", "speed_cell",
                                           "grid", "max_generators", "forward_kind", "noise_k") if k in doc}
            levels = tuple(float(c) for c in doc.get("steady_levels", ()))
            level_forward = tuple(tuple(sorted((str(k), float(v)) for k, v in f.items()))
                                  for f in doc.get("level_forward", ()))
            by_step = tuple(tuple(float(v) for v in row) for row in doc.get("manoeuvre_probability_by_step", ()))
            horizon_steps = tuple(doc.get("horizon_steps", ()))
            horizon_forward = tuple(tuple(sorted((str(k), float(v)) for k, v in f.items()))
                                    for f in doc.get("horizon_forward", ()))
            unknown = set(doc) - set(scalars) - {"model", "inputs", "forward", "steady_levels", "level_forward",
                                                 "manoeuvre_probability_by_step", "horizon_steps", "horizon_forward"}
            if unknown:
                raise ValueError(f"unknown key(s) {sorted(unknown)}")
            for k in ("steps", "degree", "split", "max_generators"):
                if k in scalars:
                    scalars[k] = int(scalars[k])
            for k in ("h", "speed_min", "speed_max", "speed_cell", "noise_k"):
                if k in scalars:
                    scalars[k] = float(scalars[k])
            return cls(model=model, inputs=inputs, forward=forward, steady_levels=levels, level_forward=level_forward,
                       manoeuvre_probability_by_step=by_step, horizon_steps=horizon_steps,
                       horizon_forward=horizon_forward, **scalars)
        except (ValueError, TypeError, KeyError, AttributeError) as exc:
            raise InputError(source, f"invalid table spec: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> "TableSpec":
        """Read a spec from a TOML file (see module docstring)."""
        path = Path(path)
        try:
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(str(path), "file not found") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise InputError(str(path), f"invalid TOML: {exc}") from None
        return cls.from_dict(doc, str(path))


def _toml_value(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


def _toml_list(value: list) -> str:
    """A TOML array (of values or of arrays)."""
    return "[" + ", ".join(_toml_list(v) if isinstance(v, list) else _toml_value(v) for v in value) + "]"


def spec_to_toml(spec: TableSpec, header: str = "") -> str:
    """TOML text of ``spec`` that :meth:`TableSpec.from_toml` reads back to an equal spec."""
    doc = spec.to_dict()
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    for key in sorted(k for k in doc if k not in ("inputs", "forward", "level_forward", "horizon_forward")):
        value = doc[key]
        text = _toml_list(value) if isinstance(value, list) else _toml_value(value)
        lines.append(f"{key} = {text}")
    lines.append("")
    lines.append("[inputs]")
    for item in doc["inputs"]:
        lines.append(f'{item["name"]} = {{ low = {_toml_value(item["low"])}, high = {_toml_value(item["high"])}, '
                     f'count = {int(item["count"])} }}')
    lines.append("")
    lines.append("[forward]")
    for key, value in sorted(doc["forward"].items()):
        lines.append(f"{key} = {_toml_value(value)}")
    for level, forward in zip(doc.get("steady_levels", ()), doc.get("level_forward", ())):
        lines += ["", f"[[level_forward]]   # steady level at coverage {level}"]
        lines += [f"{key} = {_toml_value(value)}" for key, value in sorted(forward.items())]
    for last, forward in zip(doc.get("horizon_steps", ()), doc.get("horizon_forward", ())):
        lines += ["", f"[[horizon_forward]]   # steady bands of the steps up to {last}"]
        lines += [f"{key} = {_toml_value(value)}" for key, value in sorted(forward.items())]
    return "\n".join(lines) + "\n"


def write_spec_toml(spec: TableSpec, path: str | Path, header: str = "") -> Path:
    """Write ``spec`` as TOML to ``path`` (see :func:`spec_to_toml`)."""
    path = Path(path)
    path.write_text(spec_to_toml(spec, header), encoding="utf-8")
    return path


DUBINS_INPUTS = (("u_v", -0.5, 0.5, 20), ("u_psi", -0.5, 0.5, 20))

PRESETS: dict[str, TableSpec] = {
    # The paper's CT setup: h = 0.4 s, Ex. 5.1 bounds, 0.1 m/s cells over [2, 30] m/s (280 cells, as the
    # paper's 5600 = 280 x 20).  Turn-rate grid [-0.6, 0.6] rad/s in 21 points (0.06 rad/s apart, straight
    # flight exactly on the grid): the 99th percentile of |turn rate| over the ALFA no-failure flights is
    # 0.61 rad/s (docs/table.md gives the command).  280 x 21 = 5880 sets.
    "paper-ct": TableSpec(),
    # Example 5.2's Dubins setup: h = 0.5 s, 20 x 20 cell-centre grid over [-0.5, 0.5]^2, 8 steps (4 s),
    # speeds [0, 5] m/s in 0.25 m/s cells: 20 x 400 = 8000 sets.
    "dubins": TableSpec(model="dubins", h=0.5, steps=8, speed_min=0.0, speed_max=5.0, speed_cell=0.25,
                        inputs=DUBINS_INPUTS, grid="cell_centres"),
    # paper-ct with the turn-rate drift doubled to 0.09 rad/s per step: ALFA's fixed-wing turn entries
    # change the turn rate faster than Ex. 5.1's 0.045 allows (p90 of |dOmega| per 0.4 s step is 0.108,
    # measurement noise included); fewer missed collisions, more false alarms (docs/evaluation.md).
    "alfa-ct": TableSpec(forward=(("turn_rate_drift", 0.09),)),
    # paper-ct's forward model and grid, sets capped by heading-sector support bounds (issue 11,
    # docs/reachability.md "Heading-sector support"): the same reachable set, tighter enclosures at 4-6 s.
    "paper-ct-tight": TableSpec(forward_kind="ct-heading"),
    # Small fixed-wing at PX4's defaults (FW_R_LIM 50 deg bank, FW_R_RMAX 70 deg/s roll rate): every roll-in
    # and roll-out the autopilot allows, no calibrated band (docs/forward-model.md); sets hold for measurement
    # errors within 3 sigma (0.6 m/s baked in = 3 x 0.2 m/s GPS velocity; position errors grow obstacles).
    "px4-fixed-wing": TableSpec(forward_kind="fixed-wing", noise_k=3.0,
                                forward=(("bank_limit", 50.0), ("roll_rate", 70.0), ("turn_rate_band", 10.0),
                                         ("velocity_disturbance", 0.3), ("velocity_error", 0.6))),
    # The same limits with the steady bands (turn rate, speed, heading, distance) and q calibrated on the ALFA
    # Carbon-Z flights (9 no-failure flights + the alfa-sequence flight, coverage 0.99, rounded up; command in
    # docs/forward-model.md).  Fit on every ALFA flight: score ALFA with per-fold specs, not with this.
    "alfa-fixed-wing": TableSpec(forward_kind="fixed-wing", noise_k=3.0,
                                 forward=(("bank_limit", 51.0), ("roll_rate", 70.0), ("turn_rate_band", 1.10),
                                          ("band_first_step", 0.29), ("band_rate", 0.708), ("speed_band", 8.21),
                                          ("speed_band_first_step", 1.25), ("speed_band_rate", 0.807),
                                          ("heading_band_fraction", 0.81), ("heading_band_first_fraction", 1.02),
                                          ("heading_band_rate", 0.86), ("heading_band_in_fraction", 0.52),
                                          ("heading_band_in_first_fraction", 0.80), ("heading_band_in_rate", 0.92),
                                          ("distance_band_fraction", 0.84), ("distance_band_first_fraction", 1.07),
                                          ("distance_band_rate", 0.93), ("turning_threshold", 0.1),
                                          ("manoeuvre_speed_scale", 1.0), ("manoeuvre_distance_scale", 0.90),
                                          ("velocity_disturbance", 0.0), ("velocity_error", 0.6),
                                          ("manoeuvre_probability", 0.016))),
    # A small CT table for tests: 5-25 m/s in 0.5 m/s cells, 11 turn rates (440 sets).
    "small-ct": TableSpec(speed_min=5.0, speed_max=25.0, speed_cell=0.5,
                          inputs=(("turn_rate", -0.6, 0.6, 11),)),
}


def preset(name: str) -> TableSpec:
    """A built-in spec by name (see :data:`PRESETS`)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError("--preset", f"unknown preset {name!r} (known: {', '.join(PRESETS)})") from None

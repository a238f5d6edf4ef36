"""Shared test helpers: synthetic constant-turn tracks with known noise; the command line in process."""

import warnings
from dataclasses import dataclass

import numpy as np
import pytest

from premonitor.io.track import Track
from premonitor.models import CoordinatedTurn
from premonitor.table import TableSpec, precompute


def constant_turn_track(turn_rate, speed=18.0, steps=60, h=0.4, sigma_position=0.0, sigma_velocity=0.0,
                        seed=0, heading=0.3, turn_rate_fn=None, with_sigmas=True) -> tuple[Track, np.ndarray]:
    """A CT track (true states) and noisy measurements of it; returns (noisy track, true states)."""
    model = CoordinatedTurn()
    state = np.array([100.0, speed * np.cos(heading), -50.0, speed * np.sin(heading)])
    states = [state]
    for k in range(steps - 1):
        omega = turn_rate if turn_rate_fn is None else turn_rate_fn(k * h)
        state = model.step(state, np.array([omega]), h)
        states.append(state)
    states = np.array(states)
    rng = np.random.default_rng(seed)
    noisy = states + rng.normal(size=states.shape) * [sigma_position, sigma_velocity, sigma_position, sigma_velocity]
    t = np.arange(steps) * h
    n = len(t)
    sigmas = (np.full(n, max(sigma_position, 1e-3)), np.full(n, max(sigma_velocity, 1e-3))) if with_sigmas else (None, None)
    track = Track(t, noisy[:, 0], noisy[:, 2], noisy[:, 1], noisy[:, 3], *sigmas, name="synthetic")
    return track, states


@pytest.fixture
def ct_track():
    return constant_turn_track


@pytest.fixture(scope="session")
def small_ct_table():
    """The ``small-ct`` preset's table (5-25 m/s in 0.5 m/s cells, 11 turn rates), built once per session; read only.
    (Several worker counts give it bit for bit: tests/test_table.py checks that on its own builds.)"""
    from premonitor.table import preset
    return precompute(preset("small-ct"), workers=1)


@pytest.fixture(scope="session")
def small_ct_table_path(small_ct_table, tmp_path_factory):
    """:func:`small_ct_table` saved once per session (``.npz``); read only."""
    from premonitor.table import save_table
    path = tmp_path_factory.mktemp("small-ct") / "small-ct.npz"
    save_table(small_ct_table, path)
    return path


@pytest.fixture(scope="session")
def small_fixed_wing_table():
    """A small noise-aware (noise_k = 3) fixed-wing table, speeds 12-18 m/s: two pieces weighted by q (the
    manoeuvre piece holds the steady one). Shared by the fixed-wing, fleet and fused-tick tests; read only."""
    spec = TableSpec(speed_min=12.0, speed_max=18.0, speed_cell=0.5, inputs=(("turn_rate", -0.4, 0.4, 5),),
                     forward_kind="fixed-wing", noise_k=3.0,
                     forward=(("turn_rate_band", 0.2), ("velocity_error", 0.45), ("manoeuvre_probability", 0.1),
                              ("speed_band", 1.5), ("speed_band_first_step", 0.4), ("speed_band_rate", 0.8),
                              ("velocity_disturbance", 0.05)))
    return precompute(spec, workers=1)


@dataclass(frozen=True)
class CliRun:
    """What a ``premonitor`` run gave: exit status and the text it wrote (as ``subprocess.run`` reports them)."""

    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def cli(capsys):
    """``cli(*argv)``: the command line's ``main`` in this process, as a user's run of ``premonitor ...`` would go
    (argparse's exit becomes the status).  For checks of what the command answers; checks of the process itself
    (signals, closed or full outputs, pipes, memory) start a real subprocess."""
    import premonitor.cli.main as command_line

    def run(*argv) -> CliRun:
        capsys.readouterr()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")          # what the interpreter would print on stderr (once a place)
            try:
                code = command_line.main([str(a) for a in argv])
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
        out, err = capsys.readouterr()
        err += "".join(warnings.formatwarning(w.message, w.category, w.filename, w.lineno) for w in caught
                       if not issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning)))
        return CliRun(code, out, err)
    return run


# A small graded fixed-wing spec's parts (tests/test_graded.py, tests/test_per_step_probability.py): three steady
# levels; narrower turn-rate bands leave the steady mode more often (q falls as the band widens).
_GRADED_COMMON = (("velocity_error", 0.3), ("speed_band", 1.0), ("speed_band_first_step", 0.3),
                  ("speed_band_rate", 0.8), ("velocity_disturbance", 0.05))
GRADED_LEVELS = [_GRADED_COMMON + (("turn_rate_band", 0.04), ("manoeuvre_probability", 0.5)),
                 _GRADED_COMMON + (("turn_rate_band", 0.1), ("manoeuvre_probability", 0.2)),
                 _GRADED_COMMON + (("turn_rate_band", 0.25), ("manoeuvre_probability", 0.05))]
GRADED_BASE = dict(speed_min=12.0, speed_max=14.0, speed_cell=0.5, inputs=(("turn_rate", -0.4, 0.4, 5),), steps=8,
                   forward_kind="fixed-wing")


# a calibrated-looking fixed-wing steady mode (bands on turn rate, speed, heading both sides, distance), shared by the
# tight-set and lateral-band containment tests
BANDED_STEADY = dict(turn_rate_band=0.76, band_first_step=0.11, band_rate=0.77, speed_band=7.9,
                     speed_band_first_step=1.3, speed_band_rate=0.72, velocity_disturbance=0.0,
                     velocity_error=0.6, heading_band_fraction=0.75, heading_band_first_fraction=0.95,
                     heading_band_rate=0.86, heading_band_in_fraction=0.42, heading_band_in_first_fraction=0.92,
                     heading_band_in_rate=0.76, distance_band_fraction=0.42, distance_band_first_fraction=0.42,
                     manoeuvre_distance_scale=2.17, manoeuvre_probability=0.3)

"""premonitor.libm: the C library's functions as ufuncs, the same bits with and without AVX-512.

The cross-CPU claim is checked by running numpy with its AVX-512 loops switched off
(``NPY_DISABLE_CPU_FEATURES``) in a subprocess and comparing the bits of both processes' answers.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from premonitor import libm

_RNG = np.random.default_rng(20261224)
_X = np.concatenate([_RNG.uniform(-40.0, 40.0, 4000), _RNG.normal(0.0, 1e-3, 1000),
                     [0.0, -0.0, 1.0, -1.0, 700.0, -745.0, 1e-310]])
_Y = _RNG.uniform(-3.0, 3.0, _X.size)
_POS = np.abs(_X) + 1e-300

_CASES = {
    "exp": (libm.exp, math.exp, (_X,)),
    "log": (libm.log, math.log, (_POS,)),
    "log1p": (libm.log1p, math.log1p, (_POS,)),
    "expm1": (libm.expm1, math.expm1, (np.clip(_X, -40, 40),)),
    "arctan2": (libm.arctan2, math.atan2, (_Y, _X)),
    "arctan": (libm.arctan, math.atan, (_X,)),
    "power": (libm.power, math.pow, (_POS + 1e-3, _Y)),
}


@pytest.mark.parametrize("name", sorted(_CASES))
def test_each_function_is_the_c_library_bit_for_bit(name):
    ufunc, scalar, args = _CASES[name]
    got = ufunc(*args)
    want = np.array([scalar(*a) for a in zip(*args)])
    assert got.dtype == np.float64 and got.shape == args[0].shape
    assert np.array_equal(got.view(np.int64), want.view(np.int64))


def test_edge_values_follow_c99():
    assert np.array_equal(libm.log(np.array([0.0, -1.0, np.inf])), [-np.inf, np.nan, np.inf], equal_nan=True)
    assert np.isnan(libm.log(np.nan)) and np.isnan(libm.exp(np.nan)) and np.isnan(libm.arctan2(np.nan, 1.0))
    assert libm.log1p(-1.0) == -np.inf and np.isnan(libm.log1p(-2.0))
    assert libm.exp(-np.inf) == 0.0 and libm.exp(np.inf) == np.inf
    assert libm.arctan2(0.0, -0.0) == math.pi and libm.arctan2(-0.0, -1.0) == -math.pi


def test_ufunc_features_broadcast_and_out():
    out = np.full((2, 3), np.nan)
    res = libm.exp(np.zeros((2, 3)), out=out)
    assert res is out and np.all(out == 1.0)
    assert libm.arctan2(np.ones((4, 1)), np.ones(3)).shape == (4, 3)
    assert libm.exp(np.zeros(3, dtype=np.float32)).dtype == np.float64


_CHILD = r"""
import json, sys, numpy as np
from premonitor import libm
rng = np.random.default_rng(7)
x = rng.uniform(-40, 40, 20000); y = rng.uniform(-3, 3, 20000); p = np.abs(x) + 1e-300
res = {"libm_" + n: f(*a).view(np.int64).tolist()[:: 97] + [int(np.bitwise_xor.reduce(f(*a).view(np.int64)))]
       for n, f, a in [("exp", libm.exp, (x,)), ("log", libm.log, (p,)), ("arctan2", libm.arctan2, (y, x)),
                       ("power", libm.power, (p, y))]}
res.update({"numpy_" + n: f(*a).view(np.int64).tolist()[:: 97] + [int(np.bitwise_xor.reduce(f(*a).view(np.int64)))]
            for n, f, a in [("sin", np.sin, (x,)), ("cos", np.cos, (x,)), ("sqrt", np.sqrt, (p,)),
                            ("hypot", np.hypot, (x, y))]})
json.dump(res, sys.stdout)
"""


def _child(disable: str | None) -> dict:
    env = dict(os.environ)
    env.pop("NPY_DISABLE_CPU_FEATURES", None)
    if disable:
        env["NPY_DISABLE_CPU_FEATURES"] = disable
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_same_bits_with_numpys_avx512_loops_on_and_off():
    """The functions here, and numpy's sin/cos/sqrt/hypot that the code keeps, give the same bits whether or
    not numpy may use AVX-512 (on a CPU without it both runs take the same loops, and the test holds
    trivially)."""
    on, off = _child(None), _child("AVX512_ICL AVX512_SKX X86_V4")
    assert on.keys() == off.keys()
    for name in on:
        assert on[name] == off[name], name


def test_replay_of_a_real_flight_gives_the_same_bytes_with_and_without_avx512(tmp_path):
    """End to end: the bundled ALFA flight through ``premonitor replay`` (the filter's posterior, the
    probabilities, the alerts) writes the same bytes whether or not numpy may use AVX-512.  Before the
    filter used these functions its posterior means differed in their last digits on an AVX-512 CPU."""
    from importlib.resources import files

    track = files("premonitor.data") / "alfa_carbonz_2018-07-18-15-53-31.csv"
    (tmp_path / "obs.toml").write_text('[[obstacle]]\nname = "box"\ntype = "box"\n'
                                       'xmin = -40\nxmax = 40\nymin = -40\nymax = 40\n')
    outs = []
    for disable in (None, "AVX512_ICL AVX512_SKX X86_V4"):
        env = dict(os.environ)
        env.pop("NPY_DISABLE_CPU_FEATURES", None)
        if disable:
            env["NPY_DISABLE_CPU_FEATURES"] = disable
        proc = subprocess.run([sys.executable, "-m", "premonitor.cli.main", "replay", str(track), "--obstacles",
                               str(tmp_path / "obs.toml"), "--samples", "50", "--jsonl", "-"],
                              env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        outs.append(proc.stdout)
    assert len(outs[0].splitlines()) > 100
    assert outs[0] == outs[1]


def test_versions_name_the_cpu_features_numpy_may_use():
    """``summary.json``'s ``software`` says whether numpy's AVX-512 loops were on (they are the reason the
    bits of an evaluation depended on the CPU before ``premonitor.libm``)."""
    code = "from premonitor.versions import software_versions as s; print(s()['cpu_features'])"
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES="AVX512_ICL AVX512_SKX X86_V4")
    off = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert off.stdout.strip() and "AVX512" not in off.stdout and "X86_V4" not in off.stdout
    from premonitor.versions import software_versions
    here = software_versions()["cpu_features"]
    assert isinstance(here, str) and here

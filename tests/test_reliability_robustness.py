"""Issue 13: the robustness script (benchmarks/robustness.py) runs in CI and every case holds."""

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "robustness.py"


@pytest.mark.slow
def test_robustness_script_every_case_holds():
    proc = subprocess.run([sys.executable, str(SCRIPT)], capture_output=True, text=True, timeout=600)
    print(proc.stdout)
    lines = proc.stdout.strip().splitlines()
    assert lines and lines[-1].endswith("cases hold"), proc.stdout + proc.stderr
    held, total = map(int, lines[-1].split()[0].split("/"))
    assert proc.returncode == 0 and held == total >= 25, proc.stdout + proc.stderr
    assert not [line for line in lines[1:-1] if "  FAIL  " in line]

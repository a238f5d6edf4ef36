"""Turn-rate and speed percentiles of the ALFA flights (the basis of the paper-ct grid and speed range).

Run from the repository root:  .venv/bin/python scripts/alfa_turn_rates.py [../shared/data]

Each flight is read with premonitor's readers, resampled to 0.4 s, and the turn rate taken
from successive velocity headings.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from premonitor.io import read_flight
from premonitor.io.resample import resample
from premonitor.plotting.replay import turn_rate_from_track


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data")
    files = sorted((root / "alfa-merged" / "no_failure").glob("*.csv")) + \
        sorted((root / "alfa-sequence").glob("*raw-fix.csv"))
    rates, speeds = [], []
    for path in files:
        track = resample(read_flight(path), 0.4)
        _, rate = turn_rate_from_track(track)
        rates.append(rate[np.isfinite(rate)])
        speeds.append(track.speed[np.isfinite(track.speed)])
    rate, speed = np.abs(np.concatenate(rates)), np.concatenate(speeds)
    q = [50, 90, 95, 99, 99.9]
    print(f"{len(files)} flights, {rate.size} steps of 0.4 s")
    print("|turn rate| percentiles " + ", ".join(f"p{p}: {v:.3f}" for p, v in zip(q, np.percentile(rate, q))) + " rad/s")
    print("speed percentiles " + ", ".join(f"p{p}: {v:.1f}" for p, v in zip([0.1, 1, 50, 99, 99.9],
                                                                        np.percentile(speed, [0.1, 1, 50, 99, 99.9]))) + " m/s")


if __name__ == "__main__":
    main()

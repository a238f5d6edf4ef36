#!/usr/bin/env python
"""Regenerate the bundled demo flight ``src/premonitor/data/alfa_carbonz_2018-07-18-15-53-31.csv``.

Usage (from the repository root)::

    .venv/bin/python scripts/make_demo_track.py [ALFA_SEQUENCE_DIR]

ALFA_SEQUENCE_DIR defaults to ``../shared/data/alfa-sequence``.  The script reads
the GPS fix and GPS velocity files with :func:`premonitor.io.read_alfa_sequence`,
checks the data README's claim that every second fix is exactly 0.4 s apart
(true of the receiver's clock, not of the logged stamps: see the header it
writes), takes every second fix on the regular receiver clock with exact 0.4 s
steps, and writes the track with a provenance header, plus ``ATTRIBUTION.md``
next to it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from premonitor.io import Track, read_alfa_sequence, write_track  # noqa: E402

NAME = "alfa_carbonz_2018-07-18-15-53-31.csv"
H = 0.4

ATTRIBUTION = """\
# Bundled data: attribution

## `alfa_carbonz_2018-07-18-15-53-31.csv`

One flight of a Carbon-Z T-28 fixed-wing UAV (Pixhawk, ArduPilot, logged through
mavros), 2018-07-18, near Pittsburgh, sequence
`carbonZ_2018-07-18-15-53-31_1_engine_failure`: 132 s of autonomous flight with
8 turns; the engine fails 116.2 s into the sequence.

Source: the CMU AirLab ALFA dataset, Keipour, Mousaei, Scherer, "ALFA: A Dataset
for UAV Fault and Anomaly Detection", The International Journal of Robotics
Research, 2021. Processed CSVs as published in the castacks/alfa-dataset-tools
repository (commit 5600cf5b): the files
`...-mavros-global_position-raw-fix.csv` and `...-mavros-global_position-raw-gps_vel.csv`.
The tools are BSD-3 licensed; the dataset is published by CMU for research use.
If you use this flight, cite the ALFA paper.

Processing (by `scripts/make_demo_track.py` in this repository): GPS lat/lon
projected onto the WGS-84 local tangent plane at the first fix (ENU metres), GPS
velocity East/North as published, paired on the common header stamp; every
second fix, timed on the GPS receiver's regular 0.2 s clock (exact 0.4 s steps;
see the file's header for the check and the per-row noise figures).
"""


def main(argv: list[str]) -> int:
    src = Path(argv[1]) if len(argv) > 1 else ROOT.parent / "shared" / "data" / "alfa-sequence"
    out_dir = ROOT / "src" / "premonitor" / "data"
    stamped = read_alfa_sequence(src, timing="stamp")
    track = read_alfa_sequence(src, timing="regular")
    m = track.metadata
    if not m["timing"].startswith("regular"):
        raise SystemExit(f"GPS clock is not regular: {m['timing']}")
    ts = stamped.t
    d1 = np.diff(ts)
    d2 = ts[2::2] - ts[:-2:2]
    exact = float(np.mean(np.abs(d2 - H) < 1e-3))
    period = float(np.median(np.diff(track.t)))
    if not np.allclose(np.diff(track.t), period, rtol=0, atol=1e-9) or abs(2 * period - H) > 1e-4:
        raise SystemExit("fixes are not consecutive 0.2 s slots; every second fix would not be 0.4 s")
    take = np.arange(0, len(track), 2)
    t = np.round(H * np.arange(len(take)), 9)  # exact 0.4 s steps on the receiver's clock
    drift = float(np.max(np.abs(t - track.t[take])))

    def rms(tr, tt):
        gx, gy = np.gradient(tr.x, tt), np.gradient(tr.y, tt)
        return float(np.sqrt(np.mean((gx - tr.vx) ** 2 + (gy - tr.vy) ** 2)))

    demo = Track(t, track.x[take], track.y[take], track.vx[take], track.vy[take],
                 track.sigma_position[take], track.sigma_velocity[take], track.name, dict(m))
    fail = m.get("failure_time")
    header = f"""\
ALFA carbonZ_2018-07-18-15-53-31_1_engine_failure: Carbon-Z T-28 fixed-wing UAV, GPS track
Source: CMU AirLab ALFA dataset (Keipour, Mousaei, Scherer, "ALFA: A Dataset for UAV Fault and
  Anomaly Detection", IJRR 2021), processed CSVs from castacks/alfa-dataset-tools (commit 5600cf5b):
  {m['files'][0]}
  {m['files'][1]}
  Tools BSD-3; dataset published by CMU for research use; cite the ALFA paper. See ATTRIBUTION.md.
Frame: local ENU tangent plane (x east, y north, metres; WGS-84 exact ECEF->ENU) about the first
  fix lat {m['ref_lat']}, lon {m['ref_lon']}; velocity = GPS velocity East/North (m/s), paired
  with each fix on the common header stamp.
Rows: every second GPS fix, {len(demo)} rows, t = 0 ... {t[-1]:.1f} s in exact 0.4 s steps.
failure_time: {fail:.1f} s (engine failure: first row of ...-failure_status-engines.csv, {fail:.3f} s
  on this clock)
Timing, checked: the logged %time stamps are NOT 0.4 s apart for every second fix ({d2.min():.3f}-{d2.max():.3f} s,
  only {100 * exact:.0f}% within 1 ms; consecutive fixes {d1.min():.3f}-{d1.max():.3f} s). But the receiver samples on a
  regular clock: %time = a + b*seq fits with b = {period:.6f} s and residual (logging latency) std
  {m['timing'].split('std ')[1].split(',')[0]}, max {m['timing'].split('max ')[1]}; header.seq is consecutive (no fix dropped). On that
  clock the differenced positions match the GPS velocity to {rms(track, track.t):.2f} m/s RMS, against
  {rms(stamped, stamped.t):.2f} m/s using the raw stamps. So t here is the fix's slot on the receiver clock, rounded
  to exactly 0.4 s steps (within {drift * 1e3:.1f} ms of the fitted clock over the flight), t = 0 at
  the first fix's slot (Unix {m['t0_unix_ns']} ns).
Noise: sigma_position = sqrt of the fix's position_covariance diagonal (mavros fills it from the
  receiver's HDOP: {demo.sigma_position.min():.2f}-{demo.sigma_position.max():.2f} m); sigma_velocity = {m['sigma_velocity_assumed']} m/s assumed (GPS Doppler).
Regenerate: .venv/bin/python scripts/make_demo_track.py"""
    write_track(demo, out_dir / NAME, comment=header)
    (out_dir / "ATTRIBUTION.md").write_text(ATTRIBUTION, encoding="utf-8")
    print(f"wrote {out_dir / NAME}: {len(demo)} rows, t 0..{t[-1]:.1f} s, step {H} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

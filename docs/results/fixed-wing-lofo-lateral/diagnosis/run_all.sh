#!/usr/bin/env bash
# Diagnosis of the 2 s false-alarm floor (docs/results/fixed-wing-lofo-lateral/README.md, "Diagnosis"); not a result.
# Usage (from the repository root, venv active): docs/results/fixed-wing-lofo-lateral/diagnosis/run_all.sh TABLE_DIR
# TABLE_DIR/ph-A.npz: premonitor precompute --spec docs/results/fixed-wing-lofo-per-horizon/coverage-0.7/fold-A/spec.toml
# TABLE_DIR/lat-A.npz: premonitor precompute --spec docs/results/fixed-wing-lofo-lateral/coverage-0.7/fold-A/spec.toml
# TABLE_DIR/lat-A-v018.npz: the same spec with velocity_error = 0.18 (3 x the estimated 0.059 m/s)
set -euo pipefail
T=$1; G=$(dirname "$0"); export DIAG_OUT=${DIAG_OUT:-/tmp}
echo "== fold A, 2 s, paper placement; paper-ct's recall 0.891 (fold A), its FA 1.0 %"
for v in "base $T/ph-A.npz {}" "nok0 $T/ph-A.npz {\"noise_k\":0}" "fs2 $T/ph-A.npz {\"fsig\":[0.6,0.4]}" \
         "fs05 $T/ph-A.npz {\"fsig\":[0.15,0.1]}" "lat $T/lat-A.npz {}" "latnok0 $T/lat-A.npz {\"noise_k\":0}" \
         "latv018 $T/lat-A-v018.npz {\"sig\":[0.006,0.059]}"; do
  set -- $v
  python "$G/run2.py" "$1" A "$2" "$3"
  echo "-- variant $1: table $(basename "$2"), options $3"
  python "$G/ana.py" "$DIAG_OUT/diagA_$1.json" 0.891
done
echo "== posterior truncated (weights below tau dropped, renormalised; NOT sound), per-horizon table"
python "$G/ana2.py" "$DIAG_OUT/diagA_base.json"
echo "== depth of the top-weighted grid points' 2 s steady sets into the false-alarm rows' obstacles (grown 0.8 m)"
python "$G/depth.py" A "$T/ph-A.npz" "$DIAG_OUT/diagA_base.json"
echo "== lateral offsets of fold B's flights (fit fold A's spec) and the per-horizon fold-A sets' lateral extent"
python "$G/lat.py" A "$T/ph-A.npz"
echo "== noise: the estimator against the innovation residuals"
python "$G/innov.py"

#!/usr/bin/env bash
# Leave-one-flight-out on the two long IGC paraglider tracks (docs/results/fixed-wing-igc/README.md):
# each flight is scored with a fixed-wing spec calibrated on the other one, and with paper-ct (baselines cv, ct,
# disc: ct-conformal needs two flights to fit on).
# Usage: scripts/igc_lofo.sh OUT_DIR TABLE_DIR COVERAGE   (from the repository root)
set -euo pipefail
out=$1; tables=$2; c=$3
I=../shared/data/igc
mkdir -p "$out" "$tables"
for pair in "napret flight_with_middle_landing" "flight_with_middle_landing napret"; do
  set -- $pair; test=$1; train=$2
  dir="$out/coverage-$c/$test"; mkdir -p "$dir"
  premonitor calibrate --data $I/$train.igc --coverage "$c" --folds 1 --out "$dir/spec.toml" > "$dir/calibrate.txt"
  [ -f "$tables/igc-$c-$test.npz" ] || \
    premonitor precompute --spec "$dir/spec.toml" --out "$tables/igc-$c-$test.npz" --workers 2 > "$dir/precompute.txt" 2>&1
  premonitor evaluate --data $I/$test.igc --table "$tables/igc-$c-$test.npz" --placement unselected --methods cv,ct,disc \
    --no-figures --label "IGC $test, fixed-wing spec calibrated on $train at coverage $c" --out "$dir" > "$dir/evaluate.txt" 2>&1
  pdir="$out/paper-ct/$test"; mkdir -p "$pdir"
  premonitor evaluate --data $I/$test.igc --preset paper-ct --placement unselected --methods cv,ct,disc --no-figures \
    --label "IGC $test, paper-ct" --out "$pdir" > "$pdir/evaluate.txt" 2>&1
done

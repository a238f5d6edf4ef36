#!/usr/bin/env bash
# Leave-flights-out evaluation of calibrated fixed-wing tables on ALFA (docs/results/fixed-wing-lofo/README.md).
# The 10 ALFA flights (9 no-failure + alfa-sequence, sorted as `evaluate` lists them) are dealt into folds A
# (even positions) and B (odd); each fold is scored with a spec calibrated on the other fold only.
# Usage: scripts/fixed_wing_lofo.sh OUT_DIR TABLE_DIR COVERAGE...   (from the repository root)
# Environment: CALIBRATE_ARGS, extra `premonitor calibrate` options (e.g. "--mode-aware"); PAPER_CT=0 skips the
# paper-ct runs (docs/results/fixed-wing-lofo-mode-aware/README.md); SPEC_FORWARD, forward parameters set in every
# calibrated spec (every level, every per-horizon steady model) before it is built, e.g. SPEC_FORWARD="tight_sets=1"
# (docs/results/fixed-wing-lofo-tight); CALIBRATE_ARGS="--per-horizon-bands" (docs/results/fixed-wing-lofo-per-horizon).
set -euo pipefail
out=$1; tables=$2; shift 2
D=../shared/data/alfa-merged/no_failure
A="$D/carbonZ_2018-07-18-16-37-39_1_no_failure.csv $D/carbonZ_2018-09-11-14-16-55_no_failure.csv $D/carbonZ_2018-09-11-15-05-11_2_no_failure.csv $D/carbonZ_2018-10-05-14-37-22_1_no_failure.csv $D/carbonZ_2018-10-05-15-52-12_2_no_failure.csv"
B="$D/carbonZ_2018-07-30-16-39-00_3_no_failure.csv $D/carbonZ_2018-09-11-14-41-38_no_failure.csv $D/carbonZ_2018-10-05-14-34-20_1_no_failure.csv $D/carbonZ_2018-10-05-15-52-12_1_no_failure.csv ../shared/data/alfa-sequence"
mkdir -p "$out" "$tables"
for c in "$@"; do
  for fold in A B; do
    if [ $fold = A ]; then test=$A; train=$B; else test=$B; train=$A; fi
    dir="$out/coverage-$c/fold-$fold"; mkdir -p "$dir"
    premonitor calibrate --data $train --coverage "$c" --folds 5 ${CALIBRATE_ARGS:-} --out "$dir/spec.toml" > "$dir/calibrate.txt"
    if [ -n "${SPEC_FORWARD:-}" ]; then
      python scripts/set_spec_forward.py "$dir/spec.toml" "$SPEC_FORWARD"
    fi
    # a table already built from an equal spec by the same engine source is reused (its precompute.txt is
    # kept): the digest beside it is table.cache.table_digest (spec and engine, models and builder sources)
    digest=$(python -c "import sys; from premonitor.table.cache import table_digest; \
from premonitor.table.spec import TableSpec; print(table_digest(TableSpec.from_toml(sys.argv[1])))" "$dir/spec.toml")
    if [ -f "$tables/fw-$c-$fold.npz" ] && [ -f "$dir/precompute.txt" ] && \
       [ "$(cat "$tables/fw-$c-$fold.digest" 2>/dev/null)" = "$digest" ]; then
      :
    else
      premonitor precompute --spec "$dir/spec.toml" --out "$tables/fw-$c-$fold.npz" --workers 2 > "$dir/precompute.txt" 2>&1
      echo "$digest" > "$tables/fw-$c-$fold.digest"
    fi
    premonitor evaluate --data $test --table "$tables/fw-$c-$fold.npz" --placement unselected --baselines \
      --no-figures --label "ALFA fold $fold, fixed-wing spec calibrated on the other fold at coverage $c" \
      --out "$dir" > "$dir/evaluate.txt" 2>&1
  done
done
# the paper's table on the same folds, for comparison
[ "${PAPER_CT:-1}" = 0 ] && exit 0
for fold in A B; do
  if [ $fold = A ]; then test=$A; else test=$B; fi
  dir="$out/paper-ct/fold-$fold"; mkdir -p "$dir"
  premonitor evaluate --data $test --preset paper-ct --placement unselected --baselines --no-figures \
    --label "ALFA fold $fold, paper-ct" --out "$dir" > "$dir/evaluate.txt" 2>&1
done

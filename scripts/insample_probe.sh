#!/usr/bin/env bash
# In-sample probe of a calibration variant on one LOFO fold's TRAINING flights (issue 10; nothing scored is read).
# Calibrates on the fold's training flights exactly as scripts/fixed_wing_lofo.sh does (fold A's spec: fold B's
# flights), sets SPEC_FORWARD in every steady model (default tight_sets=2), builds the table, runs the unselected
# placement on the SAME training flights (scripts/insample_diagnosis.py run) and prints the curve cells (cells).
# Usage: scripts/insample_probe.sh FOLD OUT_DIR CALIBRATE_ARGS...   (from the repository root; FOLD is A or B)
# Writes OUT_DIR/{spec.toml,calibrate.txt,precompute.txt,table.npz,rows.npz,cells.md}.
set -euo pipefail
fold=$1; dir=$2; shift 2
D=../shared/data/alfa-merged/no_failure
A="$D/carbonZ_2018-07-18-16-37-39_1_no_failure.csv $D/carbonZ_2018-09-11-14-16-55_no_failure.csv $D/carbonZ_2018-09-11-15-05-11_2_no_failure.csv $D/carbonZ_2018-10-05-14-37-22_1_no_failure.csv $D/carbonZ_2018-10-05-15-52-12_2_no_failure.csv"
B="$D/carbonZ_2018-07-30-16-39-00_3_no_failure.csv $D/carbonZ_2018-09-11-14-41-38_no_failure.csv $D/carbonZ_2018-10-05-14-34-20_1_no_failure.csv $D/carbonZ_2018-10-05-15-52-12_1_no_failure.csv ../shared/data/alfa-sequence"
if [ "$fold" = A ]; then train=$B; elif [ "$fold" = B ]; then train=$A; else echo "FOLD must be A or B" >&2; exit 2; fi
mkdir -p "$dir"
premonitor calibrate --data $train --coverage 0.7 --folds 5 "$@" --out "$dir/spec.toml" > "$dir/calibrate.txt"
python scripts/set_spec_forward.py "$dir/spec.toml" "${SPEC_FORWARD:-tight_sets=2}"
premonitor precompute --spec "$dir/spec.toml" --out "$dir/table.npz" --workers 2 > "$dir/precompute.txt" 2>&1
python scripts/insample_diagnosis.py run --table "$dir/table.npz" --out "$dir/rows.npz" --data $train
python scripts/insample_diagnosis.py cells "$dir/rows.npz" | tee "$dir/cells.md"

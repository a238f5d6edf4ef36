#!/bin/bash
# bench_fixed_wing.py with main's code (MAIN, default /work/main) and this checkout's, alternating, two pairs per table.
# Usage (from the repository root): docs/results/fixed-wing-predict-cost/bench_pairs.sh TABLE.npz [...]
here=$PWD
for T in "$@"; do for i in 1 2; do for c in ${MAIN:-/work/main} $here; do
  echo "== $c $T pair $i load $(cut -d' ' -f1-3 /proc/loadavg) $(date -u +%H:%M:%S)"
  PYTHONPATH=$c/src .venv/bin/python benchmarks/bench_fixed_wing.py --table $T --repeat 3 2>&1 | grep -v "^table"
done; done; done

#!/bin/bash
# bench_fixed_wing.py with main's code (MAIN, default /work/main) and this checkout's, alternating, PAIRS pairs (default 2)
# per table. MAIN_CACHE (optional): NUMBA_CACHE_DIR for main's code, so that the two codes' compiled kernels do not
# share a cache (numba checks only a function's own file, not the kernels it calls).
# Usage (from the repository root): docs/results/fixed-wing-predict-cost/bench_pairs.sh TABLE.npz [...]
here=$PWD
for T in "$@"; do for i in $(seq 1 ${PAIRS:-2}); do for c in ${MAIN:-/work/main} $here; do
  echo "== $c $T pair $i load $(cut -d' ' -f1-3 /proc/loadavg) $(date -u +%H:%M:%S)"
  if [ "$c" != "$here" ] && [ -n "$MAIN_CACHE" ]; then cache=(env NUMBA_CACHE_DIR=$MAIN_CACHE); else cache=(); fi
  PYTHONPATH=$c/src "${cache[@]}" .venv/bin/python benchmarks/bench_fixed_wing.py --table $T --repeat 3 2>&1 | grep -v "^table"
done; done; done

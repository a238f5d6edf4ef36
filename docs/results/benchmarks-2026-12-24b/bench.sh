#!/bin/bash
# main 5f604f4 (/tmp/rc2/old) against the merged main of this session (/tmp/rc2/new), alternating, one core each.
# Tables in /tmp/rc2/tables (built as docs/results/fixed-wing-predict-cost/README.md, docs/results/fixed-wing-lofo-lateral/
# and docs/results/fixed-wing-lofo-lateral-graded/ say; fold A of each).
PY=/work/main/.venv/bin/python
run() { # code label cmd...
  c=$1; shift
  echo "== $c $(date -u +%H:%M:%S) load $(cut -d' ' -f1-3 /proc/loadavg): ${*#$PY }"
  PYTHONPATH=/tmp/rc2/$c/src NUMBA_CACHE_DIR=/tmp/rc2/nc-$c "$@" 2>&1 | grep -v "^built\|^table:\|^memory\|^layout"
}
T=/tmp/rc2/tables
for i in 1 2; do for c in old new; do run $c $PY /tmp/rc2/$c/benchmarks/bench_fleet.py --layouts dense --vehicles 10000 --single-subset 20; done; done
for c in old new; do for t in one-level-A graded-A; do run $c $PY /tmp/rc2/$c/benchmarks/bench_fixed_wing.py --table $T/$t.npz --repeat 3; done; done
for t in lateral-A lateral-graded-A; do run new $PY /tmp/rc2/new/benchmarks/bench_fixed_wing.py --table $T/$t.npz --repeat 3; done
for i in 1 2; do for c in old new; do run $c $PY /tmp/rc2/$c/benchmarks/bench_replay.py --repeat 5; done; done
echo END

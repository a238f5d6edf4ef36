#!/bin/bash
# merged main (/tmp/rc/new) vs 76ffda1 (/tmp/rc/old), alternating
cd /work/main
PY=/work/main/.venv/bin/python
run() { # code label cmd...
  c=$1; shift
  if [ $c = old ]; then PP=/tmp/rc/old/src NC=/tmp/rc/nc-b-old; else PP=/tmp/rc/new/src NC=/tmp/rc/nc-b-new; fi
  echo "== $c $(date -u +%H:%M:%S) load $(cut -d' ' -f1-3 /proc/loadavg): $*"
  PYTHONPATH=$PP NUMBA_CACHE_DIR=$NC "$@" 2>&1 | grep -v "^built\|^table:\|^memory\|^layout" 
}
for i in 1 2; do for c in old new; do run $c $PY /tmp/rc/$c/benchmarks/bench_fleet.py --layouts dense --vehicles 10000 --single-subset 20; done; done
for i in 1 2; do for c in old new; do for T in /tmp/issue-10f/fw-0.7-A.npz /tmp/issue-10f/graded-A.npz; do run $c $PY /tmp/rc/$c/benchmarks/bench_fixed_wing.py --table $T --repeat 3; done; done; done
for i in 1 2; do for c in old new; do run $c $PY /tmp/rc/$c/benchmarks/bench_replay.py --repeat 5; done; done
echo END

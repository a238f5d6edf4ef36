#!/bin/bash
# main f1d56dc (/tmp/rc3/old) against the merged trial of this session (/tmp/rc3/new), alternating, one core each.
PY=/work/main/.venv/bin/python
run() { # code label cmd...
  c=$1; shift
  echo "== $c $(date -u +%H:%M:%S) load $(cut -d' ' -f1-3 /proc/loadavg): ${*#$PY }"
  PYTHONPATH=/tmp/rc3/$c/src NUMBA_CACHE_DIR=/tmp/rc3/nc-$c "$@" 2>&1 | grep -v "^built\|^table:\|^memory\|^layout"
}
for i in 1 2; do for c in old new; do run $c $PY /tmp/rc3/$c/benchmarks/bench_fleet.py --layouts dense --vehicles 10000 --single-subset 20; done; done
for i in 1 2; do for c in old new; do run $c $PY /tmp/rc3/$c/benchmarks/bench_replay.py --repeat 5; done; done
echo END

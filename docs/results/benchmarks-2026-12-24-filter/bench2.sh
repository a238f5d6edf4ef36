#!/bin/bash
cd /work/wt-1
T=/tmp/issue-12-filter
for i in 1 2 3; do
  for tag in old new; do
    if [ $tag = old ]; then src=$T/old/src; nc=$T/nc-old; else src=$PWD/src; nc=$T/nc-new; fi
    echo "== pair $i $tag load $(cat /proc/loadavg)"
    PYTHONPATH=$src NUMBA_CACHE_DIR=$nc .venv/bin/python $T/old/benchmarks/bench_fleet.py --layouts dense --vehicles 10000 --single-subset 20 2>&1 | grep -v "^memory\|^table\|^layout"
    PYTHONPATH=$src NUMBA_CACHE_DIR=$nc .venv/bin/python $T/old/benchmarks/bench_replay.py --repeat 5 2>&1 | tail -4
  done
done

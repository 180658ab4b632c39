#!/bin/bash
# A/B: base (/tmp/logbase) vs new (/work/wt/logcost), alternating, bench/bench_logcost.py
export MUJOCO_GL=egl
out=$1; shift
for i in 1 2 3; do
  for tree in base new; do
    if [ $tree = base ]; then dir=/tmp/logbase; cache=/tmp/usvcache-logbase; else dir=/work/wt/logcost; cache=/tmp/usvcache-logcost; fi
    echo "=== $tree round $i $(date -u +%H:%M:%S)" >> $out
    (cd $dir && USV_MJ_CACHE=$cache PYTHONPATH=$dir /work/main/.venv/bin/python bench/bench_logcost.py "$@" >> $out 2>&1)
  done
done

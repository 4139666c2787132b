#!/bin/bash
# On the tuning seeds: the default reading (rbrs_best) with the reachability hinge throughout (`throughout`)
# against the same run with the hinge off from 300k frames on (`off300`, reach_until_frames=300000), paired: one
# run to 300k, copied, then both continued to 500k (the key does not act before 300k, so `off300` is the run
# `hrlfd train maze <reading> reach_until_frames=300000 seed=S` gives). Usage: [OUT=dir] benchmarks/screen_until.sh CORE SEED... (one core per call)
cd "$(dirname "$0")/.."
core=$1; shift
R=${OUT:-runs/until}; mkdir -p $R
export WANDB_MODE=offline WANDB_SILENT=true OMP_NUM_THREADS=1
READING="algo=rbrs demo=maze_q4 reach_form=actor reach_demo=ahead reach_window=200 m=3 reach_distance=bfs"
H="${HRLFD:-hrlfd} train"
done500() { [ -f $1/metrics.csv ] && grep -q "^500000," $1/metrics.csv; }
for s in "$@"; do
  on=$R/throughout-s$s; off=$R/off300-s$s
  if [ ! -f $off/config.yaml ]; then
    if [ -f $on/config.yaml ]; then taskset -c $core $H --resume $on frames=300000 >> $R/throughout-s$s.out 2>&1
    else taskset -c $core $H maze $READING seed=$s frames=300000 logger=csv progress=false run_dir=$on > $R/throughout-s$s.out 2>&1; fi
    grep -q "^300000," $on/metrics.csv || { echo "$(date -Is) throughout s$s did not reach 300k" >> $R/queue.log; continue; }
    rm -rf $off.tmp && cp -r $on $off.tmp && sed -i 's/^reach_until_frames: 0$/reach_until_frames: 300000/' $off.tmp/config.yaml
    grep -q "^reach_until_frames: 300000$" $off.tmp/config.yaml && mv $off.tmp $off
    echo "$(date -Is) s$s at 300k, copied" >> $R/queue.log
  fi
  done500 $on || taskset -c $core $H --resume $on frames=500000 >> $R/throughout-s$s.out 2>&1
  echo "$(date -Is) done throughout s$s" >> $R/queue.log
  done500 $off || taskset -c $core $H --resume $off frames=500000 >> $R/off300-s$s.out 2>&1
  echo "$(date -Is) done off300 s$s" >> $R/queue.log
done

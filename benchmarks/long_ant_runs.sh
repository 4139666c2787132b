#!/usr/bin/env bash
# The long Ant runs (1M frames each), one after another on one core, each started or resumed where it stopped.
# They run from a git worktree pinned at one commit, with its own virtual environment, so that later changes to
# the checkpoint format cannot break their checkpoints:
#
#   git worktree add --detach ../longruns <commit>
#   (cd ../longruns && python3 -m venv .venv && .venv/bin/pip install -e .)
#   nohup bash benchmarks/long_ant_runs.sh ../longruns >> ../longruns/long_ant_runs.log 2>&1 &
#
# Run it again in every session on the same machine: finished runs are skipped, unfinished ones resume from their
# last checkpoint. A run whose rows are published (docs/results/ant/<name>-1M.csv in the worktree) is skipped too,
# so a new machine restarts only the runs that never finished. CORE picks the CPU core (default 1); RUNS_DIR the folder of the run directories, relative to the
# worktree (default runs/). Where a work tree is re-laid from its tracked and non-ignored files only, name a folder
# that .gitignore does not match (e.g. RUNS_DIR=ant_runs), or the checkpoints do not carry over. A re-laying that
# also drops large files keeps metrics.csv but not the checkpoint: the resume then stops with one line saying the
# checkpoint is incomplete; keep the rows (docs/results/ant/<name>-<commit>-partial.csv), move the directory aside
# and run this script again to start that run from frame 0.
set -uo pipefail
wt=$(cd "${1:?usage: long_ant_runs.sh WORKTREE}" && pwd)
core=${CORE:-1}
runs_dir=${RUNS_DIR:-runs}
cd "$wt"
export WANDB_MODE=offline WANDB_SILENT=true OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
hrlfd=(taskset -c "$core" "$wt/.venv/bin/hrlfd")
echo "$(date -Is) long runs from $(git -C "$wt" rev-parse HEAD) on core $core"
[ -f gather_q4.pt ] || "${hrlfd[@]}" demo make ant_gather quality=4 seed=0 out=gather_q4.pt
# name | recipe and overrides
runs=(
  "ant_gather-rbrs-q4-s0|ant_gather algo=rbrs demo=gather_q4.pt seed=0 frames=1000000"
  "ant_maze-hrac-s0|ant_maze algo=hrac demo=null seed=0 frames=1000000"
  "ant_gather-hrac-s0|ant_gather algo=hrac demo=null seed=0 frames=1000000"
)
for entry in "${runs[@]}"; do
  name=${entry%%|*}
  args=${entry#*|}
  dir=$runs_dir/$name
  if [ -f "docs/results/ant/$name-1M.csv" ]; then
    echo "$(date -Is) skip $name: published as docs/results/ant/$name-1M.csv"
    continue
  fi
  if [ -f "$dir/config.yaml" ]; then
    echo "$(date -Is) resume $dir"
    "${hrlfd[@]}" train --resume "$dir"
  else
    echo "$(date -Is) start $dir: $args"
    # shellcheck disable=SC2086
    "${hrlfd[@]}" train $args run_dir="$dir"
  fi
  rc=$?
  if [ "$rc" -ne 0 ]; then
    echo "$(date -Is) $dir stopped with exit code $rc"
    exit "$rc"
  fi
done
echo "$(date -Is) all long runs done"

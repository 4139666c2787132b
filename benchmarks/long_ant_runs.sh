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
# also drops large files keeps metrics.csv but not the checkpoint: a run directory whose checkpoint lost its
# state.pt is moved aside to <name>.lost-<time> (its metrics.csv kept there, to publish as
# docs/results/ant/<name>-<commit>-partial.csv) and the run starts again from frame 0; any other incomplete
# checkpoint stops the resume with one line naming the missing file.
set -uo pipefail
wt=$(cd "${1:?usage: long_ant_runs.sh WORKTREE}" && pwd)
core=${CORE:-1}
runs_dir=${RUNS_DIR:-runs}
cd "$wt"
export WANDB_MODE=offline WANDB_SILENT=true OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
hrlfd=(taskset -c "$core" "$wt/.venv/bin/hrlfd")
echo "$(date -Is) long runs from $(git -C "$wt" rev-parse HEAD) on core $core"
[ -f gather_q4.pt ] || "${hrlfd[@]}" demo make ant_gather quality=4 seed=0 out=gather_q4.pt
# a checkpoint directory (or its .old copy) is there but neither holds state.pt: what a copy without large files leaves
checkpoint_lost() {
  { [ -d "$1/checkpoint" ] || [ -d "$1/checkpoint.old" ]; } &&
    [ ! -f "$1/checkpoint/state.pt" ] && [ ! -f "$1/checkpoint.old/state.pt" ]
}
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
  if [ -f "$dir/config.yaml" ] && checkpoint_lost "$dir"; then
    kept="$dir.lost-$(date +%Y%m%d-%H%M%S)"
    mv "$dir" "$kept"
    echo "$(date -Is) $dir: its checkpoint has no state.pt (lost); rows kept in $kept/metrics.csv; starting again"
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

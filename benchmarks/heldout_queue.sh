#!/usr/bin/env bash
# The held-out Maze comparison as a queue on one core: each (configuration, seed) of
# benchmarks/configs/maze_heldout.yaml is one `maze_compare.py` trial of 500k frames, seed by seed, so that every
# method has as many seeds as the others whenever the queue stops. Run it from a git worktree pinned at one commit,
# with its own virtual environment (as benchmarks/long_ant_runs.sh says), and again in every session:
#
#   nohup bash benchmarks/heldout_queue.sh ../longruns heldout_runs >> ../longruns/heldout_queue.log 2>&1 &
#
# A finished trial is not rerun and an unfinished one resumes from its checkpoint (maze_compare's --out is shared;
# a trial that errs or does not finish is tried three times before the queue stops);
# a trial whose rows are published (PUBLISHED/<config>-s<seed>.csv in the worktree; PUBLISHED defaults to
# docs/results/maze_heldout) is skipped, so a new machine runs only what was never finished. CORE picks the core
# (default 0); SEEDS and CONFIGS the order (defaults below); FRAMES each trial's budget (default 500000); OUT (the
# second argument) is relative to the worktree. The trials' run directories sit in OUT/runs/, which .gitignore's
# runs/ matches, and their checkpoints hold large files: a work tree re-laid from its non-ignored small files keeps
# none of them, so an unfinished trial starts again from frame 0 there and only published rows count as done.
set -uo pipefail
wt=$(cd "${1:?usage: heldout_queue.sh WORKTREE OUT}" && pwd)
out=${2:?usage: heldout_queue.sh WORKTREE OUT}
core=${CORE:-0}
frames=${FRAMES:-500000}
published=${PUBLISHED:-docs/results/maze_heldout}
seeds=${SEEDS:-"5 6 7 8 9 10 11 12 13 14"}
configs=${CONFIGS:-"lfd_hrl forger uof a2 hrl_rs hrl0 rbrs_best_q3 rbrs_best_q5 rbrs_prev"}
cd "$wt"
export WANDB_MODE=offline WANDB_SILENT=true OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
echo "$(date -Is) held-out queue from $(git rev-parse HEAD) on core $core, $frames frames a trial"
for seed in $seeds; do
  for config in $configs; do
    if [ -f "$published/$config-s$seed.csv" ]; then
      continue
    fi
    for try in 1 2 3; do  # an unfinished trial (its Ray node lost, say) resumes from its checkpoint
      echo "$(date -Is) $config seed $seed (try $try)"
      taskset -c "$core" "$wt/.venv/bin/python" benchmarks/maze_compare.py \
        --configs benchmarks/configs/maze_heldout.yaml --only "$config" --seeds "$seed" \
        --frames "$frames" --jobs 1 --out "$out" > /dev/null
      rc=$?
      [ "$rc" -eq 0 ] && break
      echo "$(date -Is) $config seed $seed stopped with exit code $rc"
    done
    [ "$rc" -eq 0 ] || exit "$rc"
  done
done
echo "$(date -Is) held-out queue done"

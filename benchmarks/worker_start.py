"""Time from building a recipe's ``MultiSyncCollector`` to its first batch, with its workers spawned or forked
from the fork server (``hrlfd.run.workers``), in alternating rounds, each in a fresh process.

Each round builds the recipe's agent and env factory (``hrlfd.recipes.hrl_discrete`` or ``hrl_continuous``),
then times ``make_collector(..., num_workers=N)`` and ``next(iter(collector))``: the workers' start-up (imports
under spawn; the fork server's one import and N forks under forkserver) plus one batch of ``rollout_len`` steps.
A second collector in the same process (``--second``) shows what a fork server that is already up costs. Prints
each round and the medians. It asserts nothing. Figures: ``docs/results/micro_benchmarks.md``.

    python benchmarks/worker_start.py --recipe maze --workers 2 --rounds 3
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

CHILD = r"""
import functools, json, multiprocessing as mp, sys, time
import torch
import hrlfd.run.workers as workers
from hrlfd.registry import build_config, recipe_module
from hrlfd.training import close_collector, make_collector

def main(recipe, start, n, second):
    torch.set_num_threads(1)
    if start == "spawn":
        workers.start_workers_from_forkserver = lambda: mp.get_start_method()
    cfg = build_config(recipe, [f"num_workers={n}", "rollout_len=10", "demo=null", "algo=hrac"])
    r = recipe_module(recipe)
    agent = r.make_agent(cfg, torch.device("cpu"))
    env_fn = functools.partial(r.make_env, cfg, cfg.num_envs, cfg.seed)
    per_worker = getattr(cfg, "frames_per_batch", cfg.num_envs * cfg.rollout_len)  # the Maze has its own
    times = []
    for _ in range(2 if second else 1):
        t = time.perf_counter()
        c = make_collector(env_fn, agent.policy, frames_per_batch=per_worker, total_frames=10**6,
                           num_workers=n, seed=0)
        next(iter(c))
        times.append(time.perf_counter() - t)
        close_collector(c)
    print(json.dumps({"start": mp.get_start_method(), "seconds": times}))

if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1")
"""


def one(recipe: str, start: str, workers: int, second: bool) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, recipe, start, str(workers), str(int(second))],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--recipe", default="maze")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--second", action="store_true", help="also time a second collector in the same process")
    a = p.parse_args()
    got: dict[str, list[list[float]]] = {"spawn": [], "forkserver": []}
    for r in range(a.rounds):
        order = ("spawn", "forkserver") if r % 2 == 0 else ("forkserver", "spawn")
        for start in order:
            res = one(a.recipe, start, a.workers, a.second)
            assert res["start"] == start, res
            got[start].append(res["seconds"])
            print(f"round {r} {start:<10} " + "  ".join(f"{s:6.2f} s" for s in res["seconds"]))
    for start, rounds in got.items():
        cols = list(zip(*rounds))
        print(f"{start:<10} median " + "  ".join(f"{statistics.median(c):6.2f} s" for c in cols))


if __name__ == "__main__":
    main()

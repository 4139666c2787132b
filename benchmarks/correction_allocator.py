"""HIRO's off-policy correction of one manager batch under glibc's default allocator thresholds and under
:func:`hrlfd.run.allocator.keep_freed_memory` (what ``hrlfd train`` applies): time and minor page faults per call.

Ant Maze's controller (actor 300-300), 128 segments × 12 candidates × k = 10 = 15,360 rows per call, float32, one
thread. The two settings run in separate interpreters (a threshold cannot be unset), alternately, ``--reps`` times
each; each figure is the median. Figures: ``docs/results/micro_benchmarks.md``.

    python benchmarks/correction_allocator.py [--iters 10] [--reps 5]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time


def measure(iters: int, keep: bool) -> dict[str, float]:
    import torch

    from hrlfd.modules.correction import off_policy_subgoal_correction
    from hrlfd.registry import build_config, recipe_module
    from hrlfd.run.allocator import keep_freed_memory

    applied = keep_freed_memory() if keep else False
    torch.set_num_threads(1)
    torch.manual_seed(0)
    cfg = build_config("ant_maze", ["algo=hrac"])
    agent = recipe_module("ant_maze").make_agent(cfg, torch.device("cpu"))
    n, k, task = cfg.man_batch, cfg.k, cfg.task
    g = torch.randn(n, task.goal_dim) * 3
    obs = torch.randn(n, k + 1, task.obs_dim)
    act = torch.randn(n, k, task.action_dim) * 10
    length = torch.full((n,), k)

    def call():
        off_policy_subgoal_correction(
            agent.ctrl_actor,
            g,
            obs,
            act,
            length,
            obs[:, -1],
            n_samples=cfg.man_candidates,
            scale=cfg.subgoal_scale,
            goal_dim=task.goal_dim,
        )

    for _ in range(3):
        call()
    f0, t0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt, time.perf_counter()
    for _ in range(iters):
        call()
    t1, f1 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    return {"ms": (t1 - t0) / iters * 1e3, "faults": (f1 - f0) / iters, "applied": applied}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iters", type=int, default=10)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--child", choices=["default", "keep"], help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        print(json.dumps(measure(args.iters, args.child == "keep")))
        return
    out: dict[str, list[dict]] = {"default": [], "keep": []}
    for _ in range(args.reps):
        for mode in out:
            res = subprocess.run(
                [sys.executable, __file__, "--child", mode, "--iters", str(args.iters)],
                capture_output=True,
                text=True,
                check=True,
            )
            out[mode].append(json.loads(res.stdout.strip().splitlines()[-1]))
    print(f"ant_maze correction, 15,360 controller rows per call, median of {args.reps} × {args.iters} calls")
    for mode, rows in out.items():
        ms = statistics.median(r["ms"] for r in rows)
        faults = statistics.median(r["faults"] for r in rows)
        label = (
            "glibc defaults" if mode == "default" else f"keep_freed_memory (applied: {rows[0]['applied']})"
        )
        print(f"{label:40s} {ms:8.2f} ms/call  {faults:8.0f} minor page faults/call")
    ratio = statistics.median(r["ms"] for r in out["default"]) / statistics.median(
        r["ms"] for r in out["keep"]
    )
    print(f"speed-up {ratio:.2f}x")


if __name__ == "__main__":
    main()

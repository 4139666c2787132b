"""HIRO's off-policy correction of one manager batch: the controller's candidate forward in float32 and bfloat16.

On a continuous recipe's controller (Ant Maze's by default: actor 300-300, ``man_batch`` 128 segments of k = 10
steps, 2 + ``man_candidates`` = 12 candidates, so one forward on 128·12·10 rows) it times
:func:`hrlfd.modules.correction.off_policy_subgoal_correction` with ``precision`` float32 and bfloat16 (the
``correction_precision`` knob), and counts how often both pick the same candidate. The inputs are random segments
and the controller is untrained, so the agreement says how often bfloat16 flips a ranking on such inputs, not on a
run's. Each time is the median over ``--reps`` interleaved runs of ``--iters`` calls after a warm-up. It prints the
figures and asserts nothing. Figures: ``docs/results/micro_benchmarks.md``.

    python benchmarks/correction_precision_speed.py [--recipe ant_maze] [--iters 10] [--reps 5] [--threads 1]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from hrlfd.modules.correction import off_policy_subgoal_correction
from hrlfd.registry import build_config, recipe_module


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--recipe", default="ant_maze", help="a continuous recipe (ant_maze, door_open, ...)")
    p.add_argument("--iters", type=int, default=10)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cfg = build_config(args.recipe, ["algo=hrac", "logger=none", "device=cpu"])
    task = cfg.task
    agent = recipe_module(args.recipe).make_agent(cfg, torch.device("cpu"))
    b, k, scale = cfg.man_batch, cfg.k, agent.subgoal_scale
    obs_seq = torch.randn(b, k + 1, task.obs_dim)
    action_seq = (torch.rand(b, k, task.action_dim) * 2 - 1) * task.action_limit
    subgoal = (torch.rand(b, task.goal_dim) * 2 - 1) * scale
    length = torch.full((b,), k)

    def correct(precision: torch.dtype) -> torch.Tensor:
        generator = torch.Generator().manual_seed(0)  # the same candidates for both precisions
        _, best = off_policy_subgoal_correction(
            agent.ctrl_actor,
            subgoal,
            obs_seq,
            action_seq,
            length,
            obs_seq[:, -1],
            n_samples=cfg.man_candidates,
            scale=scale,
            goal_dim=task.goal_dim,
            generator=generator,
            precision=precision,
        )
        return best

    def timed(precision: torch.dtype) -> float:
        correct(precision)
        t = time.perf_counter()
        for _ in range(args.iters):
            correct(precision)
        return (time.perf_counter() - t) / args.iters

    dtypes = {"float32": torch.float32, "bfloat16": torch.bfloat16}
    times: dict[str, list[float]] = {name: [] for name in dtypes}
    for _ in range(args.reps):  # interleaved, so a busy machine slows both alike
        for name, dtype in dtypes.items():
            times[name].append(timed(dtype))
    ms = {name: statistics.median(t) * 1e3 for name, t in times.items()}
    same = (correct(torch.float32) == correct(torch.bfloat16)).float().mean().item()
    rows = b * (2 + cfg.man_candidates) * k
    print(
        f"{args.recipe}: {b} segments × {2 + cfg.man_candidates} candidates × k = {k} ({rows:,} controller rows), "
        f"hidden {cfg.hidden}, {args.threads} thread(s), median of {args.reps}×{args.iters}"
    )
    print(f"float32:  {ms['float32']:.2f} ms/batch")
    print(f"bfloat16: {ms['bfloat16']:.2f} ms/batch")
    print(f"bfloat16 ÷ float32 time: {ms['bfloat16'] / ms['float32']:.2f}")
    print(f"same candidate chosen: {same:.1%} of {b} segments (random segments, untrained controller)")


if __name__ == "__main__":
    main()

"""One Adam step on the Maze recipe's parameter groups: the fused kernel against PyTorch's default and ``foreach``.

For each optimizer the Maze recipe builds (``man_actor``, ``man_critic``, ``controller``, ``adjacency``; networks
300 wide by default) the same parameters, with random gradients, are stepped by ``torch.optim.Adam`` three ways:
``fused=True`` (what :func:`hrlfd.training.adam` builds), ``foreach=True`` (multi-tensor) and PyTorch's default
(on CPU tensors: one tensor at a time), same learning rate and weight decay. Each figure is the median over
``--reps`` interleaved runs of ``--iters`` steps after a warm-up, on ``--threads`` threads. It prints a table and
asserts nothing. Figures: ``docs/results/micro_benchmarks.md``.

    python benchmarks/adam_step_speed.py [--iters 1000] [--reps 5] [--threads 1] [key=value ...]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from hrlfd.agents.discrete import make_losses, make_optimizers
from hrlfd.registry import build_config, recipe_module

VARIANTS = {"fused": {"fused": True}, "foreach": {"foreach": True}, "default": {}}


def step_time(opt: torch.optim.Optimizer, iters: int) -> float:
    """Seconds per ``opt.step()`` (the gradients stay as they are)."""
    opt.step()
    t = time.perf_counter()
    for _ in range(iters):
        opt.step()
    return (time.perf_counter() - t) / iters


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iters", type=int, default=1000)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("overrides", nargs="*", help="key=value overrides of the Maze config (e.g. hidden=64)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cfg = build_config("maze", ["algo=hrac", "logger=none", "device=cpu", *args.overrides])
    cpu = torch.device("cpu")
    losses = make_losses(cfg, recipe_module("maze").make_agent(cfg, cpu), None, cpu)
    print(f"hidden {cfg.hidden}, {args.threads} thread(s), median of {args.reps}×{args.iters} steps, ms/step")
    print(f"| optimizer | parameters | {' | '.join(VARIANTS)} | default ÷ fused |")
    print(f"|---|---|{'---|' * len(VARIANTS)}---|")
    for name, built in make_optimizers(cfg, losses).items():
        group = built.param_groups[0]
        params = [q for g in built.param_groups for q in g["params"]]
        for q in params:
            q.grad = torch.randn_like(q)
        opts = {
            v: torch.optim.Adam(params, lr=group["lr"], weight_decay=group["weight_decay"], **kw)
            for v, kw in VARIANTS.items()
        }
        times: dict[str, list[float]] = {v: [] for v in VARIANTS}
        for _ in range(args.reps):  # interleaved, so a busy machine slows all alike
            for v, opt in opts.items():
                times[v].append(step_time(opt, args.iters))
        ms = {v: statistics.median(t) * 1e3 for v, t in times.items()}
        cells = " | ".join(f"{ms[v]:.3f}" for v in VARIANTS)
        n = sum(q.numel() for q in params)
        print(f"| {name} | {n:,} | {cells} | {ms['default'] / ms['fused']:.2f} |")


if __name__ == "__main__":
    main()

"""Ant Maze's two updates on two installs, in alternating rounds: the ``rbrs`` controller's TD3 update and the
manager's TD3 update with HIRO's off-policy correction, in ms per update.

Every ``--run NAME=PYTHON`` is an interpreter with hrlfd installed; a baseline is an older commit's git worktree
with its own virtual environment. In a child process of each, the script sets up the ``ant_maze`` recipe
(``HRLContinuousRecipe.setup``: the agent, losses, optimizers and replay buffers with the transforms a run has),
applies the allocator settings ``hrlfd train`` applies where the install has them, fills both buffers with
``--frames`` frames that the untrained policy collects in the recipe's env, then times ``--iters`` controller steps (``hrlfd.training.controller_td3_step``) and manager
steps (``manager_update``, correction included: it is the manager buffer's sample-time transform). Each figure is
the median over ``--rounds`` rounds, and the order of the installs alternates every round (A B, B A, …) so that a
change in the machine's load falls on both alike. One torch thread. ``NAME=PYTHON,compile`` runs that install
with both levels' ``value_loss`` and ``actor_loss`` under ``torch.compile`` (inductor; compiled in the warm-up
steps, whose time the round also prints). Prints each round, the medians and every install's time ÷ the first
one's; writes ``--json``. It asserts nothing. Figures: ``docs/results/micro_benchmarks.md``.

    python benchmarks/continuous_update_speed.py --run new=.venv/bin/python --run old=../old/.venv/bin/python
    python benchmarks/continuous_update_speed.py --run eager=.venv/bin/python --run compiled=.venv/bin/python,compile
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def measure(
    demo: str, frames: int, iters: int, seed: int, algo: str = "rbrs", compile_losses: bool = False
) -> dict[str, float]:
    import torch

    import hrlfd.agents.continuous as family
    from hrlfd.data.buffers import flat_batches, high_level_transitions, low_level_transitions
    from hrlfd.recipes.hrl_continuous import HRLContinuousRecipe, load_task_demo, make_env
    from hrlfd.registry import build_config
    from hrlfd.training import controller_td3_step

    try:
        from hrlfd.run.allocator import keep_freed_memory
    except ImportError:  # an install from before the allocator settings
        applied = False
    else:
        applied = keep_freed_memory()
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    cfg = build_config(
        "ant_maze", [f"algo={algo}", f"demo={demo}", f"seed={seed}", "logger=none", "device=cpu"]
    )
    recipe = HRLContinuousRecipe(
        cfg, Path(tempfile.mkdtemp()), torch.device("cpu"), load_task_demo(cfg, cfg.demo)
    )
    recipe.setup()  # the run's agent, losses, optimizers and buffers, with their transforms, as `hrlfd train` has
    agent, losses, opts, rbs = recipe.agent, recipe.losses, recipe.opts, recipe.rbs
    env = make_env(cfg, cfg.num_envs, seed)
    collected = 0
    with torch.no_grad():
        while collected < frames:  # each rollout starts from a reset; k-step segments fit in it
            flat = flat_batches(env.rollout(cfg.rollout_len, agent.policy, break_when_any_done=False))
            rbs["ll_buffer"].extend(low_level_transitions(flat))
            hl = high_level_transitions(flat, reward_scale=cfg.man_rew_scale, goal_key=cfg.task.goal_key)
            if hl.numel():
                rbs["hl_buffer"].extend(hl)
            collected += flat.numel()
    env.close()
    if compile_losses:
        for loss in (losses.controller, losses.manager):
            loss.value_loss = torch.compile(loss.value_loss)
            loss.actor_loss = torch.compile(loss.actor_loss)
    warmup = []

    def time_steps(step) -> float:
        t0 = time.perf_counter()
        for _ in range(3):
            step()
        warmup.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for _ in range(iters):
            step()
        return (time.perf_counter() - t0) / iters * 1e3

    def controller():
        controller_td3_step(losses, opts, rbs["ll_buffer"].sample(), cfg.ctrl_tau, "benchmark")

    def manager():
        family.manager_update(losses, opts, rbs["hl_buffer"].sample(), cfg, "benchmark")

    return {
        "controller_ms": time_steps(controller),
        "manager_ms": time_steps(manager),
        "allocator_applied": applied,
        "warmup_s": round(sum(warmup), 2),
        "ll_rows": len(rbs["ll_buffer"]),
        "hl_rows": len(rbs["hl_buffer"]),
    }


def child(
    python: str, compile_losses: bool, demo: str, frames: int, iters: int, seed: int, algo: str
) -> dict[str, float]:
    code = f"import json, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
    code += "from continuous_update_speed import measure; "
    code += f"print(json.dumps(measure({demo!r}, {frames}, {iters}, {seed}, {algo!r}, {compile_losses})))"
    out = subprocess.run([python, "-c", code], check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="append", required=True, help="NAME=PYTHON (first: the reference)")
    ap.add_argument("--frames", type=int, default=6000)
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--algo", default="rbrs", help="the variant (rbrs: both of the paper's terms on)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    runs = {}  # NAME → (python, compile the losses)
    for spec in args.run:
        name, _, value = spec.partition("=")
        python, _, option = value.partition(",")
        runs[name] = (python, option == "compile")
    names = list(runs)
    got: dict[str, list[dict]] = {n: [] for n in names}
    demo = tempfile.mkdtemp() + "/ant_maze_q3.pt"  # one demo for every install, made by the first
    make = [runs[names[0]][0], "-m", "hrlfd.cli", "demo", "make", "ant_maze", "quality=3", f"out={demo}"]
    subprocess.run(make, check=True, capture_output=True)
    for i in range(args.rounds):
        for name in names if i % 2 == 0 else names[::-1]:
            res = child(*runs[name], demo, args.frames, args.iters, args.seed, args.algo)
            got[name].append(res)
            print(
                f"round {i} {name:>8}: controller {res['controller_ms']:7.2f} ms   manager {res['manager_ms']:7.2f} ms"
                f"   (allocator settings applied: {res['allocator_applied']}; warm-up {res['warmup_s']} s)",
                flush=True,
            )
    summary = {}
    for name in names:
        summary[name] = {
            k: statistics.median(r[k] for r in got[name]) for k in ("controller_ms", "manager_ms")
        }
    ref = summary[names[0]]
    print(f"ant_maze {args.algo}, {args.iters} updates per figure, median of {args.rounds} rounds, 1 thread")
    for name in names:
        s = summary[name]
        print(
            f"{name:>8}: controller {s['controller_ms']:7.2f} ms ({s['controller_ms'] / ref['controller_ms']:.3f}x)"
            f"   manager+correction {s['manager_ms']:7.2f} ms ({s['manager_ms'] / ref['manager_ms']:.3f}x)"
        )
    if args.json is not None:
        args.json.write_text(
            json.dumps(
                {"rounds": got, "median": summary, "args": vars(args) | {"json": str(args.json)}}, indent=2
            )
        )


if __name__ == "__main__":
    main(sys.argv[1:])

"""Ant Maze training at HRAC's update schedule: the whole loop against its two irreducible parts, in one process.

Three measurements, the same agent:

1. **training** — a real ``ant_maze`` run (``registry.recipe_module("ant_maze").train``: TorchRL ``Collector``
   over the batched ``mujoco.batch`` env, the two-level policy, transforms, buffers, ψ graph, numerics guard) of
   ``--frames`` frames at HRAC's schedule: per 500-step episode 500 controller and 50 manager TD3 iterations, batch
   128. The clock runs from the first collector batch to the last: it reads the time at the run's
   :meth:`hrlfd.run.checkpointer.Checkpointer.boundary`, which the recipe calls after every batch (no evaluation,
   no checkpoint in the window: the one evaluation comes after the last batch, ``checkpoint_every=0`` leaves only
   the first and the final checkpoint). The updates done in the window are the Adam step counts of the run's state
   at its first batch and of its final checkpoint (one critic step per update); ``phases_s`` is the window's split by the run's own phase timers
   (TorchRL's ``timeit``: ``collect``, ``update``, ``adjacency``, ``checkpoint``).
2. **updates alone** — exactly that many controller and manager updates (``controller_td3_step`` /
   ``manager_update``, our loss modules and fused-Adam optimizers, off-policy correction included), on the
   networks, optimizers and buffers of the run's final checkpoint, with nothing else running.
3. **physics alone** — the same number of env-steps of the raw ``mujoco.batch.Batch`` (N ants, frame skip 5, random
   ±30 actions).

Target: training ≤ 1.25 × (updates + physics). On a shared machine the phases see different loads;
``updates_in_loop_s`` (the run's ``update`` phase inside the window: the same updates, buffer samples included) and
``rest_of_loop_s`` separate the loop's own cost from that noise. Run:

    python benchmarks/ant_training_overhead.py [--frames 4000] [--num-envs 4] [--hidden 300]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import torch
from torchrl import timeit

from hrlfd.agents.continuous import (
    correction_transform,
    make_buffers,
    make_losses,
    make_optimizers,
    manager_update,
)
from hrlfd.checkpoint import load_checkpoint
from hrlfd.envs.ant_maze import AntMazeEnv
from hrlfd.evaluate import load_run_agent
from hrlfd.registry import build_config, recipe_module
from hrlfd.run.checkpointer import Checkpointer
from hrlfd.training import controller_td3_step


def adam_steps(state: dict, name: str) -> int:
    """The step count of optimizer ``name`` in a run's ``state`` (0 before its first step)."""
    states = list(state["optimizers"][name]["state"].values())
    return int(states[0]["step"]) if states else 0


def timed_training(recipe, frames: int, num_envs: int, hidden: int, run_dir: Path) -> dict:
    """Train; return the window's seconds, frames, controller and manager updates and phase split."""
    cfg = build_config(
        "ant_maze",
        [
            "algo=hrac",
            f"frames={frames}",
            f"num_envs={num_envs}",
            f"hidden={hidden}",
            f"eval_every={10 * frames}",
            "checkpoint_every=0",
            "logger=none",
            "progress=false",
            "device=cpu",
            f"run_dir={run_dir}",
        ],
    )
    marks: list[tuple[float, int, dict[str, float]]] = []
    counted = ("ctrl_critic", "man_critic")
    before: dict[str, int] = {}
    boundary = Checkpointer.boundary

    def marked(self, frames, collector, state_fn, buffers):
        if not marks:  # the window's start: the updates done so far, read before the clock starts
            state = state_fn(None)
            before.update({name: adam_steps(state, name) for name in counted})
        marks.append((time.perf_counter(), frames, timeit.todict(percall=False)))
        return boundary(self, frames, collector, state_fn, buffers)

    timeit.erase()
    Checkpointer.boundary = marked
    try:
        recipe.train(cfg)
    finally:
        Checkpointer.boundary = boundary
    (t0, f0, p0), (t1, f1, p1) = marks[0], marks[-1]
    final = load_checkpoint(run_dir)  # no update follows the last batch
    ctrl, man = (adam_steps(final, name) - before[name] for name in counted)
    return {
        "seconds": t1 - t0,
        "frames": f1 - f0,
        "ctrl": ctrl,
        "man": man,
        "phases": {k: v - p0.get(k, 0.0) for k, v in p1.items() if k != "eval"},
    }


def timed_updates(recipe, run_dir: Path, n_ctrl: int, n_man: int) -> tuple[float, int]:
    """The same updates on the run's final networks, optimizers and buffers (fresh samples each), nothing else;
    returns (seconds, the run's ``nthread``)."""
    cpu = torch.device("cpu")
    cfg, agent = load_run_agent(recipe, run_dir)
    losses = make_losses(cfg, agent, None, cpu)
    opts, rbs = make_optimizers(cfg, losses), make_buffers(cfg, cpu)
    state = load_checkpoint(run_dir, rbs)
    losses.manager.load_state_dict(state["modules"]["manager_loss"])
    losses.controller.load_state_dict(state["modules"]["controller_loss"])
    for name, opt in opts.items():
        opt.load_state_dict(state["optimizers"][name])
    if cfg.off_policy_correction:  # as in the recipe: the high-level buffer corrects its samples
        rbs["hl_buffer"].append_transform(correction_transform(cfg, losses))
    t = time.perf_counter()
    for _ in range(n_ctrl):
        controller_td3_step(losses, opts, rbs["ll_buffer"].sample(), cfg.ctrl_tau, "bench")
    for _ in range(n_man):
        manager_update(losses, opts, rbs["hl_buffer"].sample(), cfg, "bench")
    return time.perf_counter() - t, cfg.nthread


def timed_physics(frames: int, num_envs: int, nthread: int) -> float:
    env = AntMazeEnv()
    sim = mujoco.batch.Batch(env.model, num_envs, nthread=nthread)
    env.close()
    ctrl = sim.bind("ctrl")
    steps = frames // num_envs
    actions = np.random.default_rng(0).uniform(-30, 30, (steps, num_envs, 8))
    t = time.perf_counter()
    for a in actions:
        ctrl[:] = a
        sim.step(nstep=5)
    return time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=4000)
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--hidden", type=int, default=300)
    p.add_argument("--out", type=Path, default=None, help="write the figures as JSON here")
    a = p.parse_args()
    torch.set_num_threads(1)
    recipe = recipe_module("ant_maze")
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        run = timed_training(recipe, a.frames, a.num_envs, a.hidden, run_dir)
        updates_s, nthread = timed_updates(recipe, run_dir, run["ctrl"], run["man"])
    train_s, frames, in_loop_s = run["seconds"], run["frames"], run["phases"].get("update", 0.0)
    physics_s = timed_physics(frames, a.num_envs, nthread)
    ratio = train_s / (updates_s + physics_s)
    result = {
        "frames_timed": frames,
        "controller_updates": run["ctrl"],
        "manager_updates": run["man"],
        "training_s": round(train_s, 3),
        "updates_alone_s": round(updates_s, 3),
        "physics_alone_s": round(physics_s, 3),
        "ratio": round(ratio, 4),
        "updates_in_loop_s": round(in_loop_s, 3),  # diagnostic: the same updates timed inside the training
        "rest_of_loop_s": round(train_s - in_loop_s, 3),  # collection, policy, transforms, buffers, graph
        "phases_s": {k: round(v, 3) for k, v in run["phases"].items()},
        "target": 1.25,
        "training_fps": round(frames / train_s, 1),
        "torch_threads": torch.get_num_threads(),
    }
    print(json.dumps(result, indent=2))
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()

"""Ant Maze training at HRAC's update schedule: the whole loop against its two irreducible parts, in one run.

Three measurements, one process, the same agent:

1. **training** — the real ``hrlfd.recipes.hrl_continuous`` recipe on ``ant_maze`` (TorchRL ``Collector`` over the batched
   ``mujoco.batch`` env, the two-level policy, transforms, buffers, ψ graph, numerics guard) for ``--frames`` frames
   at HRAC's schedule: per 500-step episode 500 controller and 50 manager TD3 iterations, batch 128. The clock runs
   from the first collector batch to the last (no evaluation, no checkpoint in the window; both are off the
   schedule being measured: the one evaluation comes after the last batch, checkpoints are skipped), and counts
   the updates done in that window.
2. **updates alone** — exactly that many controller and manager updates (``controller_td3_step`` /
   ``manager_update``, our loss modules and fused-Adam optimizers, off-policy correction included), on the buffers
   the training filled, with nothing else running.
3. **physics alone** — the same number of env-steps of the raw ``mujoco.batch.Batch`` (N ants, frame skip 5, random
   ±30 actions).

Target (the Ant issue): training ≤ 1.25 × (updates + physics). On a shared machine the phases see different loads;
``updates_in_loop_s`` (the same update calls timed inside the training window) and ``rest_of_loop_s`` separate
the loop's own cost from that noise. Run:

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

from hrlfd.envs.ant_maze import AntMazeEnv
from hrlfd.recipes import hrl_continuous as recipe
from hrlfd.registry import build_config
from hrlfd.run.checkpointer import Checkpointer


def timed_training(frames: int, num_envs: int, hidden: int, run_dir: Path):
    """Train; return (trainer, seconds, frames, controller updates, manager updates, seconds inside the update
    calls) of the timed window."""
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
    box: dict = {"ctrl": 0, "man": 0, "in_loop": 0.0, "marks": []}
    orig_ctrl, orig_man = recipe.controller_td3_step, recipe.manager_update
    orig_init, orig_boundary = recipe.HRLContinuousRecipe.__init__, recipe.HRLContinuousRecipe._boundary
    orig_ckpt = Checkpointer.save

    def counted(name: str, fn):
        def wrapper(*a, **k):
            box[name] += 1
            t = time.perf_counter()
            out = fn(*a, **k)
            box["in_loop"] += time.perf_counter() - t
            return out

        return wrapper

    def init(self, *a, **k):
        orig_init(self, *a, **k)
        box["trainer"] = self

    def boundary(self, collector):
        box["marks"].append((time.perf_counter(), self.frames, box["ctrl"], box["man"], box["in_loop"]))
        return orig_boundary(self, collector)

    recipe.controller_td3_step = counted("ctrl", orig_ctrl)
    recipe.manager_update = counted("man", orig_man)
    recipe.HRLContinuousRecipe.__init__, recipe.HRLContinuousRecipe._boundary = init, boundary

    def no_checkpoint(self, frames, state, buffers):
        self.info, self.last_frames = {"checkpoint_mb": 0.0, "checkpoint_s": 0.0}, frames

    Checkpointer.save = no_checkpoint
    try:
        recipe.train(cfg)
    finally:
        recipe.controller_td3_step, recipe.manager_update = orig_ctrl, orig_man
        recipe.HRLContinuousRecipe.__init__, recipe.HRLContinuousRecipe._boundary = orig_init, orig_boundary
        Checkpointer.save = orig_ckpt
    (t0, f0, c0, m0, u0), (t1, f1, c1, m1, u1) = box["marks"][0], box["marks"][-1]
    return box["trainer"], t1 - t0, f1 - f0, c1 - c0, m1 - m0, u1 - u0


def timed_updates(trainer, n_ctrl: int, n_man: int) -> float:
    """The same updates on the buffers the training filled (fresh samples each), nothing else."""
    cfg, losses, opts, rbs = trainer.cfg, trainer.losses, trainer.opts, trainer.rbs
    t = time.perf_counter()
    for _ in range(n_ctrl):
        recipe.controller_td3_step(losses, opts, rbs["ll_buffer"].sample(), cfg.ctrl_tau, "bench")
    for _ in range(n_man):
        recipe.manager_update(losses, opts, rbs["hl_buffer"].sample(), cfg, "bench")
    return time.perf_counter() - t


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
    with tempfile.TemporaryDirectory() as tmp:
        trainer, train_s, frames, n_ctrl, n_man, in_loop_s = timed_training(
            a.frames, a.num_envs, a.hidden, Path(tmp) / "run"
        )
        updates_s = timed_updates(trainer, n_ctrl, n_man)
    physics_s = timed_physics(frames, a.num_envs, trainer.cfg.nthread)
    ratio = train_s / (updates_s + physics_s)
    result = {
        "frames_timed": frames,
        "controller_updates": n_ctrl,
        "manager_updates": n_man,
        "training_s": round(train_s, 3),
        "updates_alone_s": round(updates_s, 3),
        "physics_alone_s": round(physics_s, 3),
        "ratio": round(ratio, 4),
        "updates_in_loop_s": round(in_loop_s, 3),  # diagnostic: the same updates timed inside the training
        "rest_of_loop_s": round(train_s - in_loop_s, 3),  # collection, policy, transforms, buffers, graph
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

"""Ant env throughput: env-steps/s with random actions (one env-step = 5 MuJoCo substeps = 0.1 s simulated).

Measures, for Ant Maze (and Ant Gather with ``--task both``):

(a) one gymnasium env in a bare ``step`` loop (auto-reset on truncation);
(b) the same env through TorchRL ``GymEnv(...).rollout(..., break_when_any_done=False)``;
(c) ``AntMazeBatchEnv`` / ``AntGatherBatchEnv`` (N ants on MuJoCo's thread pool) through ``rollout``, per N;
and, for context, the physics ceiling: ``mujoco.batch.Batch.step`` alone on the same model, N and threads.

Each figure is the median of ``--repeats`` timed runs after a warm-up; ``cpu`` is env-steps per second of this
process's CPU time, which shows how much of the machine the run actually got (the box may be shared). It prints a
table and asserts nothing.

    python benchmarks/ant_env_speed.py --nums 16 32 64 --nthread 2
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import mujoco.batch
import numpy as np
import torch


def timed(fn: Callable[[], int], repeats: int) -> tuple[float, float]:
    """Median env-steps/s over wall time and over this process's CPU time of ``fn`` (which returns its steps)."""
    fn()  # warm-up
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        n = fn()
        wall.append(n / (time.perf_counter() - t0))
        cpu.append(n / max(time.process_time() - c0, 1e-9))
    return statistics.median(wall), statistics.median(cpu)


def bare_loop(env_cls: type, steps: int) -> Callable[[], int]:
    env = env_cls()
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-30, 30, (steps, 8))

    def run() -> int:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        return steps

    return run


def gymenv_rollout(env_id: str, steps: int) -> Callable[[], int]:
    from torchrl.envs import GymEnv

    env = GymEnv(env_id)
    env.set_seed(0)

    def run() -> int:
        env.rollout(steps, break_when_any_done=False)
        return steps

    return run


def batched_rollout(env_cls: type, n: int, batch_steps: int, nthread: int) -> Callable[[], int]:
    env = env_cls(n, nthread=nthread, seed=0)

    def run() -> int:
        env.rollout(batch_steps, break_when_any_done=False)
        return n * batch_steps

    return run


def physics_ceiling(model: mujoco.MjModel, n: int, batch_steps: int, nthread: int) -> Callable[[], int]:
    sim = mujoco.batch.Batch(model, n, nthread=nthread)
    ctrl = sim.bind("ctrl")
    actions = np.random.default_rng(0).uniform(-30, 30, (batch_steps, n, 8))

    def run() -> int:
        for a in actions:
            ctrl[:] = a
            sim.step(nstep=5)
        return n * batch_steps

    return run


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", choices=["maze", "gather", "both"], default="maze")
    parser.add_argument("--nums", type=int, nargs="+", default=[16, 32, 64], help="batch sizes N")
    parser.add_argument("--nthread", type=int, default=2, help="MuJoCo batch threads (the caller's included)")
    parser.add_argument("--steps", type=int, default=2000, help="env-steps per timed single-env run")
    parser.add_argument("--batch-frames", type=int, default=4096, help="env-steps per timed batched run")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)

    from hrlfd.envs.ant_batch import AntGatherBatchEnv, AntMazeBatchEnv
    from hrlfd.envs.ant_gather import ANT_GATHER_ENV_ID, AntGatherEnv
    from hrlfd.envs.ant_maze import ANT_MAZE_ENV_ID, AntMazeEnv
    from hrlfd.envs.ant_registration import register_ant_envs

    register_ant_envs()
    tasks = {
        "maze": ("Ant Maze", AntMazeEnv, ANT_MAZE_ENV_ID, AntMazeBatchEnv),
        "gather": ("Ant Gather", AntGatherEnv, ANT_GATHER_ENV_ID, AntGatherBatchEnv),
    }
    chosen = ["maze", "gather"] if args.task == "both" else [args.task]
    print(f"cpus {os.cpu_count()}, load average at start {os.getloadavg()[0]:.2f}, torch threads 1")
    print("| task | setup | env-steps/s (wall) | env-steps/s (CPU) |\n|---|---|---|---|")
    for key in chosen:
        name, single_cls, env_id, batch_cls = tasks[key]
        rows = [
            ("(a) gymnasium bare loop", bare_loop(single_cls, args.steps)),
            ("(b) TorchRL GymEnv rollout", gymenv_rollout(env_id, args.steps // 2)),
        ]
        for n in args.nums:
            t = max(1, args.batch_frames // n)
            rows.append(
                (f"(c) batched N={n}, {args.nthread} threads", batched_rollout(batch_cls, n, t, args.nthread))
            )
            model = batch_cls(1, nthread=1).model
            rows.append(
                (
                    f"    physics only N={n}, {args.nthread} threads",
                    physics_ceiling(model, n, t, args.nthread),
                )
            )
        for label, fn in rows:
            wall, cpu = timed(fn, args.repeats)
            print(f"| {name} | {label} | {wall:,.0f} | {cpu:,.0f} |", flush=True)
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

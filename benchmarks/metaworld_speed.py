"""Meta-World env speed: our TorchRL env vs the raw gymnasium env, random actions, one process, one thread.

Rows per task:

* ``raw``: ``gym.make("Meta-World/MT1", ...)`` stepped in a plain loop with ``action_space.sample()`` (reset on
  truncation), the baseline;
* ``ours``: :func:`hrlfd.envs.metaworld_env.make_metaworld_env`, ``env.rollout(steps, break_when_any_done=False)``
  with TorchRL's random actions (``env.rand_action``), the returned TensorDict stacked as usual;
* ``ours, batched N=8``: :class:`hrlfd.envs.metaworld_batch.MetaWorldBatchEnv`, the env the recipes train on (8
  envs per TensorDict step; env-steps counted);
* ``plain GymWrapper``: the same gym env and adapter in an untrimmed ``GymWrapper`` with TorchRL's
  ``default_info_dict_reader``, for reference.

Each figure is the median over ``--reps`` interleaved runs of ``--steps`` steps, after a warm-up; steps/s is given
per wall second and per CPU second of this process (the CPU figure is steadier on a shared machine). The
target is ours within 1.5× of raw. It asserts nothing: it measures.

    python benchmarks/metaworld_speed.py --steps 1000 --reps 7
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch

TARGET_RATIO = 1.5
BATCH = 8


def timed(fn: Callable[[int], object], steps: int) -> tuple[float, float]:
    """(wall steps/s, CPU steps/s) of one call ``fn(steps)``."""
    wall, cpu = time.perf_counter(), time.process_time()
    fn(steps)
    return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)


def runners(task: str) -> dict[str, Callable[[int], object]]:
    import gymnasium as gym
    from torchrl.envs import GymWrapper, default_info_dict_reader

    from hrlfd.envs.metaworld_batch import MetaWorldBatchEnv
    from hrlfd.envs.metaworld_env import (
        MetaWorldGymAdapter,
        make_metaworld_env,
        metaworld_env_name,
    )

    ours = make_metaworld_env(task, seed=0)  # applies the compat shim
    raw = gym.make("Meta-World/MT1", env_name=metaworld_env_name(task), seed=0)
    raw.reset(seed=0)
    raw.action_space.seed(0)

    def raw_loop(steps: int) -> None:
        for _ in range(steps):
            *_, terminated, truncated, _ = raw.step(raw.action_space.sample())
            if terminated or truncated:
                raw.reset()

    plain = GymWrapper(
        MetaWorldGymAdapter(gym.make("Meta-World/MT1", env_name=metaworld_env_name(task), seed=0))
    )
    plain.set_info_dict_reader(default_info_dict_reader(["success"], spec=[ours.observation_spec["success"]]))
    batched = MetaWorldBatchEnv(task, BATCH, seed=0)  # what the recipes step: N envs, one TensorDict per step
    batched.reset()

    def batched_rollout(steps: int) -> None:
        batched.rollout(max(steps // BATCH, 1), break_when_any_done=False)

    return {
        "raw": raw_loop,
        "ours": lambda steps: ours.rollout(steps, break_when_any_done=False),
        f"ours, batched N={BATCH}": batched_rollout,
        "plain GymWrapper": lambda steps: plain.rollout(steps, break_when_any_done=False),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["door_open", "drawer_open"])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--reps", type=int, default=7)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)

    rows = []
    for task in args.tasks:
        run = runners(task)
        for fn in run.values():
            fn(200)  # warm-up
        samples: dict[str, list[tuple[float, float]]] = {name: [] for name in run}
        for _ in range(args.reps):
            for name, fn in run.items():
                samples[name].append(timed(fn, args.steps))
        medians = {
            name: (statistics.median(w for w, _ in s), statistics.median(c for _, c in s))
            for name, s in samples.items()
        }
        raw_wall, raw_cpu = medians["raw"]
        for name, (wall, cpu) in medians.items():
            rows.append((task, name, wall, cpu, raw_wall / wall, raw_cpu / cpu))

    print(f"\nMeta-World env steps/s, random actions, median of {args.reps} × {args.steps} steps, 1 thread")
    print("| task | env | steps/s (wall) | steps/s (CPU) | raw ÷ this (wall) | raw ÷ this (CPU) |")
    print("|---|---|---|---|---|---|")
    for task, name, wall, cpu, r_wall, r_cpu in rows:
        print(f"| {task} | {name} | {wall:.0f} | {cpu:.0f} | {r_wall:.2f} | {r_cpu:.2f} |")
    for name in ("ours", f"ours, batched N={BATCH}"):
        ours = [r for r in rows if r[1] == name]
        verdict = all(r[5] <= TARGET_RATIO for r in ours)
        print(f"target: {name} within {TARGET_RATIO}× of raw (CPU): {'met' if verdict else 'NOT met'}")


if __name__ == "__main__":
    main()

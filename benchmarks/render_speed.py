"""CPU time per evaluation-video frame with the scene's shadows and reflections on and off (``hrlfd.video``).

For each task, builds its evaluation env and the frames callback ``hrlfd train ... video=true`` uses
(``task.video_frames``: shadows and reflections off), renders ``--frames`` frames, then turns both scene flags on
and renders as many again; prints the CPU and wall milliseconds per frame, the median of ``--rounds``. Needs an
offscreen OpenGL backend (``MUJOCO_GL=egl``). It asserts nothing. Figures: ``docs/results/micro_benchmarks.md``.

    MUJOCO_GL=egl python benchmarks/render_speed.py --tasks door_open ant_maze --frames 20 --rounds 3
"""

from __future__ import annotations

import argparse
import statistics
import time


def per_frame(frames, n: int) -> tuple[float, float]:
    frames.capture()  # the first frame compiles shaders
    cpu, wall = time.process_time(), time.perf_counter()
    for _ in range(n):
        frames.capture()
    return 1e3 * (time.process_time() - cpu) / n, 1e3 * (time.perf_counter() - wall) / n


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="+", default=["door_open", "ant_maze"])
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--rounds", type=int, default=3)
    a = p.parse_args()

    from hrlfd.rendering import check_rendering

    check_rendering()  # one line if no offscreen backend; loads tensordict before MuJoCo's GL

    import mujoco
    import torch

    from hrlfd.registry import build_config, recipe_module

    torch.set_num_threads(1)
    flags = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION)
    for task in a.tasks:
        cfg = build_config(task, ["algo=hrac"])
        env = recipe_module(task).make_env(cfg, 1, cfg.seed, evaluate=True)
        got: dict[str, list[tuple[float, float]]] = {"off": [], "on": []}
        for _ in range(a.rounds):
            frames = cfg.task.video_frames(env, cfg)
            got["off"].append(per_frame(frames, a.frames))
            for f in flags:
                frames.renderer.scene.flags[f] = 1
            got["on"].append(per_frame(frames, a.frames))
            frames.close()
        for name, rows in got.items():
            cpu, wall = (statistics.median(c) for c in zip(*rows))
            print(
                f"{task:<10} shadows+reflections {name:<3}  {cpu:7.1f} ms CPU  {wall:7.1f} ms wall per frame"
            )


if __name__ == "__main__":
    main()

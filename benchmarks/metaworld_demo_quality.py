"""Meta-World demo quality levels: the noisy expert's success rate and steps to success per task and level.

For every task × quality level, :func:`hrlfd.data.metaworld_demos.make_metaworld_demo` runs the noisy expert of
that level (action noise σ_q and delay p_q of :data:`hrlfd.data.metaworld_demos.TASK_QUALITY_LEVELS`) for
``--episodes`` episodes of 500 steps (each stopped at its first success) on the variations of ``--seed``, then
records a demo; this prints the measured success rate and mean steps to success it stores, and the demo's length
(``-`` where no episode of the level succeeded). It asserts nothing; the level-1 bound (≤ 70 %) is a test.
Figures: ``docs/results/metaworld/demo_quality.md``.

    python benchmarks/metaworld_demo_quality.py [--tasks door_open drawer_open] [--qualities 1 2] [--episodes 20]
"""

from __future__ import annotations

import argparse

from hrlfd.data.demo import DemoError
from hrlfd.data.metaworld_demos import QUALITY_LEVELS, TASK_QUALITY_LEVELS, make_metaworld_demo


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="+", default=list(TASK_QUALITY_LEVELS), choices=list(TASK_QUALITY_LEVELS))
    p.add_argument("--qualities", nargs="+", type=int, default=[1, 2], choices=QUALITY_LEVELS)
    p.add_argument("--episodes", type=int, default=20, help="episodes measured per task and level")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    print(f"{args.episodes} episodes per level, seed {args.seed}")
    print("| task | quality | σ_q | p_q | success rate | mean steps to success | demo steps |")
    print("|---|---|---|---|---|---|---|")
    for task in args.tasks:
        for q in args.qualities:
            noise, delay = TASK_QUALITY_LEVELS[task][q]
            try:
                m = make_metaworld_demo(task, q, args.seed, eval_episodes=args.episodes).metadata
            except DemoError as e:
                print(f"| {task} | {q} | {noise} | {delay} | - | - | - ({e}) |")
                continue
            steps = "-" if m["mean_success_steps"] is None else f"{m['mean_success_steps']:.0f}"
            print(
                f"| {task} | {q} | {noise} | {delay} | {m['success_rate']:.2f} | {steps} | {m['steps']} |",
                flush=True,
            )


if __name__ == "__main__":
    main()

"""Meta-World benchmark: HRLfD-RbRS with a noisy-expert demo on door_open / drawer_open; frames to 80 % / 90 % success.

For every task × seed: a quality-Q demo from :func:`hrlfd.data.metaworld_demos.make_demo` (seed = the run's seed),
then a real training run of the ``door_open`` / ``drawer_open`` recipe (``algo`` default rbrs), evaluated on 50
held-out variations every ``--eval-every`` frames. Writes ``table.md`` and ``table.csv`` into ``--out`` and prints
the table: frames to the first evaluation at ≥ 80 % / ≥ 90 % success (``-`` if never), final success, wall time,
and the demo's measured success rate and mean steps to success. It asserts nothing: it measures.

    python benchmarks/metaworld_learn.py --tasks drawer_open door_open --seeds 0 1 2 --frames 12500 --quality 3

Runs go one after the other in this process (Meta-World steps on one core); a finished run is not redone, and an
interrupted one (SIGTERM saves a checkpoint) continues from its latest checkpoint when the same command is run again.
The wall time in the table is this invocation's.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import torch


def frames_to(rows: list[dict[str, str]], threshold: float) -> int | None:
    """Frames of the first evaluation whose success rate reaches ``threshold`` (None if none does)."""
    for r in rows:
        if float(r["eval_success"]) >= threshold:
            return int(r["frames"])
    return None


def run_one(out: Path, task: str, seed: int, args: argparse.Namespace) -> dict[str, object]:
    import importlib

    from hrlfd.cli import resume_training
    from hrlfd.config import parse_config
    from hrlfd.data.demo import load_demo, save_demo
    from hrlfd.data.metaworld_demos import make_demo, register_metaworld_validators

    module = importlib.import_module(f"hrlfd.recipes.{task}")
    run_dir = out / "runs" / f"{task}-{args.algo}-q{args.quality}-s{seed}"
    demo_path = out / "demos" / f"{task}_q{args.quality}_s{seed}.pt"
    if not demo_path.is_file():
        save_demo(make_demo(task, args.quality, seed), demo_path)
    register_metaworld_validators()
    meta = load_demo(demo_path).metadata
    t0 = time.perf_counter()
    finished = (run_dir / "curve.png").is_file()  # written when a run finishes
    if not finished and (run_dir / "config.yaml").is_file():  # interrupted: on from its latest checkpoint
        resume_training(run_dir)
    elif not finished:
        overrides = [
            f"algo={args.algo}",
            f"demo={demo_path}",
            f"seed={seed}",
            f"frames={args.frames}",
            f"protocol={args.protocol}",
            f"eval_episodes={args.eval_episodes}",
            "logger=csv",
            "progress=false",
            "device=cpu",
            f"run_dir={run_dir}",
            *args.extra,
        ]
        if args.eval_every:
            overrides.append(f"eval_every={args.eval_every}")
        module.train(parse_config(module.Config, overrides))
    wall = time.perf_counter() - t0
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return {
        "task": task,
        "seed": seed,
        "frames_80": frames_to(rows, 0.8),
        "frames_90": frames_to(rows, 0.9),
        "final_success": float(rows[-1]["eval_success"]) if rows else math.nan,
        "wall_s": round(wall, 1),
        "demo_success_rate": meta["success_rate"],
        "demo_mean_steps": meta["mean_success_steps"],
        "demo_steps": meta["steps"],
    }


def table(results: list[dict[str, object]]) -> str:
    keys = list(results[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in results:
        cells = []
        for k in keys:
            v = r[k]
            cells.append("-" if v is None else f"{v:.3g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--tasks", nargs="+", default=["drawer_open", "door_open"], choices=["drawer_open", "door_open"]
    )
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--frames", type=int, default=12_500)
    p.add_argument("--quality", type=int, default=3)
    p.add_argument("--algo", default="rbrs")
    p.add_argument("--protocol", default="paper", choices=["paper", "standard"])
    p.add_argument("--eval-every", type=int, default=0, help="0: the protocol's")
    p.add_argument("--eval-episodes", type=int, default=50)
    p.add_argument("--out", type=Path, default=Path("bench_metaworld"))
    p.add_argument("extra", nargs="*", help="more recipe overrides, key=value")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    try:
        results = [run_one(args.out, task, seed, args) for task in args.tasks for seed in args.seeds]
    except KeyboardInterrupt as e:  # SIGINT/SIGTERM: the run saved a checkpoint; this command continues it
        print(f"metaworld_learn: interrupted: {e}; run the same command again to continue", file=sys.stderr)
        return 130
    args.out.mkdir(parents=True, exist_ok=True)
    text = table(results)
    (args.out / "table.md").write_text(text + "\n")
    with open(args.out / "table.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(results[0]))
        w.writeheader()
        w.writerows(results)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

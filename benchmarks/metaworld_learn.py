"""Meta-World benchmark: HRLfD-RbRS with a noisy-expert demo on door_open / drawer_open; frames to 80 % / 90 % success.

For every task × seed: a quality-Q demo from :func:`hrlfd.data.metaworld_demos.make_demo` (seed = the run's seed),
then a real training run of the ``door_open`` / ``drawer_open`` recipe (``algo`` default rbrs), evaluated on 50
held-out variations every ``--eval-every`` frames. Writes ``table.md`` and ``table.csv`` into ``--out`` and prints
the table: frames to the first evaluation at ≥ 80 % / ≥ 90 % success (``-`` if never), final success, wall time,
and the demo's measured success rate and mean steps to success. It asserts nothing: it measures.

    python benchmarks/metaworld_learn.py --tasks drawer_open door_open --seeds 0 1 2 --frames 12500 --quality 3

A preset of ``hrlfd sweep``: every task × seed is one trial of a Ray Tune sweep (``--out/sweeps/<time>``), ``--jobs``
at a time on one core each, its run in ``--out/runs/<run>`` and its log in the sweep's ``logs/``. A finished run is
not redone, and an interrupted one (Ctrl-C or SIGTERM stops the sweep; each run saves a checkpoint) continues from
its latest checkpoint when the same command is run again. The wall time in the table is the run's own. Under the table, per task: the median over seeds of the frames to the target success
rate (drawer ≥ 90 %, door ≥ 80 %), a seed that never reached it counting as ∞.

    python benchmarks/metaworld_learn.py --tasks drawer_open door_open --seeds 0 1 2 --frames 300000 --quality 1 \
        --protocol standard --jobs 6 --out runs/mw
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

from hrlfd.sweep.stats import median_inf

TARGET = {"drawer_open": 0.9, "door_open": 0.8}  # target success rates


def frames_to(rows: list[dict[str, str]], threshold: float) -> int | None:
    """Frames of the first evaluation whose success rate reaches ``threshold`` (None if none does)."""
    for r in rows:
        if float(r["eval_success"]) >= threshold:
            return int(r["frames"])
    return None


def run_name(task: str, seed: int, args: argparse.Namespace) -> str:
    return f"{task}-{args.algo}-q{args.quality}-s{seed}"


def demo_file(out: Path, task: str, seed: int, args: argparse.Namespace) -> Path:
    return out / "demos" / f"{task}_q{args.quality}_s{seed}.pt"


def trial_for(out: Path, task: str, seed: int, args: argparse.Namespace):
    """The sweep trial of ``task`` × ``seed``, its noisy-expert demo made first (seeded by the run's seed)."""
    from hrlfd.data.demo import save_demo
    from hrlfd.data.metaworld_demos import make_demo
    from hrlfd.sweep import Trial

    demo_path = demo_file(out, task, seed, args).resolve()
    if not demo_path.is_file():
        save_demo(make_demo(task, args.quality, seed), demo_path)
    overrides = [
        f"algo={args.algo}",
        f"demo={demo_path}",
        f"seed={seed}",
        f"frames={args.frames}",
        f"protocol={args.protocol}",
        f"eval_episodes={args.eval_episodes}",
        "logger=csv",
        "device=cpu",
        *([f"eval_every={args.eval_every}"] if args.eval_every else []),
        *args.extra,
    ]
    return Trial(run_name(task, seed, args), task, tuple(overrides))


def run_all(args: argparse.Namespace) -> list[dict[str, object]]:
    """Every task × seed as one ``hrlfd sweep`` (``args.jobs`` at a time); RuntimeError naming failed runs."""
    from hrlfd.registry import build_config
    from hrlfd.sweep import create_sweep, run_sweep

    trials = [trial_for(args.out, task, seed, args) for task in args.tasks for seed in args.seeds]
    for t in trials:
        build_config(t.recipe, list(t.overrides))
    sweep_dir = create_sweep(
        args.out / "sweeps" / time.strftime("%Y%m%d-%H%M%S"), trials, args.jobs, runs_dir=args.out / "runs"
    )
    statuses = run_sweep(sweep_dir, max_concurrent=args.jobs)
    failed = [name for name, status in statuses.items() if status != "TERMINATED"]
    if failed:
        raise RuntimeError(
            f"{', '.join(failed)} did not finish (logs: {sweep_dir / 'logs'}); the same command continues them"
        )
    return [result(args.out, task, seed, args) for task in args.tasks for seed in args.seeds]


def result(out: Path, task: str, seed: int, args: argparse.Namespace) -> dict[str, object]:
    """One table row from the run's ``metrics.csv`` and its demo's metadata."""
    from hrlfd.data.demo import load_demo
    from hrlfd.data.metaworld_demos import register_metaworld_validators

    register_metaworld_validators()
    demo_path = demo_file(out, task, seed, args)
    meta = load_demo(demo_path).metadata
    with open(out / "runs" / run_name(task, seed, args) / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    best = max(rows, key=lambda r: float(r["eval_success"])) if rows else None
    best_steps = math.nan
    if best and best.get("eval_success_steps"):  # the successful episodes' mean, logged per evaluation
        best_steps = float(best["eval_success_steps"])
    elif best and float(best["eval_success"]) > 0:  # rows from before that column: eval_steps averages all
        from hrlfd.registry import build_config

        # episodes, failures at full length, so that mean is recovered
        horizon = build_config(task, [f"protocol={args.protocol}", f"demo={demo_path}"]).eval_steps
        s = float(best["eval_success"])
        best_steps = (float(best["eval_steps"]) - (1 - s) * horizon) / s
    return {
        "task": task,
        "seed": seed,
        "frames": int(rows[-1]["frames"]) if rows else 0,
        "frames_80": frames_to(rows, 0.8),
        "frames_90": frames_to(rows, 0.9),
        "frames_to_target": frames_to(rows, TARGET[task]),
        "best_success": float(best["eval_success"]) if best else math.nan,
        "best_success_steps": best_steps,
        "final_success": float(rows[-1]["eval_success"]) if rows else math.nan,
        "wall_s": round(float(rows[-1]["wall_s"]), 1) if rows else math.nan,
        "demo_success_rate": meta["success_rate"],
        "demo_mean_steps": meta["mean_success_steps"],
        "demo_steps": meta["steps"],
    }


def medians(results: list[dict[str, object]]) -> str:
    """Per task, the median over seeds of the frames to the target success rate (unreached = ∞)."""
    lines = []
    for task in dict.fromkeys(r["task"] for r in results):
        rows = [r for r in results if r["task"] == task]
        xs = [math.nan if r["frames_to_target"] is None else float(r["frames_to_target"]) for r in rows]
        med, reached = median_inf(xs), sum(not math.isnan(x) for x in xs)
        lines.append(
            f"{task}: frames to ≥ {TARGET[task]:.0%}, median of {len(rows)} seeds: "
            f"{'∞' if math.isinf(med) else f'{med:.0f}'} ({reached} reached)"
        )
    return "\n".join(lines)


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
    p.add_argument("--jobs", type=int, default=1, help="runs at a time (sweep trials), one core each")
    p.add_argument("extra", nargs="*", help="more recipe overrides, key=value")
    args = p.parse_args(argv)
    if args.jobs < 1:
        p.error(f"--jobs must be ≥ 1, got {args.jobs}")
    try:
        results = run_all(args)
    except RuntimeError as e:
        print(f"metaworld_learn: failed: {e}", file=sys.stderr)
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    text = table(results) + "\n\n" + medians(results)
    (args.out / "table.md").write_text(text + "\n")
    with open(args.out / "table.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(results[0]))
        w.writeheader()
        w.writerows(results)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Maze benchmark: variants × demo qualities × seeds; frames-to-5.5, wall time, stability, final reward.

Prints a table (and writes ``table.md`` plus the paper-style figures into ``--out``). It asserts nothing: it
measures. Each run is a real ``hrlfd train maze`` in a subprocess (one core each; ``--jobs`` in parallel).

    python benchmarks/maze_compare.py --algos rbrs hrac --qualities 4 --seeds 0 1 2 3 4 --frames 500000
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

THRESHOLD = 5.5


def run_name(algo: str, quality: int | None, seed: int) -> str:
    return f"{algo}-q{quality}-s{seed}" if quality else f"{algo}-s{seed}"


def run_one(out: Path, algo: str, quality: int | None, seed: int, frames: int, extra: list[str]) -> Path:
    name = run_name(algo, quality, seed)
    run_dir = out / "runs" / name
    if (run_dir / "curve.png").is_file():  # written when a run finishes
        return run_dir
    demo = f"demo=maze_q{quality}" if quality else "demo=null"
    cmd = [
        sys.executable,
        "-m",
        "hrlfd.cli",
        "train",
        "maze",
        f"algo={algo}",
        demo,
        f"seed={seed}",
        f"frames={frames}",
        "logger=none",
        "progress=false",
        f"run_dir={run_dir}",
        *extra,
    ]
    if run_dir.exists():
        import shutil

        shutil.rmtree(run_dir)
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True)
    print(f"{name}: exit {res.returncode} in {time.perf_counter() - t:.0f} s", flush=True)
    if res.returncode != 0:
        print(res.stderr[-2000:], file=sys.stderr)
    return run_dir


def summarize(run_dir: Path, until: int | None = None) -> dict[str, float]:
    """Frames and wall time to 5.5, stability after it, final reward and steps, peak RSS — over the evaluations up
    to ``until`` frames (all of them by default)."""
    rows = list(csv.DictReader((run_dir / "metrics.csv").read_text().splitlines()))
    if until is not None:
        rows = [r for r in rows if int(r["frames"]) <= until]
    frames = [int(r["frames"]) for r in rows]
    reward = [float(r["eval_reward"]) for r in rows]
    wall = [float(r["wall_s"]) for r in rows]
    hit = next((i for i, r in enumerate(reward) if r >= THRESHOLD), None)
    after = reward[hit + 1 :] if hit is not None else []
    steps = [float(r["eval_success_steps"]) for r in rows if r.get("eval_success_steps") not in ("", "nan")]
    return {
        "frames_to_5.5": frames[hit] if hit is not None else math.nan,
        "wall_to_5.5": wall[hit] if hit is not None else math.nan,
        "stable_frac": (sum(r >= 5.0 for r in after) / len(after)) if after else math.nan,
        "final_reward": reward[-1],
        "final_success_steps": steps[-1] if steps else math.nan,
        "peak_rss_mb": _peak_rss(run_dir, rows),
    }


def _peak_rss(run_dir: Path, rows: list[dict[str, str]]) -> float:
    """From ``system.csv`` (runs since resumable checkpoints), else the older ``metrics.csv`` column."""
    system = run_dir / "system.csv"
    if system.is_file():
        rows = list(csv.DictReader(system.read_text().splitlines()))
    return max((float(r.get("peak_rss_mb") or "nan") for r in rows), default=math.nan)


def mean_t95(xs: list[float]) -> str:
    """mean ± the 95 % Student-t half-width over seeds (n − 1 degrees of freedom)."""
    from hrlfd.plots import t_quantile

    if len(xs) < 2:
        return f"{xs[0]:.2f}" if xs else "–"
    half = t_quantile(len(xs) - 1) * statistics.stdev(xs) / math.sqrt(len(xs))
    return f"{statistics.mean(xs):.2f} ± {half:.2f}"


def demo_steps(quality: int | None) -> str:
    """The shipped demo's steps, and whether it reached the goal (for the "fewer steps than the demo" check)."""
    if quality is None:
        return "–"
    from hrlfd.data.demo import load_demo, maze_reached_goal

    demo = load_demo(f"maze_q{quality}")
    return f"{len(demo)}" + ("" if maze_reached_goal(demo) else " (timeout)")


def median_ci(xs: list[float]) -> str:
    """Median over all seeds, a seed that never reached the threshold counting as +∞ (so the median is "not
    reached" when half the seeds or more never got there), then [min, max] of the seeds that did."""
    ok = sorted(x for x in xs if not math.isnan(x))
    if not ok:
        return "not reached"
    missing = len(xs) - len(ok)
    med = statistics.median(ok + [math.inf] * missing)
    head = "not reached" if math.isinf(med) else f"{med:.0f}"
    return f"{head} [{ok[0]:.0f}, {ok[-1]:.0f}]" + (f" ({missing} not reached)" if missing else "")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algos", nargs="+", default=["hrl0", "hrac", "hrl_rs", "rbrs"])
    p.add_argument("--qualities", nargs="+", type=int, default=[3, 4, 5])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    p.add_argument("--frames", type=int, default=500_000)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("benchmarks/out/maze_compare"))
    p.add_argument("--until", type=int, default=None, help="summarize the evaluations up to this many frames")
    p.add_argument("--summary-only", action="store_true", help="summarize finished runs; start none")
    p.add_argument("extra", nargs="*", help="key=value overrides passed to every run")
    a = p.parse_args()
    jobs = []
    for algo in a.algos:
        qualities = [None] if algo in ("hrl0", "hrac") else a.qualities
        for q in qualities:
            for s in a.seeds:
                jobs.append((algo, q, s))
    if a.summary_only:
        dirs = [a.out / "runs" / run_name(*j) for j in jobs]
    else:
        with ThreadPoolExecutor(a.jobs) as pool:
            dirs = list(pool.map(lambda j: run_one(a.out, *j, a.frames, a.extra), jobs))
    groups: dict[str, list[dict[str, float]]] = {}
    for (algo, q, _), d in zip(jobs, dirs):
        if (d / "metrics.csv").is_file():
            groups.setdefault(f"{algo}" + (f" q{q}" if q else ""), []).append(summarize(d, a.until))
    lines = [
        "| variant | seeds | frames to 5.5 (median, unreached = ∞ [min, max of reached]) | wall s to 5.5 | stable ≥5.0 after (worst seed) | "
        "final reward (mean ± 95 % t) | final reward [min, max] | final steps to goal | demo steps | peak RSS MB |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    qualities = {}
    for algo, q, _ in jobs:
        qualities[f"{algo}" + (f" q{q}" if q else "")] = q
    for g, rs in groups.items():
        stable = [r["stable_frac"] for r in rs if not math.isnan(r["stable_frac"])]
        finals = [r["final_reward"] for r in rs]
        steps = [r["final_success_steps"] for r in rs if not math.isnan(r["final_success_steps"])]
        lines.append(
            f"| {g} | {len(rs)} | {median_ci([r['frames_to_5.5'] for r in rs])} | "
            f"{median_ci([r['wall_to_5.5'] for r in rs])} | "
            f"{(min(stable) if stable else math.nan):.2f} | "
            f"{mean_t95(finals)} | [{min(finals):.2f}, {max(finals):.2f}] | "
            f"{(statistics.mean(steps) if steps else math.nan):.1f} | {demo_steps(qualities[g])} | "
            f"{max((r['peak_rss_mb'] for r in rs if not math.isnan(r['peak_rss_mb'])), default=math.nan):.0f} |"
        )
    table = "\n".join(lines)
    print(table)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / (f"table_{a.until // 1000}k.md" if a.until else "table.md")).write_text(table + "\n")
    from hrlfd.plots import plot_runs

    for path in plot_runs([d for d in dirs if (d / "metrics.csv").is_file()], a.out):
        print(path)


if __name__ == "__main__":
    main()

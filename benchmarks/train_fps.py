"""Training throughput of two installs under the same load: frames per second of a recipe's learning phase.

Runs ``hrlfd train RECIPE`` for every ``--run NAME=PYTHON[:key=value,...]`` (a baseline is an older checkout's
interpreter, e.g. a git worktree of a previous commit with its own virtual environment), ``--rounds`` times,
alternating the order every round (A B, B A, A B, ...) on one core (``taskset`` when present), so that a change in
the machine's load falls on both sides alike. A run's learning-phase rate is the frames between its first
evaluation at or after ``--from`` frames and its last, over the ``wall_s`` between them (``metrics.csv``). Prints
each run, the median per name and each name's median ÷ the first name's; writes ``--json``. It asserts nothing.

    python benchmarks/train_fps.py --recipe maze --frames 60000 --from 30000 --rounds 3 \\
        --set adj_init_frames=20000 --run new=.venv/bin/python --run old=../old/.venv/bin/python
    python benchmarks/train_fps.py --recipe ant_maze --frames 4000 --from 2000 --rounds 3 \\
        --set eval_every=1000 eval_episodes=1 --run new=.venv/bin/python --run old=../old/.venv/bin/python
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path


def learning_fps(rows: list[dict[str, str]], start: int) -> float:
    """Frames per second between the first evaluation at or after ``start`` frames and the last one."""
    later = [r for r in rows if int(r["frames"]) >= start]
    if len(later) < 2:
        return float("nan")
    a, b = later[0], later[-1]
    return (int(b["frames"]) - int(a["frames"])) / (float(b["wall_s"]) - float(a["wall_s"]))


def train_once(
    python: str, recipe: str, overrides: list[str], frames: int, start: int, core: str | None
) -> dict[str, float]:
    """One run in a fresh temporary run directory: its learning-phase and overall frames/s and wall time."""
    root = Path(tempfile.mkdtemp(prefix="train_fps_"))
    cmd = [python, "-m", "hrlfd.cli", "train", recipe, *overrides, f"frames={frames}", "logger=none"]
    cmd += ["progress=false", f"run_dir={root / 'run'}"]
    if core is not None and shutil.which("taskset"):
        cmd = ["taskset", "-c", core, *cmd]
    t = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"train_fps: {' '.join(cmd)} failed: {proc.stderr.strip().splitlines()[-1:]}")
        rows = list(csv.DictReader((root / "run" / "metrics.csv").read_text().splitlines()))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return {
        "wall_s": time.perf_counter() - t,
        "fps_learning": learning_fps(rows, start),
        "fps_total": frames / float(rows[-1]["wall_s"]),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--recipe", default="maze")
    p.add_argument("--run", action="append", required=True, help="NAME=PYTHON[:key=value,key=value]")
    p.add_argument("--set", nargs="*", default=[], help="key=value overrides for every run")
    p.add_argument("--frames", type=int, default=200_000)
    p.add_argument("--from", dest="start", type=int, default=110_000, help="the learning phase starts here")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--core", default="0")
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args()
    specs = []
    for spec in a.run:
        name, rest = spec.split("=", 1)
        python, _, keys = rest.partition(":")
        specs.append((name, python, [*a.set, *(k for k in keys.split(",") if k)]))
    runs: dict[str, list[dict[str, float]]] = {name: [] for name, _, _ in specs}
    for r in range(a.rounds):
        for name, python, overrides in specs if r % 2 == 0 else specs[::-1]:
            res = train_once(python, a.recipe, overrides, a.frames, a.start, a.core)
            runs[name].append(res)
            print(
                f"round {r} {name}: {res['fps_learning']:.1f} frames/s learning, "
                f"{res['fps_total']:.1f} overall, {res['wall_s']:.0f} s",
                flush=True,
            )
    medians = {n: statistics.median(x["fps_learning"] for x in rs) for n, rs in runs.items()}
    first = specs[0][0]
    for name, m in medians.items():
        print(f"{name}: median {m:.1f} frames/s learning, {m / medians[first]:.3f} × {first}")
    if a.json:
        spec_out = {n: {"python": py, "overrides": ov} for n, py, ov in specs}
        a.json.write_text(
            json.dumps(
                {
                    "recipe": a.recipe,
                    "frames": a.frames,
                    "from": a.start,
                    "rounds": a.rounds,
                    "specs": spec_out,
                    "runs": runs,
                    "median_fps_learning": medians,
                },
                indent=1,
            )
            + "\n"
        )


if __name__ == "__main__":
    main()

"""Maze training throughput of two installs side by side: frames per second of the learning phase.

Runs ``hrlfd train maze`` once per (python, config) pair, one after the other on one core (``taskset`` when
present), and reports frames/s over the learning phase (from the first evaluation at or after ``--from`` frames to
the last, read from ``metrics.csv``'s ``wall_s``) and over the whole run. A baseline is an older checkout's
interpreter (``--python``), e.g. a git worktree of the previous release with its own virtual environment::

    python benchmarks/maze_fps.py --frames 200000 \\
        --run new=.venv/bin/python:algo=rbrs,demo=maze_q4 \\
        --run old=../longruns/.venv/bin/python:algo=rbrs,demo=maze_q4

It asserts nothing; it prints a table and writes ``--json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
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


def run(python: str, overrides: list[str], frames: int, core: str | None) -> dict[str, float]:
    run_dir = Path(tempfile.mkdtemp(prefix="maze_fps_")) / "run"
    cmd = [python, "-m", "hrlfd.cli", "train", "maze", *overrides, f"frames={frames}", "logger=none"]
    cmd += ["progress=false", f"run_dir={run_dir}"]
    if core is not None and shutil.which("taskset"):
        cmd = ["taskset", "-c", core, *cmd]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    wall = time.perf_counter() - t
    rows = list(csv.DictReader((run_dir / "metrics.csv").read_text().splitlines()))
    shutil.rmtree(run_dir.parent)
    return {"wall_s": wall, "fps_total": frames / float(rows[-1]["wall_s"]), "rows": len(rows), "_rows": rows}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", action="append", required=True, help="NAME=PYTHON:key=value,key=value")
    p.add_argument("--frames", type=int, default=200_000)
    p.add_argument("--from", dest="start", type=int, default=110_000, help="the learning phase starts here")
    p.add_argument("--core", default="0")
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args()
    out = {}
    for spec in a.run:
        name, rest = spec.split("=", 1)
        python, _, keys = rest.partition(":")
        res = run(python, [k for k in keys.split(",") if k], a.frames, a.core)
        res["fps_learning"] = learning_fps(res.pop("_rows"), a.start)
        out[name] = {"python": python, "overrides": keys, **res}
        print(
            f"{name}: {res['fps_learning']:.0f} frames/s learning, {res['fps_total']:.0f} overall, "
            f"{res['wall_s']:.0f} s wall",
            flush=True,
        )
    if a.json:
        a.json.write_text(json.dumps({"frames": a.frames, "from": a.start, "runs": out}, indent=1) + "\n")


if __name__ == "__main__":
    main()

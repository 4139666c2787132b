"""``collector=ray`` (TorchRL's ``RayCollector``, remote collectors on a local Ray) against ``collector=local``
(``MultiSyncCollector``, worker processes) with the same number of workers: one Maze run each, wall time and
frames per second of the training loop.

Each setting runs ``--reps`` times, alternately, as ``hrlfd train maze num_workers=N frames=F logger=none``; the
wall time includes starting the workers (and Ray); frames/s is the run's own (``metrics.csv``: frames / wall_s at
its last evaluation). Run it on an otherwise idle machine. Figures: ``docs/results/micro_benchmarks.md``.

    python benchmarks/ray_collector_overhead.py [--frames 60000] [--workers 2] [--reps 2]
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path


def run(
    out: Path, backend: str, frames: int, workers: int, rep: int, env: dict[str, str]
) -> tuple[float, float]:
    run_dir = out / f"{backend}-{rep}"
    t0 = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "hrlfd.cli",
            "train",
            "maze",
            f"frames={frames}",
            f"num_workers={workers}",
            f"collector={backend}",
            "logger=none",
            "progress=false",
            f"run_dir={run_dir}",
        ],
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - t0
    with (run_dir / "metrics.csv").open(newline="") as f:
        last = list(csv.DictReader(f))[-1]
    return wall, float(last["frames"]) / float(last["wall_s"])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=60_000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("benchmarks/out/ray_collector_overhead"))
    a = p.parse_args()
    if a.out.exists():
        shutil.rmtree(a.out)
    a.out.mkdir(parents=True)
    env = dict(os.environ, OMP_NUM_THREADS="1", WANDB_MODE="offline", WANDB_SILENT="true")
    results: dict[str, list[tuple[float, float]]] = {"local": [], "ray": []}
    for rep in range(a.reps):
        for backend in results:
            results[backend].append(run(a.out, backend, a.frames, a.workers, rep, env))
    print(f"Maze, {a.frames} frames, num_workers={a.workers}, median of {a.reps}, {os.cpu_count()} cores")
    med = {}
    for backend, rows in results.items():
        wall, fps = statistics.median(r[0] for r in rows), statistics.median(r[1] for r in rows)
        med[backend] = (wall, fps)
        print(f"collector={backend:5s}  wall {wall:7.1f} s   loop {fps:7.1f} frames/s")
    print(
        f"ray / local: wall {med['ray'][0] / med['local'][0]:.3f}, frames/s {med['ray'][1] / med['local'][1]:.3f}"
    )


if __name__ == "__main__":
    main()

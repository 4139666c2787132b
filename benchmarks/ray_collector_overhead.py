"""``collector=ray`` (TorchRL's ``RayCollector``, remote collectors on a local Ray) against ``collector=local``
(``MultiSyncCollector``, worker processes) with the same number of workers: one Maze run each, wall time and
frames per second of the training loop.

Each setting runs ``--reps`` times, alternately, as ``hrlfd train maze num_workers=N frames=F logger=none``; the
wall time includes starting the workers (and Ray); frames/s is the run's own (``metrics.csv``: frames / wall_s at
its last evaluation). "Steady" frames/s leaves out the spans that hold a collector's start or the change of phase
(a local run starts one collector for ψ's exploration phase and one for the main phase; a Ray run starts one, whose
remote actors import torch and TorchRL, and carries them into the main phase): frames/s between evaluations within
each phase. Run it on an otherwise idle machine. Figures: ``docs/results/micro_benchmarks.md``.

    python benchmarks/ray_collector_overhead.py [--frames 60000] [--workers 2] [--reps 2] [--adj-init-frames 50000]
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
    out: Path, backend: str, frames: int, workers: int, rep: int, env: dict[str, str], adj_init_frames: int
) -> tuple[float, float, float]:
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
            f"adj_init_frames={adj_init_frames}",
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
        rows = [(float(r["frames"]), float(r["wall_s"])) for r in csv.DictReader(f)]
    return wall, rows[-1][0] / rows[-1][1], steady_rate(rows, adj_init_frames)


def steady_rate(rows: list[tuple[float, float]], phase_end: int) -> float:
    """Frames/s between evaluations with no collector start between them: from the first evaluation to the
    last one of ψ's exploration phase (frames ≤ ``phase_end``), plus from the second evaluation of the main phase
    (its collector started before it) to the last; NaN when neither span has two evaluations."""
    pre = [r for r in rows if r[0] <= phase_end]
    main = [r for r in rows if r[0] > phase_end][1:]
    frames = wall = 0.0
    for span in (pre, main):
        if len(span) >= 2:
            frames += span[-1][0] - span[0][0]
            wall += span[-1][1] - span[0][1]
    return frames / wall if wall > 0 else float("nan")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=60_000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--reps", type=int, default=2)
    p.add_argument(
        "--adj-init-frames", type=int, default=50_000, help="ψ's exploration phase (the recipe's default)"
    )
    p.add_argument("--out", type=Path, default=Path("benchmarks/out/ray_collector_overhead"))
    a = p.parse_args()
    if a.out.exists():
        shutil.rmtree(a.out)
    a.out.mkdir(parents=True)
    env = dict(os.environ, OMP_NUM_THREADS="1", WANDB_MODE="offline", WANDB_SILENT="true")
    results: dict[str, list[tuple[float, float, float]]] = {"local": [], "ray": []}
    for rep in range(a.reps):
        for backend in results:
            results[backend].append(run(a.out, backend, a.frames, a.workers, rep, env, a.adj_init_frames))
            w, f, st = results[backend][-1]
            print(
                f"rep {rep} {backend:5s}: wall {w:7.1f} s, loop {f:7.1f} frames/s, steady {st:7.1f} frames/s"
            )
    print(f"Maze, {a.frames} frames, num_workers={a.workers}, median of {a.reps}, {os.cpu_count()} cores")
    med = {}
    for backend, rows in results.items():
        wall, fps, steady = (statistics.median(r[i] for r in rows) for i in range(3))
        med[backend] = (wall, fps, steady)
        print(
            f"collector={backend:5s}  wall {wall:7.1f} s   loop {fps:7.1f} frames/s   steady {steady:7.1f} frames/s"
        )
    print(
        f"ray / local: wall {med['ray'][0] / med['local'][0]:.3f}, frames/s {med['ray'][1] / med['local'][1]:.3f},"
        f" steady frames/s {med['ray'][2] / med['local'][2]:.3f}"
    )


if __name__ == "__main__":
    main()

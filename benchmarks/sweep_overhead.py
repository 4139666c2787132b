"""``hrlfd sweep`` against the same runs started by hand two at a time: wall time of 4 Maze runs.

By hand: ``hrlfd train maze seed=S frames=F`` for seeds 0 and 1 in two processes at once, then seeds 2 and 3.
Sweep: ``hrlfd sweep maze seed=0-3 frames=F max_concurrent=2`` (Ray Tune on a local Ray it starts and stops).
Both with ``logger=none``, one thread per run, on an otherwise idle machine (pause other work first); the sweep's
figure includes starting and stopping Ray. Figures: ``docs/results/micro_benchmarks.md``.

    python benchmarks/sweep_overhead.py [--frames 100000] [--rounds 1] [--out benchmarks/out/sweep_overhead]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

SEEDS = (0, 1, 2, 3)


def by_hand(out: Path, frames: int, env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    for pair in (SEEDS[:2], SEEDS[2:]):
        procs = [
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "hrlfd.cli",
                    "train",
                    "maze",
                    f"seed={s}",
                    f"frames={frames}",
                    "logger=none",
                    "progress=false",
                    f"run_dir={out / f'hand-s{s}'}",
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            for s in pair
        ]
        codes = [p.wait() for p in procs]
        if any(codes):
            raise SystemExit(f"a run by hand failed: exit codes {codes}")
    return time.perf_counter() - t0


def by_sweep(out: Path, frames: int, env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "hrlfd.cli",
            "sweep",
            "maze",
            f"seed={SEEDS[0]}-{SEEDS[-1]}",
            f"frames={frames}",
            "logger=none",
            "max_concurrent=2",
            "--dir",
            str(out / "sweep"),
        ],
        env=env,
        capture_output=True,
        text=True,
    )
    if res.returncode != 0:
        raise SystemExit(f"the sweep failed: {res.stdout[-2000:]}")
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=100_000)
    p.add_argument("--rounds", type=int, default=1, help="interleaved rounds (by hand, sweep, by hand, …)")
    p.add_argument("--out", type=Path, default=Path("benchmarks/out/sweep_overhead"))
    a = p.parse_args()
    env = dict(os.environ, OMP_NUM_THREADS="1", WANDB_MODE="offline", WANDB_SILENT="true")
    hands, sweeps = [], []
    for r in range(a.rounds):
        if a.out.exists():
            shutil.rmtree(a.out)
        a.out.mkdir(parents=True)
        hands.append(by_hand(a.out, a.frames, env))
        print(f"round {r}: by hand, two at a time: {hands[-1]:7.1f} s", flush=True)
        sweeps.append(by_sweep(a.out, a.frames, env))
        print(f"round {r}: hrlfd sweep (2 at once): {sweeps[-1]:7.1f} s", flush=True)
    hand, sweep = statistics.median(hands), statistics.median(sweeps)
    print(
        f"median of {a.rounds}: by hand {hand:.1f} s, sweep {sweep:.1f} s, sweep / by hand: {sweep / hand:.3f}"
        f"  ({len(SEEDS)} Maze runs of {a.frames} frames, {os.cpu_count()} cores)"
    )


if __name__ == "__main__":
    main()

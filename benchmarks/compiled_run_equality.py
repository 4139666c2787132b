"""A short Ant Maze run eager, compiled (``compile=true``) and, on CUDA, as CUDA graphs (``cudagraphs=true``): the
wall time of each and how far each run's logged losses and evaluations are from the eager run's.

Each mode is one ``hrlfd train`` in its own process, from the same seed; the compiled modes draw TD3's target
noise from eager's random stream (``hrlfd.run.compiled``), so they differ from eager only by the rounding of
fused arithmetic. The first compiled run of a machine also fills inductor's cache. Figures:
``docs/results/micro_benchmarks.md``.

    python benchmarks/compiled_run_equality.py [--device cpu|cuda] [--frames 1000] [key=value ...]
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The recipe's networks and batches, updates from frame 200 on, two short evaluations, no checkpoints.
SHORT = [
    "algo=hrac",
    "demo=null",
    "learning_starts=200",
    "eval_episodes=2",
    "checkpoint_every=0",
    "logger=csv",
    "progress=false",
]
COLUMNS = ("loss_controller_critic", "loss_controller_actor", "loss_manager_critic", "eval_reward")


def run(out: Path, device: str, frames: int, extra: list[str]) -> tuple[float, list[dict[str, str]]]:
    hrlfd = Path(sys.executable).with_name("hrlfd")
    argv = [str(hrlfd), "train", "ant_maze", *SHORT, f"frames={frames}", f"eval_every={frames // 2}"]
    argv += [f"device={device}", *extra, f"run_dir={out}"]
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    with (out / "metrics.csv").open() as f:
        return time.perf_counter() - t0, list(csv.DictReader(f))


def gaps(a: list[dict[str, str]], b: list[dict[str, str]]) -> list[tuple[str, float]]:
    """Per evaluation (frames), the largest relative difference over the logged columns of two runs' rows."""
    if [r["frames"] for r in a] != [r["frames"] for r in b]:
        raise SystemExit("compiled_run_equality: the runs logged different frames")
    out = []
    for x, y in zip(a, b):
        rel = [
            abs(float(x[c]) - float(y[c])) / max(abs(float(x[c])), 1e-12)
            for c in COLUMNS
            if x.get(c) and y.get(c)
        ]
        out.append((x["frames"], max(rel, default=0.0)))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--frames", type=int, default=1000)
    p.add_argument("overrides", nargs="*")
    a = p.parse_args()
    modes = {"eager": [], "compile": ["compile=true"]}
    if a.device.startswith("cuda"):
        modes["cudagraphs"] = ["cudagraphs=true"]
    with tempfile.TemporaryDirectory() as tmp:
        results = {
            name: run(Path(tmp) / name, a.device, a.frames, [*a.overrides, *extra])
            for name, extra in modes.items()
        }
    print(f"ant_maze, {a.frames} frames, device={a.device}, {' '.join(a.overrides) or 'no overrides'}")
    eager = results["eager"][1]
    for name, (wall, rows) in results.items():
        per_eval = "  ".join(f"{f}: {g:.1e}" for f, g in gaps(eager, rows))
        print(f"{name:10s} {wall:7.1f} s   largest relative gap to eager at each evaluation: {per_eval}")


if __name__ == "__main__":
    main()

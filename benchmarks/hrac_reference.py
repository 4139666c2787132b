"""HRAC's published discrete code (Zhang et al. 2020, github.com/trzhang0116/HRAC, ``discrete/``) on its Maze, run
unmodified beside ours, for side-by-side curves: its evaluations written as a ``metrics.csv`` that
``hrlfd.sweep.stats`` and ``hrlfd plot`` read like one of our runs.

HRAC's code is not part of hrlfd and is not copied into it: ``--source`` is a git directory (``fetch``
``github:trzhang0116/HRAC`` gives one) or a checkout; its ``discrete/`` folder is exported to a temporary
directory and imported from there. It was written for Python 3.6, PyTorch 1.3 and gym; four shims, installed in
this process only, let it run as it is on today's packages:

- ``numpy.Inf`` is ``numpy.inf`` (the alias NumPy 2.0 removed);
- ``gym`` is gymnasium (HRAC's Maze only takes ``gym.spaces``);
- ``torch.utils.tensorboard.SummaryWriter`` records scalars instead of needing tensorboard: each
  ``average test reward`` (HRAC's evaluation: 50 episodes every 50 training episodes, at its frame count) becomes a
  ``metrics.csv`` row ``frames, wall_s, eval_reward`` the moment it is logged;
- the ``torch`` that HRAC's ``agent`` module sees makes ``torch.device("cuda:N")`` the CPU where CUDA is missing.

HRAC's Maze trains for a fixed 1M frames; ``--frames`` sets the agent's ``total_training_frames`` after it is
built (HRAC runs one episode past it). Its command line is HRAC's README's for the Maze (``-c 10000 -s 3.0``); add
more after ``--``. One torch thread. A run cannot resume (HRAC's code has no checkpoints); the CSV keeps every
evaluation made before an interruption.

    python benchmarks/hrac_reference.py --source /work/.mirror/trzhang0116+HRAC/repo --seed 5 --frames 500000 \\
        --out runs/hrac_ref/s5
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import runpy
import subprocess
import sys
import tarfile
import tempfile
import time
import types
from pathlib import Path

MAZE_ARGS = ["--env_name", "Maze", "-c", "10000", "-s", "3.0"]


def export_discrete(source: Path, into: Path) -> Path:
    """HRAC's ``discrete/`` folder from a git directory (its HEAD) or a checkout, under ``into``."""
    if (source / "discrete" / "agent.py").is_file():
        return source / "discrete"
    archive = subprocess.run(
        ["git", f"--git-dir={source}", "archive", "HEAD", "discrete"], check=True, capture_output=True
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into / "discrete"


class CsvWriter:
    """Stands in for tensorboard's ``SummaryWriter``: ``average test reward`` rows go to ``metrics.csv``."""

    path: Path
    t0: float

    def __init__(self, *args, **kwargs) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("w", newline="") as f:
            csv.writer(f).writerow(["frames", "wall_s", "eval_reward"])

    def add_scalar(self, tag: str, value, step: int) -> None:
        if tag == "average test reward":
            with self.path.open("a", newline="") as f:
                csv.writer(f).writerow([int(step), round(time.monotonic() - self.t0, 3), float(value)])

    def close(self) -> None:
        pass


def install_shims(metrics: Path) -> None:
    import gymnasium
    import numpy
    import torch

    numpy.Inf = numpy.inf  # removed in NumPy 2.0; HRAC's Maze distance table uses it

    sys.modules.setdefault("gym", gymnasium)
    sys.modules.setdefault("gym.spaces", gymnasium.spaces)
    CsvWriter.path, CsvWriter.t0 = metrics, time.monotonic()
    tb = types.ModuleType("torch.utils.tensorboard")
    tb.SummaryWriter = CsvWriter
    sys.modules["torch.utils.tensorboard"] = tb
    torch.utils.tensorboard = tb


def cpu_torch():
    """A view of ``torch`` whose ``device("cuda:N")`` is the CPU when CUDA is unavailable."""
    import torch

    class View(types.ModuleType):
        def __getattr__(self, name):
            return getattr(torch, name)

        @staticmethod
        def device(spec, *args):
            if str(spec).startswith("cuda") and not torch.cuda.is_available():
                return torch.device("cpu")
            return torch.device(spec, *args)

    return View("torch")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--source", type=Path, required=True, help="HRAC's git directory or checkout")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frames", type=int, default=500_000)
    p.add_argument("--out", type=Path, required=True, help="the run's folder: metrics.csv, HRAC's output/")
    p.add_argument("hrac_args", nargs="*", help="more of HRAC's main.py options, after --")
    a = p.parse_args(argv)
    if a.frames <= 0:
        p.error(f"--frames must be > 0, got {a.frames}")
    if not a.source.exists():
        p.error(f"--source {a.source} does not exist")
    a.out.mkdir(parents=True, exist_ok=True)
    if (a.out / "metrics.csv").exists():
        p.error(f"{a.out}/metrics.csv exists: HRAC's code cannot resume, choose another --out")
    import torch

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="hrac-") as tmp:  # the export, removed when the run ends
        code = export_discrete(a.source.resolve(), Path(tmp))
        install_shims(a.out.resolve() / "metrics.csv")
        sys.path.insert(0, str(code))
        os.chdir(a.out)  # HRAC writes its output/ folder into the working directory
        import agent as hrac_agent  # HRAC's modules, imported once so that main.py's imports find them patched
        import solver as hrac_solver

        hrac_agent.torch = cpu_torch()
        build = hrac_solver.Solver.__init__

        def build_with_frames(self, args) -> None:
            build(self, args)
            self.agent.total_training_frames = a.frames

        hrac_solver.Solver.__init__ = build_with_frames
        sys.argv = ["main.py", *MAZE_ARGS, "--seed", str(a.seed), *a.hrac_args]
        runpy.run_path(str(code / "main.py"), run_name="__main__")  # HRAC's own command line and main()


if __name__ == "__main__":
    main()

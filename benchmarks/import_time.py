"""Start-up cost of a fresh interpreter: the wall time of ``python -c 'import M'`` for each module, the median of
``--rounds`` runs, each in a new process (what every worker process, Ray trial and child ``hrlfd`` pays once),
and of the CLI's answer to a bad override (``hrlfd train maze k=0``). It asserts nothing.

    python benchmarks/import_time.py --rounds 5
"""

from __future__ import annotations

import argparse
import subprocess
import sys

from maze_table_speed import median_seconds  # this directory is on sys.path when run as a script

MODULES = ("torch", "tensordict", "torchrl", "hrlfd.envs.maze", "hrlfd.recipes.hrl_discrete", "hrlfd.cli")


def seconds(code: list[str], rounds: int) -> float:
    return median_seconds(lambda: subprocess.run([sys.executable, *code], capture_output=True), rounds)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=5)
    a = p.parse_args()
    print(f"{'python -c':<40} median of {a.rounds} (s)")
    for m in MODULES:
        print(f"{'import ' + m:<40} {seconds(['-c', f'import {m}'], a.rounds):.2f}")
    print(
        f"{'hrlfd train maze k=0':<40} {seconds(['-m', 'hrlfd.cli', 'train', 'maze', 'k=0'], a.rounds):.2f}"
    )


if __name__ == "__main__":
    main()

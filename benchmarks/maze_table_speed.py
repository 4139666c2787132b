"""Setup cost of a Maze run's exact distances: the wall time of ``cell_distance_table()`` (the (H·W, H·W) table of
``reach_distance=bfs``, the default) and of ``all_pairs_adjacent(k)`` (ψ's ground truth), median of ``--rounds``
calls in this interpreter; run it with another install's python to compare. It asserts nothing.

    python benchmarks/maze_table_speed.py --rounds 5
"""

from __future__ import annotations

import argparse
import statistics
import time


def median_seconds(fn, rounds: int) -> float:
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=5)
    a = p.parse_args()
    import torch

    from hrlfd.envs.maze import all_pairs_adjacent, cell_distance_table

    torch.set_num_threads(1)
    print(f"cell_distance_table   {median_seconds(cell_distance_table, a.rounds):.3f} s")
    print(f"all_pairs_adjacent(10) {median_seconds(lambda: all_pairs_adjacent(10), a.rounds):.3f} s")


if __name__ == "__main__":
    main()

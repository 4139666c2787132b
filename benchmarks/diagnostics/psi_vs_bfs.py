"""How far the adjacency network's step estimate is from the exact one on the Maze.

ψ estimates the shortest-transition distance as d̃(a, b) = (k/ε_k)·‖ψ(a) − ψ(b)‖ (HRAC); on the Maze the exact
d_st is the BFS distance between free cells. For a run's checkpoint this prints, over all pairs of free cells,
the mean absolute error of d̃ against BFS by BFS-distance band, their rank correlation, and for each radius m the
agreement of the tests d̃ < m and d_BFS < m (what the reachability term asks of ψ), with the recall and precision
of ψ's test. A diagnostic: it reads each run's checkpoint once and asserts nothing.

    python benchmarks/diagnostics/psi_vs_bfs.py runs/r18/runs/hrac-s0 --m 3 5 10 20 [--json out.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from hrlfd.envs.maze import MAZE_SHAPE, cell_distance_table, free_cells
from hrlfd.evaluate import load_run_agent
from hrlfd.registry import recipe_module


def compare(run_dir: Path, radii: list[float]) -> dict:
    cfg, agent = load_run_agent(recipe_module("maze"), run_dir)
    cells = free_cells()
    with torch.no_grad():
        z = agent.psi(cells.float())
    est = (cfg.k / cfg.epsilon) * torch.cdist(z, z)
    flat = cells[:, 0] * MAZE_SHAPE[1] + cells[:, 1]
    bfs = cell_distance_table()[flat][:, flat]
    i, j = torch.triu_indices(len(cells), len(cells), offset=1)
    e, b = est[i, j], bfs[i, j]
    rank = lambda x: x.argsort().argsort().float()  # noqa: E731
    spearman = torch.corrcoef(torch.stack([rank(e), rank(b)]))[0, 1].item()
    bands = [(1, 5), (6, 10), (11, 20), (21, 40), (41, 200)]
    out = {
        "run_dir": str(run_dir),
        "pairs": len(e),
        "spearman": spearman,
        "mae_by_bfs_band": {
            f"{lo}-{hi}": (e[(b >= lo) & (b <= hi)] - b[(b >= lo) & (b <= hi)]).abs().mean().item()
            for lo, hi in bands
        },
        "radius_agreement": {
            str(m): {
                "agree": ((e < m) == (b < m)).float().mean().item(),
                "bfs_inside_psi_outside": ((b < m) & (e >= m)).float().mean().item(),
                "bfs_outside_psi_inside": ((b >= m) & (e < m)).float().mean().item(),
                "recall": ((e < m) & (b < m)).sum().item() / max((b < m).sum().item(), 1),
                "precision": ((e < m) & (b < m)).sum().item() / max((e < m).sum().item(), 1),
            }
            for m in radii
        },
    }
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+", type=Path)
    p.add_argument("--m", nargs="+", type=float, default=[3, 5, 10, 20])
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args()
    results = [compare(d, a.m) for d in a.run_dirs]
    for r in results:
        print(f"{r['run_dir']}: Spearman {r['spearman']:.3f} over {r['pairs']} pairs")
        print(
            "  |d̃ − d_BFS| by BFS band: "
            + ", ".join(f"{k}: {v:.1f}" for k, v in r["mae_by_bfs_band"].items())
        )
        for m, v in r["radius_agreement"].items():
            print(
                f"  m = {m}: tests agree on {v['agree']:.1%} of pairs; BFS inside but ψ outside "
                f"{v['bfs_inside_psi_outside']:.1%}, BFS outside but ψ inside {v['bfs_outside_psi_inside']:.1%}; "
                f"of the pairs within m by BFS ψ finds {v['recall']:.1%}, of those ψ puts within m "
                f"{v['precision']:.1%} are"
            )
    if a.json:
        a.json.write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()

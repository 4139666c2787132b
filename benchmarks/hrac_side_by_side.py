"""Our ``hrac`` beside HRAC's published discrete code on the Maze, seed by seed: frames to an eval reward of 5.5,
the final eval reward, and one figure of every run's curve.

``--ours`` and ``--reference`` take ``SEED=PATH`` pairs, PATH a run directory or its ``metrics.csv`` (HRAC's code
run by ``benchmarks/hrac_reference.py`` writes one). Prints one row per seed and the medians over the seeds
(unreached = ∞, :func:`hrlfd.sweep.stats.median_inf`), and writes ``--figure``. It asserts nothing. Figures:
``docs/results/hrac_reference/``.

    python benchmarks/hrac_side_by_side.py --ours 5=docs/results/maze_heldout/hrac-s5.csv \\
        --reference 5=runs/hrac_ref/s5 --figure docs/results/hrac_reference/curves.png
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from hrlfd.plots.curves import plot_curve_groups
from hrlfd.sweep.stats import final_value, frames_to_target, median_inf
from hrlfd.sweep.trial import read_rows

TARGET = 5.5


def csv_of(path: str) -> Path:
    p = Path(path)
    return p / "metrics.csv" if p.is_dir() else p


def pairs(items: list[str], flag: str) -> dict[int, Path]:
    out = {}
    for item in items:
        seed, sep, path = item.partition("=")
        if not sep or not seed.isdigit():
            raise SystemExit(f"hrac_side_by_side: {flag} takes SEED=PATH, got {item!r}")
        csv_path = out[int(seed)] = csv_of(path)
        if not csv_path.is_file():
            raise SystemExit(f"hrac_side_by_side: {csv_path} does not exist")
    return out


def fmt(frames: float) -> str:
    return f"{frames / 1000:.0f}k" if math.isfinite(frames) else "not reached"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ours", nargs="+", required=True, metavar="SEED=PATH")
    p.add_argument("--reference", nargs="+", required=True, metavar="SEED=PATH")
    p.add_argument("--figure", type=Path, default=None)
    a = p.parse_args(argv)
    sides = {"ours (hrac)": pairs(a.ours, "--ours"), "HRAC's code": pairs(a.reference, "--reference")}
    print(f"| seed | {' | '.join(f'{n}: frames to {TARGET}, last frame, final' for n in sides)} |")
    print(f"|---|{'---|' * len(sides)}")
    hits: dict[str, list[float]] = {n: [] for n in sides}
    curves: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = {n: {} for n in sides}  # from the same rows
    for seed in sorted(set().union(*sides.values())):
        cells = []
        for name, runs in sides.items():
            if seed not in runs:
                cells.append("–")
                continue
            rows = read_rows(runs[seed])
            if not rows:
                cells.append("no evaluation yet")
                continue
            curves[name][seed] = (
                np.array([r["frames"] for r in rows]),
                np.array([r["eval_reward"] for r in rows]),
            )
            hit = frames_to_target(rows, "eval_reward", TARGET)
            hits[name].append(hit)
            last = max(r["frames"] for r in rows)
            cells.append(f"{fmt(hit)}, {last / 1000:.0f}k, {final_value(rows, 'eval_reward'):.2f}")
        print(f"| {seed} | {' | '.join(cells)} |")
    print(f"| median | {' | '.join(fmt(median_inf(h)) + f' ({len(h)} seeds)' for h in hits.values())} |")
    if a.figure is not None:
        groups = {f"{n}, seed {s}": [c] for n, by_seed in curves.items() for s, c in by_seed.items()}
        out = plot_curve_groups(
            groups, a.figure, threshold=TARGET, title="Maze: our hrac and HRAC's published code"
        )
        print(f"figure: {out}")


if __name__ == "__main__":
    main()

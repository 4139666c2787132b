"""Learning curves from metrics CSV files: per group, the IQM over its runs with a 95 % stratified-bootstrap band.

Draws the same figure as ``hrlfd plot``'s learning curves (:func:`hrlfd.plots.plot_curve_groups`), but from
metrics CSV files named by glob patterns instead of run directories, e.g. the runs' rows committed under
``docs/results/`` after their run directories are gone. Each ``--group "LABEL=GLOB"`` is one curve: the IQM over
the files matched by GLOB (one file per seed; relative patterns are taken from the repository root, ``**``
allowed), with its 95 % stratified-bootstrap interval (rliable, fixed seed, so a figure drawn twice is the
same); a group of one file is drawn without a band. The legend gives each group's number of files n.

Usage::

    python benchmarks/curves_from_csv.py --out FILE.png [--metric eval_reward] [--threshold 5.5] \\
        [--title TITLE] [--log-y] --group "LABEL=GLOB" [--group "LABEL=GLOB" ...]

For example, ``hrac`` against ``rbrs`` with the quality-4 demo over 5 Maze seeds::

    python benchmarks/curves_from_csv.py --out docs/results/maze_5seeds_500k_curves.png --threshold 5.5 \\
        --title "eval_reward vs frames (maze)" \\
        --group "hrac=docs/results/maze_compare/mc5_hrac-s?.csv" \\
        --group "rbrs (maze_q4)=docs/results/maze_compare/mc5_rbrs-q4-s?.csv"

Groups are drawn in the order given. A pattern that matches no file, or a matched file without a ``frames`` or
``--metric`` column, is an error. Prints each group's files and the written PNG's path.
"""

from __future__ import annotations

import argparse
import glob
import sys
from pathlib import Path

import numpy as np

from hrlfd.plots import plot_curve_groups, read_metrics_csv

REPO_ROOT = Path(__file__).resolve().parent.parent


def parse_group(spec: str) -> tuple[str, str]:
    """``"LABEL=GLOB"`` as ``(label, glob)``; the label is everything before the first ``=``."""
    label, sep, pattern = spec.partition("=")
    label, pattern = label.strip(), pattern.strip()
    if not sep or not label or not pattern:
        raise argparse.ArgumentTypeError(f"--group wants LABEL=GLOB, got {spec!r}")
    return label, pattern


def group_files(pattern: str, root: Path = REPO_ROOT) -> list[Path]:
    """The files matched by ``pattern`` (relative patterns from ``root``), sorted by path."""
    full = pattern if Path(pattern).is_absolute() else str(root / pattern)
    return sorted(Path(p) for p in glob.glob(full, recursive=True) if Path(p).is_file())


def read_curve(path: Path, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """``(frames, metric)`` columns of one metrics CSV file; ValueError if either column is missing."""
    columns = read_metrics_csv(path)
    missing = [c for c in ("frames", metric) if c not in columns]
    if missing:
        raise ValueError(f"{path} has no column {', '.join(missing)}")
    return columns["frames"], columns[metric]


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out", required=True, type=Path, help="PNG to write (relative: from the current dir)"
    )
    parser.add_argument("--metric", default="eval_reward", help="column drawn against frames")
    parser.add_argument("--threshold", type=float, default=None, help="dashed horizontal line at this value")
    parser.add_argument("--title", default=None, help='first title line (default: "<metric> vs frames")')
    parser.add_argument("--log-y", action="store_true", help="logarithmic y axis (symlog if a value is ≤ 0)")
    parser.add_argument(
        "--group",
        dest="groups",
        action="append",
        type=parse_group,
        required=True,
        metavar="LABEL=GLOB",
        help="one curve: LABEL in the legend, GLOB the group's CSV files (repeatable)",
    )
    args = parser.parse_args(argv)

    groups: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for label, pattern in args.groups:
        if label in groups:
            parser.error(f"label {label!r} given twice")
        files = group_files(pattern)
        if not files:
            parser.error(f"--group {label}={pattern}: no file matches")
        print(f"{label}: {len(files)} file(s)")
        for f in files:
            print(f"  {f.relative_to(REPO_ROOT) if f.is_relative_to(REPO_ROOT) else f}")
        groups[label] = [read_curve(f, args.metric) for f in files]
    out = plot_curve_groups(
        groups, args.out, metric=args.metric, threshold=args.threshold, log_y=args.log_y, title=args.title
    )
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
